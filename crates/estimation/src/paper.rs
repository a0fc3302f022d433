//! The paper's estimator: Eq. 18–19 read with Eq. 32 as a decoupled per-axis task-space model
//! `F_k = M_k ẍ_k + C_k ẋ_k + G_k` (k = 1…6, 18 parameters), fed with the task-space force
//! and the filtered task-space motion.

use nalgebra::{Matrix6, Vector6};
use rac_dynamics::TaskSpaceModel;

use crate::error::{Error, all_finite};
use crate::excitation::ExcitationMonitor;
use crate::filter::PreFilter;
use crate::least_squares::{LeastSquares, LeastSquaresConfig, UpdateStatus};

/// Settings of the [`PaperEstimator`].
#[derive(Clone, Debug)]
pub struct PaperEstimatorConfig {
    /// Sample period (s).
    pub dt: f64,
    /// Pre-filter cut-off (Hz; Table 1: 20).
    pub cutoff_hz: f64,
    /// Normalisation α (Table 1: 0.4).
    pub alpha: f64,
    /// Forgetting rate (1/s).
    pub forgetting: f64,
    /// Initial covariance `Γ₀ = gamma0 · 1`.
    pub gamma0: f64,
    /// Covariance bound ρ_m.
    pub rho_max: f64,
    /// Excitation window (s).
    pub excitation_window: f64,
    /// Initial `(M_k, C_k, G_k)` per axis.
    pub initial: [Vector6<f64>; 3],
    /// Lower bounds of `(M_k, C_k, G_k)`.
    pub lower: [Vector6<f64>; 3],
    /// Upper bounds of `(M_k, C_k, G_k)`.
    pub upper: [Vector6<f64>; 3],
}

impl PaperEstimatorConfig {
    /// Table 1's filter and α, with initial values and bounds from a nominal task-space model
    /// at a reference pose: `M_k` from the diagonal of Λ (bounds ×0.2…×5), `C_k` in
    /// `±c_max`, `G_k` from `p` (± `g_spread`).
    pub fn around(nominal: &TaskSpaceModel, dt: f64, c_max: f64, g_spread: f64) -> Self {
        let m0 = Vector6::from_fn(|k, _| nominal.lambda[(k, k)].max(1e-6));
        let g0 = nominal.p;
        Self {
            dt,
            cutoff_hz: 20.0,
            alpha: 0.4,
            forgetting: 0.2,
            gamma0: 10.0,
            rho_max: 1e3,
            excitation_window: 1.0,
            initial: [m0, Vector6::zeros(), g0],
            lower: [
                m0 * 0.2,
                Vector6::from_element(-c_max),
                g0 - Vector6::from_element(g_spread),
            ],
            upper: [
                m0 * 5.0,
                Vector6::from_element(c_max),
                g0 + Vector6::from_element(g_spread),
            ],
        }
    }
}

/// Task speeds (m/s or rad/s) above which a sample is not a measurement of an arm.
pub const MAX_TASK_SPEED: f64 = 1e3;
/// Task forces (N or N·m) above which a sample is not a measurement of an arm.
pub const MAX_TASK_FORCE: f64 = 1e7;

/// What one estimator update did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimatorStatus {
    /// The least-squares update's status.
    pub update: UpdateStatus,
    /// The tracked excitation level `λ_min(∫γ_fγ_fᵀ)` (Eq. 26).
    pub excitation: f64,
}

/// The 18-parameter per-axis estimator. Parameter layout `[M_1..M_6, C_1..C_6, G_1..G_6]`.
#[derive(Clone, Debug)]
pub struct PaperEstimator {
    velocity_filter: PreFilter,
    force_filter: PreFilter,
    ls: LeastSquares,
    monitor: ExcitationMonitor,
    /// The regressor in parameter layout: `ẍ_k`, `ẋ_k`, 1 at `k`, `6 + k`, `12 + k` (axis
    /// `k`'s output sees only its block).
    regressor: [f64; 18],
    force_f: [f64; 6],
    prior: Vector6<f64>,
    adapting: bool,
}

impl PaperEstimator {
    /// Builds the estimator (all buffers allocated here).
    pub fn new(cfg: &PaperEstimatorConfig) -> Result<Self, Error> {
        let flat = |v: &[Vector6<f64>; 3]| {
            v.iter()
                .flat_map(|x| x.iter().copied())
                .collect::<Vec<f64>>()
        };
        // Axis k's regressor column touches only M_k, C_k, G_k (parameters k, 6 + k, 12 + k):
        // Γ stays block-diagonal, six 3 × 3 blocks.
        let ls = LeastSquares::block_diagonal(
            LeastSquaresConfig {
                dt: cfg.dt,
                alpha: cfg.alpha,
                forgetting: cfg.forgetting,
                gamma0: cfg.gamma0,
                rho_max: cfg.rho_max,
                reset_below: None,
                lower: flat(&cfg.lower),
                upper: flat(&cfg.upper),
                initial: flat(&cfg.initial),
            },
            6,
        )?;
        Ok(Self {
            velocity_filter: PreFilter::new(6, cfg.cutoff_hz, cfg.dt)?,
            force_filter: PreFilter::new(6, cfg.cutoff_hz, cfg.dt)?,
            ls,
            monitor: ExcitationMonitor::block_diagonal(18, 6, cfg.excitation_window, cfg.dt)?,
            regressor: [0.0; 18],
            force_f: [0.0; 6],
            prior: Vector6::zeros(),
            adapting: true,
        })
    }

    /// One update from the measured task velocity `ẋ` and task force `F` (both world-aligned,
    /// `[linear; angular]`). Non-finite samples, and speeds beyond [`MAX_TASK_SPEED`] or
    /// forces beyond [`MAX_TASK_FORCE`], are rejected in the status before they touch any
    /// state.
    pub fn update(&mut self, xdot: &Vector6<f64>, force: &Vector6<f64>) -> EstimatorStatus {
        let (xdot_s, force_s) = (xdot.as_slice(), force.as_slice());
        let finite = all_finite(xdot_s) && all_finite(force_s);
        let plausible = xdot_s.iter().all(|x| x.abs() <= MAX_TASK_SPEED)
            && force_s.iter().all(|x| x.abs() <= MAX_TASK_FORCE);
        if !(finite && plausible) {
            // Checked before any filter sees the sample: a rejected sample changes nothing.
            let mut s = EstimatorStatus {
                excitation: self.monitor.level(),
                ..Default::default()
            };
            s.update.rejected = true;
            s.update.implausible = finite;
            return s;
        }
        self.velocity_filter.step(xdot.as_slice());
        self.force_filter.step(force.as_slice());
        let (v, a) = (
            self.velocity_filter.value(),
            self.velocity_filter.derivative(),
        );
        self.force_f.copy_from_slice(self.force_filter.value());
        for k in 0..6 {
            self.regressor[k] = a[k];
            self.regressor[6 + k] = v[k];
            self.regressor[12 + k] = 1.0;
        }
        self.monitor.update_per_block(&self.regressor, 6);
        // A-priori: the parameters up to the previous sample predict this one.
        let th = self.ls.estimate();
        for k in 0..6 {
            self.prior[k] = th[k] * a[k] + th[6 + k] * v[k] + th[12 + k];
        }
        if !self.adapting {
            return EstimatorStatus {
                update: UpdateStatus::default(),
                excitation: self.monitor.level(),
            };
        }
        // Dimensions are fixed at construction, so the update cannot fail on sizes.
        let update = self
            .ls
            .update_per_block(&self.regressor, &self.force_f)
            .unwrap_or(UpdateStatus {
                rejected: true,
                ..Default::default()
            });
        EstimatorStatus {
            update,
            excitation: self.monitor.level(),
        }
    }

    /// The estimates as task-space terms: `M̂ = diag(M_k)`, `Ĉ = diag(C_k)`, `Ĝ = (G_k)`.
    pub fn model(&self) -> TaskSpaceModel {
        let th = self.ls.estimate();
        TaskSpaceModel {
            lambda: Matrix6::from_diagonal(&Vector6::from_fn(|k, _| th[k])),
            mu: Matrix6::from_diagonal(&Vector6::from_fn(|k, _| th[6 + k])),
            p: Vector6::from_fn(|k, _| th[12 + k]),
        }
    }

    /// The **a-priori** task-force prediction of the last sample, `M_k ẍ_k + C_k ẋ_k + G_k`
    /// per axis with the parameters estimated up to the sample before (pre-filtered signals).
    pub fn a_priori_force(&self) -> &Vector6<f64> {
        &self.prior
    }

    /// The pre-filtered task force the last update regressed on.
    pub fn filtered_force(&self) -> &[f64; 6] {
        &self.force_f
    }

    /// Turns adaptation on or off (off: filter and predict only, parameters frozen).
    pub fn set_adapting(&mut self, on: bool) {
        self.adapting = on;
    }

    /// The 18 estimates.
    pub fn parameters(&self) -> &nalgebra::DVector<f64> {
        self.ls.estimate()
    }

    /// The underlying least-squares estimator.
    pub fn least_squares(&self) -> &LeastSquares {
        &self.ls
    }

    /// The excitation monitor.
    pub fn excitation(&self) -> &ExcitationMonitor {
        &self.monitor
    }
}
