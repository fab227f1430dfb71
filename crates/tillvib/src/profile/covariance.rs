//! The exact second-order statistics of a synthetic profile as the engine reads it
//! (docs/model.md §4.9): the autocovariance of the height sequence y_i = y(i·dx) that
//! [`super::synth`] produces, from the synthesis kernel and the interpolation filter
//! themselves — not from the target spectrum G_d they approximate.
//!
//! - Direct synthesis (m = 1): y = h ∗ ε with ε i.i.d. standard normal, so
//!   R(l) = Σ_i h_i h_{i+l}, exactly, for every sample (the sequence is stationary).
//! - Coarse synthesis and interpolation by m ≥ 2: y_j = Σ_q g(j + a − q·m) c_q, with c
//!   the coarse FIR profile (autocovariance R_c) and g the interpolation filter as one
//!   fine-rate impulse response (a = (T/2 − 1)·m). The sequence is cyclostationary
//!   with period m; averaged over the phase j mod m its autocovariance is
//!   R(l) = (1/m) Σ_d R_c(d) ρ_g(l − d·m), ρ_g the autocorrelation of g (each t = j + a −
//!   q·m is met exactly once as j runs over a period and q over ℤ). A run's time
//!   average sees this phase average: the engine reads one sample per step, so the
//!   phase of step n is n mod m and a run's counted samples cover the phases equally
//!   up to one incomplete period.
//!
//! Both are exact up to floating-point rounding of the FFT correlations (absolute
//! error ~1e-16·R(0)).

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;

use super::spectrum::IsoSpectrum;
use super::synth::{INTERP_TAPS, interpolation_phase, kernel_taps, synthesis_plan};
use crate::error::Result;

/// Σ_i a_i a_{i+l} for l = 0..=`max_lag` (zero beyond the support), by FFT.
pub(crate) fn autocorrelation(a: &[f64], max_lag: usize) -> Vec<f64> {
    let mut out = vec![0.0; max_lag + 1];
    if a.is_empty() {
        return out;
    }
    let lags = max_lag.min(a.len() - 1);
    let size = (a.len() + lags + 1).next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let r2c = planner.plan_fft_forward(size);
    let c2r = planner.plan_fft_inverse(size);
    let mut buf = vec![0.0; size];
    buf[..a.len()].copy_from_slice(a);
    let mut spec = r2c.make_output_vec();
    // lengths are those of the plans: the transforms cannot fail
    let _ = r2c.process(&mut buf, &mut spec);
    spec.iter_mut().for_each(|c| *c = Complex::new(c.norm_sqr(), 0.0));
    let _ = c2r.process(&mut spec, &mut buf);
    let norm = 1.0 / size as f64;
    for (o, b) in out.iter_mut().zip(&buf).take(lags + 1) {
        *o = b * norm;
    }
    out
}

/// The interpolation filter by `m` as one fine-rate impulse response g (T·m taps).
fn interpolation_response(m: usize) -> Vec<f64> {
    let taps = INTERP_TAPS;
    let mut g = vec![0.0; taps * m];
    for r in 0..m {
        let phase = interpolation_phase(m, r);
        for (k, w) in phase.iter().enumerate() {
            g[r + m * (taps / 2 - 1) + m * taps / 2 - m * k] = *w;
        }
    }
    g
}

/// The phase-averaged autocovariance R(l), l = 0..=`max_lag`, of the heights that a
/// field of spectrum `spec` is synthesised as at spacing `dx` (see the module docs).
pub(crate) fn sampled_autocovariance(spec: &IsoSpectrum, dx: f64, max_lag: usize) -> Result<Vec<f64>> {
    let (taps, m) = synthesis_plan(spec, dx)?;
    let h = kernel_taps(spec, taps, m as f64 * dx);
    if m == 1 {
        return Ok(autocorrelation(&h, max_lag));
    }
    let g = interpolation_response(m);
    let rho_g = autocorrelation(&g, g.len());
    let coarse = autocorrelation(&h, max_lag / m + INTERP_TAPS + 2);
    let at = |v: &[f64], i: i64| v.get(i.unsigned_abs() as usize).copied().unwrap_or(0.0);
    let (m_i, span) = (m as i64, (INTERP_TAPS * m) as i64);
    Ok((0..=max_lag as i64)
        .map(|l| {
            // ρ_g(l − d·m) ≠ 0 only for |l − d·m| < T·m
            let (lo, hi) = ((l - span).div_euclid(m_i), (l + span).div_euclid(m_i) + 1);
            (lo..=hi).map(|d| at(&coarse, d) * at(&rho_g, l - d * m_i)).sum::<f64>() / m as f64
        })
        .collect())
}

/// The largest relative departure of a single phase's variance from the phase
/// average, max_r |Var(y_{q·m+r}) / R(0) − 1| (0 for a direct synthesis): the
/// cyclostationary ripple of the sequence at `dx`.
pub(crate) fn phase_ripple(spec: &IsoSpectrum, dx: f64) -> Result<f64> {
    let (taps, m) = synthesis_plan(spec, dx)?;
    if m == 1 {
        return Ok(0.0);
    }
    let h = kernel_taps(spec, taps, m as f64 * dx);
    let rc = autocorrelation(&h, INTERP_TAPS);
    let variances: Vec<f64> = (0..m)
        .map(|r| {
            let phi = interpolation_phase(m, r);
            let mut v = 0.0;
            for (k, a) in phi.iter().enumerate() {
                for (l, b) in phi.iter().enumerate() {
                    v += a * b * rc[k.abs_diff(l)];
                }
            }
            v
        })
        .collect();
    let mean = variances.iter().sum::<f64>() / m as f64;
    Ok(variances.iter().map(|v| (v / mean - 1.0).abs()).fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::spectrum::IsoClass;
    use crate::profile::{DEFAULT_BAND, Field};

    fn class_c(band: (f64, f64)) -> IsoSpectrum {
        IsoSpectrum::new(IsoClass::C.gd0(), 2.0, band).unwrap()
    }

    #[test]
    fn autocorrelation_equals_the_direct_sum() {
        let a: Vec<f64> = (0..37).map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0).collect();
        let r = autocorrelation(&a, 50);
        for (l, &v) in r.iter().enumerate() {
            let direct: f64 = a.iter().zip(a.iter().skip(l)).map(|(x, y)| x * y).sum();
            assert!((v - direct).abs() < 1e-12, "lag {l}: {v} vs {direct}");
        }
    }

    /// The phase average by its definition: (1/m) Σ_r Cov(y_r, y_{r+l}), each covariance
    /// from the phases' weights and the coarse autocovariance — an independent route to
    /// the ρ_g formula.
    fn by_definition(spec: &IsoSpectrum, dx: f64, lag: usize) -> f64 {
        let (taps, m) = synthesis_plan(spec, dx).unwrap();
        let h = kernel_taps(spec, taps, m as f64 * dx);
        let rc = autocorrelation(&h, lag / m + 2 * INTERP_TAPS);
        let mut sum = 0.0;
        for r in 0..m {
            let (q2, r2) = ((r + lag) / m, (r + lag) % m);
            let (a, b) = (interpolation_phase(m, r), interpolation_phase(m, r2));
            for (k, wa) in a.iter().enumerate() {
                for (l, wb) in b.iter().enumerate() {
                    let d = (q2 + l) as i64 - k as i64;
                    sum += wa * wb * rc.get(d.unsigned_abs() as usize).copied().unwrap_or(0.0);
                }
            }
        }
        sum / m as f64
    }

    #[test]
    fn the_phase_average_equals_its_definition() {
        let spec = class_c(DEFAULT_BAND);
        for dx in [3.3e-3, 6.7e-3, 1.2e-2] {
            let r = sampled_autocovariance(&spec, dx, 300).unwrap();
            for lag in [0usize, 1, 2, 5, 17, 64, 299] {
                let want = by_definition(&spec, dx, lag);
                assert!((r[lag] - want).abs() < 1e-12 * r[0], "dx {dx} lag {lag}: {} vs {want}", r[lag]);
            }
        }
    }

    #[test]
    fn the_variance_is_the_band_variance_to_the_ripple() {
        // R(0) is Σ h² = ∫ G_d over the band exactly for the direct synthesis, and the
        // phase average of the interpolated variances (passband ripple ~1e-4) else
        for dx in [3.3e-3, 2.0e-2, 4.0e-2] {
            let spec = class_c(DEFAULT_BAND);
            let band = spec.integral(0.0, f64::INFINITY);
            let r = sampled_autocovariance(&spec, dx, 0).unwrap();
            assert!((r[0] / band - 1.0).abs() < 1e-3, "dx {dx}: {} vs {band}", r[0]);
        }
    }

    #[test]
    fn sample_autocovariance_of_synthesised_profiles_matches() {
        // many independent runs: the sample autocovariance at a few lags within 4
        // standard errors of the exact one (sample lags far apart in the run)
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let spec = class_c(DEFAULT_BAND);
        let dx = 6.7e-3;
        let lags = [0usize, 3, 10, 40, 150];
        let exact = sampled_autocovariance(&spec, dx, 150).unwrap();
        let runs = 400u64;
        let n = 4000;
        let mut products = vec![Vec::new(); lags.len()];
        for run in 0..runs {
            let y = field.sample((n - 1) as f64 * dx, dx, 11, run).unwrap();
            // positions spread over the run and over the phases
            for start in (0..n - 200).step_by(487) {
                for (i, &l) in lags.iter().enumerate() {
                    products[i].push(y[start] * y[start + l]);
                }
            }
        }
        for (i, &l) in lags.iter().enumerate() {
            let p = &products[i];
            let mean = p.iter().sum::<f64>() / p.len() as f64;
            let var = p.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (p.len() - 1) as f64;
            // products within one run are correlated: 9 positions per run; the standard
            // error from the per-run means instead
            let per_run: Vec<f64> =
                p.chunks(p.len() / runs as usize).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
            let m2 = per_run.iter().sum::<f64>() / per_run.len() as f64;
            let se = (per_run.iter().map(|v| (v - m2).powi(2)).sum::<f64>()
                / (per_run.len() - 1) as f64
                / per_run.len() as f64)
                .sqrt()
                .max((var / p.len() as f64).sqrt());
            assert!((mean - exact[l]).abs() < 4.0 * se, "lag {l}: sample {mean} ± {se}, exact {}", exact[l]);
        }
    }
}
