//! `softsmart study detection|merge`: shards merged equal the unsharded run, and bad input is refused with the
//! reason, writing nothing.

use std::path::PathBuf;
use std::process::Command;

fn study(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_softsmart")).arg("study").args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softsmart-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// With the paper's rule at a threshold of 5 N·m (|τ̂| ≥ 5 N·m, far beyond these contacts) SMART detects none: the study
/// writes the scenario file of each contact trial it missed (at most `missed::MOST`), which `simulate` runs, finding
/// no detection either; the merge of two shards writes the same files, byte for byte, and a shard writes none.
#[test]
fn the_trials_smart_missed_are_written_as_scenarios() {
    let d = tmp("missed");
    std::fs::create_dir_all(&d).unwrap();
    let p = |s: &str| d.join(s).display().to_string();
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let deaf = "[switching]\ntracking_to_compliance_tau = 5.0\n\n[switching.detector]\nkind = \"threshold\"\n";
    std::fs::write(d.join("paper.toml"), deaf).unwrap();
    let run = |shard: &str, out: &str| {
        let args = ["detection", "--trials", "12", "--seed", "3", "--shard", shard, "--settings", &p("paper.toml")];
        ok(study(&[&args[..], &["--out", &p(out)]].concat()));
    };
    run("1/1", "all");
    run("1/2", "s1");
    run("2/2", "s2");
    ok(study(&["merge", &p("s1"), &p("s2"), "--out", &p("merged")]));
    let files = |s: &str| -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = std::fs::read_dir(d.join(s))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|f| f.file_name().unwrap().to_str().unwrap().starts_with("trial-"))
            .map(|f| (f.file_name().unwrap().to_str().unwrap().to_string(), std::fs::read_to_string(&f).unwrap()))
            .collect();
        v.sort();
        v
    };
    let all = files("all");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("all").join("study.json")).unwrap()).unwrap();
    let contacts = json["smart"]["contact_trials"].as_u64().unwrap() as usize;
    assert_eq!(json["smart"]["detected"], 0, "a 5-N·m threshold detects none: {}", json["smart"]);
    assert!(contacts > 0 && all.len() == contacts.min(softsmart_study::missed::MOST), "{contacts}: {all:?}");
    assert!(all.iter().all(|(name, _)| name.ends_with("-undetected.toml")), "{all:?}");
    assert_eq!(files("merged"), all);
    assert!(files("s1").is_empty() && files("s2").is_empty());
    let sim = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .args(["simulate", &p(&format!("all/{}", all[0].0)), "--no-plots", "--out", &p("sim")])
        .output()
        .unwrap();
    ok(sim);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("sim").join("metrics.json")).unwrap()).unwrap();
    assert!(m["detection_latency_s"].is_null() && m["peak_contact_force_n"].as_f64() > Some(0.0), "{m}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn shards_merge_into_the_unsharded_study() {
    let d = tmp("merge");
    let p = |s: &str| d.join(s).display().to_string();
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    ok(study(&["detection", "--trials", "30", "--seed", "3", "--out", &p("all")]));
    for i in 1..=3 {
        ok(study(&[
            "detection",
            "--trials",
            "30",
            "--seed",
            "3",
            "--shard",
            &format!("{i}/3"),
            "--out",
            &p(&format!("s{i}")),
        ]));
    }
    ok(study(&["merge", &p("s1"), &p("s2"), &p("s3"), "--out", &p("merged")]));
    let read = |s: &str| -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(s).join("study.json")).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("shard");
        v
    };
    assert_eq!(read("all"), read("merged"));
    let all = read("all");
    for k in ["trials", "seed", "detectors", "default"] {
        assert!(all.get(k).is_some(), "{k}");
    }
    let op = &all["detectors"][0]["operating_points"][0];
    for k in [
        "threshold_nm",
        "contact_trials",
        "detected",
        "latency_s",
        "free_trials",
        "false_detections",
        "false_detections_per_hour",
        "peak_force_n",
    ] {
        assert!(op.get(k).is_some(), "{k}: {op}");
    }
    for f in ["roc.png", "latency.png", "peak-force.png", "trials.json"] {
        assert!(d.join("all").join(f).exists(), "{f}");
    }
    // The merged study draws the same figures from its shards' trials (no trials.json: that is a shard's).
    for f in ["roc.png", "latency.png", "peak-force.png"] {
        assert!(d.join("merged").join(f).exists(), "{f}");
    }
    // The chosen point's settings: written by the whole study and by the merge, the same bytes, and loadable as any
    // settings file; a shard, whose point is that of its trials alone, writes none.
    let settings = |s: &str| std::fs::read_to_string(d.join(s).join("settings.toml"));
    assert_eq!(settings("all").unwrap(), settings("merged").unwrap());
    assert!((1..=3).all(|i| !d.join(format!("s{i}")).join("settings.toml").exists()));
    let chosen = softsmart_sim::scenario::load_settings(&d.join("all").join("settings.toml")).unwrap();
    let th = softsmart_control::detector::DetectorState::threshold(
        &chosen.switching.detector,
        chosen.switching.tracking_to_compliance_tau,
    );
    assert_eq!(th, all["default"]["threshold_nm"].as_f64().unwrap());
    // Shards of another seed do not merge; a shard missing is said.
    ok(study(&["detection", "--trials", "30", "--seed", "4", "--shard", "3/3", "--out", &p("other")]));
    let e = study(&["merge", &p("s1"), &p("s2"), &p("other"), "--out", &p("bad")]);
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("another study"));
    let e = study(&["merge", &p("s1"), &p("s2"), "--out", &p("bad")]);
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("in no shard"));
    // A shard's records changed after the study wrote them (one latency edited) are refused, naming the file.
    let trials = d.join("s2/trials.json");
    let text = std::fs::read_to_string(&trials).unwrap();
    let at = text.find("\"watched_s\":").unwrap() + "\"watched_s\":".len();
    let edited = format!("{}99.5{}", &text[..at], &text[at + text[at..].find(',').unwrap()..]);
    assert_ne!(edited, text);
    std::fs::write(&trials, edited).unwrap();
    let e = study(&["merge", &p("s1"), &p("s2"), &p("s3"), "--out", &p("bad")]);
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success() && err.contains("s2/trials.json") && err.contains("SHA-256"), "{err}");
    assert!(!d.join("bad").exists(), "nothing written on error");
    let _ = std::fs::remove_dir_all(&d);
}

/// A one-trial study, a lab's first try, writes every file. None of its operating points has both a p90 latency and a
/// false-detection rate to plot, and the ROC plot's logarithmic axis is then drawn empty. It was a range of no
/// decade, over which plotters grew its list of ticks until memory ran out; the run is held to 4 GB so that such a
/// regression fails at once instead of taking the machine's memory.
#[test]
fn a_one_trial_study_writes_every_file() {
    let d = tmp("one-trial");
    let bin = env!("CARGO_BIN_EXE_softsmart");
    let o = Command::new("sh")
        .args(["-c", "ulimit -v 4000000 && exec \"$0\" study detection --trials 1 --seed 1 --out \"$1\"", bin])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{:?}: {}", o.status, String::from_utf8_lossy(&o.stderr));
    for f in ["study.json", "trials.json", "settings.toml", "roc.png", "latency.png", "peak-force.png"] {
        assert!(d.join(f).exists(), "{f}");
    }
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("study.json")).unwrap()).unwrap();
    assert_eq!((j["trials"].as_u64(), j["default"]["contact_trials"].as_u64()), (Some(1), Some(1)));
    // One trial has one free-motion peak at most, too few for a tail: its settings say so rather than quote one.
    let text = std::fs::read_to_string(d.join("settings.toml")).unwrap();
    assert!(text.lines().any(|l| l.starts_with("# Its margin:") && !l.contains("expects")), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_shards_and_models_are_refused() {
    let d = tmp("bad");
    for shard in ["0/4", "5/4", "x"] {
        let o = study(&["detection", "--trials", "8", "--shard", shard, "--out", &d.display().to_string()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("--shard") && !err.contains("panicked"), "{shard}: {err}");
    }
    let model = d.with_extension("toml");
    std::fs::write(
        &model,
        "[identified]\nk = 0.5\nd = 0.9\nalpha = 1.3\nk_bound = 0.0\nd_bound = 0.1\nalpha_bound = 0.1\n",
    )
    .unwrap();
    let o = study(&[
        "detection",
        "--trials",
        "8",
        "--model",
        &model.display().to_string(),
        "--out",
        &d.display().to_string(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("k_bound"), "{err}");
    assert!(!d.exists(), "nothing written on error");
    // Plants drawn like the trials need the trials' spread, which a hand-written model file has not; a way of
    // drawing that is neither is refused by the parser.
    std::fs::write(
        &model,
        "[identified]\nk = 0.5\nd = 0.9\nalpha = 1.3\nk_bound = 0.1\nd_bound = 0.1\nalpha_bound = 0.1\n",
    )
    .unwrap();
    let (m, out) = (model.display().to_string(), d.display().to_string());
    let o = study(&["detection", "--trials", "8", "--model", &m, "--plants", "trials", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(&m) && err.contains("trial_spread"), "{err}");
    let o = study(&["detection", "--trials", "8", "--plants", "sideways", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && err.contains("--plants") && err.contains("bounds or trials"), "{err}");
    assert!(!d.exists(), "nothing written on error");
    let _ = std::fs::remove_file(&model);
}

/// `--plants trials` on the default model file (the shared trials' spread, compiled in): the spec says so, its
/// plants are drawn from the spread, and the tuner's file names the option and the settings it started from, whose
/// trials' discount it keeps.
#[test]
fn the_study_and_the_tuner_draw_plants_like_the_trials() {
    let d = tmp("plants");
    let out = d.join("s").display().to_string();
    let o = study(&["detection", "--trials", "6", "--seed", "2", "--plants", "trials", "--out", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trials: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s/trials.json")).unwrap()).unwrap();
    let spec: softsmart_study::StudySpec = serde_json::from_value(trials["spec"].clone()).unwrap();
    assert_eq!(spec.plants, softsmart_study::Plants::Trials);
    let bounds = spec.clone().with_plants(softsmart_study::Plants::Bounds);
    assert!((0..6).all(|i| spec.draw(i).k != bounds.draw(i).k && spec.draw(i).k > 0.0));
    let tuned = d.join("tuned.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .args(["tune", "--trials", "4", "--iterations", "1", "--plants", "trials", "--settings"])
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../settings/change-trials.toml"))
        .arg("--out")
        .arg(&tuned)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The header reruns the command: the settings it started from (the trials' discount) and the plants' draw.
    let header = std::fs::read_to_string(&tuned).unwrap();
    let first = header.lines().next().unwrap();
    assert!(
        first.contains("--plants trials") && first.contains("--settings ") && first.contains("change-trials.toml"),
        "{header}"
    );
    let settings: softsmart_control::Settings = toml::from_str(&header).unwrap();
    assert_eq!(settings.switching.detector.discount(), softsmart_control::detector::Discount::Trials);
    let _ = std::fs::remove_dir_all(&d);
}

/// `--plant`: the study and the tuner on a lab's plant (the file `validate-sim --fit-plant` writes). The trials'
/// regulators are drawn about its own (its fill 0.2 s, so within 0.05–0.45 s), their spec carries it, and the
/// tuned file's header names it; a plant file with a bad field is refused naming the file and the field, writing
/// nothing, and the 2-DOF study refuses a planar plant.
#[test]
fn the_study_and_the_tuner_take_the_labs_plant() {
    let d = tmp("plant");
    std::fs::create_dir_all(&d).unwrap();
    let mut p = softsmart_sim::PlantParams::default();
    (p.fast_damping, p.damping_knee) = (0.05, 0.4);
    (p.regulator.tau_fill, p.regulator.tau_vent, p.regulator.delay) = (0.2, 1.3, 0.05);
    let plant = d.join("lab.toml");
    std::fs::write(&plant, toml::to_string(&p).unwrap()).unwrap();
    let (plant_s, out) = (plant.display().to_string(), d.join("s").display().to_string());
    let o = study(&["detection", "--trials", "12", "--seed", "3", "--plant", &plant_s, "--out", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trials: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s/trials.json")).unwrap()).unwrap();
    let spec: softsmart_study::StudySpec = serde_json::from_value(trials["spec"].clone()).unwrap();
    assert_eq!(spec.plant, Some(p));
    for i in 0..12 {
        let fill = spec.draw(i).regulator[0];
        assert!((0.05..0.45).contains(&fill), "trial {i}: fill {fill} s");
    }
    let tuned = d.join("tuned.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .args(["tune", "--trials", "6", "--iterations", "1", "--plant", &plant_s, "--out"])
        .arg(&tuned)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let header = std::fs::read_to_string(&tuned).unwrap();
    assert!(header.lines().next().unwrap().contains(&format!("--plant {plant_s}")), "{header}");
    std::fs::write(&plant, toml::to_string(&p).unwrap().replace("tau_vent = 1.3", "tau_vent = -1.0")).unwrap();
    let never = d.join("never").display().to_string();
    for dof in ["1", "2"] {
        let o = study(&["detection", "--trials", "4", "--dof", dof, "--plant", &plant_s, "--out", &never]);
        let err = String::from_utf8_lossy(&o.stderr);
        let says: &[&str] = if dof == "1" { &["lab.toml", "tau_vent"] } else { &["--plant", "2-DOF"] };
        assert!(!o.status.success() && says.iter().all(|s| err.contains(s)) && !err.contains("panicked"), "{err}");
    }
    assert!(!std::path::Path::new(&never).exists(), "nothing written on error");
    let _ = std::fs::remove_dir_all(&d);
}

/// deploy/slurm-study.sh end to end under a stand-in `sbatch` that runs each array task and then the merge as
/// Slurm would (SLURM_ARRAY_TASK_ID set): the merged study equals the unsharded run, planar and 2-DOF.
#[test]
fn the_slurm_script_shards_and_merges() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let d = tmp("slurm");
    std::fs::create_dir_all(d.join("bin")).unwrap();
    let sbatch = d.join("bin/sbatch");
    std::fs::write(
        &sbatch,
        r#"#!/bin/sh
# A stand-in for sbatch: runs the job at once. --array=1-N runs the --wrap command N times.
array=""; wrap=""
for a in "$@"; do
  case "$a" in --array=*) array="${a#--array=1-}";; --wrap=*) wrap="${a#--wrap=}";; esac
done
if [ -n "$array" ]; then
  for i in $(seq 1 "$array"); do SLURM_ARRAY_TASK_ID=$i sh -c "$wrap" || exit 1; done
else sh -c "$wrap" || exit 1; fi
echo 4242
"#,
    )
    .unwrap();
    Command::new("chmod").arg("+x").arg(&sbatch).status().unwrap();
    let bin_dir = PathBuf::from(env!("CARGO_BIN_EXE_softsmart")).parent().unwrap().to_path_buf();
    let path =
        format!("{}:{}:{}", d.join("bin").display(), bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let out = d.join("out");
    let st = Command::new("sh")
        .arg(root.join("deploy/slurm-study.sh"))
        .args(["20", "3", "5"])
        .arg(&out)
        .env("PATH", &path)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}{}", String::from_utf8_lossy(&st.stdout), String::from_utf8_lossy(&st.stderr));
    let o = study(&["detection", "--trials", "20", "--seed", "5", "--out", &d.join("all").display().to_string()]);
    assert!(o.status.success());
    let read = |p: PathBuf| -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p.join("study.json")).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("shard");
        v
    };
    assert_eq!(read(out.join("merged")), read(d.join("all")));
    // The 2-DOF study through the same script (SOFTSMART_STUDY_ARGS).
    let out2 = d.join("out2");
    let st = Command::new("sh")
        .arg(root.join("deploy/slurm-study.sh"))
        .args(["6", "2", "5"])
        .arg(&out2)
        .env("PATH", &path)
        .env("SOFTSMART_STUDY_ARGS", "--dof 2")
        .output()
        .unwrap();
    assert!(st.status.success(), "{}{}", String::from_utf8_lossy(&st.stdout), String::from_utf8_lossy(&st.stderr));
    let all2 = d.join("all2").display().to_string();
    assert!(study(&["detection", "--dof", "2", "--trials", "6", "--seed", "5", "--out", &all2]).status.success());
    assert_eq!(read(out2.join("merged")), read(d.join("all2")));
    assert_eq!(read(d.join("all2"))["dof"], 2);
    let _ = std::fs::remove_dir_all(&d);
}

/// `softsmart tune` writes settings the tools read back.
#[test]
fn tune_writes_settings_that_load() {
    let d = tmp("tune");
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("tuned.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .args(["tune", "--trials", "12", "--iterations", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["tuned_held_out"]["objective"].is_number() && j["given_held_out"]["objective"].is_number(), "{j}");
    let s: softsmart_control::Settings = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    s.validate().unwrap();
    // Tuned for another robot (`--model`): the tuned settings carry its model; a model without bounds is refused
    // naming the file, writing nothing.
    let mut m: softsmart_model::Model = toml::from_str(softsmart_study::IDENTIFIED_SYSID_TOML).unwrap();
    m.geometry.length = 0.25;
    let model = d.join("robot.toml");
    std::fs::write(&model, toml::to_string(&m).unwrap()).unwrap();
    let tune_for = |out: &std::path::Path| {
        let args = ["tune", "--trials", "8", "--iterations", "1", "--model"];
        Command::new(env!("CARGO_BIN_EXE_softsmart")).args(args).arg(&model).arg("--out").arg(out).output().unwrap()
    };
    let robot = d.join("robot-tuned.toml");
    let o = tune_for(&robot);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: softsmart_control::Settings = toml::from_str(&std::fs::read_to_string(&robot).unwrap()).unwrap();
    assert_eq!(s.model.geometry, m.geometry);
    m.identified.k_bound = 0.0;
    std::fs::write(&model, toml::to_string(&m).unwrap()).unwrap();
    let never = d.join("never.toml");
    let o = tune_for(&never);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("robot.toml") && err.contains("k_bound"), "{err}");
    assert!(!never.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `study detection --dof 2` writes the 2-DOF study's study.json (its counts those of its records) and prints its
/// line; a --dof other than 1 or 2, a shard out of range and the trials' discount (which the 2-DOF detector does not
/// take) are refused, writing nothing.
#[test]
fn the_2dof_study_writes_its_figures() {
    let d = tmp("dof2");
    let out = d.join("s").display().to_string();
    let o = study(&["detection", "--dof", "2", "--trials", "4", "--seed", "5", "--out", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("2-DOF study, 4 trials"));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("s/study.json")).unwrap()).unwrap();
    let records = j["records"].as_array().unwrap();
    assert_eq!((j["dof"].as_u64(), records.len()), (Some(2), 4));
    let walls = records.iter().filter(|r| r["draw"]["kind"] == "wall").count() as u64;
    assert_eq!(j["contact_trials"].as_u64(), Some(walls));
    let trials_discount = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../settings/change-trials.toml");
    let trials_discount = trials_discount.display().to_string();
    for (args, want) in [
        (vec!["--dof", "3"], "--dof"),
        (vec!["--dof", "2", "--shard", "3/2"], "--shard 3/2"),
        (vec!["--dof", "2", "--settings", &trials_discount], "switching.detector.discount"),
    ] {
        let bad = d.join("bad").display().to_string();
        let o = study(&[&["detection", "--trials", "4", "--out", &bad][..], &args].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{err}");
        assert!(!d.join("bad").exists());
    }
}

/// `study merge` on 2-DOF shards gives exactly the unsharded run's study.json; shards of another seed, or a
/// missing shard, are refused with the folder and the reason, writing nothing.
#[test]
fn the_2dof_shards_merge_into_the_unsharded_study() {
    let d = tmp("dof2-merge");
    let p = |s: &str| d.join(s).display().to_string();
    let ok = |o: std::process::Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = |seed: &str, shard: &str, out: &str| {
        study(&["detection", "--dof", "2", "--trials", "6", "--seed", seed, "--shard", shard, "--out", &p(out)])
    };
    ok(run("4", "1/1", "all"));
    ok(run("4", "1/2", "s1"));
    ok(run("4", "2/2", "s2"));
    ok(run("5", "2/2", "other"));
    ok(study(&["merge", &p("s1"), &p("s2"), "--out", &p("merged")]));
    let read = |n: &str| std::fs::read_to_string(d.join(n).join("study.json")).unwrap();
    assert_eq!(read("merged"), read("all"), "merged shards equal the unsharded run byte for byte");
    // The figures of the walls: drawn by the run and by the merge alike.
    for f in ["latency.png", "direction-error.png", "peak-force.png"] {
        let (a, m) = (d.join("all").join(f), d.join("merged").join(f));
        assert!(a.exists() && m.exists(), "{f}");
        assert_eq!(std::fs::read(a).unwrap(), std::fs::read(m).unwrap(), "{f}: the same trials, the same figure");
    }
    // A shard whose records were changed after the study wrote them (one trial's duration edited).
    let edited = d.join("edited");
    std::fs::create_dir_all(&edited).unwrap();
    let text = read("s2");
    let at = text.find("\"duration_s\": ").unwrap() + "\"duration_s\": ".len();
    let end = at + text[at..].find([',', '\n']).unwrap();
    std::fs::write(edited.join("study.json"), format!("{}1234.5{}", &text[..at], &text[end..])).unwrap();
    for (dirs, want) in [
        (vec![p("s1"), p("other")], "another study"),
        (vec![p("s1")], "in no shard given"),
        (vec![p("s1"), p("edited")], "SHA-256"),
    ] {
        let o = study(
            &[&["merge"][..], &dirs.iter().map(String::as_str).collect::<Vec<_>>(), &["--out", &p("bad")]].concat(),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{err}");
        assert!(!d.join("bad").exists());
    }
}
