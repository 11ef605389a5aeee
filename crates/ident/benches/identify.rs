//! Identifying the nine shared trials with the default class (the protocol without `--leave-one-out`: pooled
//! under both offset signs, then per trial), on all cores. Needs the authors' logs (`SOFTSMART_DATA`); without
//! them it says so and measures nothing.
use criterion::{Criterion, criterion_group, criterion_main};
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::{ProtocolOptions, Trial, identify};

fn bench(c: &mut Criterion) {
    let Some(data) = softsmart_data::shared::authors_data_or_skip("bench identify") else { return };
    let trials: Vec<Trial> = (1..=9)
        .map(|n| {
            let log = read_authors_log(&data.join(format!("sysid/trial_{n}.txt")), &ReadOptions::default()).unwrap();
            Trial::from_log(&log).unwrap()
        })
        .collect();
    let mut g = c.benchmark_group("identify");
    g.sample_size(10);
    g.bench_function("nine_trials_default_class", |b| b.iter(|| identify(&trials, &ProtocolOptions::default())));
    g.bench_function("nine_trials_constant_class", |b| {
        let o = ProtocolOptions { class: softsmart_ident::ModelClass::Constant, ..ProtocolOptions::default() };
        b.iter(|| identify(&trials, &o))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
