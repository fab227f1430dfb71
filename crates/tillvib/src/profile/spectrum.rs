//! ISO 8608 displacement spectra (docs/model.md §3): the road classes A–H, the ISO-form
//! power law `G_d(n) = G_d(n0) (n/n0)^(-w)` over a band, its integrals and the
//! conversion to the angular-frequency PSD `Φ(Ω)` quoted by other tools.

use crate::error::{Error, Result, finite, non_negative, positive};

/// Reference spatial frequency of ISO 8608, cycles/m.
pub const N0: f64 = 0.1;

/// Reference angular spatial frequency used by tools that quote `Φ(Ω)`, rad/m.
pub const OMEGA0: f64 = 1.0;

/// An ISO 8608 road class, A (smoothest) to H (roughest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IsoClass {
    /// k = 0, `G_d(n0)` = 16e-6 m³.
    A,
    /// k = 1, 64e-6 m³.
    B,
    /// k = 2, 256e-6 m³.
    C,
    /// k = 3, 1024e-6 m³.
    D,
    /// k = 4, 4096e-6 m³.
    E,
    /// k = 5, 16384e-6 m³.
    F,
    /// k = 6, 65536e-6 m³.
    G,
    /// k = 7, 262144e-6 m³.
    H,
}

impl IsoClass {
    /// Every class, A to H.
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// The class index k: 0 for A … 7 for H.
    pub fn index(self) -> u32 {
        self as u32
    }

    /// The class letter, `'A'` … `'H'`.
    pub fn letter(self) -> char {
        char::from(b'A' + self as u8)
    }

    /// Parses a class letter (either case).
    pub fn from_letter(s: &str) -> Result<IsoClass> {
        let t = s.trim();
        let mut chars = t.chars();
        if let (Some(c), None) = (chars.next(), chars.next()) {
            let up = c.to_ascii_uppercase();
            if let Some(cls) = IsoClass::ALL.iter().copied().find(|k| k.letter() == up) {
                return Ok(cls);
            }
        }
        Err(Error::invalid(
            "class",
            format!("{s:?}"),
            "must be one of the ISO 8608 classes A, B, C, D, E, F, G, H",
        ))
    }

    /// The class's geometric-mean displacement PSD at n0 = 0.1 cycles/m:
    /// `G_d(n0) = 16·4^k × 1e-6` m³ (docs/model.md §3).
    pub fn gd0(self) -> f64 {
        16.0e-6 * 4f64.powi(self.index() as i32)
    }

    /// The class's lower and upper limits of `G_d(n0)`, m³ (a factor 2 each side of the
    /// geometric mean; ISO 8608 gives class A no lower limit, reported here as 8e-6).
    pub fn gd0_limits(self) -> (f64, f64) {
        (0.5 * self.gd0(), 2.0 * self.gd0())
    }

    /// The angular-frequency PSD at Ω0 = 1 rad/m of this class with waviness `w`:
    /// `Φ(Ω) = G_d(Ω/2π)/(2π)`, so `Φ(Ω0) = G_d(n0)/(2π) · (Ω0/(2π n0))^(-w)`.
    /// For class A, w = 2 this is 16e-6 · 0.02π = 1.005e-6 m³, the 1.0e-6 of docs/model.md §3.
    pub fn phi0(self, w: f64) -> f64 {
        phi_from_gd(self.gd0(), w, OMEGA0)
    }
}

/// `Φ(Ω) = G_d(Ω/2π)/(2π)` of an unbounded ISO-form spectrum with `G_d(n0) = gd0`.
pub fn phi_from_gd(gd0: f64, w: f64, omega: f64) -> f64 {
    let n = omega / (2.0 * std::f64::consts::PI);
    gd0 * (n / N0).powf(-w) / (2.0 * std::f64::consts::PI)
}

/// Largest waviness w an ISO-form spectrum takes.
pub const MAX_WAVINESS: f64 = 10.0;

/// An ISO-form displacement spectrum over a band: `G_d(n) = gd0 (n/n0)^(-w)` for
/// n_min ≤ n ≤ n_max and 0 elsewhere. One-sided, m³ (m² per cycle/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoSpectrum {
    gd0: f64,
    w: f64,
    n_min: f64,
    n_max: f64,
}

impl IsoSpectrum {
    /// Validates `gd0 ≥ 0`, `0 ≤ w ≤ MAX_WAVINESS` and `0 < n_min < n_max` (finite).
    pub fn new(gd0: f64, w: f64, band: (f64, f64)) -> Result<IsoSpectrum> {
        non_negative("gd0", gd0)?;
        non_negative("w", w)?;
        if w > MAX_WAVINESS {
            return Err(Error::invalid(
                "w",
                w,
                format!(
                    "is beyond the model's range: the waviness is at most {MAX_WAVINESS} (ISO 8608's is 2, \
                     measured fields 1.5 to 3.5); a larger one puts an astronomic RMS at the band's low end"
                ),
            ));
        }
        let (n_min, n_max) = band;
        positive("band.n_min", n_min)?;
        finite("band.n_max", n_max)?;
        if n_max <= n_min {
            return Err(Error::invalid(
                "band",
                format!("({n_min}, {n_max})"),
                "is empty: give (n_min, n_max) in cycles/m with n_max > n_min",
            ));
        }
        Ok(IsoSpectrum { gd0, w, n_min, n_max })
    }

    /// `G_d(n0)`, m³.
    pub fn gd0(&self) -> f64 {
        self.gd0
    }

    /// The waviness exponent w.
    pub fn w(&self) -> f64 {
        self.w
    }

    /// (n_min, n_max), cycles/m.
    pub fn band(&self) -> (f64, f64) {
        (self.n_min, self.n_max)
    }

    /// One-sided `G_d(n)`, m³; 0 outside the band (and for NaN).
    pub fn psd_at(&self, n: f64) -> f64 {
        if n >= self.n_min && n <= self.n_max { self.gd0 * (n / N0).powf(-self.w) } else { 0.0 }
    }

    /// `∫ G_d dn` over `[a, b] ∩ band`, m² (exact, in closed form; 0 for an empty range).
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let lo = a.max(self.n_min);
        let hi = b.min(self.n_max);
        if hi <= lo || self.gd0 == 0.0 {
            return 0.0;
        }
        // ∫ gd0 (n/n0)^-w dn = gd0 n0 (lo/n0)^s (e^{s L} - 1)/s, s = 1 - w, L = ln(hi/lo):
        // expm1 keeps it exact near w = 1, where the primitive turns into a logarithm.
        let s = 1.0 - self.w;
        let l = (hi / lo).ln();
        let factor = if s == 0.0 { l } else { (s * l).exp_m1() / s };
        self.gd0 * N0 * (lo / N0).powf(s) * factor
    }

    /// The variance `∫ G_d dn` over the band, m².
    pub fn variance(&self) -> f64 {
        self.integral(self.n_min, self.n_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_table_is_16_times_4_to_the_k_micro() {
        let expected = [16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0];
        for (cls, want) in IsoClass::ALL.iter().zip(expected) {
            assert!((cls.gd0() / 1e-6 - want).abs() < 1e-9 * want, "{cls:?}");
        }
        assert_eq!(IsoClass::from_letter("c").unwrap(), IsoClass::C);
        assert_eq!(IsoClass::H.letter(), 'H');
        assert!(IsoClass::from_letter("I").unwrap_err().to_string().contains("class"));
        assert!(IsoClass::from_letter("AB").is_err());
    }

    #[test]
    fn phi_conversion_class_a() {
        // Independent hand derivation: n = 1/(2π), (n/n0)^-2 = (0.2π)^2, divided by 2π
        // gives 16e-6 · 0.02π.
        let phi = IsoClass::A.phi0(2.0);
        assert!((phi - 16e-6 * 0.02 * std::f64::consts::PI).abs() < 1e-18);
        // docs/model.md §3 quotes 1.0e-6 m³: that is this value to two significant figures.
        assert!((phi - 1.0e-6).abs() < 0.01e-6);
        // Each class is 4 times the previous one in Φ too.
        assert!((IsoClass::B.phi0(2.0) / phi - 4.0).abs() < 1e-12);
    }

    #[test]
    fn integral_matches_closed_forms() {
        let s = IsoSpectrum::new(256e-6, 2.0, (0.05, 10.0)).unwrap();
        // w = 2: gd0 n0² (1/n_min - 1/n_max)
        let want = 256e-6 * 0.01 * (1.0 / 0.05 - 1.0 / 10.0);
        assert!((s.variance() - want).abs() < 1e-14 * want);
        // w = 1: gd0 n0 ln(n_max/n_min), and continuity just beside it.
        let s1 = IsoSpectrum::new(1e-4, 1.0, (0.1, 5.0)).unwrap();
        let want1 = 1e-4 * 0.1 * (50f64).ln();
        assert!((s1.variance() - want1).abs() < 1e-14 * want1);
        let s1b = IsoSpectrum::new(1e-4, 1.0 + 1e-9, (0.1, 5.0)).unwrap();
        assert!((s1b.variance() - want1).abs() < 1e-8 * want1);
        // w = 0: white, gd0 (n_max - n_min).
        let s0 = IsoSpectrum::new(2e-6, 0.0, (0.5, 2.5)).unwrap();
        assert!((s0.variance() - 4e-6).abs() < 1e-18);
        // additivity over a split
        let a = s.integral(0.0, 0.3) + s.integral(0.3, 100.0);
        assert!((a - s.variance()).abs() < 1e-14 * want);
        assert_eq!(s.psd_at(0.01), 0.0);
        assert_eq!(s.psd_at(11.0), 0.0);
        assert!((s.psd_at(0.1) - 256e-6).abs() < 1e-18);
        assert!((s.psd_at(0.2) - 64e-6).abs() < 1e-18);
    }

    #[test]
    fn bad_spectral_parameters_are_named() {
        let e = IsoSpectrum::new(-1.0, 2.0, (0.1, 1.0)).unwrap_err().to_string();
        assert!(e.contains("gd0"), "{e}");
        assert!(IsoSpectrum::new(1.0, f64::NAN, (0.1, 1.0)).unwrap_err().to_string().contains("`w`"));
        assert!(IsoSpectrum::new(1.0, -0.5, (0.1, 1.0)).is_err());
        let e = IsoSpectrum::new(1.0, 2.0, (1.0, 1.0)).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
        assert!(IsoSpectrum::new(1.0, 2.0, (0.0, 1.0)).unwrap_err().to_string().contains("n_min"));
        assert!(IsoSpectrum::new(1.0, 2.0, (0.1, f64::INFINITY)).is_err());
    }
}
