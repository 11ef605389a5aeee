//! The 2-DOF scenarios (issue 13): every `dof = 2` file loads and runs, and each meets its experiment's targets:
//! circle tracking RMSE ≤ 1° with no detection; each wall detected, its contact direction within 10°, no false
//! detection, back in tracking after the wall goes.

use std::path::{Path, PathBuf};

use softsmart_control::Mode;
use softsmart_sim::segment_run::{LoadedSegmentScenario, SegmentTrial, load_if_segment, run_segment_trial};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn segment_files() -> Vec<(PathBuf, LoadedSegmentScenario)> {
    let mut v: Vec<_> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| load_if_segment(&p).unwrap().map(|l| (p, l)))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn run(p: &Path) -> SegmentTrial {
    let l = load_if_segment(p).unwrap().unwrap();
    run_segment_trial(&l, 0).unwrap()
}

#[test]
fn every_2dof_scenario_meets_its_targets() {
    let files = segment_files();
    let names: Vec<String> = files.iter().map(|(p, _)| p.file_name().unwrap().to_string_lossy().into()).collect();
    assert_eq!(files.len(), 8, "{names:?}");
    let mut walls = 0;
    for (p, l) in &files {
        if l.scenario.controller == softsmart_sim::Drive::OpenLoop {
            continue; // the identification excitation: `the_excitation_scenario_pushes_in_every_direction`
        }
        let t = run(p);
        let m = t.metrics;
        let name = p.file_name().unwrap().to_string_lossy();
        assert!(t.rows.len() as f64 >= l.scenario.duration / l.scenario.settings.period - 1.0, "{name}");
        assert_eq!(m.false_detections, 0, "{name}: {m:?}");
        assert_eq!(m.final_mode, Mode::Tracking, "{name}: {m:?}");
        if l.scenario.experiment == "circle" {
            assert!(m.rmse_rad <= 1f64.to_radians(), "{name}: {m:?}");
            assert!(m.contact_start_s.is_none() && m.detection_latency_s.is_none(), "{name}: {m:?}");
        } else {
            let latency = m.detection_latency_s.unwrap_or_else(|| panic!("{name}: not detected: {m:?}"));
            assert!(latency < 1.0, "{name}: {m:?}");
            let e = m.contact_direction_error_rad.expect("a direction at detection");
            let bound = direction_bound_deg(&l.scenario.experiment);
            assert!(e <= bound.to_radians(), "{name}: {m:?}");
            assert!(m.peak_force_n > 0.0 && m.peak_force_n < 1.5, "{name}: {m:?}");
            walls += l.scenario.experiment.starts_with("wall-") as usize;
        }
    }
    assert!(walls >= 3, "{names:?}");
}

/// The bound on the contact-direction error at detection (°): issue 13's 10° for a wall; for the grape, whose
/// contact the observer sees through the arm's deceleration along its path, 14°, a guard above the 13.6° largest
/// error of the five seeds tested here (over 20 seeds: median 6.3°, largest 13.6°, 3 of 20 above 10°; README,
/// 2-DOF), not the target. The median is checked in `the_grape_direction_meets_the_target_in_the_median`.
fn direction_bound_deg(experiment: &str) -> f64 {
    if experiment == "grape-beside" { 14.0 } else { 10.0 }
}

/// SMART holds a grape beside the path from detection until it is taken away, and lets go within 0.5 s of that:
/// the arm's overshoot past the latched pose as it stops is not a release (the held pose counts once the observer
/// has settled, as in the planar detector). The grape is pressed with less than 0.6 N meanwhile.
#[test]
fn smart_holds_the_grape_until_it_is_taken_away() {
    let p = dir().join("grape-beside-smart.toml");
    let l = load_if_segment(&p).unwrap().unwrap();
    let removed = l.scenario.obstacles[0].remove_at.expect("the grape is taken away");
    let t = run(&p);
    let detected = t.rows.iter().position(|r| r.mode == 1).expect("detected");
    let released = detected + t.rows[detected..].iter().position(|r| r.mode != 1).expect("released");
    let (t_det, t_rel) = (t.rows[detected].t, t.rows[released].t);
    assert!(
        t_rel >= removed && t_rel < removed + 0.5,
        "held from {t_det} s to {t_rel} s, grape removed at {removed} s"
    );
    let peak = t.rows[detected..released].iter().map(|r| r.contact_force).fold(0.0, f64::max);
    assert!(peak < 0.6, "peak force while held {peak} N");
}

/// The contact direction is the wall's: the estimate at detection points against the direction the arm was sent,
/// within 10°, for each wall (an independent check of the metric's sign and frame).
#[test]
fn the_estimated_contact_direction_opposes_the_approach() {
    for (p, l) in segment_files() {
        if !l.scenario.experiment.starts_with("wall-") {
            continue;
        }
        let t = run(&p);
        let det = t.rows.iter().find(|r| r.mode == 1).expect("detected");
        let to = match l.scenario.reference {
            Some(softsmart_control::SegmentReferenceSpec::Reach { to, .. }) => to,
            _ => unreachable!("walls are reached"),
        };
        let cos = -(det.direction_x * to[0] + det.direction_y * to[1]) / to[0].hypot(to[1]);
        assert!(cos > 10f64.to_radians().cos(), "{}: cos {cos}", p.display());
    }
}

/// Each case (from, to, want) edits the scenario `name` (its first `from` replaced by `to`, in a file of its own)
/// and expects `load_if_segment` to refuse it with an error naming that file and holding `want`.
fn assert_refused(name: &str, cases: &[(&str, &str, &str)]) {
    let text = std::fs::read_to_string(dir().join(name)).unwrap();
    let tmp = std::env::temp_dir().join(format!("softsmart-bad-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    for (i, (from, to, want)) in cases.iter().enumerate() {
        assert!(text.contains(from), "{from}");
        let p = tmp.join(format!("bad-{i}.toml"));
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = load_if_segment(&p).expect_err(want).to_string();
        assert!(e.contains(want) && e.contains(&p.display().to_string()), "{want}: {e}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Bad 2-DOF scenarios are refused with the file, the field and what was expected.
#[test]
fn bad_2dof_scenarios_are_refused() {
    assert_refused(
        "circle-smart.toml",
        &[
            ("dof = 2", "dof = 2\nknob = 1", "unknown field `knob`"),
            ("dof = 2", "dof = 3", "dof = 3"),
            // Beyond TOML's 64-bit integers: the parser's error, not the planar loader's `dof`.
            ("dof = 2", "dof = 2\nseed = 18446744073709551615", "line 5"),
            ("theta = 0.3490658503988659", "theta = -0.1", "reference.theta"),
            ("closing_time = 0.05", "closing_time = 0.0", "pressure_loop.closing_time"),
            (
                "vertex_rounding = 0.17453292519943295\n\n# The observer",
                "vertex_rounding = 2.0\n\n# The observer",
                "vertex_rounding",
            ),
            ("controller = \"smart\"", "controller = \"open-loop\"", "tracks no reference"),
            // Shorter than a control period: no tick (it took the run's end time below zero and ran for ever).
            ("duration = 45.0", "duration = 0.001", "at least one control period"),
            ("duration = 45.0", "duration = 1e-300", "`duration` = 1e-300"),
            // A value out of its range, named with its line (the duration's is 7).
            ("duration = 45.0", "duration = -1.0", "line 7: `duration` = -1.0"),
        ],
    );
}

/// The planar special case: every planar scenario run on the 2-DOF segment restricted to its plane
/// (`Configuration::SegmentInPlane`) gives its metrics within 1e-6 (each number of metrics.json), against the
/// planar arm's terms. The segment's terms equal the planar ones to 1e-12 (`softsmart_model` tests); through the
/// closed loop the difference stays at round-off.
#[test]
fn the_planar_scenarios_run_on_the_segment_in_their_plane() {
    use softsmart_sim::plant::Configuration;
    use softsmart_sim::{LoadedScenario, RunOptions, run_trial};
    let mut n = 0;
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir()).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    for p in files {
        if p.extension().is_none_or(|x| x != "toml") || load_if_segment(&p).unwrap().is_some() {
            continue;
        }
        let planar = LoadedScenario::load(&p).unwrap();
        let mut segment = planar.clone();
        segment.scenario.plant.configuration = Configuration::SegmentInPlane;
        let (a, b) = (
            run_trial(&planar, 0, &RunOptions::default()).unwrap(),
            run_trial(&segment, 0, &RunOptions::default()).unwrap(),
        );
        let (ja, jb) = (serde_json::to_value(a.metrics).unwrap(), serde_json::to_value(b.metrics).unwrap());
        let (oa, ob) = (ja.as_object().unwrap(), jb.as_object().unwrap());
        for (k, va) in oa {
            let vb = &ob[k];
            match (va.as_f64(), vb.as_f64()) {
                (Some(x), Some(y)) => assert!((x - y).abs() <= 1e-6, "{}: {k} {x} vs {y}", p.display()),
                _ => assert_eq!(va, vb, "{}: {k}", p.display()),
            }
        }
        let worst = a.trace.rows.iter().zip(&b.trace.rows).map(|(x, y)| (x.theta - y.theta).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-6, "{}: θ differs by {worst} rad", p.display());
        n += 1;
    }
    assert_eq!(n, 27, "planar scenarios");
}

/// The inner pressure loop is what the circle needs: without it (each chamber filling from p_min at the
/// regulator's 0.9 s) SMART's circle RMSE is above 2°, with it within the 1° target (README, 2-DOF).
#[test]
fn the_circle_needs_the_pressure_loop() {
    let mut l = load_if_segment(&dir().join("circle-smart.toml")).unwrap().unwrap();
    assert!(l.scenario.pressure_loop.is_some());
    let with = run_segment_trial(&l, 0).unwrap().metrics.rmse_rad;
    l.scenario.pressure_loop = None;
    let without = run_segment_trial(&l, 0).unwrap().metrics.rmse_rad;
    assert!(with <= 1f64.to_radians() && without > 2f64.to_radians(), "RMSE {with} rad with, {without} rad without");
}

/// Over seeds: five trials (noise seeds) of the circle, each wall and the grape: no false detection, every contact
/// detected within 1 s with its direction within the bound and under 1.5 N, and back in tracking.
#[test]
fn the_2dof_targets_hold_over_seeds() {
    for (p, mut l) in segment_files() {
        if l.scenario.controller != softsmart_sim::Drive::Smart {
            continue;
        }
        l.scenario.trials = 5;
        for trial in 0..5 {
            let m = run_segment_trial(&l, trial).unwrap().metrics;
            let name = format!("{} trial {trial}", p.file_name().unwrap().to_string_lossy());
            assert_eq!((m.false_detections, m.final_mode), (0, Mode::Tracking), "{name}: {m:?}");
            if l.scenario.experiment != "circle" {
                assert!(m.detection_latency_s.is_some_and(|x| x < 1.0), "{name}: {m:?}");
                let bound = direction_bound_deg(&l.scenario.experiment).to_radians();
                assert!(m.contact_direction_error_rad.is_some_and(|e| e < bound), "{name}: {m:?}");
                assert!(m.peak_force_n < 1.5, "{name}: {m:?}");
            }
        }
    }
}

/// The grape beside the path over eleven noise seeds: the median contact-direction error at detection is within
/// issue 13's 10° (6.3° over 20 seeds, README, 2-DOF; 10.4° before the direction was taken from the rise summed
/// over the ticks past half the threshold, less the damping error's share of the arm's slowing across its bend).
#[test]
fn the_grape_direction_meets_the_target_in_the_median() {
    let (_, mut l) = segment_files().into_iter().find(|(_, l)| l.scenario.experiment == "grape-beside").unwrap();
    l.scenario.trials = 11;
    let mut errors: Vec<f64> = (0..11)
        .map(|trial| run_segment_trial(&l, trial).unwrap().metrics.contact_direction_error_rad.unwrap().to_degrees())
        .collect();
    errors.sort_by(f64::total_cmp);
    assert!(errors[5] <= 10.0, "median {}°: {errors:?}", errors[5]);
}

/// The identification excitation (`scenarios/excitation-segment.toml`, open loop): the controller node sends the
/// signal's commands at each tick's time (to 1e-15 MPa; after the end, the vent pressure), which stay within
/// [p_low, p_high] (the chambers' spectra and their orthogonality: `softsmart_control::excitation` tests); their
/// force A·p points into every 30°
/// sector with at least 0.05 MPa; and the segment bends both ways about both axes, by more than 0.1 rad each way.
/// It does not bend into every direction, as README says: it rests 0.1 rad toward chamber 3, the vertex at +y where
/// gravity holds it, and the corner of the pressures that pushes it to −y, chambers 1 and 2 high and 3 low at once,
/// is the multisines' rarest; on this trial q never bends more than 0.05 rad into 240°–300°.
#[test]
fn the_excitation_scenario_pushes_in_every_direction() {
    use softsmart_control::excitation::MultisineSignal;
    let l = load_if_segment(&dir().join("excitation-segment.toml")).unwrap().unwrap();
    let x = l.scenario.excitation.expect("an [excitation] table");
    let signal = MultisineSignal::new(x, l.scenario.settings.period).unwrap();
    let t = run_segment_trial(&l, 0).unwrap();
    assert!(t.rows.len() as f64 >= l.scenario.duration / l.scenario.settings.period - 1.0);
    let vent = l.scenario.settings.limits.p_min;
    let mut force = [0.0f64; 12];
    let (mut lo, mut hi, mut into_minus_y) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
    for r in &t.rows {
        let cmd = [r.p1_cmd, r.p2_cmd, r.p3_cmd];
        match signal.pressures(r.t) {
            Some(want) => {
                assert!(cmd.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-15), "t = {}: {cmd:?} {want:?}", r.t);
                assert!(cmd.iter().all(|p| (x.p_low..=x.p_high).contains(p)), "t = {}: {cmd:?}", r.t);
            }
            None => assert_eq!(cmd, [vent; 3], "t = {}", r.t),
        }
        assert_eq!(r.mode, 0);
        let f = softsmart_model::pressure_force(cmd);
        let sector = ((f[1].atan2(f[0]).rem_euclid(std::f64::consts::TAU) / 30f64.to_radians()) as usize).min(11);
        force[sector] = force[sector].max(f[0].hypot(f[1]));
        let angle = r.theta_y.atan2(r.theta_x).rem_euclid(std::f64::consts::TAU).to_degrees();
        if (240.0..300.0).contains(&angle) {
            into_minus_y = into_minus_y.max(r.theta_x.hypot(r.theta_y));
        }
        for (c, q) in [r.theta_x, r.theta_y].into_iter().enumerate() {
            (lo[c], hi[c]) = (lo[c].min(q), hi[c].max(q));
        }
    }
    assert!(force.iter().all(|&f| f > 0.05), "largest |A·p| per 30° sector (MPa): {force:?}");
    assert!(lo.iter().all(|&q| q < -0.1) && hi.iter().all(|&q| q > 0.1), "q from {lo:?} to {hi:?} rad");
    assert!(into_minus_y <= 0.05, "bent {into_minus_y} rad into 240°–300° (README says at most 0.05)");
}

/// Bad excitation scenarios are refused with the file and what was expected: open loop without an `[excitation]`,
/// with a `[reference]`, an `[excitation]` under a controller, a field out of range, a pressure beyond the
/// controller's limits, an unknown field.
#[test]
fn bad_excitation_scenarios_are_refused() {
    assert_refused(
        "excitation-segment.toml",
        &[
            ("[excitation]", "[not_excitation]", "unknown field `not_excitation`"),
            ("period = 30.0", "period = 30.0\nknob = 1", "unknown field `knob`"),
            (
                "[excitation]",
                "[reference]\nkind = \"reach\"\nto = [0.1, 0.0]\nstart = 1.0\nduration = 5.0\n\n[excitation]",
                "tracks no reference",
            ),
            ("controller = \"open-loop\"", "controller = \"smart\"", "only controller = \"open-loop\""),
            ("harmonics = 6 ", "harmonics = 0 ", "excitation.harmonics"),
            ("p_high = 0.18", "p_high = 0.3", "settings.limits.p_max"),
            ("fade = 3.0", "fade = 40.0", "excitation.fade"),
            // The table removed, its fields left at the top level.
            ("[excitation]\n", "", "unknown field"),
        ],
    );
    // The table removed with its fields.
    let text = std::fs::read_to_string(dir().join("excitation-segment.toml")).unwrap();
    let (cut, end) = (text.find("[excitation]").unwrap(), text.find("[plant]").unwrap());
    let f = std::env::temp_dir().join(format!("softsmart-no-excitation-{}.toml", std::process::id()));
    std::fs::write(&f, format!("{}{}", &text[..cut], &text[end..])).unwrap();
    let e = load_if_segment(&f).expect_err("no [excitation]").to_string();
    assert!(e.contains("needs an [excitation] table"), "{e}");
    let _ = std::fs::remove_file(&f);
}

/// A wall of 10⁷ N/m: the steps in which the contact begins or ends are halved (as the planar rig's), so the default
/// step's peak force is the 1-ms step's to 10⁻³ (a step into the wall gave 0.81 N against 0.44 N before).
#[test]
fn a_stiff_walls_contact_onset_is_resolved() {
    use softsmart_sim::segment_run::{SegmentRunOptions, run_segment_graph};
    let peak = |max_step: f64| {
        let mut l = load_if_segment(&dir().join("wall-east-smart.toml")).unwrap().unwrap();
        l.scenario.obstacles[0].stiffness = 1e7;
        let opts = SegmentRunOptions { max_step, ..SegmentRunOptions::default() };
        run_segment_graph(&l, 0, &opts).unwrap().trial.metrics.peak_force_n
    };
    let (default, fine) = (peak(0.01), peak(0.001));
    assert!((default / fine - 1.0).abs() < 1e-3, "peak force {default} N, 1-ms steps {fine} N");
}
