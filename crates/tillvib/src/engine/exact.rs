//! Exact discretisation of the linear model (docs/model.md §2.4) for a piecewise-linear
//! input: M₀ Δq̈ + C Δq̇ + K Δq = B u + B_d u̇.
//!
//! As a first-order system x = (Δq, Δq̇), x' = A x + E u + F u̇ with
//! A = [[0, I], [−M₀⁻¹K, −M₀⁻¹C]], E = [0; M₀⁻¹B], F = [0; M₀⁻¹B_d]. Within a step of
//! length h the input is linear, u(t_n + s) = u_n + s (u_{n+1} − u_n)/h, and its rate
//! constant, so
//!
//! x_{n+1} = Φ x_n + Γ_a (E u_n + F Δu/h) + Γ_b E Δu/h,
//! Φ = e^{Ah}, Γ_a = ∫₀ʰ e^{A(h−s)} ds, Γ_b = ∫₀ʰ e^{A(h−s)} s ds,
//!
//! with all three read off one block exponential (Van Loan 1978):
//! exp([[A, I, 0], [0, 0, I], [0, 0, 0]] h) = [[Φ, Γ_a, Γ_b], [0, I, hI], [0, 0, I]].
//! Collecting terms, x_{n+1} = Φ x_n + P₀ u_n + P₁ u_{n+1}: exact at any h for an input
//! that is linear between the step times.
//!
//! `LinearRun` (crate-internal) is the implement's linear model prepared for this stepping (the
//! discretisation and the output maps), `LinearLanes` a lane group of runs stepped
//! by it.

use nalgebra::DMatrix;

use crate::engine::control::Stepped;
use crate::engine::integrate::{Integrator, Sample};
use crate::engine::outputs::Outputs;
use crate::engine::track::LaneHeights;
use crate::lanes::Real;
use crate::mechanism::LinearModel;

use crate::{Error, Result};

/// The largest state (2 degrees of freedom) and input (3 soil points) sizes.
pub const MAX_STATE: usize = 4;
/// Number of inputs u = (ξ_O, ξ_O₁, ξ_W).
pub const INPUTS: usize = 3;

/// x_{n+1} = Φ x_n + P₀ u_n + P₁ u_{n+1}, padded to fixed sizes (unused rows and
/// columns are zero, so an unused state stays exactly zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretisation {
    /// State transition e^{Ah}.
    pub phi: [[f64; MAX_STATE]; MAX_STATE],
    /// Coefficient of the input at the start of the step.
    pub p0: [[f64; INPUTS]; MAX_STATE],
    /// Coefficient of the input at the end of the step.
    pub p1: [[f64; INPUTS]; MAX_STATE],
    /// State size actually used (2 × degrees of freedom).
    pub n: usize,
}

/// First-order form (A, E, F) of M ẍ + C ẋ + K x = B u + B_d u̇.
pub fn first_order(
    m: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k: &DMatrix<f64>,
    b: &DMatrix<f64>,
    bd: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
    let dof = m.nrows();
    let minv = m.clone().try_inverse().ok_or_else(|| {
        Error::invalid("mass matrix", format!("{m}"), "must be invertible (positive mass and inertia)")
    })?;
    let inputs = b.ncols();
    let mut a = DMatrix::zeros(2 * dof, 2 * dof);
    a.view_mut((0, dof), (dof, dof)).fill_with_identity();
    a.view_mut((dof, 0), (dof, dof)).copy_from(&(-&minv * k));
    a.view_mut((dof, dof), (dof, dof)).copy_from(&(-&minv * c));
    let mut e = DMatrix::zeros(2 * dof, inputs);
    e.view_mut((dof, 0), (dof, inputs)).copy_from(&(&minv * b));
    let mut f = DMatrix::zeros(2 * dof, inputs);
    f.view_mut((dof, 0), (dof, inputs)).copy_from(&(&minv * bd));
    Ok((a, e, f))
}

/// Φ, Γ_a, Γ_b of x' = A x + w(t) over a step h, from Van Loan's block exponential.
pub fn van_loan(a: &DMatrix<f64>, h: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut big = DMatrix::zeros(3 * n, 3 * n);
    big.view_mut((0, 0), (n, n)).copy_from(a);
    big.view_mut((0, n), (n, n)).fill_with_identity();
    big.view_mut((n, 2 * n), (n, n)).fill_with_identity();
    let ex = (big * h).exp();
    (
        ex.view((0, 0), (n, n)).into_owned(),
        ex.view((0, n), (n, n)).into_owned(),
        ex.view((0, 2 * n), (n, n)).into_owned(),
    )
}

impl Discretisation {
    /// Discretises x' = A x + E u + F u̇ (n ≤ 4 states, 3 inputs) for step `h`.
    pub fn new(a: &DMatrix<f64>, e: &DMatrix<f64>, f: &DMatrix<f64>, h: f64) -> Result<Self> {
        let n = a.nrows();
        if n > MAX_STATE || e.ncols() != INPUTS || f.ncols() != INPUTS {
            return Err(Error::invalid(
                "linear model",
                format!("{n} states, {} inputs", e.ncols()),
                "must have at most 4 states and exactly 3 inputs",
            ));
        }
        let (phi, ga, gb) = van_loan(a, h);
        let p1 = (&ga * f + &gb * e) / h;
        let p0 = &ga * e - &p1;
        let mut out = Discretisation { phi: [[0.0; 4]; 4], p0: [[0.0; 3]; 4], p1: [[0.0; 3]; 4], n };
        for i in 0..n {
            for j in 0..n {
                out.phi[i][j] = phi[(i, j)];
            }
            for j in 0..INPUTS {
                out.p0[i][j] = p0[(i, j)];
                out.p1[i][j] = p1[(i, j)];
            }
        }
        if out
            .phi
            .iter()
            .flatten()
            .chain(out.p0.iter().flatten())
            .chain(out.p1.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid("dt", h, "gives a non-finite matrix exponential; use a smaller step"));
        }
        Ok(out)
    }

    /// One step, lane-wise for SIMD scalars.
    ///
    /// Loops, not `each` with a closure: the step runs from two kernels (a linear run
    /// and a nonlinear run's control), and LLVM then left the closure out of line,
    /// compiled without the kernel's instruction set (measured: the linear path six
    /// times slower).
    ///
    /// A one-coordinate model (a parallelogram hitch: 2 states) steps only its 2 × 2 block
    /// and its 2 rows of inputs; the padding's rows and columns are zero, and leaving
    /// their terms out gives the same bits (an accumulator that starts at +0 never
    /// becomes −0, so adding ±0 to it changes nothing) at less than half the work.
    #[inline(always)]
    pub fn step<T: Real>(&self, x: &[T; MAX_STATE], u0: &[T; INPUTS], u1: &[T; INPUTS]) -> [T; MAX_STATE] {
        if self.n == 2 { self.step_of::<T, 2>(x, u0, u1) } else { self.step_of::<T, MAX_STATE>(x, u0, u1) }
    }

    /// [`Discretisation::step`] over the first `S` states (the rest 0).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    fn step_of<T: Real, const S: usize>(
        &self,
        x: &[T; MAX_STATE],
        u0: &[T; INPUTS],
        u1: &[T; INPUTS],
    ) -> [T; MAX_STATE] {
        let mut next = [T::zero(); MAX_STATE];
        for i in 0..S {
            let mut acc = T::splat(0.0);
            for j in 0..S {
                acc += T::splat(self.phi[i][j]) * x[j];
            }
            for j in 0..INPUTS {
                acc += T::splat(self.p0[i][j]) * u0[j] + T::splat(self.p1[i][j]) * u1[j];
            }
            next[i] = acc;
        }
        next
    }
}

/// The linear model prepared for stepping: discretisation and output maps.
#[derive(Debug, Clone)]
pub(crate) struct LinearRun {
    pub(crate) disc: Discretisation,
    pub(crate) dof: usize,
    /// Static deflection per unit soil height: Δq = K⁻¹B u (rest on constant soil).
    pub(crate) static_gain: [[f64; 3]; 2],
    pub(crate) depth_q: [f64; 2],
    pub(crate) roller_q: [[f64; 2]; 2],
    pub(crate) stiffness: [f64; 2],
    pub(crate) damping: [f64; 2],
    pub(crate) load: [f64; 2],
    /// The equilibrium posture the deviations are taken from, rad.
    q_star: [f64; 2],
}

impl LinearRun {
    /// The linear model `lin`, of first-order form (a, e, f) ([`first_order`]) about
    /// the equilibrium posture `q_star`, discretised for step `dt`.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn new(
        lin: &LinearModel,
        a: &DMatrix<f64>,
        e: &DMatrix<f64>,
        f: &DMatrix<f64>,
        dt: f64,
        q_star: [f64; 2],
    ) -> Result<LinearRun> {
        let dof = lin.dof;
        let disc = Discretisation::new(a, e, f, dt)?;
        let kinv = lin.k.clone().try_inverse().ok_or_else(|| Error::StaticallyUnstable {
            detail: "the linear model's stiffness matrix is singular".into(),
        })?;
        let g = kinv * &lin.b;
        let mut static_gain = [[0.0; 3]; 2];
        let mut depth_q = [0.0; 2];
        let mut roller_q = [[0.0; 2]; 2];
        for i in 0..dof {
            for j in 0..3 {
                static_gain[i][j] = g[(i, j)];
            }
            depth_q[i] = lin.depth_q[i];
            roller_q[0][i] = lin.roller_q[0][i];
            roller_q[1][i] = lin.roller_q[1][i];
        }
        Ok(LinearRun {
            disc,
            dof,
            static_gain,
            depth_q,
            roller_q,
            stiffness: lin.roller_stiffness,
            damping: lin.roller_damping,
            load: lin.equilibrium.roller_load,
            q_star,
        })
    }
}

/// The soil variability's input to the linear model (docs/model.md §3.8): g at O, O₁,
/// W through the generalized forces Q_g ([`crate::mechanism::SoilGains`]), discretised
/// like the heights (first-order hold, no rate term), and its direct part of each
/// roller's force, F_i* g_i.
#[derive(Debug, Clone)]
pub(crate) struct SoilRun {
    /// Coefficients of g at the start and the end of the step.
    pub(crate) p0: [[f64; INPUTS]; MAX_STATE],
    pub(crate) p1: [[f64; INPUTS]; MAX_STATE],
    /// Static deflection per unit g: Δq = K⁻¹ Q_g g.
    pub(crate) static_gain: [[f64; 3]; 2],
    /// F_i* (0 where the variability does not reach the rollers), N.
    pub(crate) load: [f64; 2],
}

impl SoilRun {
    /// For the linear model `lin` and its soil gains `gains` (already restricted to the
    /// points the variability reaches) at step `dt`.
    pub(crate) fn new(lin: &LinearModel, gains: &crate::mechanism::SoilGains, dt: f64) -> Result<SoilRun> {
        let dof = lin.dof;
        let bg = DMatrix::from_fn(dof, 3, |i, p| gains.input[p][i]);
        let zero = DMatrix::zeros(dof, 3);
        let (a, e, f) = first_order(&lin.m, &lin.c, &lin.k, &bg, &zero)?;
        let disc = Discretisation::new(&a, &e, &f, dt)?;
        let kinv = lin.k.clone().try_inverse().ok_or_else(|| Error::StaticallyUnstable {
            detail: "the linear model's stiffness matrix is singular".into(),
        })?;
        let g = kinv * &bg;
        let static_gain =
            std::array::from_fn(|i| std::array::from_fn(|p| if i < dof { g[(i, p)] } else { 0.0 }));
        Ok(SoilRun { p0: disc.p0, p1: disc.p1, static_gain, load: gains.roller_load })
    }
}

/// The linear model (docs/model.md §2.4) stepped exactly over up to `T::WIDTH` runs at
/// once, each lane starting from the static deflection on its heights at t = 0.
///
/// It borrows the lane heights rather than owning them, so that it has no destructor
/// and lives in registers (see [`crate::engine::rk4::NonlinearLanes`]).
pub(crate) struct LinearLanes<'a, T> {
    lin: &'a LinearRun,
    heights: &'a LaneHeights<T>,
    /// The soil variability's input and its g at the step times, if the soil varies.
    soil: Option<(&'a SoilRun, &'a LaneHeights<T>)>,
    /// g at the current step.
    g0: [T; 3],
    /// The state at t = 0.
    x: [T; 4],
    u0: [T; 3],
    inv_dt: T,
}

impl<'a, T: Real> LinearLanes<'a, T> {
    /// The lanes whose heights at the step times are `heights`, at step `dt`.
    #[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
    #[inline(always)]
    pub(crate) fn new(lin: &'a LinearRun, heights: &'a LaneHeights<T>, dt: f64) -> Self {
        let u0: [T; 3] = heights.at(0);
        // rest on the constant soil under the points at t = 0: K Δq = B u
        let mut x = [T::zero(); 4];
        for i in 0..lin.dof {
            for j in 0..3 {
                x[i] += T::splat(lin.static_gain[i][j]) * u0[j];
            }
        }
        LinearLanes { lin, heights, soil: None, g0: [T::zero(); 3], x, u0, inv_dt: T::splat(1.0 / dt) }
    }

    /// The same lanes with the soil variability's input `soil` (docs/model.md §3.8):
    /// its run and g at the step times; the start adds the static deflection on g(0).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(crate) fn with_soil(mut self, soil: Option<(&'a SoilRun, &'a LaneHeights<T>)>) -> Self {
        if let Some((run, g)) = soil {
            self.g0 = g.at(0);
            for i in 0..self.lin.dof {
                for j in 0..3 {
                    self.x[i] += T::splat(run.static_gain[i][j]) * self.g0[j];
                }
            }
        }
        self.soil = soil;
        self
    }

    /// The outputs at step n, whose input's linear piece ends at `u1`; the rates are
    /// those of that piece [t_n, t_n+1].
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn sample(&self, x: &[T; 4], u1: &[T; 3]) -> Sample<T> {
        let (lin, u0) = (self.lin, &self.u0);
        let dof = lin.dof;
        let mut dz_w = T::zero();
        let mut dz = [T::zero(); 2];
        let mut dzd = [T::zero(); 2];
        for i in 0..dof {
            dz_w += T::splat(lin.depth_q[i]) * x[i];
            for r in 0..2 {
                dz[r] += T::splat(lin.roller_q[r][i]) * x[i];
                dzd[r] += T::splat(lin.roller_q[r][i]) * x[dof + i];
            }
        }
        // a method, not `each` with a closure: this runs from two places, and LLVM then
        // leaves the closure out of line, compiled without the kernel's instruction set
        let mut force = [self.roller_force(0, u1, &dz, &dzd), self.roller_force(1, u1, &dz, &dzd)];
        if let Some((run, _)) = self.soil {
            // the static load scaled by the factor's linear part, F_i* g_i
            for r in 0..2 {
                force[r] += T::splat(run.load[r]) * self.g0[r];
            }
        }
        // the linear model has no domain to leave: its penetrations are not followed
        Sample {
            depth_deviation: u0[2] - dz_w,
            roller_force: force,
            penetration: [T::zero(); 2],
            contact: force,
            state: *x,
        }
    }

    /// Roller r's force over the input piece ending at `u1`, given the roller points'
    /// deflections `dz` and their rates `dzd`.
    #[inline(always)]
    fn roller_force(&self, r: usize, u1: &[T; 3], dz: &[T; 2], dzd: &[T; 2]) -> T {
        let (lin, u0) = (self.lin, &self.u0);
        let rate = (u1[r] - u0[r]) * self.inv_dt;
        T::splat(lin.load[r])
            + T::splat(lin.stiffness[r]) * (u0[r] - dz[r])
            + T::splat(lin.damping[r]) * (rate - dzd[r])
    }
}

impl<T: Real> Stepped<T> for LinearLanes<'_, T> {
    /// Step n from state `x` at t_n: the outputs at t_n and the state at t_{n+1}. The
    /// linear run's step ([`Integrator::advance`]) and a nonlinear run's control
    /// ([`crate::engine::control::Controlled`]) both take it, so their samples are
    /// the same bits.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    fn sample_and_step(&mut self, x: &[T; 4], n: usize) -> (Sample<T>, [T; 4]) {
        let u1: [T; 3] = self.heights.at(n + 1);
        let sample = self.sample(x, &u1);
        let mut next = self.lin.disc.step(x, &self.u0, &u1);
        if let Some((run, g)) = self.soil {
            let g1 = g.at(n + 1);
            for (i, v) in next.iter_mut().enumerate() {
                for j in 0..INPUTS {
                    *v += T::splat(run.p0[i][j]) * self.g0[j] + T::splat(run.p1[i][j]) * g1[j];
                }
            }
            self.g0 = g1;
        }
        self.u0 = u1;
        (sample, next)
    }
}

impl<T: Real> Integrator<T> for LinearLanes<'_, T> {
    type State = [T; 4];

    #[inline(always)]
    fn initial(&self) -> [T; 4] {
        self.x
    }

    #[inline(always)]
    fn advance(&mut self, x: &[T; 4], n: usize, out: &mut Outputs<T>) -> Result<[T; 4]> {
        let (sample, next) = self.sample_and_step(x, n);
        out.push(n, &sample, self);
        Ok(next)
    }

    #[inline(always)]
    fn last(&mut self, x: &[T; 4], steps: usize) -> Sample<T> {
        // the rates of the piece after the last step time, as at every step before
        let u1: [T; 3] = self.heights.at(steps + 1);
        self.sample(x, &u1)
    }

    #[inline(always)]
    fn coordinates(&self, x: &[T; 4]) -> ([T; 2], [T; 2]) {
        let q_star = self.lin.q_star.map(T::splat);
        if self.lin.dof == 2 {
            ([q_star[0] + x[0], q_star[1] + x[1]], [x[2], x[3]])
        } else {
            ([q_star[0] + x[0], T::zero()], [x[1], T::zero()])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::dopri5::Dopri5;

    #[test]
    fn oscillator_ramp_is_exact_at_a_coarse_step() {
        // x'' + 2ζω x' + ω² x = ω² u + c u̇, u = r t, from rest: the particular solution
        // α t + β with α = r, β = (c − 2ζω) r / ω², plus the homogeneous part fitted to
        // x(0) = 0, x'(0) = 0.
        let (w, z, c, r) = (7.0, 0.2, 3.0, 0.4);
        let (beta, alpha) = ((c - 2.0 * z * w) * r / (w * w), r);
        let wd = w * (1.0f64 - z * z).sqrt();
        let (a0, b0) = (-beta, (-alpha + z * w * (-beta)) / wd);
        let exact = |t: f64| {
            let hom = (-z * w * t).exp() * (a0 * (wd * t).cos() + b0 * (wd * t).sin());
            (alpha * t + beta + hom, 0.0)
        };
        let m = DMatrix::from_element(1, 1, 1.0);
        let cm = DMatrix::from_element(1, 1, 2.0 * z * w);
        let k = DMatrix::from_element(1, 1, w * w);
        let b = DMatrix::from_row_slice(1, 3, &[w * w, 0.0, 0.0]);
        let bd = DMatrix::from_row_slice(1, 3, &[c, 0.0, 0.0]);
        let (a, e, f) = first_order(&m, &cm, &k, &b, &bd).unwrap();
        let h = 0.3; // coarser than a quarter period: only an exact scheme survives this
        let d = Discretisation::new(&a, &e, &f, h).unwrap();
        let mut x = [0.0f64; 4];
        for n in 0..20 {
            let u0 = [r * n as f64 * h, 0.0, 0.0];
            let u1 = [r * (n + 1) as f64 * h, 0.0, 0.0];
            x = d.step(&x, &u0, &u1);
            let (xe, _) = exact((n + 1) as f64 * h);
            assert!((x[0] - xe).abs() < 1e-13 * (1.0 + xe.abs()), "step {n}: {} vs {xe}", x[0]);
        }
        assert_eq!(x[2], 0.0);
    }

    #[test]
    fn a_one_coordinate_model_steps_its_block_with_the_bits_of_the_whole_matrix() {
        // the 2 × 2 path of `step` against the loop over the whole padded matrix, at
        // random states and inputs, signed zeros among them
        let m = DMatrix::from_element(1, 1, 1.7);
        let c = DMatrix::from_element(1, 1, 3.1);
        let k = DMatrix::from_element(1, 1, 900.0);
        let b = DMatrix::from_row_slice(1, 3, &[500.0, -200.0, 10.0]);
        let bd = DMatrix::from_row_slice(1, 3, &[5.0, 2.0, -1.0]);
        let (a, e, f) = first_order(&m, &c, &k, &b, &bd).unwrap();
        let d = Discretisation::new(&a, &e, &f, 2e-3).unwrap();
        assert_eq!(d.n, 2);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut draw = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            match state >> 61 {
                0 => 0.0,
                1 => -0.0,
                _ => ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1,
            }
        };
        for _ in 0..10_000 {
            let x = [draw(), draw(), 0.0, 0.0];
            let (u0, u1) = ([draw(), draw(), draw()], [draw(), draw(), draw()]);
            let block = d.step(&x, &u0, &u1);
            let whole = d.step_of::<f64, MAX_STATE>(&x, &u0, &u1);
            assert_eq!(block.map(f64::to_bits), whole.map(f64::to_bits), "x {x:?} u {u0:?} {u1:?}");
        }
    }

    #[test]
    fn two_dof_piecewise_linear_input_matches_dopri5() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]);
        let c = DMatrix::from_row_slice(2, 2, &[4.0, -1.0, -1.0, 3.0]);
        let k = DMatrix::from_row_slice(2, 2, &[900.0, -100.0, -100.0, 400.0]);
        let b = DMatrix::from_row_slice(2, 3, &[500.0, 200.0, 10.0, -50.0, 300.0, 20.0]);
        let bd = DMatrix::from_row_slice(2, 3, &[5.0, 2.0, 0.0, 0.0, 3.0, 1.0]);
        let (a, e, f) = first_order(&m, &c, &k, &b, &bd).unwrap();
        let h = 0.01;
        let d = Discretisation::new(&a, &e, &f, h).unwrap();
        let u = |n: usize| -> [f64; 3] {
            let t = n as f64;
            [0.01 * (0.7 * t).sin(), 0.02 * (0.3 * t).cos(), 0.005 * (t * 1.1).sin()]
        };
        // the input's linear piece is fixed per step: evaluating at the step's end must
        // not pick the next piece's rate
        let rhs = |n: usize, t: f64, x: &[f64; 4]| -> [f64; 4] {
            let s = t / h - n as f64;
            let (u0, u1) = (u(n), u(n + 1));
            let ut: [f64; 3] = std::array::from_fn(|j| u0[j] + s * (u1[j] - u0[j]));
            let ud: [f64; 3] = std::array::from_fn(|j| (u1[j] - u0[j]) / h);
            std::array::from_fn(|i| {
                let mut v = 0.0;
                for j in 0..4 {
                    v += a[(i, j)] * x[j];
                }
                for j in 0..3 {
                    v += e[(i, j)] * ut[j] + f[(i, j)] * ud[j];
                }
                v
            })
        };
        let mut x = [0.0f64; 4];
        let mut reference = Dopri5::new(0.0, [0.0; 4], 1e-12, 1e-15, 1e-4, h);
        // relative to each state's amplitude over the run (zero crossings have no
        // meaningful pointwise relative error)
        let mut amplitude = [0.0f64; 4];
        for n in 0..200 {
            x = d.step(&x, &u(n), &u(n + 1));
            reference.input_changed();
            reference.advance((n + 1) as f64 * h, |t, y| rhs(n, t, y)).unwrap();
            for i in 0..4 {
                amplitude[i] = amplitude[i].max(reference.x[i].abs());
                let scale = amplitude[i];
                assert!(
                    (x[i] - reference.x[i]).abs() < 1e-8 * scale,
                    "step {n} state {i}: {} vs {}",
                    x[i],
                    reference.x[i]
                );
            }
        }
    }
}
