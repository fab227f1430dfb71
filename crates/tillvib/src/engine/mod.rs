//! Integration of the equations of motion (docs/model.md §2.3, §2.4) over field profiles
//! (docs/model.md §3, read as in §2.5), one run or many, with streaming per-run statistics
//! (docs/model.md §2.7).
//!
//! - [`settings`]: what a simulation does (model, method, speed, step…) and its checks.
//! - [`simulation`]: the set-up with defaults resolved, and a lane group of runs on the
//!   instruction set of [`crate::dispatch`]; [`batch`]: many runs, on all cores.
//! - [`integrate`]: the one time loop (output samples, divergence check) that drives
//!   each integrator's step: [`rk4`] (nonlinear, fixed step, in SIMD lanes),
//!   [`dopri5`] (nonlinear, adaptive, one run), [`exact`] (the exact discretisation of
//!   the linear model for piecewise-linear input, in SIMD lanes).
//! - [`outputs`]: what a run produces (trace, statistics, spectrum) and the sampler that
//!   feeds it; [`stats`]: per-run statistics, the pooled histogram and the Welch spectrum.
//! - [`scratch`]: per-thread buffers and the runs' profiles; [`track`]: the profile
//!   under the points O, O₁, W; [`step`]: step size and warm-up.
//! - [`control`]: a nonlinear run with the linear model stepped beside it, for the
//!   control statistics; [`expectation`]: their expectations.
//! - [`run`]: the names of one run under the path the bindings import them from.

pub mod batch;
pub(crate) mod carrier;
pub mod control;
pub mod dopri5;
pub mod exact;
pub mod expectation;
pub mod importance;
pub mod integrate;
pub mod outputs;
pub mod rk4;
pub mod run;
pub mod scratch;
pub mod settings;
pub mod simulation;
pub mod stats;
pub mod step;
pub mod track;

pub use carrier::{Assembled, assembled};
pub use expectation::ControlExpectations;
pub use importance::Importance;
pub use outputs::{Keep, RunOutput, Trace};
pub use settings::{Method, Model, Settings};
pub use simulation::Simulation;

#[cfg(test)]
mod linear_tests;
#[cfg(test)]
mod soil_tests;
#[cfg(test)]
mod tests;
