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
    /// The correlation length across the row L_y, m, where it is not
    /// `correlation_length` (the default): 0 for independent tracks, ∞ for the same
    /// soil on every track ([`Self::with_lateral_correlation_length`]).
    pub lateral: Option<f64>,
    /// The lateral position of the one track a run reads, m, if not the soil's own
    /// along-row track ([`Self::on_track`]).
    pub track: Option<f64>,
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
        Ok(SoilVariability { cv, correlation_length, rollers, lateral: None, track: None })
    }

    /// This soil with correlation length `lateral` across the row, m (docs/model.md
    /// §3.9): corr(g(X, y), g(X, y + Δy)) = e^{−|Δy|/L_y}; 0 gives independent tracks,
    /// ∞ every track the same soil (the bits of [`Self::sample`]). Stored as None where
    /// it is the correlation length along the row, so equal soils compare equal.
    pub fn with_lateral_correlation_length(mut self, lateral: f64) -> Result<SoilVariability> {
        if lateral.is_nan() || lateral < 0.0 {
            return Err(Error::invalid(
                "soil.lateral_correlation_length",
                lateral,
                "must be a length >= 0, m (0: independent tracks, inf: the same soil on every \
                 track; leave it out for the correlation length along the row)",
            ));
        }
        self.lateral = (lateral != self.correlation_length).then_some(lateral);
        Ok(self)
    }

    /// This soil read along its track at lateral position `y` (m): [`Self::sample_into`]
    /// then fills the row of [`Self::sample_tracks`] at `y` with the default
    /// [`super::lateral::DEFAULT_DIRECTIONS`] modes, bit for bit (a [`super::Field::on_track`]
    /// field's runs read it).
    pub fn on_track(mut self, y: f64) -> SoilVariability {
        self.track = Some(y);
        self
    }

    /// The correlation length across the row L_y, m (docs/model.md §3.9).
    pub fn lateral_correlation_length(&self) -> f64 {
        self.lateral.unwrap_or(self.correlation_length)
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

    /// g at `nodes` grid nodes, the AR(1) drawn from `stream` of run `run` of campaign
    /// `seed` ([`Stream::Soil`] for a run's soil along its one track).
    fn node_values(&self, stream: Stream, seed: u64, run: u64, nodes: usize) -> Vec<f64> {
        let mut rng = stream.rng(seed, run);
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
    /// of campaign `seed` at X = i·dx, i = 0..out.len(), each linear between the nodes;
    /// on its track at y if [`Self::on_track`] gave one.
    pub fn sample_into(&self, seed: u64, run: u64, dx: f64, factor: bool, out: &mut [f64]) -> Result<()> {
        if let Some(y) = self.track {
            let modes = super::lateral::DEFAULT_DIRECTIONS;
            let row = self.sample_tracks(seed, run, dx, out.len(), &[y], modes, factor)?;
            out.copy_from_slice(&row);
            return Ok(());
        }
        self.along_into(seed, run, dx, factor, out)
    }

    /// The soil's own track along the row into `out` ([`Self::sample_into`] without a
    /// track).
    fn along_into(&self, seed: u64, run: u64, dx: f64, factor: bool, out: &mut [f64]) -> Result<()> {
        positive("dx", dx)?;
        let nodes = self.nodes(out.len(), dx)?;
        let v = self.node_values(Stream::Soil, seed, run, nodes);
        self.interpolate(v, dx, factor, out);
        Ok(())
    }

    /// Fills `out` with g, or the factor f = e^{g − s²/2} (`factor`), at X = i·dx from
    /// g's node values `v` (at least 2, covering the samples), each linear between the
    /// nodes.
    fn interpolate(&self, mut v: Vec<f64>, dx: f64, factor: bool, out: &mut [f64]) {
        if factor {
            let half = 0.5 * self.log_variance();
            for x in v.iter_mut() {
                *x = (*x - half).exp();
            }
        }
        let d = self.spacing();
        let last = v.len() - 2;
        for (i, o) in out.iter_mut().enumerate() {
            let pos = i as f64 * dx / d;
            // `as` floors the non-negative position
            let k = (pos as usize).min(last);
            let u = pos - k as f64;
            *o = v[k] + u * (v[k + 1] - v[k]);
        }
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

    /// g (`factor` false) or the factor f (`factor` true) of run `run` of campaign
    /// `seed` along tracks at lateral positions `positions` (m), `samples` values at X =
    /// i·dx each, one row per position (docs/model.md §3.9). With L_y the
    /// [`Self::lateral_correlation_length`] and `modes` = M random lateral wavenumbers
    /// per run ([`super::lateral::DEFAULT_DIRECTIONS`] is the usual 16):
    ///
    /// g(X, y) = M^(−1/2) Σ_m [A_m(X) cos κ_m y + B_m(X) sin κ_m y],
    ///
    /// A_m, B_m the run's 2M independent copies of the along-row process g (the AR(1)
    /// grid of the module docs, each from its own [`Stream::SoilTrack`]) and κ_m drawn
    /// per run from the Cauchy law of scale 1/L_y ([`Stream::SoilModes`]), whose
    /// characteristic function is e^{−|Δy|/L_y}. Whatever the κ_m, each track is exactly
    /// the along-row process (its covariance is Σ_m (cos² + sin²)/M times g's); over
    /// runs, corr(g(X, y), g(X', y')) = ρ_X(X − X')·e^{−|y − y'|/L_y}, separable; given
    /// one run's κ_m the tracks are jointly Gaussian. L_y = ∞ reads the run's one track
    /// ([`Self::sample`]'s bits) at every y; L_y = 0 gives each millimetre of lateral
    /// position its own independent stream. A track's bits depend on its y, the run and
    /// `modes`, not on the other positions.
    pub fn sample_tracks(
        &self,
        seed: u64,
        run: u64,
        dx: f64,
        samples: usize,
        positions: &[f64],
        modes: usize,
        factor: bool,
    ) -> Result<Vec<f64>> {
        positive("dx", dx)?;
        super::lateral::check_positions(positions)?;
        super::lateral::check_components("modes", modes)?;
        let rows = positions.len();
        let values = samples as f64 * rows as f64;
        crate::budget::check("samples", samples, 8.0 * values, "the soil factor's tracks")?;
        let nodes = self.nodes(samples, dx)?;
        // the rows, and the 2M streams' node values with one track's
        let streams = (2 * modes + 1) as f64 * nodes as f64;
        crate::budget::check("samples", samples, 8.0 * (values + streams), "the soil factor's tracks")?;
        let mut out = vec![0.0; samples * rows];
        if samples == 0 {
            return Ok(out);
        }
        let lateral = self.lateral_correlation_length();
        if lateral == f64::INFINITY {
            let (first, rest) = out.split_at_mut(samples);
            self.along_into(seed, run, dx, factor, first)?;
            rest.chunks_mut(samples).for_each(|row| row.copy_from_slice(first));
        } else if lateral == 0.0 {
            for (row, &y) in out.chunks_mut(samples).zip(positions) {
                let key = super::lateral::independent_key(y);
                let v = self.node_values(Stream::SoilTrack { key }, seed, run, nodes);
                self.interpolate(v, dx, factor, row);
            }
        } else {
            let mut rng = Stream::SoilModes.rng(seed, run);
            let kappa: Vec<f64> = (0..modes)
                .map(|_| {
                    let u: f64 = rng.random();
                    (std::f64::consts::PI * (u - 0.5)).tan() / lateral
                })
                .collect();
            // A_m on keys 1 ..= M, B_m on M + 1 ..= 2M (below the independent keys)
            let copies: Vec<Vec<f64>> = (1..=2 * modes as u64)
                .map(|key| self.node_values(Stream::SoilTrack { key }, seed, run, nodes))
                .collect();
            let (a, b) = copies.split_at(modes);
            let scale = 1.0 / (modes as f64).sqrt();
            for (row, &y) in out.chunks_mut(samples).zip(positions) {
                let mut v = vec![0.0; nodes];
                for ((am, bm), k) in a.iter().zip(b).zip(&kappa) {
                    let (s, c) = (k * y).sin_cos();
                    let (c, s) = (scale * c, scale * s);
                    v.iter_mut().zip(am.iter().zip(bm)).for_each(|(g, (x, z))| *g += c * x + s * z);
                }
                self.interpolate(v, dx, factor, row);
            }
        }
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
            let g = sv.node_values(Stream::Soil, 7, run, n);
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

    fn lateral(sv: SoilVariability, ly: f64) -> SoilVariability {
        sv.with_lateral_correlation_length(ly).unwrap()
    }

    #[test]
    fn across_the_row_the_limits_are_their_own_constructions() {
        let sv = soil(0.3, 5.0);
        let (dx, n) = (0.1, 2001);
        // infinite L_y: every track is the run's one track, bit for bit
        let same = lateral(sv, f64::INFINITY);
        for factor in [false, true] {
            let one = sv.sample(4, 9, dx, n, factor).unwrap();
            let rows = same.sample_tracks(4, 9, dx, n, &[-3.0, 0.0, 0.76], 16, factor).unwrap();
            for row in rows.chunks(n) {
                assert!(crate::profile::same_bits(row, &one));
            }
        }
        // L_y = 0: one stream per millimetre, whatever the other positions
        let apart = lateral(sv, 0.0);
        let rows = apart.sample_tracks(4, 9, dx, n, &[0.76, 0.7604, 0.761], 16, true).unwrap();
        assert!(crate::profile::same_bits(&rows[..n], &rows[n..2 * n]));
        assert!(rows[..n].iter().zip(&rows[2 * n..]).all(|(a, b)| a != b));
        let alone = apart.sample_tracks(4, 9, dx, n, &[0.761], 16, true).unwrap();
        assert!(crate::profile::same_bits(&alone, &rows[2 * n..]));
        // a soil whose L_y is its L compares equal to the default one
        assert_eq!(lateral(sv, 5.0), sv);
        assert_eq!(lateral(sv, 5.0).lateral_correlation_length(), 5.0);
        assert_ne!(lateral(sv, 2.0), sv);
    }

    #[test]
    fn a_tracks_soil_does_not_depend_on_the_other_positions() {
        let sv = lateral(soil(0.3, 5.0), 2.0);
        let (dx, n) = (0.05, 4001);
        let alone = sv.sample_tracks(1, 2, dx, n, &[0.76], 16, true).unwrap();
        let among = sv.sample_tracks(1, 2, dx, n, &[-1.0, 0.76, 12.0], 16, true).unwrap();
        assert!(crate::profile::same_bits(&alone, &among[n..2 * n]));
        // at y = 0 the sines drop out: g(X, 0) = M^(-1/2) Σ A_m(X), by hand
        let m = 4;
        let got = sv.sample_tracks(1, 2, sv.spacing(), 50, &[0.0], m, false).unwrap();
        let mut want = vec![0.0; 51];
        for key in 1..=m as u64 {
            let a = sv.node_values(Stream::SoilTrack { key }, 1, 2, 51);
            want.iter_mut().zip(&a).for_each(|(w, a)| *w += a / (m as f64).sqrt());
        }
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-14, "{g} vs {w}");
        }
    }

    /// Over `runs` runs, the mean product of g on tracks p and q `lag` nodes apart,
    /// sampled at the nodes (dx = d, so g there is the AR(1) itself: covariance s² a^lag),
    /// against s² a^lag e^{−|Δy|/L_y}, within 4 standard errors over runs.
    fn the_cross_covariance_is_separable(sv: SoilVariability, positions: &[f64], runs: u64) {
        let d = sv.spacing();
        let n = 1281;
        let (s2, a) = (sv.log_variance(), sv.ar_coefficient());
        let ly = sv.lateral_correlation_length();
        let mut per_run: Vec<Vec<f64>> = Vec::new();
        let cases: Vec<(usize, usize, usize)> = (0..positions.len())
            .flat_map(|p| (p..positions.len()).flat_map(move |q| [0, 8, 32].map(|lag| (p, q, lag))))
            .collect();
        for run in 0..runs {
            let g = sv.sample_tracks(11, run, d, n, positions, 16, false).unwrap();
            per_run.push(
                cases
                    .iter()
                    .map(|&(p, q, lag)| {
                        let (gp, gq) = (&g[p * n..(p + 1) * n], &g[q * n..(q + 1) * n]);
                        (0..n - lag).map(|i| gp[i] * gq[i + lag]).sum::<f64>() / (n - lag) as f64
                    })
                    .collect(),
            );
        }
        for (c, &(p, q, lag)) in cases.iter().enumerate() {
            let v: Vec<f64> = per_run.iter().map(|r| r[c]).collect();
            let mean = v.iter().sum::<f64>() / runs as f64;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (runs - 1) as f64).sqrt();
            let se = sd / (runs as f64).sqrt();
            let dy = (positions[p] - positions[q]).abs();
            let rho = if dy == 0.0 { 1.0 } else { (-dy / ly).exp() };
            let want = s2 * a.powi(lag as i32) * rho;
            assert!(
                (mean - want).abs() <= 4.0 * se + 1e-12,
                "L_y {ly}, tracks {p} {q}, lag {lag}: {mean} vs {want} (se {se})"
            );
        }
    }

    #[test]
    fn across_the_row_the_covariance_is_separable_exponential() {
        let sv = soil(0.3, 5.0);
        let positions = [0.0, 0.76, 2.28, 6.0];
        // e^{−Δy/2} from 0.68 down to 0.05 between these tracks; and the limits
        the_cross_covariance_is_separable(lateral(sv, 2.0), &positions, 300);
        the_cross_covariance_is_separable(lateral(sv, 0.0), &positions, 300);
        the_cross_covariance_is_separable(lateral(sv, f64::INFINITY), &positions, 60);
    }

    #[test]
    fn bad_lateral_inputs_are_refused_naming_them() {
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        let sv = soil(0.3, 5.0);
        for ly in [-1.0, f64::NAN, f64::NEG_INFINITY] {
            let e = sv.with_lateral_correlation_length(ly).unwrap_err();
            assert_eq!(name(e), "soil.lateral_correlation_length");
        }
        assert_eq!(name(sv.sample_tracks(0, 0, 0.1, 10, &[0.0], 0, true).unwrap_err()), "modes");
        assert_eq!(name(sv.sample_tracks(0, 0, 0.1, 10, &[0.0], 257, true).unwrap_err()), "modes");
        assert_eq!(name(sv.sample_tracks(0, 0, 0.1, 10, &[f64::NAN], 16, true).unwrap_err()), "positions[0]");
        assert_eq!(name(sv.sample_tracks(0, 0, 0.1, 10, &[], 16, true).unwrap_err()), "positions");
        assert_eq!(name(sv.sample_tracks(0, 0, 0.0, 10, &[0.0], 16, true).unwrap_err()), "dx");
        assert!(sv.sample_tracks(0, 0, 0.1, 0, &[0.0, 1.0], 16, true).unwrap().is_empty());
    }
}
