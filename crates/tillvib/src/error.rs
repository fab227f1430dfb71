//! The one error type of the core. Every message says what was wrong, the value that
//! was given, and what to do instead; the Python bindings map each kind to a
//! `tillvib` exception.

use thiserror::Error as ThisError;

/// Everything that can go wrong in the tillvib core.
#[derive(Debug, Clone, PartialEq, ThisError)]
#[non_exhaustive]
pub enum Error {
    /// A parameter has a value outside its valid range (NaN, negative, zero, ...).
    #[error("parameter `{name}` = {value} is invalid: {expected}")]
    InvalidParameter {
        /// The parameter's name as the user spells it (docs/model.md names).
        name: String,
        /// The value given, formatted.
        value: String,
        /// What a valid value looks like, or how to fix it.
        expected: String,
    },
    /// A parameter name that tillvib does not know.
    #[error("unknown parameter `{name}`; known parameters: {known}")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// The accepted names, comma-separated.
        known: String,
    },
    /// A parameter that has no default and was not given.
    #[error("parameter `{name}` is required: {hint}")]
    MissingParameter {
        /// The missing parameter's name.
        name: String,
        /// Where a value can come from.
        hint: String,
    },
    /// The system has no stable static position (e.g. the paper's c ≤ 0).
    #[error("statically unstable: {detail}")]
    StaticallyUnstable {
        /// Which quantity shows it and its value.
        detail: String,
    },
    /// No static equilibrium could be found for the implement.
    #[error("no static equilibrium: {detail}")]
    NoEquilibrium {
        /// Why, and which parameter to change.
        detail: String,
    },
    /// A fixed time step is too large for stable, accurate integration.
    #[error("time step dt = {dt} s is too large: {reason}; use dt <= {safe_dt} s")]
    StepTooLarge {
        /// The step given.
        dt: f64,
        /// The largest step tillvib considers safe.
        safe_dt: f64,
        /// Which limit it breaks (fastest mode, profile spacing).
        reason: String,
    },
    /// A run produced a non-finite state.
    #[error("run {run} diverged at t = {time} s: {detail}")]
    Diverged {
        /// The run index within its campaign.
        run: u64,
        /// Simulation time at which the state first became non-finite, s.
        time: f64,
        /// What became non-finite.
        detail: String,
    },
    /// A nonlinear run left the model's domain (docs/model.md §4.7).
    #[error("run {run} left the model's domain at t = {time} s: {detail}")]
    LeftDomain {
        /// The run index within its campaign.
        run: u64,
        /// Simulation time of the first sample outside the domain, s.
        time: f64,
        /// Which quantity, its value and the bound.
        detail: String,
    },
    /// A run reached a state where its fixed RK4 step is no longer safe.
    #[error("run {run} outgrew its time step dt = {dt} s: {reason}; use dt <= {safe_dt} s")]
    StepOutgrown {
        /// The run index within its campaign.
        run: u64,
        /// The step used.
        dt: f64,
        /// A step that is safe for the stiffest state the run reached.
        safe_dt: f64,
        /// Which stiffness, reached where.
        reason: String,
    },
    /// An iterative computation did not converge.
    #[error("{what} did not converge: {detail}")]
    NotConverged {
        /// The computation (equilibrium, identification, ...).
        what: String,
        /// Iterations, residual, and what may help.
        detail: String,
    },
    /// A batch was stopped through its [`crate::engine::batch::Control`] (e.g. on
    /// Ctrl-C) before every run finished; its partial results are discarded.
    #[error("cancelled after {finished} of {total} runs; nothing was returned")]
    Cancelled {
        /// Runs that had finished when the batch stopped.
        finished: usize,
        /// Runs asked for.
        total: usize,
    },
    /// An input asks for more memory than the budget ([`crate::budget`]).
    #[error(
        "parameter `{name}` = {value} needs {} for {what}, over the memory budget of {} \
         (TILLVIB_MEMORY_BUDGET); ask for less at once (fewer runs, a shorter duration, \
         a coarser step or fewer recorded runs) or raise the budget",
        crate::budget::human(*bytes),
        crate::budget::human(*budget as f64)
    )]
    TooLarge {
        /// The input that decides the size.
        name: String,
        /// Its value, formatted.
        value: String,
        /// The estimated allocation, bytes.
        bytes: f64,
        /// The budget, bytes.
        budget: u64,
        /// What the memory is for.
        what: String,
    },
}

/// Result with the core's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidParameter`] for `name` = `value`, with the fix in `expected`.
    pub fn invalid(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter { name: name.into(), value: value.to_string(), expected: expected.into() }
    }
}

/// Checks that `value` is finite; names the parameter otherwise.
pub fn finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(Error::invalid(name, value, "must be a finite number")) }
}

/// Checks that `value` is finite and strictly positive.
pub fn positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(name, value, "must be a finite number greater than zero"))
    }
}

/// Checks that `value` is finite and not negative.
pub fn non_negative(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(name, value, "must be a finite number, zero or greater"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validators_name_the_parameter_and_value() {
        let e = positive("l_ab", -0.5).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `l_ab` = -0.5 is invalid: must be a finite number greater than zero"
        );
        assert!(finite("m", f64::NAN).unwrap_err().to_string().contains("NaN"));
        assert!(non_negative("c_h", 0.0).is_ok());
        assert!(non_negative("c_h", -1e-300).is_err());
        assert!(positive("m", f64::INFINITY).is_err());
    }
}
