//! The engine over soil that varies along the row (docs/model.md §3.8): linear
//! campaigns against the analytic σ, the nonlinear engine's response to the factor,
//! the integrators and lanes against each other, and the refusals.

use super::batch::{Control, Pool, Recording};
use super::run::{Keep, Method, Model, Settings, Simulation};
use crate::mechanism::{Implement, VARIANCE_RTOL};
use crate::profile::{DEFAULT_BAND, Field, IsoClass, SoilVariability};

/// A flat measured surface of 600 m: the soil is the only input.
fn flat() -> Field {
    let x: Vec<f64> = (0..=12_000).map(|i| i as f64 * 0.05).collect();
    Field::measured(&x, &vec![0.0; x.len()]).unwrap()
}

/// Mean and standard error of per-run estimates (runs independent).
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[test]
#[allow(clippy::needless_range_loop)]
fn linear_campaigns_agree_with_the_analytic_soil_sigma() {
    // per-run mean squares of Δh and of F_i − F_i* (the linear force's mean is F_i*),
    // averaged over runs, against σ² of LinearModel::soil_variance: within 3 standard
    // errors, both presets, two speeds, the variability on the rollers or not
    let pool = Pool::new(Some(2)).unwrap();
    let cases = [
        ("row-unit", 2.0, true),
        ("row-unit", 3.33, false),
        ("cultivator", 2.0, false),
        ("cultivator", 3.0, true),
    ];
    for (name, speed, rollers) in cases {
        let imp = Implement::preset(name).unwrap();
        let soil = SoilVariability::new(0.3, 2.0, rollers).unwrap();
        let field = flat().with_soil(Some(soil));
        let mut set = Settings::new(speed, 400.0 / speed);
        set.model = Model::Linear;
        let sim = Simulation::new(&imp, &field, &set).unwrap();
        let runs: Vec<u64> = (0..48).collect();
        let batch = sim.run_batch(&pool, 17, &runs, &Recording::default(), &Control::new()).unwrap();
        let lin = imp.linearize().unwrap();
        let gains = imp.soil_gains().unwrap();
        let want = lin.soil_variance(&gains, speed, &soil, VARIANCE_RTOL).unwrap();
        let load = lin.equilibrium.roller_load;
        let depth: Vec<f64> = batch.stats.iter().map(|s| s.mean_square_depth_deviation()).collect();
        let (m, se) = mean_se(&depth);
        assert!(
            (m - want.depth).abs() < 3.0 * se,
            "{name} {speed} depth: {m:e} ± {se:e} vs {:e}",
            want.depth
        );
        for r in 0..2 {
            let f: Vec<f64> =
                batch.stats.iter().map(|s| s.rms_roller_force()[r].powi(2) - load[r].powi(2)).collect();
            let (m, se) = mean_se(&f);
            let w = want.roller_force[r];
            assert!((m - w).abs() < 3.0 * se, "{name} {speed} roller {r}: {m:e} ± {se:e} vs {w:e}");
        }
        eprintln!(
            "{name} {speed} rollers {rollers}: sigma_h {:.3e} m, sigma_F {:?} N",
            want.depth.sqrt(),
            want.roller_force_rms()
        );
    }
}

#[test]
fn the_roller_force_spread_grows_with_the_soil_cv() {
    // nonlinear row unit on class C at 3.33 m/s: the gauge-wheel (front roller) force's
    // coefficient of variation rises with the soil's CV when the variability reaches
    // the rollers; the surface and the seeds are the same in every case
    let imp = Implement::preset("row-unit").unwrap();
    let mut last = 0.0;
    for cv in [0.0, 0.1, 0.2, 0.4] {
        let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
        let field = match cv {
            0.0 => field,
            _ => field.with_soil(Some(SoilVariability::new(cv, 5.0, true).unwrap())),
        };
        let sim = Simulation::new(&imp, &field, &Settings::new(3.33, 20.0)).unwrap();
        let warmup = sim.warmup();
        // the force's own mean and spread over each run's counted samples
        let cvs: Vec<f64> = (0..8)
            .map(|run| {
                let out = sim.run(3, run, Keep { decimate: 1, spectrum: false }).unwrap();
                let tr = out.trace.unwrap();
                let f: Vec<f64> =
                    tr.t.iter()
                        .zip(&tr.roller_force)
                        .filter(|(t, _)| **t >= warmup)
                        .map(|(_, f)| f[0])
                        .collect();
                let (m, _) = mean_se(&f);
                let sd = (f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (f.len() - 1) as f64).sqrt();
                sd / m
            })
            .collect();
        let (m, _) = mean_se(&cvs);
        eprintln!("soil cv {cv}: gauge-wheel force cv {m:.3}");
        assert!(m > last, "cv {cv}: {m} after {last}");
        last = m;
    }
}

#[test]
fn integrators_and_lanes_agree_over_varying_soil() {
    let imp = Implement::preset("row-unit").unwrap();
    let soil = SoilVariability::new(0.3, 1.0, true).unwrap();
    let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap().with_soil(Some(soil));
    let mut set = Settings::new(3.0, 6.0);
    set.dt = Some(5e-4);
    let rk4 = Simulation::new(&imp, &field, &set).unwrap();
    set.method = Method::Dopri5;
    set.rtol = 1e-9;
    let dp = Simulation::new(&imp, &field, &set).unwrap();
    let a = rk4.run(4, 2, Keep::default()).unwrap().stats;
    let b = dp.run(4, 2, Keep::default()).unwrap().stats;
    let rel = (a.rms_depth_deviation() / b.rms_depth_deviation() - 1.0).abs();
    assert!(rel < 1e-5, "RK4 {} vs Dormand–Prince {}", a.rms_depth_deviation(), b.rms_depth_deviation());
    let fr = (a.rms_roller_force()[0] / b.rms_roller_force()[0] - 1.0).abs();
    assert!(fr < 1e-5, "{fr}");
    // the soil changes the run (against the same surface without it)
    let plain = Simulation::new(
        &imp,
        &Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap(),
        &Settings { method: Method::Rk4, ..set.clone() },
    )
    .unwrap();
    assert_ne!(plain.run(4, 2, Keep::default()).unwrap().stats, a);
    // a run alone is bit for bit the same run inside a batch of lanes, on any threads
    for model in [Model::Nonlinear, Model::Linear] {
        let mut s = Settings::new(3.0, 4.0);
        s.model = model;
        let sim = Simulation::new(&imp, &field, &s).unwrap();
        let runs: Vec<u64> = (0..9).collect();
        let one = Pool::new(Some(1)).unwrap();
        let two = Pool::new(Some(2)).unwrap();
        let x = sim.run_batch(&one, 8, &runs, &Recording::default(), &Control::new()).unwrap();
        let y = sim.run_batch(&two, 8, &runs, &Recording::default(), &Control::new()).unwrap();
        assert_eq!(x.stats, y.stats);
        assert_eq!(sim.run(8, 5, Keep::default()).unwrap().stats, x.stats[5], "{model:?}");
    }
}
