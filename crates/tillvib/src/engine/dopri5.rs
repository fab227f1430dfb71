//! Adaptive embedded Dormand–Prince 5(4) with error control: the accuracy reference
//! for the fixed-step integrators and the `method = "dopri5"` option for single runs.
//!
//! Local extrapolation (the fifth-order solution is kept), FSAL, and the standard
//! step-size controller h ← h · clamp(0.9 · err^(−1/5), 0.2, 5). Output times are hit
//! exactly: [`Dopri5::advance`] integrates to a given time, shortening the last step.
//!
//! `NonlinearRun` (crate-internal) is the nonlinear implement integrated by it over one run.

use crate::engine::integrate::{Integrator, Sample};
use crate::engine::outputs::Outputs;
use crate::engine::track::{Soil, Track};
use crate::mechanism::{Implement, SoilInput};
use crate::{Error, Result};

// Butcher tableau (Dormand & Prince 1980, as in Hairer, Nørsett & Wanner, Table 5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// error coefficients: fifth- minus fourth-order weights
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// State and settings of an adaptive Dormand–Prince integration of x' = f(t, x).
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// Largest step allowed (e.g. the profile spacing in time, so no input kink is
    /// stepped over unseen).
    pub h_max: f64,
    /// The current time and state.
    pub t: f64,
    /// The current state.
    pub x: [f64; N],
    h: f64,
    k1: Option<[f64; N]>,
    /// Accepted and rejected steps so far.
    pub accepted: usize,
    /// Rejected steps so far.
    pub rejected: usize,
}

impl<const N: usize> Dopri5<N> {
    /// Starts at (t0, x0) with an initial step guess `h0` (clipped to `h_max`).
    pub fn new(t0: f64, x0: [f64; N], rtol: f64, atol: f64, h0: f64, h_max: f64) -> Self {
        Dopri5 { rtol, atol, h_max, t: t0, x: x0, h: h0.min(h_max), k1: None, accepted: 0, rejected: 0 }
    }

    /// Forgets the cached first stage: call when the right-hand side changes
    /// discontinuously at the current time (a new linear piece of the input).
    pub fn input_changed(&mut self) {
        self.k1 = None;
    }

    /// Integrates from the current time to `t_end`. Fails if the step size collapses
    /// (below 1e-14 of the time scale) or the state stops being finite.
    pub fn advance<F>(&mut self, t_end: f64, mut f: F) -> Result<()>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let scale = t_end.abs().max(1.0);
        while self.t < t_end {
            let last = self.t + self.h >= t_end - 1e-14 * scale;
            let h = if last { t_end - self.t } else { self.h };
            let (x_new, k7, err) = self.trial(h, &mut f);
            if !err.is_finite() {
                if h < 1e-14 * scale {
                    return Err(Error::Diverged {
                        run: 0,
                        time: self.t,
                        detail: "the Dormand–Prince error estimate is not finite".into(),
                    });
                }
                self.h = 0.1 * h;
                self.rejected += 1;
                continue;
            }
            let factor = (0.9 * err.powf(-0.2)).clamp(0.2, 5.0);
            if err <= 1.0 {
                self.t = if last { t_end } else { self.t + h };
                self.x = x_new;
                self.k1 = Some(k7);
                self.accepted += 1;
                if !last || factor < 1.0 {
                    self.h = (h * factor).min(self.h_max);
                }
            } else {
                self.rejected += 1;
                self.h = h * factor.min(1.0);
                if self.h < 1e-14 * scale {
                    return Err(Error::NotConverged {
                        what: "Dormand–Prince integration".into(),
                        detail: format!(
                            "the step size fell below {:.1e} s at t = {} s; loosen the tolerance",
                            self.h, self.t
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// One trial step of length h: the fifth-order solution, the last stage (FSAL) and
    /// the scaled RMS error estimate.
    fn trial<F>(&mut self, h: f64, f: &mut F) -> ([f64; N], [f64; N], f64)
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let (t, x) = (self.t, self.x);
        let k1 = match self.k1 {
            Some(k) => k,
            None => {
                let k = f(t, &x);
                self.k1 = Some(k);
                k
            }
        };
        let at = |w: &dyn Fn(usize) -> f64| -> [f64; N] { std::array::from_fn(|i| x[i] + h * w(i)) };
        let k2 = f(t + C2 * h, &at(&|i| A21 * k1[i]));
        let k3 = f(t + C3 * h, &at(&|i| A31 * k1[i] + A32 * k2[i]));
        let k4 = f(t + C4 * h, &at(&|i| A41 * k1[i] + A42 * k2[i] + A43 * k3[i]));
        let k5 = f(t + C5 * h, &at(&|i| A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]));
        let k6 = f(t + h, &at(&|i| A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]));
        let x_new = at(&|i| B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        let k7 = f(t + h, &x_new);
        let mut sum = 0.0;
        for i in 0..N {
            let e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = self.atol + self.rtol * x[i].abs().max(x_new[i].abs());
            sum += (e / sc).powi(2);
        }
        (x_new, k7, (sum / N as f64).sqrt())
    }
}

/// The nonlinear model (docs/model.md §2.3) over one run by Dormand–Prince, from rest in
/// the equilibrium on the heights at t = 0, each stage reading the soil at its own time
/// ([`Track::at`]: the cubic through the heights at t_{n−1} … t_{n+2}), restarted at
/// every step time (where one step's cubic gives way to the next), so it only sees a
/// smooth input.
pub(crate) struct NonlinearRun<'a, 't> {
    imp: &'a Implement,
    track: &'a Track<'t>,
    /// The soil factors at O, O₁, W (docs/model.md §3.8), read like the heights.
    factors: Option<&'a Track<'t>>,
    solver: Dopri5<4>,
    dt: f64,
    depth_star: f64,
    run: u64,
}

impl<'a, 't> NonlinearRun<'a, 't> {
    /// Run `run` over `track` at output step `dt` (also the largest step) and relative
    /// tolerance `rtol`; Δh is measured from the working depth `depth_star`.
    pub(crate) fn new(
        imp: &'a Implement,
        track: &'a Track<'t>,
        dt: f64,
        rtol: f64,
        depth_star: f64,
        run: u64,
    ) -> Result<Self> {
        let eq = imp.equilibrium_on(track.heights_at_step(0))?;
        let solver = Dopri5::new(0.0, [eq.q[0], eq.q[1], 0.0, 0.0], rtol, 1e-3 * rtol, dt, dt);
        Ok(NonlinearRun { imp, track, factors: None, solver, dt, depth_star, run })
    }

    /// The same run with the soil factors of `factors` (None: uniform soil).
    pub(crate) fn with_soil(mut self, factors: Option<&'a Track<'t>>) -> Self {
        self.factors = factors;
        self
    }

    /// The factors at t_n + frac·dt, the cubic of [`Track::at`] (1 without variability).
    fn factor(factors: Option<&Track<'_>>, n: usize, frac: f64) -> [f64; 3] {
        factors.map_or([1.0; 3], |f| f.at(n, frac).height)
    }

    fn sample(&self, soil: Soil, factor: [f64; 3]) -> Sample<f64> {
        let x = self.solver.x;
        let ev = self.imp.evaluate_scaled(
            [x[0], x[1]],
            [x[2], x[3]],
            &SoilInput { height: soil.height, rate: soil.rate },
            factor,
        );
        Sample {
            depth_deviation: ev.depth - self.depth_star,
            roller_force: ev.roller_force,
            penetration: ev.penetration,
            contact: ev.contact,
            state: x,
        }
    }
}

impl Integrator<f64> for NonlinearRun<'_, '_> {
    type State = [f64; 4];

    fn initial(&self) -> [f64; 4] {
        self.solver.x
    }

    /// `x` is the solver's own state, which it keeps between steps.
    fn advance(&mut self, _x: &[f64; 4], n: usize, out: &mut Outputs<f64>) -> Result<[f64; 4]> {
        let f = Self::factor(self.factors, n, 0.0);
        out.push(n, &self.sample(self.track.at(n, 0.0), f), self);
        let (imp, track, factors, dt, run) = (self.imp, self.track, self.factors, self.dt, self.run);
        self.solver.input_changed();
        let t0 = n as f64 * dt;
        self.solver
            .advance((n + 1) as f64 * dt, |t, y| {
                let frac = (t - t0) / dt;
                let s = track.at(n, frac);
                let f = Self::factor(factors, n, frac);
                let ev = imp.evaluate_scaled(
                    [y[0], y[1]],
                    [y[2], y[3]],
                    &SoilInput { height: s.height, rate: s.rate },
                    f,
                );
                [y[2], y[3], ev.qdd[0], ev.qdd[1]]
            })
            .map_err(|e| match e {
                Error::Diverged { time, detail, .. } => Error::Diverged { run, time, detail },
                other => other,
            })?;
        Ok(self.solver.x)
    }

    fn last(&mut self, _x: &[f64; 4], steps: usize) -> Sample<f64> {
        // the last sample keeps the last step's rate, as the other integrators do
        self.sample(self.track.at(steps - 1, 1.0), Self::factor(self.factors, steps - 1, 1.0))
    }

    fn coordinates(&self, x: &[f64; 4]) -> ([f64; 2], [f64; 2]) {
        ([x[0], x[1]], [x[2], x[3]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damped_oscillator_to_tight_tolerance() {
        // x'' + 2ζω x' + ω² x = 0 from x = 1, x' = 0: x = e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t)
        let (w, z) = (20.0, 0.05);
        let wd = w * (1.0f64 - z * z).sqrt();
        let exact = |t: f64| (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        for &rtol in &[1e-6, 1e-9, 1e-12] {
            let mut d = Dopri5::new(0.0, [1.0, 0.0], rtol, rtol * 1e-2, 1e-3, 0.1);
            let mut worst: f64 = 0.0;
            for k in 1..=100 {
                let t = 0.02 * k as f64;
                d.advance(t, |_, x| [x[1], -2.0 * z * w * x[1] - w * w * x[0]]).unwrap();
                worst = worst.max((d.x[0] - exact(t)).abs());
            }
            // global error grows with the number of periods (≈ 6 here): 100× the local
            // tolerance is a generous but meaningful bound for a 5th-order method
            assert!(worst < 100.0 * rtol, "rtol {rtol}: error {worst}");
            assert!(worst > 0.0);
        }
    }

    #[test]
    fn tighter_tolerance_costs_steps_and_lands_on_output_times() {
        let mut loose = Dopri5::new(0.0, [1.0, 0.0], 1e-4, 1e-6, 1e-3, 1.0);
        let mut tight = Dopri5::new(0.0, [1.0, 0.0], 1e-10, 1e-12, 1e-3, 1.0);
        let f = |_: f64, x: &[f64; 2]| [x[1], -x[0]];
        loose.advance(3.0, f).unwrap();
        tight.advance(3.0, f).unwrap();
        assert_eq!(tight.t, 3.0);
        assert!(tight.accepted > 3 * loose.accepted);
        assert!((tight.x[0] - 3.0f64.cos()).abs() < 1e-9);
    }
}
