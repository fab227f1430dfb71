//! Exact planar kinematics of the implement (docs/model.md §2.1): positions of the body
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

/// The sines and cosines of a posture: α = φ₀ + φ and γ at q.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture<T> {
    /// The generalized coordinates (φ, γ), rad.
    pub q: [T; 2],
    sa: T,
    ca: T,
    sg: T,
    cg: T,
}

/// Largest angle step, rad, that [`Posture::near`] takes by series (beyond it the
/// trigonometric functions are called).
pub const SERIES_STEP: f64 = 0.01;

impl<T: Real> Posture<T> {
    /// The posture at q (γ = 0 unless `pin`).
    #[inline(always)]
    pub fn at(phi0: f64, q: [T; 2], pin: bool) -> Posture<T> {
        let (sa, ca) = (T::splat(phi0) + q[0]).sin_cos();
        let (sg, cg) = if pin { q[1].sin_cos() } else { (T::zero(), T::one()) };
        Posture { q, sa, ca, sg, cg }
    }

    /// The posture at q, from this one by the angle-addition formulas with the sine
    /// and cosine of the small steps δ = q − self.q by their Taylor series (through
    /// δ⁷ and δ⁸: for |δ| ≤ [`SERIES_STEP`] the first omitted terms, δ⁹/9! and
    /// δ¹⁰/10!, are below 3e-24, far under an ulp). A lane with a larger step falls back
    /// to [`Posture::at`] for the whole pack.
    #[inline(always)]
    pub fn near(&self, phi0: f64, q: [T; 2], pin: bool) -> Posture<T> {
        let d = [q[0] - self.q[0], q[1] - self.q[1]];
        let largest = if pin { d[0].abs().max(d[1].abs()) } else { d[0].abs() };
        if !largest.all_at_most(SERIES_STEP) {
            return Posture::at(phi0, q, pin);
        }
        let (s0, c0) = small_sin_cos(d[0]);
        let (sa, ca) = (self.sa * c0 + self.ca * s0, self.ca * c0 - self.sa * s0);
        let (sg, cg) = if pin {
            let (s1, c1) = small_sin_cos(d[1]);
            (self.sg * c1 + self.cg * s1, self.cg * c1 - self.sg * s1)
        } else {
            (T::zero(), T::one())
        };
        Posture { q, sa, ca, sg, cg }
    }
}

/// sin δ and cos δ by their Taylor series through δ⁷ and δ⁸, for |δ| ≤ 0.01.
#[inline(always)]
fn small_sin_cos<T: Real>(d: T) -> (T, T) {
    let z = d * d;
    let s = d
        * (T::one()
            - z * T::splat(1.0 / 6.0)
                * (T::one() - z * T::splat(1.0 / 20.0) * (T::one() - z * T::splat(1.0 / 42.0))));
    let c = T::one()
        - z * T::splat(0.5)
            * (T::one()
                - z * T::splat(1.0 / 12.0)
                    * (T::one() - z * T::splat(1.0 / 30.0) * (T::one() - z * T::splat(1.0 / 56.0))));
    (s, c)
}

impl<T: Real> Frame<T> {
    #[inline(always)]
    pub fn new(h_a: f64, l_ab: f64, phi0: f64, q: [T; 2], pin: bool) -> Frame<T> {
        Frame::of(h_a, l_ab, &Posture::at(phi0, q, pin), pin)
    }

    /// The frame of a posture whose trigonometry is known.
    #[inline(always)]
    pub fn of(h_a: f64, l_ab: f64, posture: &Posture<T>, pin: bool) -> Frame<T> {
        let l = T::splat(l_ab);
        let Posture { sa, ca, sg, cg, .. } = *posture;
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

/// Where the implement's points are at one state (docs/model.md §2.1), for drawing it
/// to scale: X relative to the hitch pivot A (which moves uniformly with the tractor),
/// Z absolute (0 at the mean soil surface), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// The coordinates (φ, γ), rad (γ = 0 for a parallelogram hitch).
    pub q: [f64; 2],
    /// The hitch pivot A = (0, h_a).
    pub hitch: [f64; 2],
    /// The joint B at the end of the hitch link AB.
    pub joint: [f64; 2],
    /// The centre of mass E.
    pub centre_of_mass: [f64; 2],
    /// The working-body tip W.
    pub tip: [f64; 2],
    /// The roller axles O (front) and O₁ (rear).
    pub axles: [[f64; 2]; 2],
    /// The roller radii, m.
    pub radius: [f64; 2],
    /// The soil heights ξ under O, O₁, W, m (as given).
    pub soil: [f64; 3],
    /// The contact points: the soil under each axle, (X_i, ξ_i). The model reads the soil
    /// at the axle's reference X (§2.5), so ξ_i is drawn at the axle's X.
    pub contact: [[f64; 2]; 2],
    /// Penetrations δ_i = ξ_i − (Z_i − r_i), m (negative: clear of the soil).
    pub penetration: [f64; 2],
    /// Whether each roller touches the soil (δ_i > 0).
    pub in_contact: [bool; 2],
    /// The working depth h_W = ξ_W − Z_W, m.
    pub depth: f64,
}

impl super::Implement {
    /// The positions of A, B, E, W and the roller axles at coordinates `q` over soil
    /// heights `soil` (under O, O₁, W), with the contact geometry of docs/model.md
    /// §2.2. For a parallelogram hitch `q[1]` is ignored (γ ≡ 0).
    pub fn pose(&self, q: [f64; 2], soil: [f64; 3]) -> Pose {
        let p = &self.params;
        let pin = p.hitch == super::Hitch::Pin;
        let q = if pin { q } else { [q[0], 0.0] };
        let frame = Frame::new(p.h_a, p.l_ab, p.phi0, q, pin);
        let at = |offset: Offset| {
            let point = frame.point(offset);
            [frame.bx + point.rx, point.z]
        };
        let axles = [at(self.derived.roller_offsets[0]), at(self.derived.roller_offsets[1])];
        let radius = [p.rollers[0].r, p.rollers[1].r];
        let penetration = [0, 1].map(|i| soil[i] - (axles[i][1] - radius[i]));
        let tip = at(p.w);
        Pose {
            q,
            hitch: [0.0, p.h_a],
            joint: [frame.bx, frame.bz],
            centre_of_mass: at(p.e),
            tip,
            axles,
            radius,
            soil,
            contact: [[axles[0][0], soil[0]], [axles[1][0], soil[1]]],
            penetration,
            in_contact: penetration.map(|d| d > 0.0),
            depth: soil[2] - tip[1],
        }
    }
}
