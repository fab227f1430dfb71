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
    /// Working depth h_W = ξ_W − Z_W, m.
    pub depth: T,
}

impl Implement {
    /// The nonlinear model's accelerations, roller forces and working depth at state
    /// (q, q̇) over soil `soil`. For a parallelogram hitch `q[1]`, `qd[1]` are ignored.
    #[inline(always)]
    pub fn evaluate<T: Real>(&self, q: [T; 2], qd: [T; 2], soil: &SoilInput<T>) -> Evaluation<T> {
        self.evaluate_with(&self.posture(q), qd, soil, false, [T::one(); 3])
    }

    /// The trigonometry of posture q, for [`Implement::evaluate_at`] and
    /// [`Implement::evaluate_near`].
    #[inline(always)]
    pub fn posture<T: Real>(&self, q: [T; 2]) -> Posture<T> {
        Posture::at(self.params.phi0, q, self.params.hitch == Hitch::Pin)
    }

    /// [`Implement::evaluate`] at a state near `base`: the sines and cosines of the
    /// angles at q come from those of `base` by the addition formulas and series in the
    /// small step ([`Posture::near`]), which saves the trigonometric calls of an
    /// integrator's inner stages. Equal to `evaluate` up to round-off.
    #[inline(always)]
    pub fn evaluate_near<T: Real>(
        &self,
        base: &Posture<T>,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
    ) -> Evaluation<T> {
        let posture = base.near(self.params.phi0, q, self.params.hitch == Hitch::Pin);
        self.evaluate_with(&posture, qd, soil, false, [T::one(); 3])
    }

    /// [`Implement::evaluate`] at the state of a posture whose trigonometry is known.
    #[inline(always)]
    pub fn evaluate_at<T: Real>(
        &self,
        posture: &Posture<T>,
        qd: [T; 2],
        soil: &SoilInput<T>,
    ) -> Evaluation<T> {
        self.evaluate_with(posture, qd, soil, false, [T::one(); 3])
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
        self.evaluate_with(&self.posture(q), qd, soil, false, factor)
    }

    /// [`Implement::evaluate_at`] with soil factors ([`Implement::evaluate_scaled`]).
    #[inline(always)]
    pub fn evaluate_at_scaled<T: Real>(
        &self,
        posture: &Posture<T>,
        qd: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        self.evaluate_with(posture, qd, soil, false, factor)
    }

    /// [`Implement::evaluate_near`] with soil factors ([`Implement::evaluate_scaled`]).
    #[inline(always)]
    pub fn evaluate_near_scaled<T: Real>(
        &self,
        base: &Posture<T>,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        let posture = base.near(self.params.phi0, q, self.params.hitch == Hitch::Pin);
        self.evaluate_with(&posture, qd, soil, false, factor)
    }

    /// As [`Implement::evaluate`] but with *bilateral* contact: F_i = k_i sgn(δ)|δ|^p_i +
    /// c_i δ̇_i, never clipped. A test and analysis switch (energy conservation,
    /// comparison with linear theory), not a physical soil.
    pub fn evaluate_bilateral<T: Real>(&self, q: [T; 2], qd: [T; 2], soil: &SoilInput<T>) -> Evaluation<T> {
        self.evaluate_with(&self.posture(q), qd, soil, true, [T::one(); 3])
    }

    /// Roller `i`'s normal force at penetration δ and rate δ̇ (docs/model.md §2.2):
    /// k δ^p + c δ̇, clipped at 0 and 0 clear of the soil (unless `bilateral`), with the
    /// contact stiffness scaled by the soil factor `k_factor` (§3.8; 1 for uniform soil).
    #[inline(always)]
    pub(crate) fn contact_force<T: Real>(
        &self,
        i: usize,
        delta: T,
        delta_rate: T,
        k_factor: T,
        bilateral: bool,
    ) -> T {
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
        if bilateral { raw } else { delta.select_gt(zero, raw.max(zero), zero) }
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

    #[inline(always)]
    fn evaluate_with<T: Real>(
        &self,
        posture: &Posture<T>,
        qd: [T; 2],
        soil: &SoilInput<T>,
        bilateral: bool,
        factor: [T; 3],
    ) -> Evaluation<T> {
        let p = &self.params;
        let d = &self.derived;
        let pin = p.hitch == Hitch::Pin;
        let zero = T::zero();
        let q = posture.q;
        let frame = Frame::of(p.h_a, p.l_ab, posture, pin);

        // Gravity at E and the hitch torque on φ.
        let e = frame.point(p.e);
        let mut gf = e.generalized(zero, -T::splat(d.weight));
        gf[0] += T::splat(p.tau_h) - T::splat(p.k_h) * q[0] - T::splat(p.c_h) * qd[0];

        let mut roller_force = [zero; 2];
        let mut penetration = [zero; 2];
        for (i, roller) in p.rollers.iter().enumerate() {
            let axle = frame.point(d.roller_offsets[i]);
            let delta = soil.height[i] - axle.z + T::splat(roller.r);
            let delta_rate = soil.rate[i] - axle.z_rate(qd, pin);
            let force = self.contact_force(i, delta, delta_rate, factor[i], bilateral);
            let g = axle.generalized(-(T::splat(roller.f) * force), force);
            gf[0] += g[0];
            gf[1] += g[1];
            roller_force[i] = force;
            penetration[i] = delta;
        }

        // Working body: vertical soil force and draft at W.
        let tip = frame.point(p.w);
        let depth = soil.height[2] - tip.z;
        let depth_rate = soil.rate[2] - tip.z_rate(qd, pin);
        let (draft, f_w) = self.working_body_force(depth, depth_rate);
        // the soil variability's factor on the whole reaction (docs/model.md §3.8)
        let g = tip.generalized(draft * factor[2], f_w * factor[2]);
        gf[0] += g[0];
        gf[1] += g[1];

        let qdd = if pin {
            // h = m J_Eᵀ (J̇_E q̇), with J̇_E q̇ = ∂²r_B/∂φ² φ̇² − R(γ) e γ̇².
            let m = T::splat(p.m);
            let (pd2, gd2) = (qd[0] * qd[0], qd[1] * qd[1]);
            let acx = -frame.bx * pd2 - e.rx * gd2;
            let acz = frame.dbx * pd2 - e.rz * gd2;
            let h0 = m * (e.jx[0] * acx + e.jz[0] * acz);
            let h1 = m * (e.jx[1] * acx + e.jz[1] * acz);
            let m12 = m * (e.jx[0] * e.jx[1] + e.jz[0] * e.jz[1]);
            let (m11, m22) = (T::splat(d.m_phi), T::splat(d.m_gamma));
            let (r0, r1) = (gf[0] - h0, gf[1] - h1);
            let inv_det = T::one() / (m11 * m22 - m12 * m12);
            [(m22 * r0 - m12 * r1) * inv_det, (m11 * r1 - m12 * r0) * inv_det]
        } else {
            // A pure translation of the body: M = m l_ab², and h vanishes.
            [gf[0] / T::splat(d.m_phi), zero]
        };
        Evaluation { qdd, roller_force, penetration, depth }
    }
}
