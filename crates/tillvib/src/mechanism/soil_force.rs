//! Soil forces on the working body that follow the travel speed and the depth of the
//! moment (docs/model.md §2.12): the ASAE D497 draft equation
//!
//! ```text
//! D = F_i · [A + B·S + C·S²] · W · T
//! ```
//!
//! with F_i the soil-texture factor, A, B, C the implement's parameters, S the travel
//! speed in km/h, W the width in the table's width units (m, tools or rows) and T the
//! tilled depth in cm (seeding implements have no T: their draft per row does not follow
//! the depth). The vertical soil force on the working body is taken as a fixed multiple
//! of the draft, `vertical_ratio` (+ up), because D497 gives only the draft.
//!
//! The law adds to the constant parts p_x and p_z of the implement: the draft at depth h
//! is p_x + D(h, S), the vertical force p_z + vertical_ratio · D(h, S) + c3 (h − h_ref) +
//! k3 ḣ. At a fixed speed the law is linear in the depth (or constant), so the linear
//! model's soil stiffness on the tool is dD/dh = D/h and it adds no damping: S is the
//! forward speed, constant over a run, and the law has no term in the tool's vertical
//! velocity (k3 keeps that role).

use crate::error::{Error, Result, finite, positive};

/// Which column of D497's table a soil texture reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Texture {
    /// Fine-textured soils (clay): F₁.
    Fine,
    /// Medium (loam): F₂.
    Medium,
    /// Coarse (sandy): F₃.
    Coarse,
}

impl Texture {
    /// Parses `"fine"`, `"medium"` or `"coarse"`.
    pub fn parse(text: &str) -> Result<Texture> {
        match text {
            "fine" => Ok(Texture::Fine),
            "medium" => Ok(Texture::Medium),
            "coarse" => Ok(Texture::Coarse),
            other => Err(Error::invalid(
                "soil_force.texture",
                format!("{other:?}"),
                "must be \"fine\", \"medium\" or \"coarse\"",
            )),
        }
    }
}

/// One row of ASAE D497's draft table (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DraftRow {
    /// The name tillvib gives the row.
    pub name: &'static str,
    /// What the width W counts: `"m"`, `"tools"` or `"rows"`.
    pub width_unit: &'static str,
    /// A, N per width unit per cm of depth (or N per width unit without depth).
    pub a: f64,
    /// B, the same per km/h.
    pub b: f64,
    /// C, the same per (km/h)².
    pub c: f64,
    /// Texture factors F₁ (fine), F₂ (medium), F₃ (coarse).
    pub texture: [f64; 3],
    /// Whether the draft is proportional to the tilled depth T.
    pub per_depth: bool,
}

/// The rows of ASAE D497.4 (FEB2003) Table 1 that tillvib offers by name: the
/// standard's draft parameters for tillage (per cm of depth) and seeding (per row)
/// implements, S in km/h, T in cm, D in N. The standard quotes a range of ±15–50 % about
/// these typical values; they are averages, not a prediction for one field.
pub const D497: [DraftRow; 8] = [
    DraftRow {
        name: "moldboard-plow",
        width_unit: "m",
        a: 652.0,
        b: 0.0,
        c: 5.1,
        texture: [1.0, 0.70, 0.45],
        per_depth: true,
    },
    DraftRow {
        name: "chisel-plow",
        width_unit: "tools",
        a: 91.0,
        b: 5.4,
        c: 0.0,
        texture: [1.0, 0.85, 0.65],
        per_depth: true,
    },
    DraftRow {
        name: "field-cultivator-primary",
        width_unit: "tools",
        a: 46.0,
        b: 2.8,
        c: 0.0,
        texture: [1.0, 0.85, 0.65],
        per_depth: true,
    },
    DraftRow {
        name: "field-cultivator-secondary",
        width_unit: "tools",
        a: 32.0,
        b: 1.9,
        c: 0.0,
        texture: [1.0, 0.85, 0.65],
        per_depth: true,
    },
    DraftRow {
        name: "row-crop-cultivator",
        width_unit: "rows",
        a: 140.0,
        b: 7.0,
        c: 0.0,
        texture: [1.0, 0.85, 0.65],
        per_depth: true,
    },
    DraftRow {
        name: "planter-mounted",
        width_unit: "rows",
        a: 500.0,
        b: 0.0,
        c: 0.0,
        texture: [1.0, 1.0, 1.0],
        per_depth: false,
    },
    DraftRow {
        name: "planter-drawn",
        width_unit: "rows",
        a: 900.0,
        b: 0.0,
        c: 0.0,
        texture: [1.0, 1.0, 1.0],
        per_depth: false,
    },
    DraftRow {
        name: "planter-no-till",
        width_unit: "rows",
        a: 1820.0,
        b: 0.0,
        c: 0.0,
        texture: [1.0, 0.96, 0.92],
        per_depth: false,
    },
];

/// The names of [`D497`]'s rows, for errors and the docs.
pub fn d497_names() -> Vec<&'static str> {
    D497.iter().map(|r| r.name).collect()
}

/// The names of a [`SoilForce`]'s fields, in the order of its parameter dictionary.
pub const SOIL_FORCE_PARAMETER_NAMES: [&str; 7] =
    ["a", "b", "c", "texture_factor", "width", "per_depth", "vertical_ratio"];

/// The unit of each of [`SOIL_FORCE_PARAMETER_NAMES`] (D497's own: S in km/h, T in cm).
pub const SOIL_FORCE_PARAMETER_UNITS: [&str; 7] = [
    "N/(unit·cm) or N/unit",
    "N·h/(km·unit·cm) or N·h/(km·unit)",
    "N·h²/(km²·unit·cm) or N·h²/(km²·unit)",
    "1",
    "unit",
    "",
    "1",
];

/// A speed- and depth-dependent soil force on the working body (the D497 draft law and
/// a vertical force proportional to it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilForce {
    /// A, N per width unit [per cm of depth].
    pub a: f64,
    /// B, the same per km/h.
    pub b: f64,
    /// C, the same per (km/h)².
    pub c: f64,
    /// The texture factor F_i (1 for fine soil in D497's tables).
    pub texture_factor: f64,
    /// The width W of the one working body the model carries, in the row's width units
    /// (a row unit is 1 row; a pin-hitched section of 7 tines is 7 tools).
    pub width: f64,
    /// Whether the draft is proportional to the depth (tillage) or not (seeding).
    pub per_depth: bool,
    /// Vertical soil force on the working body per unit draft (+ up, − a tool pulled in).
    pub vertical_ratio: f64,
}

/// The law at one travel speed: draft = `coefficient` · max(h, 0) (per depth, N/m) or
/// `coefficient` (N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DraftLaw {
    pub coefficient: f64,
    pub per_depth: bool,
    pub vertical_ratio: f64,
}

impl SoilForce {
    /// A row of [`D497`] by name for a soil texture, with the working body's width and
    /// vertical ratio.
    pub fn d497(name: &str, texture: Texture, width: f64, vertical_ratio: f64) -> Result<SoilForce> {
        let row = D497.iter().find(|r| r.name == name).ok_or_else(|| {
            Error::invalid(
                "soil_force.implement",
                format!("{name:?}"),
                format!("must be one of the ASAE D497 rows: {}", d497_names().join(", ")),
            )
        })?;
        let f = match texture {
            Texture::Fine => row.texture[0],
            Texture::Medium => row.texture[1],
            Texture::Coarse => row.texture[2],
        };
        let out = SoilForce {
            a: row.a,
            b: row.b,
            c: row.c,
            texture_factor: f,
            width,
            per_depth: row.per_depth,
            vertical_ratio,
        };
        out.validate()?;
        Ok(out)
    }

    /// Checks every value; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        finite("soil_force.a", self.a)?;
        finite("soil_force.b", self.b)?;
        finite("soil_force.c", self.c)?;
        positive("soil_force.texture_factor", self.texture_factor)?;
        positive("soil_force.width", self.width)?;
        finite("soil_force.vertical_ratio", self.vertical_ratio)?;
        for (name, value) in [
            ("soil_force.a", self.a),
            ("soil_force.b", self.b),
            ("soil_force.c", self.c),
            ("soil_force.texture_factor", self.texture_factor),
            ("soil_force.width", self.width),
        ] {
            super::params::within_range(name, value)?;
        }
        if self.vertical_ratio.abs() > 5.0 {
            return Err(Error::invalid(
                "soil_force.vertical_ratio",
                self.vertical_ratio,
                "the vertical soil force is rarely more than a few times the draft: give a ratio within ±5",
            ));
        }
        // the draft must not be negative anywhere in the engine's speed range
        for s in [0.0, 0.5 * super::domain::MAX_SPEED * 3.6, super::domain::MAX_SPEED * 3.6] {
            if self.a + self.b * s + self.c * s * s < 0.0 {
                return Err(Error::invalid(
                    "soil_force",
                    format!("A + B S + C S^2 = {} at S = {s} km/h", self.a + self.b * s + self.c * s * s),
                    "the draft per unit width and depth must not be negative at any speed: check a, b, c",
                ));
            }
        }
        Ok(())
    }

    /// F_i [A + B S + C S²] W at travel speed `speed` (m/s), N per cm of depth (or N).
    pub fn per_unit_depth_cm(&self, speed: f64) -> f64 {
        let s = speed * 3.6;
        self.texture_factor * (self.a + self.b * s + self.c * s * s) * self.width
    }

    /// The draft D at working depth `depth` (m; no draft out of the soil) and travel
    /// speed `speed` (m/s), N: the D497 equation with T = 100·depth cm.
    pub fn draft(&self, depth: f64, speed: f64) -> f64 {
        let k = self.per_unit_depth_cm(speed);
        if self.per_depth { k * 100.0 * depth.max(0.0) } else { k }
    }

    pub(crate) fn law(&self, speed: f64) -> DraftLaw {
        let k = self.per_unit_depth_cm(speed);
        DraftLaw {
            coefficient: if self.per_depth { 100.0 * k } else { k },
            per_depth: self.per_depth,
            vertical_ratio: self.vertical_ratio,
        }
    }
}

impl DraftLaw {
    /// The draft at depth h and its derivative dD/dh.
    pub(crate) fn draft(&self, depth: f64) -> (f64, f64) {
        if !self.per_depth {
            (self.coefficient, 0.0)
        } else if depth > 0.0 {
            (self.coefficient * depth, self.coefficient)
        } else {
            (0.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chisel_plow_example_by_hand() {
        // 45 shanks at 15 cm and 10 km/h in a medium soil: 0.85 (91 + 5.4·10) 45 · 15
        let f = SoilForce::d497("chisel-plow", Texture::Medium, 45.0, 0.0).unwrap();
        let by_hand = 0.85 * (91.0 + 54.0) * 45.0 * 15.0;
        let d = f.draft(0.15, 10.0 / 3.6);
        assert!((d - by_hand).abs() < 1e-9 * by_hand, "{d} vs {by_hand}");
        assert_eq!(f.draft(-0.01, 3.0), 0.0);
        // a planter's draft per row follows neither depth nor speed
        let p = SoilForce::d497("planter-mounted", Texture::Fine, 1.0, 1.0).unwrap();
        assert_eq!(p.draft(0.02, 1.0), 500.0);
        assert_eq!(p.draft(0.08, 4.0), 500.0);
    }

    #[test]
    fn refuses_what_is_not_a_draft_law() {
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other}"),
        };
        assert_eq!(
            name(SoilForce::d497("harrow", Texture::Fine, 1.0, 0.0).unwrap_err()),
            "soil_force.implement"
        );
        assert_eq!(name(Texture::parse("loam").unwrap_err()), "soil_force.texture");
        let mut f = SoilForce::d497("chisel-plow", Texture::Fine, 1.0, 0.0).unwrap();
        f.c = -1.0;
        assert_eq!(name(f.validate().unwrap_err()), "soil_force");
        f.c = 0.0;
        f.width = 0.0;
        assert_eq!(name(f.validate().unwrap_err()), "soil_force.width");
    }
}

#[cfg(test)]
mod statics {
    use super::*;
    use crate::mechanism::{Implement, presets};

    /// The parallelogram row unit's static balance written out by hand (a pure
    /// translation of the body about A: Q_φ = l sin α ΣF_x − l cos α ΣF_z + τ_h − k_h φ)
    /// with the draft of the D497 equation typed in, at the equilibrium the solver found.
    fn balance_by_hand(imp: &Implement, draft_by_hand: f64, ratio: f64) -> f64 {
        let p = imp.params();
        let eq = imp.equilibrium().expect("equilibrium");
        let (phi, depth) = (eq.q[0], eq.working_depth);
        let alpha = p.phi0 + phi;
        let [f0, f1] = eq.roller_load;
        let h_ref = imp.set_depth();
        let fx = -p.rollers[0].f * f0 - p.rollers[1].f * f1 - (p.p_x + draft_by_hand);
        let fz = -p.m * crate::G + f0 + f1 + p.p_z + ratio * draft_by_hand + p.c3 * (depth - h_ref);
        let q = p.l_ab * alpha.sin() * fx - p.l_ab * alpha.cos() * fz + p.tau_h - p.k_h * phi;
        q / (p.m * crate::G * p.l_ab)
    }

    #[test]
    fn the_static_force_is_the_draft_equation_at_the_equilibrium_depth_and_speed() {
        let mut p = presets::params("row-unit").unwrap();
        // a row-crop cultivator row in a fine soil, lifting the unit by 0.8 of its draft
        p.soil_force = Some(SoilForce::d497("row-crop-cultivator", Texture::Fine, 1.0, 0.8).unwrap());
        let imp = Implement::new(p).unwrap();
        assert!(imp.equilibrium().is_err(), "an unbound soil force must be refused");
        let mut loads = Vec::new();
        for kmh in [6.0, 12.0] {
            let at = imp.at_speed(kmh / 3.6).unwrap();
            let eq = at.equilibrium().unwrap();
            let t_cm = 100.0 * eq.working_depth;
            // D = F1 (A + B S) W T = 1.0 (140 + 7.0 S) · 1 · T
            let by_hand = 1.0 * (140.0 + 7.0 * kmh) * 1.0 * t_cm;
            assert!(
                (at.params().soil_force.unwrap().draft(eq.working_depth, kmh / 3.6) - by_hand).abs()
                    < 1e-9 * by_hand
            );
            let residual = balance_by_hand(&at, by_hand, 0.8);
            assert!(residual.abs() < 1e-9, "{kmh} km/h: residual {residual:e}");
            // a draft 1 % off leaves a visible residual: the check can fail
            assert!(balance_by_hand(&at, 1.01 * by_hand, 0.8).abs() > 1e-5);
            loads.push(eq.roller_load[0] + eq.roller_load[1]);
        }
        // faster: more draft, more lift on the tool, less load on the rollers
        assert!(loads[1] < loads[0], "roller loads {loads:?}");
    }
}
