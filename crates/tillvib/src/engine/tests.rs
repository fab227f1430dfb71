//! Tests of the engine on the real implement model: determinism over threads and calls,
//! the convergence of RK4 on the implement, RK4 against Dormand–Prince, lift-off.

use super::batch::{Batch, Control, Pool, Recording};
use super::rk4;
use super::run::{Keep, Method, Model, Settings, Simulation};
use crate::Error;
use crate::mechanism::{Implement, SoilInput};
use crate::profile::{DEFAULT_BAND, Field, IsoClass};

fn class(c: IsoClass) -> Field {
    Field::iso8608(c, 2.0, DEFAULT_BAND).unwrap()
}

fn settings(model: Model, dt: f64, duration: f64) -> Settings {
    let mut s = Settings::new(3.0, duration);
    s.model = model;
    s.dt = Some(dt);
    s
}

#[test]
fn statistics_do_not_depend_on_threads_calls_or_lane_partners() {
    let imp = Implement::preset("cultivator").unwrap();
    for model in [Model::Nonlinear, Model::Linear] {
        let sim = Simulation::new(&imp, &class(IsoClass::D), &settings(model, 1e-3, 2.0)).unwrap();
        let one = Pool::new(Some(1)).unwrap();
        let two = Pool::new(Some(2)).unwrap();
        let all: Vec<u64> = (0..11).collect();
        let batch = |pool: &Pool, runs: &[u64]| {
            sim.run_batch(pool, 5, runs, &Recording::default(), &Control::new()).unwrap()
        };
        let a = batch(&one, &all);
        let b = batch(&two, &all);
        // the same runs in two calls, split where a lane group would not be
        let (c1, c2) = (batch(&two, &all[..5]), batch(&two, &all[5..]));
        let c = Batch { stats: [c1.stats, c2.stats].concat(), ..a.clone() };
        assert_eq!(a.stats, b.stats);
        assert_eq!(a.stats, c.stats);
        assert_eq!(a.histogram, b.histogram);
        assert_eq!(a.histogram.counts.iter().sum::<u64>(), 11 * sim.counted_samples() as u64);
        // a run alone (its lanes filled with copies of itself) equals the run in a batch
        let alone = sim.run(5, 7, Keep::default()).unwrap();
        assert_eq!(alone.stats, a.stats[7]);
        assert!(a.stats[7].rms_depth_deviation() > 0.0);
        assert_ne!(a.stats[6], a.stats[7]);
    }
}

#[test]
fn rk4_on_the_implement_converges_at_fourth_order() {
    // free oscillation from a displaced posture over flat soil: a smooth right-hand side
    // as long as both rollers stay in contact (they do for 0.02 rad)
    for name in ["row-unit", "cultivator"] {
        let imp = Implement::preset(name).unwrap();
        let eq = imp.equilibrium().unwrap();
        let soil = SoilInput::<f64>::flat();
        let run = |dt: f64| {
            let mut x = [eq.q[0] + 0.02, eq.q[1] - 0.01, 0.0, 0.0];
            for _ in 0..(0.2 / dt).round() as usize {
                x = rk4::step(&x, dt, |_: rk4::Stage, y: &[f64; 4]| {
                    let ev = imp.evaluate([y[0], y[1]], [y[2], y[3]], &soil);
                    [y[2], y[3], ev.qdd[0], ev.qdd[1]]
                });
            }
            x[0]
        };
        let reference = run(1e-5);
        let errs: Vec<f64> = [8e-4, 4e-4, 2e-4].iter().map(|&dt| (run(dt) - reference).abs()).collect();
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((order - 4.0).abs() < 0.2, "{name}: order {order}, errors {errs:?}");
        }
    }
}

#[test]
fn rk4_agrees_with_dormand_prince_on_a_profile() {
    let imp = Implement::preset("row-unit").unwrap();
    let field = class(IsoClass::C);
    let mut s = settings(Model::Nonlinear, 2.5e-4, 1.5);
    let rk =
        Simulation::new(&imp, &field, &s).unwrap().run(1, 0, Keep { decimate: 1, spectrum: false }).unwrap();
    s.method = Method::Dopri5;
    s.rtol = 1e-10;
    let dp =
        Simulation::new(&imp, &field, &s).unwrap().run(1, 0, Keep { decimate: 1, spectrum: false }).unwrap();
    let (a, b) = (rk.trace.unwrap(), dp.trace.unwrap());
    let scale = b.depth_deviation.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let worst =
        a.depth_deviation.iter().zip(&b.depth_deviation).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    eprintln!("rk4 vs dopri5: worst {worst:e} of {scale:e}");
    assert!(worst < 1e-6 * scale, "worst {worst} of {scale}");
}

#[test]
fn liftoff_is_counted_and_the_force_is_never_negative() {
    // class G at 3 m/s throws the light row unit off the ground (class H presses its
    // rollers into bumps deeper than their radius: outside the model's domain, which
    // `a_run_that_leaves_the_domain_names_the_quantity` checks)
    let imp = Implement::preset("row-unit").unwrap();
    let sim = Simulation::new(&imp, &class(IsoClass::G), &settings(Model::Nonlinear, 5e-4, 3.0)).unwrap();
    let out = sim.run(2, 0, Keep { decimate: 1, spectrum: false }).unwrap();
    let tr = out.trace.unwrap();
    assert!(tr.roller_force.iter().flatten().all(|&f| f >= 0.0));
    let lifted =
        tr.roller_force.iter().skip(sim.steps() + 1 - sim.counted_samples()).filter(|f| f[0] == 0.0).count();
    assert!(lifted > 0, "expected lift-off of the front roller");
    let st = out.stats;
    // the lift-off time locates each lift-off and landing within its step (docs/model.md
    // §4.4): it differs from the sample count by less than a step per event
    let per_sample = lifted as f64 / st.count as f64;
    let events = 2.0 * st.liftoff_count[0] as f64 + 2.0;
    assert!(
        (st.liftoff_fraction()[0] - per_sample).abs() <= events / (st.count - 1) as f64,
        "{} vs {per_sample}",
        st.liftoff_fraction()[0]
    );
    assert!(st.liftoff_fraction()[0] > 0.0);
    assert!(st.liftoff_count[0] >= 1);
    assert_eq!(st.min_roller_force[0], 0.0);
}

#[test]
fn a_run_that_leaves_the_domain_names_the_quantity() {
    // The row unit on class H at 3 m/s meets bumps higher than its rear roller's axle:
    // the run fails, naming the run, the time and the penetration, instead of returning
    // statistics. The linear model has no such domain.
    let imp = Implement::preset("row-unit").unwrap();
    let err = Simulation::new(&imp, &class(IsoClass::H), &settings(Model::Nonlinear, 5e-4, 3.0))
        .unwrap()
        .run(2, 0, Keep::default())
        .unwrap_err();
    match err {
        Error::LeftDomain { run, time, detail } => {
            assert_eq!(run, 0);
            assert!(time > 0.0 && time < 5.0, "{time}");
            assert!(detail.contains("deeper than its radius"), "{detail}");
        }
        other => panic!("{other}"),
    }
    let linear = Simulation::new(&imp, &class(IsoClass::H), &settings(Model::Linear, 5e-4, 3.0)).unwrap();
    assert!(linear.run(2, 0, Keep::default()).is_ok());
}

#[test]
fn a_hardening_contact_that_outgrows_the_step_is_refused_with_a_safe_step() {
    // p = 3 and a huge k: the modes at the equilibrium allow a step the pressed-in
    // contact does not (issue 13's reproduction); a small step passes the same check.
    let mut p = crate::mechanism::presets::params("row-unit").unwrap();
    p.rollers[0].p = 3.0;
    p.rollers[0].k = 1e12;
    let imp = Implement::new(p).unwrap();
    let field = Field::iso8608(IsoClass::E, 2.0, (0.05, 2.0)).unwrap();
    let lambda = imp.linearize().unwrap().modes().iter().map(|m| m.eigenvalue.norm()).fold(0.0, f64::max);
    let coarse = settings(Model::Nonlinear, 1.5 / lambda, 3.0);
    let err = Simulation::new(&imp, &field, &Settings { duration: 10.0, ..coarse }).unwrap().run(
        0,
        0,
        Keep::default(),
    );
    match err {
        Err(Error::StepOutgrown { dt, safe_dt, .. }) => assert!(safe_dt < dt, "{safe_dt} {dt}"),
        other => panic!("expected StepOutgrown, got {other:?}"),
    }
    let fine = settings(Model::Nonlinear, 0.1 / lambda, 3.0);
    assert!(
        Simulation::new(&imp, &field, &Settings { duration: 10.0, ..fine })
            .unwrap()
            .run(0, 0, Keep::default())
            .is_ok()
    );
}

#[test]
fn a_trace_records_the_soil_its_run_read_and_the_pose_agrees_with_its_forces() {
    // the row unit lifts off on class G: over every decimated sample of RK4 and
    // Dormand–Prince runs (with and without the rollers' envelopes) the soil recorded is
    // the run's profile under each point, a loaded roller is pressed into it, and the
    // working depth of the pose is the recorded depth deviation from h_W*
    let imp = Implement::preset("row-unit").unwrap();
    let depth_star = imp.equilibrium().unwrap().working_depth;
    let x_ref = imp.track_offsets();
    for (method, envelope) in [(Method::Rk4, false), (Method::Rk4, true), (Method::Dopri5, false)] {
        let mut s = settings(Model::Nonlinear, 5e-4, 2.0);
        s.method = method;
        s.roller_envelope = envelope;
        let sim = Simulation::new(&imp, &class(IsoClass::G), &s).unwrap();
        let tr = sim.run(2, 0, Keep { decimate: 7, spectrum: false }).unwrap().trace.unwrap();
        assert_eq!(tr.soil.len(), tr.t.len());
        assert_eq!(tr.surface_dx, 3.0 * 5e-4);
        let scale = tr.surface.iter().fold(0.0_f64, |m, z| m.max(z.abs()));
        // what the rollers read: the profile, or its envelope for each roller's radius
        let rollers: Vec<Vec<f64>> = (0..2)
            .map(|i| {
                let mut env = tr.surface.clone();
                if envelope {
                    let radius = imp.params().rollers[i].r;
                    crate::profile::envelope(&tr.surface, tr.surface_dx, radius, &mut env).unwrap();
                }
                env
            })
            .collect();
        let mut lifted = 0;
        for (n, &t) in tr.t.iter().enumerate() {
            // the track `h` under reference X `x` at time t: the nonlinear runs read the
            // cubic through the four samples around it (docs/model.md §4.2)
            let under = |h: &[f64], x: f64| {
                let pos = (x - tr.surface_origin + 3.0 * t) / tr.surface_dx;
                let i = pos.floor() as usize;
                let w = crate::engine::track::offset_weights(pos - i as f64);
                // before the first sample, the quadratic through the next three
                // extrapolated one sample back
                let before = if i == 0 { 3.0 * (h[0] - h[1]) + h[2] } else { h[i - 1] };
                (w[0] * before + w[1] * h[i]) + (w[2] * h[i + 1] + w[3] * h[i + 2])
            };
            let soil = tr.soil[n];
            assert!((soil[2] - under(&tr.surface, x_ref[2])).abs() <= 1e-12 * scale, "{method:?} n = {n}");
            for i in 0..2 {
                let want = under(&rollers[i], x_ref[i]);
                assert!((soil[i] - want).abs() <= 1e-12 * scale, "{method:?} n = {n} roller {i}");
            }
            let pose = imp.pose(tr.q[n], soil);
            for i in 0..2 {
                if tr.roller_force[n][i] > 0.0 {
                    assert!(pose.in_contact[i], "{method:?} n = {n} roller {i}");
                } else {
                    lifted += 1;
                }
            }
            assert!((pose.depth - depth_star - tr.depth_deviation[n]).abs() <= 1e-12);
        }
        assert!(lifted > 0, "{method:?}: the run was meant to lift a roller");
    }
}

#[test]
fn control_statistics_are_the_linear_run_s_statistics_bit_for_bit() {
    // class E at 3 m/s: the linear model exceeds the band and its forces go negative,
    // so every count is exercised; Dormand–Prince too (the control reads the same
    // heights at the step times)
    for name in ["row-unit", "cultivator"] {
        let imp = Implement::preset(name).unwrap();
        for (method, envelope) in [(Method::Rk4, false), (Method::Rk4, true), (Method::Dopri5, false)] {
            let mut nonlinear = settings(Model::Nonlinear, 1e-3, 2.5);
            nonlinear.method = method;
            nonlinear.roller_envelope = envelope;
            nonlinear.tolerance = 0.005;
            nonlinear.rtol = 1e-6;
            let linear = Settings { model: Model::Linear, ..nonlinear.clone() };
            let field = class(IsoClass::E);
            let nl = Simulation::new(&imp, &field, &nonlinear).unwrap();
            let li = Simulation::new(&imp, &field, &linear).unwrap();
            assert_eq!((nl.steps(), nl.warmup()), (li.steps(), li.warmup()));
            let runs: Vec<u64> = if method == Method::Dopri5 { vec![0, 5] } else { (0..6).collect() };
            let pool = Pool::new(Some(2)).unwrap();
            let a = nl.run_batch(&pool, 3, &runs, &Recording::default(), &Control::new()).unwrap();
            let b = li.run_batch(&pool, 3, &runs, &Recording::default(), &Control::new()).unwrap();
            let mut seen = [false; 2];
            for (s, l) in a.stats.iter().zip(&b.stats) {
                let c = s.control.unwrap_or_else(|| panic!("{name} {method:?}: no control"));
                assert!(l.control.is_none(), "a linear run has no control statistics");
                assert_eq!(c.count, l.count);
                assert_eq!(c.mean_square().to_bits(), l.mean_square_depth_deviation().to_bits());
                assert_eq!(c.mean_square().sqrt().to_bits(), l.rms_depth_deviation().to_bits());
                assert_eq!(c.exceedance_fraction().to_bits(), l.exceedance_fraction().to_bits());
                assert_eq!(c.liftoff_fraction(), l.liftoff_fraction(), "{name} {method:?}");
                // the nonlinear figures are not the linear ones: the control is a control
                assert_ne!(s.mean_square_depth_deviation(), c.mean_square());
                seen[0] |= c.exceedance_fraction() > 0.0;
                seen[1] |= c.liftoff_fraction().iter().any(|&f| f > 0.0);
            }
            assert!(seen[0] && seen[1], "{name} {method:?} {envelope}: exceed/lift-off {seen:?}");
        }
    }
}

#[test]
fn control_off_leaves_the_nonlinear_statistics_as_they_were() {
    let imp = Implement::preset("cultivator").unwrap();
    let on = settings(Model::Nonlinear, 1e-3, 2.0);
    let off = Settings { control: false, ..on.clone() };
    let field = class(IsoClass::D);
    let pool = Pool::new(Some(2)).unwrap();
    let runs: Vec<u64> = (0..5).collect();
    let batch = |s: &Settings| {
        Simulation::new(&imp, &field, s)
            .unwrap()
            .run_batch(&pool, 1, &runs, &Recording::default(), &Control::new())
            .unwrap()
    };
    let (a, b) = (batch(&on), batch(&off));
    for (x, y) in a.stats.iter().zip(&b.stats) {
        assert!(x.control.is_some() && y.control.is_none());
        assert_eq!(&x.with_control(None), y);
    }
    assert_eq!(a.histogram, b.histogram);
}
