//! Surveyed (measured) profiles (docs/model.md §3): validation, resampling onto an even
//! spacing, and their spectral summary.
//!
//! A survey gives heights `z` at increasing positions `x`, possibly unevenly spaced.
//! Sampling it at spacing dx is linear interpolation at `x[0] + i·dx`; it is the same
//! whatever seed and run are asked for (a measured field is one fixed surface). Its
//! `psd_at` is a Welch estimate (Hann segments, 50 % overlap) of the survey resampled at
//! its mean spacing, over the band that estimate resolves.
//!
//! A survey across the row holds parallel lines at lateral positions y_0 < … < y_L−1
//! spanning 0, each with heights on the common x (docs/model.md §3.9). A track at y
//! between two lines is their blend, (1 − t) z_j + t z_j+1 with t = (y − y_j)/(y_j+1 −
//! y_j), point by point on x, then resampled as one line; so a line's own position reads
//! it bit for bit, and the field's one track (everything that reads one) is the blend at
//! y = 0.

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
    /// The parallel lines of a survey across the row (`z` is then their track at y = 0).
    lines: Option<Lines>,
}

/// Parallel surveyed lines: lateral positions `y`, heights `z` line after line on x.
#[derive(Debug, Clone, PartialEq)]
struct Lines {
    y: Vec<f64>,
    z: Vec<f64>,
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
        let mut m = Measured {
            x: x.to_vec(),
            z: z.to_vec(),
            psd: Vec::new(),
            psd_dn: 0.0,
            variance: 0.0,
            lines: None,
        };
        m.analyse();
        Ok(m)
    }

    /// A survey across the row: lines at strictly increasing lateral positions `y` (m,
    /// at least two, spanning 0, within ±[`super::lateral::MAX_LATERAL`]), `z` their
    /// heights line after line, `x.len()` each, on the common positions `x` (validated
    /// as [`Self::new`]'s). Its one track, `z()`, spectrum and variance are the track
    /// at y = 0.
    pub fn across(x: &[f64], y: &[f64], z: &[f64]) -> Result<Measured> {
        if y.len() < 2 {
            return Err(Error::invalid(
                "y",
                format!("{} line(s)", y.len()),
                "a survey across the row needs at least two lines (one line is a survey without y)",
            ));
        }
        super::lateral::check_lateral("y", y)?;
        if let Some(i) = y.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::invalid(
                format!("y[{}]", i + 1),
                y[i + 1],
                format!("the lines' positions must be strictly increasing (y[{i}] = {})", y[i]),
            ));
        }
        if y[0] > 0.0 || y[y.len() - 1] < 0.0 {
            return Err(Error::invalid(
                "y",
                format!("{} to {} m", y[0], y[y.len() - 1]),
                "the lines must span y = 0, the track a simulation rides on (shift y so that 0 is \
                 the implement's track)",
            ));
        }
        let n = x.len();
        if z.len() != n * y.len() {
            return Err(Error::invalid(
                "z",
                format!("{} heights", z.len()),
                format!("must be one row of {n} heights (one per x) for each of the {} lines", y.len()),
            ));
        }
        if let Some(k) = z.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("z[{}][{}]", k / n.max(1), k % n.max(1)),
                z[k],
                "must be a finite number",
            ));
        }
        let lines = Lines { y: y.to_vec(), z: z.to_vec() };
        let mut m = Measured::new(x, &lines.blend(0.0, n))?;
        m.lines = Some(lines);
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

    /// This survey's one track (the line at y = 0 of a survey across the row) without
    /// the lines: what reads one track needs no more.
    pub fn one_track(&self) -> Measured {
        Measured {
            x: self.x.clone(),
            z: self.z.clone(),
            psd: self.psd.clone(),
            psd_dn: self.psd_dn,
            variance: self.variance,
            lines: None,
        }
    }

    /// The lateral positions of a survey's lines, m (None for one line).
    pub fn lines_y(&self) -> Option<&[f64]> {
        self.lines.as_ref().map(|l| l.y.as_slice())
    }

    /// The heights of a survey's lines, m, line after line, `x().len()` each (None for
    /// one line).
    pub fn lines_z(&self) -> Option<&[f64]> {
        self.lines.as_ref().map(|l| l.z.as_slice())
    }

    /// Tracks at lateral `positions` (within the outer lines), `out.len() /
    /// positions.len()` heights each at `x[0] + i·dx`, row after row: each the blend of
    /// the two lines beside it, resampled as [`Self::resample_into`] does (the module
    /// docs). An error naming the position outside the lines; one line is read at every
    /// position only through the identical coherence, not here.
    pub fn tracks_into(&self, positions: &[f64], dx: f64, out: &mut [f64]) -> Result<()> {
        let lines = self.lines.as_ref().ok_or_else(|| {
            Error::invalid(
                "coherence",
                "surveyed",
                "reads a survey of parallel lines: this one is one line (give y and a row of z per line)",
            )
        })?;
        let (lo, hi) = (lines.y[0], lines.y[lines.y.len() - 1]);
        if let Some(i) = positions.iter().position(|p| !(*p >= lo && *p <= hi)) {
            return Err(Error::invalid(
                format!("positions[{i}]"),
                positions[i],
                format!("must be within the survey's lines, {lo} to {hi} m (a survey is not extrapolated)"),
            ));
        }
        let samples = out.len() / positions.len().max(1);
        for (row, &p) in out.chunks_mut(samples.max(1)).zip(positions) {
            resample(&self.x, &lines.blend(p, self.x.len()), dx, row);
        }
        Ok(())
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
        resample(&self.x, &self.z, dx, out);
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

impl Lines {
    /// The track at lateral position `y` (within the lines) on the survey's `n` x:
    /// (1 − t) z_j + t z_j+1 between the lines j, j + 1 beside it, so that t = 0 and t = 1
    /// give a line's own heights exactly.
    fn blend(&self, y: f64, n: usize) -> Vec<f64> {
        let last = self.y.len() - 1;
        let j = self.y[..last].iter().rposition(|&yj| yj <= y).unwrap_or(0);
        let t = ((y - self.y[j]) / (self.y[j + 1] - self.y[j])).clamp(0.0, 1.0);
        let (a, b) = (&self.z[j * n..(j + 1) * n], &self.z[(j + 1) * n..(j + 2) * n]);
        a.iter().zip(b).map(|(a, b)| (1.0 - t) * a + t * b).collect()
    }
}

/// Linear interpolation of heights `z` at positions `x` at `x[0] + i·dx` for i =
/// 0..out.len(); positions beyond the survey (only by rounding, after validation) take
/// the last height.
fn resample(x: &[f64], z: &[f64], dx: f64, out: &mut [f64]) {
    let x0 = x[0];
    let last = x.len() - 1;
    let mut seg = 0;
    for (i, o) in out.iter_mut().enumerate() {
        let xi = x0 + i as f64 * dx;
        while seg + 1 < last && x[seg + 1] <= xi {
            seg += 1;
        }
        let (xa, xb) = (x[seg], x[seg + 1]);
        let t = ((xi - xa) / (xb - xa)).clamp(0.0, 1.0);
        *o = z[seg] + t * (z[seg + 1] - z[seg]);
    }
}

fn prev_power_of_two(n: usize) -> usize {
    if n == 0 { 1 } else { 1 << (usize::BITS - 1 - n.leading_zeros()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three lines at y = −0.76, 0, 0.76 m on an uneven x: z_j = (j + 1)·sin(x)/100.
    fn three_lines() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..40).map(|i| i as f64 * 0.25 + 0.01 * (i % 3) as f64).collect();
        let y = vec![-0.76, 0.0, 0.76];
        let z = (0..3).flat_map(|j| x.iter().map(move |x| (j + 1) as f64 * x.sin() / 100.0)).collect();
        (x, y, z)
    }

    #[test]
    fn a_survey_across_the_row_reads_its_lines_and_blends_between_them() {
        let (x, y, z) = three_lines();
        let m = Measured::across(&x, &y, &z).unwrap();
        let n = x.len();
        let (dx, samples) = (0.1, 90);
        // each line's own position reads it as a one-line survey of it, bit for bit
        let mut rows = vec![0.0; 3 * samples];
        m.tracks_into(&y, dx, &mut rows).unwrap();
        for (j, row) in rows.chunks(samples).enumerate() {
            let mut want = vec![0.0; samples];
            Measured::new(&x, &z[j * n..(j + 1) * n]).unwrap().resample_into(dx, &mut want);
            assert!(crate::profile::same_bits(row, &want), "line {j}");
        }
        // its one track is the line at y = 0
        assert!(crate::profile::same_bits(m.z(), &z[n..2 * n]));
        // between lines, the blend: a quarter of the way from y = 0 to 0.76 is 2.25 sin x
        let mut mid = vec![0.0; samples];
        m.tracks_into(&[0.19], dx, &mut mid).unwrap();
        let mut want = vec![0.0; samples];
        let quarter: Vec<f64> = x.iter().map(|x| 2.25 * x.sin() / 100.0).collect();
        resample(&x, &quarter, dx, &mut want);
        for (a, b) in mid.iter().zip(&want) {
            assert!((a - b).abs() < 1e-16, "{a} vs {b}");
        }
        // a track's bits whatever the other positions
        let mut among = vec![0.0; 3 * samples];
        m.tracks_into(&[-0.5, 0.19, 0.76], dx, &mut among).unwrap();
        assert!(crate::profile::same_bits(&among[samples..2 * samples], &mid));
        assert_eq!(m.lines_y(), Some(&y[..]));
        assert_eq!(m.lines_z(), Some(&z[..]));
    }

    #[test]
    fn a_survey_across_the_row_refuses_what_it_cannot_read_naming_it() {
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        let (x, y, z) = three_lines();
        let m = Measured::across(&x, &y, &z).unwrap();
        let mut out = vec![0.0; 20];
        assert_eq!(name(m.tracks_into(&[0.0, 0.8], 0.1, &mut out).unwrap_err()), "positions[1]");
        assert_eq!(name(m.tracks_into(&[f64::NAN], 0.1, &mut out).unwrap_err()), "positions[0]");
        let one = Measured::new(&x, &z[..x.len()]).unwrap();
        assert_eq!(name(one.tracks_into(&[0.0], 0.1, &mut out).unwrap_err()), "coherence");
        assert_eq!(name(Measured::across(&x, &[0.0], &z[..x.len()]).unwrap_err()), "y");
        assert_eq!(name(Measured::across(&x, &[0.1, 0.5, 0.9], &z).unwrap_err()), "y");
        assert_eq!(name(Measured::across(&x, &[-1.0, 0.0, 0.0], &z).unwrap_err()), "y[2]");
        assert_eq!(name(Measured::across(&x, &[-1.0, f64::INFINITY, 2.0], &z).unwrap_err()), "y[1]");
        assert_eq!(name(Measured::across(&x, &[-60.0, 0.0, 1.0], &z).unwrap_err()), "y[0]");
        assert_eq!(name(Measured::across(&x, &y, &z[1..]).unwrap_err()), "z");
        let mut bad = z.clone();
        bad[x.len() + 5] = f64::NAN;
        assert_eq!(name(Measured::across(&x, &y, &bad).unwrap_err()), "z[1][5]");
        let mut back = x.clone();
        back[3] = back[2];
        assert_eq!(name(Measured::across(&back, &y, &z).unwrap_err()), "x[3]");
    }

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
