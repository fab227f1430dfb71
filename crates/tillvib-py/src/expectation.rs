//! Bindings of `tillvib::engine::expectation`: the expectations of a simulation's
//! control statistics (`Simulation.control_expectations()`), as a frozen object.

use pyo3::prelude::*;
use tillvib::engine::ControlExpectations;

/// The exact expectations of a run's control statistics — the linear model's run
/// statistics over the same heights — under the field's own profile process, and bounds
/// on their errors (docs/model.md §4.9).
#[pyclass(name = "ControlExpectations", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PyControlExpectations {
    pub inner: ControlExpectations,
}

#[pymethods]
impl PyControlExpectations {
    /// E of the run's counted mean square of the linear Δh, m².
    #[getter]
    fn mean_square(&self) -> f64 {
        self.inner.mean_square
    }
    /// E of the counted time fraction |Δh_lin| > tolerance.
    #[getter]
    fn exceedance_fraction(&self) -> f64 {
        self.inner.exceedance_fraction
    }
    /// E of the counted time fraction with a linear roller force not positive (front, rear).
    #[getter]
    fn liftoff_fraction(&self) -> (f64, f64) {
        (self.inner.liftoff_fraction[0], self.inner.liftoff_fraction[1])
    }
    /// Bound on |computed − exact| of `mean_square`, m² .
    #[getter]
    fn mean_square_bound(&self) -> f64 {
        self.inner.mean_square_bound
    }
    /// Bound on |computed − exact| of each fraction .
    #[getter]
    fn fraction_bound(&self) -> f64 {
        self.inner.fraction_bound
    }
    fn __repr__(&self) -> String {
        let e = &self.inner;
        format!(
            "ControlExpectations(mean_square={:e}, exceedance_fraction={:e}, liftoff_fraction=({:e}, {:e}))",
            e.mean_square, e.exceedance_fraction, e.liftoff_fraction[0], e.liftoff_fraction[1]
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyControlExpectations>()?;
    Ok(())
}
