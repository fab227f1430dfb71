//! The model's domain (docs/model.md §4.7): the states in which the planar model with
//! its small-horizontal-motion track reading, its unilateral roller contact and its
//! linear soil reaction on the working body still describes the machine. A nonlinear
//! run that leaves it fails with [`crate::Error::LeftDomain`] naming the run, the time
//! and the quantity, instead of returning statistics of a state the model does not
//! describe:
//!
//! - the hitch link passes the vertical: |φ₀ + φ| ≥ [`LINK_LIMIT`];
//! - the body of a pin hitch rotates by more than [`BODY_ROTATION_LIMIT`];
//! - a roller is pressed in beyond its radius: its force exceeds the contact law's
//!   force at a penetration of one radius, k r^p (plus the damping's share is not
//!   counted: a fast penetration is caught earlier, never later);
//! - the working body leaves the soil: h_W ≤ 0 (its soil force would act in the air).
//!
//! The checks cost four lane-wise comparisons per step.

use super::Implement;
use super::params::Hitch;
use crate::lanes::Real;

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
    /// k r^p of each roller, N.
    force_limit: [f64; 2],
}

impl Implement {
    /// This implement's domain (see the module documentation).
    pub fn domain(&self) -> Domain {
        let p = &self.params;
        Domain {
            phi0: p.phi0,
            pin: p.hitch == Hitch::Pin,
            force_limit: p.rollers.map(|r| r.k * r.r.powf(r.p)),
        }
    }
}

impl Domain {
    /// Whether every lane's state is inside the domain.
    #[inline(always)]
    pub fn contains<T: Real>(&self, q: [T; 2], roller_force: [T; 2], depth: T) -> bool {
        (q[0] + T::splat(self.phi0)).abs().all_at_most(LINK_LIMIT)
            && (!self.pin || q[1].abs().all_at_most(BODY_ROTATION_LIMIT))
            && roller_force[0].all_at_most(self.force_limit[0])
            && roller_force[1].all_at_most(self.force_limit[1])
            && (-depth).all_at_most(-f64::MIN_POSITIVE)
    }

    /// What is outside the domain in one lane's state, for the error message; `None`
    /// inside it.
    pub fn exit(&self, q: [f64; 2], roller_force: [f64; 2], depth: f64) -> Option<String> {
        let link = self.phi0 + q[0];
        if !(link.abs() <= LINK_LIMIT) {
            return Some(format!(
                "the hitch link passed the vertical (phi0 + phi = {link:.3} rad; the model holds for \
                 |phi0 + phi| < {LINK_LIMIT:.4} rad): the implement flipped over"
            ));
        }
        if self.pin && !(q[1].abs() <= BODY_ROTATION_LIMIT) {
            return Some(format!(
                "the body rotated by gamma = {:.3} rad, beyond the model's bound of {BODY_ROTATION_LIMIT:.4} rad",
                q[1]
            ));
        }
        for (i, name) in ["front", "rear"].iter().enumerate() {
            if !(roller_force[i] <= self.force_limit[i]) {
                return Some(format!(
                    "the {name} roller was pressed in beyond its radius (force {:.4e} N > k r^p = {:.4e} N)",
                    roller_force[i], self.force_limit[i]
                ));
            }
        }
        if !(depth > 0.0) {
            return Some(format!(
                "the working body left the soil (working depth {depth:.4} m <= 0): its soil force would act in the air"
            ));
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
        let inside = (eq.q, eq.roller_load, eq.working_depth);
        assert_eq!(d.exit(inside.0, inside.1, inside.2), None);
        assert!(d.contains(inside.0, inside.1, inside.2));
        let phi0 = imp.params().phi0;
        let cases: [([f64; 2], [f64; 2], f64, &str); 5] = [
            ([std::f64::consts::FRAC_PI_2 - phi0, 0.0], eq.roller_load, eq.working_depth, "vertical"),
            ([eq.q[0], 0.9], eq.roller_load, eq.working_depth, "rotated"),
            (eq.q, [1e12, eq.roller_load[1]], eq.working_depth, "front roller"),
            (eq.q, [eq.roller_load[0], 1e12], eq.working_depth, "rear roller"),
            (eq.q, eq.roller_load, -1e-3, "left the soil"),
        ];
        for (q, f, h, what) in cases {
            let why = d.exit(q, f, h).expect(what);
            assert!(why.contains(what), "{why}");
            // one lane out of four is enough to leave the domain
            let lane = |x: f64, y: f64| Pack::<4>::pack([x, y, x, y, 0.0, 0.0, 0.0, 0.0]);
            let q4 = [lane(inside.0[0], q[0]), lane(inside.0[1], q[1])];
            let f4 = [lane(inside.1[0], f[0]), lane(inside.1[1], f[1])];
            assert!(!d.contains(q4, f4, lane(inside.2, h)), "{what}");
        }
        assert!(d.exit([f64::NAN, 0.0], eq.roller_load, eq.working_depth).is_some());
    }
}
