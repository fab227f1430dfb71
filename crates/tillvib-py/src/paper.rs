//! Bindings of `tillvib::paper` (docs/model.md §1): plain functions named `paper_*` taking
//! inputs as a dict of floats or the four coefficients, returning floats, numpy arrays
//! and frozen result classes (`PaperInputs`, `PaperCoefficients`,
//! `PaperCharacteristicPoints`, ...: `Paper` and the core struct's name, as the functions
//! carry `paper_` in the flat `_core` namespace), each a view of one core struct. The
//! public, documented API is `tillvib.paper` on top of these, which re-exports the classes
//! under the core names (`tillvib.paper.Coefficients`, ...); their reprs use those names.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyIterator, PyList, PyTuple};
use std::hash::{DefaultHasher, Hash, Hasher};
use tillvib::Error;
use tillvib::paper::inputs::index_of;
use tillvib::paper::{
    CharacteristicPoint, CharacteristicPoints, Coefficients, DefaultValue, INPUT_SPECS, InputSpec, Inputs,
    Oscillator, PUBLISHED, PublishedCell, QUANTITY_KEYS, Quantity, Rule, StudyRow, coefficients,
    quantity_of_key, study, vertical_displacement,
};

use crate::errors::{IntoPyResult, to_py};

/// (name, value) pairs of a dict of inputs; a value that is not a number is a
/// ParameterError naming its key.
fn pairs(inputs: &Bound<'_, PyDict>) -> PyResult<Vec<(String, f64)>> {
    inputs
        .iter()
        .map(|(k, v)| {
            let name: String = k.extract()?;
            if crate::mechanism::is_boolean(&v) {
                return Err(to_py(Error::invalid(
                    &name,
                    v.repr().map(|r| r.to_string()).unwrap_or_default(),
                    "must be a number, not a boolean",
                )));
            }
            let value: f64 = v.extract().map_err(|_| {
                to_py(Error::invalid(
                    &name,
                    v.repr().map(|r| r.to_string()).unwrap_or_default(),
                    "must be a number",
                ))
            })?;
            Ok((name, value))
        })
        .collect()
}

fn resolve(inputs: &Bound<'_, PyDict>) -> PyResult<Inputs> {
    let owned = pairs(inputs)?;
    let borrowed: Vec<(&str, f64)> = owned.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    Inputs::resolve(&borrowed).py()
}

fn oscillator(a: f64, b: f64, c: f64, d: f64) -> PyResult<Oscillator> {
    Oscillator::new(Coefficients { a, b, c, d }).py()
}

/// Amplitude and phase arrays.
type ArrayPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn to_vec(x: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    x.as_array().iter().copied().collect()
}

/// A hash consistent with `==` on the numbers (0.0 and −0.0 hash alike), so that the
/// frozen results can be set members and dict keys as the dataclasses they replace were.
fn hash_of(numbers: &[f64], text: &[&str]) -> u64 {
    let mut h = DefaultHasher::new();
    for x in numbers {
        (x + 0.0).to_bits().hash(&mut h);
    }
    text.hash(&mut h);
    h.finish()
}

/// The number of an option for [`hash_of`] (None as NaN, which no result holds).
fn or_nan(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// `repr` of an optional number, as Python writes it.
fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "None".to_string(), |v| format!("{v:?}"))
}

/// The quantity and point of "H_A", "T_A", "H_B" or "T_B"; another name is a
/// ParameterError naming `quantity`.
fn quantity_key(key: &str) -> PyResult<(Quantity, bool)> {
    quantity_of_key(key).ok_or_else(|| {
        to_py(Error::invalid(
            "quantity",
            format!("{key:?}"),
            format!("use one of {}", QUANTITY_KEYS.join(", ")),
        ))
    })
}

// ---------------------------------------------------------------------------- inputs

/// One input of (7)–(10): its name, the paper's symbol, where its value comes from,
/// unit, validity rule and note.
#[pyclass(name = "PaperInputSpec", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyInputSpec(InputSpec);

#[pymethods]
impl PyInputSpec {
    fn __hash__(&self) -> u64 {
        hash_of(&[], &[self.0.name])
    }
    /// The name used everywhere in tillvib (keyword arguments, tables).
    #[getter]
    fn name(&self) -> &'static str {
        self.0.name
    }
    /// The symbol as the paper prints it.
    #[getter]
    fn symbol(&self) -> &'static str {
        self.0.symbol
    }
    /// The default value, or None when it defaults to another input (`same_as`) or is
    /// `required`.
    #[getter]
    fn default(&self) -> Option<f64> {
        match self.0.default {
            DefaultValue::Value(v) => Some(v),
            _ => None,
        }
    }
    /// The input whose resolved value this one takes when not given, or None.
    #[getter]
    fn same_as(&self) -> Option<&'static str> {
        match self.0.default {
            DefaultValue::SameAs(n) => Some(n),
            _ => None,
        }
    }
    /// For an input without a default: where a value can come from; else None.
    #[getter]
    fn required(&self) -> Option<&'static str> {
        match self.0.default {
            DefaultValue::Required(h) => Some(h),
            _ => None,
        }
    }
    /// The unit as printed in the paper's Table 1 (the formulas use the numbers as printed).
    #[getter]
    fn unit(&self) -> &'static str {
        self.0.unit
    }
    /// The validity rule: "finite", "positive" or "non-negative".
    #[getter]
    fn rule(&self) -> &'static str {
        match self.0.rule {
            Rule::Finite => "finite",
            Rule::Positive => "positive",
            Rule::NonNegative => "non-negative",
        }
    }
    /// True for the 21 inputs that Table 1 gives.
    #[getter]
    fn in_table1(&self) -> bool {
        self.0.in_table1
    }
    /// What the input is.
    #[getter]
    fn note(&self) -> &'static str {
        self.0.note
    }
    fn __repr__(&self) -> String {
        let default = match self.0.default {
            DefaultValue::Value(v) => format!("{v:?}"),
            DefaultValue::SameAs(n) => format!("same as '{n}'"),
            DefaultValue::Required(_) => "required".to_string(),
        };
        format!(
            "InputSpec(name='{}', symbol='{}', default={default}, unit='{}', rule='{}')",
            self.0.name,
            self.0.symbol,
            self.0.unit,
            self.rule()
        )
    }
}

/// Every input of (7)–(10), resolved against the defaults and validated.
#[pyclass(name = "PaperInputs", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyInputs(Inputs);

/// The getters of [`PyInputs`], one per input (Python name, then core field), and its
/// mapping methods, in one `#[pymethods]` block.
macro_rules! inputs_methods {
    ($($py:ident => $field:ident),* $(,)?) => {
        #[pymethods]
        impl PyInputs {
            $(
                #[doc = concat!("The input `", stringify!($py), "` (see `tillvib.paper.INPUTS` for its symbol, unit and note).")]
                #[getter($py)]
                fn $field(&self) -> f64 {
                    self.0.$field
                }
            )*

            /// The value of the input `name` (KeyError if there is no such input).
            fn __getitem__(&self, name: &str) -> PyResult<f64> {
                index_of(name).map(|i| self.0.to_array()[i]).map_err(|_| PyKeyError::new_err(name.to_string()))
            }
            fn __hash__(&self) -> u64 {
                hash_of(&self.0.to_array(), &[])
            }
            fn __contains__(&self, name: &str) -> bool {
                index_of(name).is_ok()
            }
            fn __len__(&self) -> usize {
                INPUT_SPECS.len()
            }
            /// Iterates over the input names, in the order of `tillvib.paper.INPUTS`.
            fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyIterator>> {
                PyIterator::from_object(PyList::new(py, self.keys())?.as_any())
            }
            /// The value of the input `name`, or `default` if there is no such input.
            #[pyo3(signature = (name, default=None))]
            fn get(&self, name: &str, default: Option<f64>) -> Option<f64> {
                index_of(name).map(|i| self.0.to_array()[i]).ok().or(default)
            }
            /// The input names, in the order of `tillvib.paper.INPUTS`.
            fn keys(&self) -> Vec<&'static str> {
                INPUT_SPECS.iter().map(|s| s.name).collect()
            }
            /// The values, in the order of `keys()`.
            fn values(&self) -> Vec<f64> {
                self.0.to_array().to_vec()
            }
            /// (name, value) pairs, in the order of `keys()`.
            fn items(&self) -> Vec<(&'static str, f64)> {
                self.0.to_pairs()
            }
            /// A new dict of name → value (to change some and pass them on as inputs).
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                for (name, value) in self.0.to_pairs() {
                    d.set_item(name, value)?;
                }
                Ok(d)
            }
            fn __repr__(&self) -> String {
                let items: Vec<String> = self.0.to_pairs().iter().map(|(n, v)| format!("{n}={v:?}")).collect();
                format!("Inputs({})", items.join(", "))
            }
        }
    };
}

inputs_methods!(
    l_ab => l_ab,
    l_be => l_be,
    l_bd => l_bd,
    l_bd1 => l_bd1,
    l_on => l_on,
    l_bn => l_bn,
    l_od => l_od,
    l_o1d1 => l_o1d1,
    k3 => k3,
    k_k => k_k,
    c3 => c3,
    phi0_deg => phi0_deg,
    gamma0_deg => gamma0_deg,
    theta0_deg => theta0_deg,
    rho0_deg => rho0_deg,
    d0_deg => d0_deg,
    d01_deg => d01_deg,
    m3 => m3,
    p_z => p_z,
    r_k => r_k,
    p_x => p_x,
    c1 => c1,
    k1 => k1,
    q => q,
    r_x => r_x,
    r_z => r_z,
    r_k1 => r_k1,
    L_ON => big_l_on,
    L_OD => big_l_od,
    L_O1D1 => big_l_o1d1,
    theta_deg => theta_deg,
);

// ---------------------------------------------------------------------------- coefficients

/// a, b, c, d of equation (6), a φ̈ + b φ̇ + c φ = d.
#[pyclass(name = "PaperCoefficients", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyCoefficients(Coefficients);

#[pymethods]
impl PyCoefficients {
    fn __hash__(&self) -> u64 {
        let k = self.0;
        hash_of(&[k.a, k.b, k.c, k.d], &[])
    }
    #[new]
    fn new(a: f64, b: f64, c: f64, d: f64) -> Self {
        PyCoefficients(Coefficients { a, b, c, d })
    }
    /// Inertia coefficient, (7).
    #[getter]
    fn a(&self) -> f64 {
        self.0.a
    }
    /// Damping coefficient, (8).
    #[getter]
    fn b(&self) -> f64 {
        self.0.b
    }
    /// Stiffness coefficient, (9).
    #[getter]
    fn c(&self) -> f64 {
        self.0.c
    }
    /// Right-hand side, (10).
    #[getter]
    fn d(&self) -> f64 {
        self.0.d
    }
    /// (a, b, c, d).
    fn as_tuple(&self) -> (f64, f64, f64, f64) {
        let k = self.0;
        (k.a, k.b, k.c, k.d)
    }
    /// All four times `factor` (the same equation (6)).
    fn scaled(&self, factor: f64) -> Self {
        let k = self.0;
        PyCoefficients(Coefficients { a: factor * k.a, b: factor * k.b, c: factor * k.c, d: factor * k.d })
    }
    fn __repr__(&self) -> String {
        let k = self.0;
        format!("Coefficients(a={:?}, b={:?}, c={:?}, d={:?})", k.a, k.b, k.c, k.d)
    }
}

// ---------------------------------------------------------------------------- points

/// A characteristic point: its time T (s), φ there (rad), Δz (m) and H = |Δz| (m).
#[pyclass(name = "PaperCharacteristicPoint", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyCharacteristicPoint(CharacteristicPoint);

#[pymethods]
impl PyCharacteristicPoint {
    /// The unit of each getter, as `((name, unit), ...)`.
    #[classattr]
    #[pyo3(name = "UNITS")]
    fn units(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        let pairs = [("time", "s"), ("phi", "rad"), ("delta_z", "m"), ("height", "m")];
        Ok(crate::linear::units(py, &pairs)?.unbind())
    }
    /// An HTML table for a notebook (`tillvib.display.characteristic_point_html`).
    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::linear::html(slf.as_any(), "characteristic_point_html")
    }
    fn __hash__(&self) -> u64 {
        let p = self.0;
        hash_of(&[p.time, p.phi, p.delta_z, p.height], &[])
    }
    /// T: its time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.0.time
    }
    /// φ there, rad.
    #[getter]
    fn phi(&self) -> f64 {
        self.0.phi
    }
    /// Δz there, m (signed).
    #[getter]
    fn delta_z(&self) -> f64 {
        self.0.delta_z
    }
    /// H = |Δz|, m.
    #[getter]
    fn height(&self) -> f64 {
        self.0.height
    }
    fn __repr__(&self) -> String {
        let p = self.0;
        format!(
            "CharacteristicPoint(time={:?}, phi={:?}, delta_z={:?}, height={:?})",
            p.time, p.phi, p.delta_z, p.height
        )
    }
}

/// The regime of (6) and its points A (first extremum of φ) and B (second); `A` and `B`
/// are None when the response is aperiodic, and `statement` says so.
#[pyclass(name = "PaperCharacteristicPoints", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyCharacteristicPoints(CharacteristicPoints);

#[pymethods]
impl PyCharacteristicPoints {
    /// The unit of each numeric getter, as `((name, unit), ...)`.
    #[classattr]
    #[pyo3(name = "UNITS")]
    fn units(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        let pairs = [("phi_inf", "rad"), ("n", "1/s"), ("k", "rad/s"), ("damped_frequency", "rad/s")];
        Ok(crate::linear::units(py, &pairs)?.unbind())
    }
    /// An HTML table for a notebook (`tillvib.display.characteristic_points_html`).
    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::linear::html(slf.as_any(), "characteristic_points_html")
    }
    fn __hash__(&self) -> u64 {
        let p = &self.0;
        let (a, b) = (p.a.map(|x| x.time), p.b.map(|x| x.time));
        hash_of(&[p.phi_inf, p.n, p.k, or_nan(p.damped_frequency), or_nan(a), or_nan(b)], &[p.regime.name()])
    }
    /// "underdamped", "critically damped" or "overdamped".
    #[getter]
    fn regime(&self) -> &'static str {
        self.0.regime.name()
    }
    /// φ∞ = d/c, rad.
    #[getter]
    fn phi_inf(&self) -> f64 {
        self.0.phi_inf
    }
    /// n = b/(2a), 1/s.
    #[getter]
    fn n(&self) -> f64 {
        self.0.n
    }
    /// k = √(c/a), rad/s.
    #[getter]
    fn k(&self) -> f64 {
        self.0.k
    }
    /// ω_d, rad/s, when underdamped; else None.
    #[getter]
    fn damped_frequency(&self) -> Option<f64> {
        self.0.damped_frequency
    }
    /// The first extremum of φ (None when aperiodic).
    #[getter(A)]
    fn point_a(&self) -> Option<PyCharacteristicPoint> {
        self.0.a.map(PyCharacteristicPoint)
    }
    /// The second extremum of φ (None when aperiodic).
    #[getter(B)]
    fn point_b(&self) -> Option<PyCharacteristicPoint> {
        self.0.b.map(PyCharacteristicPoint)
    }
    /// A sentence for a user: the points, or why there are none.
    #[getter]
    fn statement(&self) -> String {
        self.0.statement()
    }
    /// True when A and B exist (underdamped).
    #[getter]
    fn periodic(&self) -> bool {
        self.0.a.is_some()
    }
    /// H_A, T_A, H_B or T_B (None when aperiodic); another name is a ParameterError.
    fn value(&self, quantity: &str) -> PyResult<Option<f64>> {
        let (q, at_a) = quantity_key(quantity)?;
        Ok(self.0.value(q, at_a))
    }
    fn __repr__(&self) -> String {
        let p = &self.0;
        let point = |x: Option<CharacteristicPoint>| {
            x.map_or_else(|| "None".to_string(), |x| PyCharacteristicPoint(x).__repr__())
        };
        format!(
            "CharacteristicPoints(regime='{}', phi_inf={:?}, n={:?}, k={:?}, damped_frequency={}, A={}, B={})",
            p.regime.name(),
            p.phi_inf,
            p.n,
            p.k,
            opt(p.damped_frequency),
            point(p.a),
            point(p.b)
        )
    }
}

// ---------------------------------------------------------------------------- tables

/// One published number of Tables 2–4, with its provenance.
#[pyclass(name = "PaperPublishedCell", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyPublishedCell(PublishedCell);

#[pymethods]
impl PyPublishedCell {
    fn __hash__(&self) -> u64 {
        let c = self.0;
        hash_of(&[c.value_of_variable, c.value], &[c.variable.name(), c.point, c.key()])
    }
    /// The paper's table number (2, 3 or 4).
    #[getter]
    fn table(&self) -> u8 {
        self.0.table
    }
    /// The input the table varies: "l_ab", "l_be" or "m3".
    #[getter]
    fn variable(&self) -> &'static str {
        self.0.variable.name()
    }
    /// Its value in this column.
    #[getter]
    fn value_of_variable(&self) -> f64 {
        self.0.value_of_variable
    }
    /// The paper's row label: A1/B1 (Table 2), A2/B2 (Table 3), A3/B3 (Table 4).
    #[getter]
    fn point(&self) -> &'static str {
        self.0.point
    }
    /// "A" (first extremum) or "B" (second).
    #[getter]
    fn point_kind(&self) -> &'static str {
        if self.0.is_a { "A" } else { "B" }
    }
    /// "H" (|Δz|, m) or "T" (time, s).
    #[getter]
    fn quantity(&self) -> &'static str {
        self.0.quantity.symbol()
    }
    /// The number.
    #[getter]
    fn value(&self) -> f64 {
        self.0.value
    }
    /// The number exactly as printed (its digits give its resolution).
    #[getter]
    fn printed(&self) -> &'static str {
        self.0.printed
    }
    /// H_A, T_A, H_B or T_B.
    #[getter]
    fn key(&self) -> &'static str {
        self.0.key()
    }
    /// Where it is printed, e.g. "Table 3, l_be = 0.25, A2 H".
    #[getter]
    fn label(&self) -> String {
        self.0.label()
    }
    fn __repr__(&self) -> String {
        format!("PublishedCell({}: {})", self.0.label(), self.0.printed)
    }
}

// ---------------------------------------------------------------------------- study

/// A published cell beside the model's value and their relative difference.
#[pyclass(name = "PaperStudyCell", module = "tillvib._core", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyStudyCell {
    cell: PublishedCell,
    model: Option<f64>,
}

#[pymethods]
impl PyStudyCell {
    fn __hash__(&self) -> u64 {
        let c = self.cell;
        hash_of(&[c.value_of_variable, c.value, or_nan(self.model)], &[c.variable.name(), c.point, c.key()])
    }
    /// The paper's table number (2, 3 or 4).
    #[getter]
    fn table(&self) -> u8 {
        self.cell.table
    }
    /// The input the table varies.
    #[getter]
    fn variable(&self) -> &'static str {
        self.cell.variable.name()
    }
    /// Its value in this variant.
    #[getter]
    fn value_of_variable(&self) -> f64 {
        self.cell.value_of_variable
    }
    /// The paper's row label (A1, B1, A2, ...).
    #[getter]
    fn point(&self) -> &'static str {
        self.cell.point
    }
    /// H_A, T_A, H_B or T_B.
    #[getter]
    fn quantity(&self) -> &'static str {
        self.cell.key()
    }
    /// The published number.
    #[getter]
    fn published(&self) -> f64 {
        self.cell.value
    }
    /// The published number exactly as printed.
    #[getter]
    fn printed(&self) -> &'static str {
        self.cell.printed
    }
    /// The model's value, or None when the model has no such point.
    #[getter]
    fn model(&self) -> Option<f64> {
        self.model
    }
    /// (model − published)/published, or None when the model has no such point.
    #[getter]
    fn relative_difference(&self) -> Option<f64> {
        self.model.map(|m| (m - self.cell.value) / self.cell.value)
    }
    fn __repr__(&self) -> String {
        format!("StudyCell({}: paper {}, model {})", self.cell.label(), self.cell.printed, opt(self.model))
    }
}

/// One variant of the study of Tables 2–4: its inputs, coefficients, points (or why
/// there are none) and the published cells beside the model's values.
#[pyclass(name = "PaperStudyRow", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyStudyRow(StudyRow);

#[pymethods]
impl PyStudyRow {
    /// The table of this variant (2, 3 or 4).
    #[getter]
    fn table(&self) -> u8 {
        self.0.variable.table()
    }
    /// The varied input: "l_ab", "l_be" or "m3".
    #[getter]
    fn variable(&self) -> &'static str {
        self.0.variable.name()
    }
    /// Its value.
    #[getter]
    fn value(&self) -> f64 {
        self.0.value
    }
    /// The resolved inputs of this variant.
    #[getter]
    fn inputs(&self) -> PyInputs {
        PyInputs(self.0.inputs)
    }
    /// a, b, c, d.
    #[getter]
    fn coefficients(&self) -> PyCoefficients {
        PyCoefficients(self.0.coefficients)
    }
    /// The model's points, or None when there are none (statically unstable, invalid).
    #[getter]
    fn points(&self) -> Option<PyCharacteristicPoints> {
        self.0.points.as_ref().ok().copied().map(PyCharacteristicPoints)
    }
    /// The points' statement, or the error that prevented them.
    #[getter]
    fn note(&self) -> String {
        match &self.0.points {
            Ok(p) => p.statement(),
            Err(e) => e.to_string(),
        }
    }
    /// True when this variant has no stable static position (c ≤ 0).
    #[getter]
    fn statically_unstable(&self) -> bool {
        matches!(self.0.points, Err(Error::StaticallyUnstable { .. }))
    }
    /// The c1 above which this variant is statically stable (c > 0).
    #[getter]
    fn c1_threshold(&self) -> f64 {
        Coefficients::c1_threshold(&self.0.inputs)
    }
    /// The published cells of this variant (H_A, T_A, H_B, T_B) beside the model.
    #[getter]
    fn cells<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cells = self.0.published.iter().map(|c| PyStudyCell { cell: *c, model: self.0.model_value(c) });
        PyTuple::new(py, cells)
    }
    fn __repr__(&self) -> String {
        format!(
            "StudyRow(table={}, {}={:?}: {})",
            self.0.variable.table(),
            self.0.variable.name(),
            self.0.value,
            self.note()
        )
    }
}

// ---------------------------------------------------------------------------- functions

/// Every input, in the order of the core.
#[pyfunction]
fn paper_input_specs() -> Vec<PyInputSpec> {
    INPUT_SPECS.iter().copied().map(PyInputSpec).collect()
}

/// Every input resolved against the defaults and validated.
#[pyfunction]
fn paper_resolve(inputs: &Bound<'_, PyDict>) -> PyResult<PyInputs> {
    Ok(PyInputs(resolve(inputs)?))
}

/// (a, b, c, d) by (7)–(10) as printed.
#[pyfunction]
fn paper_coefficients(inputs: &Bound<'_, PyDict>) -> PyResult<PyCoefficients> {
    Ok(PyCoefficients(coefficients(&resolve(inputs)?)))
}

/// The c1 above which c > 0 for these inputs (the given c1 is ignored).
#[pyfunction]
fn paper_c1_threshold(inputs: &Bound<'_, PyDict>) -> PyResult<f64> {
    Ok(Coefficients::c1_threshold(&resolve(inputs)?))
}

/// φ(t) of (6) from rest, exact in every regime.
#[pyfunction]
fn paper_transient<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let o = oscillator(a, b, c, d)?;
    let t = to_vec(&t);
    let phi = py.detach(|| o.transient(&t)).py()?;
    Ok(PyArray1::from_vec(py, phi))
}

/// Δz(t) = l_AB [sin(φ₀ + φ(t)) − sin(φ₀ + φ∞)], m.
#[pyfunction]
fn paper_displacement<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    l_ab: f64,
    phi0_deg: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    tillvib::error::positive("l_ab", l_ab).py()?;
    tillvib::error::finite("phi0_deg", phi0_deg).py()?;
    let o = oscillator(a, b, c, d)?;
    let t = to_vec(&t);
    let phi = py.detach(|| o.transient(&t)).py()?;
    let dz = phi.iter().map(|&p| vertical_displacement(p, o.phi_inf(), l_ab, phi0_deg)).collect();
    Ok(PyArray1::from_vec(py, dz))
}

/// Regime, φ∞, n, k, ω_d and the points A and B (or None), with a statement.
#[pyfunction]
fn paper_characteristic_points(
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    l_ab: f64,
    phi0_deg: f64,
) -> PyResult<PyCharacteristicPoints> {
    tillvib::error::positive("l_ab", l_ab).py()?;
    tillvib::error::finite("phi0_deg", phi0_deg).py()?;
    Ok(PyCharacteristicPoints(oscillator(a, b, c, d)?.characteristic_points(l_ab, phi0_deg)))
}

/// The characteristic points of resolved inputs (statically unstable: UnstableError with
/// the c1 needed).
#[pyfunction]
fn paper_points_of_inputs(inputs: &Bound<'_, PyDict>) -> PyResult<PyCharacteristicPoints> {
    let p = resolve(inputs)?;
    let o = Oscillator::from_inputs(&p).py()?;
    Ok(PyCharacteristicPoints(o.characteristic_points(p.l_ab, p.phi0_deg)))
}

/// (|X/F|, arg X/F) of (6) at each ω.
#[pyfunction]
fn paper_frequency_response<'py>(
    py: Python<'py>,
    omega: PyReadonlyArray1<'py, f64>,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
) -> PyResult<ArrayPair<'py>> {
    let o = oscillator(a, b, c, d)?;
    let w = to_vec(&omega);
    let (amp, phase) = py.detach(|| o.frequency_response(&w)).py()?;
    Ok((PyArray1::from_vec(py, amp), PyArray1::from_vec(py, phase)))
}

/// The normalised (peak 1) amplitude spectrum of φ(t) − φ∞ at each ω.
#[pyfunction]
fn paper_transient_spectrum<'py>(
    py: Python<'py>,
    omega: PyReadonlyArray1<'py, f64>,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let o = oscillator(a, b, c, d)?;
    let w = to_vec(&omega);
    let s = py.detach(|| o.transient_spectrum(&w)).py()?;
    Ok(PyArray1::from_vec(py, s))
}

/// The ω at which the transient's amplitude spectrum peaks.
#[pyfunction]
fn paper_spectrum_peak_frequency(a: f64, b: f64, c: f64, d: f64) -> PyResult<f64> {
    Ok(oscillator(a, b, c, d)?.spectrum_peak_frequency())
}

/// The published cells of Tables 2–4.
#[pyfunction]
fn paper_published() -> Vec<PyPublishedCell> {
    PUBLISHED.iter().copied().map(PyPublishedCell).collect()
}

/// The study's twelve variants beside the published cells.
#[pyfunction]
fn paper_study(inputs: &Bound<'_, PyDict>) -> PyResult<Vec<PyStudyRow>> {
    let owned = pairs(inputs)?;
    let borrowed: Vec<(&str, f64)> = owned.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    Ok(study(&borrowed).py()?.into_iter().map(PyStudyRow).collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PAPER_QUANTITIES", PyTuple::new(m.py(), QUANTITY_KEYS)?)?;
    m.add_class::<PyInputSpec>()?;
    m.add_class::<PyInputs>()?;
    m.add_class::<PyCoefficients>()?;
    m.add_class::<PyCharacteristicPoint>()?;
    m.add_class::<PyCharacteristicPoints>()?;
    m.add_class::<PyPublishedCell>()?;
    m.add_class::<PyStudyCell>()?;
    m.add_class::<PyStudyRow>()?;
    m.add_function(wrap_pyfunction!(paper_input_specs, m)?)?;
    m.add_function(wrap_pyfunction!(paper_resolve, m)?)?;
    m.add_function(wrap_pyfunction!(paper_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(paper_c1_threshold, m)?)?;
    m.add_function(wrap_pyfunction!(paper_transient, m)?)?;
    m.add_function(wrap_pyfunction!(paper_displacement, m)?)?;
    m.add_function(wrap_pyfunction!(paper_characteristic_points, m)?)?;
    m.add_function(wrap_pyfunction!(paper_points_of_inputs, m)?)?;
    m.add_function(wrap_pyfunction!(paper_frequency_response, m)?)?;
    m.add_function(wrap_pyfunction!(paper_transient_spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(paper_spectrum_peak_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(paper_published, m)?)?;
    m.add_function(wrap_pyfunction!(paper_study, m)?)?;
    Ok(())
}
