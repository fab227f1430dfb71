//! The mechanism layer (docs/model.md §2): a planar rigid-body model of a towed implement
//! (hitch link, tool body, two support rollers, working body) with exact nonlinear
//! kinematics, unilateral roller–soil contact, its static equilibrium and its exact
//! linearisation, modes and depth frequency response.
//!
//! - [`params`]: the docs/model.md §2.6 parameters and their validation;
//! - `kinematics`: positions and Jacobians of E, W, O, O₁;
//! - `dynamics`: [`Implement::evaluate`], the nonlinear accelerations (generic over the
//!   scalar for SIMD lanes);
//! - `equilibrium`: [`Implement::equilibrium`], [`Implement::equilibrium_on`];
//! - `linear`: [`Implement::linearize`], [`LinearModel::modes`];
//! - `frf`: the frequency responses of depth and roller forces, their spectra and
//!   spectral variances ([`LinearModel::response`], [`LinearModel::variance`]);
//! - [`presets`]: the documented example implements.

pub mod carrier;
mod domain;
mod dynamics;
mod equilibrium;
mod frf;
mod kinematics;
mod linear;
pub mod params;
pub mod presets;
pub mod soil;
pub mod soil_force;

#[cfg(test)]
mod tests;

pub use carrier::{
    BaseMotion, CARRIER_PARAMETER_NAMES, CARRIER_PARAMETER_UNITS, CARRIER_PRESETS, CarrierLinear,
    CarrierParams,
};
pub use domain::{BODY_ROTATION_LIMIT, Domain, LINK_LIMIT, MAX_SPEED, MIN_SPEED};
pub use dynamics::{Base, Evaluation, SoilInput, Still};
pub use equilibrium::Equilibrium;
pub use frf::{Response, SpectralVariance, VARIANCE_RTOL};
pub use kinematics::{Pose, Posture, SERIES_STEP};
pub use linear::{LinearModel, Mode};
pub use params::{
    Hitch, ImplementParams, PAIR_COMPONENTS, PARAMETER_ALIASES, PARAMETER_NAMES, PARAMETER_UNITS,
    ROLLER_PARAMETER_NAMES, ROLLER_PARAMETER_UNITS, Roller,
};
pub use soil::SoilGains;
pub use soil_force::{D497, DraftRow, SoilForce, Texture};

use crate::Result;
use params::Derived;

/// A validated implement (docs/model.md §2.6 parameters), cheap to evaluate: derived
/// constants are precomputed at construction and an evaluation allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Implement {
    params: ImplementParams,
    derived: Derived,
    /// The carrying vehicle (docs/model.md §2.11); `None`: A moves uniformly.
    carrier: Option<CarrierParams>,
    /// The travel speed the soil force is evaluated at (m/s), set by
    /// [`Implement::at_speed`]; `None` until then.
    speed: Option<f64>,
}

impl Implement {
    /// Validates `params` (the error names the first bad parameter) and precomputes.
    pub fn new(params: ImplementParams) -> Result<Implement> {
        params.validate()?;
        let derived = Derived::new(&params);
        Ok(Implement { params, derived, speed: None, carrier: None })
    }

    /// This implement at travel speed `speed` (m/s): the working body's soil force
    /// (`soil_force`, docs/model.md §2.12) is evaluated there, so the equilibrium, the
    /// linear model and the nonlinear forces follow it. Without a `soil_force` the speed
    /// changes nothing (and is still recorded). The engine binds every run's implement
    /// to the run's speed.
    pub fn at_speed(&self, speed: f64) -> Result<Implement> {
        crate::error::positive("speed", speed)?;
        let max = crate::mechanism::MAX_SPEED;
        if speed > max {
            return Err(crate::Error::invalid(
                "speed",
                speed,
                format!(
                    "is beyond the model's range: at most {max} m/s ({} km/h); give the travel speed in m/s",
                    max * 3.6
                ),
            ));
        }
        let mut out = self.clone();
        out.speed = Some(speed);
        out.derived.draft_law = self.params.soil_force.map(|f| f.law(speed));
        Ok(out)
    }

    /// The travel speed bound by [`Implement::at_speed`], m/s.
    pub fn speed(&self) -> Option<f64> {
        self.speed
    }

    /// Refuses an analysis that needs the speed (an implement with a `soil_force` not yet
    /// bound to one).
    pub fn check_speed_bound(&self) -> Result<()> {
        if self.params.soil_force.is_some() && self.speed.is_none() {
            return Err(crate::Error::invalid(
                "speed",
                "not given",
                "this implement's soil force follows the travel speed (soil_force): bind one first, \
                 implement.at_speed(v) (m/s), or use an analysis that takes the speed",
            ));
        }
        Ok(())
    }

    /// A documented example implement: `"row-unit"` or `"cultivator"` (see [`presets`]).
    pub fn preset(name: &str) -> Result<Implement> {
        Implement::new(presets::params(name)?)
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &ImplementParams {
        &self.params
    }

    /// The hitch kind.
    pub fn hitch(&self) -> Hitch {
        self.params.hitch
    }

    /// Number of generalized coordinates: 2 for pin (φ, γ), 1 for parallelogram (φ).
    pub fn dof(&self) -> usize {
        self.params.hitch.dof()
    }

    /// X of O, O₁, W relative to A in the reference posture q = 0 (docs/model.md §2.5).
    pub fn track_offsets(&self) -> [f64; 3] {
        let p = &self.params;
        let x_b = -p.l_ab * p.phi0.cos();
        [x_b + p.rollers[0].x, x_b + p.rollers[1].x, x_b + p.w[0]]
    }

    /// Tangent contact stiffness k p δ^(p−1) of roller `i` (0 front, 1 rear) at
    /// penetration `penetration` = δ, N/m (0 clear of the soil).
    pub fn contact_stiffness_at(&self, i: usize, penetration: f64) -> f64 {
        let r = &self.params.rollers[i.min(1)];
        if penetration.is_nan() || penetration <= 0.0 {
            return 0.0;
        }
        r.k * r.p * penetration.powf(r.p - 1.0)
    }

    /// Set working depth h_W,ref = −Z_W at q = 0 on flat soil, m.
    pub fn set_depth(&self) -> f64 {
        self.derived.h_w_ref
    }
}
