//! Static equilibrium Q(q*, 0, ξ, 0) = 0 (docs/model.md §2.4), robust at the contact kink:
//! Newton steps on the exact Jacobian, damped Levenberg–Marquardt-style whenever a step
//! fails to reduce the residual (which happens when a roller touches down or lifts off
//! within a step), from a few starting postures.

use super::Implement;
use super::params::Hitch;
use crate::error::{Error, Result};

/// A static equilibrium of the implement.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// q* = (φ*, γ*); γ* = 0 for a parallelogram hitch, rad.
    pub q: [f64; 2],
    /// Static roller loads, front then rear, N.
    pub roller_load: [f64; 2],
    /// Penetrations δ* (negative: the roller is clear of the soil by that much), m.
    pub penetration: [f64; 2],
    /// Whether each roller touches the soil.
    pub in_contact: [bool; 2],
    /// Working depth h_W* = ξ_W − Z_W*, m.
    pub working_depth: f64,
    /// Largest generalized-force residual divided by m g l_ab (dimensionless).
    pub residual: f64,
    /// Human-readable warnings (e.g. a roller lifted).
    pub warnings: Vec<String>,
}

/// Converged when every residual is below this fraction of m g l_ab.
const TOLERANCE: f64 = 1e-13;
/// Largest accepted residual (still far below the 1e-9 the model asks for).
const ACCEPT: f64 = 1e-10;
/// Largest change of an angle in one step, rad.
const MAX_STEP: f64 = 0.2;

impl Implement {
    /// Static equilibrium on flat soil (ξ = 0).
    pub fn equilibrium(&self) -> Result<Equilibrium> {
        self.equilibrium_on([0.0; 3])
    }

    /// Static equilibrium with constant soil heights [ξ_O, ξ_O₁, ξ_W] (the start of a
    /// run, docs/model.md §2.5).
    pub fn equilibrium_on(&self, heights: [f64; 3]) -> Result<Equilibrium> {
        self.check_speed_bound()?;
        for (h, name) in heights.iter().zip(["heights[0]", "heights[1]", "heights[2]"]) {
            crate::error::finite(name, *h)?;
        }
        let starts = [[0.0, 0.0], [0.1, 0.0], [-0.1, 0.0], [0.0, 0.1], [0.0, -0.1], [0.3, 0.0], [-0.3, 0.0]];
        let mut best: Option<([f64; 2], f64)> = None;
        for start in starts {
            let (q, residual) = self.newton(start, heights);
            if best.is_none_or(|(_, r)| residual < r) {
                best = Some((q, residual));
            }
            if residual < self.acceptable(q, heights) {
                return self.report(q, heights, residual);
            }
        }
        let detail = match best {
            Some((q, r)) if r.is_finite() => format!(
                "the closest posture found, phi = {:.4} rad, gamma = {:.4} rad, leaves a residual of {r:.2e} m g l_ab; \
                 check that the rollers can reach the soil (h_a, roller z and r) and that tau_h and the weight can be carried",
                q[0], q[1]
            ),
            _ => {
                "the iteration diverged from every starting posture; check h_a, the roller offsets and tau_h"
                    .to_string()
            }
        };
        Err(Error::NoEquilibrium { detail })
    }

    /// The largest scaled residual accepted at posture `q`: [`ACCEPT`], or, for stiff
    /// rollers or hitch, the round-off of the generalized forces themselves,
    /// `ROUNDOFF` ε |K| / (m g l_ab) (positions carry ε l of round-off, so the forces
    /// carry ε |K| of it): that residual leaves the posture within `ROUNDOFF` ε rad of
    /// the root, whatever the stiffness.
    fn acceptable(&self, q: [f64; 2], heights: [f64; 3]) -> f64 {
        const ROUNDOFF: f64 = 1e4;
        let k = self.statics(q, heights).stiffness;
        let size = k.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
        let floor = ROUNDOFF * f64::EPSILON * size / (self.derived.weight * self.params.l_ab);
        if floor.is_finite() { ACCEPT.max(floor) } else { ACCEPT }
    }

    /// Damped Newton iteration from `q`; returns the final posture and scaled residual.
    fn newton(&self, mut q: [f64; 2], heights: [f64; 3]) -> ([f64; 2], f64) {
        let pin = self.params.hitch == Hitch::Pin;
        let scale = self.derived.weight * self.params.l_ab;
        let norm = |f: [f64; 2]| f[0].abs().max(f[1].abs()) / scale;
        let mut st = self.statics(q, heights);
        let mut residual = norm(st.force);
        let mut mu = 0.0_f64;
        for _ in 0..400 {
            if residual < TOLERANCE {
                break;
            }
            // Solve (KᵀK + μ s I) Δ = Kᵀ Q; μ = 0 is the Newton step Δ = K⁻¹ Q.
            let k = st.stiffness;
            let f = st.force;
            let step = if pin {
                let a00 = k[0][0] * k[0][0] + k[1][0] * k[1][0];
                let a01 = k[0][0] * k[0][1] + k[1][0] * k[1][1];
                let a11 = k[0][1] * k[0][1] + k[1][1] * k[1][1];
                let g0 = k[0][0] * f[0] + k[1][0] * f[1];
                let g1 = k[0][1] * f[0] + k[1][1] * f[1];
                let shift = mu * (0.5 * (a00 + a11) + scale * scale);
                let (a00, a11) = (a00 + shift, a11 + shift);
                let det = a00 * a11 - a01 * a01;
                [(a11 * g0 - a01 * g1) / det, (a00 * g1 - a01 * g0) / det]
            } else {
                let a = k[0][0] * k[0][0];
                [k[0][0] * f[0] / (a + mu * (a + scale * scale)), 0.0]
            };
            let largest = step[0].abs().max(step[1].abs());
            let cut = if largest > MAX_STEP { MAX_STEP / largest } else { 1.0 };
            let trial = [q[0] + cut * step[0], q[1] + cut * step[1]];
            let trial_st = self.statics(trial, heights);
            let trial_residual = norm(trial_st.force);
            if trial_residual.is_finite() && trial_residual < residual {
                q = trial;
                st = trial_st;
                residual = trial_residual;
                mu = if mu < 1e-12 { 0.0 } else { mu * 0.25 };
            } else {
                mu = if mu == 0.0 { 1e-6 } else { mu * 8.0 };
                if mu > 1e14 {
                    break;
                }
            }
            if (self.params.phi0 + q[0]).abs() > 1.5 || q[1].abs() > 1.5 {
                return (q, f64::INFINITY);
            }
        }
        (q, residual)
    }

    fn report(&self, q: [f64; 2], heights: [f64; 3], residual: f64) -> Result<Equilibrium> {
        let st = self.statics(q, heights);
        let k = st.stiffness;
        let stable = match self.params.hitch {
            Hitch::Parallelogram => k[0][0] > 0.0,
            Hitch::Pin => k[0][0] + k[1][1] > 0.0 && k[0][0] * k[1][1] - k[0][1] * k[1][0] > 0.0,
        };
        if !stable {
            return Err(Error::StaticallyUnstable {
                detail: format!(
                    "the static posture phi = {:.4} rad, gamma = {:.4} rad has a non-positive stiffness \
                     (K = [[{:.4e}, {:.4e}], [{:.4e}, {:.4e}]]); stiffen the rollers (k) or the hitch (k_h)",
                    q[0], q[1], k[0][0], k[0][1], k[1][0], k[1][1]
                ),
            });
        }
        let mut warnings = Vec::new();
        for (i, name) in ["front roller (O)", "rear roller (O1)"].iter().enumerate() {
            if !st.in_contact[i] {
                warnings.push(format!(
                    "the {name} is lifted at equilibrium: it clears the soil by {:.4} m and carries no load",
                    -st.penetration[i]
                ));
            }
        }
        if st.depth <= 0.0 {
            warnings.push(format!(
                "the working body is out of the soil at equilibrium (working depth {:.4} m <= 0): the model's \
                 soil force would act in the air; lower the hitch (h_a) or the working body (w.z)",
                st.depth
            ));
        }
        Ok(Equilibrium {
            q,
            roller_load: st.load,
            penetration: st.penetration,
            in_contact: st.in_contact,
            working_depth: st.depth,
            residual,
            warnings,
        })
    }
}
