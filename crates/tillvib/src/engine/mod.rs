//! Integration of the equations of motion (MODEL.md §2.3, §2.4) over field profiles
//! (MODEL.md §3, read as in §2.5), one run or many, with streaming per-run statistics
//! (MODEL.md §2.7).
//!
//! - [`rk4`], [`dopri5`]: the fixed-step and the adaptive integrators, generic.
//! - [`exact`]: the exact discretisation of the linear model for piecewise-linear input.
//! - [`stats`]: per-run statistics, the pooled histogram and the Welch spectrum.
//! - [`track`]: the profile under the points O, O₁, W; [`step`]: step and warm-up.
//! - [`run`]: one run (start, integration, outputs); [`batch`]: many, on all cores;

pub mod batch;
pub mod dopri5;
pub mod exact;
pub mod rk4;
pub mod run;
pub mod stats;
pub mod step;
pub mod track;

#[cfg(test)]
mod tests;
