//! Spectral synthesis of random profiles (docs/model.md §3): filtered white noise, made at
//! the requested spacing dx, or at a coarser one and interpolated when dx is fine.
//!
//! # The FIR synthesis at a spacing d
//!
//! A profile sampled at d is `ξ_j = Σ_{m<K} h_m ε_{j-m}`: a fixed FIR kernel `h`
//! applied to an infinite sequence of independent standard normals `ε` (see
//! [`super::rng`]). The result is a strictly stationary Gaussian process — every sample
//! is the same linear combination of i.i.d. noise — so it has no ends, no period, and
//! no seams: a longer request extends the same profile, and blocks are only a way to
//! compute it.
//!
//! The kernel is designed in the frequency domain on the grid `n_k = k/(K d)`,
//! k = 0..K/2: each grid point gets the exact integral `P_k` of the target `G_d` over
//! its cell `[n_k - Δn/2, n_k + Δn/2] ∩ band`, and `|H_k|² = K P_k / 2` (`K P_k` at
//! k = 0 and K/2), zero phase, shifted by K/2 to be causal. By Parseval the expected
//! variance is `Σ h_m² = Σ P_k = ∫ G_d dn over the band` exactly (the cells tile
//! [0, 1/(2d)] ⊇ band), and the PSD equals the cell averages at every grid point.
//! `K` is the power of two ≥ 8/(n_min d), so the grid puts ≥ 8 cells below 2 n_min
//! and the sharp lower band edge leaks at most ~4 % of the lowest octave below n_min
//! (the leak falls as 1/K; 4 % is the worst case over where n_min falls in its cell).
//!
//! The convolution is evaluated by FFT overlap-save. The noise comes in chunks of K
//! (chunk c holds noise indices [(c−1)K, cK), keyed on (seed, run, c)); outputs come in
//! blocks of B samples with transforms of K + B: for a synthesizer made for n ≤ K
//! samples, B is the smallest of K/8, K/4, K/2, 7K/8, K that holds n (5-smooth FFT
//! sizes, so a short run does not pay for a 2K transform), else B = 3K (a third less
//! FFT work per sample than B = K on long and streamed profiles). Output block b reads
//! the noise [bB − K, (b+1)B). The layout depends only on (field, dx, n_samples), so
//! the arithmetic for a sample never depends on who computes it or in which order:
//! results are bit-identical across thread counts and batch sizes on one CPU type. The
//! noise does not depend on the layout at all, so two lengths with different layouts
//! give the same profile up to FFT rounding (~1e-16 relative). (The FFT library picks
//! SIMD code paths by CPU at run time; across CPUs with different SIMD support results
//! agree to rounding.)
//!
//! # Which spacing is synthesised
//!
//! The band ends at n_max, so a fine dx (the engine samples at V0·dt, ~3 mm) oversamples
//! it many times over, and a kernel of 8/(n_min dx) taps at dx (65 536 at 3 mm) would
//! cost most of a run. With m = ⌊1/(4 n_max dx)⌋ (capped at [`MAX_FACTOR`]):
//!
//! - m < 2: the profile is synthesised at d = dx as above — nothing else happens.
//! - m ≥ 2: it is synthesised at the coarse spacing d = dx_c = m·dx (kernel designed
//!   for dx_c; ≥ 4 coarse samples per shortest wave, so the band ends at ≤ f_c/4 of
//!   the coarse rate f_c = 1/dx_c) and upsampled by m with a fixed polyphase filter:
//!   fine sample j = q·m + r (0 ≤ r < m) is `ξ_j = Σ_{k<T} φ_r[k] c_{q+k}`, c the
//!   coarse profile, T = [`INTERP_TAPS`] = 12. Fine sample j sits at coarse position
//!   j/m + T/2 − 1, so coarse sample T/2 − 1 is at x = 0 and every fine sample reads
//!   coarse samples with index ≥ 0 only.
//!
//! The phases are a Kaiser-windowed sinc: g(t) = sinc(t/m)·I₀(β√(1 − (2t/(Tm))²))/I₀(β),
//! |t| < Tm/2 fine samples, β = [`INTERP_BETA`] = 9, cutoff at f_c/2, `φ_r[k] =
//! g(r + m(T/2 − 1 − k))`, each phase then divided by its sum so that a constant stays
//! constant (which also puts zeros of the filter at every multiple of f_c, under the
//! images of the strongest, longest waves). Phase 0 is the coarse sample itself.
//! Measured (`interpolator_passband_is_flat_and_images_are_suppressed`): the passband
//! [0, f_c/4] ⊇ [0, n_max] is flat to 6.5e-5 in amplitude (5.9e-5 for m ≥ 4); the
//! stopband [3f_c/4, 1/(2dx)] ⊇ [f_c − n_max, 1/(2dx)] is attenuated by ≥ 83.8 dB
//! (m = 2; ≥ 86.8 dB for m ≥ 4).
//!
//! Exactness at m ≥ 2: the fine profile is Gaussian and cyclostationary with period m
//! (each phase r is its own fixed combination of the same i.i.d. noise) rather than
//! strictly stationary. The expected variance of phase r is `Σ_k Σ_l φ_r[k] φ_r[l]
//! R(k − l)`, R the autocovariance of the coarse profile (R(0) = ∫ G_d dn exactly):
//! it equals ∫ G_d dn to the passband ripple, within 1.1e-4 relative in every case
//! tested (`multirate_variance_is_the_band_variance`, bound 1e-3). The PSD averaged
//! over the phases is the coarse one times |Ĝ(n)/m|²: in the band the same as a direct
//! synthesis to ~1e-4, and above f_c − n_max (the images) at least 67 dB below
//! G_d(n_max) (77 dB for the default band at 3 mm).
//!
//! The coarse stage's short-run blocks also come in 9K/16 and 11K/16 (transforms of
//! 25K/16 and 27K/16), to fill the wide gap between K/2 and 7K/8 (a 2^15-sample run at
//! m = 8 needs 4107 coarse samples); the direct synthesis keeps its layouts, and so its
//! numbers. The coarse profile streams block by block through a window of T − 1 + B
//! coarse samples, so a synthesizer fills any length without allocating. The
//! layout (m, the coarse kernel and blocks, made for ⌊(n − 1)/m⌋ + T coarse samples)
//! depends only on (field, dx, n_samples) and every fine sample is summed in one fixed
//! order, so results stay bit-identical across threads and batches; two lengths agree
//! bit for bit when their coarse layouts are the same, else to FFT rounding.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use super::rng::NoiseReader;
use super::spectrum::IsoSpectrum;
use crate::dispatch::{self, Kernel as SimdKernel, Simd};
use crate::error::{Error, Result};
use crate::lanes::Real;

/// The kernel covers at least this many of the longest waves of the band.
pub const KERNEL_WAVES: f64 = 8.0;
/// Smallest kernel length (taps).
pub const MIN_KERNEL: usize = 64;
/// Largest kernel length (taps): about 8 M, i.e. ~400 MB of working buffers.
pub const MAX_KERNEL: usize = 1 << 23;

/// The kernel length for a band starting at `n_min` sampled at `dx`.
pub fn kernel_len(n_min: f64, dx: f64) -> Result<usize> {
    let taps = (KERNEL_WAVES / (n_min * dx)).ceil();
    if taps.is_nan() || taps > MAX_KERNEL as f64 {
        return Err(Error::invalid(
            "dx",
            dx,
            format!(
                "with band n_min = {n_min} cycles/m needs a {taps:.3e}-tap synthesis kernel \
                 (limit {MAX_KERNEL}); increase dx or n_min so that n_min*dx >= {:.3e}",
                KERNEL_WAVES / MAX_KERNEL as f64
            ),
        ));
    }
    Ok((taps as usize).max(MIN_KERNEL).next_power_of_two())
}

/// Output blocks for runs of at most K samples, in sixteenths of K: K/8, K/4, K/2,
/// 7K/8, K (transforms of 9K/8, 5K/4, 3K/2, 15K/8, 2K: 5-smooth).
const BLOCKS: [usize; 5] = [2, 4, 8, 14, 16];
/// The same for the coarse stage of a multirate synthesis, with 9K/16 and 11K/16
/// (transforms 25K/16 and 27K/16) in the wide gap after K/2: a fine run of 2^15
/// samples at m = 8 needs 4107 coarse samples, just over K/2 = 4096.
const COARSE_BLOCKS: [usize; 7] = [2, 4, 8, 9, 11, 14, 16];

/// Output block length for a K-tap kernel and runs of `n_samples` among `blocks` (see
/// module docs).
fn block_among(blocks: &[usize], taps: usize, n_samples: usize) -> usize {
    if n_samples > taps {
        return 3 * taps;
    }
    blocks.iter().map(|m| m * taps / 16).find(|&b| b >= n_samples).unwrap_or(taps)
}

/// The FIR kernel's spectrum on the K + B grid, pre-scaled for the unnormalised
/// inverse, with the plans of that size.
#[derive(Clone)]
pub(crate) struct Kernel {
    taps: usize,
    block: usize,
    spectrum: Arc<Vec<Complex<f64>>>,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
}

impl std::fmt::Debug for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kernel").field("taps", &self.taps).field("block", &self.block).finish_non_exhaustive()
    }
}

/// The kernel taps h_m (m = 0..K) for `spec` sampled at `dx` (exposed for tests).
pub(crate) fn kernel_taps(spec: &IsoSpectrum, taps: usize, dx: f64) -> Vec<f64> {
    let mut planner = RealFftPlanner::<f64>::new();
    let c2r = planner.plan_fft_inverse(taps);
    let dn = 1.0 / (taps as f64 * dx);
    let half = taps / 2;
    let mut h_spec: Vec<Complex<f64>> = (0..=half)
        .map(|k| {
            let nk = k as f64 * dn;
            let p = spec.integral(nk - 0.5 * dn, nk + 0.5 * dn);
            let weight = if k == 0 || k == half { taps as f64 } else { 0.5 * taps as f64 };
            // (-1)^k delays the zero-phase kernel by K/2 samples, making it causal.
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            Complex::new(sign * (weight * p).sqrt(), 0.0)
        })
        .collect();
    let mut h = vec![0.0; taps];
    // Lengths are those of the plan and the imaginary parts of DC and Nyquist are zero,
    // so the transform cannot fail.
    let _ = c2r.process(&mut h_spec, &mut h);
    let norm = 1.0 / taps as f64;
    h.iter_mut().for_each(|v| *v *= norm);
    h
}

impl Kernel {
    /// The kernel of `spec` at `dx`, laid out for runs of `n_samples`.
    pub(crate) fn new(spec: &IsoSpectrum, dx: f64, n_samples: usize) -> Result<Kernel> {
        Kernel::with_blocks(&BLOCKS, spec, dx, n_samples)
    }

    /// The same for the coarse stage of a multirate synthesis (more block sizes).
    pub(crate) fn coarse(spec: &IsoSpectrum, dx: f64, n_samples: usize) -> Result<Kernel> {
        Kernel::with_blocks(&COARSE_BLOCKS, spec, dx, n_samples)
    }

    fn with_blocks(blocks: &[usize], spec: &IsoSpectrum, dx: f64, n_samples: usize) -> Result<Kernel> {
        let (n_min, _) = spec.band();
        let taps = kernel_len(n_min, dx)?;
        let block = block_among(blocks, taps, n_samples);
        let size = taps + block;
        let h = kernel_taps(spec, taps, dx);
        let mut planner = RealFftPlanner::<f64>::new();
        let r2c = planner.plan_fft_forward(size);
        let c2r = planner.plan_fft_inverse(size);
        let mut padded = vec![0.0; size];
        padded[..taps].copy_from_slice(&h);
        let mut spectrum = r2c.make_output_vec();
        let _ = r2c.process(&mut padded, &mut spectrum);
        // The inverse transform is unnormalised: fold its 1/size into the kernel.
        let norm = 1.0 / size as f64;
        spectrum.iter_mut().for_each(|c| *c *= norm);
        Ok(Kernel { taps, block, spectrum: Arc::new(spectrum), r2c, c2r })
    }

    pub(crate) fn taps(&self) -> usize {
        self.taps
    }
}

/// Working buffers of one synthesizer: owned, reused, never reallocated.
#[derive(Debug, Clone)]
pub(crate) struct Spectral {
    kernel: Kernel,
    noise: NoiseReader,
    previous_noise: Vec<f64>,
    fft_in: Vec<f64>,
    fft_out: Vec<f64>,
    bins: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Spectral {
    pub(crate) fn new(kernel: Kernel) -> Spectral {
        let k = kernel.taps;
        let size = k + kernel.block;
        let scratch_len = kernel.r2c.get_scratch_len().max(kernel.c2r.get_scratch_len());
        Spectral {
            noise: NoiseReader::new(k),
            previous_noise: vec![0.0; k],
            fft_in: vec![0.0; size],
            fft_out: vec![0.0; size],
            bins: vec![Complex::new(0.0, 0.0); size / 2 + 1],
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
            kernel,
        }
    }

    pub(crate) fn kernel_taps(&self) -> usize {
        self.kernel.taps()
    }

    /// Starts run `run` of `seed`: reads the kernel's memory, the K noise values before
    /// index 0.
    fn start(&mut self, seed: u64, run: u64) {
        let k = self.kernel.taps;
        self.noise.start(seed, run);
        self.noise.read(-(k as i64), &mut self.fft_in[..k]);
    }

    /// Output block `block`, its B samples: call after [`Spectral::start`] for blocks
    /// 0, 1, 2, … in order, with `more` if another block follows (each block's noise
    /// memory is the previous block's noise).
    fn next_block(&mut self, block: usize, more: bool) -> &[f64] {
        let k = self.kernel.taps;
        let b = self.kernel.block;
        let nyquist = self.bins.len() - 1;
        let (past, fresh) = self.fft_in.split_at_mut(k);
        if block > 0 {
            past.copy_from_slice(&self.previous_noise);
        }
        self.noise.read((block * b) as i64, fresh);
        if more {
            // the last K noise values are the next block's past (the transform
            // overwrites its input)
            self.previous_noise.copy_from_slice(&self.fft_in[b..]);
        }
        let _ = self.kernel.r2c.process_with_scratch(&mut self.fft_in, &mut self.bins, &mut self.scratch);
        for (c, g) in self.bins.iter_mut().zip(self.kernel.spectrum.iter()) {
            *c *= *g;
        }
        // exact zeros where a real signal's spectrum must be real
        self.bins[0].im = 0.0;
        self.bins[nyquist].im = 0.0;
        let _ = self.kernel.c2r.process_with_scratch(&mut self.bins, &mut self.fft_out, &mut self.scratch);
        // overlap-save: outputs from k on hold the linear convolution, no wrap-around
        &self.fft_out[k..k + b]
    }

    /// Fills `out` with the first `out.len()` samples of run `run` of `seed`.
    pub(crate) fn generate(&mut self, seed: u64, run: u64, out: &mut [f64]) {
        let b = self.kernel.block;
        let blocks = out.len().div_ceil(b);
        self.start(seed, run);
        for (block, part) in out.chunks_mut(b).enumerate() {
            let n = part.len();
            part.copy_from_slice(&self.next_block(block, block + 1 < blocks)[..n]);
        }
    }
}

/// Coarse taps per phase of the interpolation filter (even).
pub const INTERP_TAPS: usize = 12;
/// Kaiser window parameter β of the interpolation filter.
pub const INTERP_BETA: f64 = 9.0;
/// Largest upsampling factor: a finer dx is synthesised at m = this, with more than
/// four coarse samples per shortest wave.
pub const MAX_FACTOR: usize = 1 << 16;

/// The upsampling factor for a band ending at `n_max` sampled at `dx`:
/// m = ⌊1/(4 n_max dx)⌋ when that is ≥ 2 (the profile is synthesised at m·dx and
/// interpolated), else 1 (synthesised at dx itself).
pub fn upsampling_factor(n_max: f64, dx: f64) -> usize {
    let m = (1.0 / (4.0 * n_max * dx) * (1.0 + 1e-9)).floor();
    if m >= 2.0 { (m as usize).min(MAX_FACTOR) } else { 1 }
}

/// The modified Bessel function I₀ by its power series (x ≤ ~20: converges in < 60
/// terms to the last bit).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let (mut term, mut sum, mut k) = (1.0, 1.0, 1.0);
    while term > sum * 1e-17 {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
    }
    sum
}

/// The Kaiser-windowed sinc prototype at fine offset `t` for factor `m`: cutoff at the
/// coarse Nyquist frequency, window spanning T·m fine samples. Zero (exactly) at the
/// other coarse samples and outside the window.
fn windowed_sinc(t: i64, m: usize) -> f64 {
    let half = (INTERP_TAPS * m) as f64 / 2.0;
    let x = t as f64 / half;
    if x.abs() >= 1.0 || (t != 0 && t % m as i64 == 0) {
        return 0.0;
    }
    let sinc = if t == 0 {
        1.0
    } else {
        let a = std::f64::consts::PI * t as f64 / m as f64;
        a.sin() / a
    };
    sinc * bessel_i0(INTERP_BETA * (1.0 - x * x).sqrt()) / bessel_i0(INTERP_BETA)
}

/// φ_r[k], k < T: the weights of coarse samples q + k in fine sample q·m + r of the
/// interpolation by `m` (see the module docs), each phase normalised to sum to one.
/// The interpolator applies them folded ([`Interpolator`]), equal to these to rounding.
pub(crate) fn interpolation_phase(m: usize, r: usize) -> [f64; INTERP_TAPS] {
    let mut phase = [0.0; INTERP_TAPS];
    for (k, w) in phase.iter_mut().enumerate() {
        let t = r as i64 + (m * (INTERP_TAPS / 2 - 1)) as i64 - (m * k) as i64;
        *w = windowed_sinc(t, m);
    }
    // a constant stays constant: every phase sums to one
    let sum: f64 = phase.iter().sum();
    phase.iter_mut().for_each(|w| *w /= sum);
    phase
}

/// Half the taps of a phase: the folded sums and differences of a step's window.
const HALF: usize = INTERP_TAPS / 2;

/// Phase pairs evaluated together: their accumulators stay in registers and the loop
/// over them vectorises.
const LANES: usize = 4;

/// The weights of `LANES` phase pairs (r, m − r), r = 1 + g·LANES + l, folded (see
/// [`Interpolator`]): `even[k][l]` multiplies c_k + c_{T−1−k}, `odd[k][l]` multiplies
/// c_k − c_{T−1−k}, k < T/2.
#[derive(Debug, Clone, Copy)]
struct PairGroup {
    even: [[f64; LANES]; HALF],
    odd: [[f64; LANES]; HALF],
}

/// The polyphase interpolation filter by an integer factor m (see module docs): fine
/// sample j = q·m + r is `Σ_k φ_r[k] c_{q+k}`, k < T, and sits at coarse position
/// j/m + T/2 − 1.
///
/// The filter is symmetric, so phase m − r is phase r reversed: with s_k = c_k +
/// c_{T−1−k} and d_k = c_k − c_{T−1−k} (k < T/2), `ξ_r = Σ e_k s_k + Σ o_k d_k` and
/// `ξ_{m−r} = Σ e_k s_k − Σ o_k d_k`, e and o the even and odd halves of φ_r: T
/// multiply-adds give two fine samples. Phase 0 is the coarse sample c_{T/2−1} itself.
#[derive(Debug, Clone)]
pub(crate) struct Interpolator {
    factor: usize,
    /// The phases 1 ..= m/2 folded, in groups of `LANES` (zero past m/2); the phases
    /// past m/2 are their mirror images and phase 0 is the identity.
    groups: Arc<Vec<PairGroup>>,
}

impl Interpolator {
    pub(crate) fn new(factor: usize) -> Interpolator {
        let (m, taps) = (factor, INTERP_TAPS);
        let phases: Vec<[f64; INTERP_TAPS]> = (0..=m / 2).map(|r| interpolation_phase(m, r)).collect();
        let zero = PairGroup { even: [[0.0; LANES]; HALF], odd: [[0.0; LANES]; HALF] };
        let mut groups = vec![zero; (m / 2).div_ceil(LANES)];
        for (r, phase) in phases.iter().enumerate().skip(1) {
            let (group, lane) = (&mut groups[(r - 1) / LANES], (r - 1) % LANES);
            for k in 0..HALF {
                let (a, b) = (phase[k], phase[taps - 1 - k]);
                group.even[k][lane] = 0.5 * (a + b);
                // the middle phase (m even) is its own mirror image
                group.odd[k][lane] = if 2 * r == m { 0.0 } else { 0.5 * (a - b) };
            }
        }
        Interpolator { factor, groups: Arc::new(groups) }
    }

    /// φ_r[k], the weight of coarse sample q + k in fine sample q·m + r, as the folded
    /// weights apply it (to rounding: e_k ± o_k). For tests.
    #[cfg(test)]
    pub(crate) fn weight(&self, r: usize, k: usize) -> f64 {
        let m = self.factor;
        if r == 0 {
            return if k == HALF - 1 { 1.0 } else { 0.0 };
        }
        // phase m − r is phase r reversed
        let (r, k) = if 2 * r > m { (m - r, INTERP_TAPS - 1 - k) } else { (r, k) };
        let group = &self.groups[(r - 1) / LANES];
        let lane = (r - 1) % LANES;
        if k < HALF {
            group.even[k][lane] + group.odd[k][lane]
        } else {
            let k = INTERP_TAPS - 1 - k;
            group.even[k][lane] - group.odd[k][lane]
        }
    }

    /// Coarse samples needed for `n` fine samples.
    pub(crate) fn coarse_len(&self, n: usize) -> usize {
        if n == 0 { 0 } else { (n - 1) / self.factor + INTERP_TAPS }
    }

    /// The filter as one fine-rate impulse response g(t), t = −T·m/2 … T·m/2 − 1 stored
    /// at t + T·m/2: fine sample j = Σ_i g(j + (T/2 − 1)·m − i·m) c_i. For tests.
    #[cfg(test)]
    pub(crate) fn impulse_response(&self) -> Vec<f64> {
        let (m, taps) = (self.factor, INTERP_TAPS);
        let mut g = vec![0.0; taps * m];
        for r in 0..m {
            for k in 0..taps {
                let t = r + m * (taps / 2 - 1) + m * taps / 2 - m * k;
                g[t] = self.weight(r, k);
            }
        }
        g
    }

    /// Consecutive whole steps: `fine` holds m samples per step, step i reading
    /// `coarse[i..i + T]`. Runs on the instruction set of [`Simd::current`], with the
    /// same bits on each.
    fn steps(&self, coarse: &[f64], fine: &mut [f64]) {
        self.steps_on(Simd::current(), coarse, fine)
    }

    /// [`Interpolator::steps`] on level `simd`.
    fn steps_on(&self, simd: Simd, coarse: &[f64], fine: &mut [f64]) {
        dispatch::run(simd, Steps { interp: self, coarse, fine })
    }

    #[inline(always)]
    fn steps_here(&self, coarse: &[f64], fine: &mut [f64]) {
        for (window, step) in coarse.windows(INTERP_TAPS).zip(fine.chunks_exact_mut(self.factor)) {
            if let Some(window) = window.first_chunk() {
                self.step(window, step);
            }
        }
    }

    /// The m fine samples of one coarse step from the T coarse samples they read.
    #[inline(always)]
    fn step(&self, coarse: &[f64; INTERP_TAPS], fine: &mut [f64]) {
        let m = self.factor;
        let half = m / 2;
        let (mut sum, mut diff) = ([0.0; HALF], [0.0; HALF]);
        for k in 0..HALF {
            sum[k] = coarse[k] + coarse[INTERP_TAPS - 1 - k];
            diff[k] = coarse[k] - coarse[INTERP_TAPS - 1 - k];
        }
        fine[0] = coarse[HALF - 1];
        for (g, group) in self.groups.iter().enumerate() {
            let (mut even, mut odd) = ([0.0; LANES], [0.0; LANES]);
            for k in 0..HALF {
                for l in 0..LANES {
                    even[l] += group.even[k][l] * sum[k];
                    odd[l] += group.odd[k][l] * diff[k];
                }
            }
            // whole arrays first, then the stores, so the lanes stay one vector
            let (mut plus, mut minus) = ([0.0; LANES], [0.0; LANES]);
            for l in 0..LANES {
                plus[l] = even[l] + odd[l];
                minus[l] = even[l] - odd[l];
            }
            // phases 1 + first … forwards, m − 1 − first … backwards (at m/2, m even,
            // both are the same number: its odd half is zero)
            let first = g * LANES;
            let valid = (half - first).min(LANES);
            fine[1 + first..][..valid].copy_from_slice(&plus[..valid]);
            for (y, &v) in fine[m - first - valid..m - first].iter_mut().rev().zip(&minus[..valid]) {
                *y = v;
            }
        }
    }
}

/// [`Interpolator::steps`] as a [`SimdKernel`]: plain `f64` arrays, whose loops LLVM
/// vectorises for the instruction set of each entry point (the lane type is unused).
struct Steps<'a> {
    interp: &'a Interpolator,
    coarse: &'a [f64],
    fine: &'a mut [f64],
}

impl SimdKernel for Steps<'_> {
    type Output = ();
    #[inline(always)]
    fn run<T: Real>(self) {
        self.interp.steps_here(self.coarse, self.fine)
    }
}

/// A synthesizer at a coarse spacing m·dx followed by the interpolation filter: the
/// coarse profile streams through a window of T − 1 + B samples.
#[derive(Debug, Clone)]
pub(crate) struct Multirate {
    coarse: Spectral,
    interpolator: Interpolator,
    window: Vec<f64>,
    /// One step's m fine samples, for a last step cut short.
    last_step: Vec<f64>,
}

impl Multirate {
    pub(crate) fn new(spec: &IsoSpectrum, dx: f64, factor: usize, n_samples: usize) -> Result<Multirate> {
        let interpolator = Interpolator::new(factor);
        let kernel = Kernel::coarse(spec, factor as f64 * dx, interpolator.coarse_len(n_samples))?;
        let window = vec![0.0; INTERP_TAPS - 1 + kernel.block];
        Ok(Multirate { coarse: Spectral::new(kernel), interpolator, window, last_step: vec![0.0; factor] })
    }

    /// Fills `out` with the first `out.len()` fine samples of run `run` of `seed`.
    pub(crate) fn generate(&mut self, seed: u64, run: u64, out: &mut [f64]) {
        let m = self.interpolator.factor;
        let steps = out.len().div_ceil(m); // coarse steps q with fine samples q·m .. (q+1)·m
        let b = self.coarse.kernel.block;
        let blocks = self.interpolator.coarse_len(out.len()).div_ceil(b);
        self.coarse.start(seed, run);
        // the window holds coarse samples [base, base + held)
        let (mut base, mut held, mut q) = (0, 0, 0);
        for block in 0..blocks {
            let fresh = self.coarse.next_block(block, block + 1 < blocks);
            self.window[held..held + b].copy_from_slice(fresh);
            held += b;
            // step q reads coarse q .. q + T
            let ready = (base + held + 1).saturating_sub(INTERP_TAPS).min(steps);
            if ready > q {
                // whole steps in one call (the filter stays in cache and registers), then
                // a last one cut short by the end of `out`
                let end = (ready * m).min(out.len());
                let fine = &mut out[q * m..end];
                let whole = fine.len() / m;
                let coarse = &self.window[q - base..];
                self.interpolator.steps(coarse, &mut fine[..whole * m]);
                if whole < ready - q {
                    if let Some(last) = coarse[whole..].first_chunk() {
                        self.interpolator.step(last, &mut self.last_step);
                    }
                    let rest = &mut fine[whole * m..];
                    let n = rest.len();
                    rest.copy_from_slice(&self.last_step[..n]);
                }
                q = ready;
            }
            // keep what the next steps read: fewer than T samples
            self.window.copy_within(q - base..held, 0);
            held -= q - base;
            base = q;
        }
    }
}

/// How a synthetic profile is made at a given spacing: directly, or coarse and
/// interpolated.
#[derive(Debug, Clone)]
pub(crate) enum Synthesis {
    Direct(Spectral),
    Multirate(Multirate),
}

impl Synthesis {
    /// The synthesis of `spec` at `dx` laid out for runs of `n_samples`.
    pub(crate) fn new(spec: &IsoSpectrum, dx: f64, n_samples: usize) -> Result<Synthesis> {
        let factor = upsampling_factor(spec.band().1, dx);
        if factor < 2 {
            Ok(Synthesis::Direct(Spectral::new(Kernel::new(spec, dx, n_samples)?)))
        } else {
            Ok(Synthesis::Multirate(Multirate::new(spec, dx, factor, n_samples)?))
        }
    }

    /// Length of the FIR kernel, in samples of the spacing it runs at.
    pub(crate) fn kernel_taps(&self) -> usize {
        match self {
            Synthesis::Direct(s) => s.kernel_taps(),
            Synthesis::Multirate(s) => s.coarse.kernel_taps(),
        }
    }

    /// The upsampling factor m (1: synthesised at dx itself).
    pub(crate) fn factor(&self) -> usize {
        match self {
            Synthesis::Direct(_) => 1,
            Synthesis::Multirate(s) => s.interpolator.factor,
        }
    }

    pub(crate) fn generate(&mut self, seed: u64, run: u64, out: &mut [f64]) {
        match self {
            Synthesis::Direct(s) => s.generate(seed, run, out),
            Synthesis::Multirate(s) => s.generate(seed, run, out),
        }
    }
}

/// The kernel length and upsampling factor `spec` is synthesised with at `dx`, or the
/// error that the kernel would be too long.
pub(crate) fn synthesis_plan(spec: &IsoSpectrum, dx: f64) -> Result<(usize, usize)> {
    let (n_min, n_max) = spec.band();
    let factor = upsampling_factor(n_max, dx);
    if factor < 2 {
        return Ok((kernel_len(n_min, dx)?, 1));
    }
    let coarse_dx = factor as f64 * dx;
    let taps = kernel_len(n_min, coarse_dx).map_err(|_| {
        Error::invalid(
            "band",
            format!("({n_min}, {n_max})"),
            format!(
                "spans too many octaves to synthesise: at the coarse spacing {coarse_dx:.3e} m the kernel \
                 needs more than {MAX_KERNEL} taps; raise n_min to >= {:.3e} cycles/m",
                KERNEL_WAVES / (MAX_KERNEL as f64 * coarse_dx)
            ),
        )
    })?;
    Ok((taps, factor))
}

#[cfg(test)]
mod tests {
    use super::super::rng::fill_standard_normal;
    use super::*;
    use crate::dispatch::{Avx2Token, Avx512Token};

    fn direct_convolution(h: &[f64], noise: &[f64], k: usize, n: usize) -> Vec<f64> {
        // noise[0] is global index -k (block -1 starts there)
        (0..n).map(|j| (0..k).map(|m| h[m] * noise[j + k - m]).sum()).collect()
    }

    #[test]
    fn overlap_save_equals_direct_convolution() {
        // every layout (B = K/8 … K for short runs, 3K for long ones), several blocks and
        // a partial one, even past the length a layout was made for: no seam
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.5, 5.0)).unwrap();
        let dx = 0.1;
        let k = kernel_len(0.5, dx).unwrap();
        assert_eq!(k, 256); // 8/(0.5*0.1) = 160 -> 256
        let h = kernel_taps(&spec, k, dx);
        let n = 7 * k + 17;
        let mut noise = vec![0.0; k * 10];
        for c in 0..10 {
            fill_standard_normal(9, 2, c as u64, &mut noise[c * k..(c + 1) * k]);
        }
        let want = direct_convolution(&h, &noise, k, n);
        let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (made_for, block) in [(k, k), (n, 3 * k), (20, k / 8), (k / 4 + 1, k / 2), (200, 7 * k / 8)] {
            let kernel = Kernel::new(&spec, dx, made_for).unwrap();
            assert_eq!((kernel.taps(), kernel.block), (k, block));
            let mut s = Spectral::new(kernel);
            let mut got = vec![0.0; n];
            s.generate(9, 2, &mut got);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-12 * scale, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn kernel_energy_is_the_band_variance() {
        for (w, band, dx) in [(2.0, (0.05, 10.0), 0.05), (1.5, (0.2, 3.0), 0.1), (3.0, (0.011, 2.83), 0.02)] {
            let spec = IsoSpectrum::new(1e-4, w, band).unwrap();
            let k = kernel_len(band.0, dx).unwrap();
            let h = kernel_taps(&spec, k, dx);
            let energy: f64 = h.iter().map(|v| v * v).sum();
            assert!((energy / spec.variance() - 1.0).abs() < 1e-12, "w={w}: {energy} vs {}", spec.variance());
        }
    }

    /// The exact PSD of the synthesis filter, 2 dx |Ĥ(n)|², evaluated on a fine grid by a
    /// zero-padded FFT of the taps, averaged per octave against the target's octave mean.
    #[test]
    fn filter_psd_matches_target_per_octave() {
        // n_min sweeps through a kernel-grid cell: the leak below n_min depends on where
        // the edge falls; its worst case at K >= 8/(n_min dx) is ~4 % (see module docs).
        for n_min in [0.05, 0.06, 0.07, 0.08, 0.09] {
            let spec = IsoSpectrum::new(256e-6, 2.0, (n_min, 10.0)).unwrap();
            let dx = 0.05;
            let k = kernel_len(n_min, dx).unwrap();
            let h = kernel_taps(&spec, k, dx);
            let fine = 16 * k;
            let mut planner = RealFftPlanner::<f64>::new();
            let r2c = planner.plan_fft_forward(fine);
            let mut padded = vec![0.0; fine];
            padded[..k].copy_from_slice(&h);
            let mut spectrum = r2c.make_output_vec();
            r2c.process(&mut padded, &mut spectrum).unwrap();
            let dn = 1.0 / (fine as f64 * dx);
            let mut lo = n_min;
            while lo * 2.0 <= 10.0 * (1.0 + 1e-12) {
                let (mut sum, mut count) = (0.0, 0);
                for (i, c) in spectrum.iter().enumerate() {
                    let n = i as f64 * dn;
                    if n >= lo && n < 2.0 * lo {
                        sum += 2.0 * dx * c.norm_sqr();
                        count += 1;
                    }
                }
                let mean_psd = sum / count as f64;
                let target = spec.integral(lo, 2.0 * lo) / lo;
                assert!(
                    (mean_psd / target - 1.0).abs() < 0.05,
                    "n_min {n_min}, octave {lo}: {mean_psd} vs {target}"
                );
                lo *= 2.0;
            }
        }
    }

    /// Max |Ĝ(f)/m − 1| over [0, f_c/4] and max |Ĝ(f)/m| over [3 f_c/4, m f_c/2] of the
    /// interpolation filter, f_c the coarse rate (a zero-padded FFT of its taps).
    fn interpolator_response(m: usize) -> (f64, f64) {
        let g = Interpolator::new(m).impulse_response();
        let fine = 1 << 16;
        let mut planner = RealFftPlanner::<f64>::new();
        let r2c = planner.plan_fft_forward(fine);
        let mut padded = vec![0.0; fine];
        padded[..g.len()].copy_from_slice(&g);
        let mut spectrum = r2c.make_output_vec();
        r2c.process(&mut padded, &mut spectrum).unwrap();
        let (mut ripple, mut leak) = (0.0f64, 0.0f64);
        for (i, c) in spectrum.iter().enumerate() {
            let f = i as f64 * m as f64 / fine as f64; // in units of the coarse rate
            let gain = c.norm() / m as f64;
            if f <= 0.25 {
                ripple = ripple.max((gain - 1.0).abs());
            } else if f >= 0.75 {
                leak = leak.max(gain);
            }
        }
        (ripple, leak)
    }

    #[test]
    fn upsampling_factor_follows_the_band_end() {
        assert_eq!(upsampling_factor(10.0, 0.05), 1);
        assert_eq!(upsampling_factor(10.0, 0.025), 1);
        assert_eq!(upsampling_factor(10.0, 0.0125), 2); // 1/(4·10·0.0125) = 2 to rounding
        assert_eq!(upsampling_factor(10.0, 0.003), 8);
        assert_eq!(upsampling_factor(10.0, 0.0025), 10);
        assert_eq!(upsampling_factor(10.0, 1e-12), MAX_FACTOR);
        // the coarse rate keeps >= 4 samples per shortest wave
        for dx in [0.0125, 0.01, 0.003, 0.0025, 0.001] {
            let m = upsampling_factor(10.0, dx) as f64;
            assert!(4.0 * 10.0 * m * dx <= 1.0 + 1e-9, "dx {dx}");
        }
    }

    /// The interpolation on level `simd` gives the bits of the one compiled without
    /// dispatch.
    fn interpolation_gives_the_baseline_bits(simd: Simd) {
        for m in [2, 5, 8, 13] {
            let ip = Interpolator::new(m);
            let coarse: Vec<f64> = (0..200).map(|i| (0.37 * i as f64).sin() + 1e-3 * i as f64).collect();
            let steps = coarse.len() - INTERP_TAPS + 1;
            let (mut a, mut b) = (vec![0.0; steps * m], vec![0.0; steps * m]);
            ip.steps_on(simd, &coarse, &mut a);
            ip.steps_here(&coarse, &mut b);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "m = {m} on {simd:?}");
        }
    }

    #[test]
    fn the_dispatched_interpolation_gives_the_baseline_bits() {
        interpolation_gives_the_baseline_bits(Simd::Baseline);
        interpolation_gives_the_baseline_bits(Simd::current());
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn the_avx2_interpolation_gives_the_baseline_bits() {
        let token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        interpolation_gives_the_baseline_bits(Simd::Avx2(token));
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]
    fn the_avx512_interpolation_gives_the_baseline_bits() {
        let token = Avx512Token::detect().expect("the build script found AVX-512 on this CPU");
        interpolation_gives_the_baseline_bits(Simd::Avx512(token));
    }

    #[test]
    fn interpolator_keeps_constants_and_phase_zero_is_the_coarse_sample() {
        for m in [2, 3, 8, 17] {
            let interp = Interpolator::new(m);
            for r in 0..m {
                let sum: f64 = (0..INTERP_TAPS).map(|k| interp.weight(r, k)).sum();
                assert!((sum - 1.0).abs() < 1e-15, "m {m} phase {r}: {sum}");
            }
            // as evaluated (folded): a constant in, the same constant out
            let mut fine = vec![0.0; m];
            interp.step(&[0.7; INTERP_TAPS], &mut fine);
            for (r, y) in fine.iter().enumerate() {
                assert!((y - 0.7).abs() < 1e-15, "m {m} phase {r}: {y}");
            }
            // phase 0 sits on coarse sample T/2 − 1 of its window
            for k in 0..INTERP_TAPS {
                assert_eq!(interp.weight(0, k), if k == INTERP_TAPS / 2 - 1 { 1.0 } else { 0.0 });
            }
            // the filter is symmetric about t = 0 (index T·m/2); its first tap is zero
            let g = interp.impulse_response();
            let c = INTERP_TAPS * m / 2;
            assert_eq!(g[0], 0.0);
            for t in 1..c {
                assert!((g[c + t] - g[c - t]).abs() < 1e-15, "m {m} t {t}");
            }
        }
    }

    #[test]
    fn interpolator_passband_is_flat_and_images_are_suppressed() {
        // passband [0, f_c/4] ⊇ [0, n_max], stopband [3 f_c/4, …] ⊆ [f_c − n_max, …]
        for m in [2, 3, 4, 8, 10, 17, 64] {
            let (ripple, leak) = interpolator_response(m);
            assert!(ripple < 1e-4, "m {m}: passband ripple {ripple:.3e}");
            assert!(leak < 10f64.powf(-80.0 / 20.0), "m {m}: stopband {:.1} dB", 20.0 * leak.log10());
        }
    }

    /// The coarse profile, interpolated by the direct sum over the fine-rate filter.
    fn direct_multirate(spec: &IsoSpectrum, dx: f64, m: usize, seed: u64, run: u64, n: usize) -> Vec<f64> {
        let interp = Interpolator::new(m);
        let nc = interp.coarse_len(n);
        let mut coarse = Spectral::new(Kernel::new(spec, m as f64 * dx, nc).unwrap());
        let mut c = vec![0.0; nc];
        coarse.generate(seed, run, &mut c);
        let g = interp.impulse_response();
        let half = (INTERP_TAPS * m / 2) as i64;
        let shift = ((INTERP_TAPS / 2 - 1) * m) as i64;
        (0..n)
            .map(|j| {
                (0..nc)
                    .filter_map(|i| {
                        let t = j as i64 + shift - (i * m) as i64;
                        (-half..half).contains(&t).then(|| g[(t + half) as usize] * c[i])
                    })
                    .sum()
            })
            .collect()
    }

    #[test]
    fn multirate_equals_direct_interpolation_whatever_the_layout() {
        // lengths that end mid-step and on a step, layouts made for shorter, equal and
        // longer runs, several coarse blocks: the streamed window has no seam
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.5, 10.0)).unwrap();
        let dx = 0.003;
        let m = upsampling_factor(10.0, dx);
        assert_eq!(m, 8);
        let n = 9 * 1024 * m + 5;
        let want = direct_multirate(&spec, dx, m, 4, 1, n);
        let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for made_for in [1, 100, 5000, n, 10 * n] {
            let Synthesis::Multirate(mut s) = Synthesis::new(&spec, dx, made_for).unwrap() else {
                panic!("dx = 3 mm is synthesised coarse");
            };
            for len in [n, n - 5, 37] {
                let mut got = vec![0.0; len];
                s.generate(4, 1, &mut got);
                for (j, (a, b)) in got.iter().zip(&want).enumerate() {
                    assert!((a - b).abs() < 1e-13 * scale, "made for {made_for}, j {j}: {a} vs {b}");
                }
            }
        }
    }

    /// The expected variance of each fine phase r, Σ_k Σ_k' φ_r[k] φ_r[k'] R(k − k'),
    /// with R the autocovariance of the coarse kernel's output.
    fn phase_variances(spec: &IsoSpectrum, dx: f64) -> Vec<f64> {
        let m = upsampling_factor(spec.band().1, dx);
        let coarse_dx = m as f64 * dx;
        let h = kernel_taps(spec, kernel_len(spec.band().0, coarse_dx).unwrap(), coarse_dx);
        let autocov: Vec<f64> =
            (0..INTERP_TAPS).map(|d| h.iter().zip(&h[d..]).map(|(a, b)| a * b).sum()).collect();
        let interp = Interpolator::new(m);
        let phi = |k: usize, r: usize| interp.weight(r, k);
        (0..m)
            .map(|r| {
                let mut v = 0.0;
                for k in 0..INTERP_TAPS {
                    for l in 0..INTERP_TAPS {
                        v += phi(k, r) * phi(l, r) * autocov[k.abs_diff(l)];
                    }
                }
                v
            })
            .collect()
    }

    #[test]
    fn multirate_variance_is_the_band_variance() {
        // exact, from the coarse taps and the filter: every phase of the cyclostationary
        // fine profile has the band's variance to the filter's passband ripple
        for (w, band, dx) in [
            (2.0, (0.05, 10.0), 0.003),
            (2.0, (0.05, 10.0), 0.0025),
            (2.0, (0.5, 5.0), 0.02),
            (3.0, (0.011, 2.83), 0.01),
            (1.5, (0.2, 3.0), 0.004),
            (0.0, (0.1, 10.0), 0.001),
        ] {
            let spec = IsoSpectrum::new(1e-4, w, band).unwrap();
            let m = upsampling_factor(band.1, dx);
            assert!(m >= 2);
            let vars = phase_variances(&spec, dx);
            assert_eq!(vars.len(), m);
            for (r, v) in vars.iter().enumerate() {
                let rel = v / spec.variance() - 1.0;
                assert!(rel.abs() < 1e-3, "w {w}, band {band:?}, dx {dx}, phase {r}: {rel:.3e}");
            }
        }
    }

    /// The fine profile's exact one-sided PSD, 2 dx/m |F̂(n)|², F the combined filter
    /// from the noise to the fine samples (coarse taps upsampled by m, then g), on a
    /// grid of `fine` points.
    fn multirate_psd(spec: &IsoSpectrum, dx: f64, fine: usize) -> (Vec<f64>, f64) {
        let m = upsampling_factor(spec.band().1, dx);
        let coarse_dx = m as f64 * dx;
        let h = kernel_taps(spec, kernel_len(spec.band().0, coarse_dx).unwrap(), coarse_dx);
        let g = Interpolator::new(m).impulse_response();
        let mut combined = vec![0.0; fine];
        for (i, hi) in h.iter().enumerate() {
            for (t, gt) in g.iter().enumerate() {
                combined[i * m + t] += hi * gt;
            }
        }
        let mut planner = RealFftPlanner::<f64>::new();
        let r2c = planner.plan_fft_forward(fine);
        let mut spectrum = r2c.make_output_vec();
        r2c.process(&mut combined, &mut spectrum).unwrap();
        let psd = spectrum.iter().map(|c| 2.0 * dx / m as f64 * c.norm_sqr()).collect();
        (psd, 1.0 / (fine as f64 * dx))
    }

    #[test]
    fn multirate_psd_matches_target_per_octave_and_images_are_suppressed() {
        for (w, band, dx) in
            [(2.0, (0.05, 10.0), 0.003), (3.0, (0.2, 10.0), 0.0125), (1.5, (0.1, 4.0), 0.004)]
        {
            let spec = IsoSpectrum::new(256e-6, w, band).unwrap();
            let m = upsampling_factor(band.1, dx);
            let (psd, dn) = multirate_psd(&spec, dx, 1 << 20);
            let mut lo = band.0;
            while lo * 2.0 <= band.1 * (1.0 + 1e-12) {
                let (mut sum, mut count) = (0.0, 0);
                for (i, p) in psd.iter().enumerate() {
                    let n = i as f64 * dn;
                    if n >= lo && n < 2.0 * lo {
                        sum += p;
                        count += 1;
                    }
                }
                let mean_psd = sum / count as f64;
                let target = spec.integral(lo, 2.0 * lo) / lo;
                assert!((mean_psd / target - 1.0).abs() < 0.05, "w {w}, octave {lo}: {mean_psd} vs {target}");
                lo *= 2.0;
            }
            // the images of the band about multiples of the coarse rate: >= 60 dB below
            // the smallest in-band level G_d(n_max)
            let stop = 1.0 / (m as f64 * dx) - band.1;
            let worst = psd
                .iter()
                .enumerate()
                .filter(|&(i, _)| i as f64 * dn >= stop)
                .map(|(_, p)| *p)
                .fold(0.0, f64::max);
            let floor = spec.psd_at(band.1);
            assert!(worst < 1e-6 * floor, "w {w}: images at {:.1} dB", 10.0 * (worst / floor).log10());
        }
    }

    #[test]
    fn coarse_spacing_is_only_used_when_fine() {
        // m < 2: the direct synthesis at dx, the same numbers as the kernel at dx itself
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.05, 10.0)).unwrap();
        for (dx, n) in [(0.05, 401), (0.025, 5000)] {
            let synth = Synthesis::new(&spec, dx, n).unwrap();
            assert_eq!((synth.factor(), synth.kernel_taps()), (1, kernel_len(0.05, dx).unwrap()));
            let Synthesis::Direct(mut s) = synth else { panic!("dx {dx} is synthesised directly") };
            let mut reference = Spectral::new(Kernel::new(&spec, dx, n).unwrap());
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            s.generate(3, 2, &mut a);
            reference.generate(3, 2, &mut b);
            assert_eq!(a, b);
        }
        let synth = Synthesis::new(&spec, 0.003, 1 << 15).unwrap();
        // the engine's case: 8192 taps at 24 mm instead of 65536 at 3 mm; its 4107
        // coarse samples fit a block of 9K/16 (a transform of 12800, not 15360)
        assert_eq!((synth.factor(), synth.kernel_taps()), (8, 8192));
        let Synthesis::Multirate(ref multirate) = synth else { panic!("dx = 3 mm is synthesised coarse") };
        assert_eq!(multirate.coarse.kernel.block, 9 * 8192 / 16);
        assert_eq!(synthesis_plan(&spec, 0.003).unwrap(), (8192, 8));
    }

    #[test]
    fn kernel_length_limit_is_an_error() {
        let e = kernel_len(1e-9, 1e-3).unwrap_err().to_string();
        assert!(e.contains("dx") && e.contains("n_min"), "{e}");
    }
}
