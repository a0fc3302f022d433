//! The error type of rac-estimation (configuration and dimension errors).

/// Errors at the estimator boundaries.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is out of its domain.
    #[error("configuration: `{field}` = {value} ({reason})")]
    Config {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// An argument has the wrong size.
    #[error("`{what}` has size {got}, expected {expected}")]
    Dimension {
        /// The argument.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// A dynamics error (wrong model, frame…).
    #[error(transparent)]
    Dynamics(#[from] rac_dynamics::Error),
}

pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            field,
            value,
            reason: "must be finite and > 0",
        })
    }
}

pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::Config {
            field,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Whether every entry of `x` is finite, in one pass without an early exit (which
/// vectorises; `all` stops at the first failure and stays scalar). Samples are almost
/// always finite, so the early exit buys nothing.
pub(crate) fn all_finite(x: &[f64]) -> bool {
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}
