//! Time step and warm-up (docs/model.md §2.5): defaults from the linear model's modes and the
//! profile's band, and the checks that refuse a step too coarse for RK4 or for the
//! profile.

use nalgebra::DMatrix;

use crate::{Error, Result};

/// Default number of steps per period of the fastest mode.
pub const STEPS_PER_FASTEST_PERIOD: f64 = 40.0;
/// Default number of profile samples per shortest wavelength of the band.
pub const SAMPLES_PER_SHORTEST_WAVE: f64 = 4.0;
/// Default warm-up in time constants 1/(ζω_n) = 1/(−Re λ) of the slowest-decaying mode:
/// e^(−5) < 1 % of the start transient is left when the statistics begin.
pub const WARMUP_TIME_CONSTANTS: f64 = 5.0;

/// The decay rates and speed of the linear model: slowest −Re λ and largest |λ|, 1/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeRates {
    /// Smallest −Re λ over the eigenvalues of the state matrix (slowest decay).
    pub slowest_decay: f64,
    /// Largest |λ| (fastest mode).
    pub fastest: f64,
}

impl ModeRates {
    /// From the first-order state matrix A of the linear model.
    pub fn of(a: &DMatrix<f64>) -> Result<ModeRates> {
        let eig = a.clone().complex_eigenvalues();
        let slowest_decay = eig.iter().map(|l| -l.re).fold(f64::INFINITY, f64::min);
        let fastest = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
        if slowest_decay.is_nan() || slowest_decay <= 0.0 || !fastest.is_finite() {
            return Err(Error::StaticallyUnstable {
                detail: format!(
                    "the linearised implement has an eigenvalue with real part {:.3e} 1/s ≥ 0: \
                     a motion that does not decay, so no warm-up can reach steady state",
                    -slowest_decay
                ),
            });
        }
        Ok(ModeRates { slowest_decay, fastest })
    }

    /// Default warm-up, s.
    pub fn default_warmup(&self) -> f64 {
        WARMUP_TIME_CONSTANTS / self.slowest_decay
    }
}

/// Time scale τ of a landing's sub-steps (docs/model.md §4.2): a step in which a roller
/// lands is integrated again as m = ⌈τ/dt⌉ sub-steps (between 2 and
/// [`LANDING_SUBSTEPS_MAX`]), so the force's jump at landing costs an error
/// O(dt/m) = O(dt²/τ) per landing instead of O(dt): second order overall.
pub const LANDING_SUBSTEP_SCALE: f64 = 0.016;
/// At most this many sub-steps in a landing's step.
pub const LANDING_SUBSTEPS_MAX: usize = 256;

/// The number of sub-steps of a landing's step at step `dt` (> 0).
pub fn landing_substeps(dt: f64) -> usize {
    let m = (LANDING_SUBSTEP_SCALE / dt).ceil();
    if m.is_finite() { (m as usize).clamp(2, LANDING_SUBSTEPS_MAX) } else { LANDING_SUBSTEPS_MAX }
}

/// Largest step whose profile spacing V₀·dt still resolves the band's shortest
/// wavelength 1/n_max (Nyquist: two samples per wave).
pub fn profile_limit(speed: f64, n_max: f64) -> f64 {
    1.0 / (2.0 * n_max * speed)
}

/// Rounds down to 1, 2 or 5 × 10^k.
pub fn round_down_125(x: f64) -> f64 {
    let e = x.log10().floor();
    let base = 10f64.powf(e);
    let m = x / base;
    let lead = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    lead * base
}

/// Default step: 40 steps per period of the fastest mode and 4 samples per shortest
/// profile wavelength, rounded down to 1-2-5 × 10^k s.
pub fn default_dt(rates: &ModeRates, speed: f64, n_max: f64) -> f64 {
    let mode = 2.0 * std::f64::consts::PI / (STEPS_PER_FASTEST_PERIOD * rates.fastest);
    let profile = 1.0 / (SAMPLES_PER_SHORTEST_WAVE * n_max * speed);
    round_down_125(mode.min(profile))
}

/// Refuses a step that RK4 cannot take stably on the fastest mode (`rk4` true) or that
/// samples the profile more coarsely than its Nyquist limit.
pub fn check_dt(dt: f64, rates: &ModeRates, speed: f64, n_max: f64, rk4: bool) -> Result<()> {
    let prof = profile_limit(speed, n_max);
    if dt > prof * (1.0 + 1e-12) {
        return Err(Error::StepTooLarge {
            dt,
            safe_dt: round_down_125(prof),
            reason: format!(
                "the profile spacing V0*dt = {:.4} m does not resolve the field's shortest wavelength \
                 1/n_max = {:.4} m (two samples per wave)",
                speed * dt,
                1.0 / n_max
            ),
        });
    }
    let stable = super::rk4::stable_step(rates.fastest);
    if rk4 && dt > stable {
        return Err(Error::StepTooLarge {
            dt,
            safe_dt: round_down_125(stable),
            reason: format!(
                "RK4 is unstable or grossly inaccurate on the fastest mode ({:.1} Hz, |lambda| = {:.1} 1/s)",
                rates.fastest / (2.0 * std::f64::consts::PI),
                rates.fastest
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_and_rates_of_an_oscillator() {
        assert_eq!(round_down_125(0.0037), 0.002);
        assert_eq!(round_down_125(0.0071), 0.005);
        assert!((round_down_125(0.0012) - 0.001).abs() < 1e-18);
        // x'' + 2ζω x' + ω² x = 0: λ = −ζω ± iω√(1−ζ²), |λ| = ω
        let (w, z) = (30.0, 0.1);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]);
        let r = ModeRates::of(&a).unwrap();
        assert!((r.fastest - w).abs() < 1e-10);
        assert!((r.slowest_decay - z * w).abs() < 1e-10);
        assert!((r.default_warmup() - 5.0 / 3.0).abs() < 1e-9);
        let safe = |e: Error| match e {
            Error::StepTooLarge { safe_dt, reason, .. } => (safe_dt, reason),
            other => panic!("{other}"),
        };
        // V0 = 10 m/s, n_max = 1/m: Nyquist dt = 0.05 s
        let (s1, why1) = safe(check_dt(0.1, &r, 10.0, 1.0, false).unwrap_err());
        assert!((s1 - 0.05).abs() < 1e-12 && why1.contains("profile spacing"), "{s1} {why1}");
        // V0 = 1 m/s: the profile allows 0.5 s, RK4 on ω = 30/s allows 2/30 → 0.05 s
        let (s2, why2) = safe(check_dt(0.1, &r, 1.0, 1.0, true).unwrap_err());
        assert!((s2 - 0.05).abs() < 1e-12 && why2.contains("RK4"), "{s2} {why2}");
        assert!(check_dt(0.1, &r, 1.0, 1.0, false).is_ok());
        assert!(check_dt(0.05, &r, 1.0, 1.0, true).is_ok());
        let undamped = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, 0.0]);
        assert!(ModeRates::of(&undamped).is_err());
    }
}
