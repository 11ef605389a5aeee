//! `softsmart rig demo` end to end on loopback (three processes), briefly.

use std::process::Command;

#[test]
fn rig_demo_runs_three_processes_and_reports_its_figures() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(&root)
        .args(["rig", "demo", "--seconds", "3", "--json"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    for k in ["p50", "p99", "max"] {
        assert!(j["period_jitter_us"][k].as_f64().is_some_and(|v| v >= 0.0), "{k}: {j}");
    }
    assert!(j["overruns"].is_u64() && j["dropped_packets"].is_u64());
    assert!(j["controller_ticks"].as_u64().unwrap() >= 290, "{j}");
    assert!(j["metrics"]["rmse_rad"].as_f64().is_some(), "the tick log is a trace `metrics` reads: {j}");
    assert_eq!(j["stalled_ticks"].as_u64(), Some(0));
}

/// `rig demo --settings FILE` gives the file to each of the three processes: at a 20-ms period the controller
/// ticks about half as often over the same 3 s. A bad file is refused before any process starts, naming it.
#[test]
fn rig_demo_gives_every_process_the_settings_file() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("softsmart-rig-demo-settings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let c = softsmart_rig::runtime::RigConfig::new(root.join("scenarios/stiff-smart.toml"), 1, 1.0);
    let s = softsmart_rig::runtime::ControlSpec::for_config(&c).unwrap().settings;
    let slow = dir.join("slow.toml");
    std::fs::write(&slow, toml::to_string(&softsmart_control::Settings { period: 0.02, ..s }).unwrap()).unwrap();
    let demo = |extra: &[&std::ffi::OsStr]| {
        let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
            .current_dir(&root)
            .args(["rig", "demo", "--seconds", "3", "--json"])
            .args(extra)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        serde_json::from_slice::<serde_json::Value>(&st.stdout).unwrap()["controller_ticks"].as_f64().unwrap()
    };
    let (fast, slow_ticks) = (demo(&[]), demo(&["--settings".as_ref(), slow.as_os_str()]));
    assert!(fast >= 250.0 && slow_ticks <= 0.6 * fast && slow_ticks >= 100.0, "10 ms: {fast}, 20 ms: {slow_ticks}");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "period = 0.01\ngain = 3.0\n").unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(&root)
        .args(["rig", "demo", "--seconds", "3", "--settings"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("bad.toml") && err.contains("gain"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rig_commands_refuse_bad_input_clearly() {
    let bin = env!("CARGO_BIN_EXE_softsmart");
    for args in [
        vec!["rig", "demo", "--seconds", "-1"],
        vec!["rig", "controller"],
        vec!["rig", "pressure", "--scenario", "scenarios/stiff-smart.toml", "--backend", "telepathy"],
        vec!["rig", "controller", "--scenario", "scenarios/stiff-smart.toml", "--key-hex", "xyz"],
    ] {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        let st = Command::new(bin).current_dir(&root).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && !err.contains("panicked") && err.len() > 10, "{args:?}: {err}");
    }
}

/// A config file's wrong key or run time is refused naming the file, and every cause is said once (an error that
/// holds its cause in its message is not also a `source`, which the error chain would print again).
#[test]
fn a_bad_config_is_refused_naming_the_file_and_saying_each_cause_once() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("softsmart-rig-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let head = "scenario = \"scenarios/stiff-smart.toml\"\nbase_port = 39600\n";
    for (name, body, cause) in [
        ("hex.toml", "seconds = 1\nkey_hex = \"zzzzzzzzzzzzzzzz\"\n", "Invalid character 'z'"),
        ("short.toml", "seconds = 1\nkey_hex = \"abc\"\n", "3 hex digits"),
        ("seconds.toml", "seconds = -1\n", "seconds = -1"),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, format!("{head}{body}")).unwrap();
        let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
            .current_dir(&root)
            .args(["rig", "controller", "--config"])
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && err.contains(name) && err.matches(cause).count() == 1, "{name}: {err}");
    }
    // An output that cannot be written: the operating system's reason, once.
    let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(&root)
        .args([
            "rig",
            "virtual",
            "--scenario",
            "scenarios/stiff-smart.toml",
            "--seconds",
            "0.2",
            "--base-port",
            "39610",
        ])
        .args(["--stats", "/nonexistent-dir/stats.json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.matches("No such file or directory").count() == 1, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rig virtual` alone, its plant unresolvable: a plate of 10⁸ N/m appears at 0.3 s with the tip already 0.04 rad
/// past it. The node exits with the simulator's error, naming the instant, and writes no statistics, where before
/// it froze its plant and went on sending the frozen pose.
#[test]
fn a_virtual_rig_whose_plant_fails_exits_with_the_error() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("softsmart-rig-unresolved-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("scenarios/stiff-smart.toml")).unwrap();
    let (angle, stiffness) = ("contact_angle = -0.165", "stiffness = 2000.0");
    assert!(text.contains(angle) && text.contains(stiffness));
    let bad = text.replace(angle, "contact_angle = -0.05\nappear_at = 0.3").replace(stiffness, "stiffness = 1e8");
    let scenario = dir.join("unresolved.toml");
    std::fs::write(&scenario, bad).unwrap();
    let stats = dir.join("stats.json");
    let base = (33000 + std::process::id() % 9000) as u16;
    let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(&root)
        .args(["rig", "virtual", "--seconds", "0.5", "--base-port", &base.to_string(), "--scenario"])
        .arg(&scenario)
        .arg("--stats")
        .arg(&stats)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains("unresolved at t = 0.3"), "{err}");
    assert!(!stats.exists(), "no statistics for a failed run");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn kill_9_of_the_controller_loses_no_logged_tick_and_the_pressure_node_vents() {
    // The three processes by hand; the controller is killed with SIGKILL after 1.5 s of a 3-s run. Its CSV and
    // MCAP logs both read back with every tick the writer had written (the MCAP file has no footer: read with
    // IgnoreEndMagic), and the pressure node, left without commands, vents for the rest of its run.
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("softsmart-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = (42000 + std::process::id() % 9000) as u16;
    let bin = env!("CARGO_BIN_EXE_softsmart");
    let spawn = |role: &str, extra: Vec<String>| {
        Command::new(bin)
            .current_dir(&root)
            .args([
                "rig",
                role,
                "--scenario",
                "scenarios/stiff-smart.toml",
                "--base-port",
                &base.to_string(),
                "--seconds",
                "3",
            ])
            .args(extra)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let s = |p: &std::path::Path| p.display().to_string();
    let mut rig = spawn("virtual", vec![]);
    let mut press = spawn("pressure", vec!["--stats".into(), s(&dir.join("p.json"))]);
    std::thread::sleep(std::time::Duration::from_millis(100));
    let (csv, mcap) = (dir.join("log.csv"), dir.join("log.mcap"));
    let mut ctl = spawn("controller", vec!["--log".into(), s(&csv), "--mcap".into(), s(&mcap)]);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    ctl.kill().unwrap(); // SIGKILL
    ctl.wait().unwrap();
    assert!(press.wait().unwrap().success() && rig.wait().unwrap().success());
    let a = softsmart_data::read_trace_csv(&csv).unwrap();
    let b = softsmart_data::read_trace_mcap(&mcap).unwrap();
    assert!(a.rows.len() >= 100, "{} rows", a.rows.len());
    assert!(
        b.rows.len() + 2 >= a.rows.len() && b.rows.len() <= a.rows.len(),
        "csv {} mcap {}",
        a.rows.len(),
        b.rows.len()
    );
    let p: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    assert!(p["vent_ticks"].as_u64().unwrap() >= 100, "{p}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The simulator is the rig's own nodes: `rig demo --simulated-clock` (the three nodes in one process on a
/// simulated clock, under the rig's key) gives `simulate`'s metrics and trace for the same scenario and trial, key
/// by key and byte for byte, planar and 2-DOF alike (trial 0, and `--trial 1` of the stiff plate). The controller's
/// tick log it writes beside them holds a row for each controlled tick, and `softsmart metrics` reads it as a
/// robot's.
#[test]
fn the_rig_on_a_simulated_clock_equals_simulate() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = std::env::temp_dir().join(format!("softsmart-sim-eq-{}", std::process::id()));
    let bin = env!("CARGO_BIN_EXE_softsmart");
    let runs = [
        ("scenarios/stiff-smart.toml", "0"),
        ("scenarios/stiff-smart.toml", "1"),
        ("scenarios/grape-smc.toml", "0"),
        ("scenarios/wall-east-smart.toml", "0"),
    ];
    for (sc, trial) in runs {
        let st = Command::new(bin)
            .current_dir(&root)
            .args(["simulate", sc, "--trial", trial, "--no-plots", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let sim: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
        let st = Command::new(bin)
            .current_dir(&root)
            .args(["rig", "demo", "--scenario", sc, "--simulated-clock", "--seconds", "1000", "--json"])
            .args(["--trial", trial])
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let rig: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
        assert_eq!(rig["metrics"], sim, "{sc} {trial}");
        let file = |k: &str| std::fs::read(rig[k].as_str().unwrap()).unwrap();
        assert!(file("trace") == std::fs::read(out.join("trace.csv")).unwrap(), "{sc} {trial}: simulate's trace");
        let rows = String::from_utf8(file("log")).unwrap().lines().count() as u64 - 1;
        let ticks = rig["controller_ticks"].as_u64().unwrap();
        // A row for every tick after the first pose (the capture's latency: the first tick or two have none).
        assert!(rows <= ticks && rows + 3 >= ticks && !file("mcap").is_empty(), "{sc}: {rows} rows, {ticks} ticks");
        let st = Command::new(bin).args(["metrics", "--json"]).arg(rig["log"].as_str().unwrap()).output().unwrap();
        assert!(st.status.success(), "{sc}: {}", String::from_utf8_lossy(&st.stderr));
        // Each had its contact (the planar stiff plate and grape, the 2-DOF wall).
        let peak = |m: &serde_json::Value| m["peak_contact_force_n"].as_f64().or(m["peak_force_n"].as_f64());
        assert!(peak(&rig["metrics"]).is_some_and(|f| f > 0.2), "{sc}: {rig}");
        assert_eq!(rig["dropped_packets"], 0);
        // The controller measured its pose → command latency on every controlled tick.
        assert!(rig["latency_pose_to_command_us"]["count"].as_u64().is_some_and(|n| n > 2000), "{sc}: {rig}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `rig demo` runs a 2-DOF scenario's three processes on loopback (the 2-DOF controller, the pressure node on
/// three chambers, the 2-DOF virtual rig) and scores its tick log as `softsmart metrics` does a 2-DOF log: no
/// contact truth on a rig, so the contact metrics are empty; the circle's start, held near its first pose.
#[test]
fn rig_demo_runs_a_2dof_scenario() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let st = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(&root)
        .args(["rig", "demo", "--scenario", "scenarios/circle-smart.toml", "--seconds", "3", "--json"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert!(j["controller_ticks"].as_u64().unwrap() >= 290, "{j}");
    let m = &j["metrics"];
    assert!(m["rmse_rad"].as_f64().is_some_and(|e| e < 0.05), "{j}");
    assert!(m["contact_start_s"].is_null() && m["detection_latency_s"].is_null(), "{j}");
    assert_eq!((m["false_detections"].as_u64(), m["final_mode"].as_str()), (Some(0), Some("tracking")), "{j}");
    assert!(j["latency_pose_to_command_us"]["count"].as_u64().is_some_and(|n| n > 250), "{j}");
}
