//! The integrator (ROS2): its order of convergence, and the default step against a fine-step reference.

use std::path::PathBuf;

use softsmart_sim::{LoadedScenario, RunOptions, run_trial};

fn scenario(name: &str) -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    let mut ls = LoadedScenario::load(&p).unwrap();
    // Deterministic: no sensor noise, so runs at different steps see the same measurements.
    ls.scenario.capture.theta_noise = 0.0;
    ls.scenario.capture.psi_noise = 0.0;
    ls.scenario.capture.pressure_noise = 0.0;
    ls
}

fn thetas(ls: &LoadedScenario, max_step: f64) -> Vec<f64> {
    let r = run_trial(ls, 0, &RunOptions { max_step, ..RunOptions::default() }).unwrap();
    r.trace.rows.iter().map(|x| x.theta).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn second_order_convergence_open_loop() {
    // Open-loop pressure ramp (the model-validation experiment, first 20 s): halving the step divides the
    // error by about 4. Reference: 1e-5 s.
    let mut ls = scenario("ramp.toml");
    ls.scenario.duration = 20.0;
    let reference = thetas(&ls, 1e-5);
    let steps = [2.5e-3, 1.25e-3, 6.25e-4, 3.125e-4, 1.5625e-4];
    let errs: Vec<f64> = steps.iter().map(|&h| max_diff(&thetas(&ls, h), &reference)).collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("steps {steps:?}: errors {errs:?}, orders {orders:?}");
    // The observed order approaches 2 from below as the step shrinks (the damping's knee and the regulator's
    // fill/vent switch are only piecewise smooth): every ratio within [1.7, 2.3], the finest within [1.9, 2.1].
    assert!(orders.iter().all(|o| (1.7..=2.3).contains(o)), "orders {orders:?}");
    assert!((1.9..=2.1).contains(orders.last().unwrap()), "orders {orders:?}");
    // README states these orders.
    let o: Vec<String> = orders.iter().map(|x| format!("{x:.2}")).collect();
    let stated = format!("the observed order on the pressure ramp is {} between steps 2.5 → 0.156 ms", o.join(", "));
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    assert!(readme.contains(&stated), "README should state: {stated}");
}

fn worst(ls: &LoadedScenario) -> f64 {
    max_diff(&thetas(ls, softsmart_sim::runner::MAX_STEP), &thetas(ls, 1e-4))
}

#[test]
fn default_step_stays_within_a_micro_radian_of_the_fine_reference_for_60_s() {
    // The default 2.5-ms step against 1e-4 s: |Δθ| ≤ 1e-6 rad at every tick over 60 s, open loop (the
    // identification excitation) and closed loop (SMART tracking the trapezoid without contact). With contact
    // or a switching law the comparison would test the switch, not the integrator: a 1e-9 difference can move
    // a mode change or a sign(σ) flip by one tick, after which the two runs differ by the physics of that
    // switch (see `contact_onset_is_resolved`).
    let mut ex = scenario("excitation.toml");
    ex.scenario.duration = 60.0;
    let d = worst(&ex);
    assert!(d <= 1e-6, "excitation: {d:e} rad");
    let mut free = scenario("free-smart.toml");
    free.scenario.duration = 60.0;
    let d = worst(&free);
    assert!(d <= 1e-6, "free-smart: {d:e} rad");
}

#[test]
fn contact_onset_is_resolved() {
    // Stiff plate (2000 N/m, θ-stiffness ≈ 16 N·m/rad) until just before SMART's first mode change: the
    // contact transient at the default step is within 1e-5 rad of the fine-step run.
    let mut ls = scenario("stiff-smart.toml");
    ls.scenario.duration = 7.0;
    let d = worst(&ls);
    assert!(d <= 1e-5, "stiff contact onset: {d:e} rad");
}
