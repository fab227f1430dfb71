//! The rigid-roller envelope of a profile (docs/model.md §3):
//! `z(X) = max_{|u| ≤ r} [ξ(X+u) + √(r² − u²)] − r`, the height the lowest point of a
//! rigid roller of radius r reaches when its axle is above X and it rests on the
//! surface; so a roller bridges waves much shorter than itself.
//!
//! On a profile sampled at dx the maximum runs over the samples within the footprint,
//! u = j·dx, |j| ≤ ⌊r/dx⌋: O(N·r/dx) work, which for rollers of 0.1–0.3 m on
//! millimetre-to-centimetre spacing is tens to hundreds of operations per sample and
//! needs no extra memory. At the ends of the profile the footprint is cut to the samples
//! that exist (the roller is taken to touch nothing beyond the surveyed or synthesised
//! stretch), so the first and last r of the envelope see only one side.

use crate::error::{Error, Result, non_negative, positive};

/// Writes into `out` the envelope of `heights` (sampled at `dx`) for a roller of radius
/// `radius`. `radius = 0` copies the profile. `out` must be as long as `heights`.
pub fn envelope(heights: &[f64], dx: f64, radius: f64, out: &mut [f64]) -> Result<()> {
    positive("dx", dx)?;
    non_negative("radius", radius)?;
    if out.len() != heights.len() {
        return Err(Error::invalid(
            "out",
            format!("a buffer of {} samples", out.len()),
            format!("must have as many samples as the profile ({})", heights.len()),
        ));
    }
    if let Some(i) = heights.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            format!("heights[{i}]"),
            heights[i],
            "profile heights must be finite numbers",
        ));
    }
    let n = heights.len();
    // the small slack keeps a footprint edge that falls on a sample (r = J dx) inside
    let reach = ((radius / dx) * (1.0 + 1e-12)).floor();
    let reach =
        if reach.is_finite() { (reach as usize).min(n.saturating_sub(1)) } else { n.saturating_sub(1) };
    // sag of the roller rim below its lowest point at horizontal offset j dx (≤ 0)
    let cap: Vec<f64> = (0..=reach)
        .map(|j| {
            let u = (j as f64 * dx).min(radius);
            -(u * u) / (radius + (radius * radius - u * u).max(0.0).sqrt()).max(f64::MIN_POSITIVE)
        })
        .collect();
    out.copy_from_slice(heights);
    for j in 1..=reach {
        let c = cap[j];
        // ahead: out[i] vs heights[i + j]
        for (o, h) in out[..n - j].iter_mut().zip(&heights[j..]) {
            *o = o.max(h + c);
        }
        // behind: out[i] vs heights[i - j]
        for (o, h) in out[j..].iter_mut().zip(&heights[..n - j]) {
            *o = o.max(h + c);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_has_the_circular_ramp() {
        // ξ = 0 for X < 0, h for X ≥ 0 (h < r): ahead of the step the roller climbs the
        // edge, z(X) = max(0, h − r + √(r² − X²)) for −r ≤ X < 0, and z = h beyond.
        let (dx, r, h) = (0.001, 0.2, 0.05);
        let n = 1001;
        let i0 = 500;
        let xi: Vec<f64> = (0..n).map(|i| if i >= i0 { h } else { 0.0 }).collect();
        let mut z = vec![0.0; n];
        envelope(&xi, dx, r, &mut z).unwrap();
        for (i, zi) in z.iter().enumerate() {
            let x = (i as f64 - i0 as f64) * dx;
            let want = if x >= 0.0 {
                h
            } else if -x <= r {
                (h - r + (r * r - x * x).sqrt()).max(0.0)
            } else {
                0.0
            };
            assert!((zi - want).abs() < 1e-15, "X = {x}: {zi} vs {want}");
        }
    }

    #[test]
    fn short_sine_is_bridged() {
        // a sin(2πX/λ) with λ ≪ r: the roller rides the crests. Lower bound: the nearest
        // crest at distance d gives a − d²/(r + √(r² − d²)). Upper bound: ξ ≤ a and the
        // rim sag is ≤ 0, so z ≤ a. Crests fall on samples (λ = 40 dx).
        let (dx, r, a, lambda) = (0.0005, 0.2, 0.01, 0.02);
        let n = 4000;
        let xi: Vec<f64> =
            (0..n).map(|i| a * (2.0 * std::f64::consts::PI * i as f64 * dx / lambda).sin()).collect();
        let mut z = vec![0.0; n];
        envelope(&xi, dx, r, &mut z).unwrap();
        let reach = (r / dx) as usize;
        for (i, &zi) in z.iter().enumerate().take(n - reach).skip(reach) {
            let x = i as f64 * dx;
            // crests at λ/4 + mλ
            let phase = (x - lambda / 4.0) / lambda;
            let d = (phase - phase.round()).abs() * lambda;
            let lower = a - d * d / (r + (r * r - d * d).sqrt());
            assert!(zi >= lower - 1e-15 && zi <= a + 1e-15, "X = {x}: {zi} not in [{lower}, {a}]");
            // the sag is at most λ²/(8r)·(1 + small): the roller never drops into troughs
            assert!(zi >= a - lambda * lambda / (8.0 * r) * 1.01);
        }
    }

    #[test]
    fn flat_and_zero_radius_are_identity() {
        let xi = vec![0.3; 50];
        let mut z = vec![0.0; 50];
        envelope(&xi, 0.01, 0.25, &mut z).unwrap();
        assert!(z.iter().all(|v| (v - 0.3).abs() < 1e-15));
        let xi: Vec<f64> = (0..50).map(|i| (i as f64).sin()).collect();
        envelope(&xi, 0.01, 0.0, &mut z).unwrap();
        assert_eq!(z, xi);
    }

    #[test]
    fn bad_input_is_named() {
        let mut z = vec![0.0; 3];
        assert!(envelope(&[0.0; 3], 0.0, 0.1, &mut z).unwrap_err().to_string().contains("dx"));
        assert!(envelope(&[0.0; 3], 0.1, -1.0, &mut z).unwrap_err().to_string().contains("radius"));
        assert!(envelope(&[0.0; 4], 0.1, 0.1, &mut z).unwrap_err().to_string().contains("out"));
        assert!(
            envelope(&[0.0, f64::NAN, 0.0], 0.1, 0.1, &mut z).unwrap_err().to_string().contains("heights[1]")
        );
    }
}
