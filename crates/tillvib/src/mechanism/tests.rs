//! Unit tests of the mechanism core against finite differences, lane-wise SIMD
//! agreement, hand-computable static cases and the presets' requirements.

use crate::lanes::Pack;
use nalgebra::DMatrix;

use super::*;
use crate::Error;

fn presets() -> Vec<Implement> {
    presets::NAMES.iter().map(|n| Implement::preset(n).expect("preset is valid")).collect()
}

/// The presets with speed- and depth-dependent soil forces (docs/model.md §2.12), bound
/// to travel speeds: the cultivator as 7 primary field-cultivator tines pulled down
/// (vertical ratio −0.2) at 8 and 12 km/h, the row unit with an opener whose draft per
/// cm rises with speed and lifts it (ratio 1.3).
pub(super) fn with_soil_forces() -> Vec<Implement> {
    let mut out = Vec::new();
    let mut p = presets::params("cultivator").expect("preset");
    p.soil_force =
        Some(SoilForce::d497("field-cultivator-primary", Texture::Medium, 7.0, -0.2).expect("row"));
    p.p_x = 0.0;
    p.p_z = 0.0;
    let cultivator = Implement::new(p).expect("valid");
    for v in [8.0 / 3.6, 12.0 / 3.6] {
        out.push(cultivator.at_speed(v).expect("speed"));
    }
    let mut p = presets::params("row-unit").expect("preset");
    p.soil_force = Some(SoilForce {
        a: 30.0,
        b: 2.0,
        c: 0.15,
        texture_factor: 1.0,
        width: 1.0,
        per_depth: true,
        vertical_ratio: 1.3,
    });
    p.p_x = 100.0;
    p.p_z = 150.0;
    out.push(Implement::new(p).expect("valid").at_speed(3.0).expect("speed"));
    out
}

fn soil(h: [f64; 3], r: [f64; 3]) -> SoilInput<f64> {
    SoilInput { height: h, rate: r }
}

#[test]
fn validation_names_the_parameter() {
    let mut p = presets::params("row-unit").expect("preset");
    p.m = -1.0;
    assert!(matches!(Implement::new(p.clone()), Err(Error::InvalidParameter { name, .. }) if name == "m"));
    p.m = 75.0;
    p.rollers[1].r = 0.0;
    let err = Implement::new(p.clone()).expect_err("zero radius");
    assert!(err.to_string().contains("rollers[1].r"), "{err}");
    p.rollers[1].r = 0.15;
    p.w[1] = f64::NAN;
    assert!(Implement::new(p).expect_err("NaN").to_string().contains("w.z"));
    assert!(Hitch::parse("pinn").expect_err("misspelled").to_string().contains("hitch"));
    assert!(Implement::preset("plough").is_err());
}

#[test]
fn simd_lanes_equal_scalar_evaluations() {
    for imp in presets() {
        let qs = [[0.01, -0.02], [0.03, 0.01], [-0.05, 0.04], [0.0, 0.0]];
        let qds = [[0.1, -0.3], [0.0, 0.2], [-0.4, 0.1], [0.3, 0.0]];
        let hs = [[0.01, 0.0, -0.01], [0.0, 0.02, 0.01], [-0.03, 0.0, 0.0], [0.05, 0.04, 0.03]];
        let lane = |f: &dyn Fn(usize) -> f64| Pack([f(0), f(1), f(2), f(3)]);
        let q = [lane(&|i| qs[i][0]), lane(&|i| qs[i][1])];
        let qd = [lane(&|i| qds[i][0]), lane(&|i| qds[i][1])];
        let height = [lane(&|i| hs[i][0]), lane(&|i| hs[i][1]), lane(&|i| hs[i][2])];
        let rate = [lane(&|i| 0.1 * hs[i][2]), lane(&|i| -0.2 * hs[i][0]), lane(&|i| hs[i][1])];
        let wide = imp.evaluate(q, qd, &SoilInput { height, rate });
        for i in 0..4 {
            let s = soil(hs[i], [0.1 * hs[i][2], -0.2 * hs[i][0], hs[i][1]]);
            let one = imp.evaluate(qs[i], qds[i], &s);
            let qdd0: [f64; 4] = wide.qdd[0].0;
            let qdd1: [f64; 4] = wide.qdd[1].0;
            let f0: [f64; 4] = wide.roller_force[0].0;
            let depth: [f64; 4] = wide.depth.0;
            assert!((qdd0[i] - one.qdd[0]).abs() <= 1e-12 * one.qdd[0].abs().max(1.0));
            assert!((qdd1[i] - one.qdd[1]).abs() <= 1e-12 * one.qdd[1].abs().max(1.0));
            assert!((f0[i] - one.roller_force[0]).abs() <= 1e-9);
            assert!((depth[i] - one.depth).abs() <= 1e-15);
        }
    }
}

#[test]
fn evaluation_near_a_posture_equals_the_direct_one() {
    for imp in presets() {
        let q0 = imp.equilibrium().expect("equilibrium").q;
        let base = imp.posture(q0);
        let s = soil([0.01, -0.02, 0.005], [0.2, -0.1, 0.05]);
        let qd = [0.3, -0.4];
        let mut worst: f64 = 0.0;
        for k in -20..=20 {
            let d = k as f64 * 0.0005; // up to the series limit of 0.01 rad
            let q = [q0[0] + d, q0[1] - 0.7 * d];
            let near = imp.evaluate_near(&base, q, qd, &s, [1.0; 3]);
            let direct = imp.evaluate(q, qd, &s);
            for i in 0..2 {
                let scale = direct.qdd[i].abs().max(1.0);
                worst = worst.max((near.qdd[i] - direct.qdd[i]).abs() / scale);
                assert!((near.roller_force[i] - direct.roller_force[i]).abs() <= 1e-9);
            }
            assert!((near.depth - direct.depth).abs() <= 1e-15);
        }
        // the sines and cosines agree to an ulp or two (ε ≈ 2.2e-16); through the
        // contact deflections that is k·l·ε ≈ 1.2e5 N/m · 0.6 m · 2.2e-16 ≈ 2e-11 N on
        // forces of order m·g ≈ 2e3 N, about 1e-14 relative per term: a few terms give
        // the bound (measured: 1.1e-14)
        assert!(worst <= 1e-13, "relative difference {worst:e}");
        // beyond the series limit the direct trigonometry is used, bit for bit
        let far = [q0[0] + 0.3, q0[1] - 0.2];
        assert_eq!(imp.evaluate_near(&base, far, qd, &s, [1.0; 3]), imp.evaluate(far, qd, &s));
    }
}

#[test]
fn parallelogram_mass_is_m_l_squared() {
    let imp = Implement::preset("row-unit").expect("preset");
    let p = imp.params();
    let lin = imp.linearize().expect("linear");
    assert_eq!(lin.m.shape(), (1, 1));
    assert!((lin.m[(0, 0)] - p.m * p.l_ab * p.l_ab).abs() < 1e-12);
}

/// Central differences of the nonlinear accelerations, premultiplied by M, must equal
/// −K, −C, B and B_d (at equilibrium Q − h = 0, so dM⁻¹ drops out).
#[test]
fn linearisation_matches_central_differences() {
    for imp in presets().into_iter().chain(with_soil_forces()) {
        let lin = imp.linearize().expect("linear");
        let n = lin.dof;
        let q0 = lin.equilibrium.q;
        let acc = |q: [f64; 2], qd: [f64; 2], h: [f64; 3], r: [f64; 3]| {
            let e = imp.evaluate(q, qd, &soil(h, r));
            DMatrix::from_fn(n, 1, |i, _| e.qdd[i])
        };
        let eps = 1e-6;
        let check = |name: &str, analytic: f64, numeric: f64, scale: f64| {
            assert!(
                (analytic - numeric).abs() <= 1e-6 * scale,
                "{name}: analytic {analytic} vs finite difference {numeric}"
            );
        };
        let mut num_k = DMatrix::zeros(n, n);
        let mut num_c = DMatrix::zeros(n, n);
        for j in 0..n {
            let mut qp = q0;
            let mut qm = q0;
            qp[j] += eps;
            qm[j] -= eps;
            let dk =
                (acc(qp, [0.0; 2], [0.0; 3], [0.0; 3]) - acc(qm, [0.0; 2], [0.0; 3], [0.0; 3])) / (2.0 * eps);
            let mut vp = [0.0; 2];
            let mut vm = [0.0; 2];
            vp[j] = eps;
            vm[j] = -eps;
            let dc = (acc(q0, vp, [0.0; 3], [0.0; 3]) - acc(q0, vm, [0.0; 3], [0.0; 3])) / (2.0 * eps);
            for i in 0..n {
                num_k[(i, j)] = -dk[(i, 0)];
                num_c[(i, j)] = -dc[(i, 0)];
            }
        }
        let mk = &lin.m * num_k;
        let mc = &lin.m * num_c;
        let ks = lin.k.abs().max();
        let cs = lin.c.abs().max();
        for i in 0..n {
            for j in 0..n {
                check("K", lin.k[(i, j)], mk[(i, j)], ks);
                check("C", lin.c[(i, j)], mc[(i, j)], cs);
            }
        }
        let bs = lin.b.abs().max();
        let bds = lin.bd.abs().max();
        for s in 0..3 {
            let mut hp = [0.0; 3];
            let mut hm = [0.0; 3];
            hp[s] = eps;
            hm[s] = -eps;
            let db =
                &lin.m * (acc(q0, [0.0; 2], hp, [0.0; 3]) - acc(q0, [0.0; 2], hm, [0.0; 3])) / (2.0 * eps);
            let dbd =
                &lin.m * (acc(q0, [0.0; 2], [0.0; 3], hp) - acc(q0, [0.0; 2], [0.0; 3], hm)) / (2.0 * eps);
            for i in 0..n {
                check("B", lin.b[(i, s)], db[(i, 0)], bs);
                check("Bd", lin.bd[(i, s)], dbd[(i, 0)], bds);
            }
        }
    }
}

#[test]
fn equilibrium_residual_and_presets_requirements() {
    for imp in presets() {
        let eq = imp.equilibrium().expect("equilibrium");
        assert!(eq.residual < 1e-9, "residual {}", eq.residual);
        let e = imp.evaluate(eq.q, [0.0; 2], &SoilInput::flat());
        let p = imp.params();
        // q̈ = M⁻¹Q: scale by M and by the weight's moment.
        let m = imp.mass_matrix(eq.q);
        let force = &m * DMatrix::from_fn(imp.dof(), 1, |i, _| e.qdd[i]);
        assert!(force.abs().max() < 1e-9 * p.m * crate::G * p.l_ab);
        assert_eq!(eq.in_contact, [true, true]);
        assert!(eq.warnings.is_empty());
        let total = eq.roller_load[0] + eq.roller_load[1];
        for load in eq.roller_load {
            assert!(load >= 0.15 * total, "{:?}", eq.roller_load);
        }
        assert!((0.03..=0.08).contains(&eq.working_depth), "depth {}", eq.working_depth);
        for i in 0..2 {
            assert!((e.roller_force[i] - eq.roller_load[i]).abs() < 1e-9 * total);
        }
        let f_max =
            imp.linearize().expect("linear").modes().iter().map(|m| m.natural_frequency).fold(0.0, f64::max);
        assert!(f_max < 40.0, "f_max = {f_max}");
    }
}

/// Parallelogram, no hitch spring or preload, no horizontal forces: the vertical force
/// balance Σ k_i (u_i − dz) + c3 (u_W − dz) = 0 gives the body's rise dz by hand.
#[test]
fn quasi_static_depth_response_by_hand() {
    let mut p = presets::params("row-unit").expect("preset");
    p.k_h = 0.0;
    p.tau_h = 0.0;
    p.p_x = 0.0;
    p.rollers[0].f = 0.0;
    p.rollers[1].f = 0.0;
    let imp = Implement::new(p.clone()).expect("valid");
    let lin = imp.linearize().expect("linear");
    let delays = imp.track_delays(3.0).expect("delays");
    // uniform long wave: the implement follows it, no depth deviation
    assert!(lin.depth_frf_at(1e-6, delays).norm() < 1e-6);
    // front roller's soil alone raised by u: the body rises dz = k_O u / (Σk + c3)
    let kt = lin.roller_stiffness;
    let dz = kt[0] / (kt[0] + kt[1] + p.c3);
    let n = lin.dof;
    let dq = lin.k.clone().lu().solve(&lin.b.columns(0, 1).into_owned()).expect("K regular");
    let rise: f64 = (0..n).map(|i| lin.depth_q[i] * dq[(i, 0)]).sum::<f64>();
    assert!((rise - dz).abs() < 1e-12, "body rise {rise} vs {dz}");
    // a fully nonlinear check of the same sign: raise the front soil 1 mm
    let eq0 = imp.equilibrium().expect("eq");
    let eq1 = imp.equilibrium_on([1e-3, 0.0, 0.0]).expect("eq");
    let dh = eq1.working_depth - eq0.working_depth;
    assert!((dh + dz * 1e-3).abs() < 1e-3 * 1e-3, "nonlinear {dh} vs linear {}", -dz * 1e-3);
}

#[test]
fn equilibrium_is_robust_at_the_kink_and_reports_lift_off() {
    // Rear roller 0.1 m above the soil: it must be reported lifted, not fail.
    let mut p = presets::params("row-unit").expect("preset");
    p.rollers[1].z += 0.1;
    let lifted = Implement::new(p).expect("valid");
    let eq = lifted.equilibrium().expect("eq");
    assert_eq!(eq.in_contact, [true, false]);
    assert_eq!(eq.warnings.len(), 1);
    assert!(eq.residual < 1e-9);
    // a lifted roller contributes nothing to the linear model
    let lin = lifted.linearize().expect("linear");
    assert_eq!((lin.roller_stiffness[1], lin.roller_damping[1]), (0.0, 0.0));
    assert_eq!((lin.b[(0, 1)], lin.bd[(0, 1)]), (0.0, 0.0));
    assert!(lin.roller_stiffness[0] > 0.0 && lin.b[(0, 0)] != 0.0);
    // A pin-hitched body clear of the soil hangs from B: both rollers reported lifted.
    let mut p = presets::params("cultivator").expect("preset");
    p.rollers[0].z += 2.0;
    p.rollers[1].z += 2.0;
    p.w[1] += 2.0;
    let eq = Implement::new(p).expect("valid").equilibrium().expect("hangs");
    assert_eq!(eq.in_contact, [false, false]);
    // two lifted rollers, and the working body (raised with them) out of the soil
    assert_eq!(eq.warnings.len(), 3);
    assert!(eq.warnings[2].contains("out of the soil"), "{:?}", eq.warnings);
    // Parallelogram clear of the soil, no hitch spring: the link would swing down
    // to the vertical, which is no working posture.
    let mut p = presets::params("row-unit").expect("preset");
    p.rollers[0].z += 2.0;
    p.rollers[1].z += 2.0;
    p.w[1] += 2.0;
    p.k_h = 0.0;
    // the working body's soil force is linear in depth (docs/model.md §2.2): switch it off
    p.c3 = 0.0;
    p.p_z = 0.0;
    let err = Implement::new(p).expect("valid").equilibrium().expect_err("none");
    assert!(matches!(err, Error::NoEquilibrium { .. }), "{err}");
}

#[test]
fn nonlinear_contact_exponent_linearises_with_the_tangent_stiffness() {
    let mut p = presets::params("cultivator").expect("preset");
    p.rollers[0].p = 1.5;
    p.rollers[0].k = 2.0e6;
    let imp = Implement::new(p.clone()).expect("valid");
    let lin = imp.linearize().expect("linear");
    let d = lin.equilibrium.penetration[0];
    assert!((lin.roller_stiffness[0] - 1.5 * 2.0e6 * d.sqrt()).abs() < 1e-6 * lin.roller_stiffness[0]);
    assert!(
        (lin.equilibrium.roller_load[0] - 2.0e6 * d.powf(1.5)).abs() < 1e-9 * lin.equilibrium.roller_load[0]
    );
}

#[test]
fn track_offsets_and_delays() {
    let imp = Implement::preset("cultivator").expect("preset");
    let p = imp.params();
    let x = imp.track_offsets();
    let x_b = -p.l_ab * p.phi0.cos();
    assert_eq!(x, [x_b + p.rollers[0].x, x_b + p.rollers[1].x, x_b + p.w[0]]);
    let tau = imp.track_delays(2.0).expect("speed");
    assert_eq!(tau[0], 0.0);
    assert!((tau[1] - (p.rollers[0].x - p.rollers[1].x) / 2.0).abs() < 1e-15);
    assert!(imp.track_delays(0.0).is_err());
}

#[test]
fn variance_is_the_integral_of_the_spectra() {
    // The one quadrature against a plain trapezoid of the spectra over a dense log grid
    // in f (error ~ (Δ ln f)² × curvature, about 1e-7 here).
    use crate::profile::IsoSpectrum;
    let spectrum = IsoSpectrum::new(256e-6, 2.0, (0.05, 10.0)).unwrap();
    for name in super::presets::NAMES {
        let lin = Implement::preset(name).unwrap().linearize().unwrap();
        let speed = 2.5;
        let v = lin.variance(speed, &spectrum, 1e-10).unwrap();
        let n = 200_001;
        let (lo, hi) = (0.05 * speed, 10.0 * speed);
        let f: Vec<f64> = (0..n).map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64)).collect();
        let s = lin.spectra(&f, speed, &spectrum).unwrap();
        let mut total = [0.0; 3];
        for i in 1..n {
            let dl = (f[i] / f[i - 1]).ln();
            for k in 0..3 {
                total[k] += 0.5 * dl * (s[i][k] * f[i] + s[i - 1][k] * f[i - 1]);
            }
        }
        let got = [v.depth, v.roller_force[0], v.roller_force[1]];
        for k in 0..3 {
            assert!((got[k] - total[k]).abs() <= 1e-6 * total[k], "{name} [{k}]: {} vs {}", got[k], total[k]);
        }
        // P(|X| > σ) and P(|X| > 2σ) of a normal variable (tables: 0.3173105078629141,
        // 0.04550026389635842)
        let sigma = v.depth_rms();
        assert!((v.exceedance_probability(sigma).unwrap() - 0.3173105078629141).abs() < 1e-15);
        assert!((v.exceedance_probability(2.0 * sigma).unwrap() - 0.04550026389635842).abs() < 1e-15);
        let p = v.liftoff_probability();
        assert!(p.iter().all(|x| (0.0..0.5).contains(x)));
    }
}

#[test]
fn contact_stiffness_from_force_and_a_stiffened_linear_model() {
    let imp = Implement::preset("cultivator").unwrap();
    let lin = imp.linearize().unwrap();
    // at the static penetration the tangent stiffness is the linear model's own
    for i in 0..2 {
        let k = imp.contact_stiffness_at(i, lin.equilibrium.penetration[i]);
        assert!((k - lin.roller_stiffness[i]).abs() <= 1e-9 * k, "{k} vs {}", lin.roller_stiffness[i]);
    }
    assert_eq!(imp.contact_stiffness_at(0, -0.01), 0.0);
    // unchanged stiffness: the same model; stiffer contact: a faster fastest mode
    assert_eq!(lin.with_contact_stiffness(lin.roller_stiffness), lin);
    let fastest = |l: &LinearModel| l.modes().iter().map(|m| m.natural_frequency).fold(0.0, f64::max);
    let stiff = lin.with_contact_stiffness(lin.roller_stiffness.map(|k| 100.0 * k));
    assert!(fastest(&stiff) > 5.0 * fastest(&lin));
    // the added stiffness is symmetric and positive semi-definite: Δk J Jᵀ
    let dk = &stiff.k - &lin.k;
    assert!((dk[(0, 1)] - dk[(1, 0)]).abs() <= 1e-9 * dk[(0, 0)].abs());
    assert!(
        dk[(0, 0)] >= 0.0
            && dk[(1, 1)] >= 0.0
            && dk[(0, 0)] * dk[(1, 1)] - dk[(0, 1)] * dk[(1, 0)] >= -1e-6 * dk[(0, 0)] * dk[(1, 1)]
    );
}

#[test]
fn pose_follows_the_written_out_kinematics() {
    // docs/model.md §2.1 written out with plain trigonometry, independent of `Frame`
    for imp in presets() {
        let p = imp.params().clone();
        let pin = p.hitch == Hitch::Pin;
        for (q, soil) in [([0.0, 0.0], [0.0; 3]), ([0.04, -0.03], [0.01, -0.02, 0.005])] {
            let pose = imp.pose(q, soil);
            let (alpha, gamma) = (p.phi0 + q[0], if pin { q[1] } else { 0.0 });
            let b = [-p.l_ab * alpha.cos(), p.h_a - p.l_ab * alpha.sin()];
            let at = |o: [f64; 2]| {
                [
                    b[0] + o[0] * gamma.cos() - o[1] * gamma.sin(),
                    b[1] + o[0] * gamma.sin() + o[1] * gamma.cos(),
                ]
            };
            let close = |a: [f64; 2], e: [f64; 2]| (0..2).all(|k| (a[k] - e[k]).abs() <= 1e-14);
            assert_eq!(pose.hitch, [0.0, p.h_a]);
            assert!(close(pose.joint, b));
            assert!(close(pose.centre_of_mass, at(p.e)));
            assert!(close(pose.tip, at(p.w)));
            for (i, roller) in p.rollers.iter().enumerate() {
                let axle = at([roller.x, roller.z]);
                assert!(close(pose.axles[i], axle));
                assert_eq!(pose.radius[i], roller.r);
                let delta = soil[i] - (axle[1] - roller.r);
                assert!((pose.penetration[i] - delta).abs() <= 1e-14);
                assert_eq!(pose.in_contact[i], pose.penetration[i] > 0.0);
                assert_eq!(pose.contact[i], [pose.axles[i][0], soil[i]]);
            }
            assert!((pose.depth - (soil[2] - at(p.w)[1])).abs() <= 1e-14);
            if !pin {
                assert_eq!(pose.q[1], 0.0);
            }
        }
    }
}

#[test]
fn pose_at_equilibrium_sits_the_rollers_on_the_soil_to_their_penetration() {
    // at the static equilibrium a linear contact (p = 1) carries k δ: the rollers'
    // bottoms sit δ = F/k below the surface, and the pose's depth is the equilibrium's
    for imp in presets() {
        let heights = [0.01, -0.004, 0.002];
        let eq = imp.equilibrium_on(heights).expect("equilibrium");
        let pose = imp.pose(eq.q, heights);
        for (i, r) in imp.params().rollers.iter().enumerate() {
            if r.p == 1.0 && eq.roller_load[i] > 0.0 {
                let bottom = pose.axles[i][1] - r.r;
                let expected = heights[i] - eq.roller_load[i] / r.k;
                assert!((bottom - expected).abs() <= 1e-9 * r.r, "{bottom} vs {expected}");
            }
            assert!((pose.penetration[i] - eq.penetration[i]).abs() <= 1e-12);
        }
        assert!((pose.depth - eq.working_depth).abs() <= 1e-12);
    }
}
