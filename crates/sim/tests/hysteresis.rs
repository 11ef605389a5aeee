//! The plant of the hysteresis class (issue 12, item 1): the simulator carries the stop element and the set that
//! identification fits, starting from its initial state as a rest.

use std::path::PathBuf;

use softsmart_model::{Identified, Model, Terms};
use softsmart_sim::{LoadedScenario, RunOptions, run_trial, scenario::PressureCommand};

/// The open-loop ramp on the plant of the shared trials' pooled hysteresis fit (README's table of classes), no
/// noise; `k_h` = 0 removes the stop element.
fn ramp(k_h: f64, to: f64) -> Vec<f64> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ramp.toml");
    let mut ls = LoadedScenario::load(&p).unwrap();
    ls.scenario.capture.theta_noise = 0.0;
    ls.scenario.capture.psi_noise = 0.0;
    ls.scenario.capture.pressure_noise = 0.0;
    ls.scenario.duration = 10.0;
    let identified = Identified { k: 0.148, d: 0.156, alpha: 0.311, ..Identified::default() };
    let terms = Terms { k_h, play: 0.137, ..Terms::default() };
    ls.scenario.plant.model = Model { identified, terms, ..Model::default() };
    ls.scenario.pressure_command = Some(PressureCommand::Ramp { from: 0.006, to, duration: 60.0 });
    run_trial(&ls, 0, &RunOptions::default()).unwrap().trace.rows.iter().map(|r| r.theta).collect()
}

/// At p_min the plant stays where it starts (the set makes its initial state a rest: within 1e-9 rad over 10 s).
/// On the ramp, before the slider moves (θ travels less than the play), the stop element's spring stiffens the
/// arm: it bends less than the same plant without it, by about k/(k + k_h) and at least a tenth.
#[test]
fn the_plant_rests_where_it_starts_and_the_stop_element_stiffens_it() {
    let rest = ramp(0.047, 0.006);
    let drift = rest.iter().map(|t| (t - rest[0]).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-9, "drift {drift} rad at p_min");
    let (with, without) = (ramp(0.047, 0.275), ramp(0.0, 0.275));
    let (a, b) = ((with[900] - with[0]).abs(), (without[900] - without[0]).abs());
    assert!(a < 0.137 && b > 0.0, "{a} {b}");
    assert!(a < 0.9 * b, "with the stop element {a} rad, without {b} rad");
}
