//! Expectations of the control statistics ([`crate::engine::stats::ControlStats`]) of a
//! simulation's runs: what the control-variate estimator of a Monte-Carlo campaign
//! subtracts the runs' control statistics from (issue 14).
//!
//! STAND-IN: replaced by the exact expectation at merge. This body takes the
//! continuous-spectrum Gaussian figures of the linear model
//! ([`crate::mechanism::LinearModel::variance`]): σ², P(|Δh| > tolerance) and
//! P(F* + ΔF < 0). They ignore the synthesis as implemented, its interpolation to the
//! step grid, the discretisation and the finite warm-up, so a control-variate estimate
//! built on them carries their bias; its bounds are NaN (unknown).

use crate::engine::simulation::Simulation;
use crate::mechanism::VARIANCE_RTOL;
use crate::{Error, Result};

/// The expectations of one run's control statistics, and bounds on their errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlExpectations {
    /// E of the run's counted mean square of Δh_lin, m².
    pub mean_square: f64,
    /// E of the counted time fraction |Δh_lin| > tolerance.
    pub exceedance_fraction: f64,
    /// E of the counted time fraction F₀ + ΔF_lin < 0, front, rear.
    pub liftoff_fraction: [f64; 2],
    /// Bound on |computed − exact| of `mean_square`, m² (NaN: unknown).
    pub mean_square_bound: f64,
    /// Bound on |computed − exact| of each fraction (NaN: unknown).
    pub fraction_bound: f64,
}

impl Simulation {
    /// The expectations of the control statistics of this simulation's runs (those a
    /// nonlinear run keeps beside its own, and a linear run's statistics).
    // STAND-IN: replaced by the exact expectation at merge
    pub fn control_expectations(&self) -> Result<ControlExpectations> {
        let Some(spectrum) = self.spectrum.as_ref() else {
            return Err(Error::invalid(
                "field",
                "a measured profile",
                "has no displacement spectrum, so the control statistics have no expectation; \
                 use a spectral field (an ISO 8608 class or G_d(n0)), or control=False",
            ));
        };
        let settings = self.settings();
        let lin = self.implement().linearize()?;
        let v = lin.variance(settings.speed, spectrum, VARIANCE_RTOL)?;
        Ok(ControlExpectations {
            mean_square: v.depth,
            exceedance_fraction: v.exceedance_probability(settings.tolerance)?,
            liftoff_fraction: v.liftoff_probability(),
            mean_square_bound: f64::NAN,
            fraction_bound: f64::NAN,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::engine::run::{Settings, Simulation};
    use crate::mechanism::Implement;
    use crate::profile::{DEFAULT_BAND, Field, IsoClass};

    #[test]
    fn the_stand_in_is_the_spectral_gaussian_figures() {
        let imp = Implement::preset("row-unit").unwrap();
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let sim = Simulation::new(&imp, &field, &Settings::new(10.0 / 3.0, 10.0)).unwrap();
        let e = sim.control_expectations().unwrap();
        let v = imp.linearize().unwrap().variance(10.0 / 3.0, field.spectrum().unwrap(), 1e-10).unwrap();
        assert_eq!(e.mean_square, v.depth);
        assert!(e.exceedance_fraction >= 0.0 && e.exceedance_fraction < 1e-6);
        assert!(e.mean_square_bound.is_nan());
    }
}
