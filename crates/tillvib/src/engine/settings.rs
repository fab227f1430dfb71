//! What a simulation does (docs/model.md §2.5): the equations, the integrator, speed,
//! duration, step, warm-up and the depth band, and the checks of those values that
//! need nothing else. Defaults that depend on the implement and the field (step,
//! warm-up) are resolved by [`crate::engine::simulation::Simulation::new`].

use crate::engine::importance::Importance;
use crate::engine::stats::Thresholds;
use crate::mechanism::{MAX_SPEED, MIN_SPEED};
use crate::{Result, error};

/// Which equations are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// The nonlinear model of docs/model.md §2.3 (unilateral contact, exact kinematics).
    Nonlinear,
    /// The linear model of docs/model.md §2.4, discretised exactly.
    Linear,
}

/// Integrator of the nonlinear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Classic fixed-step RK4, four or eight runs per SIMD lane group.
    Rk4,
    /// Adaptive Dormand–Prince 5(4), one run at a time (the accuracy reference).
    Dopri5,
}

/// What a simulation does; `None` fields take their documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Travel speed V₀, m/s.
    pub speed: f64,
    /// Simulated time including the warm-up, s.
    pub duration: f64,
    /// Time step, s (default: [`crate::engine::step::default_dt`]).
    pub dt: Option<f64>,
    /// Linear or nonlinear.
    pub model: Model,
    /// Integrator of the nonlinear model.
    pub method: Method,
    /// Time not counted in the statistics, s (default: 5 time constants of the slowest mode).
    pub warmup: Option<f64>,
    /// Depth-deviation band for the exceedance fraction and the histogram, m.
    pub tolerance: f64,
    /// Rollers read their rigid-roller envelope of the profile (docs/model.md §3).
    pub roller_envelope: bool,
    /// Relative tolerance of Dormand–Prince (absolute: 1e-3 of it, in m, rad, m/s, rad/s).
    pub rtol: f64,
    /// Importance sampling of the surface around the linear model's design points
    /// (docs/model.md §4.10); None: the plain surface.
    pub importance: Option<Importance>,
    /// A nonlinear run also steps the exact linear model over the same heights and keeps
    /// its control statistics ([`crate::engine::stats::ControlStats`]); a linear run has
    /// none, whatever this says.
    pub control: bool,
    /// The depth deviations whose crossings each run counts
    /// ([`crate::engine::stats::RunStats::threshold_crossings`]); none by default.
    pub thresholds: Thresholds,
}

impl Settings {
    /// Nonlinear RK4 at `speed` for `duration`, every other setting at its default.
    pub fn new(speed: f64, duration: f64) -> Settings {
        Settings {
            speed,
            duration,
            dt: None,
            model: Model::Nonlinear,
            method: Method::Rk4,
            warmup: None,
            tolerance: 0.02,
            roller_envelope: false,
            rtol: 1e-8,
            importance: None,
            control: true,
            thresholds: Thresholds::default(),
        }
    }

    /// Whether runs keep control statistics: nonlinear runs with `control` on.
    pub fn has_control(&self) -> bool {
        self.control && self.model == Model::Nonlinear
    }

    /// Whether the nonlinear model is stepped by RK4 (the lane-group integrator whose
    /// step has a stability limit).
    pub fn is_rk4(&self) -> bool {
        self.model == Model::Nonlinear && self.method == Method::Rk4
    }

    /// Whether runs are integrated one at a time (Dormand–Prince) rather than in SIMD
    /// lane groups.
    pub fn is_dopri5(&self) -> bool {
        self.model == Model::Nonlinear && self.method == Method::Dopri5
    }

    /// Checks the values that need nothing else: speed, duration and tolerance
    /// positive, warm-up not negative, `rtol` positive where Dormand–Prince uses it,
    /// `dt` positive if given. The error names the parameter, its value and the fix.
    pub fn validate(&self) -> Result<()> {
        error::positive("speed", self.speed)?;
        if self.speed < MIN_SPEED {
            return Err(error::Error::invalid(
                "speed",
                self.speed,
                format!(
                    "is below the model's range: at least {MIN_SPEED} m/s ({} m/h), or the run covers \
                     no ground (speed is in m/s)",
                    MIN_SPEED * 3600.0
                ),
            ));
        }
        if self.speed > MAX_SPEED {
            return Err(error::Error::invalid(
                "speed",
                self.speed,
                format!(
                    "is beyond the model's range: at most {MAX_SPEED} m/s ({} km/h); field work is \
                     2-5 m/s and transport at most about 15 m/s (speed is in m/s, not km/h)",
                    MAX_SPEED * 3.6
                ),
            ));
        }
        error::positive("duration", self.duration)?;
        error::positive("tolerance", self.tolerance)?;
        if let Some(w) = self.warmup {
            error::non_negative("warmup", w)?;
        }
        if self.is_dopri5() {
            error::positive("rtol", self.rtol)?;
        }
        if let Some(dt) = self.dt {
            error::positive("dt", dt)?;
        }
        if let Some(imp) = &self.importance {
            imp.validate()?;
            if self.roller_envelope {
                return Err(error::Error::invalid(
                    "roller_envelope",
                    true,
                    "cannot be combined with importance sampling: the rollers' envelope is not linear in \
                     the surface; give roller_envelope = false",
                ));
            }
        }
        Ok(())
    }
}
