//! The one error type of the core. The Python binding maps each variant onto the
//! exception tree of `demcfd.errors` (`InputError`, `TimeStepError`, `StabilityError`).

use thiserror::Error;

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DemError {
    /// A user-supplied value is outside its allowed range. `field` names it as the user
    /// wrote it (`"radius"`, `"materials[1].restitution"`), `allowed` states the range.
    #[error("invalid {field}: {problem} (allowed: {allowed})")]
    InvalidInput {
        field: String,
        problem: String,
        allowed: String,
    },
    /// The requested time step exceeds the stability limit of the contact law.
    #[error(
        "time step {dt:.4e} s exceeds the stability limit {critical:.4e} s of the contact law \
         ({detail}); contact time t_c = {contact_time:.4e} s, use dt <= t_c/20 = {recommended:.4e} s"
    )]
    TimeStepTooLarge {
        dt: f64,
        critical: f64,
        contact_time: f64,
        recommended: f64,
        detail: String,
    },
    /// A run went unstable: a non-finite value appeared at `stage` of `step`.
    #[error("simulation unstable at step {step}, stage '{stage}': {detail}")]
    Unstable {
        step: u64,
        stage: &'static str,
        detail: String,
    },
}

impl DemError {
    /// Shorthand for [`DemError::InvalidInput`].
    pub fn invalid(field: impl Into<String>, problem: impl Into<String>, allowed: impl Into<String>) -> Self {
        DemError::InvalidInput {
            field: field.into(),
            problem: problem.into(),
            allowed: allowed.into(),
        }
    }
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, DemError>;

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DemError::invalid(field, format!("got {value}"), "finite and > 0"))
    }
}

/// Checks that `value` is finite and `>= 0`.
pub fn require_non_negative(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(DemError::invalid(field, format!("got {value}"), "finite and >= 0"))
    }
}

/// Checks that every component of a vector is finite.
pub fn require_finite3(field: &str, value: [f64; 3]) -> Result<()> {
    if value.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(DemError::invalid(field, format!("got {value:?}"), "finite components"))
    }
}
