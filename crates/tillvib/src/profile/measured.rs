//! Surveyed (measured) profiles (docs/model.md §3): validation, resampling onto an even
//! spacing, and their spectral summary.
//!
//! A survey gives heights `z` at increasing positions `x`, possibly unevenly spaced.
//! Sampling it at spacing dx is linear interpolation at `x[0] + i·dx`; it is the same
//! whatever seed and run are asked for (a measured field is one fixed surface). Its
//! `psd_at` is a Welch estimate (Hann segments, 50 % overlap) of the survey resampled at
//! its mean spacing, over the band that estimate resolves.

use realfft::RealFftPlanner;

use crate::error::{Error, Result};

/// A validated survey and its Welch spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    x: Vec<f64>,
    z: Vec<f64>,
    /// Welch PSD at n_k = k·psd_dn, k = 0..psd.len()
    psd: Vec<f64>,
    psd_dn: f64,
    variance: f64,
}

impl Measured {
    /// Validates: at least two points, equal lengths, finite, x strictly increasing.
    pub fn new(x: &[f64], z: &[f64]) -> Result<Measured> {
        if x.len() != z.len() {
            return Err(Error::invalid(
                "z",
                format!("{} heights", z.len()),
                format!("must have one height per position ({} positions in x)", x.len()),
            ));
        }
        if x.len() < 2 {
            return Err(Error::invalid(
                "x",
                format!("{} point(s)", x.len()),
                "a measured profile needs at least two points",
            ));
        }
        for (name, v) in [("x", x), ("z", z)] {
            if let Some(i) = v.iter().position(|a| !a.is_finite()) {
                return Err(Error::invalid(format!("{name}[{i}]"), v[i], "must be a finite number"));
            }
        }
        if let Some(i) = x.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::invalid(
                format!("x[{}]", i + 1),
                x[i + 1],
                format!("positions must be strictly increasing (x[{i}] = {})", x[i]),
            ));
        }
        let mut m = Measured { x: x.to_vec(), z: z.to_vec(), psd: Vec::new(), psd_dn: 0.0, variance: 0.0 };
        m.analyse();
        Ok(m)
    }

    /// The positions as given, m.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The heights as given, m.
    pub fn z(&self) -> &[f64] {
        &self.z
    }

    /// Surveyed length x_last − x_first, m.
    pub fn span(&self) -> f64 {
        self.x[self.x.len() - 1] - self.x[0]
    }

    /// Mean spacing of the survey, m.
    pub fn mean_spacing(&self) -> f64 {
        self.span() / (self.x.len() - 1) as f64
    }

    /// Linear interpolation at `x[0] + i·dx` for i = 0..out.len(); positions beyond the
    /// survey (only by rounding, after validation) take the last height.
    pub fn resample_into(&self, dx: f64, out: &mut [f64]) {
        let x0 = self.x[0];
        let last = self.x.len() - 1;
        let mut seg = 0;
        for (i, o) in out.iter_mut().enumerate() {
            let xi = x0 + i as f64 * dx;
            while seg + 1 < last && self.x[seg + 1] <= xi {
                seg += 1;
            }
            let (xa, xb) = (self.x[seg], self.x[seg + 1]);
            let t = ((xi - xa) / (xb - xa)).clamp(0.0, 1.0);
            *o = self.z[seg] + t * (self.z[seg + 1] - self.z[seg]);
        }
    }

    /// The band the Welch estimate resolves: (1/segment length, 1/(2·mean spacing)).
    pub fn band(&self) -> (f64, f64) {
        (self.psd_dn, (self.psd.len() - 1) as f64 * self.psd_dn)
    }

    /// Welch estimate of G_d(n), m³, linearly interpolated; 0 outside [`Self::band`].
    pub fn psd_at(&self, n: f64) -> f64 {
        let (lo, hi) = self.band();
        if !(n >= lo && n <= hi) {
            return 0.0;
        }
        let t = n / self.psd_dn;
        let k = (t.floor() as usize).min(self.psd.len() - 2);
        let f = t - k as f64;
        self.psd[k] + f * (self.psd[k + 1] - self.psd[k])
    }

    /// Variance of the heights (about their mean) resampled at the mean spacing, m².
    pub fn variance(&self) -> f64 {
        self.variance
    }

    fn analyse(&mut self) {
        let d = self.mean_spacing();
        let n = self.x.len();
        let mut even = vec![0.0; n];
        self.resample_into(d, &mut even);
        let mean = even.iter().sum::<f64>() / n as f64;
        self.variance = even.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        // segments of a power of two, about a quarter of the record (at least 2 samples)
        let seg = if n >= 32 { prev_power_of_two(n / 4) } else { prev_power_of_two(n) }.max(2);
        let window: Vec<f64> =
            (0..seg).map(|i| (std::f64::consts::PI * i as f64 / seg as f64).sin().powi(2)).collect();
        let w2: f64 = window.iter().map(|w| w * w).sum();
        let mut planner = RealFftPlanner::<f64>::new();
        let r2c = planner.plan_fft_forward(seg);
        let mut buf = r2c.make_input_vec();
        let mut spec = r2c.make_output_vec();
        let mut acc = vec![0.0; seg / 2 + 1];
        let hop = (seg / 2).max(1);
        let mut count = 0usize;
        let mut start = 0;
        while start + seg <= n {
            let part = &even[start..start + seg];
            let m = part.iter().sum::<f64>() / seg as f64;
            for ((b, v), w) in buf.iter_mut().zip(part).zip(&window) {
                *b = (v - m) * w;
            }
            let _ = r2c.process(&mut buf, &mut spec);
            for (a, c) in acc.iter_mut().zip(&spec) {
                *a += c.norm_sqr();
            }
            count += 1;
            start += hop;
        }
        let half = seg / 2;
        let scale = d / (w2 * count.max(1) as f64);
        self.psd = acc
            .iter()
            .enumerate()
            .map(|(k, a)| if k == 0 || k == half { a * scale } else { 2.0 * a * scale })
            .collect();
        self.psd_dn = 1.0 / (seg as f64 * d);
    }
}

fn prev_power_of_two(n: usize) -> usize {
    if n == 0 { 1 } else { 1 << (usize::BITS - 1 - n.leading_zeros()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uneven_survey_is_linearly_interpolated() {
        let x = [0.0, 0.1, 0.35, 1.0];
        let z = [0.0, 0.01, -0.04, 0.02];
        let m = Measured::new(&x, &z).unwrap();
        let mut out = vec![0.0; 11];
        m.resample_into(0.1, &mut out);
        // x = 0.2 lies 0.4 of the way from 0.1 to 0.35: 0.01 + 0.4·(−0.05) = −0.01
        assert!((out[2] + 0.01).abs() < 1e-15);
        // x = 0.5: 0.15/0.65 from 0.35 to 1.0
        assert!((out[5] - (-0.04 + 0.15 / 0.65 * 0.06)).abs() < 1e-15);
        assert_eq!(out[0], 0.0);
        assert!((out[10] - 0.02).abs() < 1e-15);
        assert!((m.span() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn sine_survey_spectrum_and_variance() {
        // a sine of amplitude a at n = 1 cycle/m: variance a²/2; its Welch PSD integrates
        // to a²/2 (Hann is energy preserving on average) and peaks at 1 cycle/m.
        let d = 0.01;
        let a = 0.02;
        let x: Vec<f64> = (0..4096).map(|i| i as f64 * d).collect();
        let z: Vec<f64> = x.iter().map(|x| a * (2.0 * std::f64::consts::PI * x).sin()).collect();
        let m = Measured::new(&x, &z).unwrap();
        assert!((m.variance() / (a * a / 2.0) - 1.0).abs() < 0.01);
        let (lo, hi) = m.band();
        let integral: f64 = m.psd.iter().sum::<f64>() * m.psd_dn;
        assert!((integral / (a * a / 2.0) - 1.0).abs() < 0.02, "{integral}");
        assert!(m.psd_at(1.0) > 100.0 * m.psd_at(3.0));
        assert!(lo > 0.0 && (hi - 50.0).abs() < 1e-9);
        assert_eq!(m.psd_at(hi * 1.01), 0.0);
    }

    #[test]
    fn bad_surveys_say_why() {
        assert!(Measured::new(&[0.0], &[0.0]).unwrap_err().to_string().contains("at least two"));
        assert!(Measured::new(&[0.0, 1.0], &[0.0]).unwrap_err().to_string().contains("one height"));
        let e = Measured::new(&[0.0, 1.0, 1.0], &[0.0; 3]).unwrap_err().to_string();
        assert!(e.contains("x[2]") && e.contains("strictly increasing"), "{e}");
        assert!(Measured::new(&[0.0, f64::NAN], &[0.0; 2]).unwrap_err().to_string().contains("x[1]"));
        assert!(Measured::new(&[0.0, 1.0], &[0.0, f64::INFINITY]).unwrap_err().to_string().contains("z[1]"));
    }
}
