//! Errors for bad user input: every one names the offending field.

use std::fmt;

/// A refused input value. `field` is a dotted path such as `quadrotor.h_min`
/// or `targets.positions[3]`; `message` says what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted path of the offending field.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl ConfigError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }

    /// The same error with `prefix.` put in front of the field path.
    pub fn within(mut self, prefix: &str) -> Self {
        if self.field.is_empty() {
            self.field = prefix.to_string();
        } else if !prefix.is_empty() {
            self.field = format!("{prefix}.{}", self.field);
        }
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

/// Checks that `value` is finite.
///
/// # Errors
/// A [`ConfigError`] naming `field` when `value` is NaN or infinite.
pub fn finite(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::new(field, format!("must be a finite number, got {value}")))
    }
}

/// [`finite`] with a field name built only when the check fails (for
/// checks in loops over many values).
///
/// # Errors
/// A [`ConfigError`] naming `field()` when `value` is NaN or infinite.
#[inline]
pub fn finite_lazy(field: impl FnOnce() -> String, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() { Ok(value) } else { finite(&field(), value) }
}

/// Checks that `value` is finite and strictly positive.
///
/// # Errors
/// A [`ConfigError`] naming `field` otherwise.
pub fn positive(field: &str, value: f64) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if value > 0.0 { Ok(value) } else { Err(ConfigError::new(field, format!("must be > 0, got {value}"))) }
}

/// Checks that `value` is finite and non-negative.
///
/// # Errors
/// A [`ConfigError`] naming `field` otherwise.
pub fn non_negative(field: &str, value: f64) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if value >= 0.0 { Ok(value) } else { Err(ConfigError::new(field, format!("must be >= 0, got {value}"))) }
}
