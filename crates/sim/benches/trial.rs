//! One 60-s closed-loop trial (SMART, stiff obstacle), the same trial's kernels alone (the floor under it), one
//! 45-s 2-DOF circle (SMART), and sweep throughput on all cores (rayon).
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use softsmart_control::task::Pose;
use softsmart_control::{ControlTask, Reference, ReferenceOrigin, TaskSettings};
use softsmart_noise::Noise;
use softsmart_sim::obstacle::Obstacle;
use softsmart_sim::plant::{Hysteresis, Inputs};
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

    // The floor under that trial: what each of its 6000 ticks cannot do without, the controller's step (SMART, the
    // scenario's settings and reference), one 10-ms ROS3 step of the plant with its error estimate, the contact at
    // the report and the capture's noise (five normal draws, as a trial's 1.2 frames and one report draw them), in
    // one loop with no node, link, executor, trace, delay or error control. Not a simulator: the command acts at
    // once and every step is 10 ms long. It measures what the 2-ms target of issue 11 leaves for the rest.
    let end = kernels(&stiff);
    assert!((-0.5..0.0).contains(&end), "the loop keeps the arm in its working range: θ = {end} rad at 60 s");
    let mut g = c.benchmark_group("kernels_60s");
    g.sample_size(20);
    g.bench_function("stiff_smart_single_thread", |b| b.iter(|| kernels(&stiff)));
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

/// 6000 ticks of the kernels of `ls`'s trial 0 (the bench `kernels_60s` above); returns the final θ.
fn kernels(ls: &LoadedScenario) -> f64 {
    let sc = &ls.scenario;
    let plant = sc.plant;
    let bend = plant.bend();
    let obstacles: Vec<Obstacle> = sc.obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect();
    let origin = if sc.reference_relative_to_rest { ReferenceOrigin::FirstPose } else { ReferenceOrigin::Absolute };
    let gates = TaskSettings { p_vent: sc.settings.limits.p_min, origin, ..Default::default() };
    let reference = sc.reference.clone().map(|r| Reference::new(r).unwrap());
    let kind = sc.controller.controller().expect("a closed-loop scenario");
    let mut task = ControlTask::new(kind, &sc.settings, reference, gates).unwrap();
    let mut noise = Noise::new(sc.seed);
    let (mut state, mut command) = (sc.initial_state(), sc.initial_state().p);
    let (dt, c) = (sc.settings.period, sc.capture);
    for k in 0..6000 {
        let t = k as f64 * dt;
        let theta = state.theta + c.theta_noise * noise.normal();
        let psi = plant.psi + c.psi_noise * noise.normal();
        let p = [0, 1, 2].map(|i| state.p[i] + c.pressure_noise * noise.normal());
        let out = task.step(t, Some(Pose { received: t, theta, psi }), p, None);
        let inp = Inputs {
            command,
            obstacles: &obstacles,
            t: t + 0.5 * dt,
            bend: &bend,
            pressure_rate: None,
            hysteresis: Hysteresis::default(),
        };
        state = plant.ros3_step_estimated(&state, dt, &inp).0;
        std::hint::black_box(plant.contact(&state, &inp));
        command = out.command.map(|x| x.clamp(plant.regulator.p_min, plant.regulator.p_max));
    }
    state.theta
}

criterion_group!(benches, bench);
criterion_main!(benches);
