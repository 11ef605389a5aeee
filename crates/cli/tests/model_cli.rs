//! `softsmart model`: the θ → 0 limits of SPEC §2 through the binary, and clean refusals.

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_softsmart")).args(args).output().expect("binary runs")
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = run(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn limits_at_theta_zero_and_just_below() {
    let (m, l, g) = (0.35f64, 0.185f64, 9.8f64);
    for r in [0.0f64, 0.02, -0.02] {
        for th in ["0", "-1e-9"] {
            let rs = r.to_string();
            let o = json(&["model", "--theta", th, "--theta-dot", "1.5", "--r", &rs, "--json"]);
            let want_m = m * (r * r / 2.0 + l * l / 16.0);
            let want_g = -m * g * r / 2.0;
            let want_c = -m * r * l * 1.5 * 1.5 / 24.0;
            // θ = 0: the limit itself to 1e-12 relative; θ = −1e-9: plus an O(θ) change (the slopes are
            // below 0.2 in SI units, so ≤ 2e-10), allowed 1e-9·(1 + |limit|).
            for (key, want) in [("M", want_m), ("G", want_g), ("coriolis", want_c)] {
                let got = o[key].as_f64().unwrap();
                let tol = if th == "0" { 1e-12 * want.abs().max(1e-3) } else { 1e-9 * (1.0 + want.abs()) };
                assert!((got - want).abs() <= tol, "{key} at {th}, r {r}: {got} vs {want}");
            }
            for key in ["r", "l", "h", "M", "coriolis", "G"] {
                assert!(o[key].as_f64().is_some_and(f64::is_finite), "{key}");
            }
            assert_eq!(o["p_top"].as_array().unwrap().len(), 3);
            assert_eq!(o["J_tip"].as_array().unwrap().len(), 3);
        }
    }
}

#[test]
fn triangle_applies_the_sign_of_theta() {
    let neg = json(&["model", "--theta", "-0.3", "--psi", "5.3", "--triangle", "authors", "--json"]);
    let pos = json(&["model", "--theta", "0.3", "--psi", "5.3", "--triangle", "authors", "--json"]);
    let zero = json(&["model", "--theta", "0", "--psi", "5.3", "--json"]);
    let (rn, rp, r0) = (neg["r"].as_f64().unwrap(), pos["r"].as_f64().unwrap(), zero["r"].as_f64().unwrap());
    assert!(rn < 0.0 && (rn + rp).abs() < 1e-15 && r0 == rn, "{rn} {rp} {r0}");
    let paper = json(&["model", "--theta", "-0.3", "--psi", "5.3", "--triangle", "paper", "--json"]);
    assert!(paper["r"].as_f64().unwrap() < rn, "paper's triangle is larger at psi = 5.3");
}

#[test]
fn bad_input_is_refused_cleanly() {
    for args in [
        &["model", "--theta", "nan"][..],
        &["model", "--theta", "4"],
        &["model", "--theta", "abc"],
        &["model", "--theta", "0.1", "--theta-dot", "inf"],
        &["model", "--theta", "0.1", "--r", "0.5"],
        &["model", "--theta", "0.1", "--r", "0.01", "--triangle", "paper"],
    ] {
        let out = run(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} accepted");
        assert!(!err.contains("panicked") && err.len() > 10, "{args:?}: {err}");
    }
}
