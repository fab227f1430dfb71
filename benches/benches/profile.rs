//! Criterion benchmarks of `tillvib::profile` (docs/model.md §3): profile samples per second.
//!
//! - `one_thread/*`: one reused `Synthesizer`, one run at a time (allocation-free path).
//! - `lanes/*`: one reused `Synthesizer`, a lane group of eight runs at a time
//!   (`generate_lanes`: the engine's and `Field::sample_runs`' path, the same bits).
//! - `all_threads/*`: a batch of runs spread over rayon's global pool, one synthesizer
//!   per worker, as a Monte-Carlo campaign does.
//! - `normals`: the white noise alone (xoshiro256++ + ziggurat), the floor of the cost.
//! - `sample_alloc`: `Field::sample` (kernel design + buffers + output per call).
//! - `envelope`: the rigid-roller envelope of a 2^16-sample profile.
//!
//! The machine is shared, so wall-clock throughput understates what the code does.
//! Every case is therefore also timed in process CPU time (the sum over all threads of
//! `/proc/self/task/*/schedstat`, Linux): the `cpu/*` groups report samples per
//! CPU-second; a run-parallel campaign on c free cores reaches about c times that.
//!
//! Cases: class C over the default band (0.05–10 cycles/m) at dx = 0.05 m (the
//! coarsest spacing that resolves 10 cycles/m) and at dx = 2.5 mm (an engine step of
//! 1 ms at 2.5 m/s); every case reads the surface synthesised at d_c = 25 mm with an
//! 8192-tap kernel and interpolated to dx. `2^15_dx0.003` is the batch engine's
//! profile: dx = V0·dt at 3 m/s and dt = 1 ms, 2^15 samples (98 m), and 30 000 (a 30 s
//! run). `streamed` generates 2^22 samples per run at dx = 0.05 m (overlap-save blocks
//! of 3·8192 coarse samples).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use tillvib::profile::{DEFAULT_BAND, Field, IsoClass, envelope};

fn class_c() -> Field {
    Field::iso8608(IsoClass::C, 2.0, DEFAULT_BAND).expect("valid field")
}

/// CPU time used so far by all threads of this process, or None off Linux.
fn process_cpu() -> Option<Duration> {
    let mut total = 0u64;
    for entry in std::fs::read_dir("/proc/self/task").ok()? {
        let path = entry.ok()?.path().join("schedstat");
        let text = std::fs::read_to_string(path).ok()?;
        total += text.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(Duration::from_nanos(total))
}

/// Times `iters` calls of `f` in process CPU time (wall time if unavailable).
fn cpu_timed(iters: u64, mut f: impl FnMut()) -> Duration {
    let (cpu0, wall0) = (process_cpu(), Instant::now());
    for _ in 0..iters {
        f();
    }
    match (cpu0, process_cpu()) {
        (Some(a), Some(b)) => b.saturating_sub(a),
        _ => wall0.elapsed(),
    }
}

fn one_thread(c: &mut Criterion) {
    let field = class_c();
    let mut group = c.benchmark_group("profile/one_thread");
    // the same number of runs in every sample: schedstat advances at scheduler ticks,
    // so a sample of a few sub-millisecond runs (criterion's linear mode) can read zero
    group.sampling_mode(SamplingMode::Flat);
    for (name, n, dx) in [
        ("2^16_dx0.05", 1usize << 16, 0.05),
        ("2^16_dx0.0025", 1 << 16, 0.0025),
        // a short engine run: 40 m at 2.5 mm, shorter than the 65536-tap kernel
        ("16000_dx0.0025", 16_000, 0.0025),
        // the batch engine's case: dx = V0·dt = 3 m/s × 1 ms, a 30 s run (~98 m)
        ("2^15_dx0.003", 1 << 15, 0.003),
        ("30000_dx0.003", 30_000, 0.003),
    ] {
        let mut synth = field.synthesizer(n, dx).expect("valid sampling");
        let mut out = vec![0.0; n];
        let mut run = 0u64;
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(name, |b| {
            b.iter(|| {
                run += 1;
                synth.generate(black_box(1), run, &mut out);
                black_box(out[n - 1])
            })
        });
        group.bench_function(format!("cpu/{name}"), |b| {
            b.iter_custom(|iters| {
                cpu_timed(iters, || {
                    run += 1;
                    synth.generate(black_box(1), run, &mut out);
                    black_box(out[n - 1]);
                })
            })
        });
    }
    group.finish();
}

fn lanes(c: &mut Criterion) {
    let field = class_c();
    let mut group = c.benchmark_group("profile/lanes");
    group.sampling_mode(SamplingMode::Flat);
    for (name, n, dx) in [("2^16_dx0.0025", 1usize << 16, 0.0025), ("30000_dx0.003", 30_000, 0.003)] {
        let mut synth = field.synthesizer(n, dx).expect("valid sampling");
        let mut outs = vec![vec![0.0; n]; 8];
        let mut first = 0u64;
        group.throughput(Throughput::Elements(8 * n as u64));
        group.bench_function(format!("cpu/{name}"), |b| {
            b.iter_custom(|iters| {
                cpu_timed(iters, || {
                    first += 8;
                    let runs: [u64; 8] = std::array::from_fn(|l| first + l as u64);
                    synth.generate_lanes(black_box(1), &runs, &mut outs);
                    black_box(outs[7][n - 1]);
                })
            })
        });
    }
    group.finish();
}

fn all_threads(c: &mut Criterion) {
    let field = class_c();
    let mut group = c.benchmark_group("profile/all_threads");
    group.sample_size(20);
    for (name, n, runs, dx) in [
        ("2^16_dx0.05", 1usize << 16, 64u64, 0.05),
        ("2^16_dx0.0025", 1 << 16, 32, 0.0025),
        ("streamed_2^22_dx0.05", 1 << 22, 4, 0.05),
    ] {
        let proto = field.synthesizer(n, dx).expect("valid sampling");
        let mut data = vec![0.0; n * runs as usize];
        group.throughput(Throughput::Elements(n as u64 * runs));
        let min_len = (runs as usize).div_ceil(4 * rayon::current_num_threads()).max(1);
        let mut batch = || {
            data.par_chunks_mut(n).enumerate().with_min_len(min_len).for_each_init(
                || proto.clone(),
                |synth, (run, row)| synth.generate(black_box(7), run as u64, row),
            );
            black_box(data[0]);
        };
        group.bench_with_input(BenchmarkId::from_parameter(name), &n, |b, _| b.iter(&mut batch));
        group.bench_with_input(BenchmarkId::new("cpu", name), &n, |b, _| {
            b.iter_custom(|iters| cpu_timed(iters, &mut batch))
        });
    }
    group.finish();
}

fn normals(c: &mut Criterion) {
    let mut group = c.benchmark_group("profile/normals");
    let mut out = vec![0.0; 4096];
    let mut block = 0u64;
    group.throughput(Throughput::Elements(out.len() as u64));
    group.bench_function("cpu/xoshiro_ziggurat_4096", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                block += 1;
                tillvib::profile::rng::fill_standard_normal(black_box(1), 2, block, &mut out);
                black_box(out[0]);
            })
        })
    });
    group.finish();
}

fn sample_alloc(c: &mut Criterion) {
    let field = class_c();
    let mut group = c.benchmark_group("profile/sample_alloc");
    let n = 1usize << 16;
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("cpu/2^16_dx0.05", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || {
                black_box(field.sample(black_box((n - 1) as f64 * 0.05), 0.05, 3, 0).expect("valid"));
            })
        })
    });
    group.finish();
}

fn roller_envelope(c: &mut Criterion) {
    let field = class_c();
    let dx = 0.0025;
    let heights = field.sample(((1 << 16) - 1) as f64 * dx, dx, 1, 0).expect("valid");
    let mut out = vec![0.0; heights.len()];
    let mut group = c.benchmark_group("profile/envelope");
    group.throughput(Throughput::Elements(heights.len() as u64));
    // r = 0.2 m at 2.5 mm: 161 footprint samples per output
    group.bench_function("cpu/2^16_r0.2_dx0.0025", |b| {
        b.iter_custom(|iters| {
            cpu_timed(iters, || envelope(black_box(&heights), dx, 0.2, &mut out).expect("valid"))
        })
    });
    group.finish();
}

criterion_group!(benches, one_thread, lanes, all_threads, normals, sample_alloc, roller_envelope);
criterion_main!(benches);
