//! Every scenario file loads, and the default scenarios show the paper's headline findings (issue 4, item 8).

use std::path::PathBuf;

use softsmart_data::Metrics;
use softsmart_sim::{LoadedScenario, RunOptions, SimError, run_trial};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn load(name: &str) -> LoadedScenario {
    LoadedScenario::load(&dir().join(name)).unwrap()
}

fn all_trials(name: &str) -> Vec<(Metrics, u8, bool)> {
    let ls = load(name);
    (0..ls.scenario.trials)
        .map(|t| {
            let r = run_trial(&ls, t, &RunOptions::default()).unwrap();
            (r.metrics, r.trace.rows.last().unwrap().mode, r.trace.rows.iter().any(|x| x.mode == 1))
        })
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn every_scenario_file_loads_and_runs() {
    let mut n = 0;
    for e in std::fs::read_dir(dir()).unwrap() {
        let p = e.unwrap().path();
        // The 2-DOF scenarios (`dof = 2`) are `tests/segment.rs`'s.
        if p.extension().is_some_and(|x| x == "toml")
            && softsmart_sim::segment_run::load_if_segment(&p).unwrap().is_none()
        {
            let ls = LoadedScenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
            assert!(r.trace.rows.len() as f64 >= ls.scenario.duration / ls.scenario.settings.period - 1.0);
            n += 1;
        }
    }
    // 3 experiments × 3 controllers, 4 studies × 3 values, the paper's-observer η study, ramp, and the two
    // excitations (the eq.-20 file, the multisine the rig runs).
    assert_eq!(n, 9 + 12 + 3 + 3, "scenario files");
    for exp in ["free", "stiff", "grape"] {
        for c in ["smc", "smc-ndob", "smart"] {
            let ls = load(&format!("{exp}-{c}.toml"));
            assert_eq!(
                (ls.scenario.experiment.as_str(), ls.scenario.controller.name(), ls.scenario.trials),
                (exp, c, 3)
            );
        }
    }
}

#[test]
fn stiff_obstacle_smart_beats_smc_and_returns_to_tracking() {
    let smc = all_trials("stiff-smc.toml");
    let smart = all_trials("stiff-smart.toml");
    let ncap = |v: &[(Metrics, u8, bool)]| mean(v.iter().map(|x| x.0.ncap.unwrap()));
    let mpo = |v: &[(Metrics, u8, bool)]| mean(v.iter().map(|x| x.0.mpo_rad.unwrap()));
    assert!(ncap(&smart) < ncap(&smc), "NCAP smart {} smc {}", ncap(&smart), ncap(&smc));
    assert!(mpo(&smart) < mpo(&smc), "MPO smart {} smc {}", mpo(&smart), mpo(&smc));
    // The SMC saturates against the plate (the paper's NCAP 0.93) and overshoots on release (~0.15 rad).
    assert!(ncap(&smc) > 0.85 && mpo(&smc) > 0.1, "smc {} {}", ncap(&smc), mpo(&smc));
    for (m, final_mode, entered) in &smart {
        assert!(*entered && *final_mode == 0, "SMART must detect and return to tracking: {m:?}");
        assert_eq!(m.false_detections, 0);
        // The contact force stays inside what the actuator can exert (SPEC §5: about 1–1.6 N at the tip).
        assert!(m.peak_contact_force_n.unwrap() < 1.6, "{m:?}");
    }
}

#[test]
fn smc_crushes_the_grape_and_smart_does_not() {
    assert!(all_trials("grape-smc.toml").iter().all(|x| x.0.crushed == Some(true)));
    assert!(all_trials("grape-smart.toml").iter().all(|x| x.0.crushed == Some(false)));
}

#[test]
fn smart_makes_no_false_detection_without_an_obstacle() {
    for (m, _, entered) in all_trials("free-smart.toml") {
        assert_eq!(m.false_detections, 0, "{m:?}");
        assert!(!entered && m.rmse_rad.unwrap() < 0.02, "{m:?}");
    }
}

#[test]
fn trials_differ_only_by_their_noise_seed_and_repeat_exactly() {
    let ls = load("stiff-smart.toml");
    let a = run_trial(&ls, 1, &RunOptions::default()).unwrap();
    let b = run_trial(&ls, 1, &RunOptions::default()).unwrap();
    let c = run_trial(&ls, 2, &RunOptions::default()).unwrap();
    assert_eq!(a.trace, b.trace, "same seed, same run");
    assert_ne!(a.trace.rows[100].theta_measured, c.trace.rows[100].theta_measured);
}

#[test]
fn malformed_scenarios_name_the_file_and_the_field() {
    let text = std::fs::read_to_string(dir().join("stiff-smart.toml")).unwrap();
    let cases = [
        (format!("bogus = 1\n{text}"), "bogus"),
        (text.replace("duration = 70.0", "duration = -1.0"), "duration"),
        (text.replace("stiffness = 2000.0", "stiffness = nan"), "stiffness"),
        (text.replace("duration = 70.0", "duration = \"long\""), "duration"),
        // Shorter than a control period: no tick (it took the run's end time below zero and ran for ever).
        (text.replace("duration = 70.0", "duration = 0.001"), "at least one control period"),
        (text.replace("duration = 70.0", "duration = 1e-300"), "`duration` = 1e-300"),
        (text[..text.len() / 2].to_string() + "\n[[[\n", "TOML"),
        (text.replace("contact_angle = -0.165", "contact_angle = -0.165\nradius = 0.01"), "radius"),
    ];
    let tmp = std::env::temp_dir().join(format!("softsmart-scn-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    for (i, (body, field)) in cases.iter().enumerate() {
        let p = tmp.join(format!("bad-{i}.toml"));
        std::fs::write(&p, body).unwrap();
        let e = LoadedScenario::load(&p).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, SimError::Scenario { .. }), "{msg}");
        assert!(msg.contains(&p.display().to_string()) && msg.contains(field), "case {i}: {msg}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A value out of its range is named with the line the scenario writes it at, as a field the parser cannot read
/// is: a setting (under `[settings]`), an obstacle's (in its `[[obstacles]]`), the duration.
#[test]
fn a_value_out_of_range_is_named_with_its_line() {
    let text = std::fs::read_to_string(dir().join("stiff-smart.toml")).unwrap();
    let tmp = std::env::temp_dir().join(format!("softsmart-lines-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let line = |needle: &str| text.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    for (i, (from, to, field, at)) in [
        ("input = \"measured\"", "input = \"measured\"\n[settings.law]\nk_sf = -1.0", "law.k_sf", line("input") + 2),
        ("stiffness = 2000.0", "stiffness = -5.0", "obstacles[0].stiffness", line("stiffness = 2000.0")),
        ("duration = ", "duration = nan #", "duration", line("duration = ")),
    ]
    .into_iter()
    .enumerate()
    {
        let p = tmp.join(format!("line-{i}.toml"));
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = LoadedScenario::load(&p).unwrap_err().to_string();
        assert!(e.contains(&format!("line {at}: ")) && e.contains(field), "{field}: {e}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A seed beyond TOML's integers (a study's trial can have one) is written as the string of its digits and read
/// back the same; an integer is written as one; a negative seed or other text is refused, naming the line.
#[test]
fn a_seed_beyond_tomls_integers_is_written_as_its_digits() {
    let mut sc = load("stiff-smart.toml").scenario;
    for (seed, written) in [(u64::MAX, "seed = \"18446744073709551615\""), (203, "seed = 203")] {
        sc.seed = seed;
        let text = toml::to_string(&sc).unwrap();
        assert!(text.lines().any(|l| l == written), "{seed}: {text}");
        let back: softsmart_sim::Scenario = toml::from_str(&text).unwrap();
        assert_eq!(back.seed, seed);
    }
    let text = std::fs::read_to_string(dir().join("stiff-smart.toml")).unwrap();
    for bad in ["seed = -1", "seed = \"12a\""] {
        let e =
            toml::from_str::<softsmart_sim::Scenario>(&text.replacen("seed = 203", bad, 1)).unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("expected a seed"), "{bad}: {e}");
    }
}

/// A run shorter than a control period, asked of a valid scenario (as a study or a bench asks for its own
/// duration), is refused with the field instead of running from a wrapped end time.
#[test]
fn a_run_shorter_than_a_period_is_refused() {
    let ls = load("stiff-smart.toml");
    for seconds in [0.001, 1e-300, 0.0] {
        let e = softsmart_sim::run_graph(&ls, 0, &RunOptions::default(), Some(seconds), None).err().unwrap();
        assert!(matches!(&e, SimError::InvalidParameter { field, .. } if field == "duration"), "{seconds}: {e}");
    }
    // One period is a valid duration, but control starts at the first tick after the first pose (8 ms of
    // capture latency): the run records nothing and says so.
    let e = softsmart_sim::run_graph(&ls, 0, &RunOptions::default(), Some(0.01), None).err().unwrap();
    assert!(matches!(e, SimError::NoTicks { .. }), "{e}");
    let two = softsmart_sim::run_graph(&ls, 0, &RunOptions::default(), Some(0.02), None).unwrap();
    assert_eq!(two.result.trace.rows.len(), 1);
}

#[test]
fn crushing_is_found_within_integration_steps() {
    // The grape is crushed by the SMC between two control ticks: the recorded time is inside the step where
    // the force crossed the limit, not rounded to a tick.
    let ls = load("grape-smc.toml");
    let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
    let t = r.trace.crushed_at.expect("crushed");
    let period = ls.scenario.settings.period;
    let ticks = t / period;
    assert!((ticks - ticks.round()).abs() > 1e-6, "crushed exactly on a tick: {t}");
    // Before the crush the force was rising toward the limit; after it, the grape exerts no force.
    let before = r.trace.rows.iter().rev().find(|x| x.t < t).unwrap();
    assert!(before.contact_force.unwrap() > 0.9 * 1.4 && before.contact_force.unwrap() < 1.4, "{before:?}");
    assert!(r.trace.rows.iter().filter(|x| x.t > t + 0.02).all(|x| x.contact_force == Some(0.0)));
}

#[test]
fn default_regulator_lies_within_what_the_logs_fit() {
    // The default plant's time constants must lie within the range the fit finds on the 0531 SMC, SMART and
    // free logs (their spread is the rig's; README states the range, and its test compares it with the command).
    use softsmart_data::{ReadOptions, read_authors_log};
    use softsmart_sim::{Regulator, regulator_fit::fit};
    let Some(data) = softsmart_data::shared::authors_data_or_skip("default_regulator_lies_within_what_the_logs_fit")
    else {
        return;
    };
    let data = data.join("0531");
    let (mut fills, mut vents) = (Vec::new(), Vec::new());
    for set in ["smc_contact", "nssmc_contact", "smc_base"] {
        for n in 1..=3 {
            let log = read_authors_log(&data.join(format!("{set}/trial_{n}.txt")), &ReadOptions::default()).unwrap();
            let f = fit(&log, &Regulator { p_min: 0.0069, p_max: 0.2758, ..Regulator::default() });
            assert!(f.rms_psi < 2.0, "{set} {n}: {f:?}");
            fills.push(f.tau_fill);
            vents.push(f.tau_vent);
        }
    }
    let span = |v: &[f64]| (v.iter().cloned().fold(f64::INFINITY, f64::min), v.iter().cloned().fold(0.0, f64::max));
    let (fl, fh) = span(&fills);
    let (vl, vh) = span(&vents);
    let d = Regulator::default();
    assert!(
        (0.3..=1.0).contains(&fl) && fh <= 1.2 && (0.3..=1.0).contains(&vl) && vh <= 1.2,
        "fill {fills:?} vent {vents:?}"
    );
    assert!(
        (fl..=fh).contains(&d.tau_fill) && (vl..=vh).contains(&d.tau_vent),
        "default {d:?}: fill {fills:?} vent {vents:?}"
    );
}

/// The planar identification excitation (`excitation-multisine.toml`) runs on the rig's own control task
/// (`ControlTask::excitation`), as `softsmart rig controller` runs the file: each tick's chamber-1 command is the
/// signal's at the task's time, the vent pressure once it has ended. A scenario with an `[excitation]` and a
/// closed-loop controller, or with a `[pressure_command]` or a `[reference]` beside it, is refused, saying so.
#[test]
fn the_planar_excitation_runs_on_the_control_task() {
    use softsmart_control::excitation::MultisineSignal;
    let ls = load("excitation-multisine.toml");
    let x = ls.scenario.excitation.expect("an excitation");
    let signal = MultisineSignal::new(x, ls.scenario.settings.period).unwrap();
    let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
    let vent = ls.scenario.settings.limits.p_min;
    // A row's time is the task's (from its first tick, which had no pose yet and is not in the trace).
    for row in &r.trace.rows {
        let want = signal.pressures(row.t).map_or(vent, |p| p[0]);
        assert!((row.p1_cmd - want).abs() < 1e-12, "t = {}: {} against {want}", row.t, row.p1_cmd);
    }
    let text = std::fs::read_to_string(dir().join("excitation-multisine.toml")).unwrap();
    for (edit, says) in [
        (text.replace("controller = \"open-loop\"", "controller = \"smart\""), "only controller = \"open-loop\""),
        (text.clone() + "\n[pressure_command]\nkind = \"ramp\"\nfrom = 0.0\nto = 0.1\nduration = 1.0\n", "one of them"),
        (text.clone() + "\n[reference]\nkind = \"ramp\"\ntheta0 = 0.0\nrate = 0.0\n", "tracks no reference"),
    ] {
        let s = softsmart_sim::Scenario::from_toml("x.toml", &edit).unwrap();
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains(says), "{e}");
    }
}

/// The observer's update is explicit Euler, z multiplied by 1 − k_w·dt each update: at k_w·period = 1.99 the free
/// SMC+NDOB run keeps |τ̂| under 0.1 N·m (the bound is not below the instability), and k_w·period ≥ 2 is refused by
/// the settings' check, naming the field, and so by the trial.
#[test]
fn the_observer_gain_is_bounded_by_its_explicit_update() {
    let mut ls = load("free-smc-ndob.toml");
    let period = ls.scenario.settings.period;
    ls.scenario.settings.observer.k_w = 1.99 / period;
    let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
    let max = r.trace.rows.iter().map(|x| x.tau_hat.abs()).fold(0.0, f64::max);
    assert!(max < 0.1, "k_w·period = 1.99: largest |τ̂| {max} N·m");
    ls.scenario.settings.observer.k_w = 2.0 / period;
    let e = ls.scenario.settings.validate().unwrap_err().to_string();
    assert!(e.contains("observer.k_w") && e.contains("2/period"), "{e}");
    assert!(run_trial(&ls, 0, &RunOptions::default()).is_err(), "the trial refuses it too");
}
