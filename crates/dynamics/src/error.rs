//! The error type of rac-dynamics.

/// Errors of the checked dynamics entry points.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A kinematic error (wrong length, NaN input, unknown frame, unphysical inertia…).
    #[error(transparent)]
    Kinematics(#[from] rac_kinematics::Error),
    /// The mass matrix is not positive definite (a massless subtree without armature).
    #[error("mass matrix is not positive definite: pivot of joint `{joint}` is {pivot:e}")]
    MassMatrixNotPositive {
        /// The joint whose pivot vanished.
        joint: String,
        /// The pivot value.
        pivot: f64,
    },
    /// The task frame is fixed to the base, so it has no task space.
    #[error("frame `{0}` is fixed to the base: it has no task-space dynamics")]
    FrameOnBase(String),
    /// A configuration value is invalid (names the field).
    #[error("configuration: `{field}` = {value} {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A result left the finite numbers although the inputs were finite (inputs far beyond
    /// anything physical, e.g. a velocity of 1e160).
    #[error("{what}: the result is not finite (inputs far beyond physical values?)")]
    NonFiniteResult {
        /// The algorithm.
        what: &'static str,
    },
    /// A parameter vector does not describe physical bodies.
    #[error("inertial parameters of body {body} (joint `{joint}`): {source}")]
    Parameters {
        /// Body index.
        body: usize,
        /// Its joint.
        joint: String,
        /// The underlying check.
        #[source]
        source: rac_kinematics::Error,
    },
}

/// Whether every entry of `x` is finite, in one pass without an early exit (which
/// vectorises; `all` stops at the first failure and stays scalar). Outputs are almost
/// always finite, so the early exit buys nothing.
pub(crate) fn all_finite(x: &[f64]) -> bool {
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// `Err(NonFiniteResult)` when an output is not finite (finite inputs far beyond physics).
pub(crate) fn finite_result(what: &'static str, x: &[f64]) -> Result<(), Error> {
    if all_finite(x) {
        Ok(())
    } else {
        Err(Error::NonFiniteResult { what })
    }
}
