//! Bindings of `tillvib::profile::soil` (docs/model.md §3.8): `_core.SoilVariability`,
//! the soil that varies along the row, and the linear model's soil part of the
//! analytic σ.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use tillvib::mechanism::SpectralVariance;
use tillvib::profile::SoilVariability;
use tillvib::profile::soil::NODES_PER_LENGTH;

use crate::errors::IntoPyResult;
use crate::mechanism::{flag, integer, number};

/// Soil that varies along the row: a unit-mean lognormal factor of coefficient of
/// variation `cv` and exponential correlation length `correlation_length` (m) on the
/// working body's soil reaction (vertical force and draft) and, with `rollers`, on each
/// roller's contact stiffness (docs/model.md §3.8).
#[pyclass(frozen, eq, name = "SoilVariability", module = "tillvib._core")]
#[derive(Debug, Clone, PartialEq)]
pub struct PySoilVariability {
    pub inner: SoilVariability,
}

#[pymethods]
impl PySoilVariability {
    #[new]
    #[pyo3(signature = (cv, correlation_length, rollers = None, lateral_correlation_length = None))]
    fn new(
        cv: &Bound<'_, PyAny>,
        correlation_length: &Bound<'_, PyAny>,
        rollers: Option<&Bound<'_, PyAny>>,
        lateral_correlation_length: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cv = number("soil.cv", cv)?;
        let correlation_length = number("soil.correlation_length", correlation_length)?;
        let rollers = rollers.map_or(Ok(false), |r| flag("soil.rollers", r))?;
        let mut inner = SoilVariability::new(cv, correlation_length, rollers).py()?;
        if let Some(l) = lateral_correlation_length {
            let l = number("soil.lateral_correlation_length", l)?;
            inner = inner.with_lateral_correlation_length(l).py()?;
        }
        Ok(PySoilVariability { inner })
    }

    /// Coefficient of variation of the factor.
    #[getter]
    fn cv(&self) -> f64 {
        self.inner.cv
    }

    /// Correlation length L of g, m.
    #[getter]
    fn correlation_length(&self) -> f64 {
        self.inner.correlation_length
    }

    /// Whether the factor also multiplies the rollers' contact stiffness.
    #[getter]
    fn rollers(&self) -> bool {
        self.inner.rollers
    }

    /// The correlation length across the row L_y, m: the correlation length along it
    /// unless given; 0 for independent tracks, inf for the same soil on every track.
    #[getter]
    fn lateral_correlation_length(&self) -> f64 {
        self.inner.lateral_correlation_length()
    }

    /// s² = ln(1 + CV²), the variance of g = ln f + s²/2.
    #[getter]
    fn log_variance(&self) -> f64 {
        self.inner.log_variance()
    }

    /// The grid spacing d = L/32 of the process, m.
    #[getter]
    fn spacing(&self) -> f64 {
        self.inner.spacing()
    }

    /// The exact two-sided spectrum of the interpolated g at angular wavenumbers
    /// `omega` (rad/m), any shape.
    fn psd<'py>(&self, py: Python<'py>, omega: PyReadonlyArrayDyn<'py, f64>) -> Bound<'py, PyArrayDyn<f64>> {
        omega.as_array().mapv(|w| self.inner.psd(w)).into_pyarray(py)
    }

    /// The continuous exponential spectrum 2 s² L / (1 + (ωL)²) it tends to.
    fn continuous_psd<'py>(
        &self,
        py: Python<'py>,
        omega: PyReadonlyArrayDyn<'py, f64>,
    ) -> Bound<'py, PyArrayDyn<f64>> {
        omega.as_array().mapv(|w| self.inner.continuous_psd(w)).into_pyarray(py)
    }

    /// The factor f (`factor` true) or g (false) of run `run` of `seed` at X = i·dx,
    /// i < `samples`: the numbers a simulation's run reads.
    #[pyo3(signature = (seed, run, dx, samples, factor = None))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        seed: &Bound<'py, PyAny>,
        run: &Bound<'py, PyAny>,
        dx: &Bound<'py, PyAny>,
        samples: &Bound<'py, PyAny>,
        factor: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (seed, run, dx, samples, factor) = read_args(seed, run, dx, samples, factor)?;
        let v = py.detach(|| self.inner.sample(seed, run, dx, samples, factor)).py()?;
        Ok(v.into_pyarray(py))
    }

    /// The factor f (`factor` true) or g (false) of run `run` of `seed` along tracks at
    /// lateral positions `positions` (m): one row of `samples` values at X = i·dx per
    /// position, the same bits whatever the other positions; `modes` random lateral
    /// wavenumbers per run build it (default 16; docs/model.md §3.9).
    #[pyo3(signature = (seed, run, dx, samples, positions, factor = None, modes = None))]
    #[allow(clippy::too_many_arguments)]
    fn sample_tracks<'py>(
        &self,
        py: Python<'py>,
        seed: &Bound<'py, PyAny>,
        run: &Bound<'py, PyAny>,
        dx: &Bound<'py, PyAny>,
        samples: &Bound<'py, PyAny>,
        positions: Vec<f64>,
        factor: Option<&Bound<'py, PyAny>>,
        modes: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (seed, run, dx, samples, factor) = read_args(seed, run, dx, samples, factor)?;
        let default = tillvib::profile::lateral::DEFAULT_DIRECTIONS as u64;
        let modes = modes.map_or(Ok(default), |m| integer("modes", m, u32::MAX as u64))? as usize;
        let work = || self.inner.sample_tracks(seed, run, dx, samples, &positions, modes, factor);
        let v = py.detach(work).py()?;
        crate::profile::rows_array(py, positions.len(), samples, v)
    }

    fn __repr__(&self) -> String {
        repr(&self.inner)
    }
}

/// The arguments of a read of the soil (`sample`, `sample_tracks`), checked and named:
/// (seed, run, dx, samples, factor), `factor` true unless given.
fn read_args(
    seed: &Bound<'_, PyAny>,
    run: &Bound<'_, PyAny>,
    dx: &Bound<'_, PyAny>,
    samples: &Bound<'_, PyAny>,
    factor: Option<&Bound<'_, PyAny>>,
) -> PyResult<(u64, u64, f64, usize, bool)> {
    Ok((
        integer("seed", seed, u64::MAX)?,
        integer("run", run, u64::MAX)?,
        number("dx", dx)?,
        integer("samples", samples, usize::MAX as u64)? as usize,
        factor.map_or(Ok(true), |f| flag("factor", f))?,
    ))
}

/// `SoilVariability(...)` as Python spells it (also in a field's repr).
pub fn repr(s: &SoilVariability) -> String {
    let rollers = if s.rollers { "True" } else { "False" };
    let lateral = s.lateral.map_or(String::new(), |l| format!(", lateral_correlation_length={l}"));
    format!(
        "SoilVariability(cv={}, correlation_length={}, rollers={rollers}{lateral})",
        s.cv, s.correlation_length
    )
}

/// The sum of two independent inputs' spectral variances (the surface's and the soil's).
pub fn combined(a: &SpectralVariance, b: &SpectralVariance) -> SpectralVariance {
    SpectralVariance {
        depth: a.depth + b.depth,
        roller_force: [a.roller_force[0] + b.roller_force[0], a.roller_force[1] + b.roller_force[1]],
        roller_load: a.roller_load,
        nodes: a.nodes.max(b.nodes),
        pieces: a.pieces + b.pieces,
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySoilVariability>()?;
    m.add("SOIL_NODES_PER_LENGTH", NODES_PER_LENGTH)?;
    Ok(())
}
