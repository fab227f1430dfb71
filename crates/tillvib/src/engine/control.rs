//! Control variates from the linear model (issue 14): a nonlinear run that also steps
//! the exact linear discretisation ([`crate::engine::exact`]) over the same heights,
//! at the same step times, from the same start (the static deflection on the heights
//! at t = 0), and hands its samples to the control statistics
//! ([`crate::engine::stats::ControlStats`]) after the same warm-up.
//!
//! The linear model is advanced by `LinearLanes::sample_and_step`, the very step a
//! linear run takes, so a run's control statistics are bit for bit the statistics of
//! the linear run of the same (seed, run) at the same dt. The time loop carries its state
//! beside the nonlinear one, as it carries every integrator's state (so that LLVM can
//! keep it in registers), not this struct.

use crate::Result;
use crate::engine::integrate::{Integrator, LoopState, Sample};
use crate::engine::outputs::Outputs;
use crate::engine::track::{Layout, Track};
use crate::lanes::Real;
use crate::profile::SoilVariability;

/// A linear model's lanes whose one step both a linear run and a nonlinear run's
/// control take: the fixed hitch's `LinearLanes` (with or without the soil factor's
/// input) and the carrier's `carrier::Lanes`.
pub(crate) trait Stepped<T: Real>: Integrator<T> {
    /// Step n from state `x` at t_n: the outputs at t_n and the state at t_{n+1}.
    fn sample_and_step(&mut self, x: &Self::State, n: usize) -> (Sample<T>, Self::State);
}

/// A nonlinear integrator `N` (RK4 in lanes, or Dormand–Prince on one run, with a fixed
/// or a moving hitch) with the linear model `L` stepped beside it; the time loop
/// carries both states.
pub(crate) struct Controlled<N, L> {
    nonlinear: N,
    linear: L,
}

impl<N, L> Controlled<N, L> {
    /// `nonlinear` with the linear model `linear` (built on the same heights and dt).
    #[inline(always)]
    pub(crate) fn new(nonlinear: N, linear: L) -> Self {
        Controlled { nonlinear, linear }
    }
}

impl<T: Real, N: Integrator<T>, L: Stepped<T>> Integrator<T> for Controlled<N, L>
where
    (N::State, L::State): LoopState<T>,
{
    /// The nonlinear state, then the linear model's.
    type State = (N::State, L::State);

    #[inline(always)]
    fn initial(&self) -> Self::State {
        (self.nonlinear.initial(), self.linear.initial())
    }

    #[inline(always)]
    fn advance(&mut self, x: &Self::State, n: usize, out: &mut Outputs<T>) -> Result<Self::State> {
        let next = self.nonlinear.advance(&x.0, n, out)?;
        let (s, lin_next) = self.linear.sample_and_step(&x.1, n);
        out.push_control(n, s.depth_deviation, s.roller_force);
        Ok((next, lin_next))
    }

    #[inline(always)]
    fn last(&mut self, x: &Self::State, steps: usize) -> Sample<T> {
        self.nonlinear.last(&x.0, steps)
    }

    #[inline(always)]
    fn coordinates(&self, state: &[T; 4]) -> ([T; 2], [T; 2]) {
        self.nonlinear.coordinates(state)
    }

    #[inline(always)]
    fn finish(&mut self, x: &Self::State, steps: usize, out: &mut Outputs<T>) {
        self.nonlinear.finish(&x.0, steps, out);
        let s = self.linear.last(&x.1, steps);
        out.push_control(steps, s.depth_deviation, s.roller_force);
    }
}

/// The soil variability's g (docs/model.md §3.8) of runs `runs` of campaign `seed`, at
/// `samples` points of spacing `dx`: the linear model's input over varying soil, which
/// a nonlinear run's control reads beside the factor f its own model reads (the very
/// samples a linear run of the same (seed, run) reads), and the neutral 0 for the
/// points the variability does not reach.
pub(crate) fn log_factors(
    soil: &SoilVariability,
    seed: u64,
    runs: &[u64],
    samples: usize,
    dx: f64,
) -> Result<(Vec<Vec<f64>>, Vec<f64>)> {
    let g = runs.iter().map(|&run| soil.sample(seed, run, dx, samples, false)).collect::<Result<Vec<_>>>()?;
    Ok((g, vec![0.0; samples]))
}

/// The tracks of [`log_factors`]' g, read at O, O₁, W as a linear run reads its own
/// (the neutral 0 at the rollers if the variability does not reach them).
pub(crate) fn log_factor_tracks<'a>(
    soil: &SoilVariability,
    g: &'a [Vec<f64>],
    neutral: &'a [f64],
    layout: &Layout,
    speed: f64,
    dt: f64,
    dx: f64,
) -> Vec<Track<'a>> {
    g.iter()
        .map(|f| {
            let at_rollers = if soil.rollers { f.as_slice() } else { neutral };
            Track::new([at_rollers, at_rollers, f.as_slice()], layout, speed, dt, dx)
        })
        .collect()
}
