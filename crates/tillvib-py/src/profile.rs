//! Bindings of `tillvib::profile` (docs/model.md §3): `_core.Field`, subclassed by the
//! public `tillvib.Field`, and `_core.roller_envelope`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use tillvib::Error;
use tillvib::engine::batch::{self, Control, Pool};
use tillvib::profile::{self, Coherence, DEFAULT_BAND, Field, IsoClass};

use crate::engine::interruptible;
use crate::errors::IntoPyResult;
use crate::soil::PySoilVariability;

fn slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| {
        crate::errors::to_py(Error::invalid(
            name,
            "a non-contiguous array",
            "pass a contiguous float64 array",
        ))
    })
}

/// A track across the row as the constructor takes it: (y, coherence name or None,
/// directions or None, omega_p, p, alpha of a parametric coherence).
type TrackArgs = (f64, Option<String>, Option<usize>, Option<f64>, Option<f64>, Option<f64>);

/// A field surface (docs/model.md §3): an ISO-form spectrum over a band, or a measured
/// profile. Low-level: use `tillvib.Field`'s constructors.
#[pyclass(subclass, frozen, name = "Field", module = "tillvib._core")]
#[derive(Debug, Clone)]
pub struct PyField {
    pub inner: Field,
}

#[pymethods]
impl PyField {
    #[new]
    #[pyo3(signature = (kind, *, iso_class=None, gd0=None, w=2.0, band=None, x=None, z=None, soil=None, y=None, track=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        kind: &str,
        iso_class: Option<&str>,
        gd0: Option<f64>,
        w: f64,
        band: Option<(f64, f64)>,
        x: Option<PyReadonlyArray1<'_, f64>>,
        z: Option<PyReadonlyArray1<'_, f64>>,
        soil: Option<PyRef<'_, PySoilVariability>>,
        y: Option<PyReadonlyArray1<'_, f64>>,
        track: Option<TrackArgs>,
    ) -> PyResult<Self> {
        let band = band.unwrap_or(DEFAULT_BAND);
        let missing = |name: &str, hint: &str| {
            crate::errors::to_py(Error::MissingParameter { name: name.into(), hint: hint.into() })
        };
        let inner = match kind {
            "iso8608" => {
                let cls = iso_class.ok_or_else(|| missing("class", "give an ISO 8608 class letter A..H"))?;
                Field::iso8608(IsoClass::from_letter(cls).py()?, w, band).py()?
            }
            "psd" => {
                let gd0 = gd0.ok_or_else(|| missing("gd0", "give G_d(n0) in m^3 (n0 = 0.1 cycles/m)"))?;
                Field::psd(gd0, w, band).py()?
            }
            "measured" => {
                let x = x.ok_or_else(|| missing("x", "give the surveyed positions, m"))?;
                let z = z.ok_or_else(|| missing("z", "give the surveyed heights, m"))?;
                match y {
                    Some(y) => {
                        Field::measured_across(slice("x", &x)?, slice("y", &y)?, slice("z", &z)?).py()?
                    }
                    None => Field::measured(slice("x", &x)?, slice("z", &z)?).py()?,
                }
            }
            other => {
                return Err(crate::errors::to_py(Error::invalid(
                    "kind",
                    format!("{other:?}"),
                    "must be \"iso8608\", \"psd\" or \"measured\"",
                )));
            }
        };
        let inner = inner.with_soil(soil.map(|s| s.inner));
        let inner = match track {
            // read along its track at y across the row (Field::on_track)
            Some((y, coherence, directions, omega_p, p, alpha)) => {
                let coherence = match coherence.as_deref() {
                    Some(name) => Coherence::named(name, inner.iso_class(), omega_p, p, alpha).py()?,
                    None => inner.default_coherence(),
                };
                let directions = directions.unwrap_or(profile::lateral::DEFAULT_DIRECTIONS);
                inner.on_track(y, coherence, directions).py()?
            }
            None => inner,
        };
        Ok(PyField { inner })
    }

    /// The soil variability along the row (docs/model.md §3.8), None for uniform soil.
    #[getter]
    fn soil(&self) -> Option<PySoilVariability> {
        self.inner.soil().map(|s| PySoilVariability { inner: *s })
    }

    /// "iso8608", "psd" or "measured".
    #[getter]
    fn kind(&self) -> &'static str {
        if self.inner.survey().is_some() {
            "measured"
        } else if self.inner.iso_class().is_some() {
            "iso8608"
        } else {
            "psd"
        }
    }

    /// The ISO class letter of an `iso8608` field, else None.
    #[getter]
    fn iso_class(&self) -> Option<String> {
        self.inner.iso_class().map(|c| c.letter().to_string())
    }

    /// G_d(n0) of a spectral field, m^3, else None.
    #[getter]
    fn gd0(&self) -> Option<f64> {
        self.inner.spectrum().map(|s| s.gd0())
    }

    /// The waviness w of a spectral field, else None.
    #[getter]
    fn w(&self) -> Option<f64> {
        self.inner.spectrum().map(|s| s.w())
    }

    /// (n_min, n_max), cycles/m.
    #[getter]
    fn band(&self) -> (f64, f64) {
        self.inner.band()
    }

    /// Surveyed positions of a measured field, m, else None.
    #[getter]
    fn survey_x<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.survey().map(|m| PyArray1::from_slice(py, m.x()))
    }

    /// Surveyed heights of a measured field, m (of a survey across the row, its track
    /// at y = 0), else None.
    #[getter]
    fn survey_z<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.survey().map(|m| PyArray1::from_slice(py, m.z()))
    }

    /// The lateral positions of a survey's parallel lines, m (None unless a survey
    /// across the row).
    #[getter]
    fn survey_y<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.survey().and_then(|m| m.lines_y()).map(|y| PyArray1::from_slice(py, y))
    }

    /// The heights of a survey's parallel lines, m, one row per line on survey_x (None
    /// unless a survey across the row; survey_z is then their track at y = 0).
    #[getter]
    fn survey_lines<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(m) = self.inner.survey() else { return Ok(None) };
        match (m.lines_y(), m.lines_z()) {
            (Some(y), Some(z)) => rows_array(py, y.len(), m.x().len(), z.to_vec()).map(Some),
            _ => Ok(None),
        }
    }

    /// One-sided G_d(n), m^3, elementwise over an array of n (cycles/m); 0 outside the band.
    fn psd_at<'py>(&self, py: Python<'py>, n: PyReadonlyArrayDyn<'py, f64>) -> Bound<'py, PyArrayDyn<f64>> {
        n.as_array().mapv(|v| self.inner.psd_at(v)).into_pyarray(py)
    }

    /// ∫ G_d dn over the band, m^2.
    fn variance(&self) -> f64 {
        self.inner.variance()
    }

    /// The exact autocovariance R(l), l = 0..=max_lag, of the heights this field is
    /// sampled as at spacing dx (phase-averaged), m²; ParameterError for a measured field.
    fn sampled_autocovariance<'py>(
        &self,
        py: Python<'py>,
        dx: f64,
        max_lag: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = self.inner.sampled_autocovariance(dx, max_lag).py()?;
        Ok(PyArray1::from_vec(py, r))
    }

    /// Checks dx against n_max and length against 1/n_min; raises ParameterError.
    fn check_sampling(&self, length: f64, dx: f64) -> PyResult<()> {
        self.inner.check_sampling(length, dx).py()
    }

    /// Heights at x = i*dx covering [0, length] for run `run` of `seed`, made with the
    /// GIL released; Ctrl-C raises `KeyboardInterrupt` once the profile is done.
    #[pyo3(signature = (length, dx, seed, run=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        length: f64,
        dx: f64,
        seed: u64,
        run: u64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let field = &self.inner;
        let v = interruptible(py, &Control::new(), None, || field.sample(length, dx, seed, run))?.py()?;
        Ok(v.into_pyarray(py))
    }

    /// Heights of several runs, one row each, generated in parallel on the engine's
    /// threads (`threads` of them, default all); identical whatever `threads` is.
    /// Ctrl-C stops the threads before their next lane group of profiles and raises
    /// `KeyboardInterrupt`.
    #[pyo3(signature = (length, dx, seed, runs, threads=None))]
    fn sample_runs<'py>(
        &self,
        py: Python<'py>,
        length: f64,
        dx: f64,
        seed: u64,
        runs: Vec<u64>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = profile::sample_count(length, dx).py()?;
        let pool = Pool::new(threads).py()?;
        let field = &self.inner;
        let control = Control::new();
        let work = || batch::sample_runs(field, length, dx, seed, &runs, &pool, &control);
        let data = interruptible(py, &control, None, work)?.py()?;
        rows_array(py, runs.len(), n, data)
    }

    /// Heights of run `run` along tracks at lateral positions `positions` (m) of one
    /// surface across the row: one row per position, the same bits whatever the other
    /// positions. `coherence` is "identical", "independent", "isotropic", "chrono" (the
    /// field's ISO class's parameters) or "parametric" with `omega_p`, `p`, `alpha`;
    /// `directions` random delays per run build it (default 16; see docs/profiles.md);
    /// "surveyed" reads a survey's parallel lines; None the field's default (surveyed
    /// for a survey across the row, else isotropic).
    #[pyo3(name = "_sample_tracks", signature = (length, dx, seed, run, positions, coherence, directions=None, omega_p=None, p=None, alpha=None))]
    #[allow(clippy::too_many_arguments)]
    fn sample_tracks<'py>(
        &self,
        py: Python<'py>,
        length: f64,
        dx: f64,
        seed: u64,
        run: u64,
        positions: Vec<f64>,
        coherence: Option<&str>,
        directions: Option<usize>,
        omega_p: Option<f64>,
        p: Option<f64>,
        alpha: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let field = &self.inner;
        let coherence = match coherence {
            Some(name) => Coherence::named(name, field.iso_class(), omega_p, p, alpha).py()?,
            None => field.default_coherence(),
        };
        let n = profile::sample_count(length, dx).py()?;
        let directions = directions.unwrap_or(profile::lateral::DEFAULT_DIRECTIONS);
        let work = || field.sample_tracks(length, dx, seed, run, &positions, &coherence, directions);
        let data = interruptible(py, &Control::new(), None, work)?.py()?;
        rows_array(py, positions.len(), n, data)
    }

    /// The track this field is read along, as (y, coherence, (omega_p, p, alpha) of a
    /// parametric coherence or None, directions), or None for the field's own track.
    #[getter(_track_spec)]
    #[allow(clippy::type_complexity)]
    fn track_spec(&self) -> Option<(f64, &'static str, Option<(f64, f64, f64)>, usize)> {
        self.inner.track().map(|t| {
            let params = match t.coherence {
                Coherence::Parametric { omega_p, p, alpha } => Some((omega_p, p, alpha)),
                _ => None,
            };
            (t.y, t.coherence.name(), params, t.directions)
        })
    }

    /// The exact one-sided PSD (m³) of the heights a synthetic field is sampled as at
    /// spacing `dx`, at spatial frequencies `n` (cycles/m, 0 ≤ n ≤ 1/(2 dx)): the
    /// synthesis kernel's spectrum, the interpolation's response and the aliasing of
    /// its images, averaged over the interpolation phase; NaN outside that range. A
    /// measured field, or a dx that does not resolve the band, is a ParameterError.
    fn sampled_psd<'py>(
        &self,
        py: Python<'py>,
        dx: f64,
        n: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let spectrum = self.inner.sampled_spectrum(dx).py()?;
        Ok(n.as_array().mapv(|n| spectrum.at(n)).into_pyarray(py))
    }

    /// The coherence ρ(n, Δy) of two tracks Δy apart (m) at spatial frequency `n`
    /// (cycles/m) under `coherence` (as in `sample_tracks`), elementwise over arrays.
    #[pyo3(name = "_coherence_at", signature = (coherence, n, dy, omega_p=None, p=None, alpha=None))]
    fn coherence_at<'py>(
        &self,
        py: Python<'py>,
        coherence: &str,
        n: PyReadonlyArrayDyn<'py, f64>,
        dy: PyReadonlyArrayDyn<'py, f64>,
        omega_p: Option<f64>,
        p: Option<f64>,
        alpha: Option<f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let field = &self.inner;
        let c = Coherence::named(coherence, field.iso_class(), omega_p, p, alpha).py()?;
        let rho = field.coherence(c).py()?;
        let (n, dy) = (n.as_array(), dy.as_array());
        if n.shape() != dy.shape() {
            return Err(crate::errors::to_py(Error::invalid(
                "dy",
                format!("shape {:?}", dy.shape()),
                format!("must have the shape of n, {:?}", n.shape()),
            )));
        }
        let out = numpy::ndarray::Zip::from(&n).and(&dy).map_collect(|&n, &dy| rho(n, dy));
        Ok(out.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let base = self.base_repr();
        let field = match self.inner.soil() {
            Some(s) => format!("{}, soil={})", base.strip_suffix(')').unwrap_or(&base), crate::soil::repr(s)),
            None => base,
        };
        match self.inner.track() {
            Some(t) => {
                let c = match t.coherence {
                    Coherence::Parametric { omega_p, p, alpha } => {
                        format!("{{'omega_p': {omega_p}, 'p': {p}, 'alpha': {alpha}}}")
                    }
                    other => format!("{:?}", other.name()),
                };
                format!("{field}.track({}, coherence={c}, directions={})", t.y, t.directions)
            }
            None => field,
        }
    }
}

/// `rows` rows of `n` heights each, from one row-major vector, as a NumPy array.
pub(crate) fn rows_array(
    py: Python<'_>,
    rows: usize,
    n: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let arr = Array2::from_shape_vec((rows, n), data).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

impl PyField {
    fn base_repr(&self) -> String {
        let (lo, hi) = self.inner.band();
        match (self.inner.survey(), self.inner.iso_class(), self.inner.spectrum()) {
            (Some(m), _, _) => match m.lines_y() {
                Some(y) => format!(
                    "Field.measured({} points over {:.6} m, {} lines from {} to {} m)",
                    m.x().len(),
                    m.span(),
                    y.len(),
                    y[0],
                    y[y.len() - 1]
                ),
                None => format!("Field.measured({} points over {:.6} m)", m.x().len(), m.span()),
            },
            (None, Some(c), Some(s)) => {
                format!("Field.iso8608({:?}, w={}, band=({lo}, {hi}))", c.letter(), s.w())
            }
            (None, _, Some(s)) => format!("Field.psd(gd0={}, w={}, band=({lo}, {hi}))", s.gd0(), s.w()),
            _ => "Field(?)".into(),
        }
    }
}

/// The rigid-roller envelope (docs/model.md §3) of `heights` sampled at `dx`, radius m.
#[pyfunction]
fn roller_envelope<'py>(
    py: Python<'py>,
    heights: PyReadonlyArray1<'py, f64>,
    dx: f64,
    radius: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let h = slice("heights", &heights)?;
    let mut out = vec![0.0; h.len()];
    py.detach(|| profile::envelope(h, dx, radius, &mut out)).py()?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyField>()?;
    m.add("DEFAULT_BAND", DEFAULT_BAND)?;
    m.add("ISO_CLASSES", IsoClass::ALL.iter().map(|c| c.letter().to_string()).collect::<Vec<_>>())?;
    m.add("N0", profile::spectrum::N0)?;
    m.add_function(wrap_pyfunction!(roller_envelope, m)?)?;
    Ok(())
}
