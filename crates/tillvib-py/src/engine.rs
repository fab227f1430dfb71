//! Bindings of `tillvib::engine`: a prepared simulation whose runs execute with the
//! GIL released. The Python layer (`tillvib.simulate`) loops over chunks, reports
//! progress and lets Ctrl-C through between them.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tillvib::dispatch::Isa;
use tillvib::engine::batch::{Chunk, Pool};
use tillvib::engine::run::{Keep, Method, Model, RunOutput, Settings, Simulation, Trace};
use tillvib::engine::stats::{Histogram, RunStats};

use crate::errors::IntoPyResult;
use crate::mechanism::PyImplement;
use crate::profile::PyField;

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

/// A validated simulation set-up (step, warm-up and profile sampling resolved).
#[pyclass(name = "Simulation", module = "tillvib._core", frozen)]
#[derive(Debug)]
pub struct PySimulation {
    inner: Simulation,
    pool: Pool,
}

fn flat2(v: &[[f64; 2]]) -> Vec<f64> {
    v.iter().flat_map(|a| a.iter().copied()).collect()
}

fn trace_dict<'py>(py: Python<'py>, t: Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("q", PyArray1::from_vec(py, flat2(&t.q)))?;
    d.set_item("qd", PyArray1::from_vec(py, flat2(&t.qd)))?;
    d.set_item("roller_force", PyArray1::from_vec(py, flat2(&t.roller_force)))?;
    d.set_item("t", PyArray1::from_vec(py, t.t))?;
    d.set_item("depth_deviation", PyArray1::from_vec(py, t.depth_deviation))?;
    Ok(d)
}

/// Per-run statistics as columns (roller figures flattened, two per run).
fn stats_dict<'py>(py: Python<'py>, stats: &[RunStats]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&RunStats) -> f64| -> Vec<f64> { stats.iter().map(f).collect() };
    let col2 = |f: &dyn Fn(&RunStats) -> [f64; 2]| -> Vec<f64> { stats.iter().flat_map(f).collect() };
    d.set_item("mean_depth_deviation", PyArray1::from_vec(py, col(&|s| s.mean_depth_deviation())))?;
    d.set_item("rms_depth_deviation", PyArray1::from_vec(py, col(&|s| s.rms_depth_deviation())))?;
    d.set_item("max_abs_depth_deviation", PyArray1::from_vec(py, col(&|s| s.max_abs_depth_deviation)))?;
    d.set_item("exceedance_fraction", PyArray1::from_vec(py, col(&|s| s.exceedance_fraction())))?;
    d.set_item("liftoff_fraction", PyArray1::from_vec(py, col2(&|s| s.liftoff_fraction())))?;
    let counts: Vec<i64> = stats.iter().flat_map(|s| s.liftoff_count.map(|c| c as i64)).collect();
    d.set_item("liftoff_count", PyArray1::from_vec(py, counts))?;
    d.set_item("min_roller_force", PyArray1::from_vec(py, col2(&|s| s.min_roller_force)))?;
    d.set_item("rms_roller_force", PyArray1::from_vec(py, col2(&|s| s.rms_roller_force())))?;
    Ok(d)
}

fn histogram_array<'py>(py: Python<'py>, h: &Histogram) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, h.counts.iter().map(|&c| c as i64).collect())
}

fn chunk_dict<'py>(py: Python<'py>, c: Chunk) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("runs", PyArray1::from_vec(py, c.runs.iter().map(|&r| r as i64).collect::<Vec<i64>>()))?;
    d.set_item("stats", stats_dict(py, &c.stats)?)?;
    d.set_item("histogram_counts", histogram_array(py, &c.histogram))?;
    let spectra = PyDict::new(py);
    for (r, s) in c.spectra {
        spectra.set_item(r, PyArray1::from_vec(py, s))?;
    }
    d.set_item("spectra", spectra)?;
    let traces = PyDict::new(py);
    for (r, t) in c.traces {
        traces.set_item(r, trace_dict(py, t)?)?;
    }
    d.set_item("traces", traces)?;
    Ok(d)
}

fn run_dict<'py>(py: Python<'py>, o: RunOutput) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stats", stats_dict(py, std::slice::from_ref(&o.stats))?)?;
    d.set_item("histogram_counts", histogram_array(py, &o.histogram))?;
    if let Some(s) = o.spectrum {
        d.set_item("spectrum", PyArray1::from_vec(py, s))?;
    }
    if let Some(t) = o.trace {
        d.set_item("trace", trace_dict(py, t)?)?;
    }
    Ok(d)
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (implement, field, speed, duration, *, dt=None, model="nonlinear", method="rk4",
                        warmup=None, tolerance=0.02, roller_envelope=false, rtol=1e-8, threads=None))]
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
    /// Samples counted by the statistics per run.
    #[getter]
    fn counted_samples(&self) -> usize {
        self.inner.counted_samples()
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
    /// Histogram edges of the depth deviation, m.
    fn histogram_edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, Histogram::edges(self.inner.settings().tolerance))
    }

    /// One run: statistics, histogram, its trace if `decimate` > 0, its spectrum if asked.
    #[pyo3(signature = (seed, run, decimate=1, spectrum=false))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        run: u64,
        decimate: usize,
        spectrum: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let out = py.detach(|| self.inner.run(seed, run, Keep { decimate, spectrum })).py()?;
        run_dict(py, out)
    }

    /// A chunk of runs on the pool, GIL released; Ctrl-C is checked after it.
    #[pyo3(signature = (seed, runs, record=Vec::new(), decimate=1, spectrum_runs=Vec::new()))]
    fn runs<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        runs: Vec<u64>,
        record: Vec<u64>,
        decimate: usize,
        spectrum_runs: Vec<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let out = py
            .detach(|| self.inner.chunk(&self.pool, seed, &runs, &record, decimate, &spectrum_runs))
            .py()?;
        py.check_signals()?;
        chunk_dict(py, out)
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

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(engine_simd, m)?)?;
    Ok(())
}
