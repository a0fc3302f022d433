//! The error type of the experiment library.

/// Errors of the experiment library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An experiment specification is invalid (names the field).
    #[error("experiment spec: {0}")]
    Spec(String),
    /// The simulator refused the scenario or failed.
    #[error(transparent)]
    Sim(#[from] rac_sim::Error),
    /// A controller or gain derivation failed.
    #[error(transparent)]
    Control(#[from] rac_control::Error),
    /// An estimator configuration was refused.
    #[error(transparent)]
    Estimation(#[from] rac_estimation::Error),
    /// Dynamics.
    #[error(transparent)]
    Dynamics(#[from] rac_dynamics::Error),
    /// Kinematics (model loading, frames).
    #[error(transparent)]
    Kinematics(#[from] rac_kinematics::Error),
}
