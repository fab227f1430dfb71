//! The Python exception hierarchy and the mapping from core errors to it.
//!
//! ```text
//! TillvibError (Exception)
//! ├── ParameterError                     invalid, unknown or missing inputs
//! ├── UnstableError                      no stable static position, no equilibrium
//! ├── IntegrationError                   step too large, diverged run
//! └── ConvergenceError                   an iteration that did not converge
//! ```
//!
//! Every exception carries its facts as attributes, so that no caller parses a
//! message back: `parameter`, `value` (the offending value as shown), `fix`, `path`
//! and `line` (for configuration files) on every `TillvibError`, and `run`, `time`,
//! `safe_dt` on an `IntegrationError`. An attribute that does not apply is `None`
//! (the class attribute); `tillvib.errors` builds the same exceptions from Python.

use pyo3::IntoPyObjectExt;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use tillvib::Error;

create_exception!(_core, TillvibError, PyException, "Base class of every tillvib error.");
create_exception!(
    _core,
    ParameterError,
    TillvibError,
    "An input is invalid, unknown or missing; the message names it, its value and the fix."
);
create_exception!(
    _core,
    UnstableError,
    TillvibError,
    "The system has no stable static position or no static equilibrium."
);
create_exception!(
    _core,
    IntegrationError,
    TillvibError,
    "A time integration cannot proceed: a step too large, or a diverging run."
);
create_exception!(
    _core,
    ConvergenceError,
    TillvibError,
    "An iterative computation (equilibrium, identification) did not converge."
);

/// The attributes every `TillvibError` has (`None` unless set).
pub const ERROR_ATTRIBUTES: [&str; 5] = ["parameter", "value", "fix", "path", "line"];
/// The attributes an `IntegrationError` adds.
pub const INTEGRATION_ATTRIBUTES: [&str; 3] = ["run", "time", "safe_dt"];

/// Converts a core error into the matching Python exception, its facts as attributes.
pub fn to_py(err: Error) -> PyErr {
    let msg = err.to_string();
    Python::attach(|py| {
        let (exc, attrs): (PyErr, Vec<(&str, Py<PyAny>)>) = match err {
            Error::InvalidParameter { name, value, expected } => (
                ParameterError::new_err(msg),
                vec![
                    ("parameter", object(py, name)),
                    ("value", object(py, value)),
                    ("fix", object(py, expected)),
                ],
            ),
            Error::UnknownParameter { name, known } => (
                ParameterError::new_err(msg),
                vec![
                    ("parameter", object(py, name)),
                    ("fix", object(py, format!("known parameters: {known}"))),
                ],
            ),
            Error::MissingParameter { name, hint } => (
                ParameterError::new_err(msg),
                vec![("parameter", object(py, name)), ("fix", object(py, hint))],
            ),
            Error::StaticallyUnstable { .. } | Error::NoEquilibrium { .. } => {
                (UnstableError::new_err(msg), vec![])
            }
            Error::StepTooLarge { dt, safe_dt, .. } => (
                IntegrationError::new_err(msg),
                vec![
                    ("parameter", object(py, "dt")),
                    ("value", object(py, dt.to_string())),
                    ("fix", object(py, format!("use dt <= {safe_dt} s"))),
                    ("safe_dt", object(py, safe_dt)),
                ],
            ),
            Error::Diverged { run, time, .. } => {
                (IntegrationError::new_err(msg), vec![("run", object(py, run)), ("time", object(py, time))])
            }
            Error::LeftDomain { run, time, .. } => {
                (IntegrationError::new_err(msg), vec![("run", object(py, run)), ("time", object(py, time))])
            }
            Error::StepOutgrown { run, dt, safe_dt, .. } => (
                IntegrationError::new_err(msg),
                vec![
                    ("run", object(py, run)),
                    ("parameter", object(py, "dt")),
                    ("value", object(py, dt.to_string())),
                    ("safe_dt", object(py, safe_dt)),
                ],
            ),
            Error::NotConverged { .. } => (ConvergenceError::new_err(msg), vec![]),
            Error::TooLarge { name, value, bytes, budget, what } => {
                let fix = format!(
                    "needs {} for {what}, over the memory budget of {}",
                    tillvib::budget::human(bytes),
                    tillvib::budget::human(budget as f64)
                );
                (
                    ParameterError::new_err(msg),
                    vec![
                        ("parameter", object(py, name)),
                        ("value", object(py, value)),
                        ("fix", object(py, fix)),
                    ],
                )
            }
            _ => (TillvibError::new_err(msg), vec![]),
        };
        let instance = exc.value(py);
        for (name, value) in attrs {
            // Setting an attribute on a fresh exception instance cannot fail; if it
            // did, the exception would still carry its message.
            let _ = instance.setattr(name, value);
        }
        exc
    })
}

fn object<'py, T: IntoPyObject<'py>>(py: Python<'py>, value: T) -> Py<PyAny> {
    value.into_bound_py_any(py).map(Bound::unbind).unwrap_or_else(|_| py.None())
}

/// `?`-friendly conversion of a core result.
pub trait IntoPyResult<T> {
    /// Maps the core error into a Python exception.
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for tillvib::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// The memory budget in bytes (`tillvib::budget`): what any single call may allocate.
#[pyfunction]
fn memory_budget() -> u64 {
    tillvib::budget::memory_budget()
}

/// Refuses an estimated allocation of `bytes` over the memory budget with a
/// `ParameterError` naming `parameter` = `value` and saying what it is for.
#[pyfunction]
fn check_memory(parameter: &str, value: &Bound<'_, PyAny>, bytes: f64, what: &str) -> PyResult<()> {
    let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    tillvib::budget::check(parameter, shown, bytes, what).py()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(memory_budget, m)?)?;
    m.add_function(wrap_pyfunction!(check_memory, m)?)?;
    let py = m.py();
    let base = py.get_type::<TillvibError>();
    for name in ERROR_ATTRIBUTES {
        base.setattr(name, py.None())?;
    }
    let integration = py.get_type::<IntegrationError>();
    for name in INTEGRATION_ATTRIBUTES {
        integration.setattr(name, py.None())?;
    }
    m.add("TillvibError", base)?;
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("UnstableError", py.get_type::<UnstableError>())?;
    m.add("IntegrationError", integration)?;
    m.add("ConvergenceError", py.get_type::<ConvergenceError>())?;
    Ok(())
}
