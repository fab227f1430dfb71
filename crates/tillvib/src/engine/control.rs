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
use crate::engine::exact::LinearLanes;
use crate::engine::integrate::{Integrator, Sample};
use crate::engine::outputs::Outputs;
use crate::lanes::Real;

/// A nonlinear integrator `N` (RK4 in lanes, or Dormand–Prince on one run) with the
/// linear model stepped beside it; the time loop carries both states.
pub(crate) struct Controlled<'a, T, N> {
    nonlinear: N,
    linear: LinearLanes<'a, T>,
}

impl<'a, T: Real, N: Integrator<T, State = [T; 4]>> Controlled<'a, T, N> {
    /// `nonlinear` with the linear model `linear` (built on the same heights and dt).
    #[inline(always)]
    pub(crate) fn new(nonlinear: N, linear: LinearLanes<'a, T>) -> Self {
        Controlled { nonlinear, linear }
    }
}

impl<T: Real, N: Integrator<T, State = [T; 4]>> Integrator<T> for Controlled<'_, T, N> {
    /// The nonlinear state, then the linear model's.
    type State = ([T; 4], [T; 4]);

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
