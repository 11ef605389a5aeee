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
