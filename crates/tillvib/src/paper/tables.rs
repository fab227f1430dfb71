//! The paper's published Tables 2–4 as data (MODEL.md §1.4): H (m) and T (s) at the
//! characteristic points A and B for each variant of the parametric study, with the
//! provenance of every cell (table, study variable and its value, point, the number as
//! printed). The other inputs of each variant are Table 1's.

/// A published quantity at a characteristic point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// H = |Δz|, m.
    Height,
    /// T, the time of the point, s.
    Time,
}

impl Quantity {
    /// "H" or "T", as the paper labels its columns.
    pub fn symbol(self) -> &'static str {
        match self {
            Quantity::Height => "H",
            Quantity::Time => "T",
        }
    }
}

/// The input that a table varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StudyVariable {
    /// Table 2.
    LAb,
    /// Table 3.
    LBe,
    /// Table 4.
    M3,
}

impl StudyVariable {
    /// The input's name (MODEL.md §1.1).
    pub fn name(self) -> &'static str {
        match self {
            StudyVariable::LAb => "l_ab",
            StudyVariable::LBe => "l_be",
            StudyVariable::M3 => "m3",
        }
    }
    /// The table that varies it.
    pub fn table(self) -> u8 {
        match self {
            StudyVariable::LAb => 2,
            StudyVariable::LBe => 3,
            StudyVariable::M3 => 4,
        }
    }
}

/// One published cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PublishedCell {
    /// The paper's table number (2, 3 or 4).
    pub table: u8,
    /// The varied input.
    pub variable: StudyVariable,
    /// Its value in this column.
    pub value_of_variable: f64,
    /// The paper's row label: A1/B1 (Table 2), A2/B2 (Table 3), A3/B3 (Table 4).
    pub point: &'static str,
    /// True for A (first extremum), false for B.
    pub is_a: bool,
    /// H or T.
    pub quantity: Quantity,
    /// The number.
    pub value: f64,
    /// The number exactly as printed (its digits give its resolution).
    pub printed: &'static str,
}

/// The names of the published quantities, H and T at A, then at B (the order of each
/// column of Tables 2–4).
pub const QUANTITY_KEYS: [&str; 4] = ["H_A", "T_A", "H_B", "T_B"];

/// The quantity and point (true for A) of a name of [`QUANTITY_KEYS`], or None.
pub fn quantity_of_key(key: &str) -> Option<(Quantity, bool)> {
    match key {
        "H_A" => Some((Quantity::Height, true)),
        "T_A" => Some((Quantity::Time, true)),
        "H_B" => Some((Quantity::Height, false)),
        "T_B" => Some((Quantity::Time, false)),
        _ => None,
    }
}

impl PublishedCell {
    /// H_A, T_A, H_B or T_B: the quantity and the point's kind (a name of [`QUANTITY_KEYS`]).
    pub fn key(&self) -> &'static str {
        let i = match (self.quantity, self.is_a) {
            (Quantity::Height, true) => 0,
            (Quantity::Time, true) => 1,
            (Quantity::Height, false) => 2,
            (Quantity::Time, false) => 3,
        };
        QUANTITY_KEYS[i]
    }

    /// Where the cell is printed, e.g. "Table 3, l_be = 0.25, A2 H".
    pub fn label(&self) -> String {
        format!(
            "Table {}, {} = {}, {} {}",
            self.table,
            self.variable.name(),
            self.value_of_variable,
            self.point,
            self.quantity.symbol()
        )
    }
}

/// The captions of Tables 2–4, as printed.
pub const TABLE_CAPTIONS: [(u8, &str); 3] = [
    (2, "Phase-frequency characteristic of vertical oscillations depending on link length l_AB"),
    (
        3,
        "Phase-frequency characteristic of vertical oscillations depending on the chain length, A2, B2 are characteristic points",
    ),
    (
        4,
        "Phase-frequency characteristic of vertical vibrations depending on the total weight of the tool M3, A3, B3 – characteristic points",
    ),
];

macro_rules! column {
    ($var:ident, $v:expr, $pa:literal, $pb:literal, $ha:literal, $ta:literal, $hb:literal, $tb:literal) => {
        [
            cell(StudyVariable::$var, $v, $pa, true, Quantity::Height, $ha, stringify!($ha)),
            cell(StudyVariable::$var, $v, $pa, true, Quantity::Time, $ta, stringify!($ta)),
            cell(StudyVariable::$var, $v, $pb, false, Quantity::Height, $hb, stringify!($hb)),
            cell(StudyVariable::$var, $v, $pb, false, Quantity::Time, $tb, stringify!($tb)),
        ]
    };
}

const fn cell(
    variable: StudyVariable,
    value_of_variable: f64,
    point: &'static str,
    is_a: bool,
    quantity: Quantity,
    value: f64,
    printed: &'static str,
) -> PublishedCell {
    let table = match variable {
        StudyVariable::LAb => 2,
        StudyVariable::LBe => 3,
        StudyVariable::M3 => 4,
    };
    PublishedCell { table, variable, value_of_variable, point, is_a, quantity, value, printed }
}

/// The published cells, column by column: H and T at A, then at B. Each number is typed
/// once; `printed` is its source text.
const COLUMNS: [[PublishedCell; 4]; 12] = [
    // Table 2: l_AB = 1.0, 0.5, 0.1 m
    column!(LAb, 1.0, "A1", "B1", 0.14, 1.1, 0.04, 2.4),
    column!(LAb, 0.5, "A1", "B1", 0.03, 0.7, 0.01, 1.6),
    column!(LAb, 0.1, "A1", "B1", 0.1, 0.4, 0.05, 0.6),
    // Table 3: l_BE = 0, 0.1, 0.25, 0.5 m
    column!(LBe, 0.0, "A2", "B2", 0.15, 0.5, 0.055, 1.2),
    column!(LBe, 0.1, "A2", "B2", 0.21, 0.7, 0.067, 1.4),
    column!(LBe, 0.25, "A2", "B2", 0.033, 0.8, 0.001, 1.7),
    column!(LBe, 0.5, "A2", "B2", 0.1, 0.8, 0.028, 1.9),
    // Table 4: M_3 = 10, 30, 50, 80, 100 N
    column!(M3, 10.0, "A3", "B3", 0.03, 0.2, 0.015, 0.4),
    column!(M3, 30.0, "A3", "B3", 0.03, 0.3, 0.012, 0.8),
    column!(M3, 50.0, "A3", "B3", 0.03, 0.4, 0.013, 1.0),
    column!(M3, 80.0, "A3", "B3", 0.03, 0.6, 0.01, 1.4),
    column!(M3, 100.0, "A3", "B3", 0.03, 0.7, 0.01, 1.6),
];

/// Every published cell of Tables 2–4 (48), column by column.
pub const PUBLISHED: &[PublishedCell] = COLUMNS.as_flattened();

/// The study's variants in table order: (variable, value).
pub fn variants() -> Vec<(StudyVariable, f64)> {
    COLUMNS.iter().map(|col| (col[0].variable, col[0].value_of_variable)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cell_is_positive_and_printed_as_its_value() {
        assert_eq!(PUBLISHED.len(), 48);
        for c in PUBLISHED {
            assert!(c.value.is_finite() && c.value > 0.0, "{c:?}");
            assert_eq!(c.printed.parse::<f64>().unwrap(), c.value);
            assert_eq!(c.table, c.variable.table());
        }
        assert_eq!(variants().len(), 12);
    }

    #[test]
    fn cells_name_their_quantity_and_place() {
        let c = PUBLISHED.iter().find(|c| c.table == 3 && c.value_of_variable == 0.25).unwrap();
        assert_eq!((c.key(), c.label()), ("H_A", "Table 3, l_be = 0.25, A2 H".to_string()));
        let keys: Vec<&str> = COLUMNS[0].iter().map(PublishedCell::key).collect();
        assert_eq!(keys, ["H_A", "T_A", "H_B", "T_B"]);
        assert_eq!(COLUMNS[3][3].label(), "Table 3, l_be = 0, B2 T");
        for c in PUBLISHED {
            assert_eq!(quantity_of_key(c.key()), Some((c.quantity, c.is_a)));
        }
        assert_eq!(quantity_of_key("H_C"), None);
    }

    #[test]
    fn the_tables_do_not_have_t_b_equal_to_2_t_a() {
        // Why no single model of (6) can match every cell: it has T_B = 2 T_A exactly.
        let ratios: Vec<f64> = COLUMNS.iter().map(|col| col[3].value / col[1].value).collect();
        assert!(ratios.iter().any(|r| (r - 2.0).abs() > 0.2), "{ratios:?}");
    }
}
