//! The names of one run and its set-up, under the path the bindings and benchmarks
//! import them from (`tillvib::engine::run::…`). Each is defined in the module of its
//! responsibility: [`crate::engine::settings`], [`crate::engine::outputs`],
//! [`crate::engine::scratch`] and [`crate::engine::simulation`].

pub use crate::engine::outputs::{Keep, RunOutput, Trace};
pub use crate::engine::scratch::Scratch;
pub use crate::engine::settings::{Method, Model, Settings};
pub use crate::engine::simulation::{MAX_RUN_SAMPLES, MAX_STEPS, Simulation};
