//! The one time loop of a run (docs/model.md §2.5), shared by the three integrators: the
//! output sample at every step time t_n = n·dt, n = 0..=N, fed to the
//! crate-internal `Outputs`, and the divergence check after every
//! step (a state that is no longer finite ends the run with
//! [`Error::Diverged`] naming the lane's run and the time). The integrator supplies
//! only its step (the crate-internal `Integrator` trait): nonlinear RK4 in lane groups
//! (`rk4::NonlinearLanes`), the exact linear discretisation in lane
//! groups (`exact::LinearLanes`) and Dormand–Prince one run at a time
//! (`dopri5::NonlinearRun`). It also stops a run whose batch was
//! cancelled (looked at every 1024 steps).

use crate::engine::outputs::Outputs;
use crate::lanes::Real;
use crate::{Error, Result};

/// The outputs at one step time: depth deviation Δh and roller forces per lane, and the
/// state they belong to (read for a trace).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample<T> {
    /// Δh = h_W − h_W*, m.
    pub depth_deviation: T,
    /// Roller forces, front and rear, N.
    pub roller_force: [T; 2],
    /// Roller penetrations, front and rear, m (nonlinear runs; zero for the linear).
    pub penetration: [T; 2],
    /// Each roller's contact measure ([`crate::mechanism::Evaluation::contact`]; the
    /// signed force of the linear model), whose zeros the statistics locate.
    pub contact: [T; 2],
    /// The integrator's state at that time.
    pub state: [T; 4],
}

/// The state the time loop carries from step to step: held by the loop, so LLVM keeps
/// it in registers, and tested for finiteness after every step.
pub(crate) trait LoopState<T>: Copy {
    /// A sum of the components whose finiteness decides whether the run diverged: a
    /// NaN or ±∞ in any of them makes it so.
    fn probe(&self) -> T;
}

impl<T: Real> LoopState<T> for [T; 4] {
    #[inline(always)]
    fn probe(&self) -> T {
        self[0] + self[1] + self[2] + self[3]
    }
}

/// A nonlinear state with the linear model's beside it (a run with control statistics,
/// [`crate::engine::control::Controlled`]): only the nonlinear one decides divergence.
impl<T: Real> LoopState<T> for ([T; 4], [T; 4]) {
    #[inline(always)]
    fn probe(&self) -> T {
        self.0.probe()
    }
}

/// One integrator of a run or lane group, as the time loop drives it.
///
/// The state is held by the time loop, not by the integrator: a state kept in the
/// integrator's struct was kept in memory by LLVM, not in registers.
pub(crate) trait Integrator<T: Real> {
    /// What the time loop carries: `[T; 4]` (φ, γ and their rates, or the linear
    /// model's state), or two of them for a run with control statistics.
    type State: LoopState<T>;
    /// The state at t = 0.
    fn initial(&self) -> Self::State;
    /// Step n from state `x` at t_n: hands the outputs at t_n to `out`
    /// ([`Outputs::push`]) and returns the state at t_{n+1}. Which comes first is the
    /// integrator's choice (RK4 gets the sample from its first stage, the linear model
    /// pushes before its step).
    fn advance(&mut self, x: &Self::State, n: usize, out: &mut Outputs<T>) -> Result<Self::State>;
    /// The outputs at t_N from the state `x` there, after the last step.
    fn last(&mut self, x: &Self::State, steps: usize) -> Sample<T>;
    /// Generalized coordinates (φ, γ) and their rates from a sample's state, for a trace.
    fn coordinates(&self, state: &[T; 4]) -> ([T; 2], [T; 2]);
    /// Hands anything else the integrator samples at t_N, from the state `x` there, to
    /// `out` (the control's last sample, [`crate::engine::control::Controlled`]);
    /// nothing by default.
    #[inline(always)]
    fn finish(&mut self, _x: &Self::State, _steps: usize, _out: &mut Outputs<T>) {}
}

/// Steps `it` over `steps` steps of `dt`, feeding every output sample to `out`; the
/// lanes hold runs `runs` (lanes beyond them repeat the last).
#[inline(always)]
pub(crate) fn integrate<T: Real, I: Integrator<T>>(
    mut it: I,
    steps: usize,
    dt: f64,
    runs: &[u64],
    out: &mut Outputs<T>,
) -> Result<()> {
    let mut x = it.initial();
    for n in 0..steps {
        out.cancelled(n)?;
        let next = it.advance(&x, n, out)?;
        out.left_domain(runs)?;
        // one test of the sum instead of four: a NaN or ±∞ in any component makes it so
        let sum = next.probe();
        if !sum.all_finite() {
            let lane = (0..runs.len()).find(|&l| !sum.unpack()[l].is_finite()).unwrap_or(0);
            return Err(diverged(runs, lane, (n + 1) as f64 * dt));
        }
        x = next;
    }
    let s = it.last(&x, steps);
    out.push(steps, &s, &it);
    it.finish(&x, steps, out);
    out.left_domain(runs)
}

/// The error of lane `lane` (of runs `runs`) whose state stopped being finite at `time`.
pub(crate) fn diverged(runs: &[u64], lane: usize, time: f64) -> Error {
    Error::Diverged {
        run: runs.get(lane).or(runs.last()).copied().unwrap_or_default(),
        time,
        detail: "the state became NaN or infinite; reduce dt or check the implement's parameters".into(),
    }
}
