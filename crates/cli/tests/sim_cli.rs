//! `softsmart simulate`, `reproduce` and `validate-sim` from the command line.

use crate::common;

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softsmart"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softsmart-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn simulate_writes_trace_metrics_and_figure() {
    let out = tmp("simulate");
    let st =
        bin().arg("simulate").arg(root().join("scenarios/stiff-smart.toml")).arg("--out").arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for c in ["t", "theta", "theta_d", "theta_a", "p1_cmd", "p1", "tau_hat", "mode", "contact_force"] {
        assert!(header.contains(&c), "column {c} missing from {header:?}");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for k in [
        "ncap",
        "mpo_rad",
        "rmse_rad",
        "peak_contact_force_n",
        "crushed",
        "detection_latency_s",
        "false_detections",
        "mode_switches",
        "pressure_total_variation_mpa",
        "control_energy",
    ] {
        assert!(m.get(k).is_some(), "metrics.json lacks {k}");
    }
    let png = std::fs::read(out.join("figure.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&out);
}

/// `--settings` with `--model`: the settings file is checked on the model it will run on, so the trials' discount
/// (`settings/change-trials.toml`) runs with a model file that carries the trials' spread and is refused without
/// one, naming the settings file and the setting, writing nothing; `replay` takes them the same way.
#[test]
fn settings_are_checked_on_the_model_they_run_on() {
    let run = |cmd: &[&str], model: Option<&str>, out: &PathBuf| {
        let mut c = bin();
        c.args(cmd).arg("--settings").arg(root().join("settings/change-trials.toml")).arg("--out").arg(out);
        if let Some(m) = model {
            c.arg("--model").arg(root().join(m));
        }
        c.output().unwrap()
    };
    let scenario = root().join("scenarios/stiff-smart.toml").display().to_string();
    let simulate = ["simulate", scenario.as_str(), "--no-plots"];
    let out = tmp("settings-on-model");
    let st = run(&simulate, Some("settings/identified-sysid.toml"), &out);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(out.join("metrics.json").exists());
    let refused = tmp("settings-without-spread");
    for cmd in [&simulate[..], &["replay", "--controller", "smart", "absent-log.txt"][..]] {
        let st = run(cmd, None, &refused);
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && !refused.exists(), "{cmd:?}: {err}");
        assert!(err.contains("change-trials.toml") && err.contains("switching.detector.discount"), "{cmd:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `--settings` is read over the scenario's `[settings]`: a file that restates one of them (the observer's input)
/// runs the scenario as written, its `threshold` detector kept, where a file read as the whole settings would have
/// put the default `change` detector in its place; a file that changes the detector runs another trace; an unknown
/// field is refused naming the file, its line and the field, writing nothing.
#[test]
fn a_settings_file_is_read_over_the_scenarios() {
    let dir = tmp("settings-over");
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = root().join("scenarios/stiff-smart.toml");
    let run = |settings: Option<&str>, out: &str| {
        let mut c = bin();
        c.arg("simulate").arg(&scenario).args(["--no-plots", "--out"]).arg(dir.join(out));
        if let Some(text) = settings {
            let f = dir.join(format!("{out}.toml"));
            std::fs::write(&f, text).unwrap();
            c.arg("--settings").arg(f);
        }
        c.output().unwrap()
    };
    let trace = |out: &str| std::fs::read(dir.join(out).join("trace.csv")).unwrap();
    for (settings, out) in [
        (None, "as-written"),
        (Some("[observer]\ninput = \"measured\"\n"), "restated"),
        (Some("[switching.detector]\nkind = \"change\"\nmemory_angle = 0.0349\nthreshold = 0.015\n"), "change"),
    ] {
        let st = run(settings, out);
        assert!(st.status.success(), "{out}: {}", String::from_utf8_lossy(&st.stderr));
    }
    assert_eq!(trace("restated"), trace("as-written"), "the scenario's detector and gains kept");
    assert_ne!(trace("change"), trace("as-written"), "the file's detector runs");
    let st = run(Some("[law]\nk_sf = 20.0\nk_sff = 1.0\n"), "unknown");
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && !dir.join("unknown").exists(), "{err}");
    assert!(err.contains("unknown.toml") && err.contains("line 3") && err.contains("k_sff"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The input's knee (`settings/change-knee.toml`) runs the planar SMART and is refused by the 2-DOF one, whose
/// vector detector has none: the error names the settings file, the setting and its value, and nothing is written.
#[test]
fn the_knee_runs_planar_and_is_refused_for_the_segment() {
    let run = |scenario: &str, out: &PathBuf| {
        let mut c = bin();
        c.args(["simulate", root().join(scenario).to_str().unwrap(), "--no-plots", "--settings"]);
        c.arg(root().join("settings/change-knee.toml")).arg("--out").arg(out).output().unwrap()
    };
    let out = tmp("knee-planar");
    let st = run("scenarios/stiff-smart.toml", &out);
    assert!(st.status.success() && out.join("metrics.json").exists(), "{}", String::from_utf8_lossy(&st.stderr));
    let refused = tmp("knee-segment");
    let st = run("scenarios/circle-smart.toml", &refused);
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && !refused.exists(), "{err}");
    assert!(
        err.contains("switching.detector.knee_ratio") && err.contains("3.0") && err.contains("no knee_ratio"),
        "{err}"
    );
    assert!(err.contains("change-knee.toml") && err.contains("circle-smart.toml"), "names the settings file: {err}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_bad_scenario_leaves_the_output_folder_alone() {
    let out = tmp("bad");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("trace.csv"), "earlier run").unwrap();
    let bad = tmp("bad-scn.toml");
    let text = std::fs::read_to_string(root().join("scenarios/free-smart.toml")).unwrap();
    std::fs::write(&bad, text.replace("trials = 3", "trials = 3\nunknown_knob = 1")).unwrap();
    let st = bin().arg("simulate").arg(&bad).arg("--no-plots").arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("unknown_knob") && err.contains("bad-scn.toml"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("trace.csv")).unwrap(), "earlier run");
    assert!(!out.join("metrics.json").exists());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&bad);
}

#[test]
fn reproduce_writes_the_summary_and_the_figures() {
    let out = tmp("reproduce");
    let st = bin().current_dir(root()).arg("reproduce").arg("--out").arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let runs = s["runs"].as_array().unwrap();
    // 27 scenarios of 3 trials, and the crush window: 5 stiffnesses × SMC and SMART.
    assert_eq!(runs.len(), 27 * 3 + 2 * softsmart_report::window::STIFFNESS_FACTORS.len());
    for r in runs {
        assert!(
            r["scenario"].is_string()
                && r["controller"].is_string()
                && r["trial"].is_number()
                && r["metrics"].is_object()
        );
    }
    let trends = s["trends"].as_array().unwrap();
    assert!(trends.len() >= 10);
    let failing: Vec<_> = trends.iter().filter(|t| t["holds"] != true).map(|t| t["name"].clone()).collect();
    assert!(failing.is_empty(), "findings that do not hold: {failing:?}");
    let checks = s["checks"].as_array().unwrap();
    assert!(checks.len() >= 2 && checks.iter().all(|c| c["holds"] == true), "{checks:?}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let (p, q) = (softsmart_model::paper::TABLE_SMC.ncap, softsmart_model::paper::TABLE_SMART.ncap);
    assert!(md.contains(&format!("| NCAP | {p} | {q} |")), "the paper's table beside ours");
    for f in [
        "fig05-free.png",
        "fig06-stiff-smc.png",
        "fig07-stiff-smart.png",
        "fig08-grape.png",
        "fig09-k_sf.png",
        "fig10-k_w.png",
        "fig11-eta.png",
        "fig12-lambda.png",
        "segment.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // Beyond the paper: the 2-DOF scenarios, each with its metrics, and their section of the summary.
    let seg = s["segment"].as_array().unwrap();
    assert_eq!(seg.len(), 7);
    assert!(seg.iter().all(|x| x["trials"][0]["rmse_rad"].is_number()), "{seg:?}");
    assert!(md.contains("## Beyond the paper: the segment bending in any direction (2-DOF)"));
    // The open-loop excitation is named, not run as a control experiment.
    assert!(md.contains("`excitation-segment.toml` is the identification excitation (open loop)"), "{md}");
    assert!(seg.iter().all(|x| !x["file"].as_str().unwrap().ends_with("excitation-segment.toml")), "{seg:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn validate_sim_reports_every_log() {
    let Some(d) = softsmart_data::shared::authors_data_or_skip("validate_sim_reports_every_log") else { return };
    let d = d.join("0531");
    let st = bin()
        .arg("validate-sim")
        .arg(d.join("smc_contact/trial_1.txt"))
        .arg(d.join("nssmc_contact/trial_1.txt"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let logs = v["logs"].as_array().unwrap();
    assert_eq!(logs.len(), 2);
    for k in [
        "file",
        "controller",
        "theta_rms_rad",
        "pm1_rms_psi",
        "mpo_log_rad",
        "mpo_sim_rad",
        "detection_log_s",
        "detection_sim_s",
    ] {
        assert!(logs[0].get(k).is_some(), "{k}");
    }
    // The default plant reproduces the SMC's release overshoot within ±0.05 rad.
    let (a, b) = (logs[0]["mpo_log_rad"].as_f64().unwrap(), logs[0]["mpo_sim_rad"].as_f64().unwrap());
    assert!((a - b).abs() <= 0.05, "{a} vs {b}");
    assert!(logs[0]["detection_sim_s"].is_null() && logs[1]["detection_sim_s"].is_number());
}

/// `softsmart metrics` on a 2-DOF trace gives the simulator's `metrics.json` (the same code, on the same truth),
/// and with the contact given as an interval and a direction, a detection within it and the direction's error.
#[test]
fn metrics_reads_a_2dof_trace_as_the_simulator_scores_it() {
    let out = tmp("metrics-2dof");
    let s = bin()
        .args(["simulate", "--no-plots", "--out"])
        .arg(&out)
        .arg(root().join("scenarios/wall-east-smart.toml"))
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let sim: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    let trace = out.join("trace.csv");
    let m = bin().args(["metrics", "--json"]).arg(&trace).output().unwrap();
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    let got: serde_json::Value = serde_json::from_slice(&m.stdout).unwrap();
    let got = &got["logs"][0];
    assert_eq!(got["dof"], 2);
    for k in [
        "rmse_rad",
        "max_error_rad",
        "contact_start_s",
        "detection_latency_s",
        "false_detections",
        "contact_direction_error_rad",
        "final_mode",
        "switches",
    ] {
        assert_eq!(got["metrics"][k], sim[k], "{k}");
    }
    // The wall's normal points along −x: given as 180°, from 1 s before the contact the trace found.
    let start = sim["contact_start_s"].as_f64().unwrap();
    let given = format!("{}:{}", start - 1.0, start + 10.0);
    let m = bin().args(["metrics", "--json", "--contact", &given, "--contact-direction", "180"]).arg(&trace).output();
    let got: serde_json::Value = serde_json::from_slice(&m.unwrap().stdout).unwrap();
    let g = &got["logs"][0]["metrics"];
    assert!(
        (g["detection_latency_s"].as_f64().unwrap() - sim["detection_latency_s"].as_f64().unwrap() - 1.0).abs() < 1e-9
    );
    // Its error is the angle between the trace's direction at detection and −x (to 1e-12 rad), within 2°.
    let rows = softsmart_data::read_segment_run(&trace, None).unwrap();
    let [dx, dy] = rows.iter().find(|r| r.mode == 1).expect("a detection").direction;
    let want = (-dx / dx.hypot(dy)).acos();
    let error = g["contact_direction_error_rad"].as_f64().unwrap();
    assert!((error - want).abs() < 1e-12 && error < 2f64.to_radians(), "{g}: want {want} rad");
    // A direction without an interval, or beside a planar log, is refused, and nothing is printed.
    let bad = bin().args(["metrics", "--contact-direction", "180"]).arg(&trace).output().unwrap();
    assert!(!bad.status.success() && bad.stdout.is_empty());
    let _ = std::fs::remove_dir_all(&out);
}

/// The rig's tick log of one run of `scenarios/stiff-smart.toml` (trial 0, its rig's nodes on a simulated clock,
/// written by the rig's tick log as `--mcap` writes it), the log a lab's robot gives.
fn rig_tick_log(dir: &std::path::Path) -> PathBuf {
    let ls = softsmart_sim::LoadedScenario::load(&root().join("scenarios/stiff-smart.toml")).unwrap();
    robot_tick_log(dir, "run", &ls, 0)
}

/// The rig's tick logs `NAME.csv` and `NAME.mcap` of trial `trial` of `ls`, its plant the robot; the MCAP's path.
fn robot_tick_log(dir: &std::path::Path, name: &str, ls: &softsmart_sim::LoadedScenario, trial: u32) -> PathBuf {
    common::rig_tick_logs(dir, name, ls, trial).1
}

/// `validate-sim --scenario`: a lab's own run against its simulation. The rig's log of a run of the scenario is
/// its simulation, tick for tick, when the robot is the scenario's plant (the rig's virtual rig on a simulated
/// clock): the measured θ of both is the same (RMS 0), SMART detects at the same instant, and pm1 differs by the
/// pressure sensing alone, the log's reports against the simulation's chamber: its noise, 3·10⁻⁴ MPa = 0.0435 psi,
/// and the report's age (at most 15 % more). With no contact force in the log, both NCAPs are found from the
/// motion, and agree to 10⁻³. On a plant with 1.5 times the stiffness the same log differs (θ by more than
/// 10 mrad). Settings for the authors' logs are refused with it, as are a trial it has not and more folds than logs.
#[test]
fn validate_sim_grades_a_rigs_log_against_its_scenario() {
    let d = tmp("rig-validate");
    std::fs::create_dir_all(&d).unwrap();
    let log = rig_tick_log(&d);
    let scenario = root().join("scenarios/stiff-smart.toml");
    let grade = |extra: &[&str]| {
        let st = bin()
            .arg("validate-sim")
            .arg("--scenario")
            .arg(&scenario)
            .arg(&log)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        serde_json::from_slice::<serde_json::Value>(&st.stdout).unwrap()["logs"][0].clone()
    };
    let same = grade(&[]);
    let ls = softsmart_sim::LoadedScenario::load(&scenario).unwrap();
    assert_eq!(same["theta_rms_rad"].as_f64(), Some(0.0), "{same}");
    let noise = ls.scenario.capture.pressure_noise / softsmart_data::MPA_PER_PSI;
    let pm1 = same["pm1_rms_psi"].as_f64().unwrap();
    assert!(pm1 >= noise && pm1 < 1.15 * noise, "pm1 RMS {pm1} psi against the sensing noise {noise} psi");
    let det = same["detection_log_s"].as_f64().expect("SMART detects the plate");
    assert_eq!(same["detection_sim_s"].as_f64(), Some(det));
    let (ncap_log, ncap_sim) = (same["ncap_log"].as_f64().unwrap(), same["ncap_sim"].as_f64().unwrap());
    assert!((ncap_log - ncap_sim).abs() < 1e-3, "{ncap_log} {ncap_sim}");
    let mut stiff = ls.scenario.plant;
    stiff.model.identified.k *= 1.5;
    let plant = d.join("stiff.toml");
    std::fs::write(&plant, toml::to_string(&stiff).unwrap()).unwrap();
    let other = grade(&["--plant", plant.to_str().unwrap()]);
    assert!(other["theta_rms_rad"].as_f64().unwrap() > 0.01, "{other}");
    // A run with other settings (the rig's --settings; here the detector's threshold doubled): graded on them given
    // with --settings, its θ and its detection those of its simulation, and not on the scenario's.
    let mut other = ls.clone();
    let s = &mut other.scenario.settings;
    let th = softsmart_control::detector::DetectorState::threshold(
        &s.switching.detector,
        s.switching.tracking_to_compliance_tau,
    );
    *s = softsmart_study::chosen::with_detector(s, s.switching.detector, 2.0 * th);
    let other_log = robot_tick_log(&d, "other", &other, 0);
    let settings = d.join("other-settings.toml");
    std::fs::write(&settings, toml::to_string(&other.scenario.settings).unwrap()).unwrap();
    let grade_other = |extra: &[&str]| {
        let mut cmd = bin();
        let st = cmd.arg("validate-sim").arg("--scenario").arg(&scenario).arg(&other_log).arg("--json").args(extra);
        let st = st.output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        serde_json::from_slice::<serde_json::Value>(&st.stdout).unwrap()["logs"][0].clone()
    };
    let (on, off) = (grade_other(&["--settings", settings.to_str().unwrap()]), grade_other(&[]));
    assert_eq!(on["theta_rms_rad"].as_f64(), Some(0.0), "{on}");
    assert_eq!(on["detection_sim_s"], on["detection_log_s"], "{on}");
    assert!(off["detection_sim_s"] != off["detection_log_s"] && off["theta_rms_rad"].as_f64() > Some(0.0), "{off}");
    // Settings for the authors' logs, a trial the scenario has not, more folds than logs.
    for (extra, says) in [
        (vec!["--smart-settings", "s.toml"], "--smart-settings"),
        (vec!["--trial", "7"], "trial"),
        (vec!["--k-fold", "3"], "--k-fold 3"),
    ] {
        let st = bin().arg("validate-sim").arg("--scenario").arg(&scenario).arg(&log).args(&extra).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && !err.contains("panicked") && err.contains(says), "{extra:?}: {err}");
    }
    let st = bin().arg("validate-sim").arg(&log).args(["--trial", "1"]).output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains("--trial"));
    // The rig's settings without a rig's run to grade (an authors' log has --smart-settings and --smc-settings).
    let st = bin().arg("validate-sim").arg(&log).args(["--settings", settings.to_str().unwrap()]).output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains("--settings"));
    // A 2-DOF scenario is named as one, not as a TOML field the planar scenario does not know.
    let circle = root().join("scenarios/circle-smart.toml");
    let st = bin().arg("validate-sim").arg("--scenario").arg(&circle).arg(&log).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("a 2-DOF scenario") && !err.contains("unknown field"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `fit-regulator` on a lab's own rig logs: on the rig's tick log of `scenarios/stiff-smart.toml` (MCAP, and the
/// CSV beside it) it finds the scenario's regulator, fill 0.9 s and vent 0.4 s, and its delay of 15 ms as 15 ms
/// (README's figures), the same from both: the commands are logged at the controller's ticks, 10 ms apart, so 15
/// and 20 ms are one model, and the MCAP's nanosecond times once made it 20 (`regulator_fit::SAME_INSTANT_S`).
#[test]
fn fit_regulator_reads_the_rigs_tick_logs() {
    let d = tmp("rig-regulator");
    std::fs::create_dir_all(&d).unwrap();
    let mcap = rig_tick_log(&d);
    let mut fits = Vec::new();
    for log in [mcap.clone(), mcap.with_extension("csv")] {
        let st = bin().arg("fit-regulator").arg(&log).arg("--json").output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
        let f = &j["logs"][0]["fit"];
        let (fill, vent, delay) =
            (f["tau_fill"].as_f64().unwrap(), f["tau_vent"].as_f64().unwrap(), f["delay"].as_f64().unwrap());
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(near(fill, 0.9) && near(vent, 0.4) && near(delay, 0.015), "{log:?}: {f}");
        fits.push(f["rms_psi"].as_f64().unwrap());
    }
    // The same run's RMS from either file, but for the CSV's six decimals.
    assert!((fits[0] - fits[1]).abs() < 1e-6, "{fits:?}");
    let empty = d.join("empty.mcap");
    std::fs::write(&empty, b"\x89MCAP0\r\n").unwrap();
    let st = bin().arg("fit-regulator").arg(&empty).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("empty.mcap") && !err.contains("panicked"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `validate-sim --scenario S --fit-plant`: a lab's rig logs fit the simulator's plant. A robot whose regulator and
/// damping at speed are not the scenario's (fill 0.6 s, vent 0.55 s, delay 10 ms; d_fast 0.04 N·m·s/rad above
/// 0.5 rad/s, against 0.9 s, 0.4 s, 15 ms and 0.08 above 0.2) runs a scenario twice (trials 0 and 1, the rig's
/// nodes on a simulated clock, tick logs as CSV). The plant is fitted from the scenario's to the two logs, with two
/// folds, and its file graded with `--plant`.
///
/// - `stiff-smc.toml`: the SMC presses the plate until it is removed, and the arm springs back at speed. The fit
///   finds the robot's fill and vent (the grid's values exactly) and its 10-ms delay as 15 ms (a tick log's
///   pressures are those the controller read, up to a tick old), resolves the damping at speed (within a factor of 2
///   of the robot's: the logs pin a combination of d_fast and v_knee, not both), and simulates both logs within
///   2 mrad and a quarter of the scenario plant's θ RMS, out of sample too, the release overshoot within 2 mrad
///   (measured: 1.0–1.4 mrad of θ against 9.0, the overshoot within 0.3 mrad, d_fast 0.055).
/// - `stiff-smart.toml`: SMART holds the plate and never moves fast, so halving or doubling d_fast moves the cost by
///   less than the capture's θ noise: the damping is unresolved, the base's kept (0.08 above 0.2), and said so; the
///   regulator is still the robot's.
#[test]
fn validate_sim_fits_the_plant_to_a_rigs_logs() {
    let d = tmp("rig-fit-plant");
    std::fs::create_dir_all(&d).unwrap();
    let fit = |name: &str| {
        let scenario = root().join("scenarios").join(name);
        let mut robot = softsmart_sim::LoadedScenario::load(&scenario).unwrap();
        let p = &mut robot.scenario.plant;
        (p.fast_damping, p.damping_knee) = (0.04, 0.5);
        (p.regulator.tau_fill, p.regulator.tau_vent, p.regulator.delay) = (0.6, 0.55, 0.010);
        let logs: Vec<PathBuf> =
            (0..2).map(|t| robot_tick_log(&d, &format!("{name}-{t}"), &robot, t).with_extension("csv")).collect();
        let fitted = d.join(format!("{name}-fitted.toml"));
        let run = |extra: &[&str]| {
            let st =
                bin().arg("validate-sim").arg("--scenario").arg(&scenario).args(&logs).args(extra).output().unwrap();
            assert!(st.status.success(), "{name}: {}", String::from_utf8_lossy(&st.stderr));
            String::from_utf8(st.stdout).unwrap()
        };
        // The table for SMART's runs; the folds for the SMC's.
        let out = fitted.to_str().unwrap();
        let smc = name.contains("smc");
        let text = if smc { String::new() } else { run(&["--fit-plant", out]) };
        let folds: &[&str] = if smc { &["--k-fold", "2"] } else { &[] };
        let j: serde_json::Value =
            serde_json::from_str(&run(&[&["--fit-plant", out, "--json"], folds].concat())).unwrap();
        let plant: softsmart_sim::PlantParams = toml::from_str(&std::fs::read_to_string(&fitted).unwrap()).unwrap();
        let grade = |extra: &[&str]| -> Vec<serde_json::Value> {
            let j: serde_json::Value = serde_json::from_str(&run(&[&["--json"], extra].concat())).unwrap();
            j["logs"].as_array().unwrap().clone()
        };
        let (base, with_fit) = (grade(&[]), grade(&["--plant", fitted.to_str().unwrap()]));
        (text, j, plant, base, with_fit)
    };
    let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
    let rms = |l: &serde_json::Value| l["theta_rms_rad"].as_f64().unwrap();

    let (_, j, plant, base, with_fit) = fit("stiff-smc.toml");
    assert_eq!(j["all"]["damping"], "fitted", "{j}");
    let r = plant.regulator;
    assert!(near(r.tau_fill, 0.6) && near(r.tau_vent, 0.55) && near(r.delay, 0.015), "{j}");
    assert!(plant.fast_damping > 0.02 && plant.fast_damping < 0.08, "{j}");
    for (b, f) in base.iter().zip(&with_fit) {
        assert!(rms(f) < 0.002 && rms(f) < 0.25 * rms(b), "{} against {}: {j}", rms(f), rms(b));
        let (sim, log) = (f["mpo_sim_rad"].as_f64().unwrap(), f["mpo_log_rad"].as_f64().unwrap());
        assert!((sim - log).abs() < 0.002, "MPO {sim} against {log}");
    }
    for g in j["logs"].as_array().unwrap() {
        assert!(rms(&g["out_of_sample"]) < 0.002, "{j}");
    }

    // `simulate --plant`: the robot's plant in place of the scenario's gives the robot's first run, tick for tick;
    // a 2-DOF scenario refuses a planar plant.
    let mut robot =
        softsmart_sim::LoadedScenario::load(&root().join("scenarios/stiff-smc.toml")).unwrap().scenario.plant;
    (robot.fast_damping, robot.damping_knee) = (0.04, 0.5);
    (robot.regulator.tau_fill, robot.regulator.tau_vent, robot.regulator.delay) = (0.6, 0.55, 0.010);
    let robot_file = d.join("robot.toml");
    std::fs::write(&robot_file, toml::to_string(&robot).unwrap()).unwrap();
    let simulate = |scenario: &str, out: &str| {
        let (scenario, out) = (root().join("scenarios").join(scenario), d.join(out));
        bin()
            .arg("simulate")
            .arg(scenario)
            .arg("--plant")
            .arg(&robot_file)
            .arg("--no-plots")
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    assert!(simulate("stiff-smc.toml", "sim").status.success());
    let (sim, _) = softsmart_data::read_any_trace(&d.join("sim/trace.csv"), false).unwrap();
    let (log, _) = softsmart_data::read_any_trace(&d.join("stiff-smc.toml-0.csv"), false).unwrap();
    let mut matched = 0;
    for r in &log.rows {
        let s = sim.rows.iter().find(|s| (s.t - r.t).abs() < 1e-9).unwrap();
        // The tick log's CSV holds 9 decimals.
        assert!(
            (s.theta_measured - r.theta_measured).abs() < 1e-9,
            "t = {}: {} {}",
            r.t,
            s.theta_measured,
            r.theta_measured
        );
        matched += 1;
    }
    assert!(matched > 6000, "{matched} rows");
    let st = simulate("circle-smart.toml", "circle");
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("--plant") && err.contains("2-DOF"), "{err}");

    let (text, j, plant, ..) = fit("stiff-smart.toml");
    assert_eq!(j["all"]["damping"], "unresolved", "{text}");
    let rise = j["all"]["damping_rise_rad"].as_array().unwrap();
    let noise = j["all"]["theta_noise_rad"].as_f64().unwrap();
    assert!(rise.iter().any(|r| r.as_f64().unwrap().abs() < noise), "{text}");
    assert!(near(plant.fast_damping, 0.08) && near(plant.damping_knee, 0.2), "{text}");
    assert!(near(plant.regulator.tau_fill, 0.6) && near(plant.regulator.tau_vent, 0.55), "{text}");
    assert!(text.contains("the logs do not resolve the damping at speed"), "{text}");

    // `--runs`: the runs of both scenarios in one fit (a runs file, its paths relative to it). SMC's release
    // resolves the damping at speed, and the plant simulates the runs of both within 2 mrad.
    let runs = d.join("runs.toml");
    let scenario = |n: &str| root().join("scenarios").join(n).display().to_string();
    let text = format!(
        "[[run]]\nscenario = {:?}\nlog = \"stiff-smc.toml-0.csv\"\n\n[[run]]\nscenario = {:?}\nlog = \"stiff-smart.toml-1.csv\"\ntrial = 1\n",
        scenario("stiff-smc.toml"),
        scenario("stiff-smart.toml")
    );
    std::fs::write(&runs, text).unwrap();
    let both = d.join("both.toml");
    let validate = |extra: &[&std::ffi::OsStr]| {
        let st = bin().arg("validate-sim").arg("--runs").arg(&runs).arg("--json").args(extra).output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        serde_json::from_slice::<serde_json::Value>(&st.stdout).unwrap()
    };
    let j = validate(&["--fit-plant".as_ref(), both.as_os_str()]);
    assert_eq!(j["all"]["damping"], "fitted", "{j}");
    assert_eq!(j["all"]["regulators"].as_array().unwrap().len(), 2, "{j}");
    // An output that cannot be written is refused before the fit: its error, not that of the folds (9 of 2 logs)
    // the fit would have met first.
    let mut cmd = bin();
    cmd.arg("validate-sim").arg("--runs").arg(&runs).args(["--k-fold", "9", "--fit-plant"]);
    let st = cmd.arg(runs.join("plant.toml")).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("cannot write") && err.contains("runs.toml"), "{err}");
    let j = validate(&["--plant".as_ref(), both.as_os_str()]);
    let logs = j["logs"].as_array().unwrap();
    assert_eq!(logs.len(), 2);
    assert!(logs.iter().all(|l| rms(l) < 0.002), "{j}");
    assert!(logs[1]["file"].as_str().unwrap().ends_with("stiff-smart.toml-1.csv"), "{j}");
    // A runs file with an unknown field, with no run, naming a log that is not there or a trial its scenario has not,
    // is refused, naming what is wrong.
    for (bad, says) in [
        ("[[run]]\nscenario = \"s.toml\"\nlog = \"l.csv\"\nseed = 3\n", "seed"),
        ("run = []\n", "no [[run]]"),
        (&format!("[[run]]\nscenario = {:?}\nlog = \"missing.csv\"\n", scenario("stiff-smc.toml")), "missing.csv"),
        (
            &format!(
                "[[run]]\nscenario = {:?}\nlog = \"stiff-smc.toml-0.csv\"\ntrial = 7\n",
                scenario("stiff-smc.toml")
            ),
            "[[run]] 1",
        ),
    ] {
        std::fs::write(&runs, bad).unwrap();
        let st = bin().arg("validate-sim").arg("--runs").arg(&runs).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && err.contains(says) && !err.contains("panicked"), "{bad}: {err}");
    }
    let st = bin().arg("validate-sim").arg("--runs").arg(&runs).arg(d.join("stiff-smc.toml-0.csv")).output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains("--runs"));
    let _ = std::fs::remove_dir_all(&d);
}
