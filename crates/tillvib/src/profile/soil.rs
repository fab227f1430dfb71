//! Soil that varies along the row (docs/model.md §3.8): a unit-mean lognormal factor
//! f(X) on the working body's soil reaction and, optionally, on the rollers' contact
//! stiffness.
//!
//! With s² = ln(1 + CV²) and g a zero-mean Gaussian process of variance s² and
//! autocorrelation e^{−|ΔX|/L}, the factor at the nodes X_k = k·d of a grid of spacing
//! d = L/[`NODES_PER_LENGTH`] is f_k = exp(g_k − s²/2): lognormal, mean 1, coefficient
//! of variation CV. The nodes' g is the exact AR(1) of the exponential process,
//! g_{k+1} = a g_k + s √(1 − a²) z_{k+1}, a = e^{−d/L}, started in its stationary law
//! (g_0 = s z_0). Between nodes the factor is linear in X (f is interpolated, so its
//! mean is 1 at every X; the linear model's input g likewise).
//!
//! The grid is set by L alone, not by the step or the speed, so a run's factor is a
//! property of (field, seed, run): the same along the row whatever dt and V₀ read it.
//! The normals come from their own stream of (seed, run) ([`crate::profile::rng::Stream::Soil`]),
//! independent of the surface's; the surface's draws are unchanged by it.
//!
//! Spectrum (two-sided, in the angular wavenumber ω = 2πn, rad/m; σ² = (1/2π)∫S dω):
//! the interpolated AR(1) averaged over the grid's phase has exactly
//!
//! S(ω) = d s² (1 − a²) / (1 − 2a cos ωd + a²) · sinc⁴(ωd/2),   sinc x = sin x / x,
//!
//! which tends to the continuous exponential spectrum 2 s² L / (1 + (ωL)²) as d/L → 0.
//! The analytic σ of the linear model uses the exact one ([`SoilVariability::psd`]).

use rand::RngExt;
use rand_distr::StandardNormal;

use super::rng::Stream;
use crate::error::{Error, Result, positive};

/// Grid nodes per correlation length: d = L/32 (a = e^{−1/32}: the linear interpolation
/// keeps 99 % of g's variance between nodes, docs/model.md §3.8).
pub const NODES_PER_LENGTH: f64 = 32.0;

/// Largest coefficient of variation accepted (the lognormal's s² = ln 2 at CV = 1).
pub const MAX_CV: f64 = 2.0;

/// Soil variability along the row: a unit-mean lognormal factor of coefficient of
/// variation `cv` and exponential correlation length `correlation_length` (m), on the
/// working body's soil reaction and, if `rollers`, on each roller's contact stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilVariability {
    /// Coefficient of variation of the factor, 0 < CV ≤ [`MAX_CV`].
    pub cv: f64,
    /// Correlation length L of g, m: corr(g(X), g(X + ΔX)) = e^{−|ΔX|/L}.
    pub correlation_length: f64,
    /// Whether the factor also multiplies the rollers' contact stiffness k_i.
    pub rollers: bool,
}

impl SoilVariability {
    /// Validated: `cv` in (0, [`MAX_CV`]], `correlation_length` > 0 (finite).
    pub fn new(cv: f64, correlation_length: f64, rollers: bool) -> Result<SoilVariability> {
        if !(cv.is_finite() && cv > 0.0 && cv <= MAX_CV) {
            return Err(Error::invalid(
                "soil.cv",
                cv,
                format!(
                    "must be a coefficient of variation in (0, {MAX_CV}]; leave `soil` out for uniform soil"
                ),
            ));
        }
        positive("soil.correlation_length", correlation_length).map_err(|_| {
            Error::invalid(
                "soil.correlation_length",
                correlation_length,
                "must be a positive finite length, m (e.g. 5.0)",
            )
        })?;
        Ok(SoilVariability { cv, correlation_length, rollers })
    }

    /// s² = ln(1 + CV²), the variance of g.
    pub fn log_variance(&self) -> f64 {
        (self.cv * self.cv).ln_1p()
    }

    /// The grid spacing d = L/[`NODES_PER_LENGTH`], m.
    pub fn spacing(&self) -> f64 {
        self.correlation_length / NODES_PER_LENGTH
    }

    /// The AR(1) coefficient a = e^{−d/L}.
    pub fn ar_coefficient(&self) -> f64 {
        (-1.0 / NODES_PER_LENGTH).exp()
    }

    /// The exact two-sided spectrum of the interpolated g at angular wavenumber `omega`
    /// (rad/m), averaged over the grid's phase, m·(1)²/(rad/m) (see the module docs).
    pub fn psd(&self, omega: f64) -> f64 {
        let (d, s2, a) = (self.spacing(), self.log_variance(), self.ar_coefficient());
        let x = 0.5 * omega * d;
        let sinc = if x.abs() < 1e-4 { 1.0 - x * x / 6.0 } else { x.sin() / x };
        d * s2 * (1.0 - a * a) / (1.0 - 2.0 * a * (omega * d).cos() + a * a) * sinc.powi(4)
    }

    /// The continuous exponential process' two-sided spectrum 2 s² L / (1 + (ωL)²),
    /// the limit of [`Self::psd`] as d/L → 0.
    pub fn continuous_psd(&self, omega: f64) -> f64 {
        let l = self.correlation_length;
        2.0 * self.log_variance() * l / (1.0 + (omega * l).powi(2))
    }

    /// The one-sided spectrum of g in cycles/m, G(n) = 2 S(2πn), 1/(cycles/m): the form
    /// of the surface's G_d(n), so that σ² = ∫₀^∞ G(n) dn.
    pub fn one_sided_psd(&self, n: f64) -> f64 {
        2.0 * self.psd(2.0 * std::f64::consts::PI * n)
    }

    /// The variance of the interpolated g averaged over the grid's phase,
    /// s² (2 + a)/3 (the integral of [`Self::psd`]).
    pub fn interpolated_variance(&self) -> f64 {
        self.log_variance() * (2.0 + self.ar_coefficient()) / 3.0
    }

    /// The autocovariance of the interpolated g at lag `lag` (m), averaged over the
    /// grid's phase: the nodes' s² a^|k| smoothed by the hat's autocorrelation, the
    /// centred cubic B-spline β₃, R(τ) = Σ_k s² a^|k| β₃(τ/d − k) (the inverse
    /// transform of [`Self::psd`]; R(0) = [`Self::interpolated_variance`]).
    pub fn autocovariance(&self, lag: f64) -> f64 {
        let (d, s2, a) = (self.spacing(), self.log_variance(), self.ar_coefficient());
        let u = lag.abs() / d;
        let k0 = (u - 2.0).ceil().max(-2.0) as i64;
        (k0..=(u + 2.0).floor() as i64)
            .map(|k| {
                let x = (u - k as f64).abs();
                let b = if x <= 1.0 {
                    2.0 / 3.0 - x * x + 0.5 * x * x * x
                } else if x < 2.0 {
                    (2.0 - x).powi(3) / 6.0
                } else {
                    0.0
                };
                s2 * a.powi(k.unsigned_abs() as i32) * b
            })
            .sum()
    }

    /// The variance of the interpolated g over the grid's phase u: s²((1−u)² + u² +
    /// 2u(1−u)a); its mean, least (u = ½) and greatest (u = 0) values.
    pub fn phase_variance(&self) -> (f64, f64, f64) {
        let (s2, a) = (self.log_variance(), self.ar_coefficient());
        (self.interpolated_variance(), s2 * (1.0 + a) / 2.0, s2)
    }

    /// Nodes the grid needs to cover [0, (n − 1)·dx].
    fn nodes(&self, samples: usize, dx: f64) -> Result<usize> {
        let span = samples.saturating_sub(1) as f64 * dx;
        let nodes = (span / self.spacing()).floor() + 2.0;
        if nodes.is_nan() || nodes > super::MAX_SAMPLES as f64 {
            return Err(Error::invalid(
                "soil.correlation_length",
                self.correlation_length,
                format!(
                    "needs {nodes:.3e} grid nodes of d = L/{NODES_PER_LENGTH} over the run's {span:.3e} m, \
                     more than {}; give a longer correlation length or a shorter run",
                    super::MAX_SAMPLES
                ),
            ));
        }
        Ok(nodes as usize)
    }

    /// g at the grid nodes of run `run` of campaign `seed`, from its own stream.
    fn node_values(&self, seed: u64, run: u64, nodes: usize) -> Vec<f64> {
        let mut rng = Stream::Soil.rng(seed, run);
        let s = self.log_variance().sqrt();
        let a = self.ar_coefficient();
        let innovation = s * (1.0 - a * a).sqrt();
        let mut g = Vec::with_capacity(nodes);
        let z0: f64 = rng.sample(StandardNormal);
        g.push(s * z0);
        for k in 1..nodes {
            let z: f64 = rng.sample(StandardNormal);
            g.push(a * g[k - 1] + innovation * z);
        }
        g
    }

    /// Fills `out` with g (`factor` false) or the factor f (`factor` true) of run `run`
    /// of campaign `seed` at X = i·dx, i = 0..out.len(), each linear between the nodes.
    pub fn sample_into(&self, seed: u64, run: u64, dx: f64, factor: bool, out: &mut [f64]) -> Result<()> {
        positive("dx", dx)?;
        let nodes = self.nodes(out.len(), dx)?;
        let mut v = self.node_values(seed, run, nodes);
        if factor {
            let half = 0.5 * self.log_variance();
            for x in v.iter_mut() {
                *x = (*x - half).exp();
            }
        }
        let d = self.spacing();
        let last = nodes - 2;
        for (i, o) in out.iter_mut().enumerate() {
            let pos = i as f64 * dx / d;
            // `as` floors the non-negative position
            let k = (pos as usize).min(last);
            let u = pos - k as f64;
            *o = v[k] + u * (v[k + 1] - v[k]);
        }
        Ok(())
    }

    /// [`Self::sample_into`] into a new vector of `samples` values.
    pub fn sample(&self, seed: u64, run: u64, dx: f64, samples: usize, factor: bool) -> Result<Vec<f64>> {
        positive("dx", dx)?;
        // the samples, 8 bytes each, then with the grid's node values
        crate::budget::check("samples", samples, 8.0 * samples as f64, "the soil factor's samples")?;
        let nodes = self.nodes(samples, dx)?;
        crate::budget::check(
            "samples",
            samples,
            8.0 * (samples as f64 + nodes as f64),
            "the soil factor's samples",
        )?;
        let mut out = vec![0.0; samples];
        self.sample_into(seed, run, dx, factor, &mut out)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::gauss_legendre;
    use std::f64::consts::PI;

    fn soil(cv: f64, l: f64) -> SoilVariability {
        SoilVariability::new(cv, l, true).unwrap()
    }

    /// (1/2π)∫ S dω by composite Gauss–Legendre over [0, W] (S is even), W at 400
    /// periods of the grid: the tail beyond is below 1e-9 of the total (sinc⁴ ~ ω⁻⁴).
    fn integral(f: impl Fn(f64) -> f64, top: f64, pieces: usize) -> f64 {
        let (x, w) = gauss_legendre(16);
        let h = top / pieces as f64;
        let mut total = 0.0;
        for p in 0..pieces {
            let (a, b) = (p as f64 * h, (p + 1) as f64 * h);
            for (xi, wi) in x.iter().zip(&w) {
                total += 0.5 * h * wi * f(0.5 * (b - a) * xi + 0.5 * (a + b));
            }
        }
        2.0 * total / (2.0 * PI)
    }

    #[test]
    fn the_interpolated_spectrum_integrates_to_the_phase_averaged_variance() {
        // phase-averaged variance of a linear interpolation between nodes of
        // correlation a: s²·∫₀¹ ((1−u)² + u² + 2u(1−u)a) du = s²(2 + a)/3 (by hand)
        let sv = soil(0.3, 5.0);
        let d = sv.spacing();
        let top = 400.0 * 2.0 * PI / d;
        let got = integral(|w| sv.psd(w), top, 400 * 64);
        let want = sv.log_variance() * (2.0 + (-1.0f64 / 32.0).exp()) / 3.0;
        assert!((got - want).abs() < 1e-8 * want, "{got} vs {want}");
        assert!((sv.interpolated_variance() - want).abs() < 1e-15 * want);
        // the continuous spectrum integrates to s² (atan: (1/2π)·2·2s²L·(π/2)/L)
        let s2 = sv.log_variance();
        assert!((sv.continuous_psd(0.0) - 2.0 * s2 * 5.0).abs() < 1e-14);
    }

    #[test]
    fn the_autocovariance_is_the_inverse_transform_of_the_spectrum() {
        // (1/2π)∫ S(ω) cos(ωτ) dω by the quadrature above, at lags across the B-spline's
        // pieces and far out; and R(0) the phase-averaged variance
        let sv = soil(0.3, 5.0);
        let d = sv.spacing();
        let top = 400.0 * 2.0 * PI / d;
        assert!((sv.autocovariance(0.0) - sv.interpolated_variance()).abs() < 1e-15);
        for tau in [0.3 * d, d, 1.5 * d, 2.7 * d, 10.0 * d, 5.0, 17.3] {
            let want = integral(|w| sv.psd(w) * (w * tau).cos(), top, 400 * 64);
            let got = sv.autocovariance(tau);
            assert!((got - want).abs() < 1e-8 * sv.log_variance(), "τ = {tau}: {got} vs {want}");
            assert_eq!(got, sv.autocovariance(-tau));
        }
        // a direct average over the phase of the interpolated nodes' covariance
        let (s2, a) = (sv.log_variance(), sv.ar_coefficient());
        let r = |k: i64| s2 * a.powi(k.unsigned_abs() as i32);
        for tau in [0.4 * d, 3.25 * d] {
            let phases = 20_000;
            let mut sum = 0.0;
            for i in 0..phases {
                let x = (i as f64 + 0.5) / phases as f64; // position in nodes, in [0, 1)
                let y = x + tau / d;
                let (kx, ky) = (x.floor() as i64, y.floor() as i64);
                let (ux, uy) = (x - kx as f64, y - ky as f64);
                let wx = [(kx, 1.0 - ux), (kx + 1, ux)];
                let wy = [(ky, 1.0 - uy), (ky + 1, uy)];
                for (i1, w1) in wx {
                    for (j1, w2) in wy {
                        sum += w1 * w2 * r(j1 - i1);
                    }
                }
            }
            let want = sum / phases as f64;
            let got = sv.autocovariance(tau);
            assert!((got - want).abs() < 1e-8 * s2, "τ = {tau}: {got} vs {want}");
        }
    }

    #[test]
    fn the_interpolated_spectrum_tends_to_the_continuous_one() {
        // at fixed ω, S_d(ω)/S(ω) − 1 = O((ωd)²) + O(d/L)²: check it at L = 5 m for
        // wavenumbers well below the grid's, and that it shrinks as the grid is refined
        let sv = soil(0.3, 5.0);
        let d = sv.spacing();
        for omega in [0.0, 0.05, 0.2, 1.0, 3.0] {
            let rel = sv.psd(omega) / sv.continuous_psd(omega) - 1.0;
            // leading terms: −(ωd)²/6 (sinc⁴) + (d/L)²/12 and ±(ωd)² terms of the AR(1)
            let bound = (omega * d).powi(2) + (d / 5.0).powi(2);
            assert!(rel.abs() <= bound, "ω = {omega}: {rel} vs bound {bound}");
        }
        // at ω = 0 exactly: d(1−a²)/(1−a)² = d(1+a)/(1−a) vs 2L; with d/L = ε:
        // (1+e^{−ε})/(1−e^{−ε})·ε → 2 + ε²/6
        let eps: f64 = 1.0 / 32.0;
        let ratio = sv.psd(0.0) / sv.continuous_psd(0.0);
        let want = (1.0 + (-eps).exp()) / (1.0 - (-eps).exp()) * eps / 2.0;
        assert!((ratio - want).abs() < 1e-13, "{ratio} vs {want}");
        assert!((ratio - 1.0 - eps * eps / 12.0).abs() < 1e-7);
    }

    #[test]
    fn the_factor_has_unit_mean_the_cv_and_the_correlation_length() {
        // samples at the nodes (dx = d): f_k lognormal with mean 1 and CV, g_k = ln f_k +
        // s²/2 an AR(1) with lag-32 correlation e^{−1}. Many runs of 64 L each; the
        // standard errors from the spread of the per-run estimates (runs independent).
        let (cv, l) = (0.4, 2.0);
        let sv = soil(cv, l);
        let d = sv.spacing();
        let n = 64 * 32;
        let runs = 400;
        let s2 = sv.log_variance();
        let (mut means, mut vars, mut corrs) = (vec![], vec![], vec![]);
        for run in 0..runs {
            let f = sv.sample(11, run, d, n, true).unwrap();
            let g: Vec<f64> = f.iter().map(|v| v.ln() + 0.5 * s2).collect();
            means.push(f.iter().sum::<f64>() / n as f64);
            // about the known mean 1 (and 0 for g): no bias from an estimated mean
            vars.push(f.iter().map(|v| (v - 1.0).powi(2)).sum::<f64>() / n as f64);
            corrs.push(g.windows(33).map(|w| w[0] * w[32]).sum::<f64>() / (n - 32) as f64 / s2);
        }
        let check = |what: &str, est: &[f64], want: f64| {
            let m = est.iter().sum::<f64>() / est.len() as f64;
            let sd = (est.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (est.len() - 1) as f64).sqrt();
            let se = sd / (est.len() as f64).sqrt();
            assert!((m - want).abs() < 3.0 * se, "{what}: {m} vs {want} (standard error {se})");
        };
        check("mean", &means, 1.0);
        check("variance", &vars, cv * cv);
        check("lag-L correlation", &corrs, (-1.0f64).exp());
    }

    #[test]
    fn the_interpolated_g_has_the_exact_spectrum() {
        // averaged periodograms of g at dx = d/4 over many runs against S(ω)
        // (the Bartlett estimate of a record of length T: E ≈ S ⊛ Fejér kernel; T = 400 L
        // keeps that smoothing below 0.5 % at these ω, much less than 3 standard errors)
        let sv = soil(0.2, 1.0);
        let dx = sv.spacing() / 4.0;
        let n = 51_200; // 400 L
        let runs = 200;
        let t = n as f64 * dx;
        for k in [8usize, 64, 200, 640] {
            let omega = 2.0 * PI * k as f64 / t;
            let mut est = Vec::with_capacity(runs);
            for run in 0..runs as u64 {
                let g = sv.sample(3, run, dx, n, false).unwrap();
                let (mut re, mut im) = (0.0, 0.0);
                for (i, v) in g.iter().enumerate() {
                    let ph = omega * i as f64 * dx;
                    re += v * ph.cos();
                    im -= v * ph.sin();
                }
                est.push((re * re + im * im) * dx * dx / t);
            }
            let m = est.iter().sum::<f64>() / runs as f64;
            let sd = (est.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (runs - 1) as f64).sqrt();
            let se = sd / (runs as f64).sqrt();
            let want = sv.psd(omega);
            assert!((m - want).abs() < 3.0 * se, "ω = {omega}: {m} vs {want} (standard error {se})");
        }
    }

    #[test]
    fn the_stream_is_reproducible_and_independent_of_the_surface() {
        let sv = soil(0.3, 5.0);
        let a = sv.sample(7, 3, 0.01, 5000, true).unwrap();
        assert_eq!(a, sv.sample(7, 3, 0.01, 5000, true).unwrap());
        assert_ne!(a, sv.sample(7, 4, 0.01, 5000, true).unwrap());
        assert_ne!(a, sv.sample(8, 3, 0.01, 5000, true).unwrap());
        // the same draws whatever the reading grid: a coarser sampling reads the same
        // factor at the shared positions
        let coarse = sv.sample(7, 3, 0.02, 2500, true).unwrap();
        for i in 0..2500 {
            assert!((coarse[i] - a[2 * i]).abs() <= 1e-15 * a[2 * i]);
        }
        // the surface's noise of the same (seed, run) is uncorrelated with the soil's
        // normals: sample correlations of 2^15 pairs, each ~ N(0, 1/n)
        let mut worst: f64 = 0.0;
        for run in 0..8 {
            let n = 1 << 15;
            let mut surface = vec![0.0; n];
            crate::profile::rng::fill_standard_normal(7, run, 0, &mut surface);
            let g = sv.node_values(7, run, n);
            let s = sv.log_variance().sqrt();
            // the AR(1) innovations are the soil stream's normals
            let a = sv.ar_coefficient();
            let z: Vec<f64> = (1..n).map(|k| (g[k] - a * g[k - 1]) / (s * (1.0 - a * a).sqrt())).collect();
            let r = z.iter().zip(&surface[1..]).map(|(x, y)| x * y).sum::<f64>() / (n - 1) as f64;
            worst = worst.max(r.abs() * ((n - 1) as f64).sqrt());
        }
        // 8 correlations of N(0,1) after scaling: each below 3.5 (a false-failure chance
        // of 8 × 5e-4)
        assert!(worst < 3.5, "largest scaled correlation {worst}");
    }

    #[test]
    fn bad_parameters_are_refused_naming_them() {
        for (cv, l, name) in
            [(0.0, 5.0, "soil.cv"), (-0.1, 5.0, "soil.cv"), (3.0, 5.0, "soil.cv"), (f64::NAN, 5.0, "soil.cv")]
                .into_iter()
                .chain([
                    (0.3, 0.0, "soil.correlation_length"),
                    (0.3, f64::INFINITY, "soil.correlation_length"),
                ])
        {
            match SoilVariability::new(cv, l, false) {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("({cv}, {l}): {other:?}"),
            }
        }
    }
}
