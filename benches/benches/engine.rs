//! Criterion benchmarks of `tillvib::engine`, end to end (profile synthesis +
//! integration + statistics) for the targets: presets `row-unit` and
//! `cultivator`, ISO class C, 3 m/s, dt = 1 ms, on a 2-thread pool. Throughput is in
//! run-steps (one run advanced by one step); `synthesis` isolates the profile cost.
//!
//! `cargo bench -p tillvib-benches --bench engine`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tillvib::engine::batch::{Control, Pool, Recording};
use tillvib::engine::run::{Model, Settings, Simulation};
use tillvib::mechanism::Implement;
use tillvib::profile::{DEFAULT_BAND, Field, IsoClass};

const DURATION: f64 = 30.0;
const RUNS: u64 = 16;

fn simulation(preset: &str, model: Model, control: bool) -> Simulation {
    let imp = Implement::preset(preset).expect("preset");
    let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).expect("field");
    let mut s = Settings::new(3.0, DURATION);
    s.dt = Some(1e-3);
    s.model = model;
    s.control = control;
    Simulation::new(&imp, &field, &s).expect("simulation")
}

/// Names the instruction set the figures are for (`TILLVIB_SIMD` caps it; run
/// `benches/per-isa` for every level the CPU has).
fn announce_isa() {
    let isa = tillvib::dispatch::Isa::current();
    eprintln!("tillvib engine benchmarks on {} ({} lanes)", isa.name(), isa.lanes());
}

/// Runs 0..RUNS of campaign 1, statistics only.
fn batch(sim: &Simulation, pool: &Pool) -> tillvib::engine::batch::Batch {
    let runs: Vec<u64> = (0..RUNS).collect();
    sim.run_batch(pool, 1, &runs, &Recording::default(), &Control::new()).expect("batch")
}

fn campaign(c: &mut Criterion) {
    let pool = Pool::new(Some(2)).expect("pool");
    announce_isa();
    let mut g = c.benchmark_group("engine/campaign");
    g.sample_size(10);
    for preset in ["row-unit", "cultivator"] {
        // raw nonlinear throughput (control off, as before the control variates), with
        // the linear control in the same lanes (the campaigns' default), and linear
        for (label, model, control) in [
            ("rk4", Model::Nonlinear, false),
            ("rk4+control", Model::Nonlinear, true),
            ("linear", Model::Linear, false),
        ] {
            let sim = simulation(preset, model, control);
            g.throughput(Throughput::Elements(RUNS * sim.steps() as u64));
            g.bench_function(BenchmarkId::new(label, preset), |b| b.iter(|| black_box(batch(&sim, &pool))));
        }
    }
    g.finish();
}

fn synthesis(c: &mut Criterion) {
    let sim = simulation("row-unit", Model::Linear, false);
    let (n, dx) = sim.profile_sampling();
    let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).expect("field");
    let mut synth = field.synthesizer(n, dx).expect("synthesizer");
    let mut out = vec![0.0; n];
    let mut g = c.benchmark_group("engine/synthesis");
    g.throughput(Throughput::Elements(sim.steps() as u64));
    g.bench_function("one run's profile", |b| {
        let mut run = 0;
        b.iter(|| {
            run += 1;
            synth.generate(1, run, &mut out);
            black_box(out[n / 2])
        })
    });
    g.finish();
}

/// The same runs over a measured profile (resampled, not synthesised): the cost of
/// integration and statistics alone.
fn integration(c: &mut Criterion) {
    let pool = Pool::new(Some(2)).expect("pool");
    let field = Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).expect("field");
    let heights = field.sample(3.0 * DURATION + 5.0, 0.003, 1, 0).expect("sample");
    let x: Vec<f64> = (0..heights.len()).map(|i| i as f64 * 0.003).collect();
    let survey = Field::measured(&x, &heights).expect("survey");
    let mut g = c.benchmark_group("engine/integration");
    g.sample_size(10);
    for preset in ["row-unit", "cultivator"] {
        for (label, model) in [("rk4", Model::Nonlinear), ("linear", Model::Linear)] {
            let imp = Implement::preset(preset).expect("preset");
            let mut s = Settings::new(3.0, DURATION);
            s.dt = Some(1e-3);
            s.model = model;
            // raw integration: the control variates' linear model is off here
            s.control = false;
            let sim = Simulation::new(&imp, &survey, &s).expect("simulation");
            g.throughput(Throughput::Elements(RUNS * sim.steps() as u64));
            g.bench_function(BenchmarkId::new(label, preset), |b| b.iter(|| black_box(batch(&sim, &pool))));
        }
    }
    g.finish();
}

criterion_group!(benches, campaign, integration, synthesis);
criterion_main!(benches);
