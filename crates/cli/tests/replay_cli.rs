//! `softsmart replay` writes replay.csv and replay.json, and refuses bad input without touching --out.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softsmart"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softsmart-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn replay_writes_its_report() {
    let Some(data) = softsmart_data::shared::authors_data_or_skip("replay_writes_its_report") else { return };
    let out = tmp("replay");
    let log = data.join("0531/nssmc_contact/trial_2.txt");
    let st = bin()
        .args(["replay", log.to_str().unwrap(), "--controller", "smart", "--settings"])
        .arg(root().join("settings/authors-0531.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap()).unwrap();
    for k in [
        "mode_agreement",
        "contact_agreement",
        "first_detection_log_s",
        "first_detection_replay_s",
        "tau_hat_rms_diff_nm",
        "p1_rms_diff_psi",
    ] {
        assert!(j[k].is_number(), "{k} missing: {j}");
    }
    assert!(j["contact_agreement"].as_f64().unwrap() >= 0.99);
    let csv = std::fs::read_to_string(out.join("replay.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.contains("log_mode") && header.contains("replay_tau_hat"), "{header}");
    assert!(csv.lines().count() > 3000);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_settings_and_logs_are_refused_and_out_is_left_alone() {
    let out = tmp("refused");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let bad = out.join("bad.toml");
    std::fs::write(&bad, "[law]\nlambda = \"ten\"\n").unwrap();
    // A well-formed log the tests make, so this runs everywhere.
    let log = out.join("contact.txt");
    let rows = softsmart_data::synthetic::contact_and_release();
    std::fs::write(&log, softsmart_data::synthetic::authors_log_text(&rows, &Default::default(), &Default::default()))
        .unwrap();
    // The same log with its clock jumping 10⁶ s after row 100.
    let gap = out.join("gap.txt");
    let mut jumped = rows.clone();
    jumped.iter_mut().skip(100).for_each(|r| r.t += 1e6);
    std::fs::write(
        &gap,
        softsmart_data::synthetic::authors_log_text(&jumped, &Default::default(), &Default::default()),
    )
    .unwrap();
    let garbage = out.join("garbage.txt");
    std::fs::write(&garbage, "1|2|3|\nhello\n").unwrap();
    for args in [
        vec!["replay".into(), log.clone(), "--controller".into(), "smart".into(), "--settings".into(), bad.clone()],
        vec!["replay".into(), garbage.clone(), "--controller".into(), "smc".into()],
        vec!["replay".into(), out.join("missing.txt"), "--controller".into(), "smc".into()],
        vec!["replay".into(), gap.clone(), "--controller".into(), "smart".into()],
        vec!["replay".into(), log.clone(), "--controller".into(), "smart".into(), "--max-gap".into(), "-1".into()],
    ] {
        let st = bin().args(&args).arg("--out").arg(out.join("r")).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(!st.status.success() && !err.contains("panicked") && err.len() > 20, "{args:?}: {err}");
        assert!(!out.join("r").exists(), "nothing written on error");
    }
    let st =
        bin().arg("replay").arg(&gap).args(["--controller", "smart", "--out"]).arg(out.join("r")).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("gap.txt:") && err.contains("expected rows at most 1 s apart"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("keep.txt")).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&out);
}
