//! Soil variability in the linear model (docs/model.md §3.8): the small-variation
//! linearisation of the soil factor f ≈ 1 + g, an input of its own beside the surface.
//!
//! The nonlinear model multiplies the working body's soil reaction (vertical force and
//! draft) by f(X_W) and, if the variability reaches the rollers, roller i's contact
//! stiffness by f(X_i). About the equilibrium q* each of these forces is its static
//! value times (1 + g), so g at point P enters as a generalized force Q_g,P·g_P with
//! Q_g,W = J_Wᵀ (−p_x, F_W*) (F_W* = p_z + c₃(h* − h_ref), the working body's static
//! vertical force) and Q_g,i = J_iᵀ (−f_i F_i*, F_i*) (F_i*: roller i's static load),
//! and roller i's force gains F_i* g_i directly. With U_P = e^{−iωτ_P} (the track
//! delays, as for the surface) the coordinates answer (K − ω²M + iωC) Δq = Σ_P Q_g,P U_P,
//! the depth deviation is −(∂Z_W/∂q)·Δq and roller i's force
//! F_i* U_i − (k_t,i + iωc_i)(∂Z_i/∂q)·Δq, per unit g.
//!
//! The surface and the soil are independent, so their variances add.

use nalgebra::Complex;

use super::Implement;
use super::frf::{Response, SpectralVariance, spectral_sum};
use super::kinematics::Frame;
use super::linear::LinearModel;
use super::params::Hitch;
use crate::error::{Result, positive};
use crate::profile::SoilVariability;

type C64 = Complex<f64>;

/// The linear model's soil input at the equilibrium: generalized force per unit g at
/// O, O₁, W and the static forces it scales.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilGains {
    /// Q_g,P: generalized force per unit g at O, O₁, W (per coordinate; γ's entry 0 for
    /// a parallelogram hitch).
    pub input: [[f64; 2]; 3],
    /// Roller i's static load F_i* (0 if lifted), N: its force's gain per unit g.
    pub roller_load: [f64; 2],
    /// The working body's static vertical soil force F_W*, N.
    pub body_force: f64,
    /// The working body's static draft (p_x, plus the D497 law's at the equilibrium
    /// depth if it has one), N.
    pub draft: f64,
}

impl SoilGains {
    /// The gains of a variability that does (`rollers`) or does not reach the rollers.
    pub fn reaching(&self, rollers: bool) -> SoilGains {
        if rollers {
            return *self;
        }
        let mut g = *self;
        g.input[0] = [0.0; 2];
        g.input[1] = [0.0; 2];
        g.roller_load = [0.0; 2];
        g
    }
}

impl Implement {
    /// The soil input of the linear model at the flat-soil equilibrium, rollers included
    /// ([`SoilGains::reaching`] drops them).
    pub fn soil_gains(&self) -> Result<SoilGains> {
        let eq = self.equilibrium()?;
        let p = &self.params;
        let d = &self.derived;
        let pin = p.hitch == Hitch::Pin;
        let q = if pin { eq.q } else { [eq.q[0], 0.0] };
        let st = self.statics(q, [0.0; 3]);
        let frame = Frame::new(p.h_a, p.l_ab, p.phi0, q, pin);
        let mut input = [[0.0; 2]; 3];
        for (i, roller) in p.rollers.iter().enumerate() {
            let axle = frame.point(d.roller_offsets[i]);
            let load = st.load[i];
            input[i] = axle.generalized(-roller.f * load, load);
        }
        let tip = frame.point(p.w);
        let (mut draft, mut body_force) = (p.p_x, p.p_z + p.c3 * (st.depth - d.h_w_ref));
        if let Some(law) = &d.draft_law {
            // the D497 law's part at the equilibrium depth is scaled by the factor too
            let (soil, _) = law.draft(st.depth);
            draft += soil;
            body_force += law.vertical_ratio * soil;
        }
        input[2] = tip.generalized(-draft, body_force);
        if !pin {
            for row in input.iter_mut() {
                row[1] = 0.0;
            }
        }
        Ok(SoilGains { input, roller_load: st.load, body_force, draft })
    }
}

/// Below this many correlation lengths⁻¹ the soil spectrum is taken as flat (its first
/// piece is a rectangle: relative error ~(2π·n·L)²).
const LOW_END: f64 = 1e-5;
/// The quadrature stops at this many grid wavenumbers 1/d: the interpolated spectrum
/// falls as n⁻⁴ beyond, leaving ~2 s²/(3π⁴·256³) ≈ 4e-10 s² out.
const HIGH_END: f64 = 256.0;

impl LinearModel {
    /// The depth deviation and roller forces per unit g (at the front point) at angular
    /// frequency `omega`, for the delays τ = [τ_O, τ_O₁, τ_W] (s).
    #[allow(clippy::needless_range_loop)] // i, j index three matrices at once
    pub fn soil_response_at(&self, gains: &SoilGains, omega: f64, delays: [f64; 3]) -> Response {
        let n = self.dof;
        let iw = C64::new(0.0, omega);
        let u: [C64; 3] = std::array::from_fn(|j| (-iw * delays[j]).exp());
        let mut rhs = [C64::new(0.0, 0.0); 2];
        for (i, r) in rhs.iter_mut().enumerate().take(n) {
            for (j, uj) in u.iter().enumerate() {
                *r += gains.input[j][i] * uj;
            }
        }
        let dq = self.solve_dynamic(omega, rhs);
        let along = |row: &nalgebra::DVector<f64>| -> C64 { (0..n).map(|i| dq[i] * row[i]).sum() };
        let depth = -along(&self.depth_q);
        let roller_force = std::array::from_fn(|i| {
            gains.roller_load[i] * u[i]
                - (C64::new(self.roller_stiffness[i], 0.0) + iw * self.roller_damping[i])
                    * along(&self.roller_q[i])
        });
        Response { depth, roller_force }
    }

    /// The variances the soil variability `soil` adds at travel speed `speed`:
    /// σ² = ∫₀^∞ |T(2πV₀n)|² G_g(n) dn with G_g the exact one-sided spectrum of the
    /// interpolated g ([`SoilVariability::one_sided_psd`]), by a composite
    /// Gauss–Legendre rule (log pieces of ratio 1.25 up to the grid's wavenumber, then
    /// pieces of half its period and of half the delays' interference period, breaks at
    /// each mode), the nodes doubling until two estimates agree to `rtol`.
    pub fn soil_variance(
        &self,
        gains: &SoilGains,
        speed: f64,
        soil: &SoilVariability,
        rtol: f64,
    ) -> Result<SpectralVariance> {
        positive("rtol", rtol)?;
        let delays = self.track_delays(speed)?;
        let gains = gains.reaching(soil.rollers);
        let d = soil.spacing();
        let lo = LOW_END / soil.correlation_length;
        let knee = 0.5 / d;
        let hi = HIGH_END / d;
        let mut edges = vec![lo];
        while *edges.last().unwrap_or(&hi) * 1.25 < knee {
            let next = edges[edges.len() - 1] * 1.25;
            edges.push(next);
        }
        let spread =
            delays.iter().fold(0.0f64, |m, &t| m.max(t)) - delays.iter().fold(f64::MAX, |m, &t| m.min(t));
        let step = if spread > 0.0 { knee.min(0.5 / (speed * spread)) } else { knee };
        let mut x = knee;
        while x < hi {
            edges.push(x);
            x += step;
        }
        edges.push(hi);
        for mode in self.modes() {
            let nm = mode.natural_frequency / speed;
            let z = mode.damping_ratio.max(1e-3);
            for v in [nm * (1.0 - z), nm, nm * (1.0 + z)] {
                if v > lo && v < hi {
                    edges.push(v);
                }
            }
        }
        edges.sort_by(f64::total_cmp);
        edges.dedup();
        // the flat bottom [0, lo]: |T(0)|² G_g(0) lo
        let r0 = self.soil_response_at(&gains, 0.0, delays);
        let g0 = soil.one_sided_psd(0.0) * lo;
        let base = [
            r0.depth.norm_sqr() * g0,
            r0.roller_force[0].norm_sqr() * g0,
            r0.roller_force[1].norm_sqr() * g0,
        ];
        let roller_load = self.equilibrium.roller_load;
        spectral_sum(
            &edges,
            base,
            roller_load,
            rtol,
            "the soil variability's spectral variance",
            "",
            |n, hw| {
                let weight = hw * soil.one_sided_psd(n);
                let r = self.soil_response_at(&gains, 2.0 * std::f64::consts::PI * speed * n, delays);
                [
                    weight * r.depth.norm_sqr(),
                    weight * r.roller_force[0].norm_sqr(),
                    weight * r.roller_force[1].norm_sqr(),
                ]
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soil_gains_are_the_derivatives_of_the_forces_in_the_factor() {
        // Q(q*, f) with the factor f on the working body (and rollers): the generalized
        // force at the equilibrium over flat soil, by central differences in f
        use crate::mechanism::SoilInput;
        // the presets, and implements whose D497 soil force follows the speed (docs/model.md §2.12)
        let mut implements: Vec<(String, Implement)> = ["row-unit", "cultivator"]
            .iter()
            .map(|n| (n.to_string(), Implement::preset(n).unwrap()))
            .collect();
        for (k, imp) in crate::mechanism::tests::with_soil_forces().into_iter().enumerate() {
            implements.push((format!("D497 case {k}"), imp));
        }
        for (name, imp) in implements {
            let eq = imp.equilibrium().unwrap();
            let gains = imp.soil_gains().unwrap();
            let lin = imp.linearize().unwrap();
            let m = lin.m.clone();
            for p in 0..3 {
                let h = 1e-6;
                let at = |e: f64| {
                    let mut f = [1.0; 3];
                    f[p] += e;
                    imp.evaluate_scaled(eq.q, [0.0; 2], &SoilInput::flat(), f)
                };
                let (plus, minus) = (at(h), at(-h));
                // M q̈ = Q − h(q, 0) = Q at rest: ∂Q/∂f = M ∂q̈/∂f
                for i in 0..lin.dof {
                    let dq: f64 =
                        (0..lin.dof).map(|j| m[(i, j)] * (plus.qdd[j] - minus.qdd[j]) / (2.0 * h)).sum();
                    let want = gains.input[p][i];
                    assert!(
                        (dq - want).abs() <= 1e-6 * want.abs().max(1.0),
                        "{name} point {p} coord {i}: {dq} vs {want}"
                    );
                }
                if p < 2 {
                    let df = (plus.roller_force[p] - minus.roller_force[p]) / (2.0 * h);
                    assert!((df - gains.roller_load[p]).abs() <= 1e-6 * gains.roller_load[p]);
                }
            }
        }
    }
}
