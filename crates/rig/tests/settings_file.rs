//! `RigConfig::settings` (`rig controller|pressure|virtual --settings FILE`): a study's `settings.toml` or `tune`'s
//! output in place of the scenario's `[settings]`, read as any settings file, and what every node runs.

use std::path::{Path, PathBuf};

use softsmart_control::Settings;
use softsmart_rig::runtime::{self, ControlSpec, Ports, RigConfig};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn config(settings: Option<&Path>, seconds: f64) -> RigConfig {
    let scenario = root().join("scenarios/stiff-smart.toml");
    RigConfig {
        settings: settings.map(Path::to_path_buf),
        ..RigConfig::new(scenario, Ports::free().unwrap().0, seconds)
    }
}

#[test]
fn a_settings_file_is_read_over_the_scenarios_and_a_bad_one_is_refused_naming_it() {
    let dir = std::env::temp_dir().join(format!("softsmart-rig-settings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = ControlSpec::for_config(&config(None, 1.0)).unwrap();
    let mut s = scenario.settings;
    s.limits.p_max = 0.2;
    s.switching.tracking_to_compliance_tau = 0.042;
    let file = dir.join("chosen.toml");
    std::fs::write(&file, toml::to_string(&s).unwrap()).unwrap();
    let spec = ControlSpec::for_config(&config(Some(&file), 1.0)).unwrap();
    assert_eq!(spec.settings, s);
    assert_ne!(spec.settings, scenario.settings);
    assert_eq!((spec.kind, &spec.reference), (scenario.kind, &scenario.reference), "the rest is the scenario's");
    // Read over the scenario's: a file of one threshold keeps the scenario's other settings.
    let one = dir.join("one.toml");
    std::fs::write(&one, "[switching]\ntracking_to_compliance_tau = 0.042\n").unwrap();
    let mut want = scenario.settings;
    want.switching.tracking_to_compliance_tau = 0.042;
    assert_eq!(ControlSpec::for_config(&config(Some(&one), 1.0)).unwrap().settings, want);
    // Unknown fields and invalid values are refused, naming the file, the line and the field.
    for (name, text, said) in [
        ("unknown.toml", "period = 0.01\ngain = 3.0\n", "gain"),
        ("limits.toml", "[limits]\np_max = 0.001\n", "line 2: parameter `limits.p_max`"),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, text).unwrap();
        let e = ControlSpec::for_config(&config(Some(&f), 1.0)).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(said), "{name}: {e}");
    }
    let e = ControlSpec::for_config(&config(Some(&dir.join("absent.toml")), 1.0)).unwrap_err().to_string();
    assert!(e.contains("absent.toml") && e.contains("cannot read"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pressure node runs at the file's period: a file at 20 ms ticks about half as often as the scenario's 10 ms
/// over the same time (real time, on loopback, with no controller: the node vents and keeps its period).
#[test]
fn the_pressure_node_runs_the_files_settings() {
    let dir = std::env::temp_dir().join(format!("softsmart-rig-settings-period-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = Settings { period: 0.02, ..ControlSpec::for_config(&config(None, 1.0)).unwrap().settings };
    let file = dir.join("slow.toml");
    std::fs::write(&file, toml::to_string(&s).unwrap()).unwrap();
    let ticks = |c: RigConfig| {
        let backend = runtime::virtual_backend(&c).unwrap();
        runtime::run_pressure(&c, backend, c.seconds).unwrap().0.ticks as f64
    };
    let (fast, slow) = (ticks(config(None, 0.6)), ticks(config(Some(&file), 0.6)));
    assert!(fast >= 50.0 && slow <= 0.6 * fast, "10 ms: {fast} ticks, 20 ms: {slow}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `rig demo --simulated-clock --settings FILE`: the three nodes run the file. The scenario's own settings written
/// out give the scenario's run, metric for metric; with the paper's Δ_th1 raised past any torque the stiff plate
/// makes, the contact is no longer detected; a bad file is refused, naming it, and so is one whose detector the 2-DOF
/// controller does not take, for a 2-DOF scenario.
#[test]
fn the_simulated_demo_runs_the_files_settings() {
    let dir = std::env::temp_dir().join(format!("softsmart-rig-settings-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = root().join("scenarios/stiff-smart.toml");
    let own = ControlSpec::for_config(&config(None, 1.0)).unwrap().settings;
    let (same, deaf) = (dir.join("same.toml"), dir.join("deaf.toml"));
    std::fs::write(&same, toml::to_string(&own).unwrap()).unwrap();
    let mut s = own;
    s.switching.tracking_to_compliance_tau = 5.0;
    std::fs::write(&deaf, toml::to_string(&s).unwrap()).unwrap();
    let run = |settings: Option<&Path>| {
        runtime::demo_simulated(&scenario, 40.0, 0, Some(&dir), settings).unwrap()["metrics"].clone()
    };
    let base = run(None);
    assert!(base["detection_latency_s"].as_f64().is_some(), "the scenario detects its plate: {base}");
    assert_eq!(run(Some(&same)), base);
    let m = run(Some(&deaf));
    // The plate is still pressed, undetected, and harder.
    let force = |m: &serde_json::Value| m["peak_contact_force_n"].as_f64().unwrap();
    assert!(m["detection_latency_s"].is_null() && force(&m) > force(&base), "{m} against {base}");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "period = 0.01\ngain = 3.0\n").unwrap();
    let e = runtime::demo_simulated(&scenario, 1.0, 0, Some(&dir), Some(&bad)).unwrap_err().to_string();
    assert!(e.contains("bad.toml") && e.contains("gain"), "{e}");
    let e = runtime::demo_simulated(&scenario, 0.0, 0, Some(&dir), None).unwrap_err().to_string();
    assert!(e.contains("seconds") && e.contains("(0, 3600]"), "{e}");
    // A detector the 2-DOF controller does not take (the planar input knee) is refused naming the file.
    let (circle, knee) = (root().join("scenarios/circle-smart.toml"), root().join("settings/change-knee.toml"));
    let e = runtime::demo_simulated(&circle, 1.0, 0, Some(&dir), Some(&knee)).unwrap_err().to_string();
    assert!(e.contains("change-knee.toml") && e.contains("switching.detector.knee_ratio"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
