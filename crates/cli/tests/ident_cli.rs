//! `softsmart identify`, `validate` and `metrics`: on logs the tests make (the simulator's plant, synthetic
//! closed-loop logs; everywhere) and on the authors' logs (skipped, saying so, when absent).

use std::path::{Path, PathBuf};
use std::process::Command;

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::synthetic::{SyntheticRow, authors_log_text, contact_and_release};
use softsmart_model::{Identified, Model};
use softsmart_sim::PlantParams;
use softsmart_sim::excitation::{Excitation, open_loop_rows};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softsmart"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softsmart-ident-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Excitation trials made by the simulator's plant with a known k, d, α, written in the authors' format.
fn plant_trials(dir: &Path, n: u64, amplitude: f64) -> (Vec<PathBuf>, Identified) {
    let id = Identified { k: 0.49, d: 0.86, alpha: 1.26, ..Identified::default() };
    let plant = PlantParams {
        model: Model { identified: id, ..Model::default() },
        fast_damping: 0.86,
        ..PlantParams::default()
    };
    let files = (0..n)
        .map(|s| {
            let rows = open_loop_rows(&plant, &Excitation::eq20(amplitude, s), 69.0, 48.0, 2e-4, 0.0, s);
            let f = dir.join(format!("trial_{s}.txt"));
            std::fs::write(&f, authors_log_text(&rows, &plant.model.geometry, &plant.model.offset)).unwrap();
            f
        })
        .collect();
    (files, id)
}

/// Everywhere: identify recovers the plant's k, d, α from its logs, prefers the signed offset, writes a model
/// file the controllers read, and validate grades it on a trial it has not seen.
#[test]
fn identify_and_validate_on_logs_of_the_simulators_plant() {
    let d = tmp("plant");
    let (files, truth) = plant_trials(&d, 4, 2.5);
    let out = d.join("model.toml");
    // The plant is of the constant class: that class recovers it.
    let st = bin()
        .arg("identify")
        .args(&files[..3])
        .args(["--class", "constant", "--out"])
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["preferred_sign"], "signed (r_s = sign(theta) r)");
    assert_eq!(j["model_class"], "constant");
    let m: Model = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    for (got, want) in [(m.identified.k, truth.k), (m.identified.d, truth.d), (m.identified.alpha, truth.alpha)] {
        assert!((got - want).abs() < 0.01 * want, "{:?} vs {truth:?}", m.identified);
    }
    let v = bin().arg("validate").arg(&out).arg(&files[3]).arg("--json").output().unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let j: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
    let fit = j["trials"][0]["fit_percent"].as_f64().unwrap();
    assert!(fit > 95.0, "a new trial of the same plant is predicted: fit {fit} %");
    // One trial has no spread for the half-width: refused before fitting, naming the file, nothing written. The
    // authors' Δ is over its two halves, which a clean trial gives: that one is written.
    let one = d.join("one.toml");
    let st = bin().arg("identify").arg(&files[0]).args(["--class", "constant", "--out"]).arg(&one).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("trial_0.txt") && err.contains("at least two"), "{err}");
    assert!(!one.exists(), "nothing written on bad input");
    let st = bin()
        .arg("identify")
        .arg(&files[0])
        .args(["--class", "constant", "--bounds", "authors", "--out"])
        .arg(&one)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let m: Model = toml::from_str(&std::fs::read_to_string(&one).unwrap()).unwrap();
    assert!(m.identified.k_bound > 0.0 && (m.identified.k - truth.k).abs() < 0.02 * truth.k, "{:?}", m.identified);
    // Two copies of one trial: the half-widths are 0. The model is written (it is what the trials say), with a
    // warning for each parameter on stderr and in the file's header; the study's box then refuses it.
    let copy = d.join("trial_0-copy.txt");
    std::fs::copy(&files[0], &copy).unwrap();
    let twice = d.join("twice.toml");
    let st = bin()
        .arg("identify")
        .arg(&files[0])
        .arg(&copy)
        .args(["--class", "constant", "--out"])
        .arg(&twice)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    for p in ["k", "d", "alpha"] {
        assert!(err.contains(&format!("warning: the bound of {p} is 0: the 2 trials gave the same {p}")), "{err}");
    }
    let text = std::fs::read_to_string(&twice).unwrap();
    assert_eq!(text.matches("# Warning: the bound of").count(), 3, "{text}");
    // Two distinct trials: nothing to warn of.
    let two = d.join("two.toml");
    let st = bin().arg("identify").args(&files[..2]).args(["--class", "constant", "--out"]).arg(&two).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success() && !err.contains("warning"), "{err}");
    let st = bin()
        .args(["study", "detection", "--trials", "1", "--model"])
        .arg(&twice)
        .arg("--out")
        .arg(d.join("s"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("model.k_bound = 0") && err.contains("copies of one trial"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Everywhere: `identify --geometry` fits another robot (0.25 m, 0.5 kg) with its own geometry, from a file of the
/// geometry's fields or from a model file's `[geometry]`, and writes it into the model file; a geometry with a
/// wrong field, an unknown one, or a triangle too large for the length is refused naming the file, nothing written.
#[test]
fn identify_takes_the_robots_geometry() {
    let d = tmp("geometry");
    let geometry = softsmart_model::Geometry { mass: 0.5, length: 0.25, ..Default::default() };
    let plant = PlantParams {
        model: Model {
            identified: Identified { k: 0.49, d: 0.86, alpha: 1.26, ..Identified::default() },
            geometry,
            ..Model::default()
        },
        fast_damping: 0.86,
        ..PlantParams::default()
    };
    let files: Vec<PathBuf> = (0..2)
        .map(|s| {
            let rows = open_loop_rows(&plant, &Excitation::eq20(2.5, s), 69.0, 48.0, 0.0, 0.0, s);
            let f = d.join(format!("robot_{s}.txt"));
            std::fs::write(&f, authors_log_text(&rows, &geometry, &plant.model.offset)).unwrap();
            f
        })
        .collect();
    let fields = d.join("robot.toml");
    std::fs::write(&fields, "mass = 0.5\nlength = 0.25\n").unwrap();
    let model_file = d.join("robot-model.toml");
    std::fs::write(&model_file, toml::to_string(&plant.model).unwrap()).unwrap();
    for g in [&fields, &model_file] {
        let out = d.join("model.toml");
        let st = bin()
            .arg("identify")
            .args(&files)
            .args(["--class", "constant", "--geometry"])
            .arg(g)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let m: Model = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(m.geometry, geometry);
        assert!((m.identified.k - 0.49).abs() < 0.005 * 0.49, "{:?}", m.identified);
        std::fs::remove_file(&out).unwrap();
    }
    for (text, want) in [
        ("mass = -0.5\n", "geometry.mass"),
        ("length = 0.25\nheight = 1.0\n", "unknown field `height`"),
        ("length = 0.05\n", "geometry.l_tri"),
    ] {
        let bad = d.join("bad.toml");
        std::fs::write(&bad, text).unwrap();
        let out = d.join("never.toml");
        let st =
            bin().arg("identify").args(&files).args(["--geometry"]).arg(&bad).arg("--out").arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && err.contains("bad.toml") && err.contains(want), "{text}: {err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Everywhere: planar identification from the rig's own tick logs, made without a robot. Each trial of the
/// multisine scenario (`scenarios/excitation-multisine.toml`, the open-loop excitation `softsmart rig controller`
/// runs) is run by `softsmart rig demo --simulated-clock --trial N`: the rig's nodes on a simulated clock, the
/// controller node's ticks written by the rig's tick log as `--mcap` writes it on the robot; `identify` reads the
/// MCAP logs the demo names, ψ and the three measured pressures beside θ, and recovers the arm, 20–40 % off the
/// nominal, to 1.5 % on k, d, α (0.4, 0.8 and 0.6 % when written); `validate` reads them too, and a model from two
/// of them predicts the third. The CSV tick log (no ψ, no p2, p3) is no identification log, and is refused. A trial
/// the scenario has not is refused, naming the scenario, as is `--trial` without `--simulated-clock`.
#[test]
fn identify_recovers_the_arm_from_the_rigs_tick_logs() {
    let d = tmp("rig-logs");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/excitation-multisine.toml");
    let ls = softsmart_sim::LoadedScenario::load(&scenario).unwrap();
    let (want, start) = (ls.scenario.plant.model.identified, Model::default().identified);
    assert_eq!(ls.scenario.plant.fast_damping, want.d, "a constant damping: the fitted class holds the plant");
    for (a, b) in [(want.k, start.k), (want.d, start.d), (want.alpha, start.alpha)] {
        assert!((a / b - 1.0).abs() > 0.2, "{a} against the start's {b}");
    }
    let demo = |trial: u32| {
        let mut c = bin();
        c.args(["rig", "demo", "--simulated-clock", "--seconds", "3600", "--json", "--scenario"]).arg(&scenario);
        c.args(["--trial", &trial.to_string()]).output().unwrap()
    };
    let logs: Vec<(PathBuf, PathBuf)> = (0..ls.scenario.trials)
        .map(|i| {
            let st = demo(i);
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
            // Each demo's logs are copied here, named by the trial, as a lab keeps its runs.
            let (csv, mcap) = (d.join(format!("trial_{i}.csv")), d.join(format!("trial_{i}.mcap")));
            std::fs::copy(j["log"].as_str().unwrap(), &csv).unwrap();
            std::fs::copy(j["mcap"].as_str().unwrap(), &mcap).unwrap();
            (csv, mcap)
        })
        .collect();
    let st = demo(ls.scenario.trials);
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("excitation-multisine.toml") && err.contains("has 3 trials"), "{err}");
    let st = bin().args(["rig", "demo", "--trial", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("--simulated-clock"), "{err}");
    let out = d.join("model.toml");
    let mcaps: Vec<&PathBuf> = logs.iter().map(|l| &l.1).collect();
    let st = bin().args(["identify", "--class", "constant", "--json", "--out"]).arg(&out).args(&mcaps).output();
    let st = st.unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let m: Model = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let got = m.identified;
    for (g, w, name) in [(got.k, want.k, "k"), (got.d, want.d, "d"), (got.alpha, want.alpha, "alpha")] {
        assert!((g / w - 1.0).abs() < 0.015, "{name}: {g} against {w}");
    }
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["report"]["per_trial"].as_array().unwrap().len(), 3);
    // README quotes this fit.
    let fits: Vec<String> = j["report"]["pooled"]["fit_percent"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| format!("{:.1}", f.as_f64().unwrap()))
        .collect();
    assert!(fits.iter().all(|f| *f == fits[0]), "{fits:?}");
    let quoted = format!(
        "give k {:.4}, d {:.4}, α {:.4} (fit {} % on each trial; `crates/cli/tests/ident_cli.rs`",
        got.k, got.d, got.alpha, fits[0]
    );
    assert!(readme_words().contains(&quoted), "README should read: {quoted}");
    // `validate` reads the same logs: a model identified from the first two predicts the third, held out.
    let two = d.join("two.toml");
    let st = bin().args(["identify", "--class", "constant", "--out"]).arg(&two).args(&mcaps[..2]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let st = bin().args(["validate", "--json"]).arg(&two).arg(mcaps[2]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let held_out = &v["trials"][0];
    assert!(held_out["file"].as_str().unwrap().ends_with("trial_2.mcap"), "{v}");
    // The same plant, a multisine of its own: the fit is that of the three fitted together (99.5 %) within 0.5.
    assert!(held_out["fit_percent"].as_f64().unwrap() > 99.0, "{v}");
    assert!(held_out["fk_error_extended"].is_null(), "no top plate in a tick log: {v}");
    // The CSV log of the same run has no ψ and no p2, p3: refused, naming the file, with nothing written.
    let bad = d.join("bad.toml");
    let st = bin().args(["identify", "--out"]).arg(&bad).arg(&logs[0].0).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        !st.status.success() && err.contains("trial_0.csv: a trace or CSV tick log holds no ψ") && !bad.exists(),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn identify_writes_a_model_that_validate_and_the_controllers_read() {
    let Some(data) = authors_data_or_skip("identify_writes_a_model_that_validate_and_the_controllers_read") else {
        return;
    };
    let data = || data.clone();
    let out = std::env::temp_dir().join(format!("softsmart-ident-{}.toml", std::process::id()));
    let trials: Vec<PathBuf> = (1..=6).map(|n| data().join(format!("sysid/trial_{n}.txt"))).collect();
    let st = bin().arg("identify").args(&trials).args(["--class", "constant", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let stdout = String::from_utf8_lossy(&st.stdout);
    assert!(stdout.contains("preferred: signed"), "the data prefer r_s = sign(θ)·r: {stdout}");
    // The model file is a softsmart_model::Model: the controllers' settings take it as their `[model]`.
    let text = std::fs::read_to_string(&out).unwrap();
    let m: softsmart_model::Model = toml::from_str(&text).unwrap();
    m.validate().unwrap();
    assert!(
        m.identified.k > 0.1 && m.identified.k < 2.0 && m.identified.alpha > 0.5 && m.identified.alpha < 5.0,
        "{m:?}"
    );
    assert_eq!(m.identified.bound_kind, softsmart_model::BoundKind::HalfWidth95);
    let settings = format!(
        "[model]\n{}",
        text.lines()
            .filter(|l| !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n")
            .replace("[geometry]", "[model.geometry]")
            .replace("[identified", "[model.identified")
            .replace("[offset]", "[model.offset]")
            .replace("[terms]", "[model.terms]")
    );
    let s: softsmart_control::Settings = toml::from_str(&settings).unwrap();
    assert_eq!(s.model, m);

    let v = bin()
        .arg("validate")
        .arg(&out)
        .arg(data().join("sysid/trial_7.txt"))
        .arg(data().join("sysid/trial_8.txt"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let j: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
    let t = j["trials"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    for x in t {
        for k in ["file", "fit_percent", "rmse_rad", "fk_error_extended", "fk_error_pcc"] {
            assert!(x.get(k).is_some(), "{k}");
        }
        // The extended model's forward kinematics beats PCC's (the paper's Fig. 3).
        assert!(x["fk_error_extended"].as_f64().unwrap() < x["fk_error_pcc"].as_f64().unwrap());
        assert!(x["fit_percent"].as_f64().unwrap().is_finite());
    }
    let _ = std::fs::remove_file(&out);
}

/// Issue 12: identified on trials 1–6 and validated on 7–9 (the `identify` check's split), the default class
/// predicts the trials it has not seen better than the constant class does, trial by trial (on the shared trials
/// 71–77 % against 32–48 %).
#[test]
fn the_default_class_predicts_unseen_trials_better_than_the_constant_one() {
    let Some(data) = authors_data_or_skip("the_default_class_predicts_unseen_trials_better_than_the_constant_one")
    else {
        return;
    };
    let fit = |class: Option<&str>| -> Vec<f64> {
        let out = std::env::temp_dir().join(format!(
            "softsmart-class-{}-{}.toml",
            class.unwrap_or("default"),
            std::process::id()
        ));
        let mut c = bin();
        c.arg("identify").args((1..=6).map(|n| data.join(format!("sysid/trial_{n}.txt")))).arg("--out").arg(&out);
        if let Some(class) = class {
            c.args(["--class", class]);
        }
        let st = c.output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let v = bin()
            .arg("validate")
            .arg(&out)
            .args((7..=9).map(|n| data.join(format!("sysid/trial_{n}.txt"))))
            .arg("--json")
            .output()
            .unwrap();
        assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
        let _ = std::fs::remove_file(&out);
        let j: serde_json::Value = serde_json::from_slice(&v.stdout).unwrap();
        j["trials"].as_array().unwrap().iter().map(|t| t["fit_percent"].as_f64().unwrap()).collect()
    };
    let (default, constant) = (fit(None), fit(Some("constant")));
    for (i, (a, b)) in default.iter().zip(&constant).enumerate() {
        assert!(a > b && *a >= 70.0, "trial {}: default class {a:.1} %, constant {b:.1} %", i + 7);
    }
}

/// Everywhere, on a synthetic closed-loop log: metrics reads it, refuses a garbage row naming file and line,
/// skips it with --skip-malformed, and refuses an open-loop log.
#[test]
fn metrics_json_and_errors() {
    let d = tmp("metrics");
    let log = d.join("contact.txt");
    let text = authors_log_text(&contact_and_release(), &Default::default(), &Default::default());
    std::fs::write(&log, &text).unwrap();
    let st = bin().arg("metrics").arg(&log).arg("--json").output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let m = &j["logs"][0]["metrics"];
    assert!((m["mpo_rad"].as_f64().unwrap() - 0.1).abs() < 1e-6, "{m}");
    let bad = d.join("bad.txt");
    let mut lines: Vec<&str> = text.lines().collect();
    lines.insert(40, "1|2|oops|");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let st = bin().arg("metrics").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains(&format!("{}:41", bad.display())), "{err}");
    let st = bin().arg("metrics").arg(&bad).arg("--skip-malformed").output().unwrap();
    assert!(st.status.success() && String::from_utf8_lossy(&st.stderr).contains("skipped"));
    let open: Vec<SyntheticRow> =
        contact_and_release().into_iter().map(|r| SyntheticRow { closed: None, ..r }).collect();
    let open_log = d.join("open.txt");
    std::fs::write(&open_log, authors_log_text(&open, &Default::default(), &Default::default())).unwrap();
    let st = bin().arg("metrics").arg(&open_log).output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains("open-loop"));
    // validate-sim names the log once, whatever fails: an open-loop log, and a closed-loop one that spans more than
    // the simulator's hour (a gap of 10^6 s in its clock).
    let gap: Vec<SyntheticRow> = contact_and_release()
        .into_iter()
        .map(|r| SyntheticRow { t: if r.t >= 5.0 { r.t + 1e6 } else { r.t }, ..r })
        .collect();
    let gap_log = d.join("gap.txt");
    std::fs::write(&gap_log, authors_log_text(&gap, &Default::default(), &Default::default())).unwrap();
    for (f, cause) in [(&open_log, "open-loop"), (&gap_log, "duration")] {
        let st = bin().arg("validate-sim").arg(f).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        let name = f.display().to_string();
        assert!(!st.status.success() && err.contains(cause) && err.matches(&name).count() == 1, "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// On the authors' log: the SMC's release overshoot (the paper's table).
#[test]
fn metrics_on_the_authors_log() {
    let Some(data) = authors_data_or_skip("metrics_on_the_authors_log") else { return };
    let st = bin().arg("metrics").arg(data.join("0531/smc_contact/trial_1.txt")).arg("--json").output().unwrap();
    assert!(st.status.success());
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let m = &j["logs"][0]["metrics"];
    assert!((m["mpo_rad"].as_f64().unwrap() - 0.165).abs() < 0.01, "{m}");
}

/// Writes `file` with a garbage row inserted as line 41, and returns its path.
fn with_garbage_row(src: &Path, dst: &Path) -> PathBuf {
    let text = std::fs::read_to_string(src).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.insert(40, "1|2|oops|");
    std::fs::write(dst, lines.join("\n")).unwrap();
    dst.to_path_buf()
}

/// Everywhere (issue 12, item 5): every command that reads logs stops at a malformed row naming file and line,
/// and with --skip-malformed skips it, says so, and counts it in its JSON.
#[test]
fn skip_malformed_works_everywhere_and_is_counted() {
    let d = tmp("skip");
    let (files, _) = plant_trials(&d, 3, 2.5);
    let bad = with_garbage_row(&files[0], &d.join("bad_open.txt"));
    let model = d.join("model.toml");
    let identify = |skip: bool| {
        let mut c = bin();
        c.arg("identify").arg(&bad).args(&files[1..]).arg("--out").arg(&model).arg("--json");
        if skip {
            c.arg("--skip-malformed");
        }
        c.output().unwrap()
    };
    let st = identify(false);
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains(&format!("{}:41", bad.display())), "{err}");
    let st = identify(true);
    assert!(st.status.success() && String::from_utf8_lossy(&st.stderr).contains("skipped"));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["skipped_rows"], serde_json::json!([1, 0, 0]));
    let st = bin()
        .arg("validate")
        .arg(&model)
        .arg(&bad)
        .arg(&files[1])
        .args(["--json", "--skip-malformed"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["skipped_rows"], serde_json::json!([1, 0]));
    assert!(!bin().arg("validate").arg(&model).arg(&bad).output().unwrap().status.success());
    // Closed-loop: metrics, replay and validate-sim.
    let log = d.join("nssmc_contact_trial.txt");
    std::fs::write(&log, authors_log_text(&contact_and_release(), &Default::default(), &Default::default())).unwrap();
    let bad = with_garbage_row(&log, &d.join("bad_closed.txt"));
    let st = bin().arg("metrics").arg(&bad).args(["--json", "--skip-malformed"]).output().unwrap();
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["logs"][0]["skipped_rows"], 1);
    let out = d.join("replay");
    let st = bin()
        .arg("replay")
        .arg(&bad)
        .args(["--controller", "smart", "--skip-malformed", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["skipped_rows"], 1);
    assert!(
        !bin()
            .arg("replay")
            .arg(&bad)
            .args(["--controller", "smart", "--out"])
            .arg(&out)
            .output()
            .unwrap()
            .status
            .success()
    );
    let st = bin().arg("validate-sim").arg(&bad).args(["--json", "--skip-malformed"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(j["skipped_rows"], serde_json::json!([1]));
    let st = bin().arg("validate-sim").arg(&bad).arg("--json").output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains(":41"));
    let _ = std::fs::remove_dir_all(&d);
}

/// README with its words separated by single spaces (so a quoted figure may wrap).
fn readme_words() -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).unwrap();
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The identification protocol of the segment end to end: `softsmart simulate` runs every trial of the excitation
/// scenario (`scenarios/excitation-segment.toml`, the open-loop multisines the rig's controller runs) through the
/// rig's own nodes, and the traces are the logs `identify --dof 2` reads. Returns them and the simulated plant.
fn excitation_traces(dir: &Path) -> (Vec<PathBuf>, softsmart_sim::segment_plant::SegmentPlant) {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/excitation-segment.toml");
    let l = softsmart_sim::segment_run::load_if_segment(&scenario).unwrap().expect("a 2-DOF scenario");
    assert_eq!(l.scenario.controller, softsmart_sim::Drive::OpenLoop);
    let files = (0..l.scenario.trials)
        .map(|i| {
            let out = dir.join(format!("excitation_{i}"));
            let mut cmd = bin();
            cmd.arg("simulate").arg(&scenario).args(["--no-plots", "--trial", &i.to_string(), "--out"]).arg(&out);
            let st = cmd.output().unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            out.join("trace.csv")
        })
        .collect();
    (files, l.scenario.plant)
}

/// Everywhere: `identify --dof 2` recovers a segment 20–40 % off the nominal from the three traces of the
/// excitation scenario (to 3 %; the capture's 8-ms latency, which delays the measured pose against the pressures,
/// biases d up by 1.5 %), writes a model file whose bounds are the per-trial spread, and `simulate --model` runs a
/// 2-DOF scenario on it. Bad input (one log, a log without a column) is refused, naming the file and the field, and
/// writes nothing.
#[test]
fn identify_dof_2_recovers_the_segment_from_its_logs() {
    let d = tmp("segment");
    let (files, truth) = excitation_traces(&d);
    let want = truth.model.identified;
    // The scenario's plant holds the model class (a constant damping) and differs from the fit's start.
    assert_eq!(truth.fast_damping, want.d);
    let start = Model::default().identified;
    for (a, b) in [(want.k, start.k), (want.d, start.d), (want.alpha, start.alpha)] {
        assert!((a / b - 1.0).abs() > 0.2, "{a} against the start's {b}");
    }
    let out = d.join("model.toml");
    let st = bin().args(["identify", "--dof", "2", "--json", "--out"]).arg(&out).args(&files).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let m: Model = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    for (got, want, name) in
        [(m.identified.k, want.k, "k"), (m.identified.d, want.d, "d"), (m.identified.alpha, want.alpha, "alpha")]
    {
        assert!((got / want - 1.0).abs() < 0.03, "{name}: {got} against {want}");
        assert_eq!(j["pooled"][name].as_f64().unwrap(), got, "{name}: the JSON and the model file agree");
    }
    // README quotes this fit.
    let fits: Vec<String> = j["pooled"]["fit_percent"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            format!("fit {:.1} % (θx) and {:.1} % (θy) on each trial", f[0].as_f64().unwrap(), f[1].as_f64().unwrap())
        })
        .collect();
    assert!(fits.iter().all(|f| *f == fits[0]), "{fits:?}");
    let quoted = format!(
        "this finds k {:.4}, d {:.4}, α {:.4}, {}: d comes out {:.1} % high",
        m.identified.k,
        m.identified.d,
        m.identified.alpha,
        fits[0],
        100.0 * (m.identified.d / want.d - 1.0)
    );
    assert!(readme_words().contains(&quoted), "README should read: {quoted}");
    // The bounds are the per-trial half-widths: positive, and small beside the values for trials of one plant.
    let b = m.identified;
    assert!([b.k_bound / b.k, b.d_bound / b.d, b.alpha_bound / b.alpha].iter().all(|&r| r > 0.0 && r < 0.1), "{b:?}");
    assert_eq!(j["per_trial"].as_array().unwrap().len(), 3);
    // The file carries the per-trial fits' spread, what `study --dof 2 --plants trials` draws from.
    let per: Vec<[f64; 3]> = j["per_trial"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| ["k", "d", "alpha"].map(|p| t[p].as_f64().unwrap()))
        .collect();
    let spread = softsmart_model::TrialSpread::of(&per).unwrap();
    let got = b.trial_spread.expect("identify --dof 2 writes the spread");
    assert!(got.trials == 3 && (0..3).all(|i| (got.log_mean[i] - spread.log_mean[i]).abs() < 1e-12), "{got:?}");
    let sim = d.join("sim");
    // The circle on the identified plant (its k, d, α; the scenario's speed-dependent damping kept), controlled
    // on the model file: tracked within the 1° target, with no false detection.
    let circle = d.join("circle.toml");
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/circle-smart.toml"));
    let plant = format!("\n[plant.model.identified]\nk = {}\nd = {}\nalpha = {}\n", want.k, want.d, want.alpha);
    std::fs::write(&circle, text.unwrap() + &plant).unwrap();
    let st =
        bin().arg("simulate").arg(circle).arg("--model").arg(&out).args(["--no-plots", "--out"]).arg(&sim).output();
    let st = st.unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let metrics: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert!(metrics["rmse_rad"].as_f64().unwrap() < 1f64.to_radians(), "{metrics}");
    assert_eq!(metrics["false_detections"], 0, "{metrics}");
    // `validate` on that circle, a closed-loop log the fit never saw, on a plant whose damping falls with speed:
    // the identified model predicts both angles above 90 % (95.5 %, 96.8 % when written); the paper's k, d, α on
    // the same geometry, the fit's start, below 70 % (61 %, 66 %).
    let paper = d.join("paper.toml");
    std::fs::write(&paper, toml::to_string(&Model { identified: Model::default().identified, ..m }).unwrap()).unwrap();
    let fits = |model: &Path| -> [f64; 2] {
        let st = bin().arg("validate").arg(model).arg(sim.join("trace.csv")).arg("--json").output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
        [0, 1].map(|c| v["logs"][0]["fit_percent"][c].as_f64().unwrap())
    };
    let (ours, theirs) = (fits(&out), fits(&paper));
    assert!(ours.iter().all(|&f| f > 90.0) && theirs.iter().all(|&f| f < 70.0), "{ours:?} against {theirs:?}");
    let quoted = format!(
        "with fits of {:.1} % (θx) and {:.1} % (θy), where the paper's k, d, α on the same geometry give {:.0} % and {:.0} %",
        ours[0], ours[1], theirs[0], theirs[1]
    );
    assert!(readme_words().contains(&quoted), "README should read: {quoted}");

    // Bad input: one log (no spread for the bounds), and a log without theta_y.
    let bad = d.join("bad.csv");
    std::fs::write(&bad, "t,theta_x,p1,p2,p3\n0,0,0,0,0\n").unwrap();
    for (args, want) in [(vec![files[0].clone()], "at least two"), (vec![files[0].clone(), bad.clone()], "(theta_y)")] {
        let o = d.join("refused.toml");
        let st = bin().args(["identify", "--dof", "2", "--out"]).arg(&o).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && err.contains(want), "{err}");
        assert!(!o.exists(), "nothing written on bad input");
    }
    let st = bin().arg("validate").arg(&out).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("(theta_y)") && err.contains("bad.csv"), "{err}");
}
