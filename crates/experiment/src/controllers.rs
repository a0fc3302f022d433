//! The controller catalogue and the gains of a fair comparison.
//!
//! **Equal feedback.** Inside its boundary layer the robust term `β(Δ+η) sat(s/Φ)` is the
//! linear gain `β(Δ_k+η)/Φ_k` on axis `k`, so the robust adaptive law's total feedback on `s`
//! there is `K_kk + β(Δ_k+η)/Φ_k`. Every controller of a comparison gets the same
//! *sampled-loop number* on every task axis,
//!
//! `ρ_k = (total linear feedback gain on ṡ-axis k) · T / Λ̂_kk`,
//!
//! and the same error-convergence rate `Λ_g`. PD gets the whole budget as `K` (with gravity
//! compensation from the nominal model); computed torque `F = Λ̂(ẍ_d + k_v ė + k_p e) + μ̂ẋ + p̂`
//! gets `k_v = ρ/T` and `k_p = k_v Λ_g`, so its feedback is `Λ̂ k_v s`, the same loop number;
//! adaptation without the robust term gets the whole budget as `K`. The controllers then
//! differ only in what the paper adds: model compensation, adaptation, the robust term.
//! The derivation is in `docs/paper.md`; [`loop_numbers`] reads ρ back from a law so that a
//! report can print it and a gate can compare.

use nalgebra::Vector6;
use rac_control::sampled::VelocityEstimate;
use rac_control::{
    BoundaryLayer, FeedbackGain, Law, RobustGains, StateEstimate, SuitedReport, SuitedSpec,
};
use rac_dynamics::{Data, TaskSpaceConfig, TaskSpaceModel, task_space};
use rac_kinematics::{FrameId, Model};
use serde::{Deserialize, Serialize};

use crate::Error;

/// The controllers an experiment can run, from the plainest baseline to the paper's law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Controller {
    /// Task-space PD `F = K s + p̂` with gravity compensation from the nominal model.
    PdGravity,
    /// Computed torque with the nominal model.
    ComputedTorque,
    /// The robust adaptive law with the nominal model and no adaptation.
    RaNominal,
    /// Adaptation (physical estimator) without the robust term.
    AdaptiveOnly,
    /// The robust adaptive law with the paper's per-axis estimator (Eqs. 18–26).
    RaPaper,
    /// The robust adaptive law with the physical (payload) estimator.
    RaPhysical,
    /// As [`Controller::RaPhysical`], the estimator also tracking an external wrench at the
    /// tool that the law feeds forward (rac's extension: the paper's per-axis `G_k` on the
    /// physical model, on the pre-filter's time scale; `docs/paper.md`, "The wrench
    /// estimate").
    RaWrench,
}

impl Controller {
    /// Every controller, in report order.
    pub const ALL: [Controller; 7] = [
        Controller::PdGravity,
        Controller::ComputedTorque,
        Controller::RaNominal,
        Controller::AdaptiveOnly,
        Controller::RaPaper,
        Controller::RaPhysical,
        Controller::RaWrench,
    ];

    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Controller::PdGravity => "PD + g",
            Controller::ComputedTorque => "computed torque",
            Controller::RaNominal => "RA, no adaptation",
            Controller::AdaptiveOnly => "adaptation, no robust term",
            Controller::RaPaper => "RA (paper est.)",
            Controller::RaPhysical => "RA (physical est.)",
            Controller::RaWrench => "RA (physical est. + wrench)",
        }
    }

    /// A file-name-safe key (`pd_gravity`, …).
    pub fn key(self) -> &'static str {
        match self {
            Controller::PdGravity => "pd_gravity",
            Controller::ComputedTorque => "computed_torque",
            Controller::RaNominal => "ra_nominal",
            Controller::AdaptiveOnly => "adaptive_only",
            Controller::RaPaper => "ra_paper",
            Controller::RaPhysical => "ra_physical",
            Controller::RaWrench => "ra_wrench",
        }
    }

    /// Which estimator feeds it.
    pub fn estimator(self) -> Estimator {
        match self {
            Controller::PdGravity | Controller::ComputedTorque | Controller::RaNominal => {
                Estimator::None
            }
            Controller::RaPaper => Estimator::Paper,
            Controller::AdaptiveOnly | Controller::RaPhysical => Estimator::PhysicalPayload,
            Controller::RaWrench => Estimator::PhysicalWrench,
        }
    }
}

/// Which estimator a controller uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// None: the nominal (perturbed) model.
    None,
    /// The paper's 18 per-axis parameters.
    Paper,
    /// The physical estimator, payload mode.
    PhysicalPayload,
    /// The physical estimator, payload mode, with the external wrench at the tool.
    PhysicalWrench,
}

/// Which gains the robust adaptive law starts from; the baselines get the same budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Derived for the model and period ([`RobustGains::suited`]: the sampled loop's
    /// stability limit over a gain margin of 2, the boundary layer sized for the coupled
    /// in-layer loop, [`BoundaryLayer::Coupled`]): no chatter.
    Suited,
    /// As `Suited`, with the boundary layer sized per axis from the diagonal task inertia
    /// ([`BoundaryLayer::PerAxis`]): the ablation that shows the chatter.
    SuitedPerAxis,
    /// The discrete-time design: every controller acts on the reconstructed state
    /// ([`StateEstimate::Reconstructed`]: the velocity at the sample from the position
    /// difference, the applied torque and the model, instead of the sensors' filtered one),
    /// and the gains are derived from that sampled loop (exact velocity: no filter lag).
    Discrete,
    /// The continuous-time design scaled with the period, as rac had it before the sampled
    /// loop was analysed: ω = 0.25/T, Λ_g = ω/5 (coupled layer). For comparison only.
    Continuous,
    /// Table 1 exactly.
    Table1,
}

impl Preset {
    /// The state the controllers of this preset act on at control period `period` (s).
    pub fn state(self, period: f64) -> StateEstimate {
        match self {
            Preset::Discrete => StateEstimate::Reconstructed {
                period,
                delay_ticks: 0,
            },
            _ => StateEstimate::Measured,
        }
    }

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Suited => "suited",
            Preset::SuitedPerAxis => "suited, per-axis layer",
            Preset::Discrete => "discrete design",
            Preset::Continuous => "continuous design (ρ = 0.25)",
            Preset::Table1 => "Table 1",
        }
    }
}

/// The budget of a comparison: the robust adaptive law's gains and the nominal task inertia
/// diagonal `Λ̂_kk` at the design pose, from which every other controller's gains follow.
#[derive(Clone, Debug, PartialEq)]
pub struct Budget {
    /// The robust adaptive gains.
    pub robust: RobustGains,
    /// `Λ̂_kk` of the controller's model at the design pose.
    pub lambda_diag: Vector6<f64>,
    /// Control period T (s).
    pub period: f64,
    /// The derivation's figures when the preset is [`Preset::Suited`].
    pub suited: Option<SuitedReport>,
}

impl Budget {
    /// The budget for `model`'s frame `tip` at `q_ref` with period `period` (s).
    pub fn new(
        model: &Model,
        tip: FrameId,
        q_ref: &[f64],
        period: f64,
        preset: Preset,
    ) -> Result<Self, Error> {
        Self::tuned(model, tip, q_ref, period, preset, None)
    }

    /// [`Budget::new`] with gains below the preset's ([`crate::Tuning`]): the loop rate scaled
    /// by `loop_scale` (the gain margin divided by it) and `Λ_g/ω` chosen.
    pub fn tuned(
        model: &Model,
        tip: FrameId,
        q_ref: &[f64],
        period: f64,
        preset: Preset,
        tuning: Option<crate::Tuning>,
    ) -> Result<Self, Error> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::Spec(format!(
                "control period {period} s must be positive"
            )));
        }
        let t = at_rest(model, tip, q_ref)?;
        let lambda_diag = Vector6::from_fn(|k, _| t.lambda[(k, k)]);
        let (robust, suited) = match preset {
            Preset::Suited | Preset::SuitedPerAxis | Preset::Discrete | Preset::Continuous => {
                let base = SuitedSpec {
                    period,
                    ..Default::default()
                };
                let spec = match preset {
                    Preset::SuitedPerAxis => SuitedSpec {
                        layer: BoundaryLayer::PerAxis,
                        ..base
                    },
                    Preset::Discrete => SuitedSpec {
                        velocity: VelocityEstimate::Exact,
                        ..base
                    },
                    Preset::Continuous => SuitedSpec {
                        fixed_loop_number: Some(0.25),
                        convergence_ratio: 0.2,
                        ..base
                    },
                    _ => base,
                };
                let spec = match tuning {
                    Some(t) => SuitedSpec {
                        gain_margin: spec.gain_margin / t.loop_scale,
                        fixed_loop_number: spec.fixed_loop_number.map(|rho| rho * t.loop_scale),
                        convergence_ratio: t.convergence_ratio,
                        ..spec
                    },
                    None => spec,
                };
                let (g, r) = RobustGains::suited(model, tip, q_ref, &spec)?;
                (g, Some(r))
            }
            Preset::Table1 if tuning.is_some() => {
                return Err(Error::Spec(
                    "tuning needs a derived preset, not Table 1's fixed gains".into(),
                ));
            }
            Preset::Table1 => (RobustGains::paper(), None),
        };
        Ok(Self {
            robust,
            lambda_diag,
            period,
            suited,
        })
    }

    /// The robust term's in-layer gain per axis, `β(Δ_k+η)/Φ_k`.
    pub fn robust_gain(&self) -> Vector6<f64> {
        let g = &self.robust;
        Vector6::from_fn(|k, _| g.beta * (g.delta[k] + g.eta) / g.phi[k])
    }

    /// The whole linear budget as a feedback gain `K`, the robust adaptive law's linear
    /// feedback inside its boundary layer `K + D`, `D = diag(β(Δ_k+η)/Φ_k)`:
    ///
    /// - inertia-shaped `K = ω_K Λ̂` with a robust gain that is inertia-like (`D_k/Λ̂_kk` the
    ///   same rate ω_r on every axis, the per-axis layer): `K = (ω_K + ω_r) Λ̂`, the same loop
    ///   number on every axis in its best-conditioned form (no coupled mode faster than the
    ///   others);
    /// - inertia-shaped `K` with any other `D` (the coupled layer): `K = ω_K Λ̂ + D` exactly;
    /// - diagonal `K`: `K + D`.
    pub fn whole_k(&self) -> FeedbackGain {
        let r = self.robust_gain();
        match &self.robust.k {
            FeedbackGain::InertiaShaped { omega } => {
                let rates = r.component_div(&self.lambda_diag);
                let mean = rates.sum() / 6.0;
                if rates.iter().all(|x| (x - mean).abs() <= 1e-9 * mean) {
                    FeedbackGain::InertiaShaped {
                        omega: omega + mean,
                    }
                } else {
                    FeedbackGain::InertiaShapedPlusDiagonal {
                        omega: *omega,
                        diagonal: r,
                    }
                }
            }
            FeedbackGain::InertiaShapedPlusDiagonal { omega, diagonal } => {
                FeedbackGain::InertiaShapedPlusDiagonal {
                    omega: *omega,
                    diagonal: diagonal + r,
                }
            }
            FeedbackGain::Diagonal(d) => FeedbackGain::Diagonal(d + r),
        }
    }

    /// The budget's loop number per axis, `ρ_k = (K_kk + β(Δ_k+η)/Φ_k)·T/Λ̂_kk`.
    pub fn rho(&self) -> Vector6<f64> {
        loop_numbers(
            &Law::RobustAdaptive(self.robust.clone()),
            &self.lambda_diag,
            self.period,
        )
    }

    /// The law of `controller` under this budget.
    pub fn law(&self, controller: Controller) -> Law {
        let mut whole = self.robust.clone();
        whole.k = self.whole_k();
        match controller {
            Controller::RaNominal
            | Controller::RaPaper
            | Controller::RaPhysical
            | Controller::RaWrench => Law::RobustAdaptive(self.robust.clone()),
            Controller::AdaptiveOnly => Law::Adaptive(whole),
            Controller::PdGravity => Law::TaskPd {
                gains: whole,
                gravity_compensation: true,
            },
            Controller::ComputedTorque => {
                let kv = self.rho() / self.period;
                Law::ComputedTorque {
                    kp: kv.component_mul(&self.robust.lambda_g),
                    kv,
                }
            }
        }
    }
}

fn k_diag(k: &FeedbackGain, lambda_diag: &Vector6<f64>) -> Vector6<f64> {
    match k {
        FeedbackGain::Diagonal(d) => *d,
        FeedbackGain::InertiaShaped { omega } => lambda_diag * *omega,
        FeedbackGain::InertiaShapedPlusDiagonal { omega, diagonal } => {
            lambda_diag * *omega + diagonal
        }
    }
}

/// The sampled-loop number per task axis of `law` at the task inertia diagonal
/// `lambda_diag`, control period `period`: `(total linear feedback on s inside the boundary
/// layer)_kk · T / Λ̂_kk`. For computed torque the feedback is `Λ̂ k_v`, so `ρ_k = k_v,k T`.
pub fn loop_numbers(law: &Law, lambda_diag: &Vector6<f64>, period: f64) -> Vector6<f64> {
    match law {
        Law::RobustAdaptive(g) => {
            let k = k_diag(&g.k, lambda_diag);
            Vector6::from_fn(|a, _| {
                (k[a] + g.beta * (g.delta[a] + g.eta) / g.phi[a]) * period / lambda_diag[a]
            })
        }
        Law::Adaptive(g) | Law::TaskPd { gains: g, .. } => {
            let k = k_diag(&g.k, lambda_diag);
            Vector6::from_fn(|a, _| k[a] * period / lambda_diag[a])
        }
        Law::ComputedTorque { kv, .. } => kv * period,
    }
}

/// The error-convergence rate `Λ_g` of `law` (for computed torque `k_p / k_v`).
pub fn convergence_rate(law: &Law) -> Vector6<f64> {
    match law {
        Law::RobustAdaptive(g) | Law::Adaptive(g) | Law::TaskPd { gains: g, .. } => g.lambda_g,
        Law::ComputedTorque { kp, kv } => kp.component_div(kv),
    }
}

/// The nominal task-space model of `model`'s frame `tip` at rest at `q` (set-up code: it
/// allocates its own workspace).
pub(crate) fn at_rest(model: &Model, tip: FrameId, q: &[f64]) -> Result<TaskSpaceModel, Error> {
    let mut data = Data::new(model);
    let t = task_space(
        model,
        &mut data,
        tip,
        q,
        &vec![0.0; model.nv()],
        &TaskSpaceConfig::default(),
    )?;
    Ok(t.model())
}
