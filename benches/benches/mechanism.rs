//! Criterion benchmarks of `tillvib::mechanism`: one nonlinear evaluation per hitch
//! kind, in f64 and in four `Pack<4>` lanes (baseline instruction set), and one exact linearisation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tillvib::lanes::Pack;
use tillvib::mechanism::{Implement, SoilInput};

fn evaluate(c: &mut Criterion) {
    for name in ["row-unit", "cultivator"] {
        let imp = Implement::preset(name).expect("preset is valid");
        let q = imp.equilibrium().expect("equilibrium").q;
        let soil = SoilInput { height: [0.004, -0.002, 0.001], rate: [0.05, -0.03, 0.01] };
        let qd = [0.1, -0.05];
        c.bench_function(&format!("evaluate/{name}/f64"), |b| {
            b.iter(|| imp.evaluate(black_box([q[0] + 0.001, q[1]]), black_box(qd), black_box(&soil)))
        });
        let lanes = |v: f64| Pack([v, v + 1e-3, v - 1e-3, v + 2e-3]);
        let wq = [lanes(q[0]), lanes(q[1])];
        let wqd = [lanes(qd[0]), lanes(qd[1])];
        let wsoil = SoilInput {
            height: [lanes(0.004), lanes(-0.002), lanes(0.001)],
            rate: [lanes(0.05), lanes(-0.03), lanes(0.01)],
        };
        c.bench_function(&format!("evaluate/{name}/Pack<4> (4 runs)"), |b| {
            b.iter(|| imp.evaluate(black_box(wq), black_box(wqd), black_box(&wsoil)))
        });
        let mut p = imp.params().clone();
        p.rollers[0].p = 1.5;
        p.rollers[1].p = 1.5;
        let nonlinear = Implement::new(p).expect("valid");
        c.bench_function(&format!("evaluate/{name}/f64 p=1.5"), |b| {
            b.iter(|| nonlinear.evaluate(black_box(q), black_box(qd), black_box(&soil)))
        });
        c.bench_function(&format!("linearize/{name}"), |b| b.iter(|| black_box(&imp).linearize()));
    }
}

criterion_group!(benches, evaluate);
criterion_main!(benches);
