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

/// The row unit or the cultivator on the preset tractor (docs/model.md §2.11).
fn carried(name: &str) -> Implement {
    let tractor = crate::mechanism::CarrierParams::preset("row-crop-tractor").unwrap();
    Implement::preset(name).unwrap().with_carrier(tractor).unwrap()
}

#[test]
#[allow(clippy::needless_range_loop)]
fn linear_campaigns_on_a_carrier_agree_with_the_analytic_sigma_over_varying_soil() {
    // the exact linear stepping of implement and vehicle together with the soil's g
    // through the combined system, against the analytic σ² of the linear model on its
    // carrier (the surface's, through the vehicle, plus the soil's, which the vehicle
    // does not feel): per-run mean squares of Δh and of F_i − F_i*, within 3 standard
    // errors of their mean over the runs. On a flat surface the soil is the only input;
    // on class C all three parts are there.
    let pool = Pool::new(Some(2)).unwrap();
    let class_c = || Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap();
    let cases = [
        ("row-unit", 2.0, true, false),
        ("row-unit", 3.33, false, true),
        ("row-unit", 3.33, true, true),
        ("cultivator", 2.0, true, true),
    ];
    for (name, speed, rollers, surface) in cases {
        let imp = carried(name);
        let soil = SoilVariability::new(0.3, 2.0, rollers).unwrap();
        let field = if surface { class_c() } else { flat() }.with_soil(Some(soil));
        let mut set = Settings::new(speed, 40.0);
        set.model = Model::Linear;
        let sim = Simulation::new(&imp, &field, &set).unwrap();
        let runs: Vec<u64> = (0..48).collect();
        let batch = sim.run_batch(&pool, 23, &runs, &Recording::default(), &Control::new()).unwrap();
        let lin = imp.linearize().unwrap();
        let gains = imp.soil_gains().unwrap();
        let mut want = lin.soil_variance(&gains, speed, &soil, VARIANCE_RTOL).unwrap();
        if surface {
            let on_surface = lin.variance(speed, class_c().spectrum().unwrap(), VARIANCE_RTOL).unwrap();
            want.depth += on_surface.depth;
            for r in 0..2 {
                want.roller_force[r] += on_surface.roller_force[r];
            }
        }
        let load = lin.equilibrium.roller_load;
        let depth: Vec<f64> = batch.stats.iter().map(|s| s.mean_square_depth_deviation()).collect();
        let (m, se) = mean_se(&depth);
        eprintln!(
            "{name} {speed} rollers {rollers} surface {surface}: {m:.4e} ± {se:.1e} vs {:.4e} m²",
            want.depth
        );
        assert!(
            (m - want.depth).abs() < 3.0 * se,
            "{name} {speed} depth: {m:e} ± {se:e} vs {:e}",
            want.depth
        );
        // meaningful: the standard error resolves a tenth of σ², and of the soil's part
        assert!(se < 0.1 * want.depth, "{se:e} vs {:e}", want.depth);
        for r in 0..2 {
            let f: Vec<f64> =
                batch.stats.iter().map(|s| s.rms_roller_force()[r].powi(2) - load[r].powi(2)).collect();
            let (m, se) = mean_se(&f);
            let w = want.roller_force[r];
            assert!((m - w).abs() < 3.0 * se, "{name} {speed} roller {r}: {m:e} ± {se:e} vs {w:e}");
        }
    }
}

/// Max |a − b| over the counted samples of two traces, and max |b| there.
fn trace_gap(a: &super::Trace, b: &super::Trace, warmup: f64) -> (f64, f64) {
    assert_eq!(a.t, b.t);
    let mut gap = 0.0f64;
    let mut scale = 0.0f64;
    for ((t, x), y) in a.t.iter().zip(&a.depth_deviation).zip(&b.depth_deviation) {
        if *t >= warmup {
            gap = gap.max((x - y).abs());
            scale = scale.max(y.abs());
        }
    }
    (gap, scale)
}

#[test]
fn rk4_converges_to_dormand_prince_on_a_carrier_over_varying_soil() {
    // the moving-hitch equations with the soil factor on the working body (and on the
    // row unit's rollers), class A (the rollers stay in contact: the right-hand side is smooth
    // within each step, so RK4's global error is O(dt⁴)): RK4 at 0.5 and 0.25 ms
    // against Dormand–Prince at rtol 1e-10, trace-wise. The finer step is within 1e-8
    // of the amplitude (the bound the uniform-soil carrier test holds), and halving
    // the step shrinks the gap by more than 8 (order 4 gives 16; the reference's own
    // error, ~1e-10 of the amplitude, is far below both gaps)
    // (the cultivator's rear roller lifts off on class A over this soil, with the factor
    // on its rollers or not, which breaks the order: the row unit only)
    for (name, rollers) in [("row-unit", true), ("row-unit", false)] {
        let soil = SoilVariability::new(0.3, 1.0, rollers).unwrap();
        let field = Field::iso8608(IsoClass::A, 2.0, DEFAULT_BAND).unwrap().with_soil(Some(soil));
        let imp = carried(name);
        let keep = Keep { decimate: 1, spectrum: false };
        let run_at = |dt: f64, method: Method| {
            let mut set = Settings::new(3.0, 1.5);
            (set.dt, set.warmup, set.method, set.rtol) = (Some(dt), Some(0.5), method, 1e-10);
            let sim = Simulation::new(&imp, &field, &set).unwrap();
            let out = sim.run(3, 1, keep).unwrap();
            (out.trace.unwrap(), out.stats)
        };
        let (fine, fine_stats) = run_at(2.5e-4, Method::Rk4);
        let (reference, _) = run_at(2.5e-4, Method::Dopri5);
        assert_eq!(fine_stats.liftoff_fraction(), [0.0; 2], "{name}: the rollers lifted off");
        let (gap_fine, scale) = trace_gap(&fine, &reference, 0.5);
        let (coarse, _) = run_at(5e-4, Method::Rk4);
        let (coarse_ref, _) = run_at(5e-4, Method::Dopri5);
        let (gap_coarse, _) = trace_gap(&coarse, &coarse_ref, 0.5);
        eprintln!(
            "{name} rollers {rollers}: gap {gap_coarse:.3e} at 0.5 ms, {gap_fine:.3e} at 0.25 ms, \
             amplitude {scale:.3e}"
        );
        assert!(gap_fine < 1e-8 * scale, "{name}: {gap_fine:e} vs {scale:e}");
        assert!(gap_coarse > 8.0 * gap_fine, "{name}: {gap_coarse:e} then {gap_fine:e}");
        // and the soil changes the run (against the same surface without it)
        let mut set = Settings::new(3.0, 1.5);
        (set.dt, set.warmup) = (Some(2.5e-4), Some(0.5));
        let uniform = Field::iso8608(IsoClass::A, 2.0, DEFAULT_BAND).unwrap();
        let plain = Simulation::new(&imp, &uniform, &set).unwrap().run(3, 1, keep).unwrap();
        let (gap, _) = trace_gap(&plain.trace.unwrap(), &reference, 0.5);
        assert!(gap > 1e3 * gap_fine, "{name}: the soil factor changed the run by only {gap:e}");
    }
}

#[test]
fn a_carrier_over_varying_soil_keeps_its_bits_in_any_grouping() {
    // a run alone is bit for bit the same run inside a batch of lanes, on any threads,
    // in the linear and the nonlinear (RK4) model on the carrier
    let soil = SoilVariability::new(0.3, 2.0, true).unwrap();
    let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).unwrap().with_soil(Some(soil));
    let imp = carried("cultivator");
    for model in [Model::Nonlinear, Model::Linear] {
        let mut s = Settings::new(3.0, 8.0);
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

#[test]
fn on_a_flat_surface_the_carrier_adds_nothing_to_the_soil_response() {
    // with the surface flat the vehicle stays at rest (one-way coupling: it does not
    // feel the soil factor), so a linear run on the carrier over varying soil is the
    // run with A fixed, through another (larger) exact discretisation: the same traces
    // to round-off (measured: ≤ 1e-13 of the amplitude of Δh, ≤ 2.5e-13 of the roller
    // forces' spread; 1e-9 bounds them, while any error in the soil's path through the
    // combined system, its start or its roller-force term, would show at order one)
    let soil = SoilVariability::new(0.3, 2.0, true).unwrap();
    let field = flat().with_soil(Some(soil));
    for name in ["row-unit", "cultivator"] {
        let mut set = Settings::new(2.0, 10.0);
        (set.model, set.dt, set.warmup) = (Model::Linear, Some(1e-3), Some(1.0));
        let keep = Keep { decimate: 1, spectrum: false };
        let trace = |imp: &Implement| {
            Simulation::new(imp, &field, &set).unwrap().run(5, 2, keep).unwrap().trace.unwrap()
        };
        let (on, off) = (trace(&carried(name)), trace(&Implement::preset(name).unwrap()));
        let (gap, scale) = trace_gap(&on, &off, 0.0);
        eprintln!("{name}: depth gap {gap:.3e} of amplitude {scale:.3e}");
        assert!(scale > 0.0 && gap < 1e-9 * scale, "{name} depth: {gap:e} vs {scale:e}");
        for r in 0..2 {
            let mean = off.roller_force.iter().map(|f| f[r]).sum::<f64>() / off.roller_force.len() as f64;
            let (gap, spread) =
                on.roller_force.iter().zip(&off.roller_force).fold((0.0f64, 0.0f64), |(g, s), (a, b)| {
                    (g.max((a[r] - b[r]).abs()), s.max((b[r] - mean).abs()))
                });
            eprintln!("{name} roller {r}: force gap {gap:.3e} of spread {spread:.3e}");
            assert!(spread > 0.0 && gap < 1e-9 * spread, "{name} roller {r}: {gap:e} vs {spread:e}");
        }
    }
}
