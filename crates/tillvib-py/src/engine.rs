//! Bindings of `tillvib::engine`: a prepared simulation whose batches run on the
//! engine's pool with the GIL released while the calling thread waits, every
//! [`POLL`], to let Ctrl-C through (the workers are cancelled and the call raises
//! `KeyboardInterrupt`) and to report progress. Results cross as typed, frozen objects
//! (`Batch`, `RunStatistics`, `Trace`) whose arrays numpy takes over without a copy;
//! the statistics' names and units come from the core's one table, `STATISTICS`.

use std::sync::mpsc;
use std::time::Duration;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyKeyError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use tillvib::dispatch::Isa;
use tillvib::engine::batch::{Batch, Control, Pool, Recording, STATISTICS, Statistic, Value};
use tillvib::engine::importance::Importance;
use tillvib::engine::run::{Method, Model, Settings, Simulation, Trace};
use tillvib::engine::stats::{Histogram, RunStats, Thresholds};

use crate::errors::IntoPyResult;
use crate::expectation::PyControlExpectations;
use crate::mechanism::PyImplement;
use crate::profile::PyField;

/// How often a waiting call looks for Ctrl-C and reports progress.
pub const POLL: Duration = Duration::from_millis(50);

/// Runs `work` on a thread of its own with the GIL released; the calling thread waits
/// for it, and every [`POLL`] takes the GIL to run Python's signal handlers and to call
/// `progress(n)` with the runs `control` counted since the last call. A Ctrl-C (or an
/// exception from `progress`) cancels `control`, waits for the work to stop and is
/// raised; the work's own result is then dropped. The last progress call comes after
/// the work ends, so the calls add up to every finished run.
pub fn interruptible<R: Send>(
    py: Python<'_>,
    control: &Control,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce() -> R + Send,
) -> PyResult<R> {
    let progress: Option<Py<PyAny>> = progress.map(|p| p.clone().unbind());
    let mut reported = 0usize;
    let report = |py: Python<'_>, reported: &mut usize| -> PyResult<()> {
        let done = control.finished();
        if let Some(p) = progress.as_ref()
            && done > *reported
        {
            p.call1(py, (done - *reported,))?;
        }
        *reported = done;
        Ok(())
    };
    let (joined, failure) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<()>();
            let worker = s.spawn(move || {
                let out = work();
                let _ = tx.send(());
                out
            });
            let mut failure: Option<PyErr> = None;
            // the sender is dropped when the worker ends, even by a panic
            while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(POLL) {
                if failure.is_none() {
                    Python::attach(|py| {
                        if let Err(e) = py.check_signals().and_then(|()| report(py, &mut reported)) {
                            control.cancel();
                            failure = Some(e);
                        }
                    });
                }
            }
            (worker.join(), failure)
        })
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let out = joined.map_err(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        PyRuntimeError::new_err(format!("the tillvib engine failed (a bug, please report it): {what}"))
    })?;
    // a Ctrl-C that came as the work ended is raised now, before any result is built
    py.check_signals()?;
    report(py, &mut reported)?;
    Ok(out)
}

fn parse_model(model: &str) -> PyResult<Model> {
    match model {
        "nonlinear" => Ok(Model::Nonlinear),
        "linear" => Ok(Model::Linear),
        other => {
            Err(tillvib::Error::invalid("model", format!("{other:?}"), "must be \"nonlinear\" or \"linear\""))
                .py()
        }
    }
}

fn parse_method(method: &str) -> PyResult<Method> {
    match method {
        "rk4" => Ok(Method::Rk4),
        "dopri5" => Ok(Method::Dopri5),
        other => {
            Err(tillvib::Error::invalid("method", format!("{other:?}"), "must be \"rk4\" or \"dopri5\"")).py()
        }
    }
}

/// A numpy array that cannot be written to, so the frozen objects holding it stay as
/// they were made.
fn frozen<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    a: numpy::ndarray::Array<T, D>,
) -> PyResult<Py<PyAny>> {
    let arr = a.into_pyarray(py);
    arr.getattr("flags")?.setattr("writeable", false)?;
    Ok(arr.into_any().unbind())
}

fn pairs(v: Vec<[f64; 2]>) -> Array2<f64> {
    let n = v.len();
    // (n, 2) in the layout the core already has: no copy
    Array2::from_shape_vec((n, 2), v.into_flattened()).unwrap_or_else(|_| Array2::zeros((0, 2)))
}

fn triples(v: Vec<[f64; 3]>) -> Array2<f64> {
    let n = v.len();
    Array2::from_shape_vec((n, 3), v.into_flattened()).unwrap_or_else(|_| Array2::zeros((0, 3)))
}

/// A per-run statistic: its name, unit, and whether it has one value per roller.
#[pyclass(name = "Statistic", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PyStatistic {
    inner: &'static Statistic,
}

#[pymethods]
impl PyStatistic {
    /// The name results are indexed by.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name
    }
    /// SI unit ("1" for a fraction, "count" for a count).
    #[getter]
    fn unit(&self) -> &'static str {
        self.inner.unit
    }
    /// Two values per run, front and rear roller.
    #[getter]
    fn per_roller(&self) -> bool {
        self.inner.per_roller
    }
    /// "int64" for a count, else "float64".
    #[getter]
    fn dtype(&self) -> &'static str {
        if self.inner.integer { "int64" } else { "float64" }
    }
    /// What it is.
    #[getter]
    fn description(&self) -> &'static str {
        self.inner.description
    }
    fn __repr__(&self) -> String {
        format!(
            "Statistic({:?}, unit={:?}, per_roller={})",
            self.inner.name,
            self.inner.unit,
            if self.inner.per_roller { "True" } else { "False" }
        )
    }
}

/// Per-run statistics as read-only columns, one row per run (two columns for the
/// per-roller figures), indexed by the names of `STATISTICS`.
#[pyclass(name = "RunStatistics", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PyRunStatistics {
    rows: usize,
    columns: Vec<Py<PyAny>>,
}

impl PyRunStatistics {
    fn new(py: Python<'_>, stats: &[RunStats]) -> PyResult<Self> {
        let n = stats.len();
        let columns = STATISTICS
            .iter()
            .map(|s| {
                let values = stats.iter().map(|r| (s.value)(r));
                match (s.per_roller, s.integer) {
                    (false, _) => frozen(
                        py,
                        numpy::ndarray::Array1::from_iter(values.map(|v| match v {
                            Value::Real(x) => x,
                            _ => f64::NAN,
                        })),
                    ),
                    (true, false) => frozen(
                        py,
                        pairs(
                            values
                                .map(|v| match v {
                                    Value::PerRoller(x) => x,
                                    _ => [f64::NAN; 2],
                                })
                                .collect(),
                        ),
                    ),
                    (true, true) => {
                        let flat: Vec<i64> = values
                            .flat_map(|v| match v {
                                Value::CountPerRoller(c) => c.map(|c| c as i64),
                                _ => [-1; 2],
                            })
                            .collect();
                        frozen(
                            py,
                            Array2::from_shape_vec((n, 2), flat).unwrap_or_else(|_| Array2::zeros((0, 2))),
                        )
                    }
                }
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(PyRunStatistics { rows: n, columns })
    }
}

#[pymethods]
impl PyRunStatistics {
    /// Number of runs (rows).
    #[getter]
    fn rows(&self) -> usize {
        self.rows
    }
    /// The statistics' names, in the order of `STATISTICS`.
    fn keys(&self) -> Vec<&'static str> {
        STATISTICS.iter().map(|s| s.name).collect()
    }
    fn __len__(&self) -> usize {
        STATISTICS.len()
    }
    fn __contains__(&self, name: &str) -> bool {
        STATISTICS.iter().any(|s| s.name == name)
    }
    fn __getitem__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        match STATISTICS.iter().position(|s| s.name == name) {
            Some(i) => Ok(self.columns[i].clone_ref(py)),
            None => Err(PyKeyError::new_err(format!(
                "no statistic {name:?}; known: {}",
                STATISTICS.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
            ))),
        }
    }
}

/// The time series of one run (every `decimate`-th step), read-only arrays.
#[pyclass(name = "Trace", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PyTrace {
    run: u64,
    t: Py<PyAny>,
    q: Py<PyAny>,
    qd: Py<PyAny>,
    depth_deviation: Py<PyAny>,
    roller_force: Py<PyAny>,
    soil: Py<PyAny>,
    surface: Py<PyAny>,
    surface_dx: f64,
    surface_origin: f64,
}

impl PyTrace {
    fn new(py: Python<'_>, run: u64, t: Trace) -> PyResult<Self> {
        Ok(PyTrace {
            run,
            t: frozen(py, numpy::ndarray::Array1::from_vec(t.t))?,
            q: frozen(py, pairs(t.q))?,
            qd: frozen(py, pairs(t.qd))?,
            depth_deviation: frozen(py, numpy::ndarray::Array1::from_vec(t.depth_deviation))?,
            roller_force: frozen(py, pairs(t.roller_force))?,
            soil: frozen(py, triples(t.soil))?,
            surface: frozen(py, numpy::ndarray::Array1::from_vec(t.surface))?,
            surface_dx: t.surface_dx,
            surface_origin: t.surface_origin,
        })
    }
}

#[pymethods]
impl PyTrace {
    /// The run index.
    #[getter]
    fn run(&self) -> u64 {
        self.run
    }
    /// Times, s, shape (N,).
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyAny> {
        self.t.clone_ref(py)
    }
    /// (φ, γ), rad, shape (N, 2).
    #[getter]
    fn q(&self, py: Python<'_>) -> Py<PyAny> {
        self.q.clone_ref(py)
    }
    /// Their rates, rad/s, shape (N, 2).
    #[getter]
    fn qd(&self, py: Python<'_>) -> Py<PyAny> {
        self.qd.clone_ref(py)
    }
    /// Depth deviation Δh, m, shape (N,).
    #[getter]
    fn depth_deviation(&self, py: Python<'_>) -> Py<PyAny> {
        self.depth_deviation.clone_ref(py)
    }
    /// Roller forces (front, rear), N, shape (N, 2).
    #[getter]
    fn roller_force(&self, py: Python<'_>) -> Py<PyAny> {
        self.roller_force.clone_ref(py)
    }
    /// Soil heights under O, O1, W at each sample, m, shape (N, 3).
    #[getter]
    fn soil(&self, py: Python<'_>) -> Py<PyAny> {
        self.soil.clone_ref(py)
    }
    /// The run's soil profile ξ, samples `surface_dx` apart, m.
    #[getter]
    fn surface(&self, py: Python<'_>) -> Py<PyAny> {
        self.surface.clone_ref(py)
    }
    /// Spacing of `surface`, m.
    #[getter]
    fn surface_dx(&self) -> f64 {
        self.surface_dx
    }
    /// X of the profile's first sample relative to A at t = 0, m (sample i lies at
    /// X = surface_origin + i·surface_dx − V₀ t).
    #[getter]
    fn surface_origin(&self) -> f64 {
        self.surface_origin
    }
}

/// The outputs of a batch, in run order: run indices, statistics, pooled histogram,
/// the spectra and the traces asked for.
#[pyclass(name = "Batch", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PyBatch {
    runs: Py<PyAny>,
    statistics: Py<PyRunStatistics>,
    histogram_counts: Py<PyAny>,
    spectrum_runs: Py<PyAny>,
    spectra: Py<PyAny>,
    traces: Py<PyTuple>,
    log_weights: Py<PyAny>,
    levels: Py<PyAny>,
    threshold_crossings: Py<PyAny>,
}

impl PyBatch {
    fn new(py: Python<'_>, b: Batch, frequencies: usize) -> PyResult<Self> {
        let index = |v: Vec<u64>| numpy::ndarray::Array1::from_iter(v.into_iter().map(|r| r as i64));
        let spectrum_runs: Vec<u64> = b.spectra.iter().map(|(r, _)| *r).collect();
        let rows = b.spectra.len();
        let flat: Vec<f64> = b.spectra.into_iter().flat_map(|(_, s)| s).collect();
        let spectra = Array2::from_shape_vec((rows, frequencies), flat).map_err(|e| {
            PyRuntimeError::new_err(format!(
                "spectra of unequal length (an engine bug, please report it): {e}"
            ))
        })?;
        let traces =
            b.traces.into_iter().map(|(r, t)| PyTrace::new(py, r, t)).collect::<PyResult<Vec<_>>>()?;
        let thresholds = b.stats.first().map_or(0, |s| s.threshold_crossings().len());
        let crossings: Vec<i64> =
            b.stats.iter().flat_map(|s| s.threshold_crossings().iter().map(|&c| c as i64)).collect();
        let crossings = Array2::from_shape_vec((b.stats.len(), thresholds), crossings).map_err(|e| {
            PyRuntimeError::new_err(format!("threshold counts of unequal length (an engine bug): {e}"))
        })?;
        Ok(PyBatch {
            runs: frozen(py, index(b.runs))?,
            statistics: Py::new(py, PyRunStatistics::new(py, &b.stats)?)?,
            histogram_counts: frozen(
                py,
                numpy::ndarray::Array1::from_iter(b.histogram.counts.iter().map(|&c| c as i64)),
            )?,
            spectrum_runs: frozen(py, index(spectrum_runs))?,
            spectra: frozen(py, spectra)?,
            traces: PyTuple::new(py, traces)?.unbind(),
            log_weights: frozen(py, numpy::ndarray::Array1::from_vec(b.log_weights))?,
            levels: frozen(py, numpy::ndarray::Array1::from_vec(b.levels))?,
            threshold_crossings: frozen(py, crossings)?,
        })
    }
}

#[pymethods]
impl PyBatch {
    /// Run indices, int64, in run order.
    #[getter]
    fn runs(&self, py: Python<'_>) -> Py<PyAny> {
        self.runs.clone_ref(py)
    }
    /// Each run's log likelihood ratio under importance sampling (0 without), float64.
    #[getter]
    fn log_weights(&self, py: Python<'_>) -> Py<PyAny> {
        self.log_weights.clone_ref(py)
    }
    /// Each run's importance-sampling level β, σ units (0: the plain surface), float64.
    #[getter]
    fn levels(&self, py: Python<'_>) -> Py<PyAny> {
        self.levels.clone_ref(py)
    }
    /// Per run (rows) and threshold (columns, in the order of the simulation's
    /// `thresholds`), the counted samples with |Δh| > a, int64; shape (runs, 0) without
    /// thresholds.
    #[getter]
    fn threshold_crossings(&self, py: Python<'_>) -> Py<PyAny> {
        self.threshold_crossings.clone_ref(py)
    }
    /// Per-run statistics, one row per run.
    #[getter]
    fn statistics(&self, py: Python<'_>) -> Py<PyRunStatistics> {
        self.statistics.clone_ref(py)
    }
    /// Pooled histogram of the counted Δh over `Simulation.histogram_edges()`, int64.
    #[getter]
    fn histogram_counts(&self, py: Python<'_>) -> Py<PyAny> {
        self.histogram_counts.clone_ref(py)
    }
    /// The runs whose spectrum was computed, in run order.
    #[getter]
    fn spectrum_runs(&self, py: Python<'_>) -> Py<PyAny> {
        self.spectrum_runs.clone_ref(py)
    }
    /// Their one-sided PSD of Δh, m²/Hz, one row each at `Simulation.spectrum_frequencies()`.
    #[getter]
    fn spectra(&self, py: Python<'_>) -> Py<PyAny> {
        self.spectra.clone_ref(py)
    }
    /// The traces asked for, in run order.
    #[getter]
    fn traces(&self, py: Python<'_>) -> Py<PyTuple> {
        self.traces.clone_ref(py)
    }
}

/// A validated simulation set-up (step, warm-up and profile sampling resolved).
#[pyclass(name = "Simulation", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PySimulation {
    inner: Simulation,
    pool: Pool,
}

impl PySimulation {
    fn execute(
        &self,
        py: Python<'_>,
        seed: u64,
        runs: &[u64],
        recording: &Recording<'_>,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyBatch> {
        let control = Control::new();
        let sim = &self.inner;
        let pool = &self.pool;
        let out =
            interruptible(py, &control, progress, || sim.run_batch(pool, seed, runs, recording, &control))?
                .py()?;
        PyBatch::new(py, out, sim.spectrum_frequencies().len())
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (implement, field, speed, duration, *, dt=None, model="nonlinear", method="rk4",
                        warmup=None, tolerance=0.02, roller_envelope=false, rtol=1e-8, threads=None,
                        importance_levels=None, importance_defensive=0.1, control=true,
                        thresholds=Vec::new()))]
    fn new(
        py: Python<'_>,
        implement: PyRef<'_, PyImplement>,
        field: PyRef<'_, PyField>,
        speed: f64,
        duration: f64,
        dt: Option<f64>,
        model: &str,
        method: &str,
        warmup: Option<f64>,
        tolerance: f64,
        roller_envelope: bool,
        rtol: f64,
        threads: Option<usize>,
        importance_levels: Option<Vec<f64>>,
        importance_defensive: f64,
        control: bool,
        thresholds: Vec<f64>,
    ) -> PyResult<Self> {
        let settings = Settings {
            speed,
            duration,
            dt,
            model: parse_model(model)?,
            method: parse_method(method)?,
            warmup,
            tolerance,
            roller_envelope,
            rtol,
            importance: importance_levels
                .map(|levels| Importance { levels, defensive: importance_defensive }),
            control,
            thresholds: Thresholds::new(&thresholds).py()?,
        };
        let (imp, fld) = (implement.inner.clone(), field.inner.clone());
        let inner = py.detach(|| Simulation::new(&imp, &fld, &settings)).py()?;
        Ok(PySimulation { inner, pool: Pool::new(threads).py()? })
    }

    /// Time step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    /// Warm-up on the step grid, s.
    #[getter]
    fn warmup(&self) -> f64 {
        self.inner.warmup()
    }
    /// Number of steps per run.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }
    /// σ of the stationary linear Δh that the importance-sampling levels are measured
    /// in, m (None without importance sampling).
    #[getter]
    fn importance_sigma(&self) -> Option<f64> {
        self.inner.importance_sigma()
    }
    /// Samples counted by the statistics per run.
    #[getter]
    fn counted_samples(&self) -> usize {
        self.inner.counted_samples()
    }
    /// Whether the runs keep control statistics (nonlinear runs with `control` on).
    #[getter]
    fn control(&self) -> bool {
        self.inner.settings().has_control()
    }
    /// The exact expectations of the linear model's run statistics at this set-up (its
    /// step, start, warm-up and tolerance) under the field's own profile process: the
    /// known means of a nonlinear run's control statistics and of a linear run's
    /// statistics (docs/model.md §4.9). Raises ParameterError for a measured field or
    /// with `roller_envelope`.
    fn control_expectations(&self, py: Python<'_>) -> PyResult<PyControlExpectations> {
        let sim = &self.inner;
        let inner = py.detach(|| sim.control_expectations()).py()?;
        Ok(PyControlExpectations { inner })
    }
    /// Profile samples per run and their spacing, m.
    #[getter]
    fn profile_sampling(&self) -> (usize, f64) {
        self.inner.profile_sampling()
    }
    /// Frequencies of the run spectra, Hz.
    fn spectrum_frequencies<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.spectrum_frequencies())
    }
    /// The depth deviations whose crossings each run counts, m.
    #[getter]
    fn thresholds(&self) -> Vec<f64> {
        self.inner.settings().thresholds.levels().to_vec()
    }
    /// Histogram edges of the depth deviation, m.
    fn histogram_edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, Histogram::edges(self.inner.settings().tolerance))
    }

    /// One run: a batch of one, its trace kept if `decimate` > 0, its spectrum if asked.
    /// Bit-identical to the same run in any batch. Ctrl-C stops it.
    #[pyo3(signature = (seed, run, decimate=1, spectrum=false))]
    fn run(&self, py: Python<'_>, seed: u64, run: u64, decimate: usize, spectrum: bool) -> PyResult<PyBatch> {
        let one = [run];
        let none: [u64; 0] = [];
        let recording = Recording {
            record: if decimate > 0 { &one } else { &none },
            decimate,
            spectrum_runs: if spectrum { &one } else { &none },
        };
        self.execute(py, seed, &one, &recording, None)
    }

    /// Runs `runs` on the engine's threads, the GIL released, keeping the traces of
    /// `record` and the spectra of `spectrum_runs`. `progress(n)` is called from this
    /// thread with the runs finished since its last call (they add up to `len(runs)`);
    /// Ctrl-C cancels the workers and raises `KeyboardInterrupt` within a second.
    #[pyo3(signature = (seed, runs, record=Vec::new(), decimate=1, spectrum_runs=Vec::new(), progress=None))]
    fn batch(
        &self,
        py: Python<'_>,
        seed: u64,
        runs: Vec<u64>,
        record: Vec<u64>,
        decimate: usize,
        spectrum_runs: Vec<u64>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<PyBatch> {
        let recording = Recording { record: &record, decimate, spectrum_runs: &spectrum_runs };
        self.execute(py, seed, &runs, &recording, progress.as_ref())
    }
}

/// The SIMD instruction set the engine runs on: its name, runs per group, and the
/// widest the CPU supports.
#[pyfunction]
fn engine_simd(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let (current, supported) = (Isa::current(), Isa::supported());
    let d = PyDict::new(py);
    d.set_item("isa", current.name())?;
    d.set_item("lanes", current.lanes())?;
    d.set_item("supported", supported.name())?;
    Ok(d)
}

/// `x` rounded down to 1, 2 or 5 × 10^k (the engine's step series, docs/model.md §4.1),
/// or None where `x` is not finite and positive.
#[pyfunction]
fn round_down_125(x: f64) -> Option<f64> {
    (x.is_finite() && x > 0.0).then(|| tillvib::engine::step::round_down_125(x))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // Load numpy's C API now, while importing it can fail with a Python exception:
    // rust-numpy loads it on the first array made, and a Ctrl-C pending then (one that
    // arrived during the first computation of a process) made that import raise
    // `KeyboardInterrupt` inside rust-numpy, which panicked ("Failed to access NumPy
    // array API capsule"). Once loaded it is never imported again.
    py.import("numpy")?;
    drop(PyArray1::<f64>::zeros(py, 0, false));
    m.add_class::<PySimulation>()?;
    m.add_class::<PyBatch>()?;
    m.add_class::<PyRunStatistics>()?;
    m.add_class::<PyTrace>()?;
    m.add_class::<PyStatistic>()?;
    let table =
        STATISTICS.iter().map(|s| Py::new(py, PyStatistic { inner: s })).collect::<PyResult<Vec<_>>>()?;
    m.add("STATISTICS", PyTuple::new(py, table)?)?;
    m.add_function(wrap_pyfunction!(engine_simd, m)?)?;
    m.add_function(wrap_pyfunction!(round_down_125, m)?)?;
    Ok(())
}
