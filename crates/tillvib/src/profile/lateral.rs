//! A field across the row (docs/profiles.md, *Across the row*): one random surface
//! z(x, y) of (field, seed, run), read along tracks at any lateral positions y.
//!
//! **Construction: random lateral delays** (a turning-bands method). A run's surface is
//!
//! z(x, y) = R^(−1/2) Σ_{r<R} A_r(x + D + u_r·y),
//!
//! with A_r the run's R independent single-track surfaces of the field (the synthesis of
//! [`super::synth`], noise stream r + 1 of the run, [`super::rng::Stream::Track`]), u_r
//! R independent draws per run from the coherence model's delay distribution
//! ([`Coherence::delay`]) and D = [`MAX_DELAY`] · [`MAX_LATERAL`] a fixed offset that
//! keeps every read at x ≥ 0. Then:
//!
//! - **each track is exactly the field's single-track process**, whatever the delays:
//!   a delay does not change a stationary process's law, and R independent copies
//!   summed and divided by √R are one more copy;
//! - **two tracks Δy apart have the cross-spectrum G_d(n)·ρ(n, Δy) over runs**, with
//!   ρ(n, Δy) = E[cos(2π n u Δy)], the delays' characteristic function at 2π n Δy
//!   ([`Coherence::at`]); it is real and even in Δy, so no track leads another;
//! - **the same surface at every set of positions**: a track depends on its own y, the
//!   run's delays and streams, and on nothing else of the set; at every dx as a single
//!   track does.
//!
//! Given one run's delays the tracks are jointly Gaussian with the covariance of those R
//! directions; over runs the covariance is exact, and the joint law tends to Gaussian as
//! R grows (a joint fourth moment is off by O(1/R)). The delays are drawn per run, so
//! runs stay independent and identically distributed.
//!
//! The limits are their own constructions: [`Coherence::Identical`] reads the run's
//! surface itself at every y (the bits of [`super::Field::sample`]);
//! [`Coherence::Independent`] gives each millimetre of lateral position its own stream.

use rand::RngExt;
use rand_distr::{Exp1, Gamma, StandardNormal};

use super::rng::{Stream, TRACK_KEYS};
use super::spectrum::IsoClass;
use crate::error::{Error, Result, positive};

/// Largest lateral position |y| a track may be read at, m (a 100 m wide machine).
pub const MAX_LATERAL: f64 = 50.0;
/// Delays u are clamped to |u| ≤ this: it changes ρ by at most 2·P(|u| > 10⁵). The
/// models allowed have tails no heavier than Cauchy's: isotropic at w ≥ 1 (at w = 1
/// the bound is 1.3e-5, less for larger w) and parametric at α ≥ 1 (at α = 1 about
/// 1.3e-5·p/Ω_p, less for larger α). The reads reach 5·10⁶ m, where a position still
/// holds 1e-9 m.
pub const MAX_DELAY: f64 = 1e5;
/// Offset D of every read, m: |u·y| ≤ D.
pub const OFFSET: f64 = MAX_DELAY * MAX_LATERAL;
/// Smallest waviness w of an isotropic field across the row (heavier-tailed delays
/// would need a larger [`MAX_DELAY`]).
pub const MIN_ISOTROPIC_W: f64 = 1.0;
/// Most delay directions R per run.
pub const MAX_DIRECTIONS: usize = 256;
/// Default number of delay directions R per run.
pub const DEFAULT_DIRECTIONS: usize = 16;
/// Lateral resolution of [`Coherence::Independent`]: positions this close share a track, m.
pub const INDEPENDENT_RESOLUTION: f64 = 1e-3;
/// First stream key of [`Coherence::Independent`]'s tracks (the direction streams use
/// keys 1 ..= [`MAX_DIRECTIONS`]).
const INDEPENDENT_KEYS: u64 = 1024;

/// How the tracks of a field across the row are correlated: the coherence ρ(n, Δy) of two
/// tracks Δy apart at spatial frequency n (the real cross-spectral density normalised by
/// the tracks' common PSD; the squared-magnitude coherence is ρ²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coherence {
    /// Every track is the same profile: ρ = 1.
    Identical,
    /// Every track its own independent profile: ρ = 0 (positions are rounded to the
    /// millimetre, and two on the same millimetre share a track).
    Independent,
    /// The coherence of an isotropic surface whose tracks have the field's power law
    /// G_d ∝ n^(−w): ρ = 2^(1−ν)/Γ(ν) · s^ν K_ν(s), ν = w/2, s = 2π n |Δy| (w = 2:
    /// s K₁(s)). Exact for an isotropic power-law surface; the band edges of the
    /// tracks' spectrum are the field's own, not an isotropic band's.
    Isotropic,
    /// A survey's own lines ([`super::Measured::across`]), read linearly between them;
    /// only a survey across the row takes it, and it has no model to evaluate
    /// ([`Coherence::at`] gives NaN).
    Surveyed,
    /// The road-vehicle parametric coherence ρ = [1 + (2π n |Δy| / Ω_p)^α]^(−p) (the form
    /// Project Chrono's RandomSurfaceTerrain uses, there with α = the waviness w = 2 and
    /// per-class Ω_p, p: [`Coherence::chrono`]). Valid (positive definite in Δy) for
    /// 0 < α ≤ 2, p > 0.
    Parametric {
        /// Ω_p, dimensionless (2π n Δy is in radians).
        omega_p: f64,
        /// The exponent p.
        p: f64,
        /// The exponent α.
        alpha: f64,
    },
}

impl Coherence {
    /// The parametric coherence, checked: Ω_p ≥ 0.1, p > 0, 1 ≤ α ≤ 2.
    pub fn parametric(omega_p: f64, p: f64, alpha: f64) -> Result<Coherence> {
        positive("omega_p", omega_p)?;
        positive("p", p)?;
        positive("alpha", alpha)?;
        if alpha > 2.0 {
            return Err(Error::invalid(
                "alpha",
                alpha,
                "must be at most 2: beyond it [1 + (2 pi n dy / omega_p)^alpha]^-p is not a \
                 coherence of any surface (not positive definite in dy)",
            ));
        }
        if alpha < 1.0 {
            return Err(Error::invalid(
                "alpha",
                alpha,
                "must be at least 1: below it the delays that build the coherence have tails \
                 heavier than the construction holds (docs/profiles.md, Across the row)",
            ));
        }
        if omega_p < 0.1 {
            return Err(Error::invalid(
                "omega_p",
                omega_p,
                "must be at least 0.1 (the delays scale as 1/omega_p)",
            ));
        }
        Ok(Coherence::Parametric { omega_p, p, alpha })
    }

    /// The parametric coherence with the per-class parameters Project Chrono's
    /// RandomSurfaceTerrain uses for ISO 8608 classes A–E (α = 2); it has none for F–H.
    pub fn chrono(class: IsoClass) -> Result<Coherence> {
        let (omega_p, p) = match class {
            IsoClass::A => (8.5, 3.5),
            IsoClass::B => (5.3, 2.2),
            IsoClass::C => (3.0, 1.3),
            IsoClass::D => (1.6, 0.8),
            IsoClass::E => (0.8, 0.5),
            other => {
                return Err(Error::invalid(
                    "coherence",
                    format!("chrono for class {}", other.letter()),
                    "has published parameters for classes A-E only: give omega_p, p and alpha, \
                     or use isotropic",
                ));
            }
        };
        Coherence::parametric(omega_p, p, 2.0)
    }

    /// The model named `name`: "identical", "independent", "isotropic", "chrono" (the
    /// parameters of ISO class `class`, which the field must have) or "parametric" with
    /// `omega_p`, `p` and `alpha` (given only for it).
    pub fn named(
        name: &str,
        class: Option<IsoClass>,
        omega_p: Option<f64>,
        p: Option<f64>,
        alpha: Option<f64>,
    ) -> Result<Coherence> {
        if (omega_p.is_some() || p.is_some() || alpha.is_some()) && name != "parametric" {
            return Err(Error::invalid(
                "coherence",
                name,
                "takes no omega_p, p or alpha: they belong to coherence \"parametric\"",
            ));
        }
        match name {
            "identical" => Ok(Coherence::Identical),
            "independent" => Ok(Coherence::Independent),
            "isotropic" => Ok(Coherence::Isotropic),
            "surveyed" => Ok(Coherence::Surveyed),
            "chrono" => match class {
                Some(class) => Coherence::chrono(class),
                None => Err(Error::invalid(
                    "coherence",
                    name,
                    "uses the parameters of an ISO 8608 class: build the field with Field.iso8608, \
                     or give coherence \"parametric\" with omega_p, p and alpha",
                )),
            },
            "parametric" => {
                let need = |v: Option<f64>, what: &str| {
                    v.ok_or_else(|| Error::MissingParameter {
                        name: what.into(),
                        hint: "coherence \"parametric\" needs omega_p, p and alpha".into(),
                    })
                };
                Coherence::parametric(need(omega_p, "omega_p")?, need(p, "p")?, need(alpha, "alpha")?)
            }
            other => Err(Error::invalid(
                "coherence",
                other,
                "must be one of identical, independent, isotropic, chrono, parametric, surveyed",
            )),
        }
    }

    /// The name [`Coherence::named`] reads it by ("parametric" for any
    /// [`Coherence::Parametric`], Chrono's class parameters included).
    pub fn name(&self) -> &'static str {
        match self {
            Coherence::Identical => "identical",
            Coherence::Independent => "independent",
            Coherence::Isotropic => "isotropic",
            Coherence::Surveyed => "surveyed",
            Coherence::Parametric { .. } => "parametric",
        }
    }

    /// ρ(n, Δy) of tracks of a field of waviness `w` (used by
    /// [`Coherence::Isotropic`]), n in cycles/m and Δy in m.
    pub fn at(&self, w: f64, n: f64, dy: f64) -> f64 {
        let s = 2.0 * std::f64::consts::PI * (n * dy).abs();
        match *self {
            Coherence::Identical => 1.0,
            Coherence::Independent => {
                if dy == 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Coherence::Isotropic => matern(0.5 * w, s),
            Coherence::Surveyed => f64::NAN,
            Coherence::Parametric { omega_p, p, alpha } => (1.0 + (s / omega_p).powf(alpha)).powf(-p),
        }
    }

    /// One delay u (m per m of lateral position) of a run, drawn with `rng`, for a field
    /// of waviness `w`: a draw whose characteristic function E[cos(s u)] is
    /// [`Coherence::at`] at s = 2π n Δy, clamped to |u| ≤ [`MAX_DELAY`]. 0 for the
    /// limits (they are not built from delays).
    pub fn delay<G: rand::Rng + ?Sized>(&self, w: f64, rng: &mut G) -> f64 {
        let u = match *self {
            Coherence::Identical | Coherence::Independent | Coherence::Surveyed => 0.0,
            // Student's t with w degrees of freedom over √w: Z/√V, V ~ χ²_w
            Coherence::Isotropic => {
                let z: f64 = rng.sample(StandardNormal);
                let v = Gamma::new(0.5 * w, 2.0).map_or(f64::NAN, |g| rng.sample(g));
                z / v.sqrt()
            }
            // a Gamma(p) scale mixture of the symmetric α-stable law with characteristic
            // function exp(−|s|^α), drawn by Chambers–Mallows–Stuck, over Ω_p
            Coherence::Parametric { omega_p, p, alpha } => {
                let g = Gamma::new(p, 1.0).map_or(f64::NAN, |d| rng.sample(d));
                let v = std::f64::consts::PI * (rng.random::<f64>() - 0.5);
                let e: f64 = rng.sample(Exp1);
                let stable = if alpha == 2.0 {
                    2.0 * v.sin() * e.sqrt()
                } else {
                    (alpha * v).sin() / v.cos().powf(1.0 / alpha)
                        * (((1.0 - alpha) * v).cos() / e).powf((1.0 - alpha) / alpha)
                };
                g.powf(1.0 / alpha) * stable / omega_p
            }
        };
        if u.is_nan() { 0.0 } else { u.clamp(-MAX_DELAY, MAX_DELAY) }
    }
}

/// The Matérn correlation 2^(1−ν)/Γ(ν) · s^ν K_ν(s) (1 at s = 0), by the trapezoidal
/// rule on K_ν(s) = ∫₀^∞ exp(−s cosh t) cosh(ν t) dt (an entire integrand decaying
/// double-exponentially: a step of 0.05 is exact to rounding).
fn matern(nu: f64, s: f64) -> f64 {
    if s == 0.0 {
        return 1.0;
    }
    if s > 700.0 {
        return 0.0;
    }
    let h = 0.05;
    // beyond t_max the integrand is below e^(−745) of its start
    let t_max = (745.0 / s + 1.0).acosh() + 1.0;
    let steps = (t_max / h).ceil() as usize;
    let mut sum = 0.5 * (-s).exp();
    for i in 1..=steps {
        let t = i as f64 * h;
        sum += (-s * t.cosh()).exp() * (nu * t).cosh();
    }
    let k = h * sum;
    let log = (1.0 - nu) * std::f64::consts::LN_2 - libm::lgamma(nu) + nu * s.ln() + k.ln();
    log.exp().min(1.0)
}

/// The delays of run `run` of `seed`, `directions` of them, for `coherence` on a field
/// of waviness `w` ([`Stream::TrackDelays`]).
pub fn delays(coherence: &Coherence, w: f64, seed: u64, run: u64, directions: usize) -> Vec<f64> {
    let mut rng = Stream::TrackDelays.rng(seed, run);
    (0..directions).map(|_| coherence.delay(w, &mut rng)).collect()
}

/// The stream key of direction `r` (< [`MAX_DIRECTIONS`]).
pub fn direction_key(r: usize) -> u64 {
    r as u64 + 1
}

/// The stream key of [`Coherence::Independent`]'s track at `y` (|y| ≤ [`MAX_LATERAL`]):
/// its millimetre.
pub fn independent_key(y: f64) -> u64 {
    let mm = (y / INDEPENDENT_RESOLUTION).round() + MAX_LATERAL / INDEPENDENT_RESOLUTION;
    let key = INDEPENDENT_KEYS + mm as u64;
    debug_assert!(key < TRACK_KEYS);
    key
}

/// Checks lateral positions: finite, within ±[`MAX_LATERAL`] m, at least one.
pub fn check_positions(positions: &[f64]) -> Result<()> {
    if positions.is_empty() {
        return Err(Error::invalid("positions", "[]", "give at least one lateral position, m"));
    }
    check_lateral("positions", positions)
}

/// Checks that every value of `values` (named `name[i]`) is a finite lateral position
/// within ±[`MAX_LATERAL`] m: the tracks read and a survey's lines.
pub fn check_lateral(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|y| !y.is_finite() || y.abs() > MAX_LATERAL) {
        Some(i) => Err(Error::invalid(
            format!("{name}[{i}]"),
            values[i],
            format!("must be a finite lateral position within +-{MAX_LATERAL} m"),
        )),
        None => Ok(()),
    }
}

/// Checks a number of delay directions: 1 ..= [`MAX_DIRECTIONS`].
pub fn check_directions(directions: usize) -> Result<()> {
    check_components("directions", directions)
}

/// Checks a number of random components per run (`parameter`: the surface's delay
/// directions, the soil's lateral modes): 1 to [`MAX_DIRECTIONS`].
pub fn check_components(parameter: &str, count: usize) -> Result<()> {
    if count == 0 || count > MAX_DIRECTIONS {
        return Err(Error::invalid(
            parameter,
            count,
            format!("must be 1 to {MAX_DIRECTIONS} (default {DEFAULT_DIRECTIONS})"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_matern_quadrature_is_the_closed_forms() {
        // ν = 1/2: e^(−s); ν = 3/2: (1 + s) e^(−s); ν = 5/2: (1 + s + s²/3) e^(−s)
        for s in [1e-9_f64, 1e-4, 0.01, 0.3, 1.0, 2.5, 7.0, 20.0, 60.0] {
            let e = (-s).exp();
            for (nu, want) in [(0.5, e), (1.5, (1.0 + s) * e), (2.5, (1.0 + s + s * s / 3.0) * e)] {
                let got = matern(nu, s);
                assert!((got - want).abs() <= 1e-13 + 1e-12 * want, "nu {nu}, s {s}: {got} vs {want}");
            }
        }
        assert_eq!(matern(1.0, 0.0), 1.0);
    }

    /// E[cos(s u)] over `draws` delays against `Coherence::at`, within 4 standard errors
    /// plus the clamp's bias: |u| ≤ MAX_DELAY moves E[cos(s u)] by at most 2 P(|u| >
    /// MAX_DELAY), and the heaviest tail tested, Student's t at w = 1 (a Cauchy law of
    /// scale 1), has P(|u| > t) ≤ 2/(π t).
    fn characteristic_function_matches(c: Coherence, w: f64) {
        let clamp = 4.0 / (std::f64::consts::PI * MAX_DELAY);
        let draws = 40_000;
        let mut rng = Stream::TrackDelays.rng(7, 3);
        let u: Vec<f64> = (0..draws).map(|_| c.delay(w, &mut rng)).collect();
        for &n_dy in &[0.01, 0.05, 0.2, 0.5, 1.0, 3.0] {
            let s = 2.0 * std::f64::consts::PI * n_dy;
            let v: Vec<f64> = u.iter().map(|u| (s * u).cos()).collect();
            let mean = v.iter().sum::<f64>() / draws as f64;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
            let se = sd / (draws as f64).sqrt();
            let want = c.at(w, n_dy, 1.0);
            assert!(
                (mean - want).abs() < 4.0 * se + clamp,
                "{c:?} w {w}, n dy {n_dy}: {mean} vs {want} (se {se})"
            );
        }
    }

    #[test]
    fn the_delays_characteristic_function_is_the_coherence() {
        for w in [1.0, 1.5, 2.0, 3.0] {
            characteristic_function_matches(Coherence::Isotropic, w);
        }
        for class in [IsoClass::A, IsoClass::C, IsoClass::E] {
            characteristic_function_matches(Coherence::chrono(class).unwrap(), 2.0);
        }
        for alpha in [1.0, 1.3, 1.6] {
            characteristic_function_matches(Coherence::parametric(2.0, 0.9, alpha).unwrap(), 2.0);
        }
    }

    #[test]
    fn invalid_coherences_and_positions_name_the_parameter() {
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other}"),
        };
        assert_eq!(name(Coherence::parametric(1.0, 1.0, 2.5).unwrap_err()), "alpha");
        assert_eq!(name(Coherence::parametric(1.0, 1.0, 0.9).unwrap_err()), "alpha");
        assert_eq!(name(Coherence::parametric(0.05, 1.0, 2.0).unwrap_err()), "omega_p");
        assert_eq!(name(Coherence::parametric(-1.0, 1.0, 2.0).unwrap_err()), "omega_p");
        assert_eq!(name(Coherence::parametric(1.0, f64::NAN, 2.0).unwrap_err()), "p");
        assert_eq!(name(Coherence::chrono(IsoClass::F).unwrap_err()), "coherence");
        assert_eq!(name(check_positions(&[0.0, 51.0]).unwrap_err()), "positions[1]");
        assert_eq!(name(check_positions(&[f64::NAN]).unwrap_err()), "positions[0]");
        assert_eq!(name(check_positions(&[]).unwrap_err()), "positions");
        assert_eq!(name(check_directions(0).unwrap_err()), "directions");
        assert_eq!(name(check_directions(MAX_DIRECTIONS + 1).unwrap_err()), "directions");
    }

    #[test]
    fn independent_keys_are_the_millimetres_and_apart_from_the_directions() {
        assert_eq!(independent_key(0.0), independent_key(0.0004));
        assert_ne!(independent_key(0.0), independent_key(0.001));
        assert!(independent_key(-MAX_LATERAL) > direction_key(MAX_DIRECTIONS - 1));
        assert!(independent_key(MAX_LATERAL) < TRACK_KEYS);
    }
}
