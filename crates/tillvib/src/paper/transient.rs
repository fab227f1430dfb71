//! The solution of the paper's equation (6), a φ̈ + b φ̇ + c φ = d, from rest at φ = 0
//! (MODEL.md §1.3), exact in every regime; its characteristic points A and B; the
//! amplitude- and phase-frequency characteristic; and the normalised amplitude spectrum
//! of the transient φ(t) − φ∞.
//!
//! With n = b/(2a), k² = c/a, h = d/a and Δ = k² − n², every regime is one formula,
//!
//! φ(t) = (h/k²) [1 − e^(−nt) (C(t) + n S(t))],   φ̇(t) = h e^(−nt) S(t),
//!
//! where C = cos √Δ t, S = sin(√Δ t)/√Δ (underdamped, Δ > 0, the paper's (12));
//! C = 1, S = t (critically damped); C = cosh √−Δ t, S = sinh(√−Δ t)/√−Δ (overdamped).
//! C and S are evaluated by their Taylor series when |Δ| t² is small, so the three
//! regimes join without cancellation or division by a vanishing √|Δ|.

use super::coefficients::{Coefficients, coefficients};
use super::inputs::Inputs;
use super::tables::Quantity;
use crate::error::{Error, Result};
use std::f64::consts::PI;

/// The kind of transient (6) has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regime {
    /// k² > n²: damped oscillation, the paper's (12); points A and B exist.
    Underdamped,
    /// k² = n² (to 1e-12 relative): aperiodic, fastest non-oscillating return.
    CriticallyDamped,
    /// k² < n²: aperiodic.
    Overdamped,
}

impl Regime {
    /// Lower-case name used in tables and by the Python layer.
    pub fn name(self) -> &'static str {
        match self {
            Regime::Underdamped => "underdamped",
            Regime::CriticallyDamped => "critically damped",
            Regime::Overdamped => "overdamped",
        }
    }
}

/// Equation (6) normalised by a, validated: statically stable (c/a > 0) and not
/// negatively damped (b/a ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    coefficients: Coefficients,
    n: f64,
    k2: f64,
    h: f64,
    delta: f64,
    regime: Regime,
}

/// Relative band around k² = n² classified as critical damping.
const CRITICAL_TOL: f64 = 1e-12;
/// Below this |Δ| t², C and S are summed as series (truncation error < 1e-27 relative).
const SERIES_LIMIT: f64 = 1e-3;

impl Oscillator {
    /// Validates a, b, c, d and classifies the regime. c/a ≤ 0 is
    /// [`Error::StaticallyUnstable`]; a = 0, a non-finite coefficient or b/a < 0 is an
    /// [`Error::InvalidParameter`] naming the coefficient.
    pub fn new(coefficients: Coefficients) -> Result<Oscillator> {
        let Coefficients { a, b, c, d } = coefficients;
        for (name, v) in [("a", a), ("b", b), ("c", c), ("d", d)] {
            crate::error::finite(name, v)?;
        }
        if a == 0.0 {
            return Err(Error::invalid(
                "a",
                a,
                "a = 0 makes (6) first-order: the inertia coefficient (7) must not vanish \
                 (check l_ab, l_be, m3 and the angles in (7))",
            ));
        }
        let (n, k2, h) = (b / (2.0 * a), c / a, d / a);
        if k2 <= 0.0 {
            return Err(Error::StaticallyUnstable {
                detail: format!(
                    "c/a = {k2:.6e} ≤ 0 (a = {a:.6e}, c = {c:.6e}): equation (6) has no stable static \
                     position and φ(t) grows without bound"
                ),
            });
        }
        if n < 0.0 {
            return Err(Error::invalid(
                "b",
                b,
                format!(
                    "b/a = {:.6e} < 0 is negative damping: the oscillations of (6) grow; b and a must \
                     have the same sign (check k3, k1, phi0_deg, theta0_deg in (8))",
                    b / a
                ),
            ));
        }
        let delta = k2 - n * n;
        let regime = if delta.abs() <= CRITICAL_TOL * k2 {
            Regime::CriticallyDamped
        } else if delta > 0.0 {
            Regime::Underdamped
        } else {
            Regime::Overdamped
        };
        Ok(Oscillator { coefficients, n, k2, h, delta, regime })
    }

    /// The oscillator of resolved paper inputs; a statically unstable result says how
    /// large c1 must be.
    pub fn from_inputs(inputs: &Inputs) -> Result<Oscillator> {
        Oscillator::new(coefficients(inputs)).map_err(|e| match e {
            Error::StaticallyUnstable { detail } => Error::StaticallyUnstable {
                detail: format!(
                    "{detail}; with c1 = {} the printed (9) gives c = {:.6e}; these inputs need \
                     c1 > {:.6e} for c > 0 (tillvib.paper.identify estimates c1 from H/T values)",
                    inputs.c1,
                    coefficients(inputs).c,
                    Coefficients::c1_threshold(inputs)
                ),
            },
            other => other,
        })
    }

    /// The coefficients it was built from.
    pub fn coefficients(&self) -> Coefficients {
        self.coefficients
    }
    /// The regime of the transient.
    pub fn regime(&self) -> Regime {
        self.regime
    }
    /// n = b/(2a), 1/s.
    pub fn n(&self) -> f64 {
        self.n
    }
    /// k² = c/a, 1/s².
    pub fn k2(&self) -> f64 {
        self.k2
    }
    /// h = d/a.
    pub fn h(&self) -> f64 {
        self.h
    }
    /// The static displacement φ∞ = d/c = h/k².
    pub fn phi_inf(&self) -> f64 {
        self.h / self.k2
    }
    /// ω_d = √(k² − n²) when underdamped.
    pub fn damped_frequency(&self) -> Option<f64> {
        (self.regime == Regime::Underdamped).then(|| self.delta.sqrt())
    }

    /// (e^(−nt) C(t), e^(−nt) S(t)) for t ≥ 0.
    fn decay_parts(&self, t: f64) -> (f64, f64) {
        let (n, delta) = (self.n, self.delta);
        let x2 = delta * t * t;
        if x2.abs() < SERIES_LIMIT {
            let c = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0));
            let s = t * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0)));
            let e = (-n * t).exp();
            return (e * c, e * s);
        }
        if delta > 0.0 {
            let w = delta.sqrt();
            let e = (-n * t).exp();
            return (e * (w * t).cos(), e * (w * t).sin() / w);
        }
        let s = (-delta).sqrt();
        let x = s * t;
        if x < 20.0 {
            let e = (-n * t).exp();
            (e * x.cosh(), e * x.sinh() / s)
        } else {
            // cosh, sinh overflow long before e^(−nt) cosh(st) does. The slow rate n − s
            // (> 0 as c/a > 0) is k²/(n + s): n − s itself cancels when n ≫ k.
            let slow = (-(self.k2 / (n + s)) * t).exp();
            let fast = (-(n + s) * t).exp();
            (0.5 * (slow + fast), 0.5 * (slow - fast) / s)
        }
    }

    /// φ(t) at one time t ≥ 0 (not validated; see [`Oscillator::transient`]).
    pub fn phi(&self, t: f64) -> f64 {
        let (ec, es) = self.decay_parts(t);
        self.phi_inf() * (1.0 - ec - self.n * es)
    }

    /// φ̇(t) at one time t ≥ 0.
    pub fn phi_rate(&self, t: f64) -> f64 {
        self.h * self.decay_parts(t).1
    }

    /// φ(t) at every time of `t` (finite, ≥ 0).
    pub fn transient(&self, t: &[f64]) -> Result<Vec<f64>> {
        check_times(t)?;
        Ok(t.iter().map(|&ti| self.phi(ti)).collect())
    }

    /// The characteristic points A (first extremum of φ, t = π/ω_d) and B (second,
    /// t = 2π/ω_d), with H = |Δz| there; none when the response is aperiodic.
    pub fn characteristic_points(&self, l_ab: f64, phi0_deg: f64) -> CharacteristicPoints {
        let phi_inf = self.phi_inf();
        let point = |j: f64, w: f64| {
            let time = j * PI / w;
            let phi = self.phi(time);
            let delta_z = vertical_displacement(phi, phi_inf, l_ab, phi0_deg);
            CharacteristicPoint { time, phi, delta_z, height: delta_z.abs() }
        };
        let w = self.damped_frequency();
        CharacteristicPoints {
            regime: self.regime,
            phi_inf,
            n: self.n,
            k: self.k2.sqrt(),
            damped_frequency: w,
            a: w.map(|w| point(1.0, w)),
            b: w.map(|w| point(2.0, w)),
        }
    }

    /// The amplitude- and phase-frequency characteristic of (6) under a harmonic right-hand
    /// side F e^(iωt): |X/F| = 1/√((c − aω²)² + (bω)²) and arg(X/F) = −atan2(bω, c − aω²),
    /// rad, for each ω ≥ 0 (rad/s). With b = 0 the amplitude is infinite exactly at ω = √(c/a).
    pub fn frequency_response(&self, omega: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        check_omega(omega)?;
        let Coefficients { a, b, c, .. } = self.coefficients;
        let amplitude = omega.iter().map(|&w| 1.0 / (c - a * w * w).hypot(b * w)).collect();
        let phase = omega.iter().map(|&w| -(b * w).atan2(c - a * w * w)).collect();
        Ok((amplitude, phase))
    }

    /// |X(ω)| of the transient x(t) = φ(t) − φ∞ (t ≥ 0), whose Fourier transform is
    /// X(ω) = −φ∞ (iω + 2n)/(k² − ω² + 2inω), without the factor |φ∞|.
    fn spectrum_shape(&self, w: f64) -> f64 {
        let (n, k2) = (self.n, self.k2);
        (w.hypot(2.0 * n)) / (k2 - w * w).hypot(2.0 * n * w)
    }

    /// The angular frequency at which |X(ω)| peaks: √(k√(k² + 8n²) − 4n²), or 0 when that
    /// is not real (heavy damping, k²/n² ≤ √32 − 4).
    pub fn spectrum_peak_frequency(&self) -> f64 {
        let (n2, k2) = (self.n * self.n, self.k2);
        let u = k2.sqrt() * (k2 + 8.0 * n2).sqrt() - 4.0 * n2;
        if u > 0.0 { u.sqrt() } else { 0.0 }
    }

    /// The amplitude spectrum of the transient φ(t) − φ∞ normalised to a peak of 1, at
    /// each ω ≥ 0 (rad/s); its shape does not depend on d. Needs b > 0: an undamped
    /// transient never decays and has no Fourier transform.
    pub fn transient_spectrum(&self, omega: &[f64]) -> Result<Vec<f64>> {
        check_omega(omega)?;
        if self.n <= 0.0 {
            return Err(Error::invalid(
                "b",
                self.coefficients.b,
                "the transient spectrum needs damping (b/a > 0): undamped, φ(t) − φ∞ never decays",
            ));
        }
        let peak = self.spectrum_shape(self.spectrum_peak_frequency());
        Ok(omega.iter().map(|&w| self.spectrum_shape(w) / peak).collect())
    }
}

fn check_times(t: &[f64]) -> Result<()> {
    match t.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(Error::invalid(
            "t",
            v,
            "times must be finite and ≥ 0 s (the transient starts at rest at t = 0)",
        )),
        None => Ok(()),
    }
}

fn check_omega(omega: &[f64]) -> Result<()> {
    match omega.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(Error::invalid("omega", v, "angular frequencies must be finite and ≥ 0 rad/s")),
        None => Ok(()),
    }
}

/// Vertical displacement of the centre of mass from (1) with γ held at γ₀:
/// Δz = l_AB [sin(φ₀ + φ) − sin(φ₀ + φ∞)], φ in rad, φ₀ in degrees.
pub fn vertical_displacement(phi: f64, phi_inf: f64, l_ab: f64, phi0_deg: f64) -> f64 {
    let phi0 = phi0_deg.to_radians();
    l_ab * ((phi0 + phi).sin() - (phi0 + phi_inf).sin())
}

/// One characteristic point of the first oscillation wave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacteristicPoint {
    /// T: its time, s.
    pub time: f64,
    /// φ there, rad.
    pub phi: f64,
    /// Δz there, m (signed).
    pub delta_z: f64,
    /// H = |Δz|, m.
    pub height: f64,
}

/// Regime and the points A and B (MODEL.md §1.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacteristicPoints {
    /// The regime; A and B exist only when underdamped.
    pub regime: Regime,
    /// φ∞ = d/c, rad.
    pub phi_inf: f64,
    /// n = b/(2a), 1/s.
    pub n: f64,
    /// k = √(c/a), rad/s.
    pub k: f64,
    /// ω_d, rad/s, when underdamped.
    pub damped_frequency: Option<f64>,
    /// The first extremum of φ.
    pub a: Option<CharacteristicPoint>,
    /// The second extremum of φ.
    pub b: Option<CharacteristicPoint>,
}

impl CharacteristicPoints {
    /// H or T at A (`at_a`) or at B; None when the response is aperiodic.
    pub fn value(&self, quantity: Quantity, at_a: bool) -> Option<f64> {
        let p = if at_a { self.a } else { self.b }?;
        Some(match quantity {
            Quantity::Height => p.height,
            Quantity::Time => p.time,
        })
    }

    /// A sentence for a user: the points, or why there are none.
    pub fn statement(&self) -> String {
        match (self.a, self.b) {
            (Some(a), Some(b)) => format!(
                "underdamped: A at T = {:.4} s, H = {:.4} m; B at T = {:.4} s, H = {:.4} m",
                a.time, a.height, b.time, b.height
            ),
            _ => format!(
                "the response is aperiodic ({}, n = {:.4e} 1/s ≥ k = {:.4e} rad/s): φ(t) approaches \
                 φ∞ = {:.4e} rad without an extremum, so the points A and B do not exist",
                self.regime.name(),
                self.n,
                self.k,
                self.phi_inf
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn osc(a: f64, b: f64, c: f64, d: f64) -> Oscillator {
        Oscillator::new(Coefficients { a, b, c, d }).unwrap()
    }

    /// The paper's (12) written out directly.
    fn eq12(o: &Oscillator, t: f64) -> f64 {
        let w = (o.k2 - o.n * o.n).sqrt();
        o.h / o.k2 * (1.0 - (-o.n * t).exp() * ((w * t).cos() + o.n / w * (w * t).sin()))
    }

    /// Residual of (6), with φ̈ by a central difference of the exact φ̇.
    fn residual(o: &Oscillator, t: f64) -> f64 {
        let Coefficients { a, b, c, d } = o.coefficients;
        let e = 1e-6;
        let acc = (o.phi_rate(t + e) - o.phi_rate(t - e)) / (2.0 * e);
        (a * acc + b * o.phi_rate(t) + c * o.phi(t) - d) / d.abs()
    }

    #[test]
    fn underdamped_is_the_papers_12() {
        let o = osc(2.0, 0.8, 50.0, 3.0);
        assert_eq!(o.regime(), Regime::Underdamped);
        for t in [0.0, 0.01, 0.3, 1.7, 9.0] {
            assert!((o.phi(t) - eq12(&o, t)).abs() < 1e-14, "t = {t}");
        }
    }

    #[test]
    fn every_regime_solves_6_from_rest() {
        // b² − 4ac < 0, = 0, > 0
        for (b, regime) in
            [(2.0, Regime::Underdamped), (20.0, Regime::CriticallyDamped), (60.0, Regime::Overdamped)]
        {
            let o = osc(2.0, b, 50.0, 3.0);
            assert_eq!(o.regime(), regime);
            assert_eq!(o.phi(0.0), 0.0);
            assert_eq!(o.phi_rate(0.0), 0.0);
            for t in [0.05, 0.4, 2.0, 6.0] {
                assert!(residual(&o, t).abs() < 1e-7, "{regime:?} t = {t}: {}", residual(&o, t));
            }
            assert!((o.phi(200.0) - o.phi_inf()).abs() < 1e-12);
        }
    }

    #[test]
    fn critical_solution_is_exact() {
        let o = osc(1.0, 4.0, 4.0, 8.0); // n = 2, k = 2
        assert_eq!(o.regime(), Regime::CriticallyDamped);
        for t in [0.1f64, 1.0, 3.0] {
            let exact = 2.0 * (1.0 - (-2.0 * t).exp() * (1.0 + 2.0 * t));
            assert!((o.phi(t) - exact).abs() < 1e-15);
        }
        // regimes join continuously across k² = n²
        let below = osc(1.0, 4.0 * (1.0 - 1e-9), 4.0, 8.0);
        let above = osc(1.0, 4.0 * (1.0 + 1e-9), 4.0, 8.0);
        assert_eq!((below.regime(), above.regime()), (Regime::Underdamped, Regime::Overdamped));
        for t in [0.1, 1.0, 3.0] {
            assert!((below.phi(t) - o.phi(t)).abs() < 1e-8);
            assert!((above.phi(t) - o.phi(t)).abs() < 1e-8);
        }
    }

    #[test]
    fn heavy_overdamping_does_not_overflow_or_cancel() {
        let o = osc(1.0, 1e4, 1.0, 1.0);
        assert_eq!(o.regime(), Regime::Overdamped);
        let p = o.phi(5e4);
        assert!(p.is_finite() && p > 0.0 && p < o.phi_inf());
        // n ≫ k: φ follows the slow rate k²/(n + s) ≈ 1e-4; the fast term is gone by t = 1
        for t in [1.0, 1e3, 1e4] {
            let s = (2.5e7f64 - 1.0).sqrt();
            let slow = 1.0 / (5e3 + s);
            let exact = 1.0 - 0.5 * (1.0 + 5e3 / s) * (-slow * t).exp();
            assert!((o.phi(t) - exact).abs() < 1e-14, "t = {t}: {} vs {exact}", o.phi(t));
        }
    }

    #[test]
    fn points_are_the_extrema() {
        let o = osc(2.0, 0.8, 50.0, 3.0);
        let pts = o.characteristic_points(0.5, 15.0);
        let (a, b) = (pts.a.unwrap(), pts.b.unwrap());
        assert!((b.time - 2.0 * a.time).abs() < 1e-15);
        assert!(o.phi_rate(a.time).abs() < 1e-14 && o.phi_rate(b.time).abs() < 1e-14);
        // overshoot at A, undershoot at B, each by e^(−n t) of the static value
        let pinf = o.phi_inf();
        assert!((a.phi - pinf * (1.0 + (-o.n * a.time).exp())).abs() < 1e-14);
        assert!((b.phi - pinf * (1.0 - (-o.n * b.time).exp())).abs() < 1e-14);
        let aperiodic = osc(2.0, 60.0, 50.0, 3.0).characteristic_points(0.5, 15.0);
        assert!(aperiodic.a.is_none() && aperiodic.statement().contains("aperiodic"));
    }

    #[test]
    fn degenerate_coefficients_are_refused() {
        let bad = |a, b, c, d| Oscillator::new(Coefficients { a, b, c, d }).unwrap_err();
        assert!(matches!(bad(0.0, 1.0, 1.0, 1.0), Error::InvalidParameter { name, .. } if name == "a"));
        assert!(matches!(bad(1.0, 1.0, 0.0, 1.0), Error::StaticallyUnstable { .. }));
        assert!(matches!(bad(1.0, 1.0, -3.0, 1.0), Error::StaticallyUnstable { .. }));
        assert!(matches!(bad(1.0, -1.0, 3.0, 1.0), Error::InvalidParameter { name, .. } if name == "b"));
        assert!(matches!(bad(1.0, f64::NAN, 3.0, 1.0), Error::InvalidParameter { name, .. } if name == "b"));
        let o = osc(1.0, 1.0, 3.0, 1.0);
        assert!(o.transient(&[0.0, -1.0]).is_err());
        assert!(o.transient_spectrum(&[f64::NAN]).is_err());
        assert!(osc(1.0, 0.0, 3.0, 1.0).transient_spectrum(&[1.0]).is_err());
    }

    #[test]
    fn unstable_inputs_say_how_large_c1_must_be() {
        let p = Inputs::resolve(&[("c1", 0.0)]).unwrap();
        let e = Oscillator::from_inputs(&p).unwrap_err().to_string();
        assert!(e.contains("c1 >"), "{e}");
    }

    #[test]
    fn frequency_response_matches_the_formula() {
        let o = osc(2.0, 0.8, 50.0, 3.0);
        let (amp, ph) = o.frequency_response(&[0.0, 5.0, 100.0]).unwrap();
        assert!((amp[0] - 1.0 / 50.0).abs() < 1e-15 && ph[0] == 0.0);
        // at ω = √(c/a) the response is in quadrature
        let (amp, ph) = o.frequency_response(&[5.0]).unwrap();
        assert!((amp[0] - 1.0 / 4.0).abs() < 1e-15 && (ph[0] + PI / 2.0).abs() < 1e-15);
    }

    #[test]
    fn spectrum_peaks_at_one() {
        for b in [0.8, 15.0, 60.0] {
            let o = osc(2.0, b, 50.0, 3.0);
            let w0 = o.spectrum_peak_frequency();
            let grid: Vec<f64> = (0..20001).map(|i| i as f64 * 1e-3 * 20.0).collect();
            let s = o.transient_spectrum(&grid).unwrap();
            let max = s.iter().cloned().fold(0.0, f64::max);
            assert!(max <= 1.0 + 1e-12 && max > 1.0 - 1e-5, "b = {b}: {max}");
            assert!((o.transient_spectrum(&[w0]).unwrap()[0] - 1.0).abs() < 1e-15);
        }
    }
}
