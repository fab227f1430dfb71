//! # tillvib core
//!
//! Pure-Rust numerics of tillvib: how a towed tillage or seeding implement on two
//! support rollers oscillates in the vertical plane, and how far its working body
//! strays from the set depth. The physics is specified in `MODEL.md`; each module says
//! which part it implements.
//!
//! - [`paper`]: the paper's single-coordinate model, coefficients (7)–(10) as printed,
//!   its transient (12) and parametric study (MODEL.md §1).
//! - [`mechanism`]: the planar rigid-body implement, its nonlinear equations of motion,
//!   static equilibrium and exact linearisation (MODEL.md §2).
//! - [`profile`]: random and measured field profiles (MODEL.md §3).
//! - [`lanes`]: several runs advanced side by side in SIMD lanes; [`dispatch`]: the
//!   SIMD instruction set the hot loops are compiled for, chosen at run time.
//! - [`engine`]: integration of the equations of motion over profiles, one run or
//!   many, with per-run statistics (MODEL.md §2.5, §2.7).
//!
//! No function here panics on user input: every fallible entry point returns
//! [`Result`], whose error names the offending parameter and what to do.

#![deny(unsafe_code)]

pub mod dispatch;
pub mod engine;
pub mod error;
pub mod lanes;
pub mod mechanism;
pub mod paper;
pub mod profile;
pub mod quadrature;

pub use error::{Error, Result};

/// Standard gravity used throughout (MODEL.md §2.2), m/s².
pub const G: f64 = 9.81;
