//! The paper layer (docs/model.md §1): the single-coordinate model of the paper, reproduced
//! as printed so that a reader can check it.
//!
//! - [`inputs`]: Table 1 with its names and every symbol the formulas use but Table 1
//!   does not give, each with its documented default; validation (§1.1).
//! - [`coefficients`](mod@coefficients): a, b, c, d of equation (6) by (7)–(10) exactly as printed (§1.2).
//! - [`transient`]: the exact solution of (6) from rest in every regime, the
//!   characteristic points A and B, the frequency response and the normalised
//!   amplitude spectrum of the transient (§1.3).
//! - [`tables`]: the published Tables 2–4 (H and T at A and B) as data with provenance.
//! - [`study`](mod@study): the parametric study of Tables 2–4 beside the published values (§1.4).
//!
//! Identification of unstated inputs (§1.4) is done in the Python layer
//! (`tillvib.paper.identify`) around these pure functions.

pub mod coefficients;
pub mod inputs;
pub mod study;
pub mod tables;
pub mod transient;

pub use coefficients::{Coefficients, coefficients};
pub use inputs::{DefaultValue, INPUT_SPECS, InputSpec, Inputs, Rule};
pub use study::{StudyRow, study};
pub use tables::{
    PUBLISHED, PublishedCell, QUANTITY_KEYS, Quantity, StudyVariable, TABLE_CAPTIONS, quantity_of_key,
};
pub use transient::{CharacteristicPoint, CharacteristicPoints, Oscillator, Regime, vertical_displacement};
