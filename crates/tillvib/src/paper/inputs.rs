//! The inputs of the paper's formulas (docs/model.md §1.1): Table 1 under the docs/model.md names,
//! and every symbol that (7)–(10) use but Table 1 does not give, each an explicit input
//! with its documented default. `c1` has no value in the paper and no default here.
//!
//! Angles are given in degrees (names ending in `_deg`), as the paper prints them; the
//! "180" of the formulas is 180°.

use crate::error::{Error, Result};

/// What a valid value of an input is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any finite number.
    Finite,
    /// A finite number greater than zero (lengths in denominators, the tool's mass).
    Positive,
    /// A finite number, zero or greater (viscosities, stiffnesses, l_be which Table 3 sets to 0).
    NonNegative,
}

/// Where an input's value comes from when it is not given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DefaultValue {
    /// A number (Table 1).
    Value(f64),
    /// The value of another input (e.g. `k1` defaults to `k_k`), after that one is resolved.
    SameAs(&'static str),
    /// No default: the value must be given (or identified); the text says where it can come from.
    Required(&'static str),
}

/// One input of the paper layer: its name, the paper's symbol, its default, unit and rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputSpec {
    /// The name used everywhere in tillvib (Python keyword arguments, tables).
    pub name: &'static str,
    /// The symbol as the paper prints it.
    pub symbol: &'static str,
    /// Where the value comes from when it is not given.
    pub default: DefaultValue,
    /// Unit as printed in the paper's Table 1 (the formulas use the numbers as printed).
    pub unit: &'static str,
    /// Validity rule.
    pub rule: Rule,
    /// True for the inputs that Table 1 gives.
    pub in_table1: bool,
    /// What the input is.
    pub note: &'static str,
}

const C1_HINT: &str = "the paper gives no value for c1 (a hitch/suspension stiffness); \
pass c1=... or estimate it from the published tables with tillvib.paper.identify()";

macro_rules! spec {
    ($name:literal, $sym:literal, $def:expr, $unit:literal, $rule:ident, $t1:literal, $note:literal) => {
        InputSpec {
            name: $name,
            symbol: $sym,
            default: $def,
            unit: $unit,
            rule: Rule::$rule,
            in_table1: $t1,
            note: $note,
        }
    };
}

use DefaultValue::{Required, SameAs, Value};

/// Every input, in a fixed order (the order of [`Inputs::to_array`]).
pub const INPUT_SPECS: &[InputSpec] = &[
    spec!("l_ab", "l_AB", Value(0.5), "m", Positive, true, "hitch link length"),
    spec!("l_be", "l_BE", Value(0.25), "m", NonNegative, true, "distance B to the centre of mass E"),
    spec!("l_bd", "l_BD", Value(0.24), "m", Positive, true, "link BD"),
    spec!("l_bd1", "l_BD1", Value(0.3), "m", Positive, true, "link BD1"),
    spec!("l_on", "l_ON", Value(0.24), "m", Positive, true, "link ON"),
    spec!("l_bn", "l_BN", Value(0.25), "m", Positive, true, "link BN"),
    spec!("l_od", "l_OD", Value(0.22), "m", Positive, true, "lever OD of the front roller"),
    spec!("l_o1d1", "l_O1D1", Value(0.37), "m", Positive, true, "lever O1D1 of the rear roller"),
    spec!("k3", "k_3", Value(10.0), "kg/m·s", NonNegative, true, "viscosity of the working body"),
    spec!("k_k", "k_k", Value(18.0), "kg/m·s", NonNegative, true, "viscosity of the support wheel"),
    spec!("c3", "c_3", Value(1000.0), "N/m²", NonNegative, true, "elasticity of the working body"),
    spec!("phi0_deg", "φ_0", Value(15.0), "degree", Finite, true, "angle of the link AB"),
    spec!("gamma0_deg", "γ_0", Value(40.0), "degree", Finite, true, "angle of the link BE"),
    spec!("theta0_deg", "θ_0", Value(0.0), "degree", Finite, true, "angle of the link D1O1"),
    spec!("rho0_deg", "ρ_0", Value(75.0), "degree", Finite, true, "angle ρ_0"),
    spec!("d0_deg", "d_0", Value(70.0), "degree", Finite, true, "angle of the link BD"),
    spec!("d01_deg", "d_01", Value(80.0), "degree", Finite, true, "angle of the link BD1"),
    spec!(
        "m3",
        "M_3",
        Value(100.0),
        "N",
        Positive,
        true,
        "the tool's weight, used as printed (as a mass in (7))"
    ),
    spec!("p_z", "P_z", Value(100.0), "kN", Finite, true, "vertical resistance of the working body"),
    spec!("r_k", "R_k", Value(100.0), "kN", Finite, true, "resistance of the front support wheel"),
    spec!("p_x", "P_x", Value(20.0), "kN", Finite, true, "horizontal resistance of the working body"),
    spec!(
        "c1",
        "c_1",
        Required(C1_HINT),
        "as printed",
        NonNegative,
        false,
        "hitch/suspension stiffness in (9)"
    ),
    spec!("k1", "k_1", SameAs("k_k"), "kg/m·s", NonNegative, false, "support-wheel viscosity in (8), (9)"),
    spec!("q", "Q", SameAs("m3"), "N", NonNegative, false, "the tool's weight in (10)"),
    spec!("r_x", "R_x", SameAs("p_x"), "kN", Finite, false, "horizontal working-body resistance in (10)"),
    spec!("r_z", "R_z", SameAs("p_z"), "kN", Finite, false, "vertical working-body resistance in (10)"),
    spec!("r_k1", "R_k1", SameAs("r_k"), "kN", Finite, false, "resistance of the rear support wheel in (10)"),
    spec!("L_ON", "L_ON", SameAs("l_on"), "m", Positive, false, "L_ON of (7) and (9)"),
    spec!("L_OD", "L_OD", SameAs("l_od"), "m", Positive, false, "L_OD of (9)"),
    spec!("L_O1D1", "L_O1D1", SameAs("l_o1d1"), "m", Positive, false, "L_O1D1 of (9)"),
    spec!("theta_deg", "θ", SameAs("theta0_deg"), "degree", Finite, false, "the θ (without 0) of (9)"),
];

/// Number of inputs.
pub const N_INPUTS: usize = 31;

/// Every input of (7)–(10), resolved and validated. Build it with [`Inputs::resolve`].
///
/// Each field is the input of [`INPUT_SPECS`] with the same name; `big_l_on`,
/// `big_l_od`, `big_l_o1d1` are the inputs `L_ON`, `L_OD`, `L_O1D1` (upper case, as (7)
/// and (9) print them, beside Table 1's lower-case `l_on`, `l_od`, `l_o1d1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    pub l_ab: f64,
    pub l_be: f64,
    pub l_bd: f64,
    pub l_bd1: f64,
    pub l_on: f64,
    pub l_bn: f64,
    pub l_od: f64,
    pub l_o1d1: f64,
    pub k3: f64,
    pub k_k: f64,
    pub c3: f64,
    pub phi0_deg: f64,
    pub gamma0_deg: f64,
    pub theta0_deg: f64,
    pub rho0_deg: f64,
    pub d0_deg: f64,
    pub d01_deg: f64,
    pub m3: f64,
    pub p_z: f64,
    pub r_k: f64,
    pub p_x: f64,
    pub c1: f64,
    pub k1: f64,
    pub q: f64,
    pub r_x: f64,
    pub r_z: f64,
    pub r_k1: f64,
    pub big_l_on: f64,
    pub big_l_od: f64,
    pub big_l_o1d1: f64,
    pub theta_deg: f64,
}

fn known_names() -> String {
    INPUT_SPECS.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
}

/// Position of `name` in [`INPUT_SPECS`], or an [`Error::UnknownParameter`].
pub fn index_of(name: &str) -> Result<usize> {
    INPUT_SPECS
        .iter()
        .position(|s| s.name == name)
        .ok_or_else(|| Error::UnknownParameter { name: name.to_string(), known: known_names() })
}

/// Checks `value` against the rule of the input `name`.
pub fn check(spec: &InputSpec, value: f64) -> Result<f64> {
    match spec.rule {
        Rule::Finite => crate::error::finite(spec.name, value),
        Rule::Positive => crate::error::positive(spec.name, value),
        Rule::NonNegative => crate::error::non_negative(spec.name, value),
    }
}

impl Inputs {
    /// Resolves `given` (name, value) pairs against the defaults of [`INPUT_SPECS`]:
    /// unknown names, repeated names, a missing `c1` and invalid values are errors that
    /// name the input. Derived defaults (`k1` = `k_k`, `q` = `m3`, ...) follow the
    /// resolved value of their source, so varying `m3` also varies `q` unless `q` is given.
    pub fn resolve(given: &[(&str, f64)]) -> Result<Inputs> {
        let mut set: [Option<f64>; N_INPUTS] = [None; N_INPUTS];
        for &(name, value) in given {
            let i = index_of(name)?;
            if set[i].is_some() {
                return Err(Error::invalid(name, value, "is given twice; give each input once"));
            }
            set[i] = Some(check(&INPUT_SPECS[i], value)?);
        }
        let mut values = [0.0; N_INPUTS];
        // Plain defaults first, so that every SameAs source is resolved before it is read.
        for (i, spec) in INPUT_SPECS.iter().enumerate() {
            values[i] = match (set[i], spec.default) {
                (Some(v), _) => v,
                (None, Value(v)) => v,
                (None, Required(hint)) => {
                    return Err(Error::MissingParameter {
                        name: spec.name.to_string(),
                        hint: hint.to_string(),
                    });
                }
                (None, SameAs(_)) => continue,
            };
        }
        for (i, spec) in INPUT_SPECS.iter().enumerate() {
            if let (None, SameAs(source)) = (set[i], spec.default) {
                let value = values[index_of(source)?];
                values[i] = check(spec, value)?;
            }
        }
        let inputs = Inputs::from_array(&values);
        inputs.check_denominator()?;
        Ok(inputs)
    }

    /// The common denominator D = cos(180° − γ₀ − d₀ − θ₀) of (7), (9), (10).
    pub fn denominator_d(&self) -> f64 {
        (180.0 - self.gamma0_deg - self.d0_deg - self.theta0_deg).to_radians().cos()
    }

    fn check_denominator(&self) -> Result<()> {
        let d = self.denominator_d();
        if d.abs() < 1e-9 {
            return Err(Error::invalid(
                "gamma0_deg",
                self.gamma0_deg,
                format!(
                    "with d0_deg = {} and theta0_deg = {}, cos(180° − γ₀ − d₀ − θ₀) = {d:.3e} ≈ 0 divides \
                     (7), (9) and (10); change gamma0_deg, d0_deg or theta0_deg",
                    self.d0_deg, self.theta0_deg
                ),
            ));
        }
        Ok(())
    }

    /// The values in the order of [`INPUT_SPECS`].
    pub fn to_array(&self) -> [f64; N_INPUTS] {
        [
            self.l_ab,
            self.l_be,
            self.l_bd,
            self.l_bd1,
            self.l_on,
            self.l_bn,
            self.l_od,
            self.l_o1d1,
            self.k3,
            self.k_k,
            self.c3,
            self.phi0_deg,
            self.gamma0_deg,
            self.theta0_deg,
            self.rho0_deg,
            self.d0_deg,
            self.d01_deg,
            self.m3,
            self.p_z,
            self.r_k,
            self.p_x,
            self.c1,
            self.k1,
            self.q,
            self.r_x,
            self.r_z,
            self.r_k1,
            self.big_l_on,
            self.big_l_od,
            self.big_l_o1d1,
            self.theta_deg,
        ]
    }

    /// (name, value) pairs of every input, in the order of [`INPUT_SPECS`].
    pub fn to_pairs(&self) -> Vec<(&'static str, f64)> {
        INPUT_SPECS.iter().map(|s| s.name).zip(self.to_array()).collect()
    }

    fn from_array(v: &[f64; N_INPUTS]) -> Inputs {
        let [
            l_ab,
            l_be,
            l_bd,
            l_bd1,
            l_on,
            l_bn,
            l_od,
            l_o1d1,
            k3,
            k_k,
            c3,
            phi0_deg,
            gamma0_deg,
            theta0_deg,
            rho0_deg,
            d0_deg,
            d01_deg,
            m3,
            p_z,
            r_k,
            p_x,
            c1,
            k1,
            q,
            r_x,
            r_z,
            r_k1,
            big_l_on,
            big_l_od,
            big_l_o1d1,
            theta_deg,
        ] = *v;
        Inputs {
            l_ab,
            l_be,
            l_bd,
            l_bd1,
            l_on,
            l_bn,
            l_od,
            l_o1d1,
            k3,
            k_k,
            c3,
            phi0_deg,
            gamma0_deg,
            theta0_deg,
            rho0_deg,
            d0_deg,
            d01_deg,
            m3,
            p_z,
            r_k,
            p_x,
            c1,
            k1,
            q,
            r_x,
            r_z,
            r_k1,
            big_l_on,
            big_l_od,
            big_l_o1d1,
            theta_deg,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_are_consistent() {
        assert_eq!(INPUT_SPECS.len(), N_INPUTS);
        for s in INPUT_SPECS {
            assert_eq!(index_of(s.name).unwrap(), INPUT_SPECS.iter().position(|t| t.name == s.name).unwrap());
            if let SameAs(src) = s.default {
                let j = index_of(src).unwrap();
                assert!(matches!(INPUT_SPECS[j].default, Value(_)), "{} -> {src}", s.name);
            }
        }
        assert_eq!(INPUT_SPECS.iter().filter(|s| s.in_table1).count(), 21);
    }

    #[test]
    fn c1_is_required_and_named() {
        let e = Inputs::resolve(&[]).unwrap_err();
        assert!(matches!(&e, Error::MissingParameter { name, .. } if name == "c1"));
        assert!(e.to_string().contains("identify"));
    }

    #[test]
    fn derived_defaults_follow_their_source() {
        let i = Inputs::resolve(&[("c1", 1.0), ("m3", 30.0), ("k_k", 5.0)]).unwrap();
        assert_eq!((i.q, i.k1, i.r_x, i.r_z, i.r_k1), (30.0, 5.0, 20.0, 100.0, 100.0));
        assert_eq!((i.big_l_on, i.big_l_od, i.big_l_o1d1, i.theta_deg), (0.24, 0.22, 0.37, 0.0));
        let i = Inputs::resolve(&[("c1", 1.0), ("m3", 30.0), ("q", 7.0)]).unwrap();
        assert_eq!(i.q, 7.0);
        let back = Inputs::resolve(&i.to_pairs()).unwrap();
        assert_eq!(back, i);
    }

    #[test]
    fn bad_inputs_name_the_input() {
        let cases: &[(&str, f64)] = &[("l_ab", 0.0), ("m3", -1.0), ("l_bd", f64::NAN), ("k3", -1.0)];
        for &(name, v) in cases {
            let e = Inputs::resolve(&[("c1", 1.0), (name, v)]).unwrap_err();
            assert!(matches!(&e, Error::InvalidParameter { name: n, .. } if n == name), "{e}");
        }
        let e = Inputs::resolve(&[("c1", 1.0), ("l_xx", 1.0)]).unwrap_err();
        assert!(matches!(e, Error::UnknownParameter { .. }));
        let e = Inputs::resolve(&[("c1", 1.0), ("c1", 2.0)]).unwrap_err();
        assert!(e.to_string().contains("twice"));
        // 180 − 40 − 50 − 0 = 90°: the printed denominator vanishes
        let e = Inputs::resolve(&[("c1", 1.0), ("d0_deg", 50.0)]).unwrap_err();
        assert!(e.to_string().contains("gamma0_deg"));
        // a derived value inherits the rule of the input it defaults to
        assert!(Inputs::resolve(&[("c1", 1.0), ("l_on", 0.0)]).is_err());
    }
}
