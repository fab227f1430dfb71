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

use crate::engine::exact::LinearRun;
use crate::profile::Field;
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

pub(crate) type Row = [f64; INPUTS];
type Mat = [[f64; INPUTS]; INPUTS];

/// How a run reads its heights and is counted.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reading {
    /// Each point's offset from the start of the height sequence, in samples.
    pub offsets: [f64; INPUTS],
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

fn dot(a: &Row, b: &Row) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn mat_vec(m: &Mat, v: &Row) -> Row {
    std::array::from_fn(|p| dot(&m[p], v))
}

/// row · M for a 4-state row and a 4 × 3 matrix.
fn row_times(v: &[f64; 4], m: &[[f64; INPUTS]; 4], n: usize) -> Row {
    std::array::from_fn(|j| (0..n).map(|i| v[i] * m[i][j]).sum())
}

/// E[o_n²] of the outputs Δh, F_front − F₀, F_rear − F₀ of the linear model `lin` read
/// as `reading` says over `field`, for n = 0..=L (L ≤ N the decay length: later samples
/// have the value at L).
/// The outputs' impulse responses on the inputs and the start's corrections (see the
/// module docs): `t[o][k + 1]` = t_k for k = −1..=L, `delta[o][n]` = δ_n for n = 0..=L.
#[derive(Debug, Clone)]
pub(crate) struct Responses {
    pub t: [Vec<Row>; OUTPUTS],
    pub delta: [Vec<Row>; OUTPUTS],
    /// L: c Φ^L has decayed below 1e-18 of c, or L = the run's steps.
    pub len: usize,
}

/// [`Responses`] of the linear model `lin` at step `dt` for a run of `steps` steps.
#[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
pub(crate) fn responses(lin: &LinearRun, dt: f64, steps: usize) -> Result<Responses> {
    let disc = &lin.disc;
    let (n, dof) = (disc.n, lin.dof);

    // output maps: o_n = c x_n + D₀ u_n + D₁ u_{n+1}
    let mut c = [[0.0; 4]; OUTPUTS];
    let mut d0 = [[0.0; INPUTS]; OUTPUTS];
    let mut d1 = [[0.0; INPUTS]; OUTPUTS];
    for i in 0..dof {
        c[0][i] = -lin.depth_q[i];
    }
    d0[0][2] = 1.0;
    for r in 0..2 {
        let (k, cr) = (lin.stiffness[r], lin.damping[r]);
        for i in 0..dof {
            c[1 + r][i] = -k * lin.roller_q[r][i];
            c[1 + r][dof + i] = -cr * lin.roller_q[r][i];
        }
        d0[1 + r][r] = k - cr / dt;
        d1[1 + r][r] = cr / dt;
    }
    // G − P₁, G the rest on the soil at t = 0 (no rates)
    let mut g_p1 = [[0.0; INPUTS]; 4];
    for (i, row) in g_p1.iter_mut().enumerate().take(n) {
        for j in 0..INPUTS {
            let g = if i < dof { lin.static_gain[i][j] } else { 0.0 };
            row[j] = g - disc.p1[i][j];
        }
    }

    // impulse responses t_k (stored at k + 1) and start corrections δ_n, until c Φ^k
    // has decayed (or the run ends)
    let mut t: [Vec<Row>; OUTPUTS] = Default::default();
    let mut delta: [Vec<Row>; OUTPUTS] = Default::default();
    let scale: [f64; OUTPUTS] = std::array::from_fn(|o| c[o].iter().fold(0.0, |a: f64, v| a.max(v.abs())));
    let mut v = c;
    for o in 0..OUTPUTS {
        let p1t = row_times(&v[o], &disc.p1, n);
        t[o].push(d1[o]);
        t[o].push(std::array::from_fn(|j| d0[o][j] + p1t[j]));
        delta[o].push(row_times(&v[o], &g_p1, n));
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
            let prev = v[o];
            let next: [f64; 4] = std::array::from_fn(|j| (0..n).map(|i| prev[i] * disc.phi[i][j]).sum());
            let (a, b) = (row_times(&prev, &disc.p0, n), row_times(&next, &disc.p1, n));
            t[o].push(std::array::from_fn(|j| a[j] + b[j]));
            delta[o].push(row_times(&next, &g_p1, n));
            v[o] = next;
        }
    }
    if !v.iter().flatten().all(|x| x.is_finite()) {
        return Err(Error::invalid("dt", dt, "gives a linear model whose impulse response is not finite"));
    }
    Ok(Responses { t, delta, len })
}

#[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
pub(crate) fn per_step_variances(
    lin: &LinearRun,
    surface: &SampledPsd,
    reading: &Reading,
) -> Result<[Vec<f64>; 3]> {
    let Reading { offsets, steps, dt, .. } = *reading;
    let Responses { t, delta, len } = responses(lin, dt, steps)?;
    // input cross-covariance C(j), j = 0..=L+1 (C(−j) = C(j)ᵀ)
    let first: [i64; INPUTS] = offsets.map(|o| o.floor() as i64);
    let frac: [f64; INPUTS] = std::array::from_fn(|p| offsets[p] - first[p] as f64);
    let r_at = |l: i64| surface.autocovariance(l.unsigned_abs() as usize);
    let weights = |p: usize| [1.0 - frac[p], frac[p]];
    let cov: Vec<Mat> = (0..=len as i64 + 1)
        .map(|j| {
            std::array::from_fn(|p| {
                std::array::from_fn(|q| {
                    let (wp, wq) = (weights(p), weights(q));
                    let mut s = 0.0;
                    for (a, wa) in wp.iter().enumerate() {
                        for (b, wb) in wq.iter().enumerate() {
                            s += wa * wb * r_at(j + first[p] + a as i64 - first[q] - b as i64);
                        }
                    }
                    s
                })
            })
        })
        .collect();

    // g_o(n)_p = Σ_q Σ_{j≥1} C_qp(j) t_oq(n − j) = Σ_q (a_qp ∗ t'_oq)(n + 1), t' = t shifted
    let terms = len + 2; // t_{−1} ..= t_L
    let fft = Fft::new(2 * terms);
    let cov_spectra: Vec<Vec<Complex<f64>>> = (0..INPUTS * INPUTS)
        .map(|pq| {
            let (q, p) = (pq / INPUTS, pq % INPUTS);
            let a: Vec<f64> = (0..terms).map(|j| if j == 0 { 0.0 } else { cov[j][q][p] }).collect();
            fft.forward(&a)
        })
        .collect();
    let mut per_step: [Vec<f64>; OUTPUTS] = Default::default();
    for o in 0..OUTPUTS {
        let t_spectra: Vec<Vec<Complex<f64>>> =
            (0..INPUTS).map(|q| fft.forward(&t[o].iter().map(|row| row[q]).collect::<Vec<f64>>())).collect();
        let g: Vec<Vec<f64>> = (0..INPUTS)
            .map(|p| {
                let mut acc = vec![Complex::new(0.0, 0.0); fft.bins()];
                for q in 0..INPUTS {
                    for (a, (x, y)) in
                        acc.iter_mut().zip(cov_spectra[q * INPUTS + p].iter().zip(&t_spectra[q]))
                    {
                        *a += x * y;
                    }
                }
                fft.inverse(acc)
            })
            .collect();
        // g(n) at index n + 1 of the convolution; g(−1) = 0
        let g_at =
            |k: i64| -> Row { std::array::from_fn(|p| if k < 0 { 0.0 } else { g[p][(k + 1) as usize] }) };
        let c0 = &cov[0];
        let mut a_n = 0.0;
        let mut e = Vec::with_capacity(len + 1);
        for (i, tk) in t[o].iter().enumerate() {
            let k = i as i64 - 1;
            let gk = g_at(k);
            a_n += 2.0 * dot(tk, &gk) + dot(tk, &mat_vec(c0, tk));
            if k >= 0 {
                let d = &delta[o][k as usize];
                let c0t = mat_vec(c0, tk);
                let cross: Row = std::array::from_fn(|p| c0t[p] + gk[p]);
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

/// The expectations for the linear model `lin` read as `reading` says over `field`;
/// `coarse` is the synthesis's coarse spacing d_c, the period of its phases, m.
pub(crate) fn control_expectations(
    lin: &LinearRun,
    field: &Field,
    reading: &Reading,
    coarse: f64,
) -> Result<ControlExpectations> {
    let Reading { steps, warmup_steps, tolerance, dx, .. } = *reading;
    // the surface's exact statistics at dx, built once
    let surface = field.sampled_spectrum(dx)?;
    let per_step = per_step_variances(lin, &surface, reading)?;

    // averages over the counted samples n = warmup_steps..=steps; past L, E[o_n²] = A(L)
    let counted = steps + 1 - warmup_steps.min(steps + 1);
    if counted == 0 {
        return Err(Error::invalid("warmup", warmup_steps, "leaves no counted samples"));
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
        let load = lin.load[r];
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
    let (mean, lo, hi) = surface.phase_variance();
    let ripple = (hi - mean).abs().max((mean - lo).abs()) / mean;
    // Koksma: |time average − phase average| ≤ V·D*, D* the phases' discrepancy and V the
    // total variation over a period of the per-step variance's phase dependence, taken
    // as 10 ripples (a few oscillations of amplitude ≤ ε)
    let discrepancy = phase_discrepancy(dx, coarse, warmup_steps.min(steps), steps);
    let relative = 10.0 * ripple * discrepancy + 1e-12;
    Ok(ControlExpectations {
        mean_square,
        exceedance_fraction,
        liftoff_fraction,
        mean_square_bound: relative * mean_square,
        fraction_bound: 0.25 * relative + (10.0 * ripple).powi(2) + 1e-12,
    })
}
