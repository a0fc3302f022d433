//! The error type of the controllers and gain derivations.

/// Errors of the controllers.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A measurement or reference is NaN or infinite. The controller's output then holds the
    /// safe torque (gravity hold when `q` is finite, else zero).
    #[error("non-finite {what}: the output is the safe torque ({fallback})")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// `gravity hold` or `zero`.
        fallback: &'static str,
    },
    /// A measurement is finite but physically implausible (a joint far outside its range,
    /// a speed far past its limit). The output holds the safe torque.
    #[error("implausible {what}: the output is the safe torque ({fallback})")]
    Implausible {
        /// Which input, and why.
        what: &'static str,
        /// `gravity hold`, `gravity hold at the last valid q` or `zero`.
        fallback: &'static str,
    },
    /// A vector has the wrong length. The output holds the safe torque (gravity hold at the
    /// last valid configuration, or zero).
    #[error("`{what}` has length {got}, expected {expected}")]
    Dimension {
        /// The argument.
        what: &'static str,
        /// Expected.
        expected: usize,
        /// Given.
        got: usize,
    },
    /// A dynamics error (unknown frame, frame on the base…).
    #[error(transparent)]
    Dynamics(#[from] rac_dynamics::Error),
    /// A configuration value is invalid.
    #[error("configuration: {0}")]
    Config(String),
}
