//! # rac-estimation
//!
//! Online parameter estimation after the paper's Section 4 (Eqs. 18–26), made stable and
//! honest: the pre-filter of Eq. 20 discretised exactly ([`PreFilter`]), normalised least
//! squares with forgetting, a covariance bound and projection ([`LeastSquares`], Eqs. 22–25),
//! the excitation level of Eq. 26 ([`ExcitationMonitor`]), the paper's 18-parameter per-axis
//! task-space estimator ([`PaperEstimator`]) and the physically grounded one on the joint
//! torque regressor ([`PhysicalEstimator`]), and Eq. 33's relative absolute error.
//!
//! Every estimator allocates at construction only, and every update returns its status
//! (rejected sample, frozen covariance, reset, projection, excitation).
//!
//! ```
//! use rac_estimation::nalgebra::DMatrix;
//! use rac_estimation::{LeastSquares, LeastSquaresConfig};
//!
//! // Identify y = 2 x + 1 from exciting samples.
//! let mut ls = LeastSquares::new(LeastSquaresConfig {
//!     dt: 1e-3, alpha: 0.0, forgetting: 0.0, gamma0: 1e3, rho_max: 1e4, reset_below: None,
//!     lower: vec![-10.0, -10.0], upper: vec![10.0, 10.0], initial: vec![0.0, 0.0],
//! })?;
//! let mut g = DMatrix::zeros(2, 1);
//! for k in 0..5000 {
//!     let x = (k as f64 * 0.01).sin();
//!     g[(0, 0)] = x;
//!     g[(1, 0)] = 1.0;
//!     ls.update(&g, &[2.0 * x + 1.0])?;
//! }
//! assert!((ls.estimate()[0] - 2.0).abs() < 1e-3 && (ls.estimate()[1] - 1.0).abs() < 1e-3);
//! # Ok::<(), rac_estimation::Error>(())
//! ```
//!
//! See the module docs of [`least_squares`] for the discretisation and the reading of Eq. 24.

/// `$f::<P>(args)` for the payload estimator's parameter counts `P = $p` (ten parameters, and
/// two friction parameters a joint for up to seven joints: 10, 12, …, 24), `None` for any
/// other: the kernels on fixed-size columns, which the compiler keeps in registers.
macro_rules! payload_sized {
    ($p:expr, $f:ident($($arg:expr),*)) => {
        match $p {
            10 => $f::<10>($($arg),*),
            12 => $f::<12>($($arg),*),
            14 => $f::<14>($($arg),*),
            16 => $f::<16>($($arg),*),
            18 => $f::<18>($($arg),*),
            20 => $f::<20>($($arg),*),
            22 => $f::<22>($($arg),*),
            24 => $f::<24>($($arg),*),
            _ => None,
        }
    };
}

mod eigen3;
mod error;
mod excitation;
mod filter;
pub mod least_squares;
mod paper;
mod physical;

pub use error::Error;
pub use excitation::ExcitationMonitor;
pub use filter::PreFilter;
pub use least_squares::{LeastSquares, LeastSquaresConfig, UpdateStatus};
pub use paper::{
    EstimatorStatus, MAX_TASK_FORCE, MAX_TASK_SPEED, PaperEstimator, PaperEstimatorConfig,
};
// What this API mentions from the crates below it, so a user of this crate alone names them
// from here.
pub use physical::{
    PhysicalEstimator, PhysicalEstimatorConfig, PhysicalMode, WrenchEstimate, physical_inertia,
    relative_absolute_error,
};
pub use rac_dynamics::TaskSpaceModel;
pub use rac_kinematics::{FrameId, Inertia, Model, nalgebra};
