//! The coefficients a, b, c, d of the paper's equation (6), a φ̈ + b φ̇ + c φ = d, by its
//! formulas (7)–(10) exactly as printed (docs/model.md §1.2).
//!
//! The printed formulas mix units (the weight M₃ in N stands where a mass belongs in
//! (7); a stiffness c₁ is added to a viscosity k₁ in (9); forces are printed in kN but
//! used as plain numbers). They are reproduced as printed, not "fixed": this layer
//! exists so that a reader of the paper can check its numbers.

use super::inputs::Inputs;

/// The coefficients of (6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// Inertia coefficient, (7).
    pub a: f64,
    /// Damping coefficient, (8).
    pub b: f64,
    /// Stiffness coefficient, (9).
    pub c: f64,
    /// Right-hand side, (10).
    pub d: f64,
}

/// cos of an angle in degrees (the paper's "180" is 180°).
fn cosd(deg: f64) -> f64 {
    deg.to_radians().cos()
}

fn sind(deg: f64) -> f64 {
    deg.to_radians().sin()
}

/// a, b, c, d by (7)–(10) as printed. The inputs are validated by [`Inputs::resolve`],
/// which also rejects a vanishing common denominator; so every term is finite.
pub fn coefficients(p: &Inputs) -> Coefficients {
    let (phi0, gamma0, theta0, rho0, d0, d01) =
        (p.phi0_deg, p.gamma0_deg, p.theta0_deg, p.rho0_deg, p.d0_deg, p.d01_deg);
    let den = p.denominator_d();
    let l_ab2 = p.l_ab * p.l_ab;

    // (7)
    let a = 4.0 * l_ab2 * p.l_be * p.m3 * sind(phi0 + gamma0) / ((p.l_bd + p.big_l_on) * den) + l_ab2 * p.m3;

    // (8)
    let b = 3.0 * p.k3 * p.l_ab + 4.0 * l_ab2 * p.k1 * cosd(phi0) * cosd(theta0);

    // (9); its second term prints θ without the 0 (an input of its own, default θ₀)
    let c = p.l_ab * p.l_bn * (p.c1 + p.k1) + 4.0 * p.l_ab * p.c3 * cosd(phi0) * cosd(p.theta_deg)
        - 4.0 * p.c3 * l_ab2 * p.l_bn * cosd(phi0 - 180.0 - d0 - gamma0) / ((p.l_bn + p.big_l_on) * den)
        - 4.0 * p.c3 * l_ab2 * p.l_bd * cosd(phi0 + 180.0 - rho0 - gamma0) / ((p.l_bd + p.big_l_od) * den)
        - 4.0 * p.c3 * l_ab2 * p.l_bd1 * cosd(phi0 - 180.0 - d01 - gamma0) / ((p.l_bd1 + p.big_l_o1d1) * den)
        - 3.0 * p.c3 * p.l_ab;

    // (10); it prints the lower-case lengths l_OD, l_ON, l_O1D1 (Table 1's)
    let bracket = 4.0 * p.r_z * p.l_ab * p.l_on * cosd(180.0 - rho0 - gamma0)
        - 4.0 * p.l_ab * p.l_be * p.q * cosd(phi0)
        - 4.0 * p.r_x * p.l_ab * p.l_od * sind(gamma0)
        - 4.0 * p.l_ab * p.l_o1d1 * sind(gamma0);
    let d = (p.q - p.p_z - p.r_k - p.r_k1) * p.l_ab * cosd(phi0)
        - p.r_x * sind(phi0)
        - 4.0 * p.l_ab * p.l_bd1 * cosd(180.0 - rho0 - gamma0) * p.r_x / ((p.l_bd + p.l_od) * den)
        + bracket / ((p.l_bd + p.l_bd1) * den);

    Coefficients { a, b, c, d }
}

impl Coefficients {
    /// The value of c1 above which c > 0 for these inputs (c is linear in c1, slope
    /// l_AB·l_BN > 0). Used to tell a user how large c1 must be.
    pub fn c1_threshold(inputs: &Inputs) -> f64 {
        let c_at_zero = coefficients(&Inputs { c1: 0.0, ..*inputs }).c;
        -c_at_zero / (inputs.l_ab * inputs.l_bn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table1(c1: f64) -> Inputs {
        Inputs::resolve(&[("c1", c1)]).unwrap()
    }

    #[test]
    fn table1_values_by_hand() {
        // Spot values worked out term by term with a calculator from the printed (7), (8):
        // D = cos 70°, a = 4·0.25·0.25·100·sin 55°/(0.48·cos 70°) + 25.
        let p = table1(0.0);
        let k = coefficients(&p);
        let a = 25.0 * (55f64.to_radians().sin() / (0.48 * 70f64.to_radians().cos())) + 25.0;
        let b = 15.0 + 18.0 * 15f64.to_radians().cos();
        assert!((k.a - a).abs() < 1e-12 * a);
        assert!((k.b - b).abs() < 1e-12 * b);
        assert!((k.a - 149.742).abs() < 1e-3, "{}", k.a);
    }

    #[test]
    fn c_is_linear_in_c1_and_threshold_is_where_c_vanishes() {
        let p = table1(0.0);
        let t = Coefficients::c1_threshold(&p);
        assert!(t > 0.0);
        let c = coefficients(&Inputs { c1: t, ..p }).c;
        assert!(c.abs() < 1e-9 * 3000.0, "{c}");
        let c1 = coefficients(&table1(1000.0)).c - coefficients(&table1(0.0)).c;
        assert!((c1 - 1000.0 * 0.5 * 0.25).abs() < 1e-9);
    }

    #[test]
    fn q_defaults_to_m3_in_d() {
        let d1 = coefficients(&Inputs::resolve(&[("c1", 0.0), ("m3", 50.0)]).unwrap()).d;
        let d2 = coefficients(&Inputs::resolve(&[("c1", 0.0), ("m3", 50.0), ("q", 50.0)]).unwrap()).d;
        let d3 = coefficients(&Inputs::resolve(&[("c1", 0.0), ("m3", 50.0), ("q", 100.0)]).unwrap()).d;
        assert_eq!(d1, d2);
        assert_ne!(d1, d3);
    }
}
