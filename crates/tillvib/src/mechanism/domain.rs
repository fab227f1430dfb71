//! The model's domain (docs/model.md §4.7): the travel speeds it describes
//! ([`MIN_SPEED`], [`MAX_SPEED`]), and the states in which the planar model with
//! its small-horizontal-motion track reading, its unilateral roller contact and its
//! linear soil reaction on the working body still describes the machine. A nonlinear
//! run that leaves it fails with [`crate::Error::LeftDomain`] naming the run, the time
//! and the quantity, instead of returning statistics of a state the model does not
//! describe:
//!
//! - the hitch link passes the vertical: |φ₀ + φ| ≥ [`LINK_LIMIT`];
//! - the body of a pin hitch rotates by more than [`BODY_ROTATION_LIMIT`];
//! - a roller is pressed into the soil deeper than its radius: δ_i > r_i;
//!
//! A value that is not finite is left to the engine's divergence check, which names it
//! as such. A working body that leaves the soil for a moment during a run is not an
//! exit (its linear soil force then still acts: a limit of the model, docs/model.md
//! §4.7); one out of the soil at the static equilibrium is refused before any run.
//!
//! The checks cost four lane-wise comparisons per step.

use super::Implement;
use super::params::Hitch;
use crate::lanes::Real;

/// The fastest travel speed the model describes, m/s (180 km/h): beyond it the numbers
/// are not an implement's, and the step and profile sampling would be out of scale.
/// A simulation refuses faster speeds ([`crate::engine::Settings::validate`]), and the
/// soil force's speed law is tabulated up to it ([`super::soil_force`]).
pub const MAX_SPEED: f64 = 50.0;
/// The slowest, m/s (3.6 m/h): slower runs cover no ground in any duration the engine
/// accepts.
pub const MIN_SPEED: f64 = 1e-3;

/// The largest |φ₀ + φ| of the hitch link, rad: just short of the vertical.
pub const LINK_LIMIT: f64 = std::f64::consts::FRAC_PI_2 - 1e-3;
/// The largest |γ| of a pin-hitched body, rad (45°): beyond it the body's rotation
/// moves its contact points too far along the track for the model's reading of it.
pub const BODY_ROTATION_LIMIT: f64 = std::f64::consts::FRAC_PI_4;

/// The bounds of one implement's domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    phi0: f64,
    pin: bool,
    /// Each roller's radius, m: the deepest penetration the model describes.
    radius: [f64; 2],
}

impl Implement {
    /// This implement's domain (see the module documentation).
    pub fn domain(&self) -> Domain {
        let p = &self.params;
        Domain { phi0: p.phi0, pin: p.hitch == Hitch::Pin, radius: p.rollers.map(|r| r.r) }
    }
}

impl Domain {
    /// Whether every lane's state is inside the domain: one lane-wise reduction of the
    /// largest excess over the bounds (cheaper in the step loop than one per bound).
    #[inline(always)]
    pub fn contains<T: Real>(&self, q: [T; 2], penetration: [T; 2]) -> bool {
        let link = (q[0] + T::splat(self.phi0)).abs() - T::splat(LINK_LIMIT);
        let rollers =
            (penetration[0] - T::splat(self.radius[0])).max(penetration[1] - T::splat(self.radius[1]));
        let mut excess = link.max(rollers);
        if self.pin {
            excess = excess.max(q[1].abs() - T::splat(BODY_ROTATION_LIMIT));
        }
        excess.all_at_most(0.0)
    }

    /// What is outside the domain in one lane's state, for the error message; `None`
    /// inside it.
    pub fn exit(&self, q: [f64; 2], penetration: [f64; 2]) -> Option<String> {
        let link = self.phi0 + q[0];
        if link.abs() > LINK_LIMIT {
            return Some(format!(
                "the hitch link passed the vertical (phi0 + phi = {link:.3} rad; the model holds for \
                 |phi0 + phi| < {LINK_LIMIT:.4} rad): the implement flipped over"
            ));
        }
        if self.pin && q[1].abs() > BODY_ROTATION_LIMIT {
            return Some(format!(
                "the body rotated by gamma = {:.3} rad, beyond the model's bound of {BODY_ROTATION_LIMIT:.4} rad",
                q[1]
            ));
        }
        for (i, name) in ["front", "rear"].iter().enumerate() {
            if penetration[i] > self.radius[i] {
                return Some(format!(
                    "the {name} roller was pressed into the soil by {:.4} m, deeper than its radius {:.4} m",
                    penetration[i], self.radius[i]
                ));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Pack;

    #[test]
    fn each_bound_is_named_and_the_lanes_agree_with_the_scalar_check() {
        let imp = Implement::preset("cultivator").expect("preset");
        assert_eq!(imp.hitch(), Hitch::Pin);
        let d = imp.domain();
        let eq = imp.equilibrium().expect("equilibrium");
        let inside = (eq.q, eq.penetration);
        assert_eq!(d.exit(inside.0, inside.1), None);
        assert!(d.contains(inside.0, inside.1));
        let phi0 = imp.params().phi0;
        let cases: [([f64; 2], [f64; 2], &str); 4] = [
            ([std::f64::consts::FRAC_PI_2 - phi0, 0.0], eq.penetration, "vertical"),
            ([eq.q[0], 0.9], eq.penetration, "rotated"),
            (eq.q, [0.5, eq.penetration[1]], "front roller"),
            (eq.q, [eq.penetration[0], 0.5], "rear roller"),
        ];
        for (q, f, what) in cases {
            let why = d.exit(q, f).expect(what);
            assert!(why.contains(what), "{why}");
            // one lane out of four is enough to leave the domain
            let lane = |x: f64, y: f64| Pack::<4>::pack([x, y, x, y, 0.0, 0.0, 0.0, 0.0]);
            let q4 = [lane(inside.0[0], q[0]), lane(inside.0[1], q[1])];
            let f4 = [lane(inside.1[0], f[0]), lane(inside.1[1], f[1])];
            assert!(!d.contains(q4, f4), "{what}");
        }
        // a NaN is the divergence check's to name, not the domain's
        assert!(d.exit([f64::NAN, 0.0], [f64::NAN; 2]).is_none());
    }
}
