//! The exact second-order statistics of a synthetic profile as the engine reads it, for
//! the expectations of docs/model.md §4.9: the autocovariance of the height sequence
//! y_i = y(i·dx), averaged over the interpolation phase, and its phase ripple. Both are
//! [`SampledPsd`]'s (the synthesis's own statistics: the kernel's exact autocovariance
//! and the interpolator's exact autocorrelation, see [`super::synth`]); this module
//! reads them out as the expectation and importance-sampling code needs them.

use super::spectrum::IsoSpectrum;
use super::synth::SampledPsd;
use crate::error::Result;

/// R(l), l = 0..=`max_lag`, of `spec`'s surface sampled at `dx` (zero beyond its
/// support), m².
pub(crate) fn sampled_autocovariance(spec: &IsoSpectrum, dx: f64, max_lag: usize) -> Result<Vec<f64>> {
    let s = SampledPsd::new(spec, dx)?;
    Ok((0..=max_lag).map(|l| s.autocovariance(l)).collect())
}

/// The largest relative departure of one position's variance from the phase average,
/// max(|largest − mean|, |mean − smallest|)/mean, of `spec`'s surface at `dx`.
pub(crate) fn phase_ripple(spec: &IsoSpectrum, dx: f64) -> Result<f64> {
    let (mean, lo, hi) = SampledPsd::new(spec, dx)?.phase_variance();
    Ok((hi - mean).abs().max((mean - lo).abs()) / mean)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::spectrum::IsoClass;
    use crate::profile::{DEFAULT_BAND, Field};

    #[test]
    fn sample_autocovariance_of_synthesised_profiles_matches() {
        // many independent runs: the sample autocovariance at a few lags within 4
        // standard errors (from the per-run means) of the exact one
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let spec = IsoSpectrum::new(IsoClass::C.gd0(), 2.0, DEFAULT_BAND).unwrap();
        let dx = 6.7e-3;
        let lags = [0usize, 3, 10, 40, 150];
        let exact = sampled_autocovariance(&spec, dx, 150).unwrap();
        let runs = 400u64;
        let n = 4000;
        let mut per_run = vec![Vec::new(); lags.len()];
        for run in 0..runs {
            let y = field.sample((n - 1) as f64 * dx, dx, 11, run).unwrap();
            for (i, &l) in lags.iter().enumerate() {
                let starts: Vec<usize> = (0..n - 200).step_by(487).collect();
                let m = starts.iter().map(|&s| y[s] * y[s + l]).sum::<f64>() / starts.len() as f64;
                per_run[i].push(m);
            }
        }
        for (i, &l) in lags.iter().enumerate() {
            let p = &per_run[i];
            let mean = p.iter().sum::<f64>() / p.len() as f64;
            let var = p.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (p.len() - 1) as f64;
            let se = (var / p.len() as f64).sqrt();
            assert!((mean - exact[l]).abs() < 4.0 * se, "lag {l}: sample {mean} ± {se}, exact {}", exact[l]);
        }
    }

    #[test]
    fn the_ripple_is_small_and_the_variance_is_the_band_variance() {
        let spec = IsoSpectrum::new(IsoClass::C.gd0(), 2.0, DEFAULT_BAND).unwrap();
        for dx in [3.3e-3, 6.7e-3, 2.0e-2] {
            let ripple = phase_ripple(&spec, dx).unwrap();
            assert!((0.0..1e-4).contains(&ripple), "dx {dx}: ripple {ripple}");
            let r0 = sampled_autocovariance(&spec, dx, 0).unwrap()[0];
            let band = spec.integral(0.0, f64::INFINITY);
            assert!((r0 / band - 1.0).abs() < 1e-3, "dx {dx}: {r0} vs {band}");
        }
    }
}
