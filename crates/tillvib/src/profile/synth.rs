//! Spectral synthesis of random profiles (docs/model.md §3): one continuous surface y(x)
//! per (field, seed, run), made by filtering white noise on a coarse grid set by the
//! band alone and interpolating it to any position.
//!
//! # The coarse synthesis
//!
//! The surface is synthesised at the coarse spacing `d_c = 1/(4 n_max)` ([`coarse_spacing`]):
//! four samples per shortest wave of the band, whatever spacing the caller asks for. A
//! coarse sample is `c_k = Σ_{m<K} h_m ε_{k-m}`: a fixed FIR kernel `h` applied to an
//! infinite sequence of independent standard normals `ε` (see [`super::rng`]; chunk c of
//! K normals holds the noise indices [(c−1)K, cK) and is keyed on (seed, run, c)). The
//! coarse profile is a strictly stationary Gaussian sequence — every sample is the same
//! linear combination of i.i.d. noise — with no ends, no period and no seams.
//!
//! The kernel is designed in the frequency domain on the grid `n_k = k/(K d_c)`,
//! k = 0..K/2: each grid point gets the exact integral `P_k` of the target `G_d` over
//! its cell `[n_k - Δn/2, n_k + Δn/2] ∩ band`, and `|H_k|² = K P_k / 2` (`K P_k` at
//! k = 0 and K/2), zero phase, shifted by K/2 to be causal. By Parseval the variance of
//! a coarse sample is `Σ h_m² = Σ P_k = ∫ G_d dn over the band` exactly. `K` is the power
//! of two ≥ 8/(n_min d_c) = 32 n_max/n_min, so the grid puts ≥ 8 cells below 2 n_min and
//! the sharp lower band edge leaks at most ~4 % of the lowest octave below n_min.
//!
//! Why d_c = 1/(4 n_max) and not finer or coarser: the band then ends at a quarter of
//! the coarse rate f_c = 1/d_c, where the interpolation kernel below is flat (its
//! passband [0, f_c/4]), and the band's first images, about f_c, start at
//! f_c − n_max = 3f_c/4, where its stopband starts. A finer grid would only cost more
//! FFT work and a longer kernel (K ∝ 1/d_c); a coarser one would put the images into
//! the transition band.
//!
//! The convolution is evaluated by FFT overlap-save in blocks of B coarse samples with
//! transforms of K + B: for a profile made for at most K coarse samples, B is the
//! smallest of K/8, K/4, K/2, 9K/16, 11K/16, 7K/8, K that holds them (5-smooth FFT
//! sizes), else B = 3K (long and streamed profiles). Block b reads the noise
//! [bB − K, (b+1)B). The noise does not depend on the layout, so two layouts give the
//! same coarse profile up to FFT rounding (~1e-16 relative), and the same layout gives
//! it bit for bit.
//!
//! # Interpolation to any position
//!
//! With u = x/d_c + T/2 − 1 (so that coarse sample T/2 − 1 sits at x = 0 and every
//! x ≥ 0 reads coarse samples of index ≥ 0 only), q = ⌊u⌋ and the phase φ = u − q,
//!
//! `y(x) = Σ_{j<T} W(φ, j) c_{q−T/2+1+j}`, T = [`INTERP_TAPS`] = 12,
//!
//! where the weights are a Kaiser-windowed sinc g(s) = sinc(s)·I₀(β√(1 − (2s/T)²))/I₀(β),
//! |s| < T/2 coarse spacings, β = [`INTERP_BETA`] = 9 (cutoff at f_c/2), evaluated at
//! s = φ + T/2 − 1 − j. They are tabulated at P = [`INTERP_PHASES`] = 256 phases
//! φ = p/P (p = 0..P), each phase divided by its sum so that a constant stays constant,
//! and linearly interpolated between two tabulated phases. The kernel actually used,
//! w(s), is therefore the piecewise-linear function through the normalised table with
//! knots at s = i/P: that function *is* the surface's definition, and everything exact
//! below ([`SampledPsd`]) is computed from it, not from the ideal g. Phase 0 is the
//! coarse sample itself (y(k d_c − (T/2−1) d_c) = c_k exactly).
//!
//! Measured (tests below): the table's linear interpolation departs from the exact
//! normalised windowed sinc by at most 6.7e-6 (absolute, weights of order 1); the
//! kernel's frequency response is flat to 6.1e-5 in amplitude over the passband
//! [0, f_c/4] ⊇ [0, n_max] and at least 86.8 dB down over [3f_c/4, 8 f_c] ⊇ the
//! images; the phase-averaged variance is the band variance to 5e-5 relative, and the
//! variance of a single position departs from the phase average by at most 6.9e-5
//! relative (the cyclostationary ripple; [`SampledPsd::phase_variance`] gives it
//! exactly for a given field).
//!
//! Every reader of the surface — `Surface::generate` at x_i = x₀ + i·dx for any dx,
//! speed or offset — reads this one function: a run's surface is a property of (field,
//! seed, run) alone. Two grids agree at their common positions to rounding (the same
//! arithmetic on the same coarse samples; bit for bit when the coarse layouts are the
//! same, which they are for requests of similar length).
//!
//! # Exactness
//!
//! The surface is Gaussian and cyclostationary with period d_c (each phase is its own
//! fixed combination of the same i.i.d. noise). [`SampledPsd`] gives the exact PSD of
//! the sequence y(i·dx) averaged over the phase (what a run's time average sees when
//! dx/d_c is irrational; for dx/d_c = a/b in lowest terms the run sees b phases only,
//! and its statistics can differ from the phase average by at most the ripple below),
//! and its exact autocovariance at every lag; [`SampledPsd::phase_variance`] the exact
//! range of the variance over the phase (the cyclostationary ripple).
//!
//! # Streaming and bit-identity
//!
//! The coarse profile streams block by block through a window of T − 1 + B coarse
//! samples, so a synthesizer fills any length without allocating. The layout depends
//! only on (field, the reach of the request) and every height is summed in one fixed
//! order (four partial sums, combined pairwise), so results are bit-identical across
//! thread counts, batch sizes and instruction sets on one CPU. (The FFT library picks
//! SIMD code paths by CPU at run time; across CPUs with different SIMD support results
//! agree to rounding.)

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use super::rng::NoiseReader;
use super::spectrum::IsoSpectrum;
use crate::dispatch::{self, Kernel as SimdKernel, Simd};
use crate::error::{Error, Result};
use crate::lanes::{MAX_LANES, Real, each};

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

/// Output blocks for profiles of at most K coarse samples, in sixteenths of K: K/8,
/// K/4, K/2, 9K/16, 11K/16, 7K/8, K (transforms of 9K/8, 5K/4, 3K/2, 25K/16, 27K/16,
/// 15K/8, 2K: 5-smooth; 9K/16 and 11K/16 fill the wide gap after K/2).
const BLOCKS: [usize; 7] = [2, 4, 8, 9, 11, 14, 16];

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

/// Bytes one coarse stream ([`Spectral`]) of a `taps`-tap kernel with output blocks of
/// `block` holds: its noise chunk and the previous block's noise (K each), the
/// transform's input and output (K + B each), its bins and the transform's scratch
/// (counted as as many bins again: realfft's scratch is at most that).
fn stream_bytes(taps: usize, block: usize) -> f64 {
    let size = (taps + block) as f64;
    8.0 * (2.0 * taps as f64 + 2.0 * size) + 2.0 * 16.0 * (size / 2.0 + 1.0)
}

/// Bytes of a kernel's own tables ([`Kernel`]): its spectrum on the K + B grid, kept;
/// while it is made, the taps and their padded copy, and the plans' twiddles (about
/// a spectrum's worth each way).
fn kernel_bytes(taps: usize, block: usize) -> f64 {
    let size = (taps + block) as f64;
    16.0 * (size / 2.0 + 1.0) * 3.0 + 8.0 * (taps as f64 + size)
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
        self.start_at(seed, run, 0, 0);
    }

    /// Starts stream `key` of run `run` of `seed` (0: the run's surface; see
    /// [`NoiseReader::start_keyed`]) at output block `first`: reads the K noise values
    /// before the block. Blocks `first`, `first` + 1, … then follow as from block 0 (the
    /// same noise, the same bits).
    fn start_at(&mut self, seed: u64, run: u64, key: u64, first: usize) {
        let k = self.kernel.taps;
        self.noise.start_keyed(seed, run, key);
        if first == 0 {
            self.noise.read(-(k as i64), &mut self.fft_in[..k]);
        } else {
            // next_block copies a later block's past from here
            self.noise.read((first * self.kernel.block) as i64 - k as i64, &mut self.previous_noise);
        }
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

    /// Fills `out` with the first `out.len()` samples of run `run` of `seed` (the
    /// coarse profile alone, for tests).
    #[cfg(test)]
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

/// Coarse samples each height reads (a multiple of four): the interpolation kernel spans
/// ±T/2 coarse spacings.
pub const INTERP_TAPS: usize = 12;
/// Kaiser window parameter β of the interpolation kernel.
pub const INTERP_BETA: f64 = 9.0;
/// Tabulated phases of the interpolation kernel per coarse spacing; the weights are
/// linear between two of them.
pub const INTERP_PHASES: usize = 256;

/// Coarse samples before the one a height's phase counts from: u = x/d_c + LEAD.
const LEAD: usize = INTERP_TAPS / 2 - 1;

/// The coarse synthesis spacing of a band ending at `n_max`: d_c = 1/(4 n_max), m.
pub fn coarse_spacing(n_max: f64) -> f64 {
    0.25 / n_max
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

/// The Kaiser-windowed sinc prototype g(s) at `s` coarse spacings: cutoff at the coarse
/// Nyquist frequency, window spanning T coarse spacings. Exactly zero at the other
/// integers and outside the window.
fn windowed_sinc(s: f64) -> f64 {
    let half = INTERP_TAPS as f64 / 2.0;
    let x = s / half;
    if x.abs() >= 1.0 || (s != 0.0 && s.fract() == 0.0) {
        return 0.0;
    }
    let sinc = if s == 0.0 {
        1.0
    } else {
        let a = std::f64::consts::PI * s;
        a.sin() / a
    };
    sinc * bessel_i0(INTERP_BETA * (1.0 - x * x).sqrt()) / bessel_i0(INTERP_BETA)
}

/// The normalised weights of tabulated phase p/P: W(p/P, j) = g(p/P + T/2 − 1 − j)
/// divided by their sum.
fn table_row(p: usize) -> [f64; INTERP_TAPS] {
    let phi = p as f64 / INTERP_PHASES as f64;
    let mut w = [0.0; INTERP_TAPS];
    for (j, v) in w.iter_mut().enumerate() {
        *v = windowed_sinc(phi + LEAD as f64 - j as f64);
    }
    // a constant stays constant: every phase sums to one
    let sum: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= sum);
    w
}

/// One tabulated phase p: the weights A_p[j] (j < T), then the steps D_p[j] =
/// A_{p+1}[j] − A_p[j].
#[derive(Debug, Clone, Copy)]
struct Phase {
    groups: [f64; 2 * INTERP_TAPS],
}

impl Phase {
    fn at(&self, j: usize) -> f64 {
        self.groups[j]
    }
    fn slope(&self, j: usize) -> f64 {
        self.groups[INTERP_TAPS + j]
    }
    /// The weights w_j = A_p[j] + a D_p[j] a fraction `a` of a table step past this
    /// phase: the one place they are formed, so every reader of the surface gets the
    /// same bits.
    #[inline(always)]
    fn weights(&self, a: f64) -> [f64; INTERP_TAPS] {
        let (at, slope) = self.groups.split_at(INTERP_TAPS);
        let mut w = [0.0; INTERP_TAPS];
        for ((w, &x), &d) in w.iter_mut().zip(at).zip(slope) {
            *w = x + a * d;
        }
        w
    }
}

/// Four consecutive values from `o` as one pack of four lanes.
#[inline(always)]
fn four<Q: Real>(s: &[f64], o: usize) -> Q {
    Q::load(s.get(o..o + 4).unwrap_or(&[]))
}

/// log2 of [`INTERP_PHASES`].
const PHASE_BITS: u32 = INTERP_PHASES.trailing_zeros();

/// The interpolation kernel as a table of [`INTERP_PHASES`] phases (see module docs).
#[derive(Debug, Clone)]
pub(crate) struct Interpolator {
    phases: Arc<Vec<Phase>>,
}

impl Default for Interpolator {
    fn default() -> Self {
        Self::new()
    }
}

impl Interpolator {
    pub(crate) fn new() -> Interpolator {
        let rows: Vec<[f64; INTERP_TAPS]> = (0..=INTERP_PHASES).map(table_row).collect();
        let phases = rows
            .windows(2)
            .map(|r| {
                let mut groups = [0.0; 2 * INTERP_TAPS];
                for j in 0..INTERP_TAPS {
                    groups[j] = r[0][j];
                    groups[INTERP_TAPS + j] = r[1][j] - r[0][j];
                }
                Phase { groups }
            })
            .collect();
        Interpolator { phases: Arc::new(phases) }
    }

    /// The height at phase p + a (p < P, 0 ≤ a < 1, in table steps) from the T coarse
    /// samples it reads: Σ_j w_j c_j with the weights w_j = A_p[j] + a D_p[j]
    /// ([`Phase::weights`]), summed in four lanes Q (of width four) over the three groups
    /// of four taps, then (l0 + l1) + (l2 + l3): the same bits on every instruction set.
    /// The weights depend only on the position, so runs read at the same positions share
    /// them ([`Surface::generate_lanes`]): twelve products a height per run, not 24.
    #[inline(always)]
    fn height_at<Q: Real>(&self, p: usize, a: f64, c: &[f64; INTERP_TAPS]) -> f64 {
        let Some(row) = self.phases.get(p) else { return 0.0 };
        let w = row.weights(a);
        let s = (four::<Q>(&w, 0) * four::<Q>(c, 0) + four::<Q>(&w, 4) * four::<Q>(c, 4))
            + four::<Q>(&w, 8) * four::<Q>(c, 8);
        let s = s.unpack();
        (s[0] + s[1]) + (s[2] + s[3])
    }

    /// [`Self::height_at`] at phase `frac` ∈ [0, 1).
    #[cfg(test)]
    fn height(&self, frac: f64, c: &[f64; INTERP_TAPS]) -> f64 {
        let t = frac * INTERP_PHASES as f64;
        let p = (t as usize).min(INTERP_PHASES - 1);
        self.height_at::<crate::lanes::Pack<4>>(p, t - p as f64, c)
    }

    /// The weights applied at phase `frac`, W(frac, j), j < T (those the height sums).
    /// For tests.
    #[cfg(test)]
    pub(crate) fn weights(&self, frac: f64) -> [f64; INTERP_TAPS] {
        let t = frac * INTERP_PHASES as f64;
        let p = (t as usize).min(INTERP_PHASES - 1);
        let a = t - p as f64;
        self.phases.get(p).map_or([0.0; INTERP_TAPS], |row| row.weights(a))
    }

    /// The kernel w(s) at its knots s = i/P, i = −(T/2)P ..= (T/2)P, stored at
    /// i + (T/2)P: the weight of coarse sample k in y at u = k + s.
    pub(crate) fn knots(&self) -> Vec<f64> {
        let (p_count, half) = (INTERP_PHASES, INTERP_TAPS / 2);
        let mut w = vec![0.0; INTERP_TAPS * p_count + 1];
        for (p, row) in self.phases.iter().enumerate() {
            for j in 0..INTERP_TAPS {
                // s = p/P + LEAD − j, stored at s·P + half·P ≥ 0
                w[p + (LEAD + half) * p_count - j * p_count] = row.at(j);
            }
        }
        w
    }
}

/// The heights at x₀ + i·dx, i = from.., that the held window of coarse samples covers,
/// as a [`SimdKernel`]: plain `f64` arrays, whose loops LLVM vectorises for the
/// instruction set of each entry point (the lane type is unused). Returns where it
/// stopped.
struct Heights<'a> {
    interp: &'a Interpolator,
    window: &'a [f64],
    base: usize,
    per_metre: f64,
    start: f64,
    dx: f64,
    from: usize,
    out: &'a mut [f64],
}

impl SimdKernel for Heights<'_> {
    type Output = usize;
    #[inline(always)]
    fn run<T: Real>(self) -> usize {
        // the sums are four lanes wide on every instruction set: this one's own lanes
        // where they are four, else plain arrays of four (the same arithmetic)
        if T::WIDTH == 4 { self.heights::<T>() } else { self.heights::<crate::lanes::Pack<4>>() }
    }
}

impl Heights<'_> {
    #[inline(always)]
    fn heights<Q: Real>(self) -> usize {
        // v = u·P, exact (P is a power of two): ⌊v⌋ holds the coarse index q = ⌊u⌋ in its
        // high bits and the phase p in its low ones, a = v − ⌊v⌋ — one conversion each way
        let scale = self.per_metre * INTERP_PHASES as f64;
        let lead = (LEAD * INTERP_PHASES) as f64;
        let first = ((LEAD + self.base) << PHASE_BITS) as i64;
        let (window, out) = (self.window, self.out);
        let mut i = self.from;
        while i < out.len() {
            let v = (self.start + i as f64 * self.dx) * scale + lead;
            // `as` truncates (floors v ≥ 0) and saturates, without a libm call
            let k = v as i64;
            let a = v - k as f64;
            let c = k
                .checked_sub(first)
                .and_then(|o| window.get((o >> PHASE_BITS) as usize..))
                .and_then(|w| w.first_chunk::<INTERP_TAPS>());
            let Some(c) = c else { break };
            out[i] = self.interp.height_at::<Q>((k as usize) & (INTERP_PHASES - 1), a, c);
            i += 1;
        }
        i
    }
}

/// The heights at x₀ + i·dx, i = from..end, of up to [`MAX_LANES`] runs at once, from a
/// window of coarse samples interleaved by lane (sample k of lane l at k·MAX_LANES + l),
/// as a [`SimdKernel`]. Every run reads the same positions, so the phase, the table row
/// and the window offset are found once for all lanes, and each lane performs the
/// operations of [`Interpolator::height_at`] in its order: the bits of
/// [`Surface::generate`], run by run. Returns where it stopped.
struct LaneHeights<'a, O> {
    interp: &'a Interpolator,
    window: &'a [f64],
    base: usize,
    per_metre: f64,
    start: f64,
    dx: f64,
    from: usize,
    lanes: usize,
    outs: &'a mut [O],
}

impl<O: AsRef<[f64]> + AsMut<[f64]>> SimdKernel for LaneHeights<'_, O> {
    type Output = usize;
    #[inline(always)]
    fn run<T: Real>(self) -> usize {
        let scale = self.per_metre * INTERP_PHASES as f64;
        let lead = (LEAD * INTERP_PHASES) as f64;
        let first = ((LEAD + self.base) << PHASE_BITS) as i64;
        let (window, outs, lanes) = (self.window, self.outs, self.lanes);
        let end = outs.first().map_or(0, |o| o.as_ref().len());
        let mut i = self.from;
        while i < end {
            let v = (self.start + i as f64 * self.dx) * scale + lead;
            let k = v as i64;
            let a = v - k as f64;
            let c = k
                .checked_sub(first)
                .and_then(|o| window.get(((o >> PHASE_BITS) as usize) * MAX_LANES..))
                .and_then(|w| w.first_chunk::<{ INTERP_TAPS * MAX_LANES }>());
            let Some(chunk) = c else { break };
            let p = (k as usize) & (INTERP_PHASES - 1);
            match self.interp.phases.get(p) {
                Some(row) => {
                    // the position's weights, once for all lanes
                    let w = row.weights(a);
                    let mut lane = 0;
                    while lane < lanes {
                        // the closure inlined by force: one LLVM leaves out of line loses the kernel's
                        // instruction set, and each lane operation in it is a call
                        let c: [T; INTERP_TAPS] = each(
                            #[inline(always)]
                            |j| T::load(&chunk[j * MAX_LANES + lane..]),
                        );
                        let (s0, s1) = (three(&w, 0, &c), three(&w, 1, &c));
                        let (s2, s3) = (three(&w, 2, &c), three(&w, 3, &c));
                        let h = (s0 + s1) + (s2 + s3);
                        let h = h.unpack();
                        for (l, out) in outs.iter_mut().enumerate().skip(lane).take(T::WIDTH) {
                            out.as_mut()[i] = h[l - lane];
                        }
                        lane += T::WIDTH;
                    }
                }
                None => outs.iter_mut().for_each(|out| out.as_mut()[i] = 0.0),
            }
            i += 1;
        }
        i
    }
}

/// Lane `l` of [`Interpolator::height_at`]'s four-lane sum with the weights `w`:
/// (w_l c_l + w_{4+l} c_{4+l}) + w_{8+l} c_{8+l}.
#[inline(always)]
fn three<T: Real>(w: &[f64; INTERP_TAPS], l: usize, c: &[T; INTERP_TAPS]) -> T {
    (T::splat(w[l]) * c[l] + T::splat(w[4 + l]) * c[4 + l]) + T::splat(w[8 + l]) * c[8 + l]
}

/// A synthesizer of the surface: the coarse profile streamed through a window of
/// T − 1 + B samples and interpolated to the positions asked for.
#[derive(Debug, Clone)]
pub(crate) struct Surface {
    coarse: Spectral,
    interpolator: Interpolator,
    /// 1/d_c = 4 n_max, coarse spacings per metre.
    per_metre: f64,
    n_max: f64,
    window: Vec<f64>,
    /// [`Surface::generate_lanes`]'s coarse streams, one per lane (copies of `coarse`).
    lane_coarse: Vec<Spectral>,
    /// Its window, the lanes' coarse samples interleaved.
    lane_window: Vec<f64>,
}

impl Surface {
    /// The surface of `spec`, laid out for positions up to `reach` m.
    pub(crate) fn new(spec: &IsoSpectrum, reach: f64) -> Result<Surface> {
        let (n_min, n_max) = spec.band();
        let per_metre = 4.0 * n_max;
        let coarse = coarse_len(per_metre, reach);
        // refused before anything is allocated: the kernel's tables and one stream
        let taps = synthesis_plan(spec)?;
        let block = block_among(&BLOCKS, taps, coarse);
        crate::budget::check(
            "band",
            format!("({n_min}, {n_max})"),
            kernel_bytes(taps, block) + Surface::lane_bytes(taps, block, 1),
            &format!(
                "the synthesis kernel of {taps} taps and its coarse stream (raise n_min to shorten the kernel)"
            ),
        )?;
        let kernel = Kernel::new(spec, coarse_spacing(n_max), coarse)?;
        let window = vec![0.0; INTERP_TAPS - 1 + kernel.block];
        Ok(Surface {
            coarse: Spectral::new(kernel),
            interpolator: Interpolator::new(),
            per_metre,
            n_max,
            window,
            lane_coarse: Vec::new(),
            lane_window: Vec::new(),
        })
    }

    pub(crate) fn kernel_taps(&self) -> usize {
        self.coarse.kernel_taps()
    }

    /// Bytes a surface of a `taps`-tap kernel with output blocks of `block` holds in
    /// its streams when it makes `lanes` runs side by side: its own coarse stream and
    /// window, and for more than one lane each lane's stream and their interleaved
    /// window (the kernel's tables are shared by every copy and not counted).
    fn lane_bytes(taps: usize, block: usize, lanes: usize) -> f64 {
        let window = 8.0 * (INTERP_TAPS - 1 + block) as f64;
        let one = stream_bytes(taps, block) + window;
        if lanes > 1 {
            one + lanes as f64 * stream_bytes(taps, block) + MAX_LANES as f64 * window
        } else {
            one
        }
    }

    /// Bytes one copy of this surface holds making `lanes` runs side by side (see
    /// [`Surface::lane_bytes`]): what each thread's copy costs.
    pub(crate) fn bytes(&self, lanes: usize) -> f64 {
        Surface::lane_bytes(self.coarse.kernel.taps, self.coarse.kernel.block, lanes)
    }

    /// d_c, m.
    pub(crate) fn coarse_spacing(&self) -> f64 {
        coarse_spacing(self.n_max)
    }

    /// Fills `out` with y(start + i·dx), i < `out.len()`, of run `run` of `seed`
    /// (`start` ≥ 0 and `dx` > 0, finite: checked by the callers).
    pub(crate) fn generate(&mut self, seed: u64, run: u64, start: f64, dx: f64, out: &mut [f64]) {
        self.generate_keyed(seed, run, 0, start, dx, out);
    }

    /// [`Surface::generate`] of stream `key` of the run (0: its surface; else one of
    /// its surface across the row, [`super::lateral`]). Only the blocks the positions
    /// read are made, so a far `start` costs no more than a near one.
    pub(crate) fn generate_keyed(
        &mut self,
        seed: u64,
        run: u64,
        key: u64,
        start: f64,
        dx: f64,
        out: &mut [f64],
    ) {
        let Some(last) = out.len().checked_sub(1) else { return };
        let reach = start + last as f64 * dx;
        let b = self.coarse.kernel.block;
        let blocks = coarse_len(self.per_metre, reach).div_ceil(b);
        // the block holding the first coarse sample the first position reads
        let v = start * (self.per_metre * INTERP_PHASES as f64) + (LEAD * INTERP_PHASES) as f64;
        let first = (((v as usize) >> PHASE_BITS).saturating_sub(LEAD) / b).min(blocks.saturating_sub(1));
        self.coarse.start_at(seed, run, key, first);
        // the window holds coarse samples [base, base + held)
        let (mut base, mut held, mut block, mut i) = (first * b, 0, first, 0);
        let simd = Simd::current();
        loop {
            let heights = Heights {
                interp: &self.interpolator,
                window: &self.window[..held],
                base,
                per_metre: self.per_metre,
                start,
                dx,
                from: i,
                out,
            };
            i = dispatch::run(simd, heights);
            if i >= out.len() || block >= blocks {
                break;
            }
            // keep what sample i and its successors read, then the next block
            let v = (start + i as f64 * dx) * (self.per_metre * INTERP_PHASES as f64)
                + (LEAD * INTERP_PHASES) as f64;
            let q = (v as usize) >> PHASE_BITS;
            let drop = q.saturating_sub(LEAD + base).min(held);
            self.window.copy_within(drop..held, 0);
            held -= drop;
            base += drop;
            let fresh = self.coarse.next_block(block, block + 1 < blocks);
            self.window[held..held + b].copy_from_slice(fresh);
            held += b;
            block += 1;
        }
        // not reached (the blocks cover the reach): zeros rather than stale heights
        let n = out.len();
        out[i.min(n)..].fill(0.0);
    }
}

impl Surface {
    /// Fills each of `outs` (all of one length) with y(start + i·dx) of run `runs[l]`
    /// of `seed`, up to [`MAX_LANES`] runs at once: the bits of [`Surface::generate`]
    /// run by run, at a fraction of its cost (the positions' phases and table rows are
    /// found once for all runs, and the lanes' weighted sums run side by side).
    pub(crate) fn generate_lanes<O: AsRef<[f64]> + AsMut<[f64]>>(
        &mut self,
        seed: u64,
        runs: &[u64],
        start: f64,
        dx: f64,
        outs: &mut [O],
    ) {
        self.generate_lanes_on(Simd::current(), seed, runs, start, dx, outs);
    }

    /// [`Surface::generate_lanes`] on level `simd`.
    fn generate_lanes_on<O: AsRef<[f64]> + AsMut<[f64]>>(
        &mut self,
        simd: Simd,
        seed: u64,
        runs: &[u64],
        start: f64,
        dx: f64,
        outs: &mut [O],
    ) {
        let lanes = runs.len().min(outs.len()).min(MAX_LANES);
        let (runs, outs) = (&runs[..lanes], &mut outs[..lanes]);
        let Some(last) = outs.first().map_or(0, |o| o.as_ref().len()).checked_sub(1) else { return };
        let reach = start + last as f64 * dx;
        let b = self.coarse.kernel.block;
        let blocks = coarse_len(self.per_metre, reach).div_ceil(b);
        let lane_window = (INTERP_TAPS - 1 + b) * MAX_LANES;
        if self.lane_window.len() != lane_window {
            self.lane_window = vec![0.0; lane_window];
        }
        self.lane_coarse.resize_with(lanes.max(self.lane_coarse.len()), || self.coarse.clone());
        for (coarse, &run) in self.lane_coarse.iter_mut().zip(runs) {
            coarse.start(seed, run);
        }
        let (mut base, mut held, mut block, mut i) = (0, 0, 0, 0);
        loop {
            let heights = LaneHeights {
                interp: &self.interpolator,
                window: &self.lane_window[..held * MAX_LANES],
                base,
                per_metre: self.per_metre,
                start,
                dx,
                from: i,
                lanes,
                outs,
            };
            i = dispatch::run(simd, heights);
            if i > last || block >= blocks {
                break;
            }
            let v = (start + i as f64 * dx) * (self.per_metre * INTERP_PHASES as f64)
                + (LEAD * INTERP_PHASES) as f64;
            let q = (v as usize) >> PHASE_BITS;
            let drop = q.saturating_sub(LEAD + base).min(held);
            self.lane_window.copy_within(drop * MAX_LANES..held * MAX_LANES, 0);
            held -= drop;
            base += drop;
            for (l, coarse) in self.lane_coarse.iter_mut().take(lanes).enumerate() {
                let fresh = coarse.next_block(block, block + 1 < blocks);
                for (k, &y) in fresh.iter().enumerate() {
                    self.lane_window[(held + k) * MAX_LANES + l] = y;
                }
            }
            held += b;
            block += 1;
        }
        for out in outs.iter_mut() {
            let out = out.as_mut();
            let n = out.len();
            out[i.min(n)..].fill(0.0);
        }
    }
}

/// Coarse samples read by positions up to `reach` m (the last one's window end).
fn coarse_len(per_metre: f64, reach: f64) -> usize {
    let v = reach.max(0.0) * (per_metre * INTERP_PHASES as f64) + (LEAD * INTERP_PHASES) as f64;
    ((v as usize) >> PHASE_BITS) + INTERP_TAPS - LEAD
}

/// The kernel length `spec` is synthesised with (at its coarse spacing), or the error
/// that it would be too long.
pub(crate) fn synthesis_plan(spec: &IsoSpectrum) -> Result<usize> {
    let (n_min, n_max) = spec.band();
    let coarse_dx = coarse_spacing(n_max);
    kernel_len(n_min, coarse_dx).map_err(|_| {
        Error::invalid(
            "band",
            format!("({n_min}, {n_max})"),
            format!(
                "spans too many octaves to synthesise: at the coarse spacing {coarse_dx:.3e} m the kernel \
                 needs more than {MAX_KERNEL} taps; raise n_min to >= {:.3e} cycles/m",
                KERNEL_WAVES / (MAX_KERNEL as f64 * coarse_dx)
            ),
        )
    })
}

/// The autocorrelation Σ_i a_i a_{i+d}, d = 0..a.len(), by FFT.
fn autocorrelation(a: &[f64]) -> Vec<f64> {
    let n = (2 * a.len()).next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let r2c = planner.plan_fft_forward(n);
    let c2r = planner.plan_fft_inverse(n);
    let mut padded = vec![0.0; n];
    padded[..a.len()].copy_from_slice(a);
    let mut spectrum = r2c.make_output_vec();
    let _ = r2c.process(&mut padded, &mut spectrum);
    spectrum.iter_mut().for_each(|c| *c = Complex::new(c.norm_sqr() / n as f64, 0.0));
    let mut out = vec![0.0; n];
    let _ = c2r.process(&mut spectrum, &mut out);
    out.truncate(a.len());
    out
}

/// The cubic B-spline B₃(t) (the autocorrelation of the unit hat function).
fn cubic_bspline(t: f64) -> f64 {
    let t = t.abs();
    if t < 1.0 {
        2.0 / 3.0 - t * t + 0.5 * t * t * t
    } else if t < 2.0 {
        (2.0 - t).powi(3) / 6.0
    } else {
        0.0
    }
}

/// Σ_j a_j cos(2π f j), j < a.len(), with the phasor advanced by multiplication and
/// re-anchored every 32 terms (error ~32 ulp of the terms' sum of magnitudes).
fn cosine_sum(a: &[f64], f: f64) -> f64 {
    let theta = 2.0 * std::f64::consts::PI * f;
    let (s1, c1) = theta.sin_cos();
    let mut total = 0.0;
    for (g, chunk) in a.chunks(32).enumerate() {
        let (mut s, mut c) = (theta * (32 * g) as f64).sin_cos();
        for v in chunk {
            total += v * c;
            (c, s) = (c * c1 - s * s1, s * c1 + c * s1);
        }
    }
    total
}

/// The exact second-order statistics of the heights y(i·dx) a synthesizer gives at
/// spacing `dx`, averaged over the interpolation phase (see module docs): their
/// autocovariance at every lag and their one-sided PSD. Built once per (field, dx);
/// [`crate::profile::Field::sampled_psd`] is one evaluation of it.
///
/// Method. With R_c the coarse profile's autocovariance (R_c(j) = Σ_m h_m h_{m+j}, the
/// kernel's own, not the target's: it includes the leakage at the lower band edge) and
/// A(s) = ∫ w(v) w(v + s) dv the kernel's autocorrelation, the phase-averaged covariance
/// of y(x) and y(x + τ) is C(τ) = Σ_j R_c(j) A(τ/d_c + j). The kernel w is piecewise
/// linear on knots 1/P apart, so A(s) = (1/P) Σ_d r_w(d) B₃(sP − d), r_w the knots'
/// discrete autocorrelation and B₃ the cubic B-spline: exact, four terms per lag. C
/// vanishes beyond |τ| ≥ (K + T) d_c, so the sequence's PSD is the finite cosine sum
/// G(n) = 2 dx (C(0) + 2 Σ_{i≥1} C(i·dx) cos(2π n i dx)), 0 ≤ n ≤ 1/(2 dx): the
/// kernel's spectrum, the interpolator's response and the aliasing of every image by
/// the sampling at dx, with no truncation. Its accuracy is that of the arithmetic
/// (~1e-13 relative to G's scale, from the FFTs and the sums).
#[derive(Debug, Clone)]
pub struct SampledPsd {
    dx: f64,
    /// C(i·dx), i = 0.. up to the support.
    autocov: Vec<f64>,
    /// (mean, min, max) of the variance over the phase.
    phase_variance: (f64, f64, f64),
}

impl SampledPsd {
    /// The statistics of `spec`'s surface sampled at `dx` (0 < dx ≤ 1/(2 n_max)).
    pub fn new(spec: &IsoSpectrum, dx: f64) -> Result<SampledPsd> {
        crate::error::positive("dx", dx)?;
        let (n_min, n_max) = spec.band();
        if dx > 0.5 / n_max * (1.0 + 1e-12) {
            return Err(Error::invalid(
                "dx",
                dx,
                format!("must resolve the band: dx <= 1/(2 n_max) = {} m", 0.5 / n_max),
            ));
        }
        let dc = coarse_spacing(n_max);
        let taps = kernel_len(n_min, dc)?;
        let h = kernel_taps(spec, taps, dc);
        let rc = autocorrelation(&h);
        let interp = Interpolator::new();
        let knots = interp.knots();
        let rw = autocorrelation(&knots);
        let p = INTERP_PHASES as f64;
        let span = (INTERP_TAPS * INTERP_PHASES) as i64; // |d| ≤ T·P
        // A(s), s in coarse spacings
        let kernel_autocorr = |s: f64| -> f64 {
            let t = s.abs() * p;
            let d0 = t.floor() as i64;
            let mut a = 0.0;
            for d in d0 - 1..=d0 + 2 {
                if d.unsigned_abs() as i64 <= span {
                    a += rw.get(d.unsigned_abs() as usize).copied().unwrap_or(0.0)
                        * cubic_bspline(t - d as f64);
                }
            }
            a / p
        };
        let support = (taps + INTERP_TAPS) as f64 * dc;
        let lags = (support / dx).ceil() as usize + 1;
        let half_span = INTERP_TAPS as f64;
        let autocov: Vec<f64> = (0..lags)
            .map(|i| {
                let tau = i as f64 * dx / dc;
                // j with |tau + j| < T
                let lo = (-tau - half_span).floor() as i64;
                let hi = (-tau + half_span).ceil() as i64;
                (lo..=hi)
                    .filter_map(|j| {
                        rc.get(j.unsigned_abs() as usize).map(|r| r * kernel_autocorr(tau + j as f64))
                    })
                    .sum()
            })
            .collect();
        // the variance over the phase: w(φ)ᵀ R w(φ), quadratic in the table's a
        let r = |j: usize, l: usize| rc.get(j.abs_diff(l)).copied().unwrap_or(0.0);
        let quad = |x: &[f64; INTERP_TAPS], y: &[f64; INTERP_TAPS]| -> f64 {
            let mut v = 0.0;
            for (j, xj) in x.iter().enumerate() {
                for (l, yl) in y.iter().enumerate() {
                    v += xj * r(j, l) * yl;
                }
            }
            v
        };
        let (mut mean, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
        for ph in interp.phases.iter() {
            let at: [f64; INTERP_TAPS] = std::array::from_fn(|j| ph.at(j));
            let slope: [f64; INTERP_TAPS] = std::array::from_fn(|j| ph.slope(j));
            let (c0, c1, c2) = (quad(&at, &at), 2.0 * quad(&at, &slope), quad(&slope, &slope));
            mean += (c0 + 0.5 * c1 + c2 / 3.0) / p;
            let mut candidates = vec![c0, c0 + c1 + c2];
            if c2 != 0.0 {
                let a = -c1 / (2.0 * c2);
                if (0.0..=1.0).contains(&a) {
                    candidates.push(c0 + a * (c1 + a * c2));
                }
            }
            for v in candidates {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        Ok(SampledPsd { dx, autocov, phase_variance: (mean, lo, hi) })
    }

    /// The spacing, m.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// The phase-averaged autocovariance of the heights at lag `lag` samples, m² (0
    /// beyond the support).
    pub fn autocovariance(&self, lag: usize) -> f64 {
        self.autocov.get(lag).copied().unwrap_or(0.0)
    }

    /// All the nonzero lags C(i·dx), i = 0.., m².
    pub fn autocovariances(&self) -> &[f64] {
        &self.autocov
    }

    /// The exact one-sided PSD at `n` cycles/m, m³ (the convention of
    /// [`IsoSpectrum::psd_at`]), 0 ≤ n ≤ 1/(2 dx); NaN outside.
    pub fn at(&self, n: f64) -> f64 {
        if !(0.0..=0.5 / self.dx * (1.0 + 1e-12)).contains(&n) {
            return f64::NAN;
        }
        let c0 = self.autocov.first().copied().unwrap_or(0.0);
        // Σ_{i≥0} (2 − δ_i0) C_i cos(2π n i dx)
        2.0 * self.dx * (2.0 * cosine_sum(&self.autocov, n * self.dx) - c0)
    }

    /// The variance of a single height over the interpolation phase: (phase average,
    /// smallest, largest), m². The phase average is [`Self::autocovariance`]`(0)` to
    /// rounding; (largest − smallest)/average bounds the cyclostationary ripple.
    pub fn phase_variance(&self) -> (f64, f64, f64) {
        self.phase_variance
    }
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

    /// The bytes a surface's buffers hold, read off the buffers themselves.
    fn held_bytes(s: &Surface) -> f64 {
        let stream = |c: &Spectral| {
            8 * (c.noise.buffer_len() + c.previous_noise.len() + c.fft_in.len() + c.fft_out.len())
                + 16 * (c.bins.len() + c.scratch.len())
        };
        let lanes: usize = s.lane_coarse.iter().map(stream).sum();
        (stream(&s.coarse) + lanes + 8 * (s.window.len() + s.lane_window.len())) as f64
    }

    #[test]
    fn a_surfaces_byte_count_covers_its_buffers_and_not_much_more() {
        // the memory budget is charged Surface::bytes per thread's copy: at least what
        // its buffers hold, one run or a lane group at a time, short runs and long, and
        // within a quarter of it
        for (band, reach) in [((0.05, 10.0), 30.0), ((0.05, 10.0), 2000.0), ((0.002, 5.0), 600.0)] {
            let spec = IsoSpectrum::new(1e-4, 2.0, band).unwrap();
            let mut s = Surface::new(&spec, reach).unwrap();
            let mut one = vec![0.0; (reach / 0.01) as usize];
            s.generate(0, 1, 0.0, 0.01, &mut one);
            let (held, charged) = (held_bytes(&s), s.bytes(1));
            assert!(charged >= held && charged < 1.25 * held, "{band:?} {reach}: {charged} for {held}");
            let runs: Vec<u64> = (0..MAX_LANES as u64).collect();
            let mut outs = vec![vec![0.0; one.len()]; MAX_LANES];
            s.generate_lanes(0, &runs, 0.0, 0.01, &mut outs);
            let (held, charged) = (held_bytes(&s), s.bytes(MAX_LANES));
            assert!(charged >= held && charged < 1.25 * held, "{band:?} {reach} lanes: {charged} for {held}");
        }
    }

    #[test]
    fn kernel_length_limit_is_an_error() {
        let e = kernel_len(1e-9, 1e-3).unwrap_err().to_string();
        assert!(e.contains("dx") && e.contains("n_min"), "{e}");
    }

    /// The exact normalised windowed sinc at phase `phi` (what the table approximates).
    fn exact_weights(phi: f64) -> [f64; INTERP_TAPS] {
        let mut w: [f64; INTERP_TAPS] = std::array::from_fn(|j| windowed_sinc(phi + LEAD as f64 - j as f64));
        let sum: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= sum);
        w
    }

    #[test]
    fn table_keeps_constants_is_symmetric_and_phase_zero_is_the_coarse_sample() {
        let interp = Interpolator::new();
        for k in 0..=4 * INTERP_PHASES {
            let phi = k as f64 / (4 * INTERP_PHASES) as f64 * (1.0 - 1e-15);
            let w = interp.weights(phi);
            let sum: f64 = w.iter().sum();
            assert!((sum - 1.0).abs() < 1e-14, "phase {phi}: {sum}");
            // as evaluated: a constant in, the same constant out
            let y = interp.height(phi, &[0.7; INTERP_TAPS]);
            assert!((y - 0.7).abs() < 1e-14, "phase {phi}: {y}");
            // phase 1 − φ is phase φ reversed
            let m = interp.weights(1.0 - phi);
            if phi > 0.0 {
                for j in 0..INTERP_TAPS {
                    assert!((w[j] - m[INTERP_TAPS - 1 - j]).abs() < 1e-14, "phase {phi}, tap {j}");
                }
            }
        }
        let w0 = interp.weights(0.0);
        for (j, v) in w0.iter().enumerate() {
            assert_eq!(*v, if j == LEAD { 1.0 } else { 0.0 });
        }
        let c: [f64; INTERP_TAPS] = std::array::from_fn(|j| (j as f64).sin());
        assert_eq!(interp.height(0.0, &c), c[LEAD]);
    }

    #[test]
    fn table_interpolation_is_within_its_documented_accuracy() {
        // between tabulated phases the weights are linear: the largest departure from the
        // exact normalised windowed sinc, over many phases (midpoints included)
        let interp = Interpolator::new();
        let mut worst = 0.0f64;
        for k in 0..16 * INTERP_PHASES {
            let phi = (k as f64 + 0.5) / (16 * INTERP_PHASES) as f64;
            let (a, b) = (interp.weights(phi), exact_weights(phi));
            for j in 0..INTERP_TAPS {
                worst = worst.max((a[j] - b[j]).abs());
            }
        }
        eprintln!("table interpolation: max weight error {worst:.3e}");
        assert!(worst < 8e-6, "{worst:e}");
    }

    /// |ŵ(F)| of the kernel actually used at F coarse cycles: ŵ = (1/P) sinc²(F/P)
    /// Σ_i w_i e^{−2πi F s_i} (the piecewise-linear function through the knots).
    fn kernel_response(knots: &[f64], f: f64) -> f64 {
        let p = INTERP_PHASES as f64;
        let centre = knots.len() / 2;
        // symmetric knots: a cosine sum from the centre
        let mut weights = knots[centre..].to_vec();
        weights.iter_mut().skip(1).for_each(|v| *v *= 2.0);
        let d = cosine_sum(&weights, f / p);
        let x = std::f64::consts::PI * f / p;
        let sinc = if x == 0.0 { 1.0 } else { x.sin() / x };
        d / p * sinc * sinc
    }

    #[test]
    fn kernel_passband_is_flat_and_images_are_suppressed() {
        let knots = Interpolator::new().knots();
        let centre = knots.len() / 2;
        for i in 1..centre {
            assert!((knots[centre + i] - knots[centre - i]).abs() < 1e-15, "knot {i}");
        }
        let (mut ripple, mut leak) = (0.0f64, 0.0f64);
        for k in 0..=2000 {
            let f = 0.25 * k as f64 / 2000.0;
            ripple = ripple.max((kernel_response(&knots, f) - 1.0).abs());
        }
        for k in 0..=20000 {
            let f = 0.75 + 7.25 * k as f64 / 20000.0;
            leak = leak.max(kernel_response(&knots, f).abs());
        }
        eprintln!("kernel: passband ripple {ripple:.3e}, stopband {:.1} dB", 20.0 * leak.log10());
        assert!(ripple < 1e-4, "passband ripple {ripple:.3e}");
        assert!(leak < 10f64.powf(-85.0 / 20.0), "stopband {:.1} dB", 20.0 * leak.log10());
    }

    /// The surface by the definition: the coarse profile (a plain overlap-save run made
    /// for its length) and, per height, the exact table weights summed directly.
    fn direct_surface(spec: &IsoSpectrum, seed: u64, run: u64, start: f64, dx: f64, n: usize) -> Vec<f64> {
        let n_max = spec.band().1;
        let per_metre = 4.0 * n_max;
        let nc = coarse_len(per_metre, start + (n - 1) as f64 * dx);
        let mut coarse = Spectral::new(Kernel::new(spec, coarse_spacing(n_max), nc).unwrap());
        let mut c = vec![0.0; nc];
        coarse.generate(seed, run, &mut c);
        let interp = Interpolator::new();
        (0..n)
            .map(|i| {
                let u = (start + i as f64 * dx) * per_metre + LEAD as f64;
                let q = u as usize;
                let w = interp.weights(u - q as f64);
                (0..INTERP_TAPS).map(|j| w[j] * c[q - LEAD + j]).sum()
            })
            .collect()
    }

    #[test]
    fn surface_equals_its_definition_whatever_the_layout_and_spacing() {
        // spacings finer and coarser than d_c = 25 mm, lengths that need one and several
        // coarse blocks, layouts made for shorter, equal and longer reaches: no seam
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.5, 10.0)).unwrap();
        for (dx, n, start) in
            [(0.003, 40_000, 0.0), (0.0071, 3000, 0.37), (0.05, 2500, 0.0), (0.025, 900, 1.0)]
        {
            let want = direct_surface(&spec, 4, 1, start, dx, n);
            let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let reach = start + (n - 1) as f64 * dx;
            for made_for in [0.1, 10.0, reach, 10.0 * reach] {
                let mut s = Surface::new(&spec, made_for).unwrap();
                for len in [n, n - 5, 37] {
                    let mut got = vec![0.0; len];
                    s.generate(4, 1, start, dx, &mut got);
                    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                        assert!(
                            (a - b).abs() < 1e-13 * scale,
                            "dx {dx}, made for {made_for}, i {i}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    /// The heights on level `simd` are the bits of the baseline.
    fn heights_give_the_baseline_bits(simd: Simd) {
        let interp = Interpolator::new();
        let window: Vec<f64> = (0..300).map(|i| (0.37 * i as f64).sin() + 1e-3 * i as f64).collect();
        for dx in [0.003, 0.0071, 0.05] {
            let (mut a, mut b) = (vec![0.0; 1000], vec![0.0; 1000]);
            let run = |simd: Simd, out: &mut [f64]| {
                let h = Heights {
                    interp: &interp,
                    window: &window,
                    base: 0,
                    per_metre: 40.0,
                    start: 0.0,
                    dx,
                    from: 0,
                    out,
                };
                dispatch::run(simd, h)
            };
            let (na, nb) = (run(simd, &mut a), run(Simd::Baseline, &mut b));
            assert_eq!(na, nb);
            assert!(na > 100);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "dx {dx} on {simd:?}");
        }
    }

    #[test]
    fn the_dispatched_heights_and_lanes_give_the_baseline_bits() {
        heights_give_the_baseline_bits(Simd::current());
        lanes_give_each_run_s_bits(Simd::current());
        lanes_give_each_run_s_bits(Simd::Baseline);
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx2), ignore = "this CPU has no AVX2")]
    fn the_avx2_heights_and_lanes_give_the_baseline_bits() {
        let token = Avx2Token::detect().expect("the build script found AVX2 and FMA on this CPU");
        heights_give_the_baseline_bits(Simd::Avx2(token));
        lanes_give_each_run_s_bits(Simd::Avx2(token));
    }

    #[test]
    #[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]
    fn the_avx512_heights_and_lanes_give_the_baseline_bits() {
        let token = Avx512Token::detect().expect("the build script found AVX-512 on this CPU");
        heights_give_the_baseline_bits(Simd::Avx512(token));
        lanes_give_each_run_s_bits(Simd::Avx512(token));
    }

    /// Runs side by side on level `simd` give each run's own bits, for every lane count,
    /// repeated runs, starts and spacings, lengths of one and several coarse blocks.
    fn lanes_give_each_run_s_bits(simd: Simd) {
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.5, 10.0)).unwrap();
        for (dx, n, start) in [(0.003_3, 20_000, 0.0), (0.0071, 3000, 0.37), (0.05, 900, 0.0)] {
            let mut s = Surface::new(&spec, start + n as f64 * dx).unwrap();
            for runs in [&[7u64][..], &[0, 1, 2], &[5, 5, 9, 11, 12], &[0, 1, 2, 3, 4, 5, 6, 7]] {
                let want: Vec<Vec<f64>> = runs
                    .iter()
                    .map(|&r| {
                        let mut one = vec![0.0; n];
                        s.generate(3, r, start, dx, &mut one);
                        one
                    })
                    .collect();
                let mut got = vec![vec![f64::NAN; n]; runs.len()];
                s.generate_lanes_on(simd, 3, runs, start, dx, &mut got);
                for (l, (g, w)) in got.iter().zip(&want).enumerate() {
                    assert!(super::super::same_bits(g, w), "{simd:?}, dx {dx}, runs {runs:?}, lane {l}");
                }
            }
        }
    }

    #[test]
    fn one_surface_at_every_spacing() {
        // the engine's spacings V0·dt at 12 km/h for dt = 2, 1, 0.5, 0.25 ms and at
        // 7.2 km/h for 2 ms: heights at the positions common to two grids are the same
        // numbers (the same arithmetic on the same coarse samples), up to the rounding
        // of the position i·dx itself
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.05, 10.0)).unwrap();
        let v12 = 12.0 / 3.6;
        let reach = 100.0;
        let grid = |dx: f64| {
            let n = (reach / dx) as usize + 1;
            let mut s = Surface::new(&spec, reach).unwrap();
            let mut out = vec![0.0; n];
            s.generate(0, 3, 0.0, dx, &mut out);
            out
        };
        let coarse = grid(v12 * 0.002);
        let scale = coarse.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for halvings in 1..=3 {
            let fine = grid(v12 * 0.002 / f64::from(1 << halvings));
            for (i, a) in coarse.iter().enumerate() {
                // dx/2^k is exact in binary: the common positions are bitwise the same
                assert_eq!(a.to_bits(), fine[i << halvings].to_bits(), "dt = 2/2^{halvings} ms, i {i}");
            }
        }
        // 7.2 km/h, dt = 2 ms: dx = 4 mm; 3 of its steps are 12 mm = 9/5 of 6.67 mm ...
        // common positions x = 12k mm: every 3rd sample at 4 mm, every 9th at 4/3 mm
        // (12 km/h at dt = 0.4 ms)
        let slow = grid(2.0 * 0.002);
        let fast = grid(v12 * 0.0004);
        let mut compared = 0;
        for k in 0..slow.len() / 3 {
            let (a, b) = (slow[3 * k], fast[9 * k]);
            assert!((a - b).abs() <= 1e-12 * scale, "x = {} m: {a} vs {b}", 0.012 * k as f64);
            compared += 1;
        }
        assert!(compared > 8000);
    }

    /// The PSD by the other route: G(n) = 2 d_c Σ_p s_c(F_p) |ŵ(F_p)|², F_p = (n + p/dx)·d_c,
    /// s_c(F) = |Σ h_m e^{−2πiFm}|² (the coarse kernel's spectrum) and ŵ the kernel's
    /// response, aliases with |F_p| ≤ `cut`.
    fn alias_sum_psd(spec: &IsoSpectrum, dx: f64, n: f64, cut: f64) -> f64 {
        let (n_min, n_max) = spec.band();
        let dc = coarse_spacing(n_max);
        let h = kernel_taps(spec, kernel_len(n_min, dc).unwrap(), dc);
        let rc = autocorrelation(&h);
        let mut weights = rc.clone();
        weights.iter_mut().skip(1).for_each(|v| *v *= 2.0);
        let knots = Interpolator::new().knots();
        let step = dc / dx;
        let p_max = ((cut + n * dc) / step).ceil() as i64;
        (-p_max..=p_max)
            .map(|p| n * dc + p as f64 * step)
            .filter(|f| f.abs() <= cut)
            .map(|f| 2.0 * dc * cosine_sum(&weights, f) * kernel_response(&knots, f).powi(2))
            .sum()
    }

    #[test]
    fn sampled_psd_is_the_alias_sum_of_kernel_and_interpolator() {
        // two independent derivations: the cosine series of the exact autocovariance
        // (time domain, B-spline autocorrelation of the kernel) and the frequency-domain
        // sum over the images, truncated at |F| <= 16 coarse cycles
        let spec = IsoSpectrum::new(256e-6, 2.0, (0.5, 5.0)).unwrap();
        for dx in [0.1, 0.0173, 0.0071] {
            let sp = SampledPsd::new(&spec, dx).unwrap();
            let top = spec.psd_at(0.5);
            for n in [0.0, 0.3, 0.5, 0.77, 1.3, 2.9, 4.99, 5.2, 7.0, 0.5 / dx - 0.01, 0.5 / dx] {
                if n > 0.5 / dx {
                    continue;
                }
                let (a, b) = (sp.at(n), alias_sum_psd(&spec, dx, n, 16.0));
                assert!((a - b).abs() < 1e-9 * top, "dx {dx}, n {n}: {a:e} vs {b:e}");
            }
        }
    }

    #[test]
    fn sampled_variance_and_its_phase_range() {
        // the phase average from the table (a quadratic per tabulated segment) is the
        // autocovariance at lag 0 (B-spline route); both are the band variance to the
        // passband ripple, and the phase range bounds the cyclostationary ripple
        for (w, band) in [(2.0, (0.05, 10.0)), (2.0, (0.5, 5.0)), (3.0, (0.011, 2.83)), (1.5, (0.2, 3.0))] {
            let spec = IsoSpectrum::new(1e-4, w, band).unwrap();
            let sp = SampledPsd::new(&spec, 0.5 / band.1).unwrap();
            let (mean, lo, hi) = sp.phase_variance();
            let var = spec.variance();
            assert!(
                (mean / sp.autocovariance(0) - 1.0).abs() < 1e-12,
                "{band:?}: {mean} vs {}",
                sp.autocovariance(0)
            );
            eprintln!(
                "w {w} band {band:?}: mean/var - 1 = {:.2e}, ripple [{:.2e}, {:.2e}]",
                mean / var - 1.0,
                lo / mean - 1.0,
                hi / mean - 1.0
            );
            assert!((mean / var - 1.0).abs() < 1e-4, "{band:?}");
            assert!(lo / mean > 1.0 - 1e-4 && hi / mean < 1.0 + 1e-4, "{band:?}: [{lo}, {hi}] vs {mean}");
        }
    }

    #[test]
    fn sampled_psd_matches_target_per_octave_and_images_are_suppressed() {
        for (w, band, dx) in
            [(2.0, (0.05, 10.0), 0.0066), (3.0, (0.2, 10.0), 0.0125), (1.5, (0.1, 4.0), 0.11)]
        {
            let spec = IsoSpectrum::new(256e-6, w, band).unwrap();
            let sp = SampledPsd::new(&spec, dx).unwrap();
            let mut lo = band.0;
            while lo * 2.0 <= band.1 * (1.0 + 1e-12) {
                let points = 4000;
                let mean: f64 =
                    (0..points).map(|k| sp.at(lo * (1.0 + (k as f64 + 0.5) / points as f64))).sum::<f64>()
                        / points as f64;
                let target = spec.integral(lo, 2.0 * lo) / lo;
                assert!((mean / target - 1.0).abs() < 0.05, "w {w}, octave {lo}: {mean} vs {target}");
                lo *= 2.0;
            }
            // the images of the band about multiples of the coarse rate 1/d_c, from
            // 1/d_c − n_max on (where the kernel's stopband starts): >= 60 dB below
            // G_d(n_max); for dx > d_c/2 they fold back into the band itself
            let floor = spec.psd_at(band.1);
            let nyquist = 0.5 / dx;
            let stop = 1.0 / coarse_spacing(band.1) - band.1;
            if stop < nyquist {
                for k in 0..=500 {
                    let n = stop + (nyquist - stop) * k as f64 / 500.0;
                    let g = sp.at(n);
                    assert!(g < 1e-6 * floor, "w {w}, n {n}: {:.1} dB", 10.0 * (g / floor).log10());
                }
            }
        }
    }

    #[test]
    fn surface_autocovariance_matches_the_exact_one() {
        // many runs, the mean over positions of y_i y_{i+j} per run: its mean over runs
        // within 3 standard errors of the exact phase-averaged autocovariance
        let spec = IsoSpectrum::new(1e-4, 2.0, (0.5, 5.0)).unwrap();
        let dx = 0.0173; // dx/d_c irrational enough: the phases equidistribute
        let sp = SampledPsd::new(&spec, dx).unwrap();
        let n = 3000;
        let lags = [0usize, 1, 3, 10, 40];
        let runs = 300;
        let mut s = Surface::new(&spec, n as f64 * dx).unwrap();
        let mut y = vec![0.0; n + 40];
        let mut per_run = vec![Vec::with_capacity(runs); lags.len()];
        for run in 0..runs as u64 {
            s.generate(7, run, 0.0, dx, &mut y);
            for (k, &lag) in lags.iter().enumerate() {
                let m: f64 = (0..n).map(|i| y[i] * y[i + lag]).sum::<f64>() / n as f64;
                per_run[k].push(m);
            }
        }
        for (k, &lag) in lags.iter().enumerate() {
            let v = &per_run[k];
            let mean = v.iter().sum::<f64>() / runs as f64;
            let sd = (v.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (runs - 1) as f64).sqrt();
            let se = sd / (runs as f64).sqrt();
            let want = sp.autocovariance(lag);
            assert!((mean - want).abs() < 3.0 * se, "lag {lag}: {mean:e} vs {want:e} (se {se:e})");
        }
    }
}
