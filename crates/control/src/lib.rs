//! # rac-control
//!
//! The paper's Section 3 as a controller library a 1 kHz loop can call: the boundary-layer
//! saturation (Eq. 28), task-space references and SO(3) pose errors, the robust adaptive law
//! (Eqs. 8–11, 14) with `M̂, Ĉ, Ĝ` from a source the caller chooses ([`ModelSource`]), the
//! baselines (task-space PD with the same feedback, computed torque, joint PD), actuator
//! limits, graceful singularity handling and a safe output on bad measurements; and the
//! exact analysis of the sampled loop ([`sampled`]) the gains are derived from.
//!
//! ```
//! use rac_control::kinematics::{Data, forward_kinematics};
//! use rac_control::{
//!     ControllerConfig, Law, Model, ModelSource, RobustGains, TaskController, TaskReference,
//!     TaskSpaceConfig,
//! };
//!
//! let model = Model::from_urdf_path(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rv4f.urdf"))?;
//! let tcp = model.frame_id("tcp")?;
//! let cfg = ControllerConfig { law: Law::RobustAdaptive(RobustGains::paper()), task: TaskSpaceConfig::default(), torque_limits: true, state: Default::default() };
//! let mut ctl = TaskController::new(&model, tcp, cfg)?;
//! let q = [0.0, 0.3, 1.5, 0.0, 0.9, 0.0];
//! let mut kin = Data::new(&model);
//! forward_kinematics(&model, &mut kin, &q)?;
//! let hold = TaskReference::hold(*kin.world_from_frame(tcp));
//! let tau = ctl.step(&q, &[0.0; 6], &hold, ModelSource::Nominal)?.clone();
//! // At the reference and at rest, the law is pure gravity compensation.
//! assert!(ctl.diagnostics().s.norm() < 1e-12 && tau.iter().all(|t| t.is_finite()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod controller;
mod error;
mod gains;
mod pose;
pub mod sampled;

pub use controller::{
    ControllerConfig, Diagnostics, JointComputedTorque, JointPd, Law, ModelSource, OBSERVER_STEP,
    StateEstimate, TaskController,
};
pub use error::Error;
pub use gains::{BoundaryLayer, FeedbackGain, RobustGains, SuitedReport, SuitedSpec};
pub use pose::{TaskReference, pose_error, rotation_vector_near, so3_log};
// What this API mentions from the crates below it, so a user of this crate alone names them
// from here (`kinematics::Data` for forward kinematics of the controller's model).
pub use rac_dynamics::{TaskSpace, TaskSpaceConfig, TaskSpaceModel};
pub use rac_kinematics::{self as kinematics, FrameId, Inertia, Model, Se3, nalgebra};

/// `sgn(x)`: −1, 0 or 1.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The boundary-layer saturation of Eq. 28: `x` inside `(−1, 1)`, `sgn(x)` outside.
#[inline]
pub fn sat(x: f64) -> f64 {
    if x.abs() < 1.0 { x } else { sgn(x) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn sat_and_sgn() {
        assert_eq!(super::sat(0.5), 0.5);
        assert_eq!(super::sat(-3.0), -1.0);
        assert_eq!(super::sat(1.0), 1.0);
        assert_eq!(super::sgn(0.0), 0.0);
        assert_eq!(super::sgn(-2.0), -1.0);
        // NaN is neither inside nor outside the layer: sgn(NaN) = 0. The controller rejects
        // non-finite inputs before this point anyway.
        assert_eq!(super::sat(f64::NAN), 0.0);
    }
}
