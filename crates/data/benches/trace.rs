//! Formatting a 70-s trace (7001 rows at 100 Hz) as our CSV: `format_trace_rows` (ryu directly) against the csv
//! writer's `serialize`, which gives the same bytes (tested).
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use softsmart_data::{TraceRow, format_trace_rows};

fn rows() -> Vec<TraceRow> {
    (0..7001)
        .map(|i| {
            let t = i as f64 * 0.01;
            TraceRow {
                t,
                theta: -0.2 - 0.1 * (0.3 * t).sin(),
                theta_measured: -0.2 - 0.1 * (0.3 * t).sin() + 1e-4 * (7.0 * t).cos(),
                theta_d: -0.2 - 0.1 * (0.3 * t).sin(),
                theta_a: -0.2 - 0.1 * (0.31 * t).sin(),
                p1_cmd: 0.1 + 0.02 * (0.5 * t).cos(),
                p1: 0.1 + 0.02 * (0.49 * t).cos(),
                tau_hat: 1e-3 * (0.7 * t).sin(),
                mode: (i / 2000 % 3) as u8,
                contact_force: Some(if i % 3 == 0 { 0.0 } else { 0.5 + 0.1 * t.sin() }),
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let rows = rows();
    let mut g = c.benchmark_group("trace_7001_rows");
    g.sample_size(20);
    g.bench_function("format_trace_rows", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(rows.len() * 170);
            format_trace_rows(black_box(&rows), &mut out);
            out
        })
    });
    g.bench_function("csv_serialize", |b| {
        b.iter(|| {
            let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::with_capacity(rows.len() * 170));
            for r in black_box(&rows) {
                w.serialize(r).unwrap();
            }
            w.into_inner().unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
