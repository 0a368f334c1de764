//! The one error type of the core. Every failure is a bad argument: the binding layer turns it
//! into a Python `ValueError` whose message starts with the argument's name.

use std::fmt;

/// A rejected argument, with the argument's name and what was wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoreError {
    pub arg: String,
    pub msg: String,
}

impl CoreError {
    pub fn new(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        CoreError {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.arg, self.msg)
    }
}

impl std::error::Error for CoreError {}

pub type Result<T> = std::result::Result<T, CoreError>;

/// Rejects NaN and infinities, which would silently poison the table.
pub fn check_finite(arg: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(CoreError::new(
            arg,
            format!("must be finite, got {} at position {}", values[i], i),
        )),
    }
}

/// Checks that a flat row-major buffer holds whole rows of `width` values.
pub fn check_rows(arg: &str, values: &[f64], width: usize) -> Result<usize> {
    if width == 0 || !values.len().is_multiple_of(width) {
        return Err(CoreError::new(
            arg,
            format!(
                "expected rows of length {}, got {} values",
                width,
                values.len()
            ),
        ));
    }
    Ok(values.len() / width)
}
