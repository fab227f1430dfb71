//! Bindings of `tillvib::mechanism` (docs/model.md §2): the `Implement` class. Parameters
//! arrive as a dict with exactly the docs/model.md §2.6 names; every conversion error names
//! the parameter. Results come back as dicts and NumPy arrays; the public
//! `tillvib.Implement` subclass wraps them.

use std::sync::OnceLock;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyType};
use tillvib::Error;
use tillvib::mechanism::{
    BaseMotion, CARRIER_PARAMETER_NAMES, CarrierParams, Hitch, Implement, ImplementParams, LinearModel, Pose,
    Roller, SoilForce, SoilInput, Texture, soil_force::SOIL_FORCE_PARAMETER_NAMES,
};

use crate::errors::{IntoPyResult, to_py};
use crate::linear::{PyEquilibrium, PyEvaluation, PyLinearModel, PyMode};

/// Every top-level name a parameter dict may hold: the core's names
/// (`tillvib::mechanism::PARAMETER_NAMES`), then the aliases (`phi0_deg`).
const TOP_KEYS: [&str; 18] = {
    use tillvib::mechanism::{PARAMETER_ALIASES, PARAMETER_NAMES};
    let mut keys = [""; 18];
    let mut i = 0;
    while i < PARAMETER_NAMES.len() {
        keys[i] = PARAMETER_NAMES[i];
        i += 1;
    }
    let mut j = 0;
    while j < PARAMETER_ALIASES.len() {
        keys[i + j] = PARAMETER_ALIASES[j];
        j += 1;
    }
    keys
};
const ROLLER_KEYS: [&str; 7] = tillvib::mechanism::ROLLER_PARAMETER_NAMES;

/// True for a Python or NumPy boolean (`numpy.bool_` is no `bool` subclass but converts
/// to a float all the same).
pub fn is_boolean(value: &Bound<'_, PyAny>) -> bool {
    value.is_instance_of::<PyBool>()
        || value.get_type().fully_qualified_name().is_ok_and(|n| n == "numpy.bool" || n == "numpy.bool_")
}

/// `value` if it is a Python or NumPy boolean (`"yes"` or `1` are refused).
pub fn flag(name: &str, value: &Bound<'_, PyAny>) -> PyResult<bool> {
    if !is_boolean(value) {
        let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
        return Err(to_py(Error::invalid(name, shown, "must be True or False")));
    }
    value.is_truthy()
}

/// `value` as an integer from 0 to `max` (a Python or NumPy integer; not a boolean, a
/// float or a string).
pub fn integer(name: &str, value: &Bound<'_, PyAny>, max: u64) -> PyResult<u64> {
    let shown = || value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    let index = if is_boolean(value) { None } else { value.call_method0("__index__").ok() };
    let Some(index) = index else {
        return Err(to_py(Error::invalid(
            name,
            shown(),
            "must be an integer (not a float, a boolean or a string)",
        )));
    };
    match index.extract::<u64>() {
        Ok(v) if v <= max => Ok(v),
        _ => Err(to_py(Error::invalid(name, shown(), format!("must be an integer from 0 to {max}")))),
    }
}

pub fn number(name: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if is_boolean(value) {
        return Err(to_py(Error::invalid(name, value.repr()?, "must be a number, not a boolean")));
    }
    value.extract::<f64>().map_err(|_| {
        let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
        to_py(Error::invalid(name, shown, "must be a number"))
    })
}

fn pair(name: &str, value: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    let shown = || value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    let items: Vec<Bound<'_, PyAny>> =
        if value.is_instance_of::<PyList>() || value.is_instance_of::<pyo3::types::PyTuple>() {
            value.try_iter()?.collect::<PyResult<_>>()?
        } else {
            return Err(to_py(Error::invalid(name, shown(), "must be a list of two numbers [x, z] in m")));
        };
    if items.len() != 2 {
        return Err(to_py(Error::invalid(name, shown(), "must be a list of two numbers [x, z] in m")));
    }
    Ok([number(&format!("{name}.x"), &items[0])?, number(&format!("{name}.z"), &items[1])?])
}

fn unknown(name: String, known: &[&str]) -> PyErr {
    to_py(Error::UnknownParameter { name, known: known.join(", ") })
}

fn missing(name: &str) -> PyErr {
    to_py(Error::MissingParameter {
        name: name.into(),
        hint: "see the docs/model.md §2.6 table or Implement.preset(...)".into(),
    })
}

fn roller(index: usize, value: &Bound<'_, PyAny>) -> PyResult<Roller> {
    let prefix = format!("rollers[{index}]");
    let dict = value.cast::<PyDict>().map_err(|_| {
        to_py(Error::invalid(
            &prefix,
            value.repr().map(|r| r.to_string()).unwrap_or_default(),
            "must be a table (dict) with keys x, z, r, k, c, p, f",
        ))
    })?;
    for key in dict.keys() {
        let key: String = key.extract()?;
        if !ROLLER_KEYS.contains(&key.as_str()) {
            return Err(unknown(format!("{prefix}.{key}"), &ROLLER_KEYS));
        }
    }
    let get = |key: &str, default: Option<f64>| -> PyResult<f64> {
        match dict.get_item(key)? {
            Some(v) => number(&format!("{prefix}.{key}"), &v),
            None => default.ok_or_else(|| missing(&format!("{prefix}.{key}"))),
        }
    };
    Ok(Roller {
        x: get("x", None)?,
        z: get("z", None)?,
        r: get("r", None)?,
        k: get("k", None)?,
        c: get("c", Some(0.0))?,
        p: get("p", Some(1.0))?,
        f: get("f", Some(0.0))?,
    })
}

/// The keys a `soil_force` table may hold: a D497 row by name, or the law's numbers.
const SOIL_FORCE_ROW_KEYS: [&str; 4] = ["implement", "texture", "width", "vertical_ratio"];

/// Parses a `soil_force` table: `{implement = "chisel-plow", texture = "medium", width,
/// vertical_ratio}` (a row of ASAE D497) or the law's own numbers `{a, b, c,
/// texture_factor, width, per_depth, vertical_ratio}` (what `to_dict` writes).
fn soil_force(value: &Bound<'_, PyAny>) -> PyResult<SoilForce> {
    let dict = value.cast::<PyDict>().map_err(|_| {
        to_py(Error::invalid(
            "soil_force",
            value.repr().map(|r| r.to_string()).unwrap_or_default(),
            "must be a table: {implement = \"chisel-plow\", texture = \"medium\", width = 1, vertical_ratio = 0} \
             or {a, b, c, texture_factor, width, per_depth, vertical_ratio}",
        ))
    })?;
    let by_row = dict.get_item("implement")?.is_some();
    let known: Vec<&str> =
        if by_row { SOIL_FORCE_ROW_KEYS.to_vec() } else { SOIL_FORCE_PARAMETER_NAMES.to_vec() };
    for key in dict.keys() {
        let key: String = key.extract()?;
        if !known.contains(&key.as_str()) {
            return Err(unknown(format!("soil_force.{key}"), &known));
        }
    }
    let num = |key: &str, default: Option<f64>| -> PyResult<f64> {
        match dict.get_item(key)? {
            Some(v) => number(&format!("soil_force.{key}"), &v),
            None => default.ok_or_else(|| missing(&format!("soil_force.{key}"))),
        }
    };
    let text = |key: &str, default: &str| -> PyResult<String> {
        match dict.get_item(key)? {
            Some(v) => v.extract::<String>().map_err(|_| {
                to_py(Error::invalid(
                    format!("soil_force.{key}"),
                    v.repr().map(|r| r.to_string()).unwrap_or_default(),
                    "must be a string",
                ))
            }),
            None => Ok(default.to_string()),
        }
    };
    let force = if by_row {
        let name = text("implement", "")?;
        let texture = Texture::parse(&text("texture", "medium")?).py()?;
        SoilForce::d497(&name, texture, 1.0, 0.0).py()?; // the row's name
        // a row of D497 gives the law's numbers, not the machine's width, the soil's
        // texture or the vertical share: each must be given
        for (key, hint) in [
            ("texture", "the soil's texture: \"fine\", \"medium\" or \"coarse\" (D497's F1, F2, F3)"),
            ("width", "the machine's width in the row's units (m, tools or rows: docs/model.md §2.12)"),
            ("vertical_ratio", "the vertical soil force over the draft (+ up, - pulled in; e.g. -0.2)"),
        ] {
            if dict.get_item(key)?.is_none() {
                return Err(to_py(Error::MissingParameter {
                    name: format!("soil_force.{key}"),
                    hint: hint.into(),
                }));
            }
        }
        SoilForce::d497(&name, texture, num("width", None)?, num("vertical_ratio", None)?).py()?
    } else {
        let per_depth = match dict.get_item("per_depth")? {
            Some(v) if is_boolean(&v) => v.is_truthy()?,
            Some(v) => {
                return Err(to_py(Error::invalid(
                    "soil_force.per_depth",
                    v.repr().map(|r| r.to_string()).unwrap_or_default(),
                    "must be true (tillage: draft per cm of depth) or false (seeding: per row)",
                )));
            }
            None => return Err(missing("soil_force.per_depth")),
        };
        let force = SoilForce {
            a: num("a", None)?,
            b: num("b", Some(0.0))?,
            c: num("c", Some(0.0))?,
            texture_factor: num("texture_factor", Some(1.0))?,
            width: num("width", Some(1.0))?,
            per_depth,
            vertical_ratio: num("vertical_ratio", Some(0.0))?,
        };
        force.validate().py()?;
        force
    };
    Ok(force)
}

fn soil_force_dict<'py>(py: Python<'py>, f: &SoilForce) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("a", f.a)?;
    d.set_item("b", f.b)?;
    d.set_item("c", f.c)?;
    d.set_item("texture_factor", f.texture_factor)?;
    d.set_item("width", f.width)?;
    d.set_item("per_depth", f.per_depth)?;
    d.set_item("vertical_ratio", f.vertical_ratio)?;
    Ok(d)
}

/// Parses a parameter dict (docs/model.md §2.6 names) into validated core parameters.
fn parse(dict: &Bound<'_, PyDict>) -> PyResult<ImplementParams> {
    for key in dict.keys() {
        let key: String = key.extract().map_err(|_| {
            let shown = key.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
            to_py(Error::invalid("params", shown, "parameter names must be strings"))
        })?;
        if !TOP_KEYS.contains(&key.as_str()) {
            return Err(unknown(key, &TOP_KEYS[..17]));
        }
    }
    let item = |key: &str| dict.get_item(key);
    let num = |key: &str, default: Option<f64>| -> PyResult<f64> {
        match item(key)? {
            Some(v) => number(key, &v),
            None => default.ok_or_else(|| missing(key)),
        }
    };
    let hitch = match item("hitch")? {
        Some(v) => {
            let text: String = v.extract().map_err(|_| {
                to_py(Error::invalid(
                    "hitch",
                    v.repr().map(|r| r.to_string()).unwrap_or_default(),
                    "must be \"pin\" or \"parallelogram\"",
                ))
            })?;
            Hitch::parse(&text).py()?
        }
        None => return Err(missing("hitch")),
    };
    let phi0 = match (item("phi0")?, item("phi0_deg")?) {
        (Some(_), Some(_)) => {
            return Err(to_py(Error::invalid(
                "phi0_deg",
                "given with phi0",
                "give either phi0 (rad) or phi0_deg, not both",
            )));
        }
        (Some(v), None) => number("phi0", &v)?,
        (None, Some(v)) => number("phi0_deg", &v)?.to_radians(),
        (None, None) => return Err(missing("phi0")),
    };
    let e = pair("e", &item("e")?.ok_or_else(|| missing("e"))?)?;
    let w = pair("w", &item("w")?.ok_or_else(|| missing("w"))?)?;
    let rollers_value = item("rollers")?.ok_or_else(|| missing("rollers"))?;
    let list: Vec<Bound<'_, PyAny>> = match rollers_value.cast::<PyList>() {
        Ok(l) => l.iter().collect(),
        Err(_) => match rollers_value.cast::<pyo3::types::PyTuple>() {
            Ok(t) => t.iter().collect(),
            Err(_) => {
                return Err(to_py(Error::invalid(
                    "rollers",
                    rollers_value.repr()?,
                    "must be a list of two roller tables",
                )));
            }
        },
    };
    if list.len() != 2 {
        return Err(to_py(Error::invalid(
            "rollers",
            format!("a list of {} rollers", list.len()),
            "give exactly two rollers, front (O) then rear (O1)",
        )));
    }
    let params = ImplementParams {
        hitch,
        h_a: num("h_a", None)?,
        l_ab: num("l_ab", None)?,
        phi0,
        m: num("m", None)?,
        i_e: num("i_e", None)?,
        e,
        w,
        rollers: [roller(0, &list[0])?, roller(1, &list[1])?],
        c3: num("c3", Some(0.0))?,
        k3: num("k3", Some(0.0))?,
        p_z: num("p_z", Some(0.0))?,
        p_x: num("p_x", Some(0.0))?,
        k_h: num("k_h", Some(0.0))?,
        c_h: num("c_h", Some(0.0))?,
        tau_h: num("tau_h", Some(0.0))?,
        soil_force: match item("soil_force")? {
            Some(v) if !v.is_none() => Some(soil_force(&v)?),
            _ => None,
        },
    };
    Ok(params)
}

/// A carrier given as a preset name (`"row-crop-tractor"`) or a table of the
/// docs/model.md §2.11 names; `None` for no carrier.
fn parse_carrier(value: &Bound<'_, PyAny>) -> PyResult<Option<CarrierParams>> {
    if value.is_none() {
        return Ok(None);
    }
    if let Ok(name) = value.extract::<String>() {
        return CarrierParams::preset(&name).py().map(Some);
    }
    let dict = value.cast::<PyDict>().map_err(|_| {
        to_py(Error::invalid(
            "carrier",
            value.repr().map(|r| r.to_string()).unwrap_or_default(),
            "must be a preset name (\"row-crop-tractor\") or a table with keys m, i_p, wheelbase, l_cg, k_f, \
             c_f, k_r, c_r, l_ra",
        ))
    })?;
    let mut base = None;
    for key in dict.keys() {
        let key: String = key.extract()?;
        if key == "preset" {
            let value = dict.get_item("preset")?;
            let name: String = match value.as_ref().map(|v| v.extract::<String>()) {
                Some(Ok(name)) => name,
                _ => {
                    let shown = value
                        .map(|v| v.repr().map(|r| r.to_string()).unwrap_or_default())
                        .unwrap_or_default();
                    return Err(to_py(Error::invalid(
                        "carrier.preset",
                        shown,
                        "must be a preset name, \"row-crop-tractor\"",
                    )));
                }
            };
            base = Some(CarrierParams::preset(&name).py()?);
        } else if !CARRIER_PARAMETER_NAMES.contains(&key.as_str()) {
            return Err(unknown(format!("carrier.{key}"), &CARRIER_PARAMETER_NAMES));
        }
    }
    let get = |key: &str, default: Option<f64>| -> PyResult<f64> {
        match dict.get_item(key)? {
            Some(v) => number(&format!("carrier.{key}"), &v),
            None => default.ok_or_else(|| {
                to_py(Error::MissingParameter {
                    name: format!("carrier.{key}"),
                    hint: "see the docs/model.md §2.11 table, or give preset = \"row-crop-tractor\"".into(),
                })
            }),
        }
    };
    let b = base.as_ref();
    Ok(Some(CarrierParams {
        m: get("m", b.map(|c| c.m))?,
        i_p: get("i_p", b.map(|c| c.i_p))?,
        wheelbase: get("wheelbase", b.map(|c| c.wheelbase))?,
        l_cg: get("l_cg", b.map(|c| c.l_cg))?,
        k_f: get("k_f", b.map(|c| c.k_f))?,
        c_f: get("c_f", Some(b.map_or(0.0, |c| c.c_f)))?,
        k_r: get("k_r", b.map(|c| c.k_r))?,
        c_r: get("c_r", Some(b.map_or(0.0, |c| c.c_r)))?,
        l_ra: get("l_ra", b.map(|c| c.l_ra))?,
    }))
}

fn carrier_values(c: &CarrierParams) -> [f64; 9] {
    [c.m, c.i_p, c.wheelbase, c.l_cg, c.k_f, c.c_f, c.k_r, c.c_r, c.l_ra]
}

fn carrier_dict<'py>(py: Python<'py>, c: &CarrierParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, value) in CARRIER_PARAMETER_NAMES.iter().zip(carrier_values(c)) {
        d.set_item(*key, value)?;
    }
    Ok(d)
}

/// The parameter dict of an implement, with a `carrier` table only when it has one.
fn implement_dict<'py>(py: Python<'py>, imp: &Implement) -> PyResult<Bound<'py, PyDict>> {
    let d = params_dict(py, imp.params())?;
    if let Some(c) = imp.carrier() {
        d.set_item("carrier", carrier_dict(py, c)?)?;
    }
    Ok(d)
}

fn base_motion(values: &[f64]) -> PyResult<BaseMotion<f64>> {
    if values.len() != 6 {
        return Err(to_py(Error::invalid(
            "base",
            format!("{values:?}"),
            "must have six entries: z_A, dz_A/dt, d2z_A/dt2 (m, m/s, m/s2), pitch, its rate and acceleration \
             (rad, rad/s, rad/s2)",
        )));
    }
    let v: Vec<f64> =
        values.iter().map(|x| tillvib::error::finite("base", *x)).collect::<tillvib::Result<_>>().py()?;
    Ok(BaseMotion { z: v[0], z_rate: v[1], z_acc: v[2], pitch: v[3], pitch_rate: v[4], pitch_acc: v[5] })
}

fn params_dict<'py>(py: Python<'py>, p: &ImplementParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("hitch", p.hitch.name())?;
    d.set_item("h_a", p.h_a)?;
    d.set_item("l_ab", p.l_ab)?;
    d.set_item("phi0", p.phi0)?;
    d.set_item("m", p.m)?;
    d.set_item("i_e", p.i_e)?;
    d.set_item("e", p.e.to_vec())?;
    d.set_item("w", p.w.to_vec())?;
    let rollers = PyList::empty(py);
    for r in &p.rollers {
        let rd = PyDict::new(py);
        for (key, value) in ROLLER_KEYS.iter().zip([r.x, r.z, r.r, r.k, r.c, r.p, r.f]) {
            rd.set_item(*key, value)?;
        }
        rollers.append(rd)?;
    }
    d.set_item("rollers", rollers)?;
    for (key, value) in [
        ("c3", p.c3),
        ("k3", p.k3),
        ("p_z", p.p_z),
        ("p_x", p.p_x),
        ("k_h", p.k_h),
        ("c_h", p.c_h),
        ("tau_h", p.tau_h),
    ] {
        d.set_item(key, value)?;
    }
    if let Some(force) = &p.soil_force {
        d.set_item("soil_force", soil_force_dict(py, force)?)?;
    }
    Ok(d)
}

fn state(name: &str, values: &[f64], dof: usize) -> PyResult<[f64; 2]> {
    if values.len() != dof && values.len() != 2 {
        return Err(to_py(Error::invalid(
            name,
            format!("{values:?}"),
            format!("must have {dof} entries (one per coordinate)"),
        )));
    }
    // a one-coordinate implement takes the two-entry state form only with γ = 0 in it
    if values.len() > dof && values[dof..].iter().any(|v| *v != 0.0) {
        return Err(to_py(Error::invalid(
            name,
            format!("{values:?}"),
            format!(
                "this implement has {dof} coordinate(s) (parallelogram hitch: phi only), so the entries after the \
                 first {dof} would be ignored: give {dof} entries (or 0 for the rest)"
            ),
        )));
    }
    let mut out = [0.0; 2];
    for (i, v) in values.iter().enumerate() {
        out[i] = tillvib::error::finite(name, *v).py()?;
    }
    Ok(out)
}

fn triple(name: &str, values: &[f64]) -> PyResult<[f64; 3]> {
    if values.len() != 3 {
        return Err(to_py(Error::invalid(name, format!("{values:?}"), "must have three entries: O, O1, W")));
    }
    let mut out = [0.0; 3];
    for (i, v) in values.iter().enumerate() {
        out[i] = tillvib::error::finite(name, *v).py()?;
    }
    Ok(out)
}

/// A towed implement: planar rigid-body model of docs/model.md §2.
#[pyclass(name = "Implement", module = "tillvib._core", subclass, frozen)]
#[derive(Debug, Clone)]
pub struct PyImplement {
    /// The validated core implement (engine bindings read it through `PyRef`).
    pub inner: Implement,
    /// The linear model, linearised once on first use (the implement is immutable).
    linear: OnceLock<tillvib::Result<LinearModel>>,
    /// `inner` bound to a travel speed by `at_speed` (set once, right after creation).
    bound: OnceLock<Implement>,
}

impl PyImplement {
    fn wrap(inner: Implement) -> PyImplement {
        PyImplement { inner, linear: OnceLock::new(), bound: OnceLock::new() }
    }

    /// The implement, at its bound speed if it has one.
    pub fn implement(&self) -> &Implement {
        self.bound.get().unwrap_or(&self.inner)
    }

    fn build(params: ImplementParams, carrier: Option<CarrierParams>) -> PyResult<PyImplement> {
        let mut inner = Implement::new(params).py()?;
        if let Some(c) = carrier {
            inner = inner.with_carrier(c).py()?;
        }
        Ok(PyImplement::wrap(inner))
    }

    /// The linear model about the flat-soil equilibrium, computed once.
    fn linear(&self) -> PyResult<&LinearModel> {
        self.linear.get_or_init(|| self.implement().linearize()).as_ref().map_err(|e| to_py(e.clone()))
    }
}

#[pymethods]
impl PyImplement {
    #[new]
    #[pyo3(signature = (**params))]
    fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let Some(params) = params else { return Err(missing("hitch")) };
        let carrier = match params.get_item("carrier")? {
            Some(value) => {
                let carrier = parse_carrier(&value)?;
                let rest = params.copy()?;
                rest.del_item("carrier")?;
                return PyImplement::build(parse(&rest)?, carrier);
            }
            None => None,
        };
        PyImplement::build(parse(params)?, carrier)
    }

    /// Builds an implement from a parameter dict (docs/model.md §2.6 names).
    #[classmethod]
    fn from_dict<'py>(cls: &Bound<'py, PyType>, params: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
        cls.call((), Some(params))
    }

    /// A documented example implement: `"row-unit"` or `"cultivator"`, optionally on a
    /// carrier (a preset name such as `"row-crop-tractor"` or a table).
    #[classmethod]
    #[pyo3(signature = (name, carrier = None))]
    fn preset<'py>(
        cls: &Bound<'py, PyType>,
        name: &str,
        carrier: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let params = tillvib::mechanism::presets::params(name).py()?;
        let d = params_dict(cls.py(), &params)?;
        if let Some(c) = carrier
            && !c.is_none()
        {
            d.set_item("carrier", c)?;
        }
        cls.call((), Some(&d))
    }

    /// The parameters as a dict with the docs/model.md §2.6 names (angles in rad), and a
    /// `carrier` table (docs/model.md §2.11) when the implement has one.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        implement_dict(py, &self.inner)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let from_dict = slf.get_type().getattr("from_dict")?;
        Ok((from_dict, (implement_dict(slf.py(), &slf.get().inner)?,)))
    }

    /// The carrying vehicle's parameters (docs/model.md §2.11), or `None`.
    #[getter]
    fn carrier<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner.carrier().map(|c| carrier_dict(py, c)).transpose()
    }

    /// The carrying vehicle's own modes (heave and pitch on its tyres), slowest first;
    /// empty without a carrier.
    fn carrier_modes(&self) -> PyResult<Vec<PyMode>> {
        Ok(self.linear()?.carrier_modes().into_iter().map(|inner| PyMode { inner }).collect())
    }

    /// X of the carrier's front and rear tyre contact points relative to A, m.
    fn tyre_offsets(&self) -> PyResult<(f64, f64)> {
        let c = self.inner.carrier().ok_or_else(|| {
            to_py(Error::invalid("carrier", "None", "the implement has no carrier: give carrier=... first"))
        })?;
        let x = c.tyre_offsets();
        Ok((x[0], x[1]))
    }

    /// The carrier's accelerations (z̈_c, θ̈_c) at state y = (z_c, θ_c), ẏ over the tyre
    /// heights and rates (front, rear): docs/model.md §2.11.
    fn carrier_accelerations(
        &self,
        y: Vec<f64>,
        yd: Vec<f64>,
        heights: Vec<f64>,
        rates: Vec<f64>,
    ) -> PyResult<(f64, f64)> {
        let c = self.inner.carrier().ok_or_else(|| {
            to_py(Error::invalid("carrier", "None", "the implement has no carrier: give carrier=... first"))
        })?;
        let two = |name: &str, v: &[f64]| -> PyResult<[f64; 2]> { state(name, v, 2) };
        let a =
            c.accelerations(two("y", &y)?, two("yd", &yd)?, two("heights", &heights)?, two("rates", &rates)?);
        Ok((a[0], a[1]))
    }

    fn __repr__(&self) -> String {
        let p = self.inner.params();
        format!("Implement(hitch={:?}, m={}, l_ab={})", p.hitch.name(), p.m, p.l_ab)
    }

    /// This implement at travel speed `speed` (m/s), an implement of the same class: its
    /// working body's soil force (`soil_force`, docs/model.md §2.12) is evaluated there,
    /// so its equilibrium, modes and linear model follow it. Without a `soil_force` the
    /// speed changes no result.
    fn at_speed<'py>(slf: &Bound<'py, Self>, speed: f64) -> PyResult<Bound<'py, PyAny>> {
        let bound = slf.get().inner.at_speed(speed).py()?;
        let obj = slf.get_type().call((), Some(&implement_dict(slf.py(), &slf.get().inner)?))?;
        let cell = obj.cast::<PyImplement>()?;
        let _ = cell.get().bound.set(bound);
        Ok(obj)
    }

    /// The travel speed bound by `at_speed`, m/s (`None` if not bound).
    #[getter]
    fn speed(&self) -> Option<f64> {
        self.implement().speed()
    }

    /// The working body's speed- and depth-dependent soil force as its parameter table
    /// (`None`: p_x and p_z alone, constant).
    #[getter]
    fn soil_force<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner.params().soil_force.as_ref().map(|f| soil_force_dict(py, f)).transpose()
    }

    /// `"pin"` or `"parallelogram"`.
    #[getter]
    fn hitch(&self) -> &'static str {
        self.inner.hitch().name()
    }

    /// Number of generalized coordinates.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// Set working depth h_W,ref = −Z_W at q = 0, m.
    #[getter]
    fn set_depth(&self) -> f64 {
        self.inner.set_depth()
    }

    /// X of O, O1, W relative to A in the reference posture, m.
    fn track_offsets(&self) -> (f64, f64, f64) {
        let x = self.inner.track_offsets();
        (x[0], x[1], x[2])
    }

    /// The nonlinear model at one state (docs/model.md §2.3).
    #[pyo3(signature = (q, qd, heights = vec![0.0; 3], rates = vec![0.0; 3], bilateral = false, base = None))]
    fn accelerations(
        &self,
        q: Vec<f64>,
        qd: Vec<f64>,
        heights: Vec<f64>,
        rates: Vec<f64>,
        bilateral: bool,
        base: Option<Vec<f64>>,
    ) -> PyResult<PyEvaluation> {
        let dof = self.inner.dof();
        let soil = SoilInput { height: triple("heights", &heights)?, rate: triple("rates", &rates)? };
        let (q, qd) = (state("q", &q, dof)?, state("qd", &qd, dof)?);
        let imp = self.implement();
        imp.check_speed_bound().py()?;
        if let Some(base) = base {
            if bilateral {
                return Err(to_py(Error::invalid(
                    "bilateral",
                    "True",
                    "the moving-hitch equations have unilateral contact only: give base or bilateral, not both",
                )));
            }
            let e = imp.evaluate_moving(q, qd, &soil, &base_motion(&base)?);
            return Ok(PyEvaluation { qdd: e.qdd, roller_force: e.roller_force, depth: e.depth, dof });
        }
        let e = if bilateral { imp.evaluate_bilateral(q, qd, &soil) } else { imp.evaluate(q, qd, &soil) };
        Ok(PyEvaluation { qdd: e.qdd, roller_force: e.roller_force, depth: e.depth, dof })
    }

    /// Static equilibrium for constant soil heights [O, O1, W] (flat soil by default).
    #[pyo3(signature = (heights = vec![0.0; 3]))]
    fn equilibrium(&self, heights: Vec<f64>) -> PyResult<PyEquilibrium> {
        let inner = self.implement().equilibrium_on(triple("heights", &heights)?).py()?;
        Ok(PyEquilibrium { inner, dof: self.inner.dof() })
    }

    /// The exact linear model about the flat-soil equilibrium (linearised once).
    fn linearize(&self) -> PyResult<PyLinearModel> {
        Ok(PyLinearModel {
            inner: self.linear()?.clone(),
            hitch: self.inner.hitch(),
            soil: self.implement().soil_gains().py()?,
        })
    }

    /// Modes of the linear model, slowest first.
    fn modes(&self) -> PyResult<Vec<PyMode>> {
        Ok(self.linear()?.modes().into_iter().map(|inner| PyMode { inner }).collect())
    }

    /// Delays τ of O, O1, W behind the front-most point at `speed` (m/s), s.
    fn track_delays(&self, speed: f64) -> PyResult<(f64, f64, f64)> {
        let t = self.inner.track_delays(speed).py()?;
        Ok((t[0], t[1], t[2]))
    }

    /// The positions of the implement's points at coordinates `q` over soil heights
    /// `heights` [O, O1, W] (flat soil by default), for drawing it to scale.
    #[pyo3(signature = (q, heights = vec![0.0; 3]))]
    fn pose(&self, q: Vec<f64>, heights: Vec<f64>) -> PyResult<PyPose> {
        let q = state("q", &q, self.inner.dof())?;
        Ok(PyPose { inner: self.inner.pose(q, triple("heights", &heights)?) })
    }
}

/// Where the implement's points are at one state (docs/model.md §2.1): X relative to
/// the hitch pivot A, Z absolute (0 at the mean soil surface), m.
#[pyclass(name = "Pose", module = "tillvib._core", frozen)]
#[derive(Debug, Clone)]
pub struct PyPose {
    inner: Pose,
}

fn point(p: [f64; 2]) -> (f64, f64) {
    (p[0], p[1])
}

#[pymethods]
impl PyPose {
    /// The coordinates (φ, γ), rad (γ = 0 for a parallelogram hitch).
    #[getter]
    fn q(&self) -> (f64, f64) {
        point(self.inner.q)
    }
    /// The hitch pivot A = (0, h_a), m.
    #[getter]
    fn hitch(&self) -> (f64, f64) {
        point(self.inner.hitch)
    }
    /// The joint B at the end of the hitch link, m.
    #[getter]
    fn joint(&self) -> (f64, f64) {
        point(self.inner.joint)
    }
    /// The centre of mass E, m.
    #[getter]
    fn centre_of_mass(&self) -> (f64, f64) {
        point(self.inner.centre_of_mass)
    }
    /// The working-body tip W, m.
    #[getter]
    fn tip(&self) -> (f64, f64) {
        point(self.inner.tip)
    }
    /// The roller axles, front (O) then rear (O1), m.
    #[getter]
    fn axles(&self) -> ((f64, f64), (f64, f64)) {
        (point(self.inner.axles[0]), point(self.inner.axles[1]))
    }
    /// The roller radii, front then rear, m.
    #[getter]
    fn radius(&self) -> (f64, f64) {
        point(self.inner.radius)
    }
    /// The soil heights under O, O1, W, m.
    #[getter]
    fn soil(&self) -> (f64, f64, f64) {
        let s = self.inner.soil;
        (s[0], s[1], s[2])
    }
    /// The soil under each axle, (X_i, ξ_i), m.
    #[getter]
    fn contact(&self) -> ((f64, f64), (f64, f64)) {
        (point(self.inner.contact[0]), point(self.inner.contact[1]))
    }
    /// Penetrations δ_i = ξ_i − (Z_i − r_i), m (negative: clear of the soil).
    #[getter]
    fn penetration(&self) -> (f64, f64) {
        point(self.inner.penetration)
    }
    /// Whether each roller touches the soil (δ_i > 0).
    #[getter]
    fn in_contact(&self) -> (bool, bool) {
        (self.inner.in_contact[0], self.inner.in_contact[1])
    }
    /// The working depth h_W = ξ_W − Z_W, m.
    #[getter]
    fn depth(&self) -> f64 {
        self.inner.depth
    }
    fn __repr__(&self) -> String {
        let p = &self.inner;
        format!(
            "Pose(joint=({:.4}, {:.4}) m, tip=({:.4}, {:.4}) m, in_contact={:?}, depth={:.4} m)",
            p.joint[0], p.joint[1], p.tip[0], p.tip[1], p.in_contact, p.depth
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyImplement>()?;
    m.add_class::<PyPose>()?;
    m.add("IMPLEMENT_PRESETS", tillvib::mechanism::presets::NAMES.to_vec())?;
    m.add("CARRIER_PRESETS", tillvib::mechanism::CARRIER_PRESETS.to_vec())?;
    m.add("CARRIER_PARAMETERS", CARRIER_PARAMETER_NAMES.to_vec())?;
    // The parameter names, once, for the configuration files (`tillvib.config`).
    m.add("IMPLEMENT_PARAMETERS", tillvib::mechanism::PARAMETER_NAMES.to_vec())?;
    m.add("IMPLEMENT_PARAMETER_ALIASES", tillvib::mechanism::PARAMETER_ALIASES.to_vec())?;
    m.add("ROLLER_PARAMETERS", ROLLER_KEYS.to_vec())?;
    m.add("PAIR_COMPONENTS", tillvib::mechanism::PAIR_COMPONENTS.to_vec())?;
    // Each parameter's unit, for displays and exports (`tillvib.display`).
    let units = |names: &[&str], units: &[&str]| -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(m.py());
        for (name, unit) in names.iter().zip(units) {
            d.set_item(name, unit)?;
        }
        Ok(d)
    };
    use tillvib::mechanism::{PARAMETER_NAMES, PARAMETER_UNITS, ROLLER_PARAMETER_UNITS};
    m.add("IMPLEMENT_PARAMETER_UNITS", units(&PARAMETER_NAMES, &PARAMETER_UNITS)?)?;
    m.add("ROLLER_PARAMETER_UNITS", units(&ROLLER_KEYS, &ROLLER_PARAMETER_UNITS)?)?;
    m.add(
        "CARRIER_PARAMETER_UNITS",
        units(&CARRIER_PARAMETER_NAMES, &tillvib::mechanism::CARRIER_PARAMETER_UNITS)?,
    )?;
    use tillvib::mechanism::soil_force::SOIL_FORCE_PARAMETER_UNITS;
    m.add("SOIL_FORCE_PARAMETERS", SOIL_FORCE_PARAMETER_NAMES.to_vec())?;
    m.add("SOIL_FORCE_PARAMETER_UNITS", units(&SOIL_FORCE_PARAMETER_NAMES, &SOIL_FORCE_PARAMETER_UNITS)?)?;
    // ASAE D497's draft table, as the core holds it (docs/model.md §2.12).
    let table = PyDict::new(m.py());
    for row in tillvib::mechanism::D497 {
        let d = PyDict::new(m.py());
        d.set_item("width_unit", row.width_unit)?;
        d.set_item("a", row.a)?;
        d.set_item("b", row.b)?;
        d.set_item("c", row.c)?;
        d.set_item("texture", row.texture.to_vec())?;
        d.set_item("per_depth", row.per_depth)?;
        table.set_item(row.name, d)?;
    }
    m.add("SOIL_FORCE_D497", table)?;
    Ok(())
}
