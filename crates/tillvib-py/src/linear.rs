//! Bindings of the mechanism's results (docs/model.md §2.4, §2.8): the static
//! equilibrium, the exact linear model with its frequency responses, spectra and
//! spectral variances, its modes and the single-coordinate coefficients, each a frozen
//! class with typed getters. Python uses them as they are (no wrapper re-keys them).

use nalgebra::{Complex, DMatrix};
use numpy::ndarray::{Array2, ArrayD, IxDyn};
use numpy::{Complex64, IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::{PyComplex, PyTuple};
use tillvib::Error;
use tillvib::mechanism::{Equilibrium, Hitch, LinearModel, Mode, SpectralVariance, VARIANCE_RTOL};
use tillvib::profile::IsoSpectrum;

use crate::errors::{IntoPyResult, to_py};
use crate::profile::PyField;

fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn complex(c: Complex<f64>) -> Complex64 {
    Complex64::new(c.re, c.im)
}

/// The spectrum of a field, or an error naming the field if it has none.
fn spectrum(field: &PyField) -> PyResult<IsoSpectrum> {
    field.inner.spectrum().copied().ok_or_else(|| {
        to_py(Error::invalid(
            "field",
            "a measured profile",
            "the analytic response needs a spectral field: Field.iso8608(...) or Field.psd(...)",
        ))
    })
}

/// The HTML table of a result for a notebook: `tillvib.display.<renderer>(result)`.
/// Presentation is Python's (`python/tillvib/display.py`); a frozen class cannot be
/// given the method from Python, so its `_repr_html_` calls the renderer from here.
pub(crate) fn html(slf: &Bound<'_, PyAny>, renderer: &str) -> PyResult<String> {
    slf.py().import("tillvib.display")?.getattr(renderer)?.call1((slf,))?.extract()
}

/// `((name, unit), ...)` of a class's numeric getters: its `UNITS` class attribute,
/// what displays and exports label the figures with.
pub(crate) fn units<'py>(py: Python<'py>, pairs: &[(&str, &str)]) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, pairs.iter().map(|&(name, unit)| (name, unit)))
}

/// The nonlinear model evaluated at one state (docs/model.md §2.3).
#[pyclass(name = "Evaluation", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyEvaluation {
    pub qdd: [f64; 2],
    pub roller_force: [f64; 2],
    /// Working depth h_W = ξ_W − Z_W at this state, m.
    #[pyo3(get)]
    pub depth: f64,
    pub dof: usize,
}

#[pymethods]
impl PyEvaluation {
    /// Generalized accelerations q̈, rad/s² (one per coordinate).
    #[getter]
    fn qdd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.qdd[..self.dof])
    }
    /// Roller forces (front, rear), N: unilateral, never negative.
    #[getter]
    fn roller_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.roller_force)
    }
    fn __repr__(&self) -> String {
        format!(
            "Evaluation(qdd={:?}, roller_force={:?}, depth={})",
            &self.qdd[..self.dof],
            self.roller_force,
            self.depth
        )
    }
}

/// A static equilibrium (docs/model.md §2.4).
#[pyclass(name = "Equilibrium", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyEquilibrium {
    pub inner: Equilibrium,
    pub dof: usize,
}

#[pymethods]
impl PyEquilibrium {
    /// The unit of each numeric getter, as `((name, unit), ...)`.
    #[classattr]
    #[pyo3(name = "UNITS")]
    fn units(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        let pairs = [
            ("q", "rad"),
            ("roller_load", "N"),
            ("penetration", "m"),
            ("working_depth", "m"),
            ("residual", "1"),
        ];
        Ok(units(py, &pairs)?.unbind())
    }
    /// An HTML table for a notebook (`tillvib.display.equilibrium_html`).
    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        html(slf.as_any(), "equilibrium_html")
    }
    /// q* = (φ*, γ*) for a pin hitch or (φ*,) for a parallelogram, rad.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.q[..self.dof])
    }
    /// Static roller loads, front then rear, N.
    #[getter]
    fn roller_load<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_load)
    }
    /// Roller penetrations δ*, m (negative: clear of the soil).
    #[getter]
    fn penetration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.penetration)
    }
    /// Whether each roller touches the soil.
    #[getter]
    fn in_contact(&self) -> (bool, bool) {
        (self.inner.in_contact[0], self.inner.in_contact[1])
    }
    /// h_W* = ξ_W − Z_W*, m.
    #[getter]
    fn working_depth(&self) -> f64 {
        self.inner.working_depth
    }
    /// Largest generalized-force residual over m g l_ab.
    #[getter]
    fn residual(&self) -> f64 {
        self.inner.residual
    }
    /// Warnings, e.g. a lifted roller.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }
    fn __repr__(&self) -> String {
        let e = &self.inner;
        format!(
            "Equilibrium(q={:?}, roller_load=[{:.1}, {:.1}] N, working_depth={:.4} m, in_contact={:?})",
            &e.q[..self.dof],
            e.roller_load[0],
            e.roller_load[1],
            e.working_depth,
            e.in_contact
        )
    }
}

/// One mode of the linear model (docs/model.md §2.4).
#[pyclass(name = "Mode", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyMode {
    pub inner: Mode,
}

#[pymethods]
impl PyMode {
    /// The unit of each numeric getter, as `((name, unit), ...)`.
    #[classattr]
    #[pyo3(name = "UNITS")]
    fn units(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        let pairs = [
            ("natural_frequency", "Hz"),
            ("damping_ratio", "1"),
            ("damped_frequency", "Hz"),
            ("eigenvalue", "1/s"),
        ];
        Ok(units(py, &pairs)?.unbind())
    }
    /// An HTML table for a notebook (`tillvib.display.mode_html`).
    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        html(slf.as_any(), "mode_html")
    }
    /// f_n = |λ|/(2π), Hz.
    #[getter]
    fn natural_frequency(&self) -> f64 {
        self.inner.natural_frequency
    }
    /// ζ = −Re λ/|λ|.
    #[getter]
    fn damping_ratio(&self) -> f64 {
        self.inner.damping_ratio
    }
    /// Im λ/(2π), Hz (0 if overdamped).
    #[getter]
    fn damped_frequency(&self) -> f64 {
        self.inner.damped_frequency
    }
    /// λ (Im λ ≥ 0), 1/s.
    #[getter]
    fn eigenvalue<'py>(&self, py: Python<'py>) -> Bound<'py, PyComplex> {
        PyComplex::from_doubles(py, self.inner.eigenvalue.re, self.inner.eigenvalue.im)
    }
    /// Mode shape in q, largest component 1.
    #[getter]
    fn shape<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Complex64>> {
        PyArray1::from_vec(py, self.inner.shape.iter().copied().map(complex).collect())
    }
    /// A real eigenvalue: a non-oscillating motion.
    #[getter]
    fn overdamped(&self) -> bool {
        self.inner.overdamped
    }
    fn __repr__(&self) -> String {
        format!(
            "Mode(natural_frequency={:.4} Hz, damping_ratio={:.4}{})",
            self.inner.natural_frequency,
            self.inner.damping_ratio,
            if self.inner.overdamped { ", overdamped" } else { "" }
        )
    }
}

/// Spectral variances of the linear model over a field, and the Gaussian figures that
/// follow from them (docs/model.md §2.4, §2.8).
#[pyclass(name = "SpectralVariance", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PySpectralVariance {
    pub inner: SpectralVariance,
}

#[pymethods]
impl PySpectralVariance {
    /// σ² of the depth deviation, m².
    #[getter]
    fn depth(&self) -> f64 {
        self.inner.depth
    }
    /// σ_h, the RMS depth deviation, m.
    #[getter]
    fn depth_rms(&self) -> f64 {
        self.inner.depth_rms()
    }
    /// σ² of each roller's linear force (front, rear), N².
    #[getter]
    fn roller_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_force)
    }
    /// σ_F of each roller, N.
    #[getter]
    fn roller_force_rms<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_force_rms())
    }
    /// Static roller loads F*, N.
    #[getter]
    fn roller_load<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_load)
    }
    /// P(F_i < 0) = ½ erfc(F_i*/(σ_F,i √2)) of each roller.
    #[getter]
    fn liftoff_probability<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.liftoff_probability())
    }
    /// Gauss–Legendre nodes per piece at which the quadrature converged.
    #[getter]
    fn nodes(&self) -> usize {
        self.inner.nodes
    }
    /// Pieces of the composite rule.
    #[getter]
    fn pieces(&self) -> usize {
        self.inner.pieces
    }
    /// P(|Δh| > tolerance) = erfc(tolerance/(σ_h √2)), tolerance in m.
    fn exceedance_probability(&self, tolerance: f64) -> PyResult<f64> {
        self.inner.exceedance_probability(tolerance).py()
    }
    fn __repr__(&self) -> String {
        let s = self.inner.roller_force_rms();
        format!(
            "SpectralVariance(depth_rms={:.6e} m, roller_force_rms=[{:.4}, {:.4}] N)",
            self.inner.depth_rms(),
            s[0],
            s[1]
        )
    }
}

/// a φ̈ + b φ̇ + c φ = d + b_u·u + b_du·u̇: the consistent single-coordinate equation of a
/// parallelogram implement (docs/model.md §2.4), the counterpart of the paper's (6).
#[pyclass(name = "Coefficients", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyCoefficients {
    /// m l_ab², kg·m².
    #[pyo3(get)]
    a: f64,
    /// N·m·s/rad.
    #[pyo3(get)]
    b: f64,
    /// N·m/rad.
    #[pyo3(get)]
    c: f64,
    /// c φ*, N·m: the static solution d/c is the nonlinear equilibrium.
    #[pyo3(get)]
    d: f64,
    b_u: [f64; 3],
    b_du: [f64; 3],
}

#[pymethods]
impl PyCoefficients {
    /// Stiffness inputs of (ξ_O, ξ_O₁, ξ_W), N·m/m.
    #[getter]
    fn b_u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.b_u)
    }
    /// Damping inputs of (ξ̇_O, ξ̇_O₁, ξ̇_W), N·m·s/m.
    #[getter]
    fn b_du<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.b_du)
    }
    fn __repr__(&self) -> String {
        format!("Coefficients(a={:.6}, b={:.6}, c={:.6}, d={:.6})", self.a, self.b, self.c, self.d)
    }
}

/// M₀ Δq̈ + C Δq̇ + K Δq = B u + B_d u̇ with u = (ξ_O, ξ_O₁, ξ_W): the exact linear model
/// about the flat-soil equilibrium (docs/model.md §2.4), with its responses.
#[pyclass(name = "LinearModel", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyLinearModel {
    pub inner: LinearModel,
    pub hitch: Hitch,
    /// The soil variability's input at the equilibrium (docs/model.md §3.8).
    pub soil: tillvib::mechanism::SoilGains,
}

/// The frequencies of a call, any shape, and their shape.
fn frequencies(freq_hz: &PyReadonlyArrayDyn<'_, f64>) -> (Vec<f64>, Vec<usize>) {
    let a = freq_hz.as_array();
    (a.iter().copied().collect(), a.shape().to_vec())
}

#[pymethods]
impl PyLinearModel {
    /// Number of coordinates (2 pin, 1 parallelogram).
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof
    }
    /// Mass matrix M(q*), (dof, dof).
    #[getter]
    fn m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.m)
    }
    /// Damping matrix −∂Q/∂q̇, (dof, dof).
    #[getter]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.c)
    }
    /// Stiffness matrix −∂Q/∂q, (dof, dof).
    #[getter]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.k)
    }
    /// ∂Q/∂ξ of the three soil inputs, (dof, 3).
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.b)
    }
    /// ∂Q/∂ξ̇ of the three soil inputs, (dof, 3).
    #[getter]
    fn bd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.bd)
    }
    /// ∂Z_W/∂q at q*: the depth deviation is u_W − depth_q · Δq.
    #[getter]
    fn depth_q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.depth_q.as_slice())
    }
    /// (2, dof): ∂Z_i/∂q of each roller axle at q*.
    #[getter]
    fn roller_q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let rq = &self.inner.roller_q;
        Array2::from_shape_fn((2, self.inner.dof), |(i, j)| rq[i][j]).into_pyarray(py)
    }
    /// Tangent contact stiffness k p δ*^(p−1) of each roller, N/m (0 if lifted).
    #[getter]
    fn roller_stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_stiffness)
    }
    /// Contact damping of each roller, N·s/m (0 if lifted).
    #[getter]
    fn roller_damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.roller_damping)
    }
    /// The equilibrium linearised about.
    #[getter]
    fn equilibrium(&self) -> PyEquilibrium {
        PyEquilibrium { inner: self.inner.equilibrium.clone(), dof: self.inner.dof }
    }
    /// The implement on its carrier as the engine assembles it (docs/model.md §2.11):
    /// `(M, C, K, B, B_d, depth, roller)` of M s̈ + C ṡ + K s = B u + B_d u̇ in
    /// s = (Δq, z_c, θ_c) with u = (ξ_O, ξ_O₁, ξ_W, ξ_f, ξ_r), Δh = u_W − depth · s and
    /// each roller axle's height deviations roller · s; None without a carrier.
    #[allow(clippy::type_complexity)] // the seven arrays of one system
    fn carrier_system<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<
        Option<(
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray1<f64>>,
            Bound<'py, PyArray2<f64>>,
        )>,
    > {
        if self.inner.carrier.is_none() {
            return Ok(None);
        }
        let s = tillvib::engine::assembled(&self.inner).py()?;
        let n = s.depth.len();
        let roller = Array2::from_shape_fn((2, n), |(i, j)| s.roller[i][j]).into_pyarray(py);
        Ok(Some((
            matrix(py, &s.m),
            matrix(py, &s.c),
            matrix(py, &s.k),
            matrix(py, &s.b),
            matrix(py, &s.bd),
            PyArray1::from_slice(py, &s.depth),
            roller,
        )))
    }
    /// [[0, I], [−M⁻¹K, −M⁻¹C]] of the state (Δq, Δq̇).
    fn state_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.inner.state_matrix())
    }
    /// Natural frequencies, damping ratios and shapes, slowest first.
    fn modes(&self) -> Vec<PyMode> {
        self.inner.modes().into_iter().map(|inner| PyMode { inner }).collect()
    }
    /// Delays τ of O, O₁, W behind the front-most point at `speed` (m/s), s.
    fn track_delays(&self, speed: f64) -> PyResult<(f64, f64, f64)> {
        let t = self.inner.track_delays(speed).py()?;
        Ok((t[0], t[1], t[2]))
    }
    /// Complex transfer H from the soil track to the depth deviation at `freq_hz` (Hz,
    /// any shape) at travel speed `speed` (m/s), with the track delays; same shape.
    fn depth_frf<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArrayDyn<'py, f64>,
        speed: f64,
    ) -> PyResult<Bound<'py, PyArrayDyn<Complex64>>> {
        let (f, shape) = frequencies(&freq_hz);
        let r = py.detach(|| self.inner.response(&f, speed)).py()?;
        let h: Vec<Complex64> = r.iter().map(|x| complex(x.depth)).collect();
        Ok(shaped(h, shape)?.into_pyarray(py))
    }
    /// Complex transfers from the soil track to each roller's linear force, N/m, at
    /// `freq_hz` (any shape): shape `freq_hz.shape + (2,)`, front then rear.
    fn roller_force_frf<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArrayDyn<'py, f64>,
        speed: f64,
    ) -> PyResult<Bound<'py, PyArrayDyn<Complex64>>> {
        let (f, mut shape) = frequencies(&freq_hz);
        let r = py.detach(|| self.inner.response(&f, speed)).py()?;
        let h: Vec<Complex64> = r.iter().flat_map(|x| x.roller_force.map(complex)).collect();
        shape.push(2);
        Ok(shaped(h, shape)?.into_pyarray(py))
    }
    /// One-sided PSD of the depth deviation over `field`, m²/Hz, at `freq_hz` (any
    /// shape): S(f) = |H(2πf)|² G_d(f/V₀)/V₀.
    fn depth_spectrum<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArrayDyn<'py, f64>,
        speed: f64,
        field: PyRef<'py, PyField>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let spec = spectrum(&field)?;
        let (f, shape) = frequencies(&freq_hz);
        let s = py.detach(|| self.inner.spectra(&f, speed, &spec)).py()?;
        Ok(shaped(s.iter().map(|x| x[0]).collect(), shape)?.into_pyarray(py))
    }
    /// One-sided PSDs of the roller forces over `field`, N²/Hz: shape
    /// `freq_hz.shape + (2,)`.
    fn roller_force_spectrum<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArrayDyn<'py, f64>,
        speed: f64,
        field: PyRef<'py, PyField>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let spec = spectrum(&field)?;
        let (f, mut shape) = frequencies(&freq_hz);
        let s = py.detach(|| self.inner.spectra(&f, speed, &spec)).py()?;
        shape.push(2);
        Ok(shaped(s.iter().flat_map(|x| [x[1], x[2]]).collect(), shape)?.into_pyarray(py))
    }
    /// Variances of the depth deviation and of the roller forces over `field` at
    /// `speed` (m/s), one quadrature for all (docs/model.md §2.4): converged to `rtol`.
    #[pyo3(signature = (speed, field, rtol = VARIANCE_RTOL))]
    fn variance(
        &self,
        py: Python<'_>,
        speed: f64,
        field: PyRef<'_, PyField>,
        rtol: f64,
    ) -> PyResult<PySpectralVariance> {
        let spec = spectrum(&field)?;
        let (lin, gains, soil) = (&self.inner, &self.soil, field.inner.soil().copied());
        let inner = py
            .detach(|| {
                let surface = lin.variance(speed, &spec, rtol)?;
                match soil {
                    Some(sv) => {
                        Ok(crate::soil::combined(&surface, &lin.soil_variance(gains, speed, &sv, rtol)?))
                    }
                    None => Ok(surface),
                }
            })
            .py()?;
        Ok(PySpectralVariance { inner })
    }

    /// The part of `variance` that the field's soil variability adds (docs/model.md
    /// §3.8; the surface and the soil are independent inputs, so the parts add), None
    /// for a field without it.
    #[pyo3(signature = (speed, field, rtol = VARIANCE_RTOL))]
    fn soil_variance(
        &self,
        py: Python<'_>,
        speed: f64,
        field: PyRef<'_, PyField>,
        rtol: f64,
    ) -> PyResult<Option<PySpectralVariance>> {
        let Some(sv) = field.inner.soil().copied() else { return Ok(None) };
        let (lin, gains) = (&self.inner, &self.soil);
        let inner = py.detach(|| lin.soil_variance(gains, speed, &sv, rtol)).py()?;
        Ok(Some(PySpectralVariance { inner }))
    }

    /// The soil variability's generalized force per unit g at O, O₁, W (rows; one
    /// column per coordinate), N or N·m (docs/model.md §3.8).
    #[getter]
    fn soil_input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self.soil.input.iter().map(|r| r[..self.inner.dof].to_vec()).collect();
        numpy::PyArray2::from_vec2(py, &rows)
            .map_err(|e| PyErr::new::<pyo3::exceptions::PyRuntimeError, _>(e.to_string()))
    }
    /// a, b, c, d of a φ̈ + b φ̇ + c φ = d + inputs (a parallelogram hitch only).
    fn coefficients(&self) -> PyResult<PyCoefficients> {
        if self.hitch != Hitch::Parallelogram {
            return Err(to_py(Error::invalid(
                "hitch",
                format!("{:?}", self.hitch.name()),
                "the single-coordinate equation exists for hitch = \"parallelogram\"; use linearize() for a pin hitch",
            )));
        }
        let l = &self.inner;
        let c = l.k[(0, 0)];
        Ok(PyCoefficients {
            a: l.m[(0, 0)],
            b: l.c[(0, 0)],
            c,
            d: c * l.equilibrium.q[0],
            b_u: std::array::from_fn(|j| l.b[(0, j)]),
            b_du: std::array::from_fn(|j| l.bd[(0, j)]),
        })
    }
    fn __repr__(&self) -> String {
        format!("LinearModel(dof={}, hitch={:?})", self.inner.dof, self.hitch.name())
    }
}

fn shaped<T>(values: Vec<T>, shape: Vec<usize>) -> PyResult<ArrayD<T>> {
    ArrayD::from_shape_vec(IxDyn(&shape), values)
        .map_err(|e| to_py(Error::invalid("freq_hz", "an array", format!("could not be reshaped: {e}"))))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEvaluation>()?;
    m.add_class::<PyEquilibrium>()?;
    m.add_class::<PyMode>()?;
    m.add_class::<PyLinearModel>()?;
    m.add_class::<PySpectralVariance>()?;
    m.add_class::<PyCoefficients>()?;
    m.add("VARIANCE_RTOL", VARIANCE_RTOL)?;
    Ok(())
}
