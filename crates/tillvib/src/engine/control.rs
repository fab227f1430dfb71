//! Control variates from the linear model (issue 14): a nonlinear run that also steps
//! the exact linear discretisation ([`crate::engine::exact`]) over the same heights,
//! at the same step times, from the same start (the static deflection on the heights
//! at t = 0), and hands its samples to the control statistics
//! ([`crate::engine::stats::ControlStats`]) after the same warm-up.
//!
//! The linear model is advanced by [`LinearLanes::sample_and_step`], the very step a
//! linear run takes, so a run's control statistics are bit for bit the statistics of
//! the linear run of the same (seed, run) at the same dt. Its state is kept in this
//! struct rather than by the time loop: it costs a few loads and stores per step beside
//! the four right-hand sides of RK4.

use crate::Result;
use crate::engine::exact::LinearLanes;
use crate::engine::integrate::{Integrator, Sample};
use crate::engine::outputs::Outputs;
use crate::lanes::Real;

/// A nonlinear integrator `N` (RK4 in lanes, or Dormand–Prince on one run) with the
/// linear model stepped beside it.
pub(crate) struct Controlled<'a, T, N> {
    nonlinear: N,
    linear: LinearLanes<'a, T>,
    /// The linear model's state at the current step time.
    x: [T; 4],
}

impl<'a, T: Real, N: Integrator<T>> Controlled<'a, T, N> {
    /// `nonlinear` with the linear model `linear` (built on the same heights and dt).
    #[inline(always)]
    pub(crate) fn new(nonlinear: N, linear: LinearLanes<'a, T>) -> Self {
        let x = linear.initial();
        Controlled { nonlinear, linear, x }
    }
}

impl<T: Real, N: Integrator<T>> Integrator<T> for Controlled<'_, T, N> {
    #[inline(always)]
    fn initial(&self) -> [T; 4] {
        self.nonlinear.initial()
    }

    #[inline(always)]
    fn advance(&mut self, x: &[T; 4], n: usize, out: &mut Outputs<T>) -> Result<[T; 4]> {
        let next = self.nonlinear.advance(x, n, out)?;
        let (s, lin_next) = self.linear.sample_and_step(&self.x, n);
        out.push_control(n, s.depth_deviation, s.roller_force);
        self.x = lin_next;
        Ok(next)
    }

    #[inline(always)]
    fn last(&mut self, x: &[T; 4], steps: usize) -> Sample<T> {
        self.nonlinear.last(x, steps)
    }

    #[inline(always)]
    fn coordinates(&self, state: &[T; 4]) -> ([T; 2], [T; 2]) {
        self.nonlinear.coordinates(state)
    }

    #[inline(always)]
    fn finish(&mut self, steps: usize, out: &mut Outputs<T>) {
        self.nonlinear.finish(steps, out);
        let s = self.linear.last(&self.x, steps);
        out.push_control(steps, s.depth_deviation, s.roller_force);
    }
}
