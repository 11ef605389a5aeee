//! One `step` of each controller at a typical tracking state (criterion).
use criterion::{Criterion, criterion_group, criterion_main};
use softsmart_control::{AnyController, Controller, ControllerKind, Measurement, RefSample, Settings};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let s = Settings::default();
    for kind in [ControllerKind::Smc, ControllerKind::SmcNdob, ControllerKind::Smart] {
        let mut ctl = AnyController::new(kind, &s).unwrap();
        let mut t = 0.0;
        c.bench_function(&format!("step_{}", kind.name()), |b| {
            b.iter(|| {
                t += 0.01;
                let th = -0.3 + 0.01 * (t * 0.7f64).sin();
                let m = Measurement { t, theta: th, psi: 5.3, pressures: [0.1, 0.006, 0.006] };
                let r = RefSample { theta: -0.3, theta_dot: 0.0, theta_ddot: 0.0 };
                black_box(ctl.step(black_box(&m), black_box(&r)).unwrap())
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
