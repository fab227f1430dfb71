//! Control variates on a carrier and over varying soil (issue 20, docs/model.md §4.9):
//! a nonlinear run's control statistics are the linear run's bits on the same system,
//! and the exact control expectations agree with long linear campaigns of it.

use super::batch::{Control, Pool, Recording};
use super::run::{Method, Model, Settings, Simulation};
use crate::mechanism::{CarrierParams, Implement};
use crate::profile::{DEFAULT_BAND, Field, IsoClass, SoilVariability};

fn implement(name: &str, on_carrier: bool) -> Implement {
    let imp = Implement::preset(name).unwrap();
    match on_carrier {
        true => imp.with_carrier(CarrierParams::preset("row-crop-tractor").unwrap()).unwrap(),
        false => imp,
    }
}

fn field(class: IsoClass, soil: Option<(f64, bool)>) -> Field {
    let f = Field::iso8608(class, 2.0, DEFAULT_BAND).unwrap();
    f.with_soil(soil.map(|(cv, rollers)| SoilVariability::new(cv, 2.0, rollers).unwrap()))
}

/// Mean and standard error of per-run estimates (runs independent).
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[test]
fn control_statistics_on_a_carrier_and_over_varying_soil_are_the_linear_run_s_bits() {
    // (implement, on a carrier, soil (cv, on the rollers)); class D at 3 m/s with a
    // tight band so that the exceedance counts are exercised
    let cases = [
        ("row-unit", true, None),
        ("cultivator", true, None),
        ("row-unit", false, Some((0.3, false))),
        ("row-unit", false, Some((0.3, true))),
        ("cultivator", false, Some((0.3, true))),
    ];
    let pool = Pool::new(Some(2)).unwrap();
    for (name, on_carrier, soil) in cases {
        let imp = implement(name, on_carrier);
        let field = field(IsoClass::D, soil);
        for method in [Method::Rk4, Method::Dopri5] {
            let mut nonlinear = Settings::new(3.0, 2.5);
            (nonlinear.method, nonlinear.dt, nonlinear.tolerance, nonlinear.rtol) =
                (method, Some(1e-3), 0.004, 1e-6);
            // the carrier's slow modes set a long default warm-up; the bits need only the same one
            nonlinear.warmup = Some(0.5);
            let linear = Settings { model: Model::Linear, ..nonlinear.clone() };
            let nl = Simulation::new(&imp, &field, &nonlinear).unwrap();
            let li = Simulation::new(&imp, &field, &linear).unwrap();
            assert_eq!((nl.steps(), nl.warmup()), (li.steps(), li.warmup()));
            let runs: Vec<u64> = if method == Method::Dopri5 { vec![0, 5] } else { (0..6).collect() };
            let a = nl.run_batch(&pool, 3, &runs, &Recording::default(), &Control::new()).unwrap();
            let b = li.run_batch(&pool, 3, &runs, &Recording::default(), &Control::new()).unwrap();
            let mut exceeded = false;
            for (s, l) in a.stats.iter().zip(&b.stats) {
                let what = format!("{name} carrier {on_carrier} soil {soil:?} {method:?}");
                let c = s.control.unwrap_or_else(|| panic!("{what}: no control"));
                assert_eq!(c.count, l.count);
                assert_eq!(c.mean_square().to_bits(), l.mean_square_depth_deviation().to_bits(), "{what}");
                assert_eq!(c.exceedance_fraction().to_bits(), l.exceedance_fraction().to_bits(), "{what}");
                assert_eq!(c.liftoff_fraction(), l.liftoff_fraction(), "{what}");
                assert_ne!(s.mean_square_depth_deviation(), c.mean_square(), "{what}");
                exceeded |= c.exceedance_fraction() > 0.0;
            }
            assert!(exceeded, "{name} {on_carrier} {soil:?} {method:?}: no exceedance to compare");
        }
    }
}

#[test]
fn control_expectations_agree_with_long_linear_campaigns() {
    // each expectation against the mean of a linear campaign of the same system, within
    // 3 standard errors: on a carrier, over soil varying on the working body and on the
    // rollers too (cv 0.5: the soil's part of Δh's variance is large)
    let cases = [
        ("row-unit", true, None, IsoClass::D, 0.008),
        ("cultivator", true, None, IsoClass::D, 0.006),
        ("row-unit", false, Some((0.5, false)), IsoClass::C, 0.004),
        ("row-unit", false, Some((0.5, true)), IsoClass::D, 0.006),
        ("cultivator", false, Some((0.5, true)), IsoClass::D, 0.004),
        ("row-unit", false, None, IsoClass::D, 0.006),
    ];
    let pool = Pool::new(Some(2)).unwrap();
    let runs: Vec<u64> = (0..600).collect();
    let mut worst: f64 = 0.0;
    for (name, on_carrier, soil, class, tolerance) in cases {
        let imp = implement(name, on_carrier);
        let field = field(class, soil);
        let mut set = Settings::new(3.0, 8.0);
        (set.model, set.tolerance) = (Model::Linear, tolerance);
        let sim = Simulation::new(&imp, &field, &set).unwrap();
        let e = sim.control_expectations().unwrap();
        let b = sim.run_batch(&pool, 17, &runs, &Recording::default(), &Control::new()).unwrap();
        let figures: [(&str, f64, Vec<f64>); 4] = [
            ("mean square", e.mean_square, b.stats.iter().map(|s| s.mean_square_depth_deviation()).collect()),
            ("exceedance", e.exceedance_fraction, b.stats.iter().map(|s| s.exceedance_fraction()).collect()),
            (
                "front lift-off",
                e.liftoff_fraction[0],
                b.stats.iter().map(|s| s.liftoff_fraction()[0]).collect(),
            ),
            (
                "rear lift-off",
                e.liftoff_fraction[1],
                b.stats.iter().map(|s| s.liftoff_fraction()[1]).collect(),
            ),
        ];
        for (what, want, v) in figures {
            let (m, se) = mean_se(&v);
            if se == 0.0 {
                // nothing happened in any run: the expectation must be negligible
                assert!(want < 1e-4, "{name} {on_carrier} {soil:?} {what}: E = {want} but none seen");
                eprintln!("{name} carrier {on_carrier} soil {soil:?} {what}: E = {want:.4e}, none seen");
                continue;
            }
            let z = (m - want) / se;
            eprintln!(
                "{name} carrier {on_carrier} soil {soil:?} {what}: E = {want:.5e}, campaign {m:.5e} ± {se:.2e}, z = {z:+.2}"
            );
            assert!(z.abs() <= 3.0, "{name} {on_carrier} {soil:?} {what}: z = {z}");
            worst = worst.max(z.abs());
        }
        if soil.is_some() {
            // the soil's part is not negligible: without it the mean square is far off
            let uniform = Simulation::new(&imp, &field.clone().with_soil(None), &set).unwrap();
            let surface_only = uniform.control_expectations().unwrap().mean_square;
            assert!(e.mean_square > 1.1 * surface_only, "{} vs {surface_only}", e.mean_square);
        }
    }
    eprintln!("largest |z| {worst:.2}");
}
