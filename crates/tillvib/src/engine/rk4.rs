//! Classic fixed-step fourth-order Runge–Kutta (docs/model.md §2.3 integrated in time), and
//! `NonlinearLanes`, the nonlinear implement stepped by it over a lane group of runs.
//!
//! Generic over the scalar `T` so the same step advances one run (`f64`) or several
//! runs in SIMD lanes ([`crate::lanes::Pack`]): every operation is lane-wise, so a lane's
//! result depends only on its own inputs, never on its neighbours.

use crate::Result;
use crate::engine::integrate::{Integrator, Sample};
use crate::engine::outputs::Outputs;
use crate::engine::step::landing_substeps;
use crate::engine::track::{Cubic, LaneHeights, StepReader, soil_inputs};
use crate::lanes::{MAX_LANES, Real, each};
use crate::mechanism::{Evaluation, Implement, Posture, SoilInput};

/// Where in the step a right-hand side is evaluated: at t, t + dt/2 (twice) or t + dt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// At the start of the step, t.
    Start,
    /// At the midpoint, t + dt/2.
    Mid,
    /// At the end, t + dt.
    End,
}

/// The right-hand side x' = f(stage, x) of a system stepped by [`step`].
///
/// Any `FnMut(Stage, &[T; N]) -> [T; N]` closure is one. The engine's hot loops
/// implement it on a struct instead, with an `inline(always)` method: a closure's body
/// is a function of its own, compiled for the baseline instruction set and called
/// four times per step, whereas the method is inlined into the SIMD kernel of the
/// instruction set at hand ([`crate::dispatch`]).
pub trait Rhs<T, const N: usize> {
    /// x' at the given stage of the step and state.
    fn eval(&mut self, stage: Stage, x: &[T; N]) -> [T; N];
}

impl<T, const N: usize, F: FnMut(Stage, &[T; N]) -> [T; N]> Rhs<T, N> for F {
    #[inline(always)]
    fn eval(&mut self, stage: Stage, x: &[T; N]) -> [T; N] {
        self(stage, x)
    }
}

/// One RK4 step of x' = f(stage, x) of length `dt`.
///
/// `f` receives the stage (so a caller can read time-dependent inputs that it has
/// precomputed for the three distinct stage times) and the state.
#[inline(always)]
pub fn step<T, const N: usize, F>(x: &[T; N], dt: f64, mut f: F) -> [T; N]
where
    T: Real,
    F: Rhs<T, N>,
{
    let h = T::splat(dt);
    let half = T::splat(0.5 * dt);
    let sixth = T::splat(dt / 6.0);
    let two = T::splat(2.0);
    // the closures inlined by force: one left out of line loses the caller's
    // instruction set, and every lane operation in it becomes a call (lanes::each)
    let k1 = f.eval(Stage::Start, x);
    let x2: [T; N] = each(
        #[inline(always)]
        |i| x[i] + half * k1[i],
    );
    let k2 = f.eval(Stage::Mid, &x2);
    let x3: [T; N] = each(
        #[inline(always)]
        |i| x[i] + half * k2[i],
    );
    let k3 = f.eval(Stage::Mid, &x3);
    let x4: [T; N] = each(
        #[inline(always)]
        |i| x[i] + h * k3[i],
    );
    let k4 = f.eval(Stage::End, &x4);
    each(
        #[inline(always)]
        |i| x[i] + sixth * (k1[i] + two * (k2[i] + k3[i]) + k4[i]),
    )
}

/// 1 in each lane where a roller lands within the step, else 0: clear of the soil at the
/// step's start (penetration `start` ≤ 0) and in it at a later stage (`reach`, its
/// deepest penetration over the stages, > 0). Its force jumps there from 0 to c·δ̇
/// (docs/model.md §2.2), which an RK4 step crosses at O(dt).
#[inline(always)]
pub(crate) fn landing_lanes<T: Real>(start: [T; 2], reach: [T; 2]) -> T {
    let (zero, one) = (T::zero(), T::one());
    let clear = [start[0].select_gt(zero, zero, one), start[1].select_gt(zero, zero, one)];
    reach[0].select_gt(zero, clear[0], zero).max(reach[1].select_gt(zero, clear[1], zero))
}

/// `next`, the step from `x`, taken again where `landing` is 1 as `m` sub-steps
/// (docs/model.md §4.2, [`landing_substeps`]): `substep(s, y)` is one RK4 sub-step from
/// y whose three stage times are the fractions `s` of the step. The other lanes keep
/// `next`, so each lane's result is its own; nothing is recomputed where no lane lands.
#[inline(always)]
pub(crate) fn with_landings<T: Real, const N: usize>(
    x: &[T; N],
    next: [T; N],
    landing: T,
    m: usize,
    mut substep: impl FnMut([f64; 3], &[T; N]) -> [T; N],
) -> [T; N] {
    if landing.all_at_most(0.0) {
        return next;
    }
    landing_is_rare();
    let mf = m as f64;
    let mut y = *x;
    for j in 0..m {
        let j = j as f64;
        y = substep([j / mf, (j + 0.5) / mf, (j + 1.0) / mf], &y);
    }
    let half = T::splat(0.5);
    each(
        #[inline(always)]
        |k| landing.select_gt(half, y[k], next[k]),
    )
}

/// Marks the path that calls it as rare (a roller lands in few of the steps), so that
/// LLVM lays the sub-steps out of the main path's way. An empty `#[cold]` function:
/// `std::hint::cold_path` is newer than the crate's minimum Rust.
#[cold]
fn landing_is_rare() {}

/// The largest step for which RK4 is stable on a linear system whose fastest
/// eigenvalue has modulus `lambda_max`, with a safety margin.
///
/// RK4's stability region reaches |λ dt| ≈ 2.78 on the negative real axis and
/// 2√2 ≈ 2.83 on the imaginary axis; 2.0 leaves room for the stiffening of a nonlinear
/// contact beyond its linearisation and keeps the phase error of the fastest mode
/// below a few per cent per period.
pub fn stable_step(lambda_max: f64) -> f64 {
    2.0 / lambda_max
}

/// The nonlinear model as RK4's right-hand side over one step: the soil at the
/// step's start, midpoint and end, and the evaluation at the start (the step's output
/// sample) kept. The start stage computes the posture's sines and cosines; the inner
/// stages, whose angles differ from it by about q̇·dt, take theirs from it by series
/// ([`Implement::evaluate_near`]).
struct Nonlinear<'a, T> {
    imp: &'a Implement,
    soil: [SoilInput<T>; 3],
    /// The soil factors at O, O₁, W at the three stage times (all 1 without soil
    /// variability: x·1 = x, the bits of the unscaled forces).
    factor: [[T; 3]; 3],
    start: Evaluation<T>,
    base: Posture<T>,
    /// Each roller's deepest penetration over the step's stages.
    reach: [T; 2],
}

impl<T: Real> Rhs<T, 4> for &mut Nonlinear<'_, T> {
    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &[T; 4]) -> [T; 4] {
        let (soil, factor) = match stage {
            Stage::Start => (&self.soil[0], self.factor[0]),
            Stage::Mid => (&self.soil[1], self.factor[1]),
            Stage::End => (&self.soil[2], self.factor[2]),
        };
        let ev = if stage == Stage::Start {
            self.base = self.imp.posture([y[0], y[1]]);
            // evaluated once per step, at the state the step starts from
            self.start = self.imp.evaluate_at(&self.base, [y[2], y[3]], soil, factor);
            self.reach = self.start.penetration;
            self.start
        } else {
            let ev = self.imp.evaluate_near(&self.base, [y[0], y[1]], [y[2], y[3]], soil, factor);
            self.reach = [self.reach[0].max(ev.penetration[0]), self.reach[1].max(ev.penetration[1])];
            ev
        };
        [y[2], y[3], ev.qdd[0], ev.qdd[1]]
    }
}

/// The nonlinear model (docs/model.md §2.3) stepped by RK4 over up to `T::WIDTH` runs at
/// once, each lane starting at rest in the equilibrium on its heights at t = 0, each
/// stage reading the soil at its own time: the cubic through the heights at
/// t_{n−1} … t_{n+2} (docs/model.md §4.2; [`crate::engine::track::cubic_mid`]).
///
/// It borrows the lane heights rather than owning them (a struct with a destructor has
/// its address taken by the drop call), and builds the right-hand side afresh each step
/// rather than keeping it: values kept in the struct from one step to the next were
/// kept in memory by LLVM, not in registers.
pub(crate) struct NonlinearLanes<'a, T> {
    imp: &'a Implement,
    heights: &'a LaneHeights<T>,
    /// The soil factors at the step times (docs/model.md §3.8), if the soil varies.
    factors: Option<&'a LaneHeights<T>>,
    /// The factors at the steps n − 1, n, n + 1 of the current step n (1 without soil
    /// variability).
    f: Cubic<T>,
    /// The start posture, the right-hand side's initial `base` (overwritten by each
    /// step's first stage before it is read).
    base: Posture<T>,
    /// All zeros: the right-hand side's initial `start` (likewise overwritten).
    blank: Evaluation<T>,
    /// Sub-steps of a step in which a roller lands ([`landing_substeps`]).
    substeps: usize,
    /// The state at t = 0.
    x: [T; 4],
    /// The heights at the steps n − 1, n, n + 1 of the current step n.
    u: Cubic<T>,
    dt: f64,
    /// 1/(6 dt), the cubic's rates' scale.
    inv_6dt: T,
    depth_star: T,
}

impl<'a, T: Real> NonlinearLanes<'a, T> {
    /// Each lane's start: rest in the equilibrium on the heights of its readers at
    /// t = 0 (lanes beyond the readers repeat the last).
    pub(crate) fn start(imp: &Implement, readers: &[[StepReader<'_>; 3]]) -> Result<[T; 4]> {
        let mut start = [[0.0; MAX_LANES]; 4];
        for l in 0..T::WIDTH {
            let r = &readers[l.min(readers.len() - 1)];
            let eq = imp.equilibrium_on([r[0].at(0), r[1].at(0), r[2].at(0)])?;
            start[0][l] = eq.q[0];
            start[1][l] = eq.q[1];
        }
        Ok(start.map(T::pack))
    }

    /// The lanes from state `x` (e.g. [`NonlinearLanes::start`]) over heights
    /// `heights` at step `dt`; Δh is measured from the working depth `depth_star`.
    #[inline(always)]
    pub(crate) fn new(
        imp: &'a Implement,
        x: [T; 4],
        heights: &'a LaneHeights<T>,
        dt: f64,
        depth_star: f64,
    ) -> Self {
        let base = imp.posture([x[0], x[1]]);
        let zero = T::zero();
        let blank = Evaluation {
            qdd: [zero; 2],
            roller_force: [zero; 2],
            penetration: [zero; 2],
            contact: [zero; 2],
            depth: zero,
        };
        NonlinearLanes {
            imp,
            heights,
            factors: None,
            f: Cubic::ones(),
            base,
            blank,
            substeps: landing_substeps(dt),
            x,
            u: Cubic::opening(heights),
            dt,
            inv_6dt: T::splat(1.0 / (6.0 * dt)),
            depth_star: T::splat(depth_star),
        }
    }

    /// The right-hand side of a step (or sub-step) over the stage inputs `soil` and soil
    /// factors `factor`.
    #[inline(always)]
    fn rhs(&self, soil: [SoilInput<T>; 3], factor: [[T; 3]; 3]) -> Nonlinear<'a, T> {
        Nonlinear { imp: self.imp, soil, factor, start: self.blank, base: self.base, reach: [T::zero(); 2] }
    }

    /// One sub-step of step n from `y` (the landings', [`with_landings`]), its stages at
    /// the fractions `s` of the step reading the step's cubic input there (`u2` the
    /// heights at step n + 2; the soil factors from the window of step n, moved on only
    /// after the step).
    #[inline(always)]
    fn substep(&self, s: [f64; 3], y: &[T; 4], u2: &[T; 3], n: usize) -> [T; 4] {
        let (h, r) = self.u.stages_at_fractions(u2, s, T::splat(1.0 / self.dt));
        let factor = self.f.stages_at(self.factors, n, s);
        let mut rhs = self.rhs(soil_inputs(h, r), factor);
        step(y, self.dt / self.substeps as f64, &mut rhs)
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
}

impl<T: Real> Integrator<T> for NonlinearLanes<'_, T> {
    type State = [T; 4];

    #[inline(always)]
    fn initial(&self) -> [T; 4] {
        self.x
    }

    #[inline(always)]
    fn advance(&mut self, x: &[T; 4], n: usize, out: &mut Outputs<T>) -> Result<[T; 4]> {
        // each stage at its own time: the cubic through the heights at t_{n−1} … t_{n+2}
        let u2: [T; 3] = self.heights.surface_at(n + 2);
        let (h, r) = self.u.stages(&u2, self.inv_6dt);
        let (factor, f2) = self.f.factor_stages(self.factors, n);
        let mut rhs = self.rhs(soil_inputs(h, r), factor);
        let next = step(x, self.dt, &mut rhs);
        // the output at t_n is the evaluation of the step's first stage
        let ev = rhs.start;
        // a roller clear of the soil at t_n and in it at a later stage lands within the
        // step: those lanes take the step again in sub-steps (docs/model.md §4.2)
        let landing = landing_lanes(ev.penetration, rhs.reach);
        let next = with_landings(
            x,
            next,
            landing,
            self.substeps,
            #[inline(always)]
            |s, y| self.substep(s, y, &u2, n),
        );
        let sample = Sample {
            depth_deviation: ev.depth - self.depth_star,
            roller_force: ev.roller_force,
            penetration: ev.penetration,
            contact: ev.contact,
            state: *x,
        };
        out.push(n, &sample, self);
        self.u.advance(u2);
        self.f.advance_to(f2);
        Ok(next)
    }

    #[inline(always)]
    fn last(&mut self, x: &[T; 4], steps: usize) -> Sample<T> {
        // the last sample: the rate at the end of the last step's cubic (recomputed: the
        // same operations)
        let x = *x;
        let rate = self.u.end_rates(&self.heights.surface_at(steps - 2), self.inv_6dt);
        let soil = SoilInput { height: self.u.now(), rate };
        let ev = self.imp.evaluate_scaled([x[0], x[1]], [x[2], x[3]], &soil, self.f.now());
        Sample {
            depth_deviation: ev.depth - self.depth_star,
            roller_force: ev.roller_force,
            penetration: ev.penetration,
            contact: ev.contact,
            state: x,
        }
    }

    #[inline(always)]
    fn coordinates(&self, x: &[T; 4]) -> ([T; 2], [T; 2]) {
        ([x[0], x[1]], [x[2], x[3]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Pack;

    /// Damped oscillator x'' + 2ζω x' + ω² x = a sin(νt), as a first-order system, with
    /// its closed-form solution from rest at x = x0.
    struct Oscillator {
        omega: f64,
        zeta: f64,
        a: f64,
        nu: f64,
    }

    impl Oscillator {
        fn rhs(&self, t: f64, x: &[f64; 2]) -> [f64; 2] {
            [
                x[1],
                self.a * (self.nu * t).sin()
                    - 2.0 * self.zeta * self.omega * x[1]
                    - self.omega.powi(2) * x[0],
            ]
        }
        /// Exact x(t) from x(0) = x0, x'(0) = 0: particular + homogeneous parts.
        fn exact(&self, t: f64, x0: f64) -> f64 {
            let (w, z, nu) = (self.omega, self.zeta, self.nu);
            // particular: P sin + Q cos with (w² − ν²) P − 2ζwν Q = a, 2ζwν P + (w² − ν²) Q = 0
            let d = (w * w - nu * nu).powi(2) + (2.0 * z * w * nu).powi(2);
            let p = self.a * (w * w - nu * nu) / d;
            let q = -self.a * 2.0 * z * w * nu / d;
            let wd = w * (1.0 - z * z).sqrt();
            // homogeneous e^{-ζwt}(A cos + B sin) fitted to x(0), x'(0)
            let a0 = x0 - q;
            let b0 = (0.0 - p * nu + z * w * a0) / wd;
            p * (nu * t).sin()
                + q * (nu * t).cos()
                + (-z * w * t).exp() * (a0 * (wd * t).cos() + b0 * (wd * t).sin())
        }
    }

    fn integrate(osc: &Oscillator, dt: f64, t_end: f64) -> f64 {
        let n = (t_end / dt).round() as usize;
        let mut x = [0.3, 0.0];
        for k in 0..n {
            let t = k as f64 * dt;
            x = step(&x, dt, |s: Stage, y: &[f64; 2]| {
                let ts = match s {
                    Stage::Start => t,
                    Stage::Mid => t + 0.5 * dt,
                    Stage::End => t + dt,
                };
                osc.rhs(ts, y)
            });
        }
        x[0]
    }

    #[test]
    fn observed_order_is_four() {
        let osc = Oscillator { omega: 2.0 * std::f64::consts::PI * 3.0, zeta: 0.1, a: 5.0, nu: 7.0 };
        let t_end = 1.0;
        let exact = osc.exact(t_end, 0.3);
        let errs: Vec<f64> =
            [2e-3, 1e-3, 5e-4, 2.5e-4].iter().map(|&dt| (integrate(&osc, dt, t_end) - exact).abs()).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((order - 4.0).abs() < 0.2, "observed order {order}, errors {errs:?}");
        }
    }

    #[test]
    fn simd_lanes_match_scalar_steps() {
        // linear rhs: only +, * — lane results must be bit-identical to the scalar ones
        let omega2 = [100.0, 400.0, 900.0, 1600.0];
        let x0 = [0.1, -0.2, 0.3, 0.05];
        let mut xs: Vec<[f64; 2]> = x0.iter().map(|&v| [v, 0.0]).collect();
        let mut xw = [Pack(x0), Pack::splat(0.0)];
        let w2 = Pack(omega2);
        let c = Pack::splat(0.7);
        for _ in 0..1000 {
            for (lane, x) in xs.iter_mut().enumerate() {
                *x = step(x, 1e-3, |_: Stage, y: &[f64; 2]| [y[1], -omega2[lane] * y[0] - 0.7 * y[1]]);
            }
            xw = step(&xw, 1e-3, |_: Stage, y: &[Pack<4>; 2]| [y[1], -(w2 * y[0]) - c * y[1]]);
        }
        for (lane, x) in xs.iter().enumerate() {
            assert_eq!(x[0].to_bits(), xw[0].0[lane].to_bits());
            assert_eq!(x[1].to_bits(), xw[1].0[lane].to_bits());
        }
    }
}
