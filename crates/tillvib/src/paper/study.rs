//! The parametric study of the paper's Tables 2–4 (MODEL.md §1.4): each variant (l_ab,
//! l_be or m3 changed, everything else as given) evaluated by (7)–(12), beside the
//! published H and T.

use super::coefficients::{Coefficients, coefficients};
use super::inputs::Inputs;
use super::tables::{PUBLISHED, PublishedCell, StudyVariable, variants};
use super::transient::{CharacteristicPoints, Oscillator};
use crate::error::{Error, Result};

/// One variant of the study, with its published cells.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    /// The varied input and its value.
    pub variable: StudyVariable,
    /// Its value.
    pub value: f64,
    /// The resolved inputs of this variant.
    pub inputs: Inputs,
    /// a, b, c, d.
    pub coefficients: Coefficients,
    /// The model's points, or why there are none (statically unstable, invalid).
    pub points: std::result::Result<CharacteristicPoints, Error>,
    /// The paper's cells of this variant (A: H, T; B: H, T).
    pub published: Vec<PublishedCell>,
}

impl StudyRow {
    /// The model's value of a published cell (its H or T at A or B), None when the row
    /// has no points (aperiodic, statically unstable or invalid).
    pub fn model_value(&self, cell: &PublishedCell) -> Option<f64> {
        self.points.as_ref().ok()?.value(cell.quantity, cell.is_a)
    }
}

/// Runs the study with `given` inputs as the base (they must include c1; the varied input
/// of each table, if given, is overridden by the table's values).
pub fn study(given: &[(&str, f64)]) -> Result<Vec<StudyRow>> {
    // Validate the base once, so a bad base input is an error rather than twelve rows of it.
    Inputs::resolve(given)?;
    variants()
        .into_iter()
        .map(|(variable, value)| {
            let mut pairs: Vec<(&str, f64)> =
                given.iter().copied().filter(|(n, _)| *n != variable.name()).collect();
            pairs.push((variable.name(), value));
            let inputs = Inputs::resolve(&pairs)?;
            let points = Oscillator::from_inputs(&inputs)
                .map(|o| o.characteristic_points(inputs.l_ab, inputs.phi0_deg));
            let published = PUBLISHED
                .iter()
                .filter(|c| c.variable == variable && c.value_of_variable == value)
                .copied()
                .collect();
            Ok(StudyRow { variable, value, inputs, coefficients: coefficients(&inputs), points, published })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn study_has_twelve_variants_with_four_cells_each() {
        let rows = study(&[("c1", 26000.0)]).unwrap();
        assert_eq!(rows.len(), 12);
        for r in &rows {
            assert_eq!(r.published.len(), 4);
            assert!(r.points.is_ok(), "{:?}", r.points);
        }
        // the Table 1 variant recurs in every table with the same model values
        let base: Vec<_> = rows
            .iter()
            .filter(|r| r.inputs.l_ab == 0.5 && r.inputs.l_be == 0.25 && r.inputs.m3 == 100.0)
            .map(|r| r.coefficients)
            .collect();
        assert_eq!(base.len(), 3);
        assert!(base.iter().all(|c| *c == base[0]));
    }

    #[test]
    fn model_values_are_the_points_of_each_cell() {
        for r in study(&[("c1", 26000.0)]).unwrap() {
            let p = r.points.as_ref().unwrap();
            let (a, b) = (p.a.unwrap(), p.b.unwrap());
            let want = [a.height, a.time, b.height, b.time];
            let got: Vec<f64> = r.published.iter().map(|c| r.model_value(c).unwrap()).collect();
            assert_eq!(got, want);
        }
        for r in study(&[("c1", 0.0)]).unwrap().iter().filter(|r| r.points.is_err()) {
            assert!(r.published.iter().all(|c| r.model_value(c).is_none()));
        }
    }

    #[test]
    fn unstable_variants_are_rows_not_failures() {
        let rows = study(&[("c1", 0.0)]).unwrap();
        assert!(rows.iter().any(|r| matches!(r.points, Err(Error::StaticallyUnstable { .. }))));
        assert!(study(&[("c1", 1.0), ("l_bd", -1.0)]).is_err());
    }
}
