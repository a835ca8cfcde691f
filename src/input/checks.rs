//! The one set of range checks. Each names the field it checks; [`FieldError::in_file`] adds the
//! file when the value came from one. Layers that validate values not tied to a file (the
//! simulator's options, say) report [`FieldError`]s and their callers add the file.

use super::InputError;
use std::path::Path;
use thiserror::Error;

/// An invalid value, naming the field (relative to its object) and what is expected.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// Field name, e.g. `controller_period_s`.
    pub field: String,
    /// What is wrong and what is expected.
    pub message: String,
}

impl FieldError {
    /// An error about `field`.
    pub fn new(field: &str, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error as an [`InputError`] about `file`.
    pub fn in_file(self, file: &Path) -> InputError {
        InputError::new(file, Some(&self.field), self.message)
    }

    /// The same error as an [`InputError`] about `file`, the field under `prefix`
    /// (`{prefix}.{field}`).
    pub fn in_object(self, file: &Path, prefix: &str) -> InputError {
        InputError::new(file, Some(&format!("{prefix}.{}", self.field)), self.message)
    }
}

/// A finite number.
pub fn finite(field: &str, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("expected a finite number, got {v}")))
    }
}

/// A finite number > 0.
pub fn positive(field: &str, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("expected a finite number > 0, got {v}")))
    }
}

/// A finite number ≥ 0.
pub fn non_negative(field: &str, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("expected a finite number ≥ 0, got {v}")))
    }
}

/// Whether `v` is a valid compensator gain H0: finite and ≥ 0 (m/N).
pub fn is_h0(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

/// A compensator gain H0 (m/N): finite and ≥ 0.
pub fn h0_m_per_n(field: &str, v: f64) -> Result<f64, FieldError> {
    if is_h0(v) {
        Ok(v)
    } else {
        Err(FieldError::new(
            field,
            format!("expected a compensator gain H0 ≥ 0 in m/N, got {v:e}"),
        ))
    }
}
