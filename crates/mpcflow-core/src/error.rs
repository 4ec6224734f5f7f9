//! The one error type of the core. Every variant names what was wrong and what would be valid, so
//! the bindings can pass the message on unchanged (each variant maps to its own Python exception).

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A parameter outside its valid range: `name`, the value given, and what is valid.
    #[error("invalid parameter {name} = {value}: {valid}")]
    InvalidParameter {
        name: &'static str,
        value: String,
        valid: String,
    },
    /// An array or state of the wrong shape or content.
    #[error("invalid state: {0}")]
    InvalidState(String),
    /// A step produced a non-finite number.
    #[error("non-finite value at step {step}: {what}")]
    NonFinite { step: u64, what: String },
    /// A step refused before anything moved: the state it starts from lies far beyond the stable
    /// range of the time step (finite numbers, but a step would not be meaningful).
    #[error("step {step} refused, the state is left as it was: {what}")]
    Unstable { step: u64, what: String },
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// The error with the step it happened in: the passes report step 0, the caller knows the step.
    pub fn at_step(self, step: u64) -> Self {
        match self {
            Error::NonFinite { what, .. } => Error::NonFinite { step, what },
            Error::Unstable { what, .. } => Error::Unstable { step, what },
            other => other,
        }
    }
}

/// Shorthand for [`Error::InvalidParameter`].
///
/// A number given as `value` keeps its shortest round-trip form, in exponent notation at the
/// extremes (1e-300 rather than three hundred zeros).
pub fn invalid(name: &'static str, value: impl ToString, valid: impl ToString) -> Error {
    let value = value.to_string();
    let value = match value.parse::<f64>() {
        Ok(x) if x.is_finite() && value.len() > 20 => format!("{x:?}"),
        _ => value,
    };
    Error::InvalidParameter {
        name,
        value,
        valid: valid.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extreme_numbers_are_shown_in_exponent_form_and_others_as_given() {
        let shown = |v: f64| match invalid("x", v, "") {
            Error::InvalidParameter { value, .. } => value,
            _ => unreachable!(),
        };
        assert_eq!(shown(1e-300), "1e-300");
        assert_eq!(shown(2.5e22), "2.5e22");
        assert_eq!(shown(0.25), "0.25");
        assert_eq!(shown(-3.0), "-3");
        assert_eq!(shown(f64::NAN), "NaN");
        let text = match invalid("mode", "sideways", "free") {
            Error::InvalidParameter { value, .. } => value,
            _ => unreachable!(),
        };
        assert_eq!(text, "sideways");
    }
}
