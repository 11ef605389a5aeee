//! One 60-s closed-loop trial (SMART, stiff obstacle), one 45-s 2-DOF circle (SMART), and sweep throughput on all
//! cores (rayon).
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use softsmart_sim::segment_run::{load_if_segment, run_segment_trial};
use softsmart_sim::{LoadedScenario, RunOptions, run_trial};

fn load(name: &str) -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let mut ls = LoadedScenario::load(&p).unwrap();
    ls.scenario.duration = 60.0;
    ls
}

fn bench(c: &mut Criterion) {
    let opts = RunOptions::default();
    let stiff = load("stiff-smart.toml");
    let mut g = c.benchmark_group("trial_60s");
    g.sample_size(20);
    g.bench_function("stiff_smart_single_thread", |b| b.iter(|| run_trial(&stiff, 0, &opts).unwrap()));
    let free = load("free-smc.toml");
    g.bench_function("free_smc_single_thread", |b| b.iter(|| run_trial(&free, 0, &opts).unwrap()));
    g.finish();

    // The 2-DOF segment (issue 13): the circle of scenarios/circle-smart.toml as written (45 s, 4500 ticks).
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/circle-smart.toml");
    let circle = load_if_segment(&p).unwrap().expect("a 2-DOF scenario");
    let mut g = c.benchmark_group("segment_trial_45s");
    g.sample_size(10);
    g.bench_function("circle_smart_single_thread", |b| b.iter(|| run_segment_trial(&circle, 0).unwrap()));
    g.finish();

    let sweep: Vec<LoadedScenario> = [
        "sweep-k_sf-10.toml",
        "sweep-k_sf-50.toml",
        "sweep-k_sf-100.toml",
        "sweep-k_w-1.toml",
        "sweep-k_w-5.toml",
        "sweep-k_w-20.toml",
    ]
    .iter()
    .map(|n| load(n))
    .collect();
    let jobs: Vec<(usize, u32)> = (0..sweep.len()).flat_map(|i| (0..3).map(move |t| (i, t))).collect();
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.throughput(Throughput::Elements(jobs.len() as u64));
    g.bench_function("18_trials_of_60s_parallel", |b| {
        b.iter(|| jobs.par_iter().map(|&(i, t)| run_trial(&sweep[i], t, &opts).unwrap().metrics).collect::<Vec<_>>())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
