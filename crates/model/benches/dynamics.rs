//! One full dynamics evaluation (M, M′, C·θ̇, G, f, b) at a typical state.
use criterion::{Criterion, criterion_group, criterion_main};
use softsmart_model::Model;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let m = Model::default();
    let r_s = m.signed_offset(5.3, -0.4);
    c.bench_function("dynamics_full_evaluation", |b| {
        b.iter(|| m.dynamics(black_box(-0.4), black_box(0.3), black_box(r_s)))
    });
    c.bench_function("dynamics_near_zero_series", |b| {
        b.iter(|| m.dynamics(black_box(-1e-7), black_box(0.3), black_box(r_s)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
