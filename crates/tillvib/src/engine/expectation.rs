//! The exact expectations of a run's linear statistics under tillvib's own profile
//! process (docs/model.md §4.9): what a linear run of a [`crate::engine::Simulation`] — the exact
//! discretisation at the run's step, started at rest on the soil under the points at
//! t = 0, counted from the warm-up on — gives on average over the random surface. They
//! are the known means of the control variates of a nonlinear campaign.
//!
//! # Method
//!
//! The inputs u_m = (ξ_O, ξ_O₁, ξ_W) at step m are read from the height sequence y_i
//! (one sample per step, [`crate::engine::track`]): u_p(m) = (1 − f_p) y_{m+i_p} +
//! f_p y_{m+i_p+1}, i_p + f_p the point's offset in samples. y is a zero-mean Gaussian
//! sequence with the exact (phase-averaged) autocovariance R of
//! [`crate::profile::SampledPsd::autocovariance`], so the inputs have the exact cross-covariance
//! C(j) = E\[u_{m+j} u_mᵀ\], C_pq(j) = Σ_ab w_p(a) w_q(b) R(j + i_p + a − i_q − b).
//!
//! Each output o of a run — Δh, the front and the rear roller force — is linear in the
//! run's inputs: with x_{m+1} = Φ x_m + P₀ u_m + P₁ u_{m+1} and x_0 = G u_0 (rest on
//! the soil at t = 0), o_n = c x_n + D₀ u_n + D₁ u_{n+1}, so
//!
//! ```text
//! o_n = Σ_{k=−1}^{n} t_k u_{n−k} + δ_n u_0,
//! t_{−1} = D₁, t_0 = D₀ + c P₁, t_k = c Φ^{k−1} P₀ + c Φ^k P₁ (k ≥ 1), δ_n = c Φⁿ (G − P₁)
//! ```
//!
//! (the stationary impulse response t and the start's correction δ). Then, exactly,
//!
//! ```text
//! E[o_n²] = A(n) + 2 δ_n (C(0) t_nᵀ + g(n)) + δ_n C(0) δ_nᵀ,
//! A(n) = A(n−1) + 2 t_n g(n) + t_n C(0) t_nᵀ, g(n) = Σ_{j=1}^{n+1} C(−j) t_{n−j}ᵀ,
//! ```
//!
//! with g from FFT convolutions. t and δ decay as Φⁿ: past L steps, where c Φ^L has
//! fallen below 1e-18 of c, every E\[o_n²\] is the stationary A(L). The outputs are zero-mean
//! Gaussian (linear in the Gaussian heights), so the expected time fractions are the
//! averages over the counted steps of erfc(tol/√(2 E\[Δh_n²\])) and ½ erfc(F₀/√(2 E\[ΔF_n²\])).
//!
//! # Accuracy
//!
//! Exact but for rounding (~1e-13 relative) and one approximation: R is the average over
//! the interpolation phase of a surface that is cyclostationary with the coarse
//! synthesis spacing d_c ([`crate::profile::synth`]); the engine reads it at positions
//! n·dx whose phases n·dx/d_c mod 1 cover \[0, 1) with star discrepancy D*. By Koksma's
//! inequality the time average of the per-step variances then differs from the phase
//! average by at most V·D*, V the total variation over a period of E\[o_n²\]'s phase
//! dependence, bounded here by 10·ε·E (ε the surface's phase ripple of variance,
//! [`SampledPsd::phase_variance`], ≤ 7e-5; the factor 10 a margin for a
//! few oscillations and the outputs' filtering): that is `mean_square_bound`. The
//! fractions, being functions of the per-step variance, add its second-order (Jensen)
//! term (10 ε)²: `fraction_bound`. For the default class C set-up at 12 km/h these are
//! ~3e-6 of the mean square and ~1e-6 absolute (docs/model.md §4.9).

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;

use crate::engine::exact::{LinearRun, SoilRun};
use crate::engine::track::Layout;
use crate::profile::SoilVariability;
use crate::profile::synth::SampledPsd;
use crate::{Error, Result};

/// The expectations of a run's control statistics (the statistics of the linear model
/// over the run's heights) under the field's own profile process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlExpectations {
    /// E of the run's counted mean square of Δh_lin, m².
    pub mean_square: f64,
    /// E of the counted time fraction with |Δh_lin| > tolerance.
    pub exceedance_fraction: f64,
    /// E of the counted time fraction with F₀ + ΔF_lin ≤ 0, front then rear roller.
    pub liftoff_fraction: [f64; 2],
    /// Bound on |computed − exact| of `mean_square`, m².
    pub mean_square_bound: f64,
    /// Bound on |computed − exact| of each fraction.
    pub fraction_bound: f64,
}

/// Outputs: Δh, front roller force, rear roller force.
pub(crate) const OUTPUTS: usize = 3;
/// Inputs: heights under O, O₁, W.
const INPUTS: usize = 3;

/// How a run reads its heights and is counted.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reading {
    /// Steps N (samples n = 0..=N).
    pub steps: usize,
    /// Samples n < this are not counted.
    pub warmup_steps: usize,
    /// Depth-deviation band, m.
    pub tolerance: f64,
    /// Time step, s (the roller force's rate term).
    pub dt: f64,
    /// Height spacing, m.
    pub dx: f64,
}

/// Real FFTs of one size, for linear convolutions of sequences whose lengths add up to at
/// most `len` (the size is the next power of two): `inverse(forward(a) · forward(b))` is
/// a ∗ b.
pub(crate) struct Fft {
    r2c: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    c2r: std::sync::Arc<dyn realfft::ComplexToReal<f64>>,
    size: usize,
}

impl Fft {
    pub(crate) fn new(len: usize) -> Fft {
        let size = len.max(2).next_power_of_two();
        let mut planner = RealFftPlanner::<f64>::new();
        Fft { r2c: planner.plan_fft_forward(size), c2r: planner.plan_fft_inverse(size), size }
    }

    /// Number of spectrum bins.
    pub(crate) fn bins(&self) -> usize {
        self.size / 2 + 1
    }

    /// The spectrum of `x` zero-padded to the size (`x` no longer than it).
    pub(crate) fn forward(&self, x: &[f64]) -> Vec<Complex<f64>> {
        let mut buf = vec![0.0; self.size];
        buf[..x.len()].copy_from_slice(x);
        let mut out = self.r2c.make_output_vec();
        // lengths are those of the plans: the transforms cannot fail
        let _ = self.r2c.process(&mut buf, &mut out);
        out
    }

    /// The sequence of spectrum `spectrum`, normalised (the inverse of [`Self::forward`]).
    pub(crate) fn inverse(&self, mut spectrum: Vec<Complex<f64>>) -> Vec<f64> {
        // a real sequence's spectrum: its DC and Nyquist bins are real
        spectrum[0].im = 0.0;
        if let Some(last) = spectrum.last_mut() {
            last.im = 0.0;
        }
        let mut out = self.c2r.make_output_vec();
        let _ = self.c2r.process(&mut spectrum, &mut out);
        let norm = 1.0 / self.size as f64;
        out.iter_mut().for_each(|v| *v *= norm);
        out
    }

    /// The linear convolution a ∗ b (length a.len() + b.len() − 1).
    pub(crate) fn convolve(a: &[f64], b: &[f64]) -> Vec<f64> {
        let len = a.len() + b.len() - 1;
        let fft = Fft::new(len);
        let (fa, fb) = (fft.forward(a), fft.forward(b));
        let mut out = fft.inverse(fa.iter().zip(&fb).map(|(x, y)| x * y).collect());
        out.truncate(len);
        out
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// M·v for an m × m matrix stored by rows.
fn mat_vec(m: &[f64], v: &[f64]) -> Vec<f64> {
    let k = v.len();
    (0..k).map(|p| dot(&m[p * k..(p + 1) * k], v)).collect()
}

/// One linear system as the expectations and the importance-sampling design points see
/// it (issue 20: the fixed-hitch [`LinearRun`], the carrier's `carrier::Run` and the
/// soil factor's input [`crate::engine::exact::SoilRun`] each give one): with m inputs
/// read from one sample sequence at their own offsets,
/// x_{k+1} = Φ x_k + P₀ u_k + P₁ u_{k+1}, the start x_0 = G u_0 and the outputs
/// o_n = c x_n + D₀ u_n + D₁ u_{n+1} (Δh, the front and the rear roller force less its
/// static load). Matrices by rows.
#[derive(Debug, Clone)]
pub(crate) struct View {
    /// States n.
    pub n: usize,
    /// Inputs m.
    pub m: usize,
    /// Φ, n × n.
    pub phi: Vec<f64>,
    /// P₀, P₁ and G, n × m.
    pub p0: Vec<f64>,
    pub p1: Vec<f64>,
    pub start: Vec<f64>,
    /// Each output's c (n), D₀ and D₁ (m).
    pub c: [Vec<f64>; OUTPUTS],
    pub d0: [Vec<f64>; OUTPUTS],
    pub d1: [Vec<f64>; OUTPUTS],
    /// Each input's offset from the start of the sample sequence, in samples.
    pub offsets: Vec<f64>,
}

impl View {
    /// The fixed-hitch linear model `lin` at step `dt`, its inputs (O, O₁, W) at `offsets`.
    #[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
    pub(crate) fn fixed(lin: &LinearRun, dt: f64, offsets: [f64; INPUTS]) -> View {
        let disc = &lin.disc;
        let (n, dof, m) = (disc.n, lin.dof, INPUTS);
        let mut v = View::empty(n, m, offsets.to_vec());
        for i in 0..n {
            for j in 0..n {
                v.phi[i * n + j] = disc.phi[i][j];
            }
            for j in 0..m {
                v.p0[i * m + j] = disc.p0[i][j];
                v.p1[i * m + j] = disc.p1[i][j];
                v.start[i * m + j] = if i < dof { lin.static_gain[i][j] } else { 0.0 };
            }
        }
        for i in 0..dof {
            v.c[0][i] = -lin.depth_q[i];
        }
        v.d0[0][2] = 1.0;
        for r in 0..2 {
            let (k, cr) = (lin.stiffness[r], lin.damping[r]);
            for i in 0..dof {
                v.c[1 + r][i] = -k * lin.roller_q[r][i];
                v.c[1 + r][dof + i] = -cr * lin.roller_q[r][i];
            }
            v.d0[1 + r][r] = k - cr / dt;
            v.d1[1 + r][r] = cr / dt;
        }
        v
    }

    /// The soil factor's input `soil` (its g at O, O₁, W at `offsets`) to the
    /// fixed-hitch linear model `lin`: the same Φ and output rows, its own input
    /// coefficients, start and direct roller term F_i* g_i (no rate term).
    pub(crate) fn soil(lin: &LinearRun, soil: &SoilRun, dt: f64, offsets: [f64; INPUTS]) -> View {
        let mut v = View::fixed(lin, dt, offsets);
        let (n, m) = (v.n, v.m);
        for i in 0..n {
            for j in 0..m {
                v.p0[i * m + j] = soil.p0[i][j];
                v.p1[i * m + j] = soil.p1[i][j];
                v.start[i * m + j] = if i < lin.dof { soil.static_gain[i][j] } else { 0.0 };
            }
        }
        for o in 0..OUTPUTS {
            v.d0[o] = vec![0.0; m];
            v.d1[o] = vec![0.0; m];
        }
        for r in 0..2 {
            v.d0[1 + r][r] = soil.load[r];
        }
        v
    }

    /// All zero, n states and m inputs.
    pub(crate) fn empty(n: usize, m: usize, offsets: Vec<f64>) -> View {
        View {
            n,
            m,
            phi: vec![0.0; n * n],
            p0: vec![0.0; n * m],
            p1: vec![0.0; n * m],
            start: vec![0.0; n * m],
            c: std::array::from_fn(|_| vec![0.0; n]),
            d0: std::array::from_fn(|_| vec![0.0; m]),
            d1: std::array::from_fn(|_| vec![0.0; m]),
            offsets,
        }
    }

    /// row · M for an n-row and an n × m matrix.
    fn row_times(&self, v: &[f64], mat: &[f64]) -> Vec<f64> {
        let (n, m) = (self.n, self.m);
        (0..m).map(|j| (0..n).map(|i| v[i] * mat[i * m + j]).sum()).collect()
    }
}

/// The outputs' impulse responses on the inputs and the start's corrections (see the
/// module docs): `t[o][k + 1]` = t_k for k = −1..=L, `delta[o][n]` = δ_n for n = 0..=L
/// (rows of m).
#[derive(Debug, Clone)]
pub(crate) struct Responses {
    pub t: [Vec<Vec<f64>>; OUTPUTS],
    pub delta: [Vec<Vec<f64>>; OUTPUTS],
    /// L: c Φ^L has decayed below 1e-18 of c, or L = the run's steps.
    pub len: usize,
}

/// [`Responses`] of the system `view` at step `dt` for a run of `steps` steps.
pub(crate) fn responses(view: &View, dt: f64, steps: usize) -> Result<Responses> {
    let (n, m) = (view.n, view.m);
    // G − P₁
    let g_p1: Vec<f64> = view.start.iter().zip(&view.p1).map(|(g, p)| g - p).collect();
    let mut t: [Vec<Vec<f64>>; OUTPUTS] = Default::default();
    let mut delta: [Vec<Vec<f64>>; OUTPUTS] = Default::default();
    let scale: [f64; OUTPUTS] =
        std::array::from_fn(|o| view.c[o].iter().fold(0.0, |a: f64, v| a.max(v.abs())));
    let mut v: [Vec<f64>; OUTPUTS] = view.c.clone();
    for o in 0..OUTPUTS {
        let p1t = view.row_times(&v[o], &view.p1);
        t[o].push(view.d1[o].clone());
        t[o].push((0..m).map(|j| view.d0[o][j] + p1t[j]).collect());
        delta[o].push(view.row_times(&v[o], &g_p1));
    }
    let mut len = 0usize; // L
    while len < steps {
        let decayed =
            (0..OUTPUTS).all(|o| v[o].iter().all(|x| x.abs() <= 1e-18 * scale[o].max(f64::MIN_POSITIVE)));
        if decayed {
            break;
        }
        len += 1;
        for o in 0..OUTPUTS {
            let prev = &v[o];
            let next: Vec<f64> =
                (0..n).map(|j| (0..n).map(|i| prev[i] * view.phi[i * n + j]).sum()).collect();
            let (a, b) = (view.row_times(prev, &view.p0), view.row_times(&next, &view.p1));
            t[o].push(a.iter().zip(&b).map(|(x, y)| x + y).collect());
            delta[o].push(view.row_times(&next, &g_p1));
            v[o] = next;
        }
    }
    if !v.iter().flatten().all(|x| x.is_finite()) {
        return Err(Error::invalid("dt", dt, "gives a linear model whose impulse response is not finite"));
    }
    Ok(Responses { t, delta, len })
}

/// E[o_n²] of the outputs Δh, F_front − F₀, F_rear − F₀ of the system `view` over a
/// zero-mean stationary sample sequence of autocovariance `r_at(lag)` (lag in samples),
/// for n = 0..=L (L ≤ `steps` the decay length: later samples have the value at L).
#[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
pub(crate) fn per_step_variances(
    view: &View,
    r_at: &dyn Fn(usize) -> f64,
    dt: f64,
    steps: usize,
) -> Result<[Vec<f64>; OUTPUTS]> {
    let m = view.m;
    let Responses { t, delta, len } = responses(view, dt, steps)?;
    // input cross-covariance C(j), j = 0..=L+1 (C(−j) = C(j)ᵀ), m × m by rows
    let first: Vec<i64> = view.offsets.iter().map(|o| o.floor() as i64).collect();
    let frac: Vec<f64> = (0..m).map(|p| view.offsets[p] - first[p] as f64).collect();
    let r = |l: i64| r_at(l.unsigned_abs() as usize);
    let cov: Vec<Vec<f64>> = (0..=len as i64 + 1)
        .map(|j| {
            let mut c = vec![0.0; m * m];
            for p in 0..m {
                for q in 0..m {
                    let (wp, wq) = ([1.0 - frac[p], frac[p]], [1.0 - frac[q], frac[q]]);
                    let mut s = 0.0;
                    for (a, wa) in wp.iter().enumerate() {
                        for (b, wb) in wq.iter().enumerate() {
                            s += wa * wb * r(j + first[p] + a as i64 - first[q] - b as i64);
                        }
                    }
                    c[p * m + q] = s;
                }
            }
            c
        })
        .collect();

    // g_o(n)_p = Σ_q Σ_{j≥1} C_qp(j) t_oq(n − j) = Σ_q (a_qp ∗ t'_oq)(n + 1), t' = t shifted
    let terms = len + 2; // t_{−1} ..= t_L
    let fft = Fft::new(2 * terms);
    let cov_spectra: Vec<Vec<Complex<f64>>> = (0..m * m)
        .map(|qp| {
            let (q, p) = (qp / m, qp % m);
            let a: Vec<f64> = (0..terms).map(|j| if j == 0 { 0.0 } else { cov[j][q * m + p] }).collect();
            fft.forward(&a)
        })
        .collect();
    let mut per_step: [Vec<f64>; OUTPUTS] = Default::default();
    for o in 0..OUTPUTS {
        let t_spectra: Vec<Vec<Complex<f64>>> =
            (0..m).map(|q| fft.forward(&t[o].iter().map(|row| row[q]).collect::<Vec<f64>>())).collect();
        let g: Vec<Vec<f64>> = (0..m)
            .map(|p| {
                let mut acc = vec![Complex::new(0.0, 0.0); fft.bins()];
                for q in 0..m {
                    for (a, (x, y)) in acc.iter_mut().zip(cov_spectra[q * m + p].iter().zip(&t_spectra[q])) {
                        *a += x * y;
                    }
                }
                fft.inverse(acc)
            })
            .collect();
        // g(n) at index n + 1 of the convolution; g(−1) = 0
        let g_at = |k: i64| -> Vec<f64> {
            (0..m).map(|p| if k < 0 { 0.0 } else { g[p][(k + 1) as usize] }).collect()
        };
        let c0 = &cov[0];
        let mut a_n = 0.0;
        let mut e = Vec::with_capacity(len + 1);
        for (i, tk) in t[o].iter().enumerate() {
            let k = i as i64 - 1;
            let gk = g_at(k);
            let c0t = mat_vec(c0, tk);
            a_n += 2.0 * dot(tk, &gk) + dot(tk, &c0t);
            if k >= 0 {
                let d = &delta[o][k as usize];
                let cross: Vec<f64> = (0..m).map(|p| c0t[p] + gk[p]).collect();
                e.push(a_n + 2.0 * dot(d, &cross) + dot(d, &mat_vec(c0, d)));
            }
        }
        per_step[o] = e;
    }
    Ok(per_step)
}

/// The star discrepancy of the interpolation phases (n·dx/d_c mod 1) of the counted
/// steps n = `first`..=`last`: how far their distribution over [0, 1) is from uniform.
fn phase_discrepancy(dx: f64, coarse: f64, first: usize, last: usize) -> f64 {
    let r = dx / coarse;
    let mut u: Vec<f64> = (first..=last).map(|n| (n as f64 * r).fract()).collect();
    u.sort_by(f64::total_cmp);
    let n = u.len() as f64;
    u.iter().enumerate().map(|(i, &x)| ((i + 1) as f64 / n - x).max(x - i as f64 / n)).fold(0.0, f64::max)
}

/// One of a system's independent inputs (issue 20): the system as it sees this input
/// ([`View`]), the autocovariance of the input's sample sequence (lag in samples,
/// averaged over the phase of its synthesis grid), and that grid: its period, m, and
/// the relative ripple of the per-sample variance over its phase (for the bound).
pub(crate) struct Source<'a> {
    pub view: View,
    pub r_at: Box<dyn Fn(usize) -> f64 + 'a>,
    pub period: f64,
    pub ripple: f64,
}

impl<'a> Source<'a> {
    /// The field's surface, read by `view` at sample spacing `dx`; `coarse` the
    /// synthesis's coarse spacing d_c.
    pub(crate) fn surface(view: View, surface: &'a SampledPsd, coarse: f64) -> Source<'a> {
        let (mean, lo, hi) = surface.phase_variance();
        let ripple = (hi - mean).abs().max((mean - lo).abs()) / mean;
        Source { view, r_at: Box::new(move |l| surface.autocovariance(l)), period: coarse, ripple }
    }

    /// The soil variability's g (docs/model.md §3.8), read by `view` at spacing `dx`.
    pub(crate) fn soil(view: View, soil: &'a SoilVariability, dx: f64) -> Source<'a> {
        let (mean, lo, hi) = soil.phase_variance();
        let ripple = (hi - mean).abs().max((mean - lo).abs()) / mean;
        Source {
            view,
            r_at: Box::new(move |l| soil.autocovariance(l as f64 * dx)),
            period: soil.spacing(),
            ripple,
        }
    }
}

/// The expectations of a run's linear statistics for a system driven by the
/// independent inputs `sources` (their per-step variances add), whose rollers carry
/// the static loads `load`, read and counted as `reading` says.
pub(crate) fn control_expectations(
    sources: &[Source<'_>],
    load: [f64; 2],
    reading: &Reading,
) -> Result<ControlExpectations> {
    let Reading { steps, warmup_steps, tolerance, dx, dt } = *reading;
    let counted = steps + 1 - warmup_steps.min(steps + 1);
    if counted == 0 {
        return Err(Error::invalid("warmup", warmup_steps, "leaves no counted samples"));
    }
    let mut per_step: [Vec<f64>; OUTPUTS] = Default::default();
    // Koksma: |time average − phase average| ≤ V·D*, D* the phases' discrepancy and V the
    // total variation over a period of the per-step variance's phase dependence, taken
    // as 10 ripples (a few oscillations of amplitude ≤ ε), per source
    let (mut bound, mut weighted_ripple, mut total) = (0.0, 0.0, 0.0);
    for src in sources {
        let part = per_step_variances(&src.view, src.r_at.as_ref(), dt, steps)?;
        let stationary = part[0].last().copied().unwrap_or(0.0).max(0.0);
        let discrepancy = phase_discrepancy(dx, src.period, warmup_steps.min(steps), steps);
        let share = (warmup_steps..=steps)
            .map(|nn| part[0].get(nn).copied().unwrap_or(stationary).max(0.0))
            .sum::<f64>()
            / counted as f64;
        bound += 10.0 * src.ripple * discrepancy * share;
        (weighted_ripple, total) = (weighted_ripple + src.ripple * share, total + share);
        for (o, series) in part.into_iter().enumerate() {
            // past its own L a series is at its stationary value: extend to the longer
            let (longer, shorter) = match per_step[o].len() >= series.len() {
                true => (std::mem::take(&mut per_step[o]), series),
                false => (series, std::mem::take(&mut per_step[o])),
            };
            let last = shorter.last().copied().unwrap_or(0.0);
            per_step[o] =
                longer.iter().enumerate().map(|(i, v)| v + shorter.get(i).copied().unwrap_or(last)).collect();
        }
    }
    let average = |o: usize, f: &dyn Fn(f64) -> f64| -> f64 {
        let series = &per_step[o];
        let stationary = series.last().copied().unwrap_or(0.0).max(0.0);
        let mut sum = 0.0;
        for nn in warmup_steps..=steps {
            let var = series.get(nn).copied().unwrap_or(stationary).max(0.0);
            sum += f(var);
        }
        sum / counted as f64
    };
    let mean_square = average(0, &|v| v);
    let exceedance_fraction = average(0, &|v| {
        if v > 0.0 { libm::erfc(tolerance / (2.0 * v).sqrt()) } else { 0.0 }
    });
    let liftoff_fraction: [f64; 2] = std::array::from_fn(|r| {
        let load = load[r];
        average(1 + r, &|v| {
            if v > 0.0 {
                0.5 * libm::erfc(load / (2.0 * v).sqrt())
            } else if load > 0.0 {
                0.0
            } else {
                1.0
            }
        })
    });
    let relative = bound / mean_square.max(f64::MIN_POSITIVE) + 1e-12;
    // the sources' ripples weighted by their shares of the variance
    let ripple = weighted_ripple / total.max(f64::MIN_POSITIVE);
    Ok(ControlExpectations {
        mean_square,
        exceedance_fraction,
        liftoff_fraction,
        mean_square_bound: relative * mean_square,
        fraction_bound: 0.25 * relative + (10.0 * ripple).powi(2) + 1e-12,
    })
}

/// The whole linear system's response to the surface as [`View`] (issue 20): the
/// fixed hitch's `fixed`, or, on a carrier, its `carrier::Run` with the tyres read at
/// `tyres` ([`crate::engine::carrier::System::tyre_layout`]), the implement's points
/// at `layout`; at step `dt` and sample spacing `dx`.
pub(crate) fn surface_view(
    fixed: &LinearRun,
    carrier: Option<(&crate::engine::carrier::Run, &Layout)>,
    layout: &Layout,
    dt: f64,
    dx: f64,
) -> View {
    let o = layout.offset.map(|o| o / dx);
    match carrier {
        Some((run, tyres)) => run.view(dt, [o[0], o[1], o[2], tyres.offset[0] / dx, tyres.offset[1] / dx]),
        None => View::fixed(fixed, dt, o),
    }
}
