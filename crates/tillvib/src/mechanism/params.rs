//! The implement's parameters (docs/model.md §2.6), their validation, and the constants
//! derived from them once at construction so that an evaluation does no setup work.

use crate::error::{Error, Result, finite, non_negative, positive};

/// How the tool body is joined to the hitch link (docs/model.md §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Hitch {
    /// The body pitches freely about B: q = (φ, γ), two degrees of freedom.
    Pin,
    /// A parallel linkage keeps the body's orientation: γ ≡ 0, q = (φ).
    Parallelogram,
}

impl Hitch {
    /// The name used in dictionaries and TOML files.
    pub fn name(self) -> &'static str {
        match self {
            Hitch::Pin => "pin",
            Hitch::Parallelogram => "parallelogram",
        }
    }

    /// Parses `"pin"` or `"parallelogram"`; anything else is an error naming `hitch`.
    pub fn parse(text: &str) -> Result<Hitch> {
        match text {
            "pin" => Ok(Hitch::Pin),
            "parallelogram" => Ok(Hitch::Parallelogram),
            other => {
                Err(Error::invalid("hitch", format!("{other:?}"), "must be \"pin\" or \"parallelogram\""))
            }
        }
    }

    /// Number of generalized coordinates.
    pub fn dof(self) -> usize {
        match self {
            Hitch::Pin => 2,
            Hitch::Parallelogram => 1,
        }
    }
}

/// One support roller: axle offset from B in the reference posture and its soil contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roller {
    /// Axle offset from B along X, m.
    pub x: f64,
    /// Axle offset from B along Z, m.
    pub z: f64,
    /// Radius, m.
    pub r: f64,
    /// Contact stiffness: the force is k δ^p, N/m^p.
    pub k: f64,
    /// Contact damping, N·s/m.
    pub c: f64,
    /// Contact exponent p (1 = linear spring), 1 ≤ p ≤ 3.
    pub p: f64,
    /// Rolling resistance coefficient (horizontal force −f F at the axle).
    pub f: f64,
}

/// Every input of the mechanism model, with exactly the docs/model.md §2.6 names (SI, rad).
#[derive(Debug, Clone, PartialEq)]
pub struct ImplementParams {
    /// Hitch kind.
    pub hitch: Hitch,
    /// Height of the hitch pivot A above the mean soil surface, m.
    pub h_a: f64,
    /// Hitch link length AB, m.
    pub l_ab: f64,
    /// Reference angle of AB below the horizontal, rad.
    pub phi0: f64,
    /// Tool mass, kg.
    pub m: f64,
    /// Pitch moment of inertia about the centre of mass E, kg·m².
    pub i_e: f64,
    /// (x, z) offset of E from B, m.
    pub e: [f64; 2],
    /// (x, z) offset of the working-body tip W from B, m.
    pub w: [f64; 2],
    /// Front (O) then rear (O₁) roller.
    pub rollers: [Roller; 2],
    /// Working-body soil stiffness, N/m.
    pub c3: f64,
    /// Working-body soil damping, N·s/m.
    pub k3: f64,
    /// Vertical soil force on the working body at the set depth (up), N.
    pub p_z: f64,
    /// Draft of the working body (acts backwards), N.
    pub p_x: f64,
    /// Hitch torsion stiffness, N·m/rad.
    pub k_h: f64,
    /// Hitch torsion damping, N·m·s/rad.
    pub c_h: f64,
    /// Hitch preload torque (> 0 presses the tool down), N·m.
    pub tau_h: f64,
    /// A draft and vertical force on the working body that follow the speed and the
    /// depth of the moment (the ASAE D497 law, docs/model.md §2.12), added to p_x and
    /// p_z; `None` (the default): p_x and p_z alone, constant.
    pub soil_force: Option<super::soil_force::SoilForce>,
}

/// The names of [`ImplementParams`]' fields, in the order of the parameter dictionary
/// (docs/model.md §2.6): `e` and `w` are (x, z) pairs, `rollers` the two [`Roller`]s.
pub const PARAMETER_NAMES: [&str; 17] = [
    "hitch",
    "h_a",
    "l_ab",
    "phi0",
    "m",
    "i_e",
    "e",
    "w",
    "rollers",
    "c3",
    "k3",
    "p_z",
    "p_x",
    "k_h",
    "c_h",
    "tau_h",
    "soil_force",
];

/// The SI unit of each of [`PARAMETER_NAMES`], in the same order (docs/model.md §2.6):
/// "1" for a pure number, "" where the entry is not a number (`hitch`, `rollers`,
/// `soil_force`).
pub const PARAMETER_UNITS: [&str; 17] = [
    "",
    "m",
    "m",
    "rad",
    "kg",
    "kg·m²",
    "m",
    "m",
    "",
    "N/m",
    "N·s/m",
    "N",
    "N",
    "N·m/rad",
    "N·m·s/rad",
    "N·m",
    "",
];

/// Other names a parameter dictionary may use: `phi0_deg` is `phi0` in degrees.
pub const PARAMETER_ALIASES: [&str; 1] = ["phi0_deg"];

/// The names of a [`Roller`]'s fields, in the order of its parameter dictionary.
pub const ROLLER_PARAMETER_NAMES: [&str; 7] = ["x", "z", "r", "k", "c", "p", "f"];

/// The SI unit of each of [`ROLLER_PARAMETER_NAMES`], in the same order: k in N/m^p
/// (the force is k δ^p), p and f pure numbers.
pub const ROLLER_PARAMETER_UNITS: [&str; 7] = ["m", "m", "m", "N/m^p", "N·s/m", "1", "1"];

/// The names of the two components of the pairs `e` and `w`, as errors name them
/// (`e.x`, `w.z`).
pub const PAIR_COMPONENTS: [&str; 2] = ["x", "z"];

const ROLLER_NAMES: [&str; 2] = ["rollers[0]", "rollers[1]"];

impl ImplementParams {
    /// Checks every value; the error names the first bad parameter, its value and the fix.
    pub fn validate(&self) -> Result<()> {
        if !(self.h_a.is_finite() && self.h_a > 0.0) {
            return Err(Error::invalid(
                "h_a",
                self.h_a,
                "the hitch point A must be above the soil surface: give a height > 0 m",
            ));
        }
        positive("l_ab", self.l_ab)?;
        finite("phi0", self.phi0)?;
        if self.phi0.abs() >= 1.4 {
            return Err(Error::invalid(
                "phi0",
                self.phi0,
                "must lie within ±1.4 rad (±80°) of the horizontal",
            ));
        }
        positive("m", self.m)?;
        positive("i_e", self.i_e)?;
        finite("e.x", self.e[0])?;
        finite("e.z", self.e[1])?;
        finite("w.x", self.w[0])?;
        finite("w.z", self.w[1])?;
        for (roller, name) in self.rollers.iter().zip(ROLLER_NAMES) {
            finite(&format!("{name}.x"), roller.x)?;
            finite(&format!("{name}.z"), roller.z)?;
            positive(&format!("{name}.r"), roller.r)?;
            positive(&format!("{name}.k"), roller.k)?;
            non_negative(&format!("{name}.c"), roller.c)?;
            finite(&format!("{name}.p"), roller.p)?;
            if !(1.0..=3.0).contains(&roller.p) {
                return Err(Error::invalid(
                    format!("{name}.p"),
                    roller.p,
                    "the contact exponent must lie in [1, 3] (1 = linear spring)",
                ));
            }
            non_negative(&format!("{name}.f"), roller.f)?;
            if roller.f >= 1.0 {
                return Err(Error::invalid(
                    format!("{name}.f"),
                    roller.f,
                    "a rolling resistance coefficient must be below 1 (typically 0.05-0.3)",
                ));
            }
        }
        if self.rollers[0].x < self.rollers[1].x {
            return Err(Error::invalid(
                "rollers",
                format!("x = [{}, {}]", self.rollers[0].x, self.rollers[1].x),
                "give the front roller (larger x) first, then the rear one",
            ));
        }
        non_negative("c3", self.c3)?;
        non_negative("k3", self.k3)?;
        finite("p_z", self.p_z)?;
        finite("p_x", self.p_x)?;
        non_negative("k_h", self.k_h)?;
        non_negative("c_h", self.c_h)?;
        finite("tau_h", self.tau_h)?;
        let sizes = [
            ("h_a", self.h_a),
            ("l_ab", self.l_ab),
            ("m", self.m),
            ("i_e", self.i_e),
            ("e.x", self.e[0]),
            ("e.z", self.e[1]),
            ("w.x", self.w[0]),
            ("w.z", self.w[1]),
            ("c3", self.c3),
            ("k3", self.k3),
            ("p_z", self.p_z),
            ("p_x", self.p_x),
            ("k_h", self.k_h),
            ("c_h", self.c_h),
            ("tau_h", self.tau_h),
        ];
        for (name, value) in sizes {
            within_range(name, value)?;
        }
        for (roller, name) in self.rollers.iter().zip(ROLLER_NAMES) {
            for (key, value) in
                [("x", roller.x), ("z", roller.z), ("r", roller.r), ("k", roller.k), ("c", roller.c)]
            {
                within_range(&format!("{name}.{key}"), value)?;
            }
        }
        if let Some(force) = &self.soil_force {
            force.validate()?;
        }
        Ok(())
    }
}

/// Largest magnitude of any parameter, in its SI unit: beyond it the model's products
/// (k δ^p, m g l, stiffness times lengths squared) leave the doubles' range.
pub const MAX_MAGNITUDE: f64 = 1e20;

/// Refuses a parameter whose magnitude exceeds [`MAX_MAGNITUDE`].
pub(crate) fn within_range(name: &str, value: f64) -> Result<()> {
    if value.abs() > MAX_MAGNITUDE {
        return Err(Error::invalid(
            name,
            value,
            format!(
                "is beyond the model's range: every parameter is at most {MAX_MAGNITUDE:e} in magnitude in its SI \
                 unit (m, kg, N/m, ...); is the unit right?"
            ),
        ));
    }
    Ok(())
}

/// A body point's offset from B, as used by the kinematics.
pub(crate) type Offset = [f64; 2];

/// Constants derived once from validated parameters.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Derived {
    /// m g, N.
    pub weight: f64,
    /// m l_ab², kg·m².
    pub m_phi: f64,
    /// m |e|² + i_e, kg·m² (pitch inertia about B).
    pub m_gamma: f64,
    /// h_W,ref = −Z_W at q = 0 (the set depth), m.
    pub h_w_ref: f64,
    /// Roller offsets.
    pub roller_offsets: [Offset; 2],
    /// Whether each roller's exponent is exactly one (the cheap, linear contact path).
    pub linear_contact: [bool; 2],
    /// The soil-force law at the travel speed the implement is bound to
    /// ([`super::Implement::at_speed`]); `None` without a `soil_force`.
    pub draft_law: Option<super::soil_force::DraftLaw>,
}

impl Derived {
    pub fn new(p: &ImplementParams) -> Derived {
        let e2 = p.e[0] * p.e[0] + p.e[1] * p.e[1];
        let z_w0 = p.h_a - p.l_ab * p.phi0.sin() + p.w[1];
        Derived {
            weight: p.m * crate::G,
            m_phi: p.m * p.l_ab * p.l_ab,
            m_gamma: p.m * e2 + p.i_e,
            h_w_ref: -z_w0,
            roller_offsets: [[p.rollers[0].x, p.rollers[0].z], [p.rollers[1].x, p.rollers[1].z]],
            linear_contact: [p.rollers[0].p == 1.0, p.rollers[1].p == 1.0],
            draft_law: None,
        }
    }
}
