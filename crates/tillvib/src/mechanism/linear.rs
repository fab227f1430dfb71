//! Exact linearisation about a static equilibrium (docs/model.md §2.4): the analytic
//! derivatives of the generalized forces with respect to q, q̇, ξ and ξ̇ at q̇ = 0,
//! shared with the equilibrium solver, and the linear model's modes.

use nalgebra::{Complex, DMatrix, DVector};

use super::Implement;
use super::equilibrium::Equilibrium;
use super::kinematics::{Frame, Point};
use super::params::Hitch;
use crate::Result;

/// M₀ Δq̈ + C Δq̇ + K Δq = B u + B_d u̇ with u = (ξ_O, ξ_O₁, ξ_W); dof × dof and dof × 3.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// Number of coordinates (2 pin, 1 parallelogram).
    pub dof: usize,
    /// Mass matrix M(q*).
    pub m: DMatrix<f64>,
    /// Damping matrix −∂Q/∂q̇.
    pub c: DMatrix<f64>,
    /// Stiffness matrix −∂Q/∂q (including the geometric terms of the static forces).
    pub k: DMatrix<f64>,
    /// ∂Q/∂ξ of the three soil inputs.
    pub b: DMatrix<f64>,
    /// ∂Q/∂ξ̇ of the three soil inputs.
    pub bd: DMatrix<f64>,
    /// ∂Z_W/∂q at q*: the depth deviation is u_W − depth_q · Δq.
    pub depth_q: DVector<f64>,
    /// ∂Z_i/∂q at q* of each roller axle.
    pub roller_q: [DVector<f64>; 2],
    /// Tangent contact stiffness k_i p_i δ*^(p_i − 1); 0 if lifted, N/m.
    pub roller_stiffness: [f64; 2],
    /// Contact damping c_i; 0 if lifted, N·s/m.
    pub roller_damping: [f64; 2],
    /// The equilibrium linearised about.
    pub equilibrium: Equilibrium,
    /// X of O, O₁, W relative to A in the reference posture, m: with the travel speed
    /// they give the track delays of the frequency responses.
    pub track_offsets: [f64; 3],
}

/// One mode of the linear model (docs/model.md §2.4).
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Eigenvalue λ of the state matrix (Im λ ≥ 0), 1/s.
    pub eigenvalue: Complex<f64>,
    /// |λ|/(2π), Hz.
    pub natural_frequency: f64,
    /// −Re λ/|λ|.
    pub damping_ratio: f64,
    /// Im λ/(2π), Hz (0 for an overdamped motion).
    pub damped_frequency: f64,
    /// Mode shape in q, scaled so that its largest component is 1.
    pub shape: Vec<Complex<f64>>,
    /// A real eigenvalue: an overdamped (non-oscillating) motion.
    pub overdamped: bool,
}

/// Generalized forces and their derivatives at (q, q̇ = 0) over constant soil heights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Statics {
    pub force: [f64; 2],
    pub stiffness: [[f64; 2]; 2],
    pub damping: [[f64; 2]; 2],
    pub input: [[f64; 2]; 3],
    pub input_rate: [[f64; 2]; 3],
    pub penetration: [f64; 2],
    pub load: [f64; 2],
    pub in_contact: [bool; 2],
    pub tangent: [f64; 2],
    pub depth: f64,
    pub depth_q: [f64; 2],
    pub roller_q: [[f64; 2]; 2],
}

/// Adds a force F = dir · s(Z) at `pt`, with ds/dZ = −stiffness, ds/dŻ = −damping:
/// its generalized force, geometric stiffness and its stiffness, damping, input terms.
#[allow(clippy::needless_range_loop)] // j, k index four arrays at once
fn add_point(
    st: &mut Statics,
    frame: &Frame<f64>,
    pt: &Point<f64>,
    force: [f64; 2],
    dir: [f64; 2],
    stiffness: f64,
    damping: f64,
    input: usize,
) {
    let g = pt.generalized(force[0], force[1]);
    st.force[0] += g[0];
    st.force[1] += g[1];
    // ∂J[:, φ]/∂φ = (l cos α, l sin α); ∂J[:, γ]/∂γ = −R(γ) p.
    st.stiffness[0][0] -= -frame.bx * force[0] + frame.dbx * force[1];
    st.stiffness[1][1] += pt.rx * force[0] + pt.rz * force[1];
    let lever = pt.generalized(dir[0], dir[1]);
    for j in 0..2 {
        for k in 0..2 {
            st.stiffness[j][k] += lever[j] * stiffness * pt.jz[k];
            st.damping[j][k] += lever[j] * damping * pt.jz[k];
        }
        st.input[input][j] += lever[j] * stiffness;
        st.input_rate[input][j] += lever[j] * damping;
    }
}

impl Implement {
    /// Generalized forces and their exact derivatives at posture q, at rest, over soil
    /// heights `heights` = [ξ_O, ξ_O₁, ξ_W] (unilateral contact, state as it is at q).
    pub(crate) fn statics(&self, q: [f64; 2], heights: [f64; 3]) -> Statics {
        let p = &self.params;
        let d = &self.derived;
        let pin = p.hitch == Hitch::Pin;
        let q = if pin { q } else { [q[0], 0.0] };
        let frame = Frame::new(p.h_a, p.l_ab, p.phi0, q, pin);
        let mut st = Statics {
            force: [0.0; 2],
            stiffness: [[0.0; 2]; 2],
            damping: [[0.0; 2]; 2],
            input: [[0.0; 2]; 3],
            input_rate: [[0.0; 2]; 3],
            penetration: [0.0; 2],
            load: [0.0; 2],
            in_contact: [false; 2],
            tangent: [0.0; 2],
            depth: 0.0,
            depth_q: [0.0; 2],
            roller_q: [[0.0; 2]; 2],
        };
        let e = frame.point(p.e);
        add_point(&mut st, &frame, &e, [0.0, -d.weight], [0.0, 0.0], 0.0, 0.0, 2);
        st.force[0] += p.tau_h - p.k_h * q[0];
        st.stiffness[0][0] += p.k_h;
        st.damping[0][0] += p.c_h;

        for (i, roller) in p.rollers.iter().enumerate() {
            let axle = frame.point(d.roller_offsets[i]);
            let delta = heights[i] - axle.z + roller.r;
            st.penetration[i] = delta;
            st.roller_q[i] = axle.jz;
            if delta > 0.0 {
                let load = roller.k * delta.powf(roller.p);
                let tangent = roller.k * roller.p * delta.powf(roller.p - 1.0);
                st.in_contact[i] = true;
                st.load[i] = load;
                st.tangent[i] = tangent;
                let dir = [-roller.f, 1.0];
                add_point(&mut st, &frame, &axle, [dir[0] * load, load], dir, tangent, roller.c, i);
            }
        }

        let tip = frame.point(p.w);
        st.depth = heights[2] - tip.z;
        st.depth_q = tip.jz;
        let f_w = p.p_z + p.c3 * (st.depth - d.h_w_ref);
        match &d.draft_law {
            None => add_point(&mut st, &frame, &tip, [-p.p_x, f_w], [0.0, 1.0], p.c3, p.k3, 2),
            Some(law) => {
                // draft p_x + D(h), vertical f_w + r D(h): dD/dZ = −dD/dh (h = ξ_W − Z_W)
                let (soil, slope) = law.draft(st.depth);
                let r = law.vertical_ratio;
                let force = [-(p.p_x + soil), f_w + r * soil];
                add_point(&mut st, &frame, &tip, force, [0.0, 1.0], p.c3 + r * slope, p.k3, 2);
                add_point(&mut st, &frame, &tip, [0.0, 0.0], [-1.0, 0.0], slope, 0.0, 2);
            }
        }

        if !pin {
            // γ is not a coordinate: drop its row and column.
            st.force[1] = 0.0;
            for j in 0..2 {
                st.stiffness[1][j] = 0.0;
                st.stiffness[j][1] = 0.0;
                st.damping[1][j] = 0.0;
                st.damping[j][1] = 0.0;
            }
            for row in st.input.iter_mut().chain(st.input_rate.iter_mut()) {
                row[1] = 0.0;
            }
            st.depth_q[1] = 0.0;
            st.roller_q[0][1] = 0.0;
            st.roller_q[1][1] = 0.0;
        }
        st
    }

    /// The mass matrix M(q) (dof × dof).
    pub(crate) fn mass_matrix(&self, q: [f64; 2]) -> DMatrix<f64> {
        let p = &self.params;
        let d = &self.derived;
        match p.hitch {
            Hitch::Parallelogram => DMatrix::from_element(1, 1, d.m_phi),
            Hitch::Pin => {
                let frame = Frame::new(p.h_a, p.l_ab, p.phi0, q, true);
                let e = frame.point(p.e);
                let m12 = p.m * (e.jx[0] * e.jx[1] + e.jz[0] * e.jz[1]);
                DMatrix::from_row_slice(2, 2, &[d.m_phi, m12, m12, d.m_gamma])
            }
        }
    }

    /// Exact linearisation about the flat-soil static equilibrium (docs/model.md §2.4).
    ///
    /// Every mode's eigenvalue λ is a root of the characteristic polynomial
    /// det(λ²M + λC + K) = 0 of the linear model (checked here by the 2×2 determinant,
    /// independently of the state-matrix eigensolver [`LinearModel::modes`] uses):
    ///
    /// ```
    /// use tillvib::mechanism::Implement;
    ///
    /// let lin = Implement::preset("cultivator")?.linearize()?;
    /// // the equilibrium it linearises about balances the forces to the model's 1e-9
    /// assert!(lin.equilibrium.residual < 1e-9);
    ///
    /// let modes = lin.modes();
    /// assert_eq!(modes.len(), lin.dof); // two underdamped modes for a pin hitch
    /// for mode in &modes {
    ///     assert!(mode.natural_frequency > 0.0 && mode.damping_ratio > 0.0); // stable
    ///     let l = mode.eigenvalue;
    ///     let a = |i: usize, j: usize| l * l * lin.m[(i, j)] + l * lin.c[(i, j)] + lin.k[(i, j)];
    ///     let (det, scale) = match lin.dof {
    ///         1 => (a(0, 0), (l * l * lin.m[(0, 0)]).norm()),
    ///         _ => (a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0), (a(0, 0) * a(1, 1)).norm()),
    ///     };
    ///     assert!(det.norm() <= 1e-9 * scale, "λ = {l}: |det| = {}", det.norm());
    /// }
    /// // slowest first
    /// assert!(modes.windows(2).all(|w| w[0].eigenvalue.norm() <= w[1].eigenvalue.norm()));
    /// # Ok::<(), tillvib::Error>(())
    /// ```
    pub fn linearize(&self) -> Result<LinearModel> {
        let equilibrium = self.equilibrium()?;
        Ok(self.linearize_about(equilibrium))
    }

    pub(crate) fn linearize_about(&self, equilibrium: Equilibrium) -> LinearModel {
        let n = self.dof();
        let st = self.statics(equilibrium.q, [0.0; 3]);
        let square = |a: &[[f64; 2]; 2]| DMatrix::from_fn(n, n, |i, j| a[i][j]);
        let inputs = |a: &[[f64; 2]; 3]| DMatrix::from_fn(n, 3, |i, j| a[j][i]);
        let vector = |v: &[f64; 2]| DVector::from_fn(n, |i, _| v[i]);
        let p = &self.params;
        LinearModel {
            dof: n,
            m: self.mass_matrix(equilibrium.q),
            c: square(&st.damping),
            k: square(&st.stiffness),
            b: inputs(&st.input),
            bd: inputs(&st.input_rate),
            depth_q: vector(&st.depth_q),
            roller_q: [vector(&st.roller_q[0]), vector(&st.roller_q[1])],
            roller_stiffness: st.tangent,
            roller_damping: [
                if st.in_contact[0] { p.rollers[0].c } else { 0.0 },
                if st.in_contact[1] { p.rollers[1].c } else { 0.0 },
            ],
            equilibrium,
            track_offsets: self.track_offsets(),
        }
    }
}

impl LinearModel {
    /// The linear model with each roller's tangent contact stiffness set to `k_t` (N/m):
    /// K + Σ_i (k_t,i − k_t,i*) (∂Z_i/∂q)(∂Z_i/∂q)ᵀ, the vertical contact term of the
    /// stiffness at another penetration (the rolling resistance's share of it is left
    /// as it is). The engine uses it to check RK4's step against the stiffest contact a
    /// run reached (docs/model.md §4.1).
    pub fn with_contact_stiffness(&self, k_t: [f64; 2]) -> LinearModel {
        let mut out = self.clone();
        for (i, &k) in k_t.iter().enumerate() {
            let dk = k - self.roller_stiffness[i];
            let j = &self.roller_q[i];
            for r in 0..self.dof {
                for c in 0..self.dof {
                    out.k[(r, c)] += dk * j[r] * j[c];
                }
            }
            out.roller_stiffness[i] = k;
        }
        out
    }

    /// The first-order state matrix [[0, I], [−M⁻¹K, −M⁻¹C]] of x = (Δq, Δq̇).
    pub fn state_matrix(&self) -> DMatrix<f64> {
        let n = self.dof;
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        // M is symmetric positive definite (validated masses and inertia).
        let m_inv = self.m.clone().try_inverse().unwrap_or_else(|| DMatrix::zeros(n, n));
        let mk = -&m_inv * &self.k;
        let mc = -&m_inv * &self.c;
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            for j in 0..n {
                a[(n + i, j)] = mk[(i, j)];
                a[(n + i, n + j)] = mc[(i, j)];
            }
        }
        a
    }

    /// Modes, slowest first: one per complex-conjugate pair, and each real eigenvalue
    /// as an overdamped motion.
    pub fn modes(&self) -> Vec<Mode> {
        let mut lambdas: Vec<Complex<f64>> =
            self.state_matrix().complex_eigenvalues().iter().copied().filter(|l| l.im >= 0.0).collect();
        lambdas.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
        lambdas
            .into_iter()
            .map(|lambda| {
                let norm = lambda.norm();
                let overdamped = lambda.im.abs() <= 1e-12 * norm.max(1e-300);
                Mode {
                    eigenvalue: lambda,
                    natural_frequency: norm / (2.0 * std::f64::consts::PI),
                    damping_ratio: if norm > 0.0 { -lambda.re / norm } else { 0.0 },
                    damped_frequency: if overdamped { 0.0 } else { lambda.im / (2.0 * std::f64::consts::PI) },
                    shape: self.mode_shape(lambda),
                    overdamped,
                }
            })
            .collect()
    }

    /// A null vector of λ²M + λC + K, largest component scaled to 1.
    fn mode_shape(&self, lambda: Complex<f64>) -> Vec<Complex<f64>> {
        if self.dof == 1 {
            return vec![Complex::new(1.0, 0.0)];
        }
        let at = |i: usize, j: usize| {
            lambda * lambda * self.m[(i, j)] + lambda * self.c[(i, j)] + Complex::new(self.k[(i, j)], 0.0)
        };
        let (r0, r1) = ([at(0, 0), at(0, 1)], [at(1, 0), at(1, 1)]);
        let row = if r0[0].norm() + r0[1].norm() >= r1[0].norm() + r1[1].norm() { r0 } else { r1 };
        let v = [-row[1], row[0]];
        let scale = if v[0].norm() >= v[1].norm() { v[0] } else { v[1] };
        if scale.norm() == 0.0 {
            return vec![Complex::new(1.0, 0.0), Complex::new(0.0, 0.0)];
        }
        vec![v[0] / scale, v[1] / scale]
    }
}
