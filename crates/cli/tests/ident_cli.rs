//! `softsmart identify`, `validate` and `metrics` on the shared logs.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softsmart"))
}

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

#[test]
fn identify_writes_a_model_that_validate_and_the_controllers_read() {
    let out = std::env::temp_dir().join(format!("softsmart-ident-{}.toml", std::process::id()));
    let trials: Vec<PathBuf> = (1..=6).map(|n| data().join(format!("sysid/trial_{n}.txt"))).collect();
    let st = bin().arg("identify").args(&trials).arg("--out").arg(&out).output().unwrap();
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
            .replace("[identified]", "[model.identified]")
            .replace("[offset]", "[model.offset]")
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

#[test]
fn metrics_json_and_errors() {
    let st = bin().arg("metrics").arg(data().join("0531/smc_contact/trial_1.txt")).arg("--json").output().unwrap();
    assert!(st.status.success());
    let j: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let m = &j["logs"][0]["metrics"];
    assert!((m["mpo_rad"].as_f64().unwrap() - 0.165).abs() < 0.01, "{m}");
    let bad = std::env::temp_dir().join(format!("softsmart-bad-{}.txt", std::process::id()));
    let text = std::fs::read_to_string(data().join("0531/smc_contact/trial_1.txt")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.insert(40, "1|2|oops|");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let st = bin().arg("metrics").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(!st.status.success() && err.contains(&format!("{}:41", bad.display())), "{err}");
    let st = bin().arg("metrics").arg(&bad).arg("--skip-malformed").output().unwrap();
    assert!(st.status.success() && String::from_utf8_lossy(&st.stderr).contains("skipped"));
    let st = bin().arg("metrics").arg(data().join("sysid/trial_1.txt")).output().unwrap();
    assert!(!st.status.success() && String::from_utf8_lossy(&st.stderr).contains("open-loop"));
    let _ = std::fs::remove_file(&bad);
}
