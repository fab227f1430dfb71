//! The linear model's response to one soil track (docs/model.md §2.4, §2.8): frequency
//! responses of the depth deviation and of the roller forces with the track delays of
//! O, O₁ and W, their response spectra over a displacement spectrum, and the spectral
//! variances — one quadrature for every quantity, so that every entry point of tillvib
//! that asks for an analytic σ gets the same number.
//!
//! Each soil point reads the track with its own delay τ_P = (X_front − X_P,ref)/V₀; with
//! U_P = e^{−iωτ_P} the coordinates answer (K − ω²M + iωC) Δq = (B + iωB_d) U, the depth
//! deviation is Δh_W = U_W − (∂Z_W/∂q)·Δq and roller i's linear force is
//! F_i − F_i* = (k_t,i + iω c_i)(U_i − (∂Z_i/∂q)·Δq).

use nalgebra::Complex;

use super::Implement;
use super::linear::LinearModel;
use crate::error::{Error, Result, finite, positive};
use crate::profile::IsoSpectrum;
use crate::quadrature::gauss_legendre;

type C64 = Complex<f64>;

/// The responses per unit amplitude of the front track at one angular frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Depth deviation Δh_W, m per m.
    pub depth: C64,
    /// Linear force of each roller (front, rear) about its static load, N per m.
    pub roller_force: [C64; 2],
}

/// Spectral variances of the linear model's outputs over a displacement spectrum, and
/// the Gaussian figures that follow from them (docs/model.md §2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralVariance {
    /// σ² of the depth deviation, m².
    pub depth: f64,
    /// σ² of each roller's linear force, N².
    pub roller_force: [f64; 2],
    /// The static roller loads F_i*, N.
    pub roller_load: [f64; 2],
    /// Gauss–Legendre nodes per piece at which the estimates agreed.
    pub nodes: usize,
    /// Pieces of the composite rule.
    pub pieces: usize,
}

/// Default relative tolerance of [`LinearModel::variance`].
pub const VARIANCE_RTOL: f64 = 1e-10;

/// Largest Gauss–Legendre order per piece tried before giving up.
const MAX_NODES: usize = 512;

impl SpectralVariance {
    /// RMS depth deviation σ_h, m.
    pub fn depth_rms(&self) -> f64 {
        self.depth.sqrt()
    }

    /// RMS dynamic force of each roller σ_F,i, N.
    pub fn roller_force_rms(&self) -> [f64; 2] {
        [self.roller_force[0].sqrt(), self.roller_force[1].sqrt()]
    }

    /// P(|Δh| > tolerance) = erfc(tolerance / (σ_h √2)) of the zero-mean Gaussian depth
    /// deviation; 0 when σ_h = 0.
    pub fn exceedance_probability(&self, tolerance: f64) -> Result<f64> {
        positive("tolerance", tolerance)?;
        let sigma = self.depth_rms();
        Ok(if sigma > 0.0 { libm::erfc(tolerance / (sigma * std::f64::consts::SQRT_2)) } else { 0.0 })
    }

    /// P(F_i < 0) = ½ erfc(F_i* / (σ_F,i √2)) of each roller: the expected share of time
    /// with a negative linear force (the linear model's lift-off); for σ_F,i = 0 it is
    /// 1 if the static load is not positive and 0 otherwise.
    pub fn liftoff_probability(&self) -> [f64; 2] {
        let sigma = self.roller_force_rms();
        std::array::from_fn(|i| {
            if sigma[i] > 0.0 {
                0.5 * libm::erfc(self.roller_load[i] / (sigma[i] * std::f64::consts::SQRT_2))
            } else if self.roller_load[i] <= 0.0 {
                1.0
            } else {
                0.0
            }
        })
    }
}

impl LinearModel {
    /// Delays τ_P = (X_front − X_P,ref)/V₀ of O, O₁, W at travel speed `speed`, s.
    pub fn track_delays(&self, speed: f64) -> Result<[f64; 3]> {
        match &self.carrier {
            Some(c) => delays_behind(self.track_offsets, c.params.tyre_offsets()[0], speed),
            None => delays(self.track_offsets, speed),
        }
    }

    /// Δq and the inputs U per unit front-track amplitude at angular frequency `omega`.
    #[allow(clippy::needless_range_loop)] // i, j index three matrices at once
    fn coordinates_at(&self, omega: f64, delays: [f64; 3]) -> ([C64; 2], [C64; 3]) {
        let n = self.dof;
        let iw = C64::new(0.0, omega);
        let u: [C64; 3] = std::array::from_fn(|j| (-iw * delays[j]).exp());
        let mut rhs = [C64::new(0.0, 0.0); 2];
        for i in 0..n {
            for (j, uj) in u.iter().enumerate() {
                rhs[i] += (C64::new(self.b[(i, j)], 0.0) + iw * self.bd[(i, j)]) * uj;
            }
        }
        (self.solve_dynamic(omega, rhs), u)
    }

    /// Δq = (K − ω² M + iω C)⁻¹ rhs of the first `dof` entries (the rest 0): the one
    /// solve of every frequency response: the surface's, the soil's and the carrier's.
    pub(crate) fn solve_dynamic(&self, omega: f64, rhs: [C64; 2]) -> [C64; 2] {
        let n = self.dof;
        let iw = C64::new(0.0, omega);
        let mut d = [[C64::new(0.0, 0.0); 2]; 2];
        for (i, row) in d.iter_mut().enumerate().take(n) {
            for (j, entry) in row.iter_mut().enumerate().take(n) {
                *entry = C64::new(self.k[(i, j)] - omega * omega * self.m[(i, j)], 0.0) + iw * self.c[(i, j)];
            }
        }
        if n == 1 {
            [rhs[0] / d[0][0], C64::new(0.0, 0.0)]
        } else {
            let det = d[0][0] * d[1][1] - d[0][1] * d[1][0];
            [(d[1][1] * rhs[0] - d[0][1] * rhs[1]) / det, (d[0][0] * rhs[1] - d[1][0] * rhs[0]) / det]
        }
    }

    /// The depth deviation per unit front-track amplitude, H(ω), for the delays
    /// τ = [τ_O, τ_O₁, τ_W] (s).
    pub fn depth_frf_at(&self, omega: f64, delays: [f64; 3]) -> C64 {
        self.response_at(omega, delays).depth
    }

    /// Depth deviation and roller forces per unit front-track amplitude at `omega`.
    ///
    /// With a carrier (docs/model.md §2.11) the vehicle's motion of A enters, and
    /// `delays` must be those of [`Self::track_delays`], referred to the front tyre.
    pub fn response_at(&self, omega: f64, delays: [f64; 3]) -> Response {
        if let Some(carrier) = &self.carrier {
            return carrier.response(self, omega, delays, self.tyre_delays(delays));
        }
        let (dq, u) = self.coordinates_at(omega, delays);
        let along = |row: &nalgebra::DVector<f64>| -> C64 {
            dq.iter().take(self.dof).enumerate().map(|(i, dqi)| dqi * row[i]).sum()
        };
        let depth = u[2] - along(&self.depth_q);
        let iw = C64::new(0.0, omega);
        let roller_force = std::array::from_fn(|i| {
            (C64::new(self.roller_stiffness[i], 0.0) + iw * self.roller_damping[i])
                * (u[i] - along(&self.roller_q[i]))
        });
        Response { depth, roller_force }
    }

    /// [`Self::response_at`] at each frequency (Hz) at travel speed `speed` (m/s).
    pub fn response(&self, freq_hz: &[f64], speed: f64) -> Result<Vec<Response>> {
        for f in freq_hz {
            finite("freq_hz", *f)?;
        }
        let delays = self.track_delays(speed)?;
        Ok(freq_hz.iter().map(|f| self.response_at(2.0 * std::f64::consts::PI * f, delays)).collect())
    }

    /// One-sided PSDs of the depth deviation (m²/Hz) and of the roller forces (N²/Hz)
    /// at each frequency (Hz): S(f) = |H(2πf)|² G_d(f/V₀)/V₀.
    pub fn spectra(&self, freq_hz: &[f64], speed: f64, spectrum: &IsoSpectrum) -> Result<Vec<[f64; 3]>> {
        Ok(self
            .response(freq_hz, speed)?
            .iter()
            .zip(freq_hz)
            .map(|(r, f)| {
                let g = spectrum.psd_at(f.abs() / speed) / speed;
                [r.depth.norm_sqr() * g, r.roller_force[0].norm_sqr() * g, r.roller_force[1].norm_sqr() * g]
            })
            .collect())
    }

    /// Variances of the depth deviation and of the roller forces over `spectrum` at
    /// travel speed `speed`: σ² = ∫ |T(2πV₀n)|² G_d(n) dn over the spectrum's band.
    ///
    /// Integrated in ln n, σ² = ∫ |T|² G_d(n) n d(ln n), by a composite Gauss–Legendre
    /// rule whose pieces break at the band's ends, at each mode's resonance and its
    /// half-power neighbours, every half period of the delays' interference pattern (in
    /// n, period 1/(V₀ Δτ)) and on a log grid of ratio 1.25; the nodes per piece double
    /// from 8 until two estimates of every variance agree to `rtol`
    /// ([`Error::NotConverged`] past 512).
    ///
    /// The model is linear, so the variances scale with the spectrum's level: one ISO
    /// class rougher (G_d(n₀) × 4, same waviness and band) gives exactly four times the
    /// variances, to the quadrature's tolerance:
    ///
    /// ```
    /// use tillvib::mechanism::{Implement, VARIANCE_RTOL};
    /// use tillvib::profile::{DEFAULT_BAND, Field, IsoClass};
    ///
    /// let lin = Implement::preset("row-unit")?.linearize()?;
    /// let class_c = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND)?;
    /// let class_d = Field::iso8608(IsoClass::D, 2.0, DEFAULT_BAND)?;
    /// let speed = 3.0; // m/s
    /// let c = lin.variance(speed, class_c.spectrum().unwrap(), VARIANCE_RTOL)?;
    /// let d = lin.variance(speed, class_d.spectrum().unwrap(), VARIANCE_RTOL)?;
    /// assert!(c.depth > 0.0 && c.depth_rms() == c.depth.sqrt());
    /// assert!((d.depth / c.depth - 4.0).abs() < 1e-8);
    /// for roller in 0..2 {
    ///     assert!((d.roller_force[roller] / c.roller_force[roller] - 4.0).abs() < 1e-8);
    /// }
    /// # Ok::<(), tillvib::Error>(())
    /// ```
    pub fn variance(&self, speed: f64, spectrum: &IsoSpectrum, rtol: f64) -> Result<SpectralVariance> {
        positive("rtol", rtol)?;
        let delays = self.track_delays(speed)?;
        let edges = self.pieces(speed, spectrum.band(), delays);
        // the pieces are in ln n: dn = n d(ln n)
        let roller_load = self.equilibrium.roller_load;
        spectral_sum(
            &edges,
            [0.0; 3],
            roller_load,
            rtol,
            "the spectral variance",
            " or narrow the band",
            |x, hw| {
                let n = x.exp();
                let weight = hw * n * spectrum.psd_at(n);
                let r = self.response_at(2.0 * std::f64::consts::PI * speed * n, delays);
                [
                    weight * r.depth.norm_sqr(),
                    weight * r.roller_force[0].norm_sqr(),
                    weight * r.roller_force[1].norm_sqr(),
                ]
            },
        )
    }

    /// Breakpoints in ln n of the composite rule (see [`Self::variance`]).
    fn pieces(&self, speed: f64, band: (f64, f64), delays: [f64; 3]) -> Vec<f64> {
        let (lo, hi) = (band.0.ln(), band.1.ln());
        let mut points = vec![lo, hi];
        let mut modes = self.modes();
        modes.extend(self.carrier_modes());
        for mode in modes {
            if mode.natural_frequency > 0.0 {
                let n_mode = mode.natural_frequency / speed;
                let width = mode.damping_ratio.max(1e-3);
                for k in [-1.0, -0.5, 0.0, 0.5, 1.0] {
                    if k * width > -1.0 {
                        points.push((n_mode * (1.0 + k * width)).ln());
                    }
                }
            }
        }
        let tau_max = delays.iter().copied().fold(f64::MIN, f64::max);
        // With a carrier the front tyre, at delay 0, is the front-most point.
        let first = if self.carrier.is_some() { 0.0 } else { f64::MAX };
        let tau_min = delays.iter().copied().fold(first, f64::min);
        let span = (tau_max - tau_min) * speed;
        if span > 0.0 {
            let step = 0.5 / span;
            let count = (((band.1 - band.0) / step) as usize).min(4000);
            points.extend((1..=count).map(|i| (band.0 + i as f64 * step).ln()));
        }
        let grid = ((band.1 / band.0).ln() / 1.25f64.ln()) as usize + 2;
        points.extend((0..grid).map(|i| lo + (hi - lo) * i as f64 / (grid - 1) as f64));
        points.retain(|p| p.is_finite() && *p >= lo && *p <= hi);
        points.sort_by(f64::total_cmp);
        points.dedup();
        points
    }
}

/// τ_P = (X_front − X_P)/V₀ of points at X offsets `x` (O, O₁, W), s.
fn delays(x: [f64; 3], speed: f64) -> Result<[f64; 3]> {
    positive("speed", speed)?;
    let front = x[0].max(x[1]).max(x[2]);
    Ok([(front - x[0]) / speed, (front - x[1]) / speed, (front - x[2]) / speed])
}

/// τ_P = (X_front − X_P)/V₀ of O, O₁, W behind the front tyre at X `front`, s.
fn delays_behind(x: [f64; 3], front: f64, speed: f64) -> Result<[f64; 3]> {
    positive("speed", speed)?;
    Ok([(front - x[0]) / speed, (front - x[1]) / speed, (front - x[2]) / speed])
}

impl Implement {
    /// Delays τ_P = (X_front − X_P,ref)/V₀ of O, O₁, W at travel speed `speed`, s; with
    /// a carrier, X_front is its front tyre's (docs/model.md §2.11).
    pub fn track_delays(&self, speed: f64) -> Result<[f64; 3]> {
        match &self.carrier {
            Some(c) => delays_behind(self.track_offsets(), c.tyre_offsets()[0], speed),
            None => delays(self.track_offsets(), speed),
        }
    }

    /// Complex transfer from the soil track to the depth deviation at each frequency
    /// (Hz) at travel speed `speed` (m/s), about the flat-soil equilibrium.
    pub fn depth_frf(&self, freq_hz: &[f64], speed: f64) -> Result<Vec<C64>> {
        Ok(self.linearize()?.response(freq_hz, speed)?.iter().map(|r| r.depth).collect())
    }
}

/// The one quadrature of the spectral variances (docs/model.md §2.4, §3.8): `base` plus
/// the sum over the pieces of `edges` of ∫ f dx of the depth's and each roller force's
/// spectral density, by composite Gauss–Legendre with the nodes per piece doubled from 8
/// until every component changes by at most `rtol` of its value. `f(x, hw)` gets a node
/// x and its weight hw = (half the piece's width) · w_i and returns the three terms of
/// that node. Returns the variances with the static `roller_load` they go with, the
/// nodes per piece and the pieces; `what` and `hint` word the error if it does not
/// converge.
pub(super) fn spectral_sum(
    edges: &[f64],
    base: [f64; 3],
    roller_load: [f64; 2],
    rtol: f64,
    what: &str,
    hint: &str,
    mut f: impl FnMut(f64, f64) -> [f64; 3],
) -> Result<SpectralVariance> {
    let mut previous: Option<[f64; 3]> = None;
    let mut nodes = 8;
    while nodes <= MAX_NODES {
        let (x, w) = gauss_legendre(nodes);
        let mut total = base;
        for piece in edges.windows(2) {
            let (a, b) = (piece[0], piece[1]);
            let (half, mid) = (0.5 * (b - a), 0.5 * (a + b));
            for (xi, wi) in x.iter().zip(&w) {
                let term = f(half * xi + mid, half * wi);
                total[0] += term[0];
                total[1] += term[1];
                total[2] += term[2];
            }
        }
        if let Some(prev) = previous
            && (0..3).all(|i| (total[i] - prev[i]).abs() <= rtol * total[i].abs())
        {
            return Ok(SpectralVariance {
                depth: total[0],
                roller_force: [total[1], total[2]],
                roller_load,
                nodes,
                pieces: edges.len() - 1,
            });
        }
        previous = Some(total);
        nodes *= 2;
    }
    Err(Error::NotConverged {
        what: what.into(),
        detail: format!(
            "estimates with {} and {MAX_NODES} nodes per piece still differ by more than rtol = {rtol}; \
             raise rtol{hint}",
            MAX_NODES / 2
        ),
    })
}
