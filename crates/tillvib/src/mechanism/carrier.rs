//! The carrying vehicle (docs/model.md §2.11): a planar rigid vehicle in heave z_c and
//! pitch θ_c on two linear, bilateral tyres that read the same soil track as the
//! implement, ahead of it, and moves the hitch point A. The coupling is one-way: the
//! implement's reaction on the vehicle is neglected (its size is estimated in the docs).
//!
//! - [`CarrierParams`]: the parameters, their validation and the `"row-crop-tractor"`
//!   preset;
//! - [`BaseMotion`]: the prescribed motion of A and of the hitch frame that the implement
//!   feels, and [`Implement::evaluate_moving`], the implement's nonlinear equations with
//!   that rheonomic base motion (generic over [`Real`], for SIMD lanes);
//! - [`CarrierLinear`]: what the linear model needs of the vehicle, and the frequency
//!   response of the implement on it.
//!
//! Conventions: z_c up from the vehicle's static equilibrium on flat soil, θ_c
//! counter-clockwise with X forward and Z up (nose up, rear down), the same sense as the
//! implement's γ and φ. A sits `lever` = wheelbase − l_cg + l_ra behind the centre of
//! mass, so z_A = z_c − lever·θ_c (the vehicle's small-angle ride kinematics).

use nalgebra::{Complex, DMatrix};

use super::Implement;
use super::dynamics::{Base, Evaluation, SoilInput};
use super::frf::Response;
use super::kinematics::{Frame, Posture};
use super::linear::{LinearModel, Mode};
use super::params::Hitch;
use crate::error::{Error, Result, non_negative, positive};
use crate::lanes::Real;

type C64 = Complex<f64>;

/// The parameters of a carrying vehicle (docs/model.md §2.11), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarrierParams {
    /// Sprung mass of the vehicle, kg.
    pub m: f64,
    /// Pitch moment of inertia about its centre of mass, kg·m².
    pub i_p: f64,
    /// Wheelbase: front axle to rear axle, m.
    pub wheelbase: f64,
    /// Distance of the centre of mass behind the front axle, m (0 < l_cg < wheelbase).
    pub l_cg: f64,
    /// Radial stiffness of the front axle's tyres together, N/m.
    pub k_f: f64,
    /// Radial damping of the front axle's tyres together, N·s/m.
    pub c_f: f64,
    /// Radial stiffness of the rear axle's tyres together, N/m.
    pub k_r: f64,
    /// Radial damping of the rear axle's tyres together, N·s/m.
    pub c_r: f64,
    /// Distance of the hitch point A behind the rear axle, m (> 0).
    pub l_ra: f64,
}

/// The names of [`CarrierParams`]' fields, in the order of its parameter dictionary.
pub const CARRIER_PARAMETER_NAMES: [&str; 9] =
    ["m", "i_p", "wheelbase", "l_cg", "k_f", "c_f", "k_r", "c_r", "l_ra"];

/// The SI unit of each of [`CARRIER_PARAMETER_NAMES`], in the same order.
pub const CARRIER_PARAMETER_UNITS: [&str; 9] = ["kg", "kg·m²", "m", "m", "N/m", "N·s/m", "N/m", "N·s/m", "m"];

/// Longest wheelbase and hitch distance l_ra the model takes, m.
pub const MAX_CARRIER_LENGTH: f64 = 100.0;
/// Longest decay time of the vehicle's heave or pitch on its tyres the model takes, s
/// (2m/(c_f + c_r) and 2I_p/(c_f a² + c_r b²); the row-crop-tractor's are 1.3 and 0.74 s):
/// beyond it a run's warm-up would never end.
pub const MAX_CARRIER_SETTLING_TIME: f64 = 60.0;

/// Names accepted by [`CarrierParams::preset`].
pub const CARRIER_PRESETS: [&str; 1] = ["row-crop-tractor"];

impl CarrierParams {
    /// A documented example vehicle: `"row-crop-tractor"`, a mid-size (≈ 120 kW) row-crop
    /// tractor with a rear toolbar (docs/model.md §2.11 states where each value comes
    /// from).
    pub fn preset(name: &str) -> Result<CarrierParams> {
        match name {
            "row-crop-tractor" => Ok(CarrierParams {
                m: 6500.0,
                i_p: 7000.0,
                wheelbase: 2.80,
                l_cg: 1.70,
                k_f: 650.0e3,
                c_f: 4.0e3,
                k_r: 900.0e3,
                c_r: 6.0e3,
                l_ra: 1.10,
            }),
            other => Err(Error::invalid("carrier", format!("{other:?}"), "must be \"row-crop-tractor\"")),
        }
    }

    /// Checks every value; the error names the first bad parameter (`carrier.k_f`), its
    /// value and the fix.
    pub fn validate(&self) -> Result<()> {
        positive("carrier.m", self.m)?;
        positive("carrier.i_p", self.i_p)?;
        positive("carrier.wheelbase", self.wheelbase)?;
        positive("carrier.l_cg", self.l_cg)?;
        if self.l_cg >= self.wheelbase {
            return Err(Error::invalid(
                "carrier.l_cg",
                self.l_cg,
                format!(
                    "the centre of mass must lie between the axles: give 0 < l_cg < wheelbase = {}",
                    self.wheelbase
                ),
            ));
        }
        positive("carrier.k_f", self.k_f)?;
        non_negative("carrier.c_f", self.c_f)?;
        positive("carrier.k_r", self.k_r)?;
        non_negative("carrier.c_r", self.c_r)?;
        positive("carrier.l_ra", self.l_ra)?;
        for (name, value) in CARRIER_PARAMETER_NAMES.iter().zip(self.values()) {
            super::params::within_range(&format!("carrier.{name}"), value)?;
        }
        for (name, value) in [("carrier.wheelbase", self.wheelbase), ("carrier.l_ra", self.l_ra)] {
            if value > MAX_CARRIER_LENGTH {
                return Err(Error::invalid(
                    name,
                    value,
                    format!(
                        "is beyond the model's range: a vehicle's lengths are at most {MAX_CARRIER_LENGTH} m"
                    ),
                ));
            }
        }
        if self.c_f + self.c_r <= 0.0 {
            return Err(Error::invalid(
                "carrier.c_f",
                self.c_f,
                "with c_r = 0 too the vehicle's tyres have no damping, so it never settles: give c_f or c_r > 0 \
                 (N·s/m; the row-crop-tractor has 4e3 and 6e3)",
            ));
        }
        // decay times of the uncoupled heave and pitch, 2m/Σc and 2I/Σc·arm²
        let (a, b) = self.arms();
        let heave = 2.0 * self.m / (self.c_f + self.c_r);
        let pitch = 2.0 * self.i_p / (self.c_f * a * a + self.c_r * b * b);
        for (name, value, tau) in [("carrier.m", self.m, heave), ("carrier.i_p", self.i_p, pitch)] {
            if tau.is_nan() || tau > MAX_CARRIER_SETTLING_TIME {
                return Err(Error::invalid(
                    name,
                    value,
                    format!(
                        "makes the vehicle's {} motion on its tyres decay in {tau:.3e} s, more than \
                         {MAX_CARRIER_SETTLING_TIME} s: give a real vehicle's mass and inertia, or more tyre damping \
                         (carrier.c_f, carrier.c_r)",
                        if name == "carrier.m" { "heave" } else { "pitch" }
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The values in the order of [`CARRIER_PARAMETER_NAMES`].
    pub fn values(&self) -> [f64; 9] {
        [self.m, self.i_p, self.wheelbase, self.l_cg, self.k_f, self.c_f, self.k_r, self.c_r, self.l_ra]
    }

    /// Distance a of the centre of mass behind the front axle, and b ahead of the rear.
    fn arms(&self) -> (f64, f64) {
        (self.l_cg, self.wheelbase - self.l_cg)
    }

    /// Horizontal distance from the centre of mass back to A, m: z_A = z_c − lever·θ_c.
    pub fn lever(&self) -> f64 {
        self.wheelbase - self.l_cg + self.l_ra
    }

    /// X of the front and rear tyre contact points relative to A, m (both ahead of A).
    pub fn tyre_offsets(&self) -> [f64; 2] {
        [self.l_ra + self.wheelbase, self.l_ra]
    }

    /// Static tyre loads on flat soil, front then rear, N (the vehicle's weight alone).
    pub fn static_loads(&self) -> [f64; 2] {
        let (a, b) = self.arms();
        let w = self.m * crate::G;
        [w * b / self.wheelbase, w * a / self.wheelbase]
    }

    /// The vehicle's accelerations (z̈_c, θ̈_c) at state y = (z_c, θ_c), ẏ over tyre
    /// heights and rates (front, rear): bilateral linear tyres, forces measured from the
    /// static loads (docs/model.md §2.11).
    #[inline(always)]
    pub fn accelerations<T: Real>(&self, y: [T; 2], yd: [T; 2], heights: [T; 2], rates: [T; 2]) -> [T; 2] {
        let (a, b) = self.arms();
        let (sa, sb) = (T::splat(a), T::splat(b));
        let front = T::splat(self.k_f) * (heights[0] - y[0] - sa * y[1])
            + T::splat(self.c_f) * (rates[0] - yd[0] - sa * yd[1]);
        let rear = T::splat(self.k_r) * (heights[1] - y[0] + sb * y[1])
            + T::splat(self.c_r) * (rates[1] - yd[0] + sb * yd[1]);
        [(front + rear) / T::splat(self.m), (sa * front - sb * rear) / T::splat(self.i_p)]
    }

    /// The base motion the implement feels at vehicle state (y, ẏ, ÿ).
    #[inline(always)]
    pub fn base_motion<T: Real>(&self, y: [T; 2], yd: [T; 2], ydd: [T; 2]) -> BaseMotion<T> {
        let l = T::splat(self.lever());
        BaseMotion {
            z: y[0] - l * y[1],
            z_rate: yd[0] - l * yd[1],
            z_acc: ydd[0] - l * ydd[1],
            pitch: y[1],
            pitch_rate: yd[1],
            pitch_acc: ydd[1],
        }
    }

    /// M_c, C_c, K_c of y = (z_c, θ_c), and B_c, B_cd of the tyre inputs (front, rear):
    /// M_c ÿ + C_c ẏ + K_c y = B_c ξ + B_cd ξ̇.
    pub fn matrices(&self) -> [[[f64; 2]; 2]; 5] {
        let (a, b) = self.arms();
        let (kf, kr, cf, cr) = (self.k_f, self.k_r, self.c_f, self.c_r);
        [
            [[self.m, 0.0], [0.0, self.i_p]],
            [[cf + cr, a * cf - b * cr], [a * cf - b * cr, a * a * cf + b * b * cr]],
            [[kf + kr, a * kf - b * kr], [a * kf - b * kr, a * a * kf + b * b * kr]],
            [[kf, kr], [a * kf, -b * kr]],
            [[cf, cr], [a * cf, -b * cr]],
        ]
    }
}

impl LinearModel {
    /// The carrying vehicle's own modes (heave- and pitch-dominated), slowest first, in
    /// the form of the implement's (docs/model.md §2.4, the same eigen-solver), shapes
    /// in (z_c, θ_c); empty without a carrier. With one-way coupling the modes of the
    /// whole system are the implement's [`LinearModel::modes`] and these.
    pub fn carrier_modes(&self) -> Vec<Mode> {
        let Some(carrier) = &self.carrier else { return Vec::new() };
        let [m, c, k, ..] = carrier.params.matrices();
        let square = |a: &[[f64; 2]; 2]| DMatrix::from_fn(2, 2, |i, j| a[i][j]);
        let mut vehicle = self.clone();
        vehicle.carrier = None;
        vehicle.dof = 2;
        vehicle.m = square(&m);
        vehicle.c = square(&c);
        vehicle.k = square(&k);
        vehicle.modes()
    }

    /// With a carrier, the tyres' delays (front, rear) behind the front tyre that belong
    /// with the implement's `delays` of [`LinearModel::track_delays`] (referred to the
    /// front tyre): the speed is recovered from W's, V₀ = (X_f − X_W)/τ_W.
    pub(crate) fn tyre_delays(&self, delays: [f64; 3]) -> [f64; 2] {
        match &self.carrier {
            Some(c) => {
                let x_f = c.params.tyre_offsets()[0];
                let ahead = x_f - self.track_offsets[2];
                [0.0, delays[2] * c.params.wheelbase / ahead]
            }
            None => [0.0; 2],
        }
    }
}

/// The prescribed motion of the hitch point A (vertical, from its static height h_a)
/// and of the hitch frame's pitch (counter-clockwise, rad), with their rates and
/// accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseMotion<T> {
    /// z_A, m.
    pub z: T,
    /// ż_A, m/s.
    pub z_rate: T,
    /// z̈_A, m/s².
    pub z_acc: T,
    /// θ_c, rad.
    pub pitch: T,
    /// θ̇_c, rad/s.
    pub pitch_rate: T,
    /// θ̈_c, rad/s².
    pub pitch_acc: T,
}

impl<T: Real> Base<T> for BaseMotion<T> {
    #[inline(always)]
    fn raise(&self, z: T, z_rate: T) -> (T, T) {
        (z + self.z, z_rate + self.z_rate)
    }
    #[inline(always)]
    fn load(&self, weight: T, m: T) -> T {
        weight + m * self.z_acc
    }
    #[inline(always)]
    fn hitch(&self, phi: T, phi_rate: T) -> (T, T) {
        (phi - self.pitch, phi_rate - self.pitch_rate)
    }
    /// The frame's pitch acceleration drives the body through M₁₂ (γ = θ_c prescribed).
    #[inline(always)]
    fn parallelogram(&self, gf0: T, h0: T, m12: T, m11: T) -> T {
        (gf0 - h0 - m12 * self.pitch_acc) / m11
    }
}

impl<T: Real> BaseMotion<T> {
    /// A held still at its static height (the model without a carrier).
    pub fn still() -> Self {
        let z = T::zero();
        BaseMotion { z, z_rate: z, z_acc: z, pitch: z, pitch_rate: z, pitch_acc: z }
    }
}

impl Implement {
    /// The carrying vehicle, if the implement has one (docs/model.md §2.11).
    pub fn carrier(&self) -> Option<&CarrierParams> {
        self.carrier.as_ref()
    }

    /// This implement on carrier `carrier` (validated; A's static height stays h_a).
    /// Refused when a soil-reading point of the implement is not behind the rear tyre.
    pub fn with_carrier(mut self, carrier: CarrierParams) -> Result<Implement> {
        carrier.validate()?;
        let front_most = self.track_offsets().into_iter().fold(f64::MIN, f64::max);
        if front_most >= carrier.l_ra {
            return Err(Error::invalid(
                "carrier.l_ra",
                carrier.l_ra,
                format!(
                    "the implement's rollers and working body (up to {front_most} m ahead of A) must trail \
                     the rear tyre: give l_ra > {front_most}"
                ),
            ));
        }
        self.carrier = Some(carrier);
        Ok(self)
    }

    /// The implement's nonlinear accelerations, roller forces and working depth at state
    /// (q, q̇) over soil `soil` when A and the hitch frame move as `base` prescribes
    /// (docs/model.md §2.11): every point's height gains z_A, the base's acceleration
    /// acts on the tool as the inertial force −m z̈_A at E, the hitch spring acts on
    /// φ − θ_c, and a parallelogram body's pitch is γ = θ_c (prescribed; a pin body
    /// pitches freely). With `BaseMotion::still()` it is the model of
    /// [`Implement::evaluate`] to round-off (not bit for bit: the engine's path without
    /// a carrier does not come here).
    pub fn evaluate_moving<T: Real>(
        &self,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
        base: &BaseMotion<T>,
    ) -> Evaluation<T> {
        self.evaluate_moving_scaled(q, qd, soil, base, [T::one(); 3])
    }

    /// [`Implement::evaluate_moving`] with the soil factors `factor` at O, O₁, W
    /// (docs/model.md §3.8), as [`Implement::evaluate_scaled`] takes them: roller i's
    /// contact stiffness times factor\[i\], the working body's soil reaction times
    /// factor\[2\]. A factor of 1 gives the bits of `evaluate_moving` (x·1 = x).
    pub fn evaluate_moving_scaled<T: Real>(
        &self,
        q: [T; 2],
        qd: [T; 2],
        soil: &SoilInput<T>,
        base: &BaseMotion<T>,
        factor: [T; 3],
    ) -> Evaluation<T> {
        let p = &self.params;
        let pin = p.hitch == Hitch::Pin;
        let gamma = if pin { q[1] } else { base.pitch };
        let rate = [qd[0], if pin { qd[1] } else { base.pitch_rate }];
        let posture = Posture::at(p.phi0, [q[0], gamma], true);
        self.evaluate_on(&posture, true, rate, soil, factor, false, base)
    }

    /// The linear terms of the base motion w = (z_A, θ_c) about the equilibrium q*
    /// (docs/model.md §2.11), for [`LinearModel`]'s carrier.
    pub(crate) fn carrier_linear(&self, lin: &LinearModel, carrier: CarrierParams) -> CarrierLinear {
        let n = lin.dof;
        let p = &self.params;
        let q_star = lin.equilibrium.q;
        // The implement's forces and heights as functions of (φ, γ) at the equilibrium:
        // the pin kinematics, whatever the hitch (a parallelogram's γ is θ_c).
        // (the derived constants, the bound speed and its soil law do not depend on it)
        let mut as_pin = self.clone();
        as_pin.params.hitch = Hitch::Pin;
        as_pin.carrier = None;
        let st = as_pin.statics([q_star[0], if n == 2 { q_star[1] } else { 0.0 }], [0.0; 3]);
        let mass = as_pin.mass_matrix([q_star[0], if n == 2 { q_star[1] } else { 0.0 }]);
        let e = Frame::new(p.h_a, p.l_ab, p.phi0, [q_star[0], if n == 2 { q_star[1] } else { 0.0 }], true)
            .point(p.e);
        let mut b = [[0.0; 2]; 2];
        let mut bd = [[0.0; 2]; 2];
        let mut bdd = [[0.0; 2]; 2];
        for i in 0..n {
            b[i][0] = -(0..3).map(|j| lin.b[(i, j)]).sum::<f64>();
            bd[i][0] = -(0..3).map(|j| lin.bd[(i, j)]).sum::<f64>();
            bdd[i][0] = -p.m * e.jz[i];
        }
        b[0][1] = p.k_h;
        bd[0][1] = p.c_h;
        let pin = n == 2;
        if !pin {
            b[0][1] -= st.stiffness[0][1];
            bd[0][1] -= st.damping[0][1];
            bdd[0][1] -= mass[(0, 1)];
        }
        let pitch_gain = |g: &[f64; 2]| if pin { 0.0 } else { g[1] };
        CarrierLinear {
            params: carrier,
            base_b: b,
            base_bd: bd,
            base_bdd: bdd,
            depth_w: [1.0, pitch_gain(&st.depth_q)],
            roller_w: [[1.0, pitch_gain(&st.roller_q[0])], [1.0, pitch_gain(&st.roller_q[1])]],
        }
    }
}

/// What the linear model needs of the carrier (docs/model.md §2.11): the implement's
/// linear terms in the base motion w = (z_A, θ_c),
/// M₀ Δq̈ + C Δq̇ + K Δq = B u + B_d u̇ + B_w w + B_ẇ ẇ + B_ẅ ẅ,
/// the heights' feedthrough Z_P = … + g_P,w · w, and the vehicle itself.
#[derive(Debug, Clone, PartialEq)]
pub struct CarrierLinear {
    /// The vehicle.
    pub params: CarrierParams,
    /// B_w, dof rows × (z_A, θ_c) (row 1 unused for a parallelogram hitch).
    pub base_b: [[f64; 2]; 2],
    /// B_ẇ.
    pub base_bd: [[f64; 2]; 2],
    /// B_ẅ.
    pub base_bdd: [[f64; 2]; 2],
    /// ∂Z_W/∂w: W's height moves by depth_w · w.
    pub depth_w: [f64; 2],
    /// ∂Z_i/∂w of each roller axle.
    pub roller_w: [[f64; 2]; 2],
}

impl CarrierLinear {
    /// The base motion ŵ = (ẑ_A, θ̂_c) at angular frequency `omega` per unit front-track
    /// amplitude, for tyre inputs `tyres` (front, rear) = e^(−iωτ).
    pub fn base_at(&self, omega: f64, tyres: [C64; 2]) -> [C64; 2] {
        let [m, c, k, b, bd] = self.params.matrices();
        let iw = C64::new(0.0, omega);
        let dynamic = |i: usize, j: usize| C64::new(k[i][j] - omega * omega * m[i][j], 0.0) + iw * c[i][j];
        let rhs: [C64; 2] = std::array::from_fn(|i| {
            (0..2).map(|j| (C64::new(b[i][j], 0.0) + iw * bd[i][j]) * tyres[j]).sum::<C64>()
        });
        let det = dynamic(0, 0) * dynamic(1, 1) - dynamic(0, 1) * dynamic(1, 0);
        let z = (dynamic(1, 1) * rhs[0] - dynamic(0, 1) * rhs[1]) / det;
        let theta = (dynamic(0, 0) * rhs[1] - dynamic(1, 0) * rhs[0]) / det;
        [z - self.params.lever() * theta, theta]
    }

    /// The implement's depth deviation and roller forces on the carrier at `omega`, with
    /// the delays of O, O₁, W and of the front and rear tyres (all referred to one point).
    #[allow(clippy::needless_range_loop)] // i, j index several matrices at once
    pub fn response(
        &self,
        lin: &LinearModel,
        omega: f64,
        delays: [f64; 3],
        tyre_delays: [f64; 2],
    ) -> Response {
        let n = lin.dof;
        let iw = C64::new(0.0, omega);
        let u: [C64; 3] = std::array::from_fn(|j| (-iw * delays[j]).exp());
        let w = self.base_at(omega, [(-iw * tyre_delays[0]).exp(), (-iw * tyre_delays[1]).exp()]);
        let mut rhs = [C64::new(0.0, 0.0); 2];
        for i in 0..n {
            for (j, uj) in u.iter().enumerate() {
                rhs[i] += (C64::new(lin.b[(i, j)], 0.0) + iw * lin.bd[(i, j)]) * uj;
            }
            for (j, wj) in w.iter().enumerate() {
                rhs[i] += (C64::new(self.base_b[i][j] - omega * omega * self.base_bdd[i][j], 0.0)
                    + iw * self.base_bd[i][j])
                    * wj;
            }
        }
        let dq = lin.solve_dynamic(omega, rhs);
        let along = |row: &nalgebra::DVector<f64>, feed: &[f64; 2]| -> C64 {
            (0..n).map(|i| dq[i] * row[i]).sum::<C64>() + w[0] * feed[0] + w[1] * feed[1]
        };
        let depth = u[2] - along(&lin.depth_q, &self.depth_w);
        let roller_force = std::array::from_fn(|i| {
            (C64::new(lin.roller_stiffness[i], 0.0) + iw * lin.roller_damping[i])
                * (u[i] - along(&lin.roller_q[i], &self.roller_w[i]))
        });
        Response { depth, roller_force }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Pack;

    fn on_tractor(name: &str) -> Implement {
        let tractor = CarrierParams::preset("row-crop-tractor").expect("preset");
        Implement::preset(name).expect("preset").with_carrier(tractor).expect("carrier")
    }

    fn base(v: [f64; 6]) -> BaseMotion<f64> {
        BaseMotion { z: v[0], z_rate: v[1], z_acc: v[2], pitch: v[3], pitch_rate: v[4], pitch_acc: v[5] }
    }

    #[test]
    fn a_still_base_is_the_model_without_a_carrier() {
        for name in ["row-unit", "cultivator"] {
            let imp = on_tractor(name);
            for (q, qd, h) in [
                ([0.01, -0.02], [0.1, -0.3], [0.01, 0.0, -0.01]),
                ([-0.05, 0.04], [-0.4, 0.1], [0.05, 0.04, 0.03]),
            ] {
                let soil = SoilInput { height: h, rate: [0.1, -0.2, 0.3] };
                let a = imp.evaluate(q, qd, &soil);
                let b = imp.evaluate_moving(q, qd, &soil, &BaseMotion::still());
                for i in 0..imp.dof() {
                    assert!((a.qdd[i] - b.qdd[i]).abs() <= 1e-12 * a.qdd[i].abs().max(1.0), "{name}");
                }
                assert!((a.depth - b.depth).abs() <= 1e-15);
                for i in 0..2 {
                    assert!((a.roller_force[i] - b.roller_force[i]).abs() <= 1e-9);
                }
            }
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // i indexes the bases and the lanes
    fn lanes_equal_scalar_moving_evaluations() {
        let imp = on_tractor("cultivator");
        let bases = [[0.01, 0.1, 2.0, 0.01, -0.1, 3.0], [-0.02, 0.0, -1.0, -0.02, 0.2, 0.0]];
        let pack = |f: &dyn Fn(usize) -> f64| Pack([f(0), f(1), f(0), f(1)]);
        let b = BaseMotion {
            z: pack(&|i| bases[i][0]),
            z_rate: pack(&|i| bases[i][1]),
            z_acc: pack(&|i| bases[i][2]),
            pitch: pack(&|i| bases[i][3]),
            pitch_rate: pack(&|i| bases[i][4]),
            pitch_acc: pack(&|i| bases[i][5]),
        };
        let soil = SoilInput { height: [Pack([0.01; 4]); 3], rate: [Pack([0.02; 4]); 3] };
        let wide = imp.evaluate_moving([Pack([0.02; 4]), Pack([-0.01; 4])], [Pack([0.1; 4]); 2], &soil, &b);
        for i in 0..2 {
            let s = SoilInput { height: [0.01; 3], rate: [0.02; 3] };
            let one = imp.evaluate_moving([0.02, -0.01], [0.1; 2], &s, &base(bases[i]));
            assert!((wide.qdd[0].0[i] - one.qdd[0]).abs() <= 1e-12 * one.qdd[0].abs().max(1.0));
            assert!((wide.qdd[1].0[i + 2] - one.qdd[1]).abs() <= 1e-12 * one.qdd[1].abs().max(1.0));
        }
    }

    /// The linear carrier terms are the derivatives of the nonlinear model with moving
    /// base at the equilibrium (central differences).
    #[test]
    #[allow(clippy::needless_range_loop)] // i indexes the accelerations and the expectation
    fn carrier_linear_terms_match_central_differences() {
        for name in ["row-unit", "cultivator"] {
            let imp = on_tractor(name);
            let lin = imp.linearize().expect("linear");
            let c = lin.carrier.as_ref().expect("carrier");
            let n = lin.dof;
            let q = lin.equilibrium.q;
            let soil = SoilInput::flat();
            let m_inv = lin.m.clone().try_inverse().expect("M");
            // columns: z, ż, z̈, θ, θ̇, θ̈ of the base motion
            let expected = |col: usize| -> Vec<f64> {
                let (mat, j) = match col {
                    0 => (&c.base_b, 0),
                    1 => (&c.base_bd, 0),
                    2 => (&c.base_bdd, 0),
                    3 => (&c.base_b, 1),
                    4 => (&c.base_bd, 1),
                    _ => (&c.base_bdd, 1),
                };
                (0..n).map(|i| (0..n).map(|k| m_inv[(i, k)] * mat[k][j]).sum()).collect()
            };
            for col in 0..6 {
                let h = 1e-6;
                let mut plus = [0.0; 6];
                plus[col] = h;
                let minus = plus.map(|v| -v);
                let ep = imp.evaluate_moving(q, [0.0; 2], &soil, &base(plus));
                let em = imp.evaluate_moving(q, [0.0; 2], &soil, &base(minus));
                let want = expected(col);
                for i in 0..n {
                    let fd = (ep.qdd[i] - em.qdd[i]) / (2.0 * h);
                    assert!(
                        (fd - want[i]).abs() <= 1e-6 * want[i].abs().max(1.0),
                        "{name}: qdd[{i}] by base column {col}: {fd} vs {}",
                        want[i]
                    );
                }
                if col == 0 || col == 3 {
                    let j = col / 3;
                    let fd = (ep.depth - em.depth) / (2.0 * h);
                    assert!((fd + c.depth_w[j]).abs() <= 1e-8, "{name} depth {col}: {fd}");
                    for r in 0..2 {
                        let fd = (ep.penetration[r] - em.penetration[r]) / (2.0 * h);
                        assert!((fd + c.roller_w[r][j]).abs() <= 1e-8, "{name} roller {r} {col}");
                    }
                }
            }
        }
    }

    /// A uniform rise of the track lifts tyres, A, rollers and W alike: the depth does
    /// not change at zero frequency, with or without hitch springs and preloads.
    #[test]
    fn long_waves_move_tool_and_soil_together() {
        for name in ["row-unit", "cultivator"] {
            let imp = on_tractor(name);
            let lin = imp.linearize().expect("linear");
            let delays = lin.track_delays(2.0).expect("delays");
            let h = lin.response_at(1e-7, delays).depth;
            assert!(h.norm() < 1e-6, "{name}: |H(0)| = {}", h.norm());
            let bare = Implement::preset(name).expect("preset").linearize().expect("linear");
            let bare_h = bare.response_at(1e-7, bare.track_delays(2.0).expect("delays")).depth;
            assert!(bare_h.norm() > 100.0 * h.norm(), "{name}: without a carrier {}", bare_h.norm());
            // vehicle alone: a unit track lifts A by one and does not pitch it
            let w = lin.carrier.as_ref().unwrap().base_at(1e-9, [C64::new(1.0, 0.0); 2]);
            assert!((w[0] - 1.0).norm() < 1e-9 && w[1].norm() < 1e-9);
        }
    }

    /// The statics of the vehicle by hand: on tyre heights s_f, s_r at rest the tyres
    /// are undeflected, so the axles sit at s_f, s_r and A on their line, l_ra behind.
    #[test]
    fn static_vehicle_geometry_by_hand() {
        let c = CarrierParams::preset("row-crop-tractor").unwrap();
        let lin = on_tractor("row-unit").linearize().unwrap();
        let cl = lin.carrier.as_ref().unwrap();
        let (s_f, s_r) = (0.03, -0.01);
        let w = cl.base_at(0.0, [C64::new(s_f, 0.0), C64::new(s_r, 0.0)]);
        let pitch = (s_f - s_r) / c.wheelbase;
        assert!((w[1].re - pitch).abs() < 1e-15);
        assert!((w[0].re - (s_r - c.l_ra * pitch)).abs() < 1e-15);
        // static loads split by the lever rule
        let [f, r] = c.static_loads();
        assert!(
            (f + r - c.m * crate::G).abs() < 1e-9 && (f * c.l_cg - r * (c.wheelbase - c.l_cg)).abs() < 1e-6
        );
    }

    #[test]
    fn validation_names_the_carrier_parameter() {
        let mut c = CarrierParams::preset("row-crop-tractor").unwrap();
        c.l_cg = 3.0;
        let err = Implement::preset("row-unit").unwrap().with_carrier(c).expect_err("cg outside");
        assert!(matches!(&err, Error::InvalidParameter { name, .. } if name == "carrier.l_cg"), "{err}");
        c.l_cg = 1.7;
        c.k_r = f64::NAN;
        assert!(c.validate().expect_err("NaN").to_string().contains("carrier.k_r"));
        c.k_r = 900e3;
        c.l_ra = -0.5;
        assert!(c.validate().expect_err("ahead").to_string().contains("carrier.l_ra"));
        assert!(CarrierParams::preset("combine").is_err());
    }

    #[test]
    fn preset_modes_are_a_tractor_s() {
        let lin = on_tractor("row-unit").linearize().unwrap();
        let modes = lin.carrier_modes();
        assert_eq!(modes.len(), 2);
        for m in &modes {
            assert!(m.natural_frequency > 2.0 && m.natural_frequency < 5.0, "{}", m.natural_frequency);
            assert!(m.damping_ratio > 0.0 && m.damping_ratio < 0.3);
        }
        assert!(Implement::preset("row-unit").unwrap().linearize().unwrap().carrier_modes().is_empty());
    }
}
