//! Gains of the robust adaptive law: Table 1 exactly (`paper`), and gains derived for a model
//! by a documented method (`suited`, `docs/paper.md`).

use nalgebra::Vector6;
use rac_dynamics::{Data, TaskSpaceConfig, task_space};
use rac_kinematics::{FrameId, Model};

use crate::error::Error;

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

/// What the `suited` derivation assumes about the task.
#[derive(Clone, Debug, PartialEq)]
pub struct SuitedSpec {
    /// Control period T (s).
    pub period: f64,
    /// Sampled-loop margin ρ: `(ω_K + ω_r)·T = ρ`, well below the stability limit 2.
    pub margin: f64,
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
}

impl Default for SuitedSpec {
    fn default() -> Self {
        Self {
            period: 1e-3,
            margin: 0.25,
            payload: 4.0,
            payload_lever: 0.1,
            spread: 0.2,
            accel: [2.0, 4.0],
            disturbance: [40.0, 4.0],
        }
    }
}

/// The derivation's intermediate figures (for reports).
#[derive(Clone, Debug, PartialEq)]
pub struct SuitedReport {
    /// Total loop rate ω_K + ω_r (1/s).
    pub loop_rate: f64,
    /// Diagonal of the nominal task inertia at the reference pose.
    pub lambda_diag: Vector6<f64>,
    /// The largest robust torque per joint `|Jᵀ| β(Δ+η)` over the effort limit.
    pub actuator_ratio: Vector6<f64>,
}

impl RobustGains {
    /// Gains derived for `model`'s frame `tip` around configuration `q_ref`:
    ///
    /// 1. the loop rate `ω = ρ/T` is split evenly between `K = ω_K Λ̂(q)` and the robust
    ///    term's linear gain inside the boundary layer, `β(Δ+η)/(Φ_k Λ_kk) = ω_r`, so the
    ///    sampled loop's `(K_k + β(Δ+η)/Φ_k)·T/Λ_kk = ρ` on every axis;
    /// 2. `Λ_g = ω/5` on every axis (the error converges well inside the loop bandwidth);
    /// 3. `Δ_k` bounds Eq. 15 per axis for the spec: `σ(Λ_kk a_k + |p_k|)` for the model
    ///    error, `m_p (a + g)` (linear) or `m_p g r_p` (angular) for the unknown payload, plus
    ///    the disturbance; `η = 0.05·min Δ_k`; β = 1.2 as in Table 1;
    /// 4. `Φ_k = β(Δ_k + η)/(ω_r Λ_kk)`.
    ///
    /// Nothing here looks at a tracking metric. The report gives how the saturated robust
    /// torque compares with the effort limits.
    pub fn suited(
        model: &Model,
        tip: FrameId,
        q_ref: &[f64],
        spec: &SuitedSpec,
    ) -> Result<(Self, SuitedReport), Error> {
        if !(spec.period > 0.0 && spec.margin > 0.0 && spec.margin < 2.0) {
            return Err(Error::Config(
                "period > 0 and 0 < margin < 2 are required".into(),
            ));
        }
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
        let omega = spec.margin / spec.period;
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
        let phi = Vector6::from_fn(|k, _| beta * (delta[k] + eta) / (omega_r * lam[k]));
        let gains = Self {
            lambda_g: Vector6::from_element(omega / 5.0),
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
                lambda_diag: lam,
                actuator_ratio,
            },
        ))
    }
}
