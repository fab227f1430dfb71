//! Exact planar kinematics of the implement (MODEL.md §2.1): positions of the body
//! points E, W, O, O₁ in A's frame, and their Jacobians ∂r_P/∂q, generic over the
//! scalar so that several runs can be evaluated at once in SIMD lanes.

use crate::lanes::Real;

use super::params::Offset;

/// The posture-dependent quantities shared by every body point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame<T> {
    /// sin γ, cos γ (0 and 1 for a parallelogram hitch).
    pub sg: T,
    pub cg: T,
    /// Position of B relative to the ground under A: (−l cos α, h_a − l sin α).
    pub bx: T,
    pub bz: T,
    /// ∂r_B/∂φ = (l sin α, −l cos α).
    pub dbx: T,
    pub dbz: T,
    /// Whether γ is a coordinate (pin hitch).
    pub pin: bool,
}

/// One body point: height, its offset rotated into the current posture, and the
/// Jacobian rows ∂x/∂q and ∂Z/∂q (the γ column is unused for a parallelogram hitch).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Point<T> {
    pub z: T,
    /// R(γ) p.
    pub rx: T,
    pub rz: T,
    pub jx: [T; 2],
    pub jz: [T; 2],
}

impl<T: Real> Frame<T> {
    #[inline(always)]
    pub fn new(h_a: f64, l_ab: f64, phi0: f64, q: [T; 2], pin: bool) -> Frame<T> {
        let l = T::splat(l_ab);
        let (sa, ca) = (T::splat(phi0) + q[0]).sin_cos();
        let (sg, cg) = if pin { q[1].sin_cos() } else { (T::zero(), T::one()) };
        Frame { sg, cg, bx: -(l * ca), bz: T::splat(h_a) - l * sa, dbx: l * sa, dbz: -(l * ca), pin }
    }

    /// The body point with reference offset `p` from B: r_P = r_B + R(γ) p.
    #[inline(always)]
    pub fn point(&self, p: Offset) -> Point<T> {
        let (px, pz) = (T::splat(p[0]), T::splat(p[1]));
        let (rx, rz) =
            if self.pin { (self.cg * px - self.sg * pz, self.sg * px + self.cg * pz) } else { (px, pz) };
        // ∂(R p)/∂γ = (−(R p)_z, (R p)_x)
        Point { z: self.bz + rz, rx, rz, jx: [self.dbx, -rz], jz: [self.dbz, rx] }
    }
}

impl<T: Real> Point<T> {
    /// Vertical velocity Ż = ∂Z/∂q · q̇.
    #[inline(always)]
    pub fn z_rate(&self, qd: [T; 2], pin: bool) -> T {
        if pin { self.jz[0] * qd[0] + self.jz[1] * qd[1] } else { self.jz[0] * qd[0] }
    }

    /// Generalized force of a force (fx, fz) applied at this point: J_Pᵀ F.
    #[inline(always)]
    pub fn generalized(&self, fx: T, fz: T) -> [T; 2] {
        [self.jx[0] * fx + self.jz[0] * fz, self.jx[1] * fx + self.jz[1] * fz]
    }
}
