//! One 10-ms ROS3 step of the planar plant with its error estimate (`PlantParams::ros3_step_estimated`, the
//! simulator's stepper: an evaluation with the analytic partials, a second evaluation, three 2×2 solves), in free
//! motion and pressed 5 mrad into the stiff plate of `scenarios/stiff-smart.toml`. A 60-s trial takes 6000 of
//! them at the least, one per control period.
use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use softsmart_sim::LoadedScenario;
use softsmart_sim::obstacle::Obstacle;
use softsmart_sim::plant::{Hysteresis, Inputs, State};

fn bench(c: &mut Criterion) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    let sc = LoadedScenario::load(&p).unwrap().scenario;
    let plant = sc.plant;
    let bend = plant.bend();
    let plate: Vec<Obstacle> = sc.obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect();
    let pressed = State { theta: sc.obstacles[0].contact_angle - 5e-3, theta_dot: -0.01, p: [0.12, 0.006, 0.006] };
    let free = State { theta: -0.1, theta_dot: -0.05, ..pressed };
    let inputs = |obstacles| Inputs {
        command: [0.13, 0.006, 0.006],
        obstacles,
        t: 10.0,
        bend: &bend,
        pressure_rate: None,
        hysteresis: Hysteresis::default(),
    };
    let (none, touching) = (inputs(&[]), inputs(&plate));
    assert!(
        plant.contact(&pressed, &touching).0 > 0.3,
        "the pressed state is in contact: {:?}",
        plant.contact(&pressed, &touching)
    );
    let mut g = c.benchmark_group("plant_ros3_step_10ms");
    g.bench_function("free", |b| b.iter(|| plant.ros3_step_estimated(black_box(&free), 0.01, black_box(&none))));
    g.bench_function("on_the_plate", |b| {
        b.iter(|| plant.ros3_step_estimated(black_box(&pressed), 0.01, black_box(&touching)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
