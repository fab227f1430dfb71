//! The nonlinear equations of motion (docs/model.md §2.2–2.3): mass matrix M(q), velocity
//! terms h(q, q̇) and generalized forces Q(q, q̇, ξ, ξ̇) with the unilateral, possibly
//! nonlinear roller contact, solved for q̈ = M⁻¹(Q − h).
//!
//! `evaluate` is generic over the scalar ([`Real`]) so the engine can advance several
//! runs at once in SIMD lanes ([`crate::lanes::Pack`]); the contact's `max`/`if` become
//! lane-wise `max`/`select_gt`, and `powf` is only called for an exponent p ≠ 1.

use crate::lanes::Real;

use super::Implement;
use super::kinematics::{Frame, Posture};
use super::params::Hitch;

/// Soil under O (front roller), O₁ (rear roller) and W (working body), in that order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilInput<T> {
    /// Soil heights ξ, m.
    pub height: [T; 3],
    /// Their rates ξ̇ = V₀ dξ/dX, m/s.
    pub rate: [T; 3],
}

impl<T: Real> SoilInput<T> {
    /// Flat, still soil (ξ = ξ̇ = 0).
    pub fn flat() -> Self {
        SoilInput { height: [T::zero(); 3], rate: [T::zero(); 3] }
    }
}

/// One evaluation of the nonlinear model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation<T> {
    /// Generalized accelerations; for a parallelogram hitch `qdd[1]` = 0.
    pub qdd: [T; 2],
    /// Roller normal forces F_i ≥ 0 (unilateral), front then rear, N.
    pub roller_force: [T; 2],
    /// Roller penetrations δ_i = ξ_i − Z_i + r_i, m (negative: clear of the soil).
    pub penetration: [T; 2],
    /// Each roller's contact measure min(k δ, k δ^p + c δ̇), N (the raw force beside
    /// the spring's linear term): positive exactly where F_i is, and continuous through
    /// lift-off (the raw force's zero) and landing (δ's), so that the statistics can
    /// locate them within a step (docs/model.md §4.4). The raw force itself where
    /// `bilateral`.
    pub contact: [T; 2],
    /// Working depth h_W = ξ_W − Z_W, m.
    pub depth: T,
}

/// How the implement's base moves (docs/model.md §2.11): held still (A fixed, the
/// model of §2.3) or moved by the carrying vehicle ([`crate::mechanism::BaseMotion`]).
/// The implement's equations (`Implement::evaluate_on`) are written once, generic
/// over it; a still base adds nothing (its terms are the identity, not `+ 0`), so the
/// fixed hitch keeps its bits.
pub trait Base<T: Real> {
    /// A point's height (or its rate) relative to A's static height, raised by A's
    /// motion: z + z_A (ż + ż_A).
    fn raise(&self, z: T, z_rate: T) -> (T, T);
    /// The body's weight plus the base's inertial force on it, m g + m z̈_A.
    fn load(&self, weight: T, m: T) -> T;
    /// The hitch link's angle and rate relative to the frame: φ − θ_c, φ̇ − θ̇_c.
    fn hitch(&self, phi: T, phi_rate: T) -> (T, T);
    /// A parallelogram body's φ̈ from its generalized force `gf0`, its velocity term
    /// `h0`, the inertial coupling `m12` to the frame's pitch and its inertia `m11`.
    fn parallelogram(&self, gf0: T, h0: T, m12: T, m11: T) -> T;
}

/// A held still at its static height: the model without a carrier.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Still;

impl<T: Real> Base<T> for Still {
    #[inline(always)]
    fn raise(&self, z: T, z_rate: T) -> (T, T) {
        (z, z_rate)
    }
    #[inline(always)]
    fn load(&self, weight: T, _m: T) -> T {
        weight
    }
    #[inline(always)]
    fn hitch(&self, phi: T, phi_rate: T) -> (T, T) {
        (phi, phi_rate)
    }
    /// A pure translation of the body: M = m l_ab², and h vanishes (analytically: the
    /// rounded h0 is not used).
    #[inline(always)]
    fn parallelogram(&self, gf0: T, _h0: T, _m12: T, m11: T) -> T {
        gf0 / m11
    }
}

impl Implement {
    /// The nonlinear model's accelerations, roller forces and working depth at state
    /// (q, q̇) over soil `soil`. For a parallelogram hitch `q[1]`, `qd[1]` are ignored.
    #[inline(always)]
    pub fn evaluate<T: Real>(&self, q: [T; 2], qd: [T; 2], soil: &SoilInput<T>) -> Evaluation<T> {
        self.evaluate_scaled(q, qd, soil, [T::one(); 3])
    }

    /// The trigonometry of posture q, for [`Implement::evaluate_at`] and
    /// [`Implement::evaluate_near`].
    #[inline(always)]
    pub fn posture<T: Real>(&self, q: [T; 2]) -> Posture<T> {
        Posture::at(self.params.phi0, q, self.params.hitch == Hitch::Pin)
    }

    /// [`Implement::evaluate`] with the soil factors `factor` at O, O₁, W
    /// (docs/model.md §3.8): roller i's contact stiffness k_i times factor\[i\], the
    /// working body's soil reaction (vertical force and draft) times factor\[2\]. A
    /// factor of 1 gives the bits of `evaluate` (x·1 = x exactly).
    #[inline(always)]
    pub fn evaluate_scaled<T: Real>(
        &self,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        self.evaluate_at(&self.posture(q), qd, soil, factor)
    }

    /// [`Implement::evaluate_scaled`] at the state of a posture whose trigonometry is
    /// known.
    #[inline(always)]
    pub fn evaluate_at<T: Real>(
        &self,
        posture: &Posture<T>,
        qd: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        let pin = self.params.hitch == Hitch::Pin;
        self.evaluate_on(posture, pin, qd, soil, factor, false, &Still)
    }

    /// [`Implement::evaluate_scaled`] at a state near `base`: the sines and cosines of
    /// the angles at q come from those of `base` by the addition formulas and series in
    /// the small step ([`Posture::near`]), which saves the trigonometric calls of an
    /// integrator's inner stages. Equal to `evaluate_scaled` up to round-off.
    #[inline(always)]
    pub fn evaluate_near<T: Real>(
        &self,
        base: &Posture<T>,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        let posture = base.near(self.params.phi0, q, self.params.hitch == Hitch::Pin);
        self.evaluate_at(&posture, qd, soil, factor)
    }

    /// As [`Implement::evaluate`] but with *bilateral* contact: F_i = k_i sgn(δ)|δ|^p_i +
    /// c_i δ̇_i, never clipped. A test and analysis switch (energy conservation,
    /// comparison with linear theory), not a physical soil.
    pub fn evaluate_bilateral<T: Real>(&self, q: [T; 2], qd: [T; 2], soil: &SoilInput<T>) -> Evaluation<T> {
        let pin = self.params.hitch == Hitch::Pin;
        self.evaluate_on(&self.posture(q), pin, qd, soil, [T::one(); 3], true, &Still)
    }

    /// Roller `i`'s normal force at penetration δ and rate δ̇ (docs/model.md §2.2):
    /// k δ^p + c δ̇, clipped at 0 and 0 clear of the soil (unless `bilateral`), with the
    /// contact stiffness scaled by the soil factor `k_factor` (§3.8; 1 for uniform soil).
    /// With it, the contact measure of [`Evaluation::contact`].
    #[inline(always)]
    pub(crate) fn contact_force<T: Real>(
        &self,
        i: usize,
        delta: T,
        delta_rate: T,
        k_factor: T,
        bilateral: bool,
    ) -> (T, T) {
        let roller = &self.params.rollers[i];
        let zero = T::zero();
        let k = T::splat(roller.k) * k_factor;
        let spring = if self.derived.linear_contact[i] {
            k * delta
        } else if bilateral {
            k * delta.abs().powf(roller.p).copysign(delta)
        } else {
            k * delta.max(zero).powf(roller.p)
        };
        let raw = spring + T::splat(roller.c) * delta_rate;
        if bilateral {
            (raw, raw)
        } else {
            (delta.select_gt(zero, raw.max(zero), zero), (k * delta).min(raw))
        }
    }

    /// The working body's soil force at depth h and rate ḣ (docs/model.md §2.2, §2.12):
    /// along X −p_x − D(h, S), vertical p_z + c₃ (h − h_W,ref) + k₃ ḣ + r_v D(h, S), with
    /// D the draft law at the bound speed (none without a `soil_force`, none out of the
    /// soil).
    #[inline(always)]
    pub(crate) fn working_body_force<T: Real>(&self, depth: T, depth_rate: T) -> (T, T) {
        let p = &self.params;
        let d = &self.derived;
        let mut f_w =
            T::splat(p.p_z) + T::splat(p.c3) * (depth - T::splat(d.h_w_ref)) + T::splat(p.k3) * depth_rate;
        let mut draft = T::splat(-p.p_x);
        if let Some(law) = &d.draft_law {
            let soil = if law.per_depth {
                T::splat(law.coefficient) * depth.max(T::zero())
            } else {
                T::splat(law.coefficient)
            };
            f_w += T::splat(law.vertical_ratio) * soil;
            draft -= soil;
        }
        (draft, f_w)
    }

    /// The implement's equations (docs/model.md §2.2–§2.3, and §2.11 on a moving base),
    /// written once: the body at `posture` (whose frame carries the body's pitch γ if
    /// `turns`: a pin body, or any body on a moving base), coordinate rates `rate`
    /// (φ̇, γ̇), over soil `soil` scaled by `factor` (§3.8), with unilateral contact
    /// unless `bilateral`, on a base that moves as `base` says.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn evaluate_on<T: Real, B: Base<T>>(
        &self,
        posture: &Posture<T>,
        turns: bool,
        rate: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
        bilateral: bool,
        base: &B,
    ) -> Evaluation<T> {
        let p = &self.params;
        let d = &self.derived;
        let pin = p.hitch == Hitch::Pin;
        let zero = T::zero();
        let frame = Frame::of(p.h_a, p.l_ab, posture, turns);
        let m = T::splat(p.m);

        // Gravity and the base's inertial force at E; the hitch torque on the link's
        // angle relative to the frame.
        let e = frame.point(p.e);
        let mut gf = e.generalized(zero, -base.load(T::splat(d.weight), m));
        let (phi, phi_rate) = base.hitch(posture.q[0], rate[0]);
        gf[0] += T::splat(p.tau_h) - T::splat(p.k_h) * phi - T::splat(p.c_h) * phi_rate;

        let mut roller_force = [zero; 2];
        let mut penetration = [zero; 2];
        let mut contact = [zero; 2];
        for (i, roller) in p.rollers.iter().enumerate() {
            let axle = frame.point(d.roller_offsets[i]);
            let (z, z_rate) = base.raise(axle.z, axle.z_rate(rate, turns));
            let delta = soil.height[i] - z + T::splat(roller.r);
            let delta_rate = soil.rate[i] - z_rate;
            let (force, contact_measure) = self.contact_force(i, delta, delta_rate, factor[i], bilateral);
            let g = axle.generalized(-(T::splat(roller.f) * force), force);
            gf[0] += g[0];
            gf[1] += g[1];
            roller_force[i] = force;
            penetration[i] = delta;
            contact[i] = contact_measure;
        }

        // Working body: vertical soil force and draft at W.
        let tip = frame.point(p.w);
        let (z, z_rate) = base.raise(tip.z, tip.z_rate(rate, turns));
        let depth = soil.height[2] - z;
        let depth_rate = soil.rate[2] - z_rate;
        let (draft, f_w) = self.working_body_force(depth, depth_rate);
        // the soil variability's factor on the whole reaction (docs/model.md §3.8)
        let g = tip.generalized(draft * factor[2], f_w * factor[2]);
        gf[0] += g[0];
        gf[1] += g[1];

        // Lagrange: m J_Eᵀ r̈_E = Q with r̈_E (relative to A) = J_E [φ̈, γ̈] + h terms,
        // J̇_E q̇ = ∂²r_B/∂φ² φ̇² − R(γ) e γ̇² (γ prescribed for a parallelogram).
        let (pd2, gd2) = (rate[0] * rate[0], rate[1] * rate[1]);
        let acx = -frame.bx * pd2 - e.rx * gd2;
        let acz = frame.dbx * pd2 - e.rz * gd2;
        let h0 = m * (e.jx[0] * acx + e.jz[0] * acz);
        let m12 = m * (e.jx[0] * e.jx[1] + e.jz[0] * e.jz[1]);
        let m11 = T::splat(d.m_phi);
        let qdd = if pin {
            let h1 = m * (e.jx[1] * acx + e.jz[1] * acz);
            let m22 = T::splat(d.m_gamma);
            let (r0, r1) = (gf[0] - h0, gf[1] - h1);
            let inv_det = T::one() / (m11 * m22 - m12 * m12);
            [(m22 * r0 - m12 * r1) * inv_det, (m11 * r1 - m12 * r0) * inv_det]
        } else {
            [base.parallelogram(gf[0], h0, m12, m11), zero]
        };
        Evaluation { qdd, roller_force, penetration, contact, depth }
    }
}
