//! Documented example implements. Where each value comes from is stated in
//! `docs/mechanism.md` (published ranges, or engineering judgement said as such).
//!
//! - `"row-unit"`: a seeding row unit on a parallelogram linkage with gauge wheels
//!   (front roller) and a press wheel (rear roller), down-pressure by the hitch preload.
//! - `"cultivator"`: a pin-hitched tillage section with a front gauge wheel, a rear
//!   packer roller and spring tines.

use super::params::{Hitch, ImplementParams, Roller};
use crate::error::{Error, Result};

/// Names accepted by [`params`].
pub const NAMES: [&str; 2] = ["row-unit", "cultivator"];

/// The parameters of preset `name`.
pub fn params(name: &str) -> Result<ImplementParams> {
    match name {
        "row-unit" => Ok(row_unit()),
        "cultivator" => Ok(cultivator()),
        other => {
            Err(Error::invalid("preset", format!("{other:?}"), "must be \"row-unit\" or \"cultivator\""))
        }
    }
}

fn row_unit() -> ImplementParams {
    ImplementParams {
        hitch: Hitch::Parallelogram,
        h_a: 0.50,
        l_ab: 0.40,
        phi0: 0.10,
        m: 75.0,
        i_e: 4.5,
        e: [-0.35, -0.10],
        w: [-0.22, -0.51],
        rollers: [
            Roller { x: -0.20, z: -0.27, r: 0.19, k: 60.0e3, c: 800.0, p: 1.0, f: 0.08 },
            Roller { x: -0.75, z: -0.31, r: 0.15, k: 30.0e3, c: 500.0, p: 1.0, f: 0.10 },
        ],
        c3: 20.0e3,
        k3: 400.0,
        p_z: 400.0,
        p_x: 300.0,
        k_h: 200.0,
        c_h: 5.0,
        tau_h: 240.0,
        soil_force: None,
    }
}

fn cultivator() -> ImplementParams {
    ImplementParams {
        hitch: Hitch::Pin,
        h_a: 0.65,
        l_ab: 0.60,
        phi0: 0.15,
        m: 220.0,
        i_e: 45.0,
        e: [-1.15, -0.10],
        w: [-0.80, -0.60],
        rollers: [
            Roller { x: -0.25, z: -0.36, r: 0.20, k: 110.0e3, c: 1500.0, p: 1.0, f: 0.10 },
            Roller { x: -1.60, z: -0.31, r: 0.25, k: 120.0e3, c: 2500.0, p: 1.0, f: 0.12 },
        ],
        c3: 30.0e3,
        k3: 800.0,
        p_z: -300.0,
        p_x: 1800.0,
        k_h: 300.0,
        c_h: 20.0,
        tau_h: 300.0,
        soil_force: None,
    }
}
