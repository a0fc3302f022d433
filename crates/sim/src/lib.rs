//! # rac-sim
//!
//! A closed-loop simulator in which the paper's claims can fail: the plant is the true robot
//! (its own parameters, payload picked up and released, friction, joint stops, contacts),
//! the controller sees only sampled, quantised and noisy sensors at its own rate, its model
//! is perturbed, and a second robot really hits the first (parry contacts, penalty forces).
//!
//! ```
//! use rac_sim::{quintic, CartesianPath, Segment};
//! use rac_sim::nalgebra::{Matrix3, Vector3};
//!
//! let (s, v, a) = quintic(0.5);
//! assert!((s - 0.5).abs() < 1e-15 && v > 0.0 && a.abs() < 1e-12);
//! let path = CartesianPath { start: Vector3::zeros(), rotation: Matrix3::identity(),
//!     segments: vec![Segment { to: Vector3::new(0.1, 0.0, 0.0), duration: 1.0, label: "move" }] };
//! assert!((path.sample(1.5).pose.translation.x - 0.1).abs() < 1e-15);
//! ```
//!
//! Only this crate owns time; everything below it is algebra on states.

mod contact;
mod faults;
mod format;
mod paper;
mod perturb;
mod plant;
mod scenario;
mod sensors;
mod trajectory;

pub use contact::{
    ANCHOR_MARGIN, CONTACT_REFINEMENT, CONTACT_STEP, CollisionBody, ContactAnchors, ContactConfig,
    ContactReport, ContactStage, LinkShape, NEAR_MARGIN, NarrowPhase, OtherRobot, PlacedShapes,
    SideRimContact, contact_forces, contact_forces_at, contact_forces_from_anchors, contact_pieces,
    side_rim_contact,
};
pub use faults::Fault;
pub use paper::{PaperCycle, RV4F_START, paper_cycle, paper_intruder};
pub use perturb::{Perturbation, perturbed};
pub use plant::{ExternalForces, Integrator, Plant, PlantConfig};
pub use scenario::{
    DEFAULT_PERIOD, EstimatorChoice, Intruder, JointReference, RV4F_CYCLE, Record, Scenario,
    Simulation, StepStatus, Tracking, joint_reference, physical_model_source, run,
};
pub use sensors::{SensorConfig, Sensors};

/// The collision library whose shapes and queries the contact API takes (`LinkShape::shape`,
/// `NarrowPhase::contact`, `side_rim_contact`'s cylinders).
pub use parry3d_f64;
// The types a `Scenario` mentions, so that a user needs no other rac crate to build one.
pub use rac_control::{BoundaryLayer, Law, RobustGains, StateEstimate, SuitedSpec};
pub use rac_dynamics::TaskSpaceConfig;
pub use rac_estimation::{PaperEstimatorConfig, PhysicalEstimatorConfig, PhysicalMode};
pub use rac_kinematics::{FrameId, Inertia, Model, Se3, nalgebra};
pub use trajectory::{
    CartesianPath, FourierTrajectory, JointQuintic, Segment, inverse_kinematics, quintic,
};

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Invalid scenario settings.
    #[error("configuration: {0}")]
    Config(String),
    /// The run left the physical envelope.
    #[error("diverged: {0}")]
    Diverged(String),
    /// IK did not reach the pose.
    #[error("inverse kinematics: pose unreachable (residual {error:.3e})")]
    Unreachable {
        /// Final residual norm.
        error: f64,
    },
    /// Kinematics.
    #[error(transparent)]
    Kinematics(#[from] rac_kinematics::Error),
    /// Dynamics.
    #[error(transparent)]
    Dynamics(#[from] rac_dynamics::Error),
    /// Control.
    #[error(transparent)]
    Control(#[from] rac_control::Error),
    /// Estimation.
    #[error(transparent)]
    Estimation(#[from] rac_estimation::Error),
}
