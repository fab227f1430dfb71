//! PyO3 bindings of the tillvib core: the `tillvib._core` extension module.
//!
//! Thin by design: each area file converts Python values to core types, calls the
//! core (releasing the GIL around heavy work), and converts back. Core errors become
//! the exceptions defined in `errors.rs`; no panic is allowed to reach Python.

mod engine;
mod errors;
mod expectation;
mod linear;
mod mechanism;
mod paper;
mod profile;
mod soil;

use pyo3::prelude::*;

/// The extension module. Each area registers its own functions and classes.
#[pymodule]
mod _core {
    use super::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        errors::register(m)?;
        paper::register(m)?;
        mechanism::register(m)?;
        linear::register(m)?;
        profile::register(m)?;
        soil::register(m)?;
        engine::register(m)?;
        expectation::register(m)?;
        Ok(())
    }
}
