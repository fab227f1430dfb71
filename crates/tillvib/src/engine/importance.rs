//! Importance sampling of rare depth excursions (docs/model.md §4.10): each run's
//! surface is drawn from a defensive mixture of the field's own Gaussian process and
//! copies of it shifted to the linear model's design points, and the run carries its
//! likelihood ratio. The estimator follows Au & Beck's ISEE for first passage of linear
//! systems driven by Gaussian noise (Probabilistic Engineering Mechanics 16 (2001)
//! 193–207), with a plain (defensive) share after Hesterberg (Technometrics 37 (1995)
//! 185–194) that keeps every weight ≤ 1/share.
//!
//! # The proposal
//!
//! The heights y (a zero-mean Gaussian vector, covariance Σ) drive the linear Δh_k =
//! W_kᵀ y, variance σ². The point of the event {Δh_k > a} nearest the origin in the
//! metric of Σ — the design point — is y* = (a/σ²) Σ W_k, i.e. the heights shifted by
//! s_k(i) = (a/σ²) Cov(y_i, Δh_k) = (β/σ) ψ(i − k), β = a/σ, with ψ(l) = Cov(y_{k+l}, Δh_k)
//! the stationary cross-covariance of the surface and the depth response. A run draws
//! one component: with probability `defensive` the plain surface; else a level β_j
//! (equal shares), a time k uniform over the counted steps and a sign, and adds
//! ±(β_j/σ) ψ(i − k) to its heights. The same heights drive the nonlinear model.
//!
//! # The weight
//!
//! For component (j, k, ±) the density ratio to the plain surface is
//! exp(±(β_j/σ) W_kᵀ y − β_j²/2), and W_kᵀ y is the linear model's Δh_k over the run's
//! own (shifted) heights. So the run's weight is
//!
//! ```text
//! w = 1 / [ π₀ + Σ_j π_j (1/N_k) Σ_k cosh(β_j h_k/σ) e^{−β_j²/2} ],
//! ```
//!
//! h_k the linear response computed over the run's heights by the exact discretisation
//! (one scalar pass, about a tenth of an RK4 run), and E_q\[w f\] = E_p\[f\] for any run
//! figure f. The run's linear response equals the stationary W_kᵀ y up to the start's
//! transient c Φ^k, so the counted steps must begin where that has decayed: the warm-up
//! of an importance-sampled simulation defaults to [`WARMUP_TIME_CONSTANTS`] time
//! constants (e^-20 ≈ 2e-9), and a shorter one is refused.

use crate::engine::carrier;
use crate::engine::control::Stepped;
use crate::engine::exact::LinearLanes;
use crate::engine::exact::LinearRun;
use crate::engine::expectation::{Fft, Responses, View, responses};
use crate::engine::integrate::Integrator;
use crate::engine::track::{LaneHeights, StepReader};
use crate::profile::Field;
use crate::profile::rng::Stream;
use crate::{Error, Result};
use rand::RngExt;

/// Warm-up of an importance-sampled simulation, in time constants of the slowest mode.
pub const WARMUP_TIME_CONSTANTS: f64 = 20.0;

/// What the mixture is: design-point levels β_j (in σ of the linear Δh) and the plain
/// share.
#[derive(Debug, Clone, PartialEq)]
pub struct Importance {
    /// β_j > 0: the shifted components' levels, in standard deviations of Δh.
    pub levels: Vec<f64>,
    /// π₀ ∈ (0, 1): the share of runs over the plain surface.
    pub defensive: f64,
}

impl Importance {
    /// Checks the levels (finite, > 0, at most 16) and the share.
    pub fn validate(&self) -> Result<()> {
        if self.levels.is_empty() || self.levels.len() > 16 {
            return Err(Error::invalid(
                "importance_levels",
                format!("{:?}", self.levels),
                "give 1 to 16 design-point levels in standard deviations of Δh, e.g. [3.5, 4.5, 5.5]",
            ));
        }
        if let Some(b) = self.levels.iter().find(|b| !(b.is_finite() && **b > 0.0 && **b <= 40.0)) {
            return Err(Error::invalid(
                "importance_levels",
                *b,
                "each level must be a finite number of standard deviations in (0, 40]",
            ));
        }
        if !(self.defensive > 0.0 && self.defensive < 1.0) {
            return Err(Error::invalid(
                "importance_defensive",
                self.defensive,
                "the plain share must be in (0, 1), e.g. 0.1: it bounds every weight by 1/share",
            ));
        }
        Ok(())
    }
}

/// One run's component: plain, or level j at time k with a sign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    /// β of the component (0 for the plain surface).
    pub level: f64,
    /// The design time k, steps (0 for the plain surface).
    pub step: usize,
    /// ±1 (1 for the plain surface).
    pub sign: f64,
}

/// The linear model whose Δh_k over a run's own heights gives its weight: the fixed
/// hitch's, or the one on the implement's carrier (docs/model.md §2.11), which also
/// reads the tyres' heights. Over varying soil (§3.8) it is the surface's response
/// alone: the soil factor is drawn from its own law, unshifted, so the density ratio is
/// the surface's.
#[derive(Debug, Clone)]
// one per simulation, built once and never moved in a step loop: its size does not matter
#[allow(clippy::large_enum_variant)]
pub(crate) enum Linear {
    Fixed(LinearRun),
    Carrier(carrier::Run),
}

/// The mixture set up for one simulation.
#[derive(Debug, Clone)]
pub(crate) struct Proposal {
    importance: Importance,
    /// ψ(l) for l = −`origin` ..
    psi: Vec<f64>,
    origin: usize,
    /// σ of the stationary linear Δh, m.
    sigma: f64,
    /// The counted steps k_lo..=k_hi the design times are drawn from.
    k_lo: usize,
    k_hi: usize,
    lin: Linear,
    /// The step, s.
    dt: f64,
}

impl Proposal {
    /// The mixture `importance` for the linear model `lin` (fixed hitch or on its
    /// carrier), seen as `view` (its inputs read at their offsets from the heights of
    /// `field` at `dx`), for runs of `steps` steps of `dt` over `samples` heights,
    /// counted from `warmup_steps`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        importance: &Importance,
        lin: Linear,
        view: &View,
        field: &Field,
        dt: f64,
        dx: f64,
        steps: usize,
        warmup_steps: usize,
        samples: usize,
    ) -> Result<Proposal> {
        importance.validate()?;
        let Responses { t, len, .. } = responses(view, dt, steps)?;
        // L is where c Φ^L falls below 1e-18 of c; at 0.45 L it is below ~1e-8: the start's
        // transient the weights may neglect (the default warm-up, 20 time constants, is
        // about half of L)
        let forget = (0.45 * len as f64).ceil() as usize;
        if warmup_steps < forget && len < steps {
            return Err(Error::invalid(
                "warmup",
                warmup_steps as f64 * dt,
                format!(
                    "is shorter than the {:.3} s the linear model needs to forget its start to 1e-8, \
                     which importance sampling needs; leave warmup at its default or give at least that",
                    forget as f64 * dt
                ),
            ));
        }
        // τ(d): Δh_k = Σ_d τ(d) y_{k−d}, d = k' − i_p − b over the responses t_k' on the
        // inputs u_p(m) = (1 − f_p) y_{m+i_p} + f_p y_{m+i_p+1} (on a carrier, five of
        // them: the implement's three points and the two tyres)
        let first: Vec<i64> = view.offsets.iter().map(|o| o.floor() as i64).collect();
        let frac: Vec<f64> = view.offsets.iter().zip(&first).map(|(o, f)| o - *f as f64).collect();
        let d_min = -1 - first.iter().max().copied().unwrap_or(0) - 1;
        let d_max = len as i64 - first.iter().min().copied().unwrap_or(0).min(0);
        let mut tau = vec![0.0; (d_max - d_min + 1) as usize];
        for (i, row) in t[0].iter().enumerate() {
            let k = i as i64 - 1;
            for p in 0..view.m {
                for (b, w) in [1.0 - frac[p], frac[p]].iter().enumerate() {
                    let d = k - first[p] - b as i64;
                    tau[(d - d_min) as usize] += row[p] * w;
                }
            }
        }
        // ψ(l) = Σ_d τ(d) R(l + d), needed for l = i − k, i < samples, k ≤ steps
        let (l_min, l_max) = (-(steps as i64) - 1, samples as i64);
        let m = (l_max.abs().max(l_min.abs()) + d_max.abs().max(d_min.abs()) + 2) as usize;
        let r = field.sampled_autocovariance(dx, m)?;
        let r_full: Vec<f64> = (-(m as i64)..=m as i64).map(|l| r[l.unsigned_abs() as usize]).collect();
        let tau_rev: Vec<f64> = tau.iter().rev().copied().collect();
        let conv = Fft::convolve(&tau_rev, &r_full);
        // ψ(l) = conv[l + d_max + m]
        let psi: Vec<f64> = (l_min..=l_max).map(|l| conv[(l + d_max + m as i64) as usize]).collect();
        // σ² = Σ_d τ(d) ψ(−d)
        let var: f64 =
            (d_min..=d_max).map(|d| tau[(d - d_min) as usize] * conv[(-d + d_max + m as i64) as usize]).sum();
        if !(var.is_finite() && var > 0.0) {
            return Err(Error::invalid("field", var, "gives no depth variance to sample the tail of"));
        }
        Ok(Proposal {
            importance: importance.clone(),
            psi,
            origin: (-l_min) as usize,
            sigma: var.sqrt(),
            k_lo: warmup_steps,
            k_hi: steps,
            lin,
            dt,
        })
    }

    /// σ of the stationary linear Δh, m.
    pub(crate) fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Run `run`'s component, from its own random stream.
    pub(crate) fn component(&self, seed: u64, run: u64) -> Component {
        let mut rng = Stream::ImportanceDraw.rng(seed, run);
        let u: f64 = rng.random();
        if u < self.importance.defensive {
            return Component { level: 0.0, step: 0, sign: 1.0 };
        }
        let levels = &self.importance.levels;
        let j = (((u - self.importance.defensive) / (1.0 - self.importance.defensive)) * levels.len() as f64)
            as usize;
        let step = rng.random_range(self.k_lo..=self.k_hi);
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        Component { level: levels[j.min(levels.len() - 1)], step, sign }
    }

    /// Adds run `run`'s design-point shift to its heights.
    pub(crate) fn shift(&self, seed: u64, run: u64, heights: &mut [f64]) {
        let c = self.component(seed, run);
        if c.level == 0.0 {
            return;
        }
        let scale = c.sign * c.level / self.sigma;
        for (i, h) in heights.iter_mut().enumerate() {
            // ψ(i − k) at index i − k + origin, within psi by construction
            if let Some(p) = (i + self.origin).checked_sub(c.step).and_then(|ix| self.psi.get(ix)) {
                *h += scale * p;
            }
        }
    }

    /// The run's log likelihood ratio log w over its (shifted) heights, read by
    /// `readers` (O, O₁, W) and, on a carrier, `tyres` (front, rear, rear) as the engine
    /// reads them; h_k is the linear run's own Δh over them (`sample_and_step`, the step
    /// of every linear run).
    pub(crate) fn log_weight(
        &self,
        readers: &[StepReader<'_>; 3],
        tyres: Option<&[StepReader<'_>; 3]>,
    ) -> Result<f64> {
        let heights = LaneHeights::<f64>::new(std::slice::from_ref(readers), self.k_hi + 1);
        let mut depth = Vec::with_capacity(self.k_hi + 1);
        match &self.lin {
            Linear::Carrier(run) => {
                let tyres = tyres.ok_or_else(|| {
                    Error::invalid(
                        "importance",
                        "a carrier",
                        "weighed without its tyres' heights (an engine bug)",
                    )
                })?;
                let tyres = LaneHeights::<f64>::new(std::slice::from_ref(tyres), self.k_hi + 1);
                let mut it = carrier::Lanes::new(run, &heights, &tyres, self.dt);
                let mut x = it.initial();
                for k in 0..=self.k_hi {
                    let (sample, next) = it.sample_and_step(&x, k);
                    depth.push(sample.depth_deviation);
                    x = next;
                }
            }
            Linear::Fixed(lin) => {
                let mut it = LinearLanes::new(lin, &heights, self.dt);
                let mut x = it.initial();
                for k in 0..=self.k_hi {
                    let (sample, next) = it.sample_and_step(&x, k);
                    depth.push(sample.depth_deviation);
                    x = next;
                }
            }
        }
        let levels = &self.importance.levels;
        // running log-sum-exp of log cosh(β_j h_k/σ) per level
        let mut lse = vec![f64::NEG_INFINITY; levels.len()];
        for (k, dh) in depth.iter().enumerate() {
            if k >= self.k_lo {
                let z = dh / self.sigma;
                for (acc, b) in lse.iter_mut().zip(levels) {
                    let a = (b * z).abs();
                    let lc = a + (-2.0 * a).exp().ln_1p() - std::f64::consts::LN_2;
                    *acc = if *acc >= lc {
                        *acc + (lc - *acc).exp().ln_1p()
                    } else {
                        lc + (*acc - lc).exp().ln_1p()
                    };
                }
            }
        }
        let counted = (self.k_hi + 1 - self.k_lo) as f64;
        let share = (1.0 - self.importance.defensive) / levels.len() as f64;
        // log of π₀ + Σ_j π_j e^{−β_j²/2} (1/N) Σ_k cosh(β_j h_k/σ)
        let terms: Vec<f64> = std::iter::once(self.importance.defensive.ln())
            .chain(levels.iter().zip(&lse).map(|(b, s)| share.ln() - 0.5 * b * b + s - counted.ln()))
            .collect();
        let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Ok(-(top + terms.iter().map(|v| (v - top).exp()).sum::<f64>().ln()))
    }
}
