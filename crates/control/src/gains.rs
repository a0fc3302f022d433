//! Gains of the robust adaptive law: Table 1 exactly (`paper`), and gains derived for a model
//! by a documented method (`suited`, `docs/paper.md`).

use nalgebra::{Matrix6, Vector6};
use rac_dynamics::{Data, TaskSpaceConfig, task_space};
use rac_kinematics::{FrameId, Model};

use crate::error::Error;
use crate::sampled::{SampledLoop, VelocityEstimate};

/// The feedback gain `K` of Eq. 11.
#[derive(Clone, Debug, PartialEq)]
pub enum FeedbackGain {
    /// A constant diagonal `K` (the paper).
    Diagonal(Vector6<f64>),
    /// `K = ω·Λ̂(q)`: one bandwidth ω (1/s) on every axis whatever the task inertia.
    InertiaShaped {
        /// The bandwidth (1/s).
        omega: f64,
    },
    /// `K = ω·Λ̂(q) + diag(d)`: an inertia-shaped part plus a constant diagonal — the whole
    /// linear feedback of the robust adaptive law inside its boundary layer, given to a
    /// baseline at equal feedback.
    InertiaShapedPlusDiagonal {
        /// The bandwidth of the inertia-shaped part (1/s).
        omega: f64,
        /// The diagonal part (N/(m/s) or N·m/(rad/s)).
        diagonal: Vector6<f64>,
    },
}

/// Gains of the robust adaptive law `F = M̂ẍ_eq + Ĉẋ_eq + Ĝ + Ks + β(Δ+η) sat(s/Φ)`.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustGains {
    /// `Λ_g` (the paper's Λ), diagonal, 1/s.
    pub lambda_g: Vector6<f64>,
    /// `K`.
    pub k: FeedbackGain,
    /// β ≥ 1.
    pub beta: f64,
    /// Δ per axis (the bound of Eq. 15; Table 1 gives one value for all axes).
    pub delta: Vector6<f64>,
    /// η > 0.
    pub eta: f64,
    /// Boundary-layer thickness Φ per axis (Eq. 28).
    pub phi: Vector6<f64>,
}

impl RobustGains {
    /// Table 1 exactly: Λ = diag{1.8, 1.2, 1.6, 2.1, 2.2, 3.4}, K = diag{16, 19, 26, 43, 68,
    /// 89}, β = 1.2, Δ = 1269, η = 28, Φ = 0.9 (axes ordered `[x, y, z, rx, ry, rz]`, the
    /// order the paper's vectors use).
    pub fn paper() -> Self {
        Self {
            lambda_g: Vector6::new(1.8, 1.2, 1.6, 2.1, 2.2, 3.4),
            k: FeedbackGain::Diagonal(Vector6::new(16.0, 19.0, 26.0, 43.0, 68.0, 89.0)),
            beta: 1.2,
            delta: Vector6::from_element(1269.0),
            eta: 28.0,
            phi: Vector6::from_element(0.9),
        }
    }

    /// Checks the signs the Lyapunov argument needs.
    pub fn validate(&self) -> Result<(), Error> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !self.lambda_g.iter().all(|x| pos(*x)) {
            return Err(Error::Config("Λ_g must be positive".into()));
        }
        match &self.k {
            FeedbackGain::Diagonal(k) if !k.iter().all(|x| pos(*x)) => {
                return Err(Error::Config("K must be positive".into()));
            }
            FeedbackGain::InertiaShaped { omega } if !pos(*omega) => {
                return Err(Error::Config("ω of K = ωΛ must be positive".into()));
            }
            FeedbackGain::InertiaShapedPlusDiagonal { omega, diagonal }
                if !(pos(*omega) && diagonal.iter().all(|x| x.is_finite() && *x >= 0.0)) =>
            {
                return Err(Error::Config(
                    "K = ωΛ + diag(d) needs ω > 0 and d ≥ 0".into(),
                ));
            }
            _ => {}
        }
        if !(self.beta.is_finite() && self.beta >= 1.0) {
            return Err(Error::Config(format!(
                "β = {} must be >= 1 (Eq. 15)",
                self.beta
            )));
        }
        if !(self.delta.iter().all(|x| x.is_finite() && *x >= 0.0)
            && pos(self.eta)
            && self.phi.iter().all(|x| pos(*x)))
        {
            return Err(Error::Config("Δ >= 0, η > 0 and Φ > 0 are required".into()));
        }
        Ok(())
    }
}

/// How the `suited` derivation sizes the robust term's boundary layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BoundaryLayer {
    /// Per axis from the diagonal task inertia: `β(Δ_k+η)/Φ_k = ω_r Λ̂_kk`. Ignores the
    /// coupling of the task inertia: on the RV-4F one mode of the in-layer robust loop runs
    /// at 25 ω_r, beyond the sampled loop's limit, and the robust term chatters as a relay
    /// (a 167 Hz limit cycle at 1 ms). Kept as the ablation that shows it; see
    /// `docs/paper.md`.
    PerAxis,
    /// From the coupled in-layer loop: `D = diag(β(Δ_k+η)/Φ_k)` shaped by the effective
    /// inertias `1/(Λ̂⁻¹)_kk` and scaled so that `λ_max(Λ̂⁻¹ D) = ω_r`. No mode is faster than
    /// ω_r, so the linear loop inside the layer is stable and the term does not chatter.
    #[default]
    Coupled,
}

/// What the `suited` derivation assumes about the task.
#[derive(Clone, Debug, PartialEq)]
pub struct SuitedSpec {
    /// Control period T (s).
    pub period: f64,
    /// How the controller estimates velocity (the sensors' filter is part of the loop).
    pub velocity: VelocityEstimate,
    /// Whole periods between a sample and the instant its torque takes effect.
    pub delay_ticks: usize,
    /// Gain margin of the derived loop: the loop rate is the sampled loop's stability limit
    /// divided by this (2: the classical 6 dB; the loop then tolerates a true task inertia
    /// half the model's, well beyond the spread and payload the spec admits).
    pub gain_margin: f64,
    /// `Λ_g / ω`, the error's convergence rate as a fraction of the loop rate (see
    /// `docs/paper.md` for why 1/2).
    pub convergence_ratio: f64,
    /// Largest payload (kg) the controller is not told about.
    pub payload: f64,
    /// Lever of the payload's COM from the tip (m), for the moment it makes.
    pub payload_lever: f64,
    /// Relative parameter spread of the controller's model (e.g. 0.2).
    pub spread: f64,
    /// Largest desired tip acceleration `[linear m/s², angular rad/s²]`.
    pub accel: [f64; 2],
    /// Largest disturbance force/moment to reject `[N, N·m]` (e.g. a collision).
    pub disturbance: [f64; 2],
    /// How the boundary layer is sized.
    pub layer: BoundaryLayer,
    /// The former, continuous-time design: `ω = ρ/T` with this fixed ρ whatever the sampled
    /// loop allows (`None`: derived from the sampled loop). Kept to compare designs; the
    /// derivation still refuses a ρ at which the spec's sampled loop is unstable.
    pub fixed_loop_number: Option<f64>,
    /// The least loop rate ω (1/s) the task needs (0: none): a period whose sampled loop
    /// cannot give it, at the gain margin, is refused.
    pub min_loop_rate: f64,
}

impl Default for SuitedSpec {
    fn default() -> Self {
        Self {
            period: 1e-3,
            velocity: VelocityEstimate::Filtered { cutoff_hz: 100.0 },
            delay_ticks: 0,
            gain_margin: 2.0,
            convergence_ratio: 0.5,
            payload: 4.0,
            payload_lever: 0.1,
            spread: 0.2,
            accel: [2.0, 4.0],
            disturbance: [40.0, 4.0],
            layer: BoundaryLayer::Coupled,
            fixed_loop_number: None,
            min_loop_rate: 0.0,
        }
    }
}

/// The derivation's intermediate figures (for reports).
#[derive(Clone, Debug, PartialEq)]
pub struct SuitedReport {
    /// Total loop rate ω = ω_K + ω_r (1/s).
    pub loop_rate: f64,
    /// The sampled loop's stability limit for ω (1/s), with the period, hold, delay and
    /// velocity filter of the spec: the loop rate is this over the gain margin.
    pub rate_limit: f64,
    /// The robust term's in-layer gain per axis `β(Δ_k+η)/Φ_k`.
    pub robust_gain: Vector6<f64>,
    /// Per axis, `Λ̂_kk (Λ̂⁻¹)_kk ≥ 1`: how much stiffer a force on axis k alone makes that
    /// axis than its diagonal inertia suggests (the coupling of the task inertia).
    pub coupling: Vector6<f64>,
    /// The largest rate of the coupled in-layer robust loop, `λ_max(Λ̂⁻¹ diag(robust_gain))`
    /// (1/s): ω_r by construction with [`BoundaryLayer::Coupled`], up to 25 ω_r on the RV-4F
    /// with [`BoundaryLayer::PerAxis`].
    pub robust_rate: f64,
    /// Diagonal of the nominal task inertia at the reference pose.
    pub lambda_diag: Vector6<f64>,
    /// The largest robust torque per joint `|Jᵀ| β(Δ+η)` over the effort limit.
    pub actuator_ratio: Vector6<f64>,
}

impl RobustGains {
    /// Gains derived for `model`'s frame `tip` around configuration `q_ref`:
    ///
    /// 1. the loop rate ω is the exact stability limit of the sampled loop
    ///    ([`SampledLoop::rate_limit`]: the period's zero-order hold, the computation delay,
    ///    the velocity estimate's difference and low-pass, and the velocity gain the law's
    ///    model term `Λ̂ Λ_g ė` adds) divided by the gain margin. It is split evenly between `K = ω_K Λ̂(q)` and the robust
    ///    term's linear gain inside the boundary layer, `D = diag(β(Δ_k+η)/Φ_k)`. With
    ///    [`BoundaryLayer::PerAxis`], `D_k = ω_r Λ̂_kk`. With [`BoundaryLayer::Coupled`]: the
    ///    robust term is diagonal but the task inertia is not: an axis pushed alone accelerates with
    ///    `(Λ̂⁻¹)_kk`, up to 13× more than `1/Λ̂_kk` at the RV-4F's flange (x against ry), and
    ///    the in-layer robust loop's rates are the eigenvalues of `Λ̂⁻¹ D`. So `D` is shaped
    ///    by the effective inertias `1/(Λ̂⁻¹)_kk` and scaled so that `λ_max(Λ̂⁻¹ D) = ω_r`:
    ///    every mode of the coupled sampled loop then has `ω_r T ≤ ρ/2` (a `D` of
    ///    `ω_r Λ̂_kk` would put one mode at 25 ω_r there, past the sampled loop's limit, and
    ///    the robust term would chatter as a relay);
    /// 2. `Λ_g = r ω` on every axis with the spec's convergence ratio r;
    /// 3. `Δ_k` bounds Eq. 15 per axis for the spec: `σ(Λ_kk a_k + |p_k|)` for the model
    ///    error, `m_p (a + g)` (linear) or `m_p g r_p` (angular) for the unknown payload, plus
    ///    the disturbance; `η = 0.05·min Δ_k`; β = 1.2 as in Table 1;
    /// 4. `Φ_k = β(Δ_k + η)/D_k`.
    ///
    /// Nothing here looks at a tracking metric. The report gives how the saturated robust
    /// torque compares with the effort limits.
    pub fn suited(
        model: &Model,
        tip: FrameId,
        q_ref: &[f64],
        spec: &SuitedSpec,
    ) -> Result<(Self, SuitedReport), Error> {
        if !(spec.gain_margin.is_finite() && spec.gain_margin >= 1.0) {
            return Err(Error::Config(format!(
                "the gain margin must be >= 1, got {}",
                spec.gain_margin
            )));
        }
        let sampled = SampledLoop::new(spec.period, spec.velocity, spec.delay_ticks)?;
        let rate_limit = sampled.rate_limit(spec.convergence_ratio, true)?;
        let mut data = Data::new(model);
        let t = task_space(
            model,
            &mut data,
            tip,
            q_ref,
            &vec![0.0; model.nv()],
            &TaskSpaceConfig::default(),
        )?;
        if t.damped {
            return Err(Error::Config(
                "the reference configuration is too close to a singularity".into(),
            ));
        }
        let omega = match spec.fixed_loop_number {
            Some(rho) if rho.is_finite() && rho > 0.0 => rho / spec.period,
            Some(rho) => {
                return Err(Error::Config(format!(
                    "the fixed loop number must be positive, got {rho}"
                )));
            }
            None => rate_limit / spec.gain_margin,
        };
        if omega >= rate_limit {
            return Err(Error::Config(format!(
                "ω = {omega:.4} 1/s is past the sampled loop's stability limit {rate_limit:.4} 1/s at T = {} s",
                spec.period
            )));
        }
        if omega < spec.min_loop_rate {
            return Err(Error::Config(format!(
                "at T = {} s the sampled loop allows ω = {omega:.4} 1/s (limit {rate_limit:.4} over a gain margin of {}), below the {} 1/s the spec needs",
                spec.period, spec.gain_margin, spec.min_loop_rate
            )));
        }
        let (omega_k, omega_r) = (omega / 2.0, omega / 2.0);
        let lam = Vector6::from_fn(|k, _| t.lambda[(k, k)]);
        let g = model.gravity().norm();
        let mut delta = Vector6::zeros();
        for k in 0..6 {
            let lin = k < 3;
            let a = spec.accel[usize::from(!lin)];
            let model_err = spec.spread * (lam[k] * a + t.p[k].abs());
            let payload = if lin {
                spec.payload * (a + g)
            } else {
                spec.payload * g * spec.payload_lever
            };
            delta[k] = model_err + payload + spec.disturbance[usize::from(!lin)];
        }
        let eta = 0.05 * delta.min();
        let beta = 1.2;
        let lam_inv = t.lambda.try_inverse().ok_or_else(|| {
            Error::Config("the task inertia at the reference configuration is singular".into())
        })?;
        let coupling = Vector6::from_fn(|k, _| lam[k] * lam_inv[(k, k)]);
        // D₀ = diag(1/(Λ̂⁻¹)_kk); the rates of Λ̂⁻¹ D₀ are those of the symmetric
        // D₀^{1/2} Λ̂⁻¹ D₀^{1/2} (unit diagonal).
        let d0 = Vector6::from_fn(|k, _| 1.0 / lam_inv[(k, k)]);
        let sq = d0.map(f64::sqrt);
        let sym = Matrix6::from_fn(|r, c| sq[r] * lam_inv[(r, c)] * sq[c]);
        let top = sym.symmetric_eigenvalues().max();
        if !(top.is_finite() && top > 0.0) {
            return Err(Error::Config(
                "the task inertia at the reference configuration is not positive definite".into(),
            ));
        }
        let robust_gain = match spec.layer {
            BoundaryLayer::PerAxis => lam * omega_r,
            BoundaryLayer::Coupled => d0 * (omega_r / top),
        };
        let robust_rate = {
            let sqd = robust_gain.map(f64::sqrt);
            Matrix6::from_fn(|r, c| sqd[r] * lam_inv[(r, c)] * sqd[c])
                .symmetric_eigenvalues()
                .max()
        };
        let phi = Vector6::from_fn(|k, _| beta * (delta[k] + eta) / robust_gain[k]);
        let gains = Self {
            lambda_g: Vector6::from_element(spec.convergence_ratio * omega),
            k: FeedbackGain::InertiaShaped { omega: omega_k },
            beta,
            delta,
            eta,
            phi,
        };
        gains.validate()?;
        let robust = delta.add_scalar(eta) * beta;
        let actuator_ratio = Vector6::from_fn(|i, _| {
            let tau: f64 = (0..6).map(|r| (t.jacobian[(r, i)] * robust[r]).abs()).sum();
            tau / model.joints()[i].limits.effort
        });
        Ok((
            gains,
            SuitedReport {
                loop_rate: omega,
                rate_limit,
                robust_gain,
                coupling,
                robust_rate,
                lambda_diag: lam,
                actuator_ratio,
            },
        ))
    }
}
