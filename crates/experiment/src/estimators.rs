//! Estimator settings with documented defaults, one constructor per use, so that benches,
//! tests, xtask and users build the same estimator the same way.

use rac_estimation::{PaperEstimatorConfig, PhysicalEstimatorConfig, PhysicalMode, WrenchEstimate};
use rac_kinematics::{FrameId, Model};

use crate::Error;

/// Table 1's pre-filter cut-off (Hz): Eq. 20's `ω_f = 20 Hz` read as the cut-off.
pub const CUTOFF_HZ: f64 = 20.0;
/// Table 1's normalisation α (Eq. 23).
pub const ALPHA: f64 = 0.4;
/// The sensors' velocity filter (Hz) the estimators align their other signals with
/// (`rac_sim::SensorConfig::default().velocity_cutoff_hz`).
pub const VELOCITY_FILTER_HZ: f64 = 100.0;
/// Table 1's forgetting rate k (1/s): the payload changes (picked, dropped, hit), so the
/// controller's estimator forgets data older than about 1/k = 5 s.
pub const FORGETTING: f64 = 0.2;
/// Largest payload mass the payload estimator admits (kg).
pub const PAYLOAD_MASS_MAX: f64 = 4.0;

/// The paper's per-axis estimator for the controller's model `model` (frame `tip`) around
/// the design pose `q_ref`, at sample period `period`: Table 1's cut-off (20 Hz) and α = 0.4,
/// forgetting 0.2 /s, Γ₀ = 10, ρ_m = 1e3; `M_k` starts at the nominal `Λ_kk` (bounds ×0.2…×5),
/// `C_k` in ±20, `G_k` at the nominal `p_k` ± 60 (see `PaperEstimatorConfig::around`).
pub fn paper(
    model: &Model,
    tip: FrameId,
    q_ref: &[f64],
    period: f64,
) -> Result<PaperEstimatorConfig, Error> {
    let nominal = crate::controllers::at_rest(model, tip, q_ref)?;
    let mut cfg = PaperEstimatorConfig::around(&nominal, period, 20.0, 60.0);
    cfg.cutoff_hz = CUTOFF_HZ;
    cfg.alpha = ALPHA;
    Ok(cfg)
}

/// The physical estimator of an unknown payload at frame `tip`, for control at `period`:
/// Table 1's cut-off, α and forgetting (0.2 /s), Γ₀ = 100, ρ_m = 1e4, mass in
/// [0, [`PAYLOAD_MASS_MAX`]] kg, COM within 15 cm of the tool, joint friction estimated,
/// signals aligned with the sensors' 100 Hz velocity filter. The one the controller uses.
pub fn payload(tip: FrameId, period: f64) -> PhysicalEstimatorConfig {
    PhysicalEstimatorConfig {
        dt: period,
        cutoff_hz: CUTOFF_HZ,
        alpha: ALPHA,
        forgetting: FORGETTING,
        gamma0: 100.0,
        rho_max: 1e4,
        excitation_window: 1.0,
        mode: PhysicalMode::Payload {
            frame: tip,
            mass_max: PAYLOAD_MASS_MAX,
            com_max: 0.15,
        },
        friction: true,
        velocity_filter_hz: Some(VELOCITY_FILTER_HZ),
        wrench: None,
    }
}

/// Largest force (N) of the wrench estimate, per component: three times the paper cycle's
/// ~100 N contact, and about what the RV-4F's shoulder and elbow drives (244 and 92 N·m)
/// hold at the flange — a bound on what an estimate gone astray can feed forward.
pub const WRENCH_FORCE_MAX: f64 = 300.0;
/// Largest moment (N·m) of the wrench estimate, per component: within the RV-4F's wrist
/// drives (19–51 N·m), by the same reasoning.
pub const WRENCH_MOMENT_MAX: f64 = 30.0;

/// [`payload`] with the external wrench at `tip` estimated beside the payload
/// ([`WrenchEstimate`]): no smoothing of its own (`time_constant` 0), so the estimate is the
/// residual through Table 1's 20 Hz pre-filter — a second filter would only add lag — and
/// bounded by [`WRENCH_FORCE_MAX`] and [`WRENCH_MOMENT_MAX`].
pub fn payload_with_wrench(tip: FrameId, period: f64) -> PhysicalEstimatorConfig {
    PhysicalEstimatorConfig {
        wrench: Some(WrenchEstimate {
            frame: tip,
            time_constant: 0.0,
            max_force: WRENCH_FORCE_MAX,
            max_moment: WRENCH_MOMENT_MAX,
        }),
        ..payload(tip, period)
    }
}

/// The payload estimator of an identification run (exciting trajectory, no controller
/// feeding on it, a payload that does not change: no forgetting): a lower α = 0.05 (faster convergence, the excitation is persistent),
/// Γ₀ = 1e3, ρ_m = 1e6, a 2 s excitation window, COM within 20 cm.
pub fn payload_identification(tip: FrameId, period: f64) -> PhysicalEstimatorConfig {
    PhysicalEstimatorConfig {
        alpha: 0.05,
        forgetting: 0.0,
        gamma0: 1e3,
        rho_max: 1e6,
        excitation_window: 2.0,
        mode: PhysicalMode::Payload {
            frame: tip,
            mass_max: PAYLOAD_MASS_MAX,
            com_max: 0.2,
        },
        ..payload(tip, period)
    }
}

/// The full estimator (every body's 10 parameters, spread ±100 % around the nominal) of an
/// identification run: α = 0 (plain least squares), Γ₀ = 100, otherwise as
/// [`payload_identification`].
pub fn full_identification(tip: FrameId, period: f64) -> PhysicalEstimatorConfig {
    PhysicalEstimatorConfig {
        mode: PhysicalMode::Full { spread: 1.0 },
        alpha: 0.0,
        gamma0: 100.0,
        ..payload_identification(tip, period)
    }
}
