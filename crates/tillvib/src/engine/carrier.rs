//! The linear model on a carrying vehicle (docs/model.md §2.11, §4.3), stepped exactly.
//!
//! The implement's linear model with the base motion w = L y of the vehicle's
//! coordinates y = (z_c, θ_c), L = [[1, −lever], [0, 1]], and the vehicle's own linear
//! equations form one second-order system in s = (Δq, y) with the five inputs
//! u = (ξ_O, ξ_O₁, ξ_W, ξ_f, ξ_r):
//!
//! ```text
//! [M₀  −B_ẅ L] s̈ + [C  −B_ẇ L] ṡ + [K  −B_w L] s = [B  0  ] u + [B_d  0   ] u̇
//! [0    M_c  ]     [0    C_c ]     [0    K_c ]     [0  B_c]     [0    B_cd]
//! ```
//!
//! discretised exactly for the first-order hold of [`crate::engine::exact`] (the same
//! Van Loan exponential, larger). The nonlinear model on a carrier is stepped by RK4
//! (`MovingLanes`) and by Dormand–Prince (`MovingRun`). The path without a carrier does
//! not come here.

use nalgebra::DMatrix;

use crate::engine::control::Stepped;
use crate::engine::dopri5::Dopri5;
use crate::engine::exact::{first_order, van_loan};
use crate::engine::expectation::View;
use crate::engine::integrate::{Integrator, LoopState, Sample};
use crate::engine::outputs::Outputs;
use crate::engine::rk4::{Rhs, Stage, landing_lanes, step, with_landings};
use crate::engine::step::landing_substeps;
use crate::engine::track::{Cubic, LaneHeights, Layout, Soil, StepReader, Track, soil_inputs};
use crate::lanes::{MAX_LANES, Real};
use crate::mechanism::{CarrierParams, Evaluation, Implement, LinearModel, SoilInput};
use crate::{Error, Result};

/// Largest state: 2 × (2 implement + 2 vehicle coordinates).
pub const STATE: usize = 8;
/// Inputs: O, O₁, W, front tyre, rear tyre.
pub const INPUTS: usize = 5;
const COORDS: usize = STATE / 2;

/// The combined second-order system and its first-order form.
#[derive(Debug, Clone)]
pub(crate) struct System {
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    pub(crate) k: DMatrix<f64>,
    pub(crate) b: DMatrix<f64>,
    bd: DMatrix<f64>,
    pub(crate) a: DMatrix<f64>,
    pub(crate) e: DMatrix<f64>,
    pub(crate) f: DMatrix<f64>,
    /// Δh = u_W − depth · s, and each roller's height deviation roller[r] · s.
    depth: [f64; COORDS],
    roller: [[f64; COORDS]; 2],
    dof: usize,
}

impl System {
    /// The system of `lin`, which must have a carrier.
    #[allow(clippy::needless_range_loop)] // block matrices by index
    pub(crate) fn new(lin: &LinearModel) -> Result<System> {
        let carrier = lin.carrier.as_ref().ok_or_else(|| {
            Error::invalid("carrier", "None", "the carrier system needs an implement with a carrier")
        })?;
        let n = lin.dof;
        let size = n + 2;
        let lever = carrier.params.lever();
        let l = [[1.0, -lever], [0.0, 1.0]];
        let times_l = |a: &[[f64; 2]; 2], i: usize, k: usize| a[i][0] * l[0][k] + a[i][1] * l[1][k];
        let [mc, cc, kc, bc, bcd] = carrier.params.matrices();
        let mut m = DMatrix::zeros(size, size);
        let mut c = DMatrix::zeros(size, size);
        let mut k = DMatrix::zeros(size, size);
        let mut b = DMatrix::zeros(size, INPUTS);
        let mut bd = DMatrix::zeros(size, INPUTS);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = lin.m[(i, j)];
                c[(i, j)] = lin.c[(i, j)];
                k[(i, j)] = lin.k[(i, j)];
            }
            for y in 0..2 {
                m[(i, n + y)] = -times_l(&carrier.base_bdd, i, y);
                c[(i, n + y)] = -times_l(&carrier.base_bd, i, y);
                k[(i, n + y)] = -times_l(&carrier.base_b, i, y);
            }
            for j in 0..3 {
                b[(i, j)] = lin.b[(i, j)];
                bd[(i, j)] = lin.bd[(i, j)];
            }
        }
        for r in 0..2 {
            for y in 0..2 {
                m[(n + r, n + y)] = mc[r][y];
                c[(n + r, n + y)] = cc[r][y];
                k[(n + r, n + y)] = kc[r][y];
            }
            for t in 0..2 {
                b[(n + r, 3 + t)] = bc[r][t];
                bd[(n + r, 3 + t)] = bcd[r][t];
            }
        }
        let (a, e, f) = first_order(&m, &c, &k, &b, &bd)?;
        let mut depth = [0.0; COORDS];
        let mut roller = [[0.0; COORDS]; 2];
        for i in 0..n {
            depth[i] = lin.depth_q[i];
            roller[0][i] = lin.roller_q[0][i];
            roller[1][i] = lin.roller_q[1][i];
        }
        let feed = |g: &[f64; 2], y: usize| g[0] * l[0][y] + g[1] * l[1][y];
        for y in 0..2 {
            depth[n + y] = feed(&carrier.depth_w, y);
            roller[0][n + y] = feed(&carrier.roller_w[0], y);
            roller[1][n + y] = feed(&carrier.roller_w[1], y);
        }
        Ok(System { m, c, k, b, bd, a, e, f, depth, roller, dof: n })
    }

    /// Where the tyres read the profile that starts under the implement's rearmost point
    /// (front, rear, rear again: [`LaneHeights`] reads three points).
    pub(crate) fn tyre_layout(lin: &LinearModel) -> Layout {
        let x = lin.carrier.as_ref().map_or([0.0; 2], |c| c.params.tyre_offsets());
        let rear = lin.track_offsets.iter().copied().fold(f64::INFINITY, f64::min);
        Layout { offset: [x[0] - rear, x[1] - rear, x[1] - rear], span: x[0] - rear }
    }
}

/// The combined second-order system of an implement on its carrier, as the engine
/// assembles and steps it: M s̈ + C ṡ + K s = B u + B_d u̇ in s = (Δq, z_c, θ_c) with
/// u = (ξ_O, ξ_O₁, ξ_W, ξ_f, ξ_r), the depth deviation Δh = u_W − depth · s and each
/// roller axle's height deviation roller\[r\] · s (docs/model.md §2.11). The
/// identification's forward model on a carrier reads it (docs/model.md §2.10).
#[derive(Debug, Clone, PartialEq)]
pub struct Assembled {
    /// M, (dof + 2) square.
    pub m: DMatrix<f64>,
    /// C.
    pub c: DMatrix<f64>,
    /// K.
    pub k: DMatrix<f64>,
    /// B, (dof + 2) × 5.
    pub b: DMatrix<f64>,
    /// B_d, (dof + 2) × 5.
    pub bd: DMatrix<f64>,
    /// ∂Z_W/∂s: Δh = u_W − depth · s.
    pub depth: Vec<f64>,
    /// ∂Z_i/∂s of each roller axle, front then rear.
    pub roller: [Vec<f64>; 2],
}

/// The combined system of `lin` (which must have a carrier), the one the engine steps.
pub fn assembled(lin: &LinearModel) -> Result<Assembled> {
    let s = System::new(lin)?;
    let size = s.m.nrows();
    Ok(Assembled {
        m: s.m,
        c: s.c,
        k: s.k,
        b: s.b,
        bd: s.bd,
        depth: s.depth[..size].to_vec(),
        roller: [s.roller[0][..size].to_vec(), s.roller[1][..size].to_vec()],
    })
}

/// The system discretised for one step and its outputs.
#[derive(Debug, Clone)]
pub(crate) struct Run {
    phi: [[f64; STATE]; STATE],
    p0: [[f64; INPUTS]; STATE],
    p1: [[f64; INPUTS]; STATE],
    /// Static deflection per unit input: s = K⁻¹ B u.
    static_gain: [[f64; INPUTS]; COORDS],
    depth: [f64; COORDS],
    roller: [[f64; COORDS]; 2],
    stiffness: [f64; 2],
    damping: [f64; 2],
    load: [f64; 2],
    q_star: [f64; 2],
    dof: usize,
    coords: usize,
}

impl Run {
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn new(system: &System, lin: &LinearModel, dt: f64, q_star: [f64; 2]) -> Result<Run> {
        let size = system.a.nrows();
        let (phi, ga, gb) = van_loan(&system.a, dt);
        let p1 = (&ga * &system.f + &gb * &system.e) / dt;
        let p0 = &ga * &system.e - &p1;
        let kinv = system.k.clone().try_inverse().ok_or_else(|| Error::StaticallyUnstable {
            detail: "the linear model on its carrier has a singular stiffness matrix".into(),
        })?;
        let g = kinv * &system.b;
        let mut run = Run {
            phi: [[0.0; STATE]; STATE],
            p0: [[0.0; INPUTS]; STATE],
            p1: [[0.0; INPUTS]; STATE],
            static_gain: [[0.0; INPUTS]; COORDS],
            depth: system.depth,
            roller: system.roller,
            stiffness: lin.roller_stiffness,
            damping: lin.roller_damping,
            load: lin.equilibrium.roller_load,
            q_star,
            dof: system.dof,
            coords: size / 2,
        };
        for i in 0..size {
            for j in 0..size {
                run.phi[i][j] = phi[(i, j)];
            }
            for j in 0..INPUTS {
                run.p0[i][j] = p0[(i, j)];
                run.p1[i][j] = p1[(i, j)];
            }
        }
        for i in 0..size / 2 {
            for j in 0..INPUTS {
                run.static_gain[i][j] = g[(i, j)];
            }
        }
        let finite = run.phi.iter().flatten().chain(run.p0.iter().flatten()).chain(run.p1.iter().flatten());
        if finite.copied().any(|v: f64| !v.is_finite()) {
            return Err(Error::invalid(
                "dt",
                dt,
                "gives a non-finite matrix exponential; use a smaller step",
            ));
        }
        Ok(run)
    }
}

/// The soil variability's input to the linear model on its carrier (docs/model.md
/// §2.11, §3.8): g at O, O₁, W through the implement's generalized forces Q_g
/// ([`crate::mechanism::SoilGains`]) in the implement's rows of the combined system
/// (the vehicle does not feel the soil factor: one-way coupling), discretised like
/// the heights (first-order hold, no rate term) as [`crate::engine::exact::SoilRun`]
/// is without a carrier, and its direct part of each roller's force, F_i* g_i.
#[derive(Debug, Clone)]
pub(crate) struct SoilRun {
    /// Coefficients of g at the start and the end of the step.
    p0: [[f64; 3]; STATE],
    p1: [[f64; 3]; STATE],
    /// Static deflection per unit g: s = K⁻¹ B_g g (the vehicle's rows are zero).
    static_gain: [[f64; 3]; COORDS],
    /// F_i* (0 where the variability does not reach the rollers), N.
    load: [f64; 2],
}

impl SoilRun {
    /// For the combined system `system` and the implement's soil gains `gains`
    /// (already restricted to the points the variability reaches) at step `dt`.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn new(system: &System, gains: &crate::mechanism::SoilGains, dt: f64) -> Result<SoilRun> {
        let size = system.k.nrows();
        let n = system.dof;
        let bg = DMatrix::from_fn(size, 3, |i, p| if i < n { gains.input[p][i] } else { 0.0 });
        let zero = DMatrix::zeros(size, 3);
        let (a, e, f) = first_order(&system.m, &system.c, &system.k, &bg, &zero)?;
        let (_, ga, gb) = van_loan(&a, dt);
        let p1 = (&ga * &f + &gb * &e) / dt;
        let p0 = &ga * &e - &p1;
        let kinv = system.k.clone().try_inverse().ok_or_else(|| Error::StaticallyUnstable {
            detail: "the linear model on its carrier has a singular stiffness matrix".into(),
        })?;
        let g = kinv * &bg;
        let mut run = SoilRun {
            p0: [[0.0; 3]; STATE],
            p1: [[0.0; 3]; STATE],
            static_gain: [[0.0; 3]; COORDS],
            load: gains.roller_load,
        };
        for i in 0..2 * size {
            for j in 0..3 {
                run.p0[i][j] = p0[(i, j)];
                run.p1[i][j] = p1[(i, j)];
            }
        }
        for i in 0..size {
            for j in 0..3 {
                run.static_gain[i][j] = g[(i, j)];
            }
        }
        if run.p0.iter().flatten().chain(run.p1.iter().flatten()).any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "dt",
                dt,
                "gives a non-finite matrix exponential; use a smaller step",
            ));
        }
        Ok(run)
    }
}

impl<T: Real> LoopState<T> for [T; STATE] {
    #[inline(always)]
    fn probe(&self) -> T {
        let mut sum = self[0];
        for v in &self[1..] {
            sum += *v;
        }
        sum
    }
}

/// The linear model on its carrier over up to `T::WIDTH` runs, each lane starting from
/// the static deflection on its heights at t = 0.
pub(crate) struct Lanes<'a, T> {
    run: &'a Run,
    heights: &'a LaneHeights<T>,
    tyres: &'a LaneHeights<T>,
    /// The soil variability's input and its g at the step times, if the soil varies.
    soil: Option<(&'a SoilRun, &'a LaneHeights<T>)>,
    /// g at the current step.
    g0: [T; 3],
    x: [T; STATE],
    u0: [T; INPUTS],
    inv_dt: T,
}

impl<'a, T: Real> Lanes<'a, T> {
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(crate) fn new(run: &'a Run, heights: &'a LaneHeights<T>, tyres: &'a LaneHeights<T>, dt: f64) -> Self {
        let u0 = Self::inputs(heights, tyres, 0);
        let mut x = [T::zero(); STATE];
        for i in 0..run.coords {
            for j in 0..INPUTS {
                x[i] += T::splat(run.static_gain[i][j]) * u0[j];
            }
        }
        Lanes { run, heights, tyres, soil: None, g0: [T::zero(); 3], x, u0, inv_dt: T::splat(1.0 / dt) }
    }

    /// The same lanes with the soil variability's input `soil` (docs/model.md §3.8):
    /// its run and g at the step times; the start adds the static deflection on g(0).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub(crate) fn with_soil(mut self, soil: Option<(&'a SoilRun, &'a LaneHeights<T>)>) -> Self {
        if let Some((run, g)) = soil {
            self.g0 = g.at(0);
            for i in 0..self.run.coords {
                for j in 0..3 {
                    self.x[i] += T::splat(run.static_gain[i][j]) * self.g0[j];
                }
            }
        }
        self.soil = soil;
        self
    }

    #[inline(always)]
    fn inputs(heights: &LaneHeights<T>, tyres: &LaneHeights<T>, n: usize) -> [T; INPUTS] {
        let (h, t) = (heights.at(n), tyres.at(n));
        [h[0], h[1], h[2], t[0], t[1]]
    }

    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn sample(&self, x: &[T; STATE], u1: &[T; INPUTS]) -> Sample<T> {
        let (run, u0) = (self.run, &self.u0);
        let nc = run.coords;
        let mut dz_w = T::zero();
        let mut dz = [T::zero(); 2];
        let mut dzd = [T::zero(); 2];
        for i in 0..nc {
            dz_w += T::splat(run.depth[i]) * x[i];
            for r in 0..2 {
                dz[r] += T::splat(run.roller[r][i]) * x[i];
                dzd[r] += T::splat(run.roller[r][i]) * x[nc + i];
            }
        }
        let mut force = [0, 1].map(|r| {
            let rate = (u1[r] - u0[r]) * self.inv_dt;
            T::splat(run.load[r])
                + T::splat(run.stiffness[r]) * (u0[r] - dz[r])
                + T::splat(run.damping[r]) * (rate - dzd[r])
        });
        if let Some((soil, _)) = self.soil {
            // the static load scaled by the factor's linear part, F_i* g_i
            for r in 0..2 {
                force[r] += T::splat(soil.load[r]) * self.g0[r];
            }
        }
        // the implement's part of the state, in the layout of the linear model's runs
        let state =
            if run.dof == 2 { [x[0], x[1], x[nc], x[nc + 1]] } else { [x[0], x[nc], T::zero(), T::zero()] };
        Sample {
            depth_deviation: u0[2] - dz_w,
            roller_force: force,
            penetration: [T::zero(); 2],
            contact: force,
            state,
        }
    }

    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn step(&self, x: &[T; STATE], u1: &[T; INPUTS]) -> [T; STATE] {
        let run = self.run;
        let mut next = [T::zero(); STATE];
        for i in 0..2 * run.coords {
            let mut acc = T::zero();
            for j in 0..2 * run.coords {
                acc += T::splat(run.phi[i][j]) * x[j];
            }
            for j in 0..INPUTS {
                acc += T::splat(run.p0[i][j]) * self.u0[j] + T::splat(run.p1[i][j]) * u1[j];
            }
            next[i] = acc;
        }
        next
    }
}

impl<T: Real> Stepped<T> for Lanes<'_, T> {
    /// Step n from state `x` at t_n: the outputs at t_n and the state at t_{n+1}, the
    /// step of a linear run on the carrier and of a nonlinear run's control on it.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // the input coefficients by index
    fn sample_and_step(&mut self, x: &[T; STATE], n: usize) -> (Sample<T>, [T; STATE]) {
        let u1 = Self::inputs(self.heights, self.tyres, n + 1);
        let sample = self.sample(x, &u1);
        let mut next = self.step(x, &u1);
        if let Some((run, g)) = self.soil {
            // the soil factor's linear input g through the implement's rows
            let g1 = g.at(n + 1);
            for (i, v) in next.iter_mut().enumerate().take(2 * self.run.coords) {
                for j in 0..3 {
                    *v += T::splat(run.p0[i][j]) * self.g0[j] + T::splat(run.p1[i][j]) * g1[j];
                }
            }
            self.g0 = g1;
        }
        self.u0 = u1;
        (sample, next)
    }
}

/// A nonlinear run on the carrier with its linear model beside it (control variates):
/// only the nonlinear state decides divergence.
impl<T: Real> LoopState<T> for ([T; STATE], [T; STATE]) {
    #[inline(always)]
    fn probe(&self) -> T {
        self.0.probe()
    }
}

impl Run {
    /// The system as the expectations and the importance-sampling design points see it
    /// ([`View`]): its five inputs (O, O₁, W, front and rear tyre) at `offsets`
    /// (samples), at step `dt`.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn view(&self, dt: f64, offsets: [f64; INPUTS]) -> View {
        let (nc, m) = (self.coords, INPUTS);
        let n = 2 * nc;
        let mut v = View::empty(n, m, offsets.to_vec());
        for i in 0..n {
            for j in 0..n {
                v.phi[i * n + j] = self.phi[i][j];
            }
            for j in 0..m {
                v.p0[i * m + j] = self.p0[i][j];
                v.p1[i * m + j] = self.p1[i][j];
                v.start[i * m + j] = if i < nc { self.static_gain[i][j] } else { 0.0 };
            }
        }
        // Δh = u_W − depth · s; F_r − F_r* = k (u_r − roller_r · s) + c (u̇_r − roller_r · ṡ)
        for i in 0..nc {
            v.c[0][i] = -self.depth[i];
        }
        v.d0[0][2] = 1.0;
        for r in 0..2 {
            let (k, c) = (self.stiffness[r], self.damping[r]);
            for i in 0..nc {
                v.c[1 + r][i] = -k * self.roller[r][i];
                v.c[1 + r][nc + i] = -c * self.roller[r][i];
            }
            v.d0[1 + r][r] = k - c / dt;
            v.d1[1 + r][r] = c / dt;
        }
        v
    }

    /// The static roller loads F_i*, N.
    pub(crate) fn load(&self) -> [f64; 2] {
        self.load
    }
}

impl<T: Real> Integrator<T> for Lanes<'_, T> {
    type State = [T; STATE];

    #[inline(always)]
    fn initial(&self) -> [T; STATE] {
        self.x
    }

    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn advance(&mut self, x: &[T; STATE], n: usize, out: &mut Outputs<T>) -> Result<[T; STATE]> {
        let (sample, next) = self.sample_and_step(x, n);
        out.push(n, &sample, self);
        Ok(next)
    }

    #[inline(always)]
    fn last(&mut self, x: &[T; STATE], steps: usize) -> Sample<T> {
        let u1 = Self::inputs(self.heights, self.tyres, steps + 1);
        self.sample(x, &u1)
    }

    #[inline(always)]
    fn coordinates(&self, x: &[T; 4]) -> ([T; 2], [T; 2]) {
        let q_star = self.run.q_star.map(T::splat);
        if self.run.dof == 2 {
            ([q_star[0] + x[0], q_star[1] + x[1]], [x[2], x[3]])
        } else {
            ([q_star[0] + x[0], T::zero()], [x[1], T::zero()])
        }
    }
}

/// The front and rear tyres' heights and rates per stage, from the tyre track's cubic
/// (its first two points).
#[inline(always)]
fn tyre_inputs<T: Real>(h: [[T; 3]; 3], r: [[T; 3]; 3]) -> [([T; 2], [T; 2]); 3] {
    let two = |v: [T; 3]| [v[0], v[1]];
    [(two(h[0]), two(r[0])), (two(h[1]), two(r[1])), (two(h[2]), two(r[2]))]
}

/// All zeros: a right-hand side's initial `start` (overwritten by its first stage).
#[inline(always)]
fn blank<T: Real>() -> Evaluation<T> {
    let zero = T::zero();
    Evaluation {
        qdd: [zero; 2],
        roller_force: [zero; 2],
        penetration: [zero; 2],
        contact: [zero; 2],
        depth: zero,
    }
}

/// The nonlinear implement on its carrier as RK4's right-hand side over one step
/// (docs/model.md §2.11): x = (φ, γ, φ̇, γ̇, z_c, θ_c, ż_c, θ̇_c); the vehicle's
/// accelerations from its tyres' soil, the implement's from [`Implement::evaluate_moving`]
/// with the base motion they give; the evaluation at the step's start kept for the
/// output sample.
struct MovingRhs<'a, T> {
    imp: &'a Implement,
    carrier: &'a CarrierParams,
    soil: [SoilInput<T>; 3],
    /// The soil factors at O, O₁, W at the three stage times (all 1 over uniform soil).
    factor: [[T; 3]; 3],
    tyres: [([T; 2], [T; 2]); 3],
    start: Evaluation<T>,
    /// Each roller's deepest penetration over the step's stages.
    reach: [T; 2],
}

impl<T: Real> Rhs<T, STATE> for &mut MovingRhs<'_, T> {
    #[inline(always)]
    fn eval(&mut self, stage: Stage, x: &[T; STATE]) -> [T; STATE] {
        let i = match stage {
            Stage::Start => 0,
            Stage::Mid => 1,
            Stage::End => 2,
        };
        let (y, yd) = ([x[4], x[5]], [x[6], x[7]]);
        let ydd = self.carrier.accelerations(y, yd, self.tyres[i].0, self.tyres[i].1);
        let base = self.carrier.base_motion(y, yd, ydd);
        let ev =
            self.imp.evaluate_moving_scaled([x[0], x[1]], [x[2], x[3]], &self.soil[i], &base, self.factor[i]);
        if i == 0 {
            self.start = ev;
            self.reach = ev.penetration;
        } else {
            self.reach = [self.reach[0].max(ev.penetration[0]), self.reach[1].max(ev.penetration[1])];
        }
        [x[2], x[3], ev.qdd[0], ev.qdd[1], yd[0], yd[1], ydd[0], ydd[1]]
    }
}

/// The nonlinear implement on its carrier stepped by RK4 over up to `T::WIDTH` runs,
/// each stage reading the soil under the implement and under the tyres at its own time
/// (the cubic through the heights at t_{n−1} … t_{n+2}), as for
/// [`crate::engine::rk4::NonlinearLanes`].
pub(crate) struct MovingLanes<'a, T> {
    imp: &'a Implement,
    carrier: &'a CarrierParams,
    heights: &'a LaneHeights<T>,
    tyres: &'a LaneHeights<T>,
    /// The soil factors at the step times (docs/model.md §3.8), if the soil varies.
    factors: Option<&'a LaneHeights<T>>,
    /// The factors at the steps n − 1, n, n + 1 of the current step n (1 over uniform
    /// soil).
    f: Cubic<T>,
    x: [T; STATE],
    /// The heights under O, O₁, W and under the tyres at the steps n − 1, n, n + 1.
    u: Cubic<T>,
    t: Cubic<T>,
    dt: f64,
    /// 1/(6 dt), the cubic's rates' scale.
    inv_6dt: T,
    /// Sub-steps of a step in which a roller lands ([`landing_substeps`]).
    substeps: usize,
    depth_star: T,
}

impl<'a, T: Real> MovingLanes<'a, T> {
    /// Each lane's start: the vehicle at rest on undeflected tyres over its heights at
    /// t = 0 (axles at ξ_f, ξ_r), the implement at rest in its equilibrium on its heights
    /// less A's static rise z_A(0) (exact for the heave; the static share of the frame's
    /// pitch is left to the warm-up, which spans five time constants of the slowest
    /// mode of implement and vehicle).
    pub(crate) fn start(
        imp: &'a Implement,
        heights: &'a LaneHeights<T>,
        tyres: &'a LaneHeights<T>,
        readers: &[[StepReader<'_>; 3]],
        tyre_readers: &[[StepReader<'_>; 3]],
        dt: f64,
        depth_star: f64,
    ) -> Result<Self> {
        let carrier = imp.carrier().ok_or_else(|| {
            Error::invalid("carrier", "None", "the moving-hitch lanes need an implement with a carrier")
        })?;
        let mut start = [[0.0; MAX_LANES]; STATE];
        for l in 0..T::WIDTH {
            let (r, t) = (&readers[l.min(readers.len() - 1)], &tyre_readers[l.min(tyre_readers.len() - 1)]);
            let (y, rise) = static_vehicle(carrier, t[0].at(0), t[1].at(0));
            let eq = imp.equilibrium_on([r[0].at(0) - rise, r[1].at(0) - rise, r[2].at(0) - rise])?;
            start[0][l] = eq.q[0];
            start[1][l] = eq.q[1];
            start[4][l] = y[0];
            start[5][l] = y[1];
        }
        Ok(MovingLanes {
            imp,
            carrier,
            heights,
            tyres,
            factors: None,
            f: Cubic::ones(),
            x: start.map(T::pack),
            u: Cubic::opening(heights),
            t: Cubic::opening(tyres),
            dt,
            inv_6dt: T::splat(1.0 / (6.0 * dt)),
            substeps: landing_substeps(dt),
            depth_star: T::splat(depth_star),
        })
    }

    /// The same lanes with the soil factors `factors` at O, O₁, W read at each stage's
    /// time like the heights (docs/model.md §3.8); None: uniform soil.
    #[inline(always)]
    pub(crate) fn with_soil(mut self, factors: Option<&'a LaneHeights<T>>) -> Self {
        if let Some(f) = factors {
            self.f = Cubic::opening(f);
        }
        self.factors = factors;
        self
    }

    /// The right-hand side of a step (or sub-step) over the stage inputs under the
    /// implement `soil`, under the tyres `tyres`, and the soil factors `factor`.
    #[inline(always)]
    fn rhs(
        &self,
        soil: [SoilInput<T>; 3],
        tyres: [([T; 2], [T; 2]); 3],
        factor: [[T; 3]; 3],
    ) -> MovingRhs<'a, T> {
        MovingRhs {
            imp: self.imp,
            carrier: self.carrier,
            soil,
            factor,
            tyres,
            start: blank(),
            reach: [T::zero(); 2],
        }
    }

    /// One sub-step of step n from `y` (the landings', [`with_landings`]), its stages at
    /// the fractions `s` of the step reading the step's cubic inputs there (`u2`, `t2` the
    /// heights under the implement and the tyres at step n + 2; the soil factors from
    /// the window of step n, moved on only after the step).
    #[inline(always)]
    fn substep(&self, s: [f64; 3], y: &[T; STATE], (u2, t2): (&[T; 3], &[T; 3]), n: usize) -> [T; STATE] {
        let inv_dt = T::splat(1.0 / self.dt);
        let (h, r) = self.u.stages_at_fractions(u2, s, inv_dt);
        let (th, tr) = self.t.stages_at_fractions(t2, s, inv_dt);
        let factor = self.f.stages_at(self.factors, n, s);
        let mut rhs = self.rhs(soil_inputs(h, r), tyre_inputs(th, tr), factor);
        step(y, self.dt / self.substeps as f64, &mut rhs)
    }

    #[inline(always)]
    fn sample(&self, ev: &Evaluation<T>, x: &[T; STATE]) -> Sample<T> {
        Sample {
            depth_deviation: ev.depth - self.depth_star,
            roller_force: ev.roller_force,
            penetration: ev.penetration,
            contact: ev.contact,
            state: [x[0], x[1], x[2], x[3]],
        }
    }
}

impl<T: Real> Integrator<T> for MovingLanes<'_, T> {
    type State = [T; STATE];

    #[inline(always)]
    fn initial(&self) -> [T; STATE] {
        self.x
    }

    #[inline(always)]
    fn advance(&mut self, x: &[T; STATE], n: usize, out: &mut Outputs<T>) -> Result<[T; STATE]> {
        // each stage at its own time: the cubic through the heights at t_{n−1} … t_{n+2}
        let (u2, t2): ([T; 3], [T; 3]) = (self.heights.surface_at(n + 2), self.tyres.surface_at(n + 2));
        let (h, r) = self.u.stages(&u2, self.inv_6dt);
        let (th, tr) = self.t.stages(&t2, self.inv_6dt);
        let (factor, f2) = self.f.factor_stages(self.factors, n);
        let mut rhs = self.rhs(soil_inputs(h, r), tyre_inputs(th, tr), factor);
        let next = step(x, self.dt, &mut rhs);
        // a roller landing within the step: its lanes in sub-steps (docs/model.md §4.2)
        let landing = landing_lanes(rhs.start.penetration, rhs.reach);
        let next = with_landings(
            x,
            next,
            landing,
            self.substeps,
            #[inline(always)]
            |s, y| self.substep(s, y, (&u2, &t2), n),
        );
        let sample = self.sample(&rhs.start, x);
        out.push(n, &sample, self);
        self.u.advance(u2);
        self.t.advance(t2);
        self.f.advance_to(f2);
        Ok(next)
    }

    #[inline(always)]
    fn last(&mut self, x: &[T; STATE], steps: usize) -> Sample<T> {
        // the rates at the end of the last step's cubic (steps N − 2 … N + 1)
        let k = self.inv_6dt;
        let (at, tyre_at) = (self.u.now(), self.t.now());
        let soil = SoilInput { height: at, rate: self.u.end_rates(&self.heights.surface_at(steps - 2), k) };
        let tr = self.t.end_rates(&self.tyres.surface_at(steps - 2), k);
        let tyre_rate = [tr[0], tr[1]];
        let (y, yd) = ([x[4], x[5]], [x[6], x[7]]);
        let ydd = self.carrier.accelerations(y, yd, [tyre_at[0], tyre_at[1]], tyre_rate);
        let base = self.carrier.base_motion(y, yd, ydd);
        let ev = self.imp.evaluate_moving_scaled([x[0], x[1]], [x[2], x[3]], &soil, &base, self.f.now());
        self.sample(&ev, x)
    }

    #[inline(always)]
    fn coordinates(&self, x: &[T; 4]) -> ([T; 2], [T; 2]) {
        ([x[0], x[1]], [x[2], x[3]])
    }
}

/// The vehicle's static start on tyre heights (front, rear) and A's rise z_A then:
/// undeflected tyres, axles at the heights.
fn static_vehicle(carrier: &CarrierParams, front: f64, rear: f64) -> ([f64; 2], f64) {
    let pitch = (front - rear) / carrier.wheelbase;
    let heave = rear + (carrier.wheelbase - carrier.l_cg) * pitch;
    ([heave, pitch], heave - carrier.lever() * pitch)
}

/// The nonlinear implement on its carrier integrated by Dormand–Prince over one run
/// (docs/model.md §2.11), with the start of [`MovingLanes::start`].
pub(crate) struct MovingRun<'a, 't> {
    imp: &'a Implement,
    carrier: &'a CarrierParams,
    track: &'a Track<'t>,
    tyres: &'a Track<'t>,
    /// The soil factors at O, O₁, W (docs/model.md §3.8), read like the heights.
    factors: Option<&'a Track<'t>>,
    solver: Dopri5<STATE>,
    dt: f64,
    depth_star: f64,
    run: u64,
}

impl<'a, 't> MovingRun<'a, 't> {
    pub(crate) fn new(
        imp: &'a Implement,
        track: &'a Track<'t>,
        tyres: &'a Track<'t>,
        dt: f64,
        rtol: f64,
        depth_star: f64,
        run: u64,
    ) -> Result<Self> {
        let carrier = imp.carrier().ok_or_else(|| {
            Error::invalid("carrier", "None", "the moving-hitch run needs an implement with a carrier")
        })?;
        let t0 = tyres.heights_at_step(0);
        let (y, rise) = static_vehicle(carrier, t0[0], t0[1]);
        let h = track.heights_at_step(0);
        let eq = imp.equilibrium_on([h[0] - rise, h[1] - rise, h[2] - rise])?;
        let x0 = [eq.q[0], eq.q[1], 0.0, 0.0, y[0], y[1], 0.0, 0.0];
        let solver = Dopri5::new(0.0, x0, rtol, 1e-3 * rtol, dt, dt);
        Ok(MovingRun { imp, carrier, track, tyres, factors: None, solver, dt, depth_star, run })
    }

    /// The same run with the soil factors of `factors` (None: uniform soil).
    pub(crate) fn with_soil(mut self, factors: Option<&'a Track<'t>>) -> Self {
        self.factors = factors;
        self
    }

    /// The factors at t_n + frac·dt, the cubic of [`Track::at`] (1 over uniform soil).
    fn factor(factors: Option<&Track<'_>>, n: usize, frac: f64) -> [f64; 3] {
        factors.map_or([1.0; 3], |f| f.at(n, frac).height)
    }

    fn rhs(
        imp: &Implement,
        carrier: &CarrierParams,
        s: &Soil,
        t: &Soil,
        factor: [f64; 3],
        y: &[f64; STATE],
    ) -> ([f64; STATE], Evaluation<f64>) {
        let (yc, ycd) = ([y[4], y[5]], [y[6], y[7]]);
        let ydd = carrier.accelerations(yc, ycd, [t.height[0], t.height[1]], [t.rate[0], t.rate[1]]);
        let base = carrier.base_motion(yc, ycd, ydd);
        let ev = imp.evaluate_moving_scaled(
            [y[0], y[1]],
            [y[2], y[3]],
            &SoilInput { height: s.height, rate: s.rate },
            &base,
            factor,
        );
        ([y[2], y[3], ev.qdd[0], ev.qdd[1], ycd[0], ycd[1], ydd[0], ydd[1]], ev)
    }

    fn sample(&self, soil: Soil, tyres: Soil, factor: [f64; 3]) -> Sample<f64> {
        let x = self.solver.x;
        let (_, ev) = Self::rhs(self.imp, self.carrier, &soil, &tyres, factor, &x);
        Sample {
            depth_deviation: ev.depth - self.depth_star,
            roller_force: ev.roller_force,
            penetration: ev.penetration,
            contact: ev.contact,
            state: [x[0], x[1], x[2], x[3]],
        }
    }
}

impl Integrator<f64> for MovingRun<'_, '_> {
    type State = [f64; STATE];

    fn initial(&self) -> [f64; STATE] {
        self.solver.x
    }

    fn advance(&mut self, _x: &[f64; STATE], n: usize, out: &mut Outputs<f64>) -> Result<[f64; STATE]> {
        let f = Self::factor(self.factors, n, 0.0);
        out.push(n, &self.sample(self.track.at(n, 0.0), self.tyres.at(n, 0.0), f), self);
        let (imp, carrier, track, tyres, factors, dt, run) =
            (self.imp, self.carrier, self.track, self.tyres, self.factors, self.dt, self.run);
        self.solver.input_changed();
        let t0 = n as f64 * dt;
        self.solver
            .advance((n + 1) as f64 * dt, |t, y| {
                let frac = (t - t0) / dt;
                let f = Self::factor(factors, n, frac);
                Self::rhs(imp, carrier, &track.at(n, frac), &tyres.at(n, frac), f, y).0
            })
            .map_err(|e| match e {
                Error::Diverged { time, detail, .. } => Error::Diverged { run, time, detail },
                other => other,
            })?;
        Ok(self.solver.x)
    }

    fn last(&mut self, _x: &[f64; STATE], steps: usize) -> Sample<f64> {
        let f = Self::factor(self.factors, steps - 1, 1.0);
        self.sample(self.track.at(steps - 1, 1.0), self.tyres.at(steps - 1, 1.0), f)
    }

    fn coordinates(&self, x: &[f64; 4]) -> ([f64; 2], [f64; 2]) {
        ([x[0], x[1]], [x[2], x[3]])
    }
}
