//! # rac-experiment
//!
//! The experiments behind `cargo xtask verify`, as a library: the controller catalogue
//! ([`Controller`]), the gains of a fair comparison ([`Budget`]: every controller gets the
//! same sampled-loop number ρ per task axis and the same `Λ_g`), estimator settings with
//! documented defaults ([`estimators`]), scenario builders (the paper cycle
//! [`RunSpec::paper_cycle`], the exciting trajectory of [`identification`], the
//! [`MonteCarlo`] sampler), the metrics (Eqs. 29–33, mm and degrees, the collision peak and
//! recovery, saturation, chatter) and typed results that serialise with serde.
//!
//! One row of the paper report — robust adaptive with the physical estimator at 1 ms,
//! seed 1 — and its PD row at equal feedback:
//!
//! ```
//! use rac_experiment::{Controller, RunSpec, run};
//!
//! let spec = RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, 1);
//! let ra = run(&spec)?;
//! let pd = run(&spec.with_controller(Controller::PdGravity))?;
//! // The same loop number on every task axis, so the comparison is fair ...
//! for (a, b) in ra.rho.iter().zip(&pd.rho) {
//!     assert!((a - b).abs() <= 0.01 * b);
//! }
//! // ... and the paper's law with the physical estimator tracks better than PD (by about a
//! // fifth at 1 ms, not the paper's half: `docs/paper.md`).
//! assert!(ra.summary.rms_mm < pd.summary.rms_mm);
//! # Ok::<(), rac_experiment::Error>(())
//! ```
//!
//! The RV-4F is embedded ([`rv4f`]): a crate depending on this one runs the paper scenario
//! from anywhere, with no file path. [`PaperSetup`] builds the robot and cycle once for many
//! runs; [`PaperSetup::scenario`] gives the `rac_sim::Scenario` of a spec, for users who want
//! to step the [`Simulation`] themselves.
//!
//! Nothing here prints, plots, schedules or writes files: that is xtask's (and a user's).

mod controllers;
mod error;
pub mod estimators;
pub mod faults;
pub mod identification;
pub mod metrics;
mod robot;
mod run;
mod spec;
mod summary;

pub use controllers::{Budget, Controller, Estimator, Preset, convergence_rate, loop_numbers};
pub use error::Error;
pub use identification::{
    ESTIMATORS, EstimatorScore, Estimators, IdentificationResult, IdentificationSpec,
    cross_validate, identify,
};
pub use robot::{PaperSetup, RV4F_SIDECAR, RV4F_URDF, TOOL, rv4f};
pub use run::{RunResult, run};
pub use spec::{
    CYCLE_S, Collision, MonteCarlo, PAYLOAD_KG, RunSpec, T_HIT, Tuning, Uncertainty,
    payload_inertia,
};
pub use summary::{FLOOR, HF_CUTOFF_HZ, RECOVERY_BAND_MM, Summary, WINDOW_BEFORE, summarise};

// The types this crate's API mentions, so that a user needs no other rac crate.
pub use rac_control::{BoundaryLayer, FeedbackGain, Law, RobustGains, StateEstimate, SuitedReport};
pub use rac_estimation::{PaperEstimatorConfig, PhysicalEstimatorConfig};
pub use rac_kinematics::{FrameId, Inertia, Model};
pub use rac_sim::{
    Fault, FourierTrajectory, PaperCycle, Record, Scenario, Simulation, StepStatus,
    physical_model_source,
};
