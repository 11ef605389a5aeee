//! README's figures cannot drift: every table and figure of results in README.md is made here from the
//! commands' output (or the code's defaults) and compared with README's text. Blocks are marked
//! `<!-- readme-check: NAME -->` … `<!-- /readme-check -->`; on a mismatch the test prints the block README
//! should hold. Blocks from the authors' logs are skipped, saying so, when the logs are absent.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use softsmart_data::shared::authors_data_or_skip;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn readme() -> String {
    std::fs::read_to_string(root().join("README.md")).unwrap()
}

fn block(name: &str) -> String {
    let r = readme();
    let open = format!("<!-- readme-check: {name} -->\n");
    let i = r.find(&open).unwrap_or_else(|| panic!("README has no block {name}")) + open.len();
    let j = r[i..].find("<!-- /readme-check -->").unwrap_or_else(|| panic!("block {name} is not closed")) + i;
    r[i..j].to_string()
}

fn expect_block(name: &str, want: &str) {
    let got = block(name);
    assert!(
        got == want,
        "README block {name} differs from the commands' output; it should read:\n{want}\n(README has:\n{got})"
    );
}

fn json(args: &[&str], files: &[PathBuf]) -> Value {
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart")).current_dir(root()).args(args).args(files).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn span(v: &[f64]) -> (f64, f64) {
    (v.iter().cloned().fold(f64::INFINITY, f64::min), v.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
}

fn logs(data: &Path, sets: &[&str]) -> Vec<PathBuf> {
    sets.iter().flat_map(|s| (1..=3).map(move |n| data.join(format!("0531/{s}/trial_{n}.txt")))).collect()
}

/// `softsmart study detection --trials 1000 --seed 7` with `extra` arguments, from the project root, into a
/// temporary folder named by `tag`: its `study.json` and the folder (the caller removes it).
fn study(tag: &str, extra: &[&str]) -> (Value, PathBuf) {
    study_seed(tag, "7", extra)
}

fn study_seed(tag: &str, seed: &str, extra: &[&str]) -> (Value, PathBuf) {
    study_of(tag, "1000", seed, extra)
}

fn study_of(tag: &str, trials: &str, seed: &str, extra: &[&str]) -> (Value, PathBuf) {
    let out = std::env::temp_dir().join(format!("softsmart-readme-study-{tag}-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(root())
        .args(["study", "detection", "--trials", trials, "--seed", seed])
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    (s, out)
}

/// Every `cargo test -p CRATE --test TARGET [FILTER]` README gives names a test target of that crate, and a
/// filter `topic::name` a topic file of it holding a test function whose name starts with `name`.
#[test]
fn readme_test_commands_name_real_tests() {
    let text = readme().replace('\n', " ");
    let mut checked = 0;
    for (i, _) in text.match_indices("cargo test -p ") {
        let words: Vec<&str> = text[i..].split('`').next().unwrap().split_whitespace().collect();
        let package = words[3];
        if package == "CRATE" {
            continue; // the pattern itself
        }
        let dir = std::fs::read_dir(root().join("crates"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|d| {
                let c = std::fs::read_to_string(d.join("Cargo.toml")).unwrap_or_default();
                c.lines().any(|l| l == format!("name = \"{package}\""))
            })
            .unwrap_or_else(|| panic!("README names package {package}, which no crate is"));
        // A unit-test command names a module of the library: `--lib MODULE`.
        if let Some(l) = words.iter().position(|w| *w == "--lib") {
            let module = words[l + 1].trim_end_matches(['.', ',', ')', ';']);
            let module = module.split("::").next().unwrap();
            assert!(dir.join(format!("src/{module}.rs")).exists(), "{package} has no module src/{module}.rs");
            checked += 1;
            continue;
        }
        let Some(t) = words.iter().position(|w| *w == "--test") else { continue };
        let target = words[t + 1];
        let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        assert!(manifest.contains(&format!("[[test]]\nname = \"{target}\"")), "{package} has no test target {target}");
        if let Some(filter) = words.get(t + 2).filter(|w| !w.starts_with('-')) {
            let (topic, name) = filter.split_once("::").unwrap_or_else(|| panic!("filter {filter}: expected topic::"));
            let file = std::fs::read_to_string(dir.join(format!("tests/{topic}.rs")))
                .unwrap_or_else(|_| panic!("{package} has no topic tests/{topic}.rs"));
            assert!(file.contains(&format!("fn {name}")), "tests/{topic}.rs of {package} has no test {name}*");
        }
        checked += 1;
    }
    assert!(checked >= 10, "README's test commands: {checked}");
}

/// The plant's and regulator's defaults as README states them.
#[test]
fn plant_defaults() {
    let p = softsmart_sim::PlantParams::default();
    let r = p.regulator;
    let want = format!(
        "regulator and chamber as a first-order lag (fill τ = {} s, vent τ = {} s) after a {}-ms transport delay, \
         clamped to {}–{} MPa; the damping falls from the identified d to d_fast = {} N·m·s/rad above v_knee = {} rad/s.\n",
        r.tau_fill,
        r.tau_vent,
        r.delay * 1e3,
        r.p_min,
        r.p_max,
        p.fast_damping,
        p.damping_knee
    );
    expect_block("plant-defaults", &want);
}

/// The paper's table beside ours, from `reproduce`.
#[test]
fn reproduce_table() {
    let out = std::env::temp_dir().join(format!("softsmart-readme-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(root())
        .args(["reproduce", "--no-plots", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    let runs = s["runs"].as_array().unwrap();
    let mean = |c: &str, k: &str| {
        let v: Vec<f64> = runs
            .iter()
            .filter(|r| r["scenario"] == "stiff" && r["controller"] == c)
            .map(|r| f(&r["metrics"][k]))
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    use softsmart_model::paper::{TABLE_SMART, TABLE_SMC};
    let trends = s["trends"].as_array().unwrap();
    let checks = s["checks"].as_array().unwrap();
    let held = trends.iter().chain(checks).filter(|t| t["holds"] == true).count();
    let want = format!(
        "| metric | paper SMC | paper SMART | simulated SMC | simulated SMART |\n|---|---|---|---|---|\n\
         | NCAP | {} | {} | {:.4} | {:.4} |\n| MPO (rad) | {} | {} | {:.4} | {:.4} |\n\n{held} of {} findings hold ({} comparisons, {} rules).\n",
        TABLE_SMC.ncap,
        TABLE_SMART.ncap,
        mean("smc", "ncap"),
        mean("smart", "ncap"),
        TABLE_SMC.mpo_rad,
        TABLE_SMART.mpo_rad,
        mean("smc", "mpo_rad"),
        mean("smart", "mpo_rad"),
        trends.len() + checks.len(),
        trends.len(),
        checks.len()
    );
    expect_block("reproduce-table", &want);
    // Beyond the paper: the 2-DOF scenarios, trial 0 of each.
    let mut seg = String::from(
        "| scenario | controller | RMSE (°) | detection latency (s) | contact direction error (°) | peak force (N) | false detections | final mode |\n|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |v: &Value, k: f64| v.as_f64().map_or("–".to_string(), |x| format!("{:.2}", x * k));
    for x in s["segment"].as_array().unwrap() {
        let m = &x["trials"][0];
        let name = x["file"].as_str().unwrap().rsplit('/').next().unwrap().to_string();
        seg += &format!(
            "| {name} | {} | {:.2} | {} | {} | {:.2} | {} | {} |\n",
            x["controller"].as_str().unwrap(),
            f(&m["rmse_rad"]).to_degrees(),
            opt(&m["detection_latency_s"], 1.0),
            opt(&m["contact_direction_error_rad"], 180.0 / std::f64::consts::PI),
            f(&m["peak_force_n"]),
            m["false_detections"],
            m["final_mode"].as_str().unwrap()
        );
    }
    expect_block("segment", &seg);
}

/// The paper's table from the authors' logs (`softsmart metrics`).
#[test]
fn paper_table_from_the_logs() {
    let Some(data) = authors_data_or_skip("readme paper_table_from_the_logs") else { return };
    let mut want = String::from(
        "| set (three trials) | NCAP | MPO (rad) | paper NCAP | paper MPO (rad) |\n|---|---|---|---|---|\n",
    );
    use softsmart_model::paper::{TABLE_SMART, TABLE_SMC};
    let mut mpo_diff: f64 = 0.0;
    for (set, name, p) in [("smc_contact", "SMC", TABLE_SMC), ("nssmc_contact", "SMART", TABLE_SMART)] {
        let j = json(&["metrics", "--json"], &logs(&data, &[set]));
        let m = j["logs"].as_array().unwrap();
        let mean = |k: &str| m.iter().map(|x| f(&x["metrics"][k])).sum::<f64>() / m.len() as f64;
        want.push_str(&format!(
            "| {set} ({name}) | {:.4} | {:.4} | {} | {} |\n",
            mean("ncap"),
            mean("mpo_rad"),
            p.ncap,
            p.mpo_rad
        ));
        mpo_diff = mpo_diff.max((mean("mpo_rad") - p.mpo_rad).abs());
    }
    want.push_str(&format!("\nMPO is within {mpo_diff:.3} rad of the paper's.\n"));
    expect_block("paper-table", &want);
}

/// What `fit-regulator` finds on the logs the defaults were checked against.
#[test]
fn regulator_fit_ranges() {
    let Some(data) = authors_data_or_skip("readme regulator_fit_ranges") else { return };
    let j = json(&["fit-regulator", "--json"], &logs(&data, &["smc_contact", "nssmc_contact", "smc_base"]));
    let fits: Vec<&Value> = j["logs"].as_array().unwrap().iter().map(|l| &l["fit"]).collect();
    let col = |k: &str| span(&fits.iter().map(|x| f(&x[k])).collect::<Vec<_>>());
    let ((fl, fh), (vl, vh), (dl, dh)) = (col("tau_fill"), col("tau_vent"), col("delay"));
    let resolved = |fits: &[&Value]| fits.iter().filter(|x| x["resolved"] == true).count();
    let sysid: Vec<PathBuf> = (1..=9).map(|n| data.join(format!("sysid/trial_{n}.txt"))).collect();
    let js = json(&["fit-regulator", "--json"], &sysid);
    let sysid_fits: Vec<&Value> = js["logs"].as_array().unwrap().iter().map(|l| &l["fit"]).collect();
    let want = format!(
        "`softsmart fit-regulator` finds on the `0531` smc_contact, nssmc_contact and smc_base logs: fill {fl:.2}–{fh:.2} s, \
         vent {vl:.2}–{vh:.2} s, delay {:.0}–{:.0} ms; {} of these {} logs resolve it, and {} of the nine `sysid` \
         excitation trials.\n",
        dl * 1e3,
        dh * 1e3,
        resolved(&fits),
        fits.len(),
        resolved(&sysid_fits),
    );
    expect_block("regulator-fit", &want);
    // The prose after it: the logs whose delay the table says is not pinned.
    let noise = softsmart_sim::regulator_fit::PRESSURE_NOISE_PSI;
    let unpinned = |fits: &[&Value]| fits.iter().filter(|x| f(&x["rise_psi"][2]) < noise).count();
    let (u_sysid, u_0531) = (unpinned(&sysid_fits), unpinned(&fits));
    let all = if u_sysid == sysid_fits.len() { "all nine".to_string() } else { format!("{u_sysid} of the nine") };
    let said = format!("({all} excitation trials, {u_0531} of the nine `0531` logs)");
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
    // And the longest delay an excitation trial's flat valley gave.
    let wander = sysid_fits.iter().map(|x| f(&x["delay"])).fold(0.0, f64::max);
    let said = format!("(an excitation trial's fit wanders to {:.0} ms;", 1e3 * wander);
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
}

/// The identification table (`identify --leave-one-out`) and the validation figures (`validate`).
#[test]
fn identification_and_validation() {
    let Some(data) = authors_data_or_skip("readme identification_and_validation") else { return };
    let trials: Vec<PathBuf> = (1..=9).map(|n| data.join(format!("sysid/trial_{n}.txt"))).collect();
    let model = std::env::temp_dir().join(format!("softsmart-readme-model-{}.toml", std::process::id()));
    let model_s = model.display().to_string();
    let j = json(&["identify", "--class", "constant", "--leave-one-out", "--json", "--out", &model_s], &trials);
    assert_eq!(j["model_class"], "constant");
    let rep = &j["report"];
    assert_eq!(rep["sign"], j["preferred_sign"]);
    let loo = j["leave_one_out_fit_percent"].as_array().unwrap();
    let mut want = String::from(
        "| trial | k | d | α | fit % | condition number | leave-one-out fit % |\n|---|---|---|---|---|---|---|\n",
    );
    for (i, t) in rep["per_trial"].as_array().unwrap().iter().enumerate() {
        let p = &t["params"];
        want.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.1} | {:.0} | {:.1} |\n",
            i + 1,
            f(&p["k"]),
            f(&p["d"]),
            f(&p["alpha"]),
            f(&t["fit_percent"][0]),
            f(&t["condition_number"]),
            f(&loo[i])
        ));
    }
    let loo_v: Vec<f64> = loo.iter().map(f).collect();
    let (ll, lh) = span(&loo_v);
    want.push_str(&format!(
        "\nLeave-one-out fit: {ll:.0}–{lh:.0} % (mean {:.0} %).\n",
        loo_v.iter().sum::<f64>() / loo_v.len() as f64
    ));
    expect_block("identify-table", &want);

    // The classes side by side (the same run: `--leave-one-out` fits every class).
    let classes = j["classes"].as_array().unwrap();
    let mut want = String::from(
        "| model class | parameters | pooled RMS (rad) | leave-one-out fit %: mean | lowest (trial) | AIC | BIC | condition number |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let mut best = ("", f64::NEG_INFINITY);
    for c in classes {
        let per: Vec<f64> = c["leave_one_out_fit_percent"].as_array().unwrap().iter().map(f).collect();
        let (lo, at) =
            per.iter().enumerate().fold((f64::INFINITY, 0), |m, (i, &v)| if v < m.0 { (v, i + 1) } else { m });
        let mean = f(&c["leave_one_out_mean_percent"]);
        let name = c["model_class"].as_str().unwrap();
        if mean > best.1 {
            best = (name, mean);
        }
        want.push_str(&format!(
            "| {name} | {} | {:.4} | {mean:.1} | {lo:.1} ({at}) | {:.0} | {:.0} | {:.0} |\n",
            c["parameters"],
            f(&c["pooled"]["rms_rad"]),
            f(&c["aic"]),
            f(&c["bic"]),
            f(&c["pooled"]["condition_number"]),
        ));
    }
    assert_eq!(best.0, softsmart_ident::protocol::DEFAULT_CLASS.name(), "the default class generalises best");
    want.push_str(&format!(
        "\nThe default class, `{}`, has the highest mean leave-one-out fit ({} rows).\n",
        best.0, classes[0]["pooled"]["rows"]
    ));
    expect_block("identify-classes", &want);

    let p = &rep["pooled"]["params"];
    let s = |k: &str, w: &str| f(&rep[k][w]);
    let h = |k: &str| f(&j["half_trial"][k]["authors_delta"]);
    assert_eq!(j["leave_one_out_fit_percent"], classes[0]["leave_one_out_fit_percent"]);
    let want = format!(
        "| | k (N·m/rad) | d (N·m·s/rad) | α (N·m/MPa) |\n|---|---|---|---|\n\
         | paper: mean | {} | {} | {} |\n\
         | ours: mean of the nine per-trial fits | {:.3} | {:.3} | {:.3} |\n\
         | ours: 95 % half-width (t₈ = {:.3}) | {:.3} | {:.3} | {:.3} |\n\
         | ours: pooled fit (the model file's nominal) | {:.3} | {:.3} | {:.3} |\n\
         | paper: Δ (the authors' formula) | {} | {} | {} |\n\
         | ours: the authors' formula over 18 half-trial fits | {:.3} | {:.3} | {:.3} |\n",
        softsmart_model::paper::IDENTIFIED.k,
        softsmart_model::paper::IDENTIFIED.d,
        softsmart_model::paper::IDENTIFIED.alpha,
        s("k", "mean"),
        s("d", "mean"),
        s("alpha", "mean"),
        softsmart_ident::stats::t975(8),
        s("k", "half_width_95"),
        s("d", "half_width_95"),
        s("alpha", "half_width_95"),
        f(&p["k"]),
        f(&p["d"]),
        f(&p["alpha"]),
        softsmart_model::paper::IDENTIFIED.k_bound,
        softsmart_model::paper::IDENTIFIED.d_bound,
        softsmart_model::paper::IDENTIFIED.alpha_bound,
        h("k"),
        h("d"),
        h("alpha"),
    );
    expect_block("identify-summary", &want);

    let v = json(&["validate", "--json", &model_s], &trials);
    let _ = std::fs::remove_file(&model);
    let t = v["trials"].as_array().unwrap();
    let col = |k: &str, scale: f64| span(&t.iter().map(|x| f(&x[k]) * scale).collect::<Vec<_>>());
    let ((a, b), (c, d), (e, g), (h1, h2)) =
        (col("fit_percent", 1.0), col("rmse_rad", 1.0), col("fk_error_extended", 100.0), col("fk_error_pcc", 100.0));
    let under3 = t.iter().filter(|x| f(&x["fk_error_extended"]) < 0.03).count();
    let want = format!(
        "With the pooled model on all nine trials: fit {a:.0}–{b:.0} %, RMSE {c:.3}–{d:.3} rad; forward kinematics \
         **{e:.1}–{g:.1} % with the extended model against {h1:.1}–{h2:.1} % with PCC** (the paper's Fig. 3: under 3 %; \
         {under3} of nine trials are).\n"
    );
    expect_block("validate", &want);
}

/// The controllers on the better model (issue 12, item 4): SMART replayed over the six free-motion `0531` logs with
/// the nominal model of each class, as `identify` writes it.
#[test]
fn nominal_model_of_each_class_in_free_motion() {
    let Some(data) = authors_data_or_skip("readme nominal_model_of_each_class_in_free_motion") else { return };
    let trials: Vec<PathBuf> = (1..=9).map(|n| data.join(format!("sysid/trial_{n}.txt"))).collect();
    let dir = std::env::temp_dir().join(format!("softsmart-readme-nominal-{}", std::process::id()));
    let hyst = dir.join("hysteresis.toml");
    let _ = json(&["identify", "--json", "--out", hyst.to_str().unwrap()], &trials);
    let models = [root().join("settings/identified-sysid.toml"), hyst];
    let mut want = String::from(
        "| free-motion log | τ̂ sd (N·m): constant / hysteresis | p99 of abs τ̂ (N·m) | SMART's first detection (s) |\n|---|---|---|---|\n",
    );
    let (mut ratios, mut false_detections) = (Vec::new(), [0, 0]);
    for file in logs(&data, &["ndob_base", "smc_base"]) {
        let r: Vec<Value> = models
            .iter()
            .map(|m| {
                let out = dir.join("replay");
                let args =
                    ["replay", "--controller", "smart", "--model", m.to_str().unwrap(), "--out", out.to_str().unwrap()];
                json(&args, std::slice::from_ref(&file))
            })
            .collect();
        let det = |v: &Value| v["first_detection_replay_s"].as_f64().map_or("none".to_string(), |t| format!("{t:.1}"));
        ratios.push(f(&r[0]["tau_hat_tracking_sd_nm"]) / f(&r[1]["tau_hat_tracking_sd_nm"]));
        for (i, v) in r.iter().enumerate() {
            false_detections[i] += usize::from(v["first_detection_replay_s"].is_f64());
        }
        let name = file.display().to_string();
        let name = name.rsplit('/').take(2).collect::<Vec<_>>();
        want.push_str(&format!(
            "| {}/{} | {:.3} / {:.3} | {:.3} / {:.3} | {} / {} |\n",
            name[1],
            name[0],
            f(&r[0]["tau_hat_tracking_sd_nm"]),
            f(&r[1]["tau_hat_tracking_sd_nm"]),
            f(&r[0]["tau_hat_tracking_p99_nm"]),
            f(&r[1]["tau_hat_tracking_p99_nm"]),
            det(&r[0]),
            det(&r[1]),
        ));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (lo, hi) = span(&ratios);
    // The sentence says "smaller": it has to be, on every log.
    assert!(lo > 1.0, "the hysteresis class's spread is not smaller on every log: {ratios:?}");
    want.push_str(&format!(
        "\nWith the hysteresis class τ̂'s spread is {lo:.1}–{hi:.1} times smaller; SMART detects a contact that is not \
         there in {} of the six free-motion logs, against {} with the constant class.\n",
        false_detections[1], false_detections[0]
    ));
    expect_block("nominal-model", &want);
}

/// `validate-sim --k-fold 3` on the six `0531` contact logs: the plant fitted in and out of sample (README).
#[test]
fn plant_fit_k_fold() {
    let Some(data) = authors_data_or_skip("readme plant_fit_k_fold") else { return };
    let j = json(&["validate-sim", "--k-fold", "3", "--json"], &logs(&data, &["smc_contact", "nssmc_contact"]));
    let o = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{x:.3}"));
    let mut want = String::from(
        "| log | fold | θ rms in / out (rad) | MPO log / in / out (rad) | detection log / in / out (s) |\n|---|---|---|---|---|\n",
    );
    for g in j["logs"].as_array().unwrap() {
        let (a, b) = (&g["in_sample"], &g["out_of_sample"]);
        let file = a["file"].as_str().unwrap();
        let name = file.rsplit('/').take(2).collect::<Vec<_>>();
        want.push_str(&format!(
            "| {}/{} | {} | {:.4} / {:.4} | {} / {} / {} | {} / {} / {} |\n",
            name[1],
            name[0],
            f(&g["fold"]) as usize + 1,
            f(&a["theta_rms_rad"]),
            f(&b["theta_rms_rad"]),
            o(&a["mpo_log_rad"]),
            o(&a["mpo_sim_rad"]),
            o(&b["mpo_sim_rad"]),
            o(&a["detection_log_s"]),
            o(&a["detection_sim_s"]),
            o(&b["detection_sim_s"]),
        ));
    }
    let fits = std::iter::once(("all six logs".to_string(), &j["all"]))
        .chain(j["folds"].as_array().unwrap().iter().enumerate().map(|(i, f)| (format!("all but fold {}", i + 1), f)));
    want.push('\n');
    for (name, p) in fits {
        let r = &p["regulator"];
        want.push_str(&format!(
            "- fitted on {name}: d_fast {:.3} N·m·s/rad, v_knee {:.2} rad/s, fill {:.2} s, vent {:.2} s, delay {:.1} ms, cost {:.4} rad.\n",
            f(&p["fast_damping"]),
            f(&p["damping_knee"]),
            f(&r[0]),
            f(&r[1]),
            1e3 * f(&r[2]),
            f(&p["cost_rad"]),
        ));
    }
    // README's reading of the block: out of sample the θ RMS is what it is in sample (within a quarter), and the
    // fits lie along a ridge (a lower d_fast with a later knee).
    for g in j["logs"].as_array().unwrap() {
        let (a, b) = (f(&g["in_sample"]["theta_rms_rad"]), f(&g["out_of_sample"]["theta_rms_rad"]));
        assert!(b <= 1.25 * a, "{}: θ RMS {b} out of sample against {a} in sample", g["in_sample"]["file"]);
    }
    let mut ridge: Vec<(f64, f64)> = std::iter::once(&j["all"])
        .chain(j["folds"].as_array().unwrap())
        .map(|p| (f(&p["fast_damping"]), f(&p["damping_knee"])))
        .collect();
    ridge.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(ridge.windows(2).all(|w| w[1].1 < w[0].1), "not a ridge of d_fast against v_knee: {ridge:?}");
    // Each fit resolves d_fast alone: half or twice it raises the cost by 30 mrad or more (36 measured).
    for p in std::iter::once(&j["all"]).chain(j["folds"].as_array().unwrap()) {
        let rise = p["damping_rise_rad"].as_array().unwrap().iter().map(f).fold(f64::INFINITY, f64::min);
        assert!(p["damping"] == "fitted" && rise >= 0.030, "{p}");
    }
    expect_block("plant-fit", &want);
}

/// `validate-sim` on the `0531` logs.
#[test]
fn validate_sim_table() {
    let Some(data) = authors_data_or_skip("readme validate_sim_table") else { return };
    let sets = ["smc_contact", "nssmc_contact", "smc_base", "ndob_base", "ndob_contact"];
    let j = json(&["validate-sim", "--json"], &logs(&data, &sets));
    let l = j["logs"].as_array().unwrap();
    let mut want = String::from(
        "| log | controller | θ rms (rad) | pm1 rms (psi) | MPO log / sim (rad) | detection log / sim (s) |\n|---|---|---|---|---|---|\n",
    );
    let opt = |v: &Value, p: usize| if v.is_null() { "none".to_string() } else { format!("{:.p$}", f(v)) };
    for s in sets {
        let rows: Vec<&Value> = l.iter().filter(|x| x["file"].as_str().unwrap().contains(&format!("/{s}/"))).collect();
        let join = |g: &dyn Fn(&Value) -> String| rows.iter().map(|x| g(x)).collect::<Vec<_>>().join(", ");
        let pair = |a: &str, b: &str, p: usize| {
            if rows.iter().all(|x| x[a].is_null() && x[b].is_null()) {
                "–".to_string()
            } else {
                join(&|x| format!("{} / {}", opt(&x[a], p), opt(&x[b], p)))
            }
        };
        want.push_str(&format!(
            "| {s} 1, 2, 3 | {} | {} | {} | {} | {} |\n",
            rows[0]["controller"].as_str().unwrap(),
            join(&|x| format!("{:.3}", f(&x["theta_rms_rad"]))),
            join(&|x| format!("{:.1}", f(&x["pm1_rms_psi"]))),
            pair("mpo_log_rad", "mpo_sim_rad", 3),
            pair("detection_log_s", "detection_sim_s", 2),
        ));
    }
    let (mut mpo, mut det): (f64, f64) = (0.0, 0.0);
    for x in l.iter().filter(|x| {
        let n = x["file"].as_str().unwrap();
        n.contains("/smc_contact/") || n.contains("/nssmc_contact/")
    }) {
        if !x["mpo_log_rad"].is_null() && !x["mpo_sim_rad"].is_null() {
            mpo = mpo.max((f(&x["mpo_log_rad"]) - f(&x["mpo_sim_rad"])).abs());
        }
        if !x["detection_log_s"].is_null() && !x["detection_sim_s"].is_null() {
            det = det.max((f(&x["detection_log_s"]) - f(&x["detection_sim_s"])).abs());
        }
    }
    want.push_str(&format!(
        "\nEvery release overshoot of the stiff-obstacle study is within {mpo:.3} rad of the log's and every SMART \
         detection within {det:.2} s.\n"
    ));
    expect_block("validate-sim", &want);
}

/// An operating point of `study.json` in words.
fn point_line(p: &Value) -> String {
    let n = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{x:.2}"));
    format!(
        "{} {}: {}/{} contacts detected, latency p50 {} s, p90 {} s, peak force p50 {} N, max {} N, {} false detections ({} per hour)",
        p["threshold_nm"],
        p["threshold_unit"].as_str().unwrap(),
        p["detected"],
        p["contact_trials"],
        n(&p["latency_s"]["p50"]),
        n(&p["latency_s"]["p90"]),
        n(&p["peak_force_n"]["p50"]),
        n(&p["peak_force_n"]["max"]),
        p["false_detections"],
        // A rate under 0.1 per hour that is not zero keeps its digits: 1 in 60 h is not "0.0 per hour".
        match f(&p["false_detections_per_hour"]) {
            r if r > 0.0 && r < 0.1 => format!("{r:.3}"),
            r => format!("{r:.1}"),
        }
    )
}

/// The study on the model file of `identify`'s default class (README, "On the default class's model"): its bounds
/// against the constant class's, per detector the point that detects nine contacts in ten with the fewest false
/// detections, and the plants whose obstacle the arm never reached against the trials' own static gains; then the
/// same study with the plants drawn like the trials (`--plants trials`), every obstacle reached.
#[test]
fn detection_study_on_the_default_class_model() {
    let Some(data) = authors_data_or_skip("readme detection_study_on_the_default_class_model") else { return };
    let trials: Vec<PathBuf> = (1..=9).map(|n| data.join(format!("sysid/trial_{n}.txt"))).collect();
    let model = std::env::temp_dir().join(format!("softsmart-readme-default-class-{}.toml", std::process::id()));
    let j = json(&["identify", "--json", "--out", model.to_str().unwrap()], &trials);
    assert_eq!(j["model_class"], softsmart_ident::protocol::DEFAULT_CLASS.name());
    // Each study's chosen point as settings (its `settings.toml`), kept beside the model: the held-out seeds run
    // SMART with that of the study drawn like the trials.
    let chosen_of = |tag: &str| model.with_extension(format!("{tag}.settings.toml"));
    let chosen = chosen_of("default-class-trials");
    let run = |tag: &str, extra: &[&str]| {
        let (s, out) = study(tag, &[&["--model", model.to_str().unwrap()], extra].concat());
        let records: Value = serde_json::from_str(&std::fs::read_to_string(out.join("trials.json")).unwrap()).unwrap();
        std::fs::copy(out.join("settings.toml"), chosen_of(tag)).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        (s, records)
    };
    let ((s, records), (st, records_t)) =
        (run("default-class", &[]), run("default-class-trials", &["--plants", "trials"]));
    let settings = root().join("settings/change-trials.toml");
    let discounted =
        ["--model", model.to_str().unwrap(), "--plants", "trials", "--settings", settings.to_str().unwrap()];
    let (sd, _) = run("default-class-trials-discount", &discounted[2..]);
    // The same on two seeds the sweep's point was not chosen on, and SMART with that point's settings there.
    let at_chosen = ["--model", model.to_str().unwrap(), "--plants", "trials", "--settings", chosen.to_str().unwrap()];
    let held_out: Vec<(&str, Value, Value)> = ["8", "9"]
        .into_iter()
        .map(|seed| {
            let (s, out) = study_seed(&format!("default-class-trials-discount-{seed}"), seed, &discounted);
            let (c, out_c) = study_seed(&format!("default-class-trials-chosen-{seed}"), seed, &at_chosen);
            let _ = (std::fs::remove_dir_all(&out), std::fs::remove_dir_all(&out_c));
            (seed, s, c)
        })
        .collect();
    let written: softsmart_model::Model = toml::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let text = std::fs::read_to_string(root().join("settings/identified-sysid.toml")).unwrap();
    let constant: softsmart_model::Model = toml::from_str(&text).unwrap();
    let share = |m: &softsmart_model::Model| {
        let i = m.identified;
        [i.k_bound / i.k, i.d_bound / i.d, i.alpha_bound / i.alpha].map(|x| 100.0 * x)
    };
    let (h, c) = (share(&written), share(&constant));
    let per_trial = j["report"]["per_trial"].as_array().unwrap();
    let (lo, hi) = span(&per_trial.iter().map(|t| f(&t["condition_number"])).collect::<Vec<_>>());
    let gains = span(&per_trial.iter().map(|t| f(&t["params"]["alpha"]) / f(&t["params"]["k"])).collect::<Vec<_>>());
    let i = written.identified;
    let wider = (0..3).filter(|&n| h[n] > c[n]).count();
    let mut want = format!(
        "The model file: nominal k {:.3}, d {:.3}, α {:.3}; bounds ± {:.3}, ± {:.3}, ± {:.3}, {:.0} %, {:.0} % and {:.0} % \
         of them (the constant class's file, `settings/identified-sysid.toml`: {:.0} %, {:.0} %, {:.0} %, wider here for \
         {wider} of the three); per-trial condition numbers {lo:.0}–{hi:.0}.\n\n",
        i.k, i.d, i.alpha, i.k_bound, i.d_bound, i.alpha_bound, h[0], h[1], h[2], c[0], c[1], c[2]
    );
    let spec = softsmart_study::StudySpec::new(1000, 7, None, Some(written));
    let (block, never, outside) = default_class_study(&s, &records, &spec, gains);
    want.push_str(&block);
    // README's prose after the block: the bounds are a half or more of the nominal values, and the plants that never
    // reached their obstacle are at the box's weak end, below every trial's gain.
    assert!(h.iter().all(|&x| x >= 50.0), "bounds {h:?} % of nominal");
    assert!(never.is_empty() || never.iter().all(|&g| g < gains.0), "unreached gains {never:?}, trials' {gains:?}");
    // ... and the knee, resting on the plant's own rate, is the chosen point: most contacts, fewer than nine in ten,
    // without a false detection.
    let d = &s["default"];
    let share = d["detected"].as_u64().unwrap() as f64 / d["contact_trials"].as_u64().unwrap() as f64;
    assert!(d["detector"] == "change-2deg-knee" && d["false_detections"] == 0 && share > 0.5 && share < 0.9, "{d}");
    expect_block("study-default-class", &want);
    // Drawn like the trials: every obstacle reached, fewer plants outside the trials' gains, and detectors that
    // discount nothing (the threshold, CUSUM) then find nine contacts in ten with few false detections.
    let spec_t = spec.clone().with_plants(softsmart_study::Plants::Trials);
    let (block, never_t, outside_t) = default_class_study(&st, &records_t, &spec_t, gains);
    assert!(never_t.is_empty() && outside_t < outside / 2.0, "{} unreached, {outside_t} outside", never_t.len());
    // The correlation README gives for the shared trials, of the constant class's file (the study's default).
    let t = constant.identified.trial_spread.expect("identify writes the trials' spread");
    let r = t.log_cov[0][2] / (t.log_cov[0][0] * t.log_cov[2][2]).sqrt();
    let said = format!("on the shared trials ln k and ln α correlate at {r:.2}");
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
    // README's prose after it: the chosen point detects nine in ten without a false detection, `change` at none.
    let dt = &st["default"];
    assert!(
        dt["false_detections"] == 0
            && 10 * dt["detected"].as_u64().unwrap() >= 9 * dt["contact_trials"].as_u64().unwrap()
    );
    assert!(block.contains("| change-1deg | none |") && block.contains("| change-2deg | none |"), "{block}");
    // ... with its knee `change` does, without a false detection but late (a median over 1 s).
    let knee = st["detectors"].as_array().unwrap().iter().find(|d| d["name"] == "change-2deg-knee").unwrap();
    assert!(knee["operating_points"].as_array().unwrap().iter().any(|p| p["false_detections"] == 0
        && 10 * p["detected"].as_u64().unwrap() >= 9 * p["contact_trials"].as_u64().unwrap()
        && f(&p["latency_s"]["p50"]) > 1.0));
    expect_block("study-default-class-trials", &block);
    // The trials' discount: the chosen point is one of its sweeps, and SMART switching with the default `change`
    // detector discounting the trials' spread (`settings/change-trials.toml`) finds the contacts its bounds' version
    // missed on the same trials, without a false detection.
    assert!(dt["detector"].as_str().unwrap().ends_with("-trials"), "{}", dt["detector"]);
    // README's figures of the discount: α's and d's conditional spreads against the bounds, and the zero-false floor
    // between the sweep's two lowest points.
    use softsmart_control::detector::{Discount, Discounts};
    let (bd, td) = (Discounts::of(&i, Discount::Bounds).unwrap(), Discounts::of(&i, Discount::Trials).unwrap());
    let said = format!(
        "On this file that is {:.0} % of α and {:.0} % of d, against the bounds' {:.0} % and {:.0} %.",
        100.0 * td.input_share,
        100.0 * td.damping_bound / i.d,
        100.0 * bd.input_share,
        100.0 * bd.damping_bound / i.d
    );
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
    let points = |name: &str| {
        let d = st["detectors"].as_array().unwrap().iter().find(|d| d["name"] == name).unwrap().clone();
        d["operating_points"].as_array().unwrap().clone()
    };
    for name in ["change-1deg-trials", "change-2deg-trials"] {
        let p = points(name);
        assert!(p[0]["threshold_nm"] == 0.0025 && p[0]["false_detections"].as_u64() > Some(0), "{name}: {}", p[0]);
    }
    let p = &points("change-1deg-trials")[1];
    assert!(p["threshold_nm"] == 0.005 && p["false_detections"] == 0 && p["detected"] == p["contact_trials"], "{p}");
    let (m, bounds) = (&sd["smart"], &st["smart"]);
    assert_eq!(m["detector"]["discount"], "trials");
    assert!(m["false_detections"] == 0 && m["detected"].as_u64() > bounds["detected"].as_u64(), "{m} against {bounds}");
    let want = format!(
        "SMART switching with `settings/change-trials.toml`: {}; with its bounds' discount, {}/{}.\n",
        smart_outcome(m),
        bounds["detected"],
        bounds["contact_trials"]
    );
    expect_block("study-trials-discount", &want);
    let (name, threshold) = (dt["detector"].as_str().unwrap(), &dt["threshold_nm"]);
    let mut want = String::new();
    let at: softsmart_control::Settings = toml::from_str(&std::fs::read_to_string(&chosen).unwrap()).unwrap();
    assert_eq!(detector_threshold(&at), f(threshold), "settings.toml holds the chosen point");
    for (seed, s, c) in &held_out {
        let det = s["detectors"].as_array().unwrap().iter().find(|d| d["name"] == name).unwrap();
        let p = det["operating_points"].as_array().unwrap().iter().find(|p| &p["threshold_nm"] == threshold).unwrap();
        // README's prose after the block: the point detects every contact without a false detection, the file at
        // the default threshold misses a few, later.
        let sm = &s["smart"];
        assert!(p["detected"] == p["contact_trials"] && p["false_detections"] == 0, "seed {seed}: {p}");
        assert!(
            sm["detected"].as_u64() < sm["contact_trials"].as_u64()
                && f(&sm["latency_s"]["p50"]) > f(&p["latency_s"]["p50"])
        );
        // README's prose after the block: SMART with the chosen point's settings switches where the point fired on
        // the seeds it was not chosen on too, and is back in tracking after every contact.
        let sc = &c["smart"];
        assert!(sc["detected"] == p["detected"] && sc["false_detections"] == p["false_detections"], "seed {seed}");
        assert!(sc["latency_s"] == p["latency_s"] && sc["back_in_tracking"] == sc["contact_trials"], "seed {seed}");
        want.push_str(&format!(
            "- `--seed {seed}`: `{name}` at {}; SMART switching with `settings/change-trials.toml`: {}; with the \
             seed-7 study's `settings.toml`: {}.\n",
            point_line(p),
            smart_outcome(&s["smart"]),
            smart_outcome(sc)
        ));
    }
    expect_block("study-trials-discount-held-out", &want);
    // Tuned for this model (settings/tuned-hysteresis-trials.toml, made by README's `tune` command from it): on the
    // study's seed and a held-out one, against the file it started from on the same trials.
    let text = std::fs::read_to_string(root().join("settings/tuned-hysteresis-trials.toml")).unwrap();
    let tuned: softsmart_control::Settings = toml::from_str(&text).unwrap();
    assert_eq!(
        tuned.model, written,
        "settings/tuned-hysteresis-trials.toml was tuned on another model: run README's tune again"
    );
    let header: Value = serde_json::from_str(text.lines().next().unwrap().split_once(": ").unwrap().1).unwrap();
    let said = format!("trials --out settings/tuned-hysteresis-trials.toml` ({} evaluations", header["evaluations"]);
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
    let tuned_file = root().join("settings/tuned-hysteresis-trials.toml");
    let with_tuned =
        ["--model", model.to_str().unwrap(), "--plants", "trials", "--settings", tuned_file.to_str().unwrap()];
    let th = detector_threshold(&tuned);
    let started_from: softsmart_control::Settings =
        toml::from_str(&std::fs::read_to_string(&settings).unwrap()).unwrap();
    let mut want = format!(
        "Tuned: λ = {:.1} 1/s, k_sf = {:.1} 1/s, η = {:.1} rad/s², k_w = {:.2} 1/s, `change` threshold {th:.4} N·m (the file's {}).\n",
        tuned.law.lambda,
        tuned.law.k_sf,
        tuned.law.eta,
        tuned.observer.k_w,
        detector_threshold(&started_from),
    );
    let mut out_of_tracking = Vec::new();
    for (seed, started) in [("7", &sd), ("8", &held_out[0].1)] {
        let (t, out) = study_seed(&format!("default-class-trials-tuned-{seed}"), seed, &with_tuned);
        let _ = std::fs::remove_dir_all(&out);
        let (mt, ms) = (&t["smart"], &started["smart"]);
        // README's prose: no false detection, every contact detected, sooner and with less force than with the file
        // it started from.
        assert!(mt["false_detections"] == 0 && mt["detected"] == mt["contact_trials"], "seed {seed}: {mt}");
        assert!(mt["detected"].as_u64() >= ms["detected"].as_u64());
        assert!(f(&mt["latency_s"]["p50"]) < f(&ms["latency_s"]["p50"]), "seed {seed}");
        assert!(f(&mt["peak_force_n"]["max"]) < f(&ms["peak_force_n"]["max"]), "seed {seed}");
        if seed == "7" {
            let said = format!("every contact, no false detection, a median {:.1} s", f(&mt["latency_s"]["p50"]));
            assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
        }
        want.push_str(&format!("- `--seed {seed}`: {}.\n", smart_outcome(mt)));
        out_of_tracking.push(mt["contact_trials"].as_u64().unwrap() - mt["back_in_tracking"].as_u64().unwrap());
    }
    if out_of_tracking.iter().any(|&n| n > 0) {
        want.push_str(&format!(
            "\nNot back in tracking at the end: {} contact trials of the two seeds.\n",
            out_of_tracking.iter().map(u64::to_string).collect::<Vec<_>>().join(" and ")
        ));
    }
    // README's prose: the tuner charges a failed release, and none of its training trials failed one.
    let training = softsmart_study::StudySpec::new(100, 1, Some(tuned), Some(written))
        .with_plants(softsmart_study::Plants::Trials);
    assert_eq!(softsmart_study::tune::score(&training, &tuned, 1, 100).unwrap().not_back_in_tracking, 0);
    expect_block("study-trials-tuned", &want);
    // README's prose quotes the chosen point and the file's outcome, and the file's false detections on the
    // default study's box of plants.
    let said = readme().replace('\n', " ");
    let n = |v: &Value| format!("{:.2}", f(v));
    for quote in [
        format!(
            "in a median {} s and at {} N at most until detection",
            n(&dt["latency_s"]["p50"]),
            n(&dt["peak_force_n"]["max"])
        ),
        format!(
            "detects later (a median {} s) and lets the arm press harder (up to {} N)",
            n(&m["latency_s"]["p50"]),
            n(&m["peak_force_n"]["max"])
        ),
    ] {
        assert!(said.contains(&quote), "README should say {quote:?}");
    }
    let (b, out) = study("box-trials-discount", &["--settings", settings.to_str().unwrap()]);
    let _ = std::fs::remove_dir_all(&out);
    let quote = format!(
        "gives SMART {} false detections in {} free trials, against none with the bounds' discount",
        b["smart"]["false_detections"], b["smart"]["free_trials"]
    );
    assert!(said.contains(&quote) && b["smart"]["false_detections"].as_u64() > Some(0), "README should say {quote:?}");
    for tag in ["default-class", "default-class-trials", "default-class-trials-discount"] {
        let _ = std::fs::remove_file(chosen_of(tag));
    }
    let _ = std::fs::remove_file(&model);
}

/// The block of a study on the default class's model: counts, the chosen point, per detector its point detecting
/// nine contacts in ten with the fewest false detections, the clean detectors, SMART's own switching and the drawn
/// plants' static gains α/k against the trials' (`gains`); with the unreached plants' gains and the share outside.
fn default_class_study(
    s: &Value,
    records: &Value,
    spec: &softsmart_study::StudySpec,
    gains: (f64, f64),
) -> (String, Vec<f64>, f64) {
    let d = &s["default"];
    let mut want = format!(
        "Over {} trials ({} with a contact, {} free, {} with an obstacle the arm never reached), the chosen point is \
         `{}` at {}.\n\n| detector | its point detecting at least 90 % of the contacts, with the fewest false \
         detections |\n|---|---|\n",
        s["trials"],
        d["contact_trials"],
        d["free_trials"],
        s["unreached_obstacle_trials"],
        d["detector"].as_str().unwrap(),
        point_line(d)
    );
    let mut clean = Vec::new();
    for det in s["detectors"].as_array().unwrap() {
        let points = det["operating_points"].as_array().unwrap();
        let nine_in_ten =
            |p: &&Value| 10 * p["detected"].as_u64().unwrap() >= 9 * p["contact_trials"].as_u64().unwrap();
        let best = points.iter().filter(nine_in_ten).min_by_key(|p| p["false_detections"].as_u64().unwrap());
        let name = det["name"].as_str().unwrap();
        want.push_str(&format!("| {name} | {} |\n", best.map_or("none".into(), point_line)));
        if points.iter().any(|p| p["false_detections"] == 0 && p["detected"] == p["contact_trials"]) {
            clean.push(format!("`{name}`"));
        }
    }
    let m = &s["smart"];
    want.push_str(&format!(
        "\nDetectors that detect every contact without a false detection: {}. SMART with its default detector, \
         switching: {}/{} contacts detected, {} false detections, back in tracking at the end of {}/{} contact trials.\n",
        if clean.is_empty() { "none".to_string() } else { clean.join(", ") },
        m["detected"],
        m["contact_trials"],
        m["false_detections"],
        m["back_in_tracking"],
        m["contact_trials"]
    ));
    // The plants the study drew, from its spec (seed, trial): the static gain α/k of those whose obstacle the arm
    // never reached, and of all the obstacle trials, against the nine trials' own.
    let (mut never, mut all) = (Vec::new(), Vec::new());
    for r in records["records"].as_array().unwrap() {
        let draw = spec.draw(r["index"].as_u64().unwrap() as u32);
        if !draw.free {
            all.push(draw.alpha / draw.k);
            if r["free"] == true {
                never.push(draw.alpha / draw.k);
            }
        }
    }
    assert_eq!(never.len() as u64, s["unreached_obstacle_trials"].as_u64().unwrap());
    let ((a_lo, a_hi), (g_lo, g_hi)) = (span(&all), gains);
    let outside = all.iter().filter(|&&g| g < g_lo || g > g_hi).count() as f64 / all.len() as f64;
    let head = if never.is_empty() {
        "The arm reached every obstacle. The static gains α/k of the obstacle trials' plants are".to_string()
    } else {
        let (n_lo, n_hi) = span(&never);
        format!(
            "The plants whose obstacle the arm never reached have a static gain α/k of {n_lo:.2}–{n_hi:.2}, and \
             those of all obstacle trials"
        )
    };
    want.push_str(&format!(
        "\n{head} {a_lo:.2}–{a_hi:.2}; the nine trials' own fits give {g_lo:.2}–{g_hi:.2}; {:.0} % of the obstacle \
         trials' plants have a gain outside that range.\n",
        100.0 * outside
    ));
    (want, never, outside)
}

/// The better of two operating points: more contacts detected, then the lower p90 latency (the study's rule).
fn best_first(a: &Value, b: &Value) -> std::cmp::Ordering {
    let key = |p: &Value| (p["detected"].as_u64().unwrap(), p["latency_s"]["p90"].as_f64().unwrap_or(f64::INFINITY));
    let (ka, kb) = (key(a), key(b));
    kb.0.cmp(&ka.0).then(ka.1.total_cmp(&kb.1))
}

/// The detection study's figures (`study detection --trials 1000 --seed 7`).
#[test]
fn detection_study_figures() {
    let (s, out) = study("default", &[]);
    // README shows the study's figures: the committed ones are this run's, byte for byte (the plots are
    // deterministic: seeded trials, a committed font).
    for (made, shown) in
        [("roc.png", "study-roc.png"), ("latency.png", "study-latency.png"), ("peak-force.png", "study-peak-force.png")]
    {
        let a = std::fs::read(out.join(made)).unwrap();
        let b = std::fs::read(root().join("docs/figures").join(shown)).unwrap();
        assert!(a == b, "docs/figures/{shown} is not what the study draws: copy {made} from the study's folder");
        assert!(readme().contains(&format!("docs/figures/{shown}")), "README should show docs/figures/{shown}");
    }
    let records: Value = serde_json::from_str(&std::fs::read_to_string(out.join("trials.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    slowest_soft_contacts(&s, &records["records"]);
    let fmt = point_line;
    let d = &s["default"];
    let mut want = format!(
        "Over {} trials ({} with a contact, {} free), the chosen point is `{}` at {}.\n\n| detector | its best point without a false detection |\n|---|---|\n",
        s["trials"],
        d["contact_trials"],
        d["free_trials"],
        d["detector"].as_str().unwrap(),
        fmt(d)
    );
    for det in s["detectors"].as_array().unwrap() {
        let best = det["operating_points"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["false_detections"] == 0 && p["detected"].as_u64().unwrap() > 0)
            .min_by(|a, b| best_first(a, b));
        want.push_str(&format!("| {} | {} |\n", det["name"].as_str().unwrap(), best.map_or("none".into(), fmt)));
    }
    let met = |ok: bool| if ok { "met" } else { "not met" };
    let (lat, peak) = (
        d["latency_s"]["p50"].as_f64().unwrap_or(f64::INFINITY),
        d["peak_force_n"]["max"].as_f64().unwrap_or(f64::INFINITY),
    );
    want.push_str(&format!(
        "\nAgainst the targets for the defaults: every contact detected, {}; no false detection, {}; median latency ≤ 1.0 s, {}; peak force ≤ 1.5 N, {}.\n",
        met(d["detected"] == d["contact_trials"]), met(d["false_detections"] == 0), met(lat <= 1.0), met(peak <= 1.5)
    ));
    // SMART itself, switching with its default detector, on the same trials; the default is the study's choice.
    let m = &s["smart"];
    let mut chosen =
        s["detectors"].as_array().unwrap().iter().find(|x| x["name"] == d["detector"]).unwrap()["detector"].clone();
    if chosen["kind"] == "threshold" {
        assert_eq!(f(&d["threshold_nm"]), softsmart_control::Settings::default().switching.tracking_to_compliance_tau);
    } else {
        chosen["threshold"] = d["threshold_nm"].clone();
    }
    assert_eq!(m["detector"], chosen, "SMART's default detector is not the study's chosen point");
    want.push_str(&format!(
        "\nSMART with its default detector ({}), switching: {}/{} contacts detected, latency p50 {} s, p90 {} s, {} false detections, back in tracking at the end of {}/{} contact trials, peak force over the trial p50 {:.2} N, max {:.2} N.\n",
        serde_json::to_string(&m["detector"]).unwrap(),
        m["detected"],
        m["contact_trials"],
        m["latency_s"]["p50"].as_f64().map_or("–".into(), |x| format!("{x:.2}")),
        m["latency_s"]["p90"].as_f64().map_or("–".into(), |x| format!("{x:.2}")),
        m["false_detections"],
        m["back_in_tracking"],
        m["contact_trials"],
        f(&m["peak_force_n"]["p50"]),
        f(&m["peak_force_n"]["max"])
    ));
    // What the counts allow: the study's exact one-sided 95 % bounds, and the watching a tenth of that rate needs.
    let (lo, hi, share) =
        (f(&d["detected_lower95"]), f(&d["false_detections_per_hour_upper95"]), f(&m["false_detection_share_upper95"]));
    let k = d["false_detections"].as_u64().unwrap() as u32;
    assert!(lo < 1.0 && hi > 0.0 && share > 0.0, "a finite study bounds its rates away from 0 and 1");
    // The hours watched, from the bound itself (its definition: the Poisson quantile over the exposure).
    let hours = softsmart_study::bounds::rate_upper(k, 1.0, 0.95) / hi;
    let target = 0.1 * hi;
    let needed = softsmart_study::bounds::rate_upper(0, 1.0, 0.95) / target;
    let trials = needed / (hours / f(&s["trials"]));
    let sig2 = |x: f64| {
        let e = 10f64.powi(x.log10().floor() as i32 - 1);
        (x / e).round() * e
    };
    want.push_str(&format!(
        "\nWhat the counts allow, at 95 % (exact one-sided bounds, `softsmart_study::bounds`): the chosen point detects a contact with a probability of at least {:.2} % and makes fewer than {hi:.2} false detections per hour of motion watched ({k} in {hours:.1} h); SMART switching makes a false detection in at most {:.2} % of trials. With no false detection, a bound of {target:.3} per hour takes {needed:.0} h watched, about {} trials like these.\n",
        100.0 * lo,
        100.0 * share,
        sig2(trials)
    ));
    // The latency's quantiles with their distribution-free 95 % intervals, against the target on the median.
    let iv = |q: &str| {
        let e = &d["latency_interval95_s"][q];
        format!("{:.2} s ({:.2}–{:.2} s)", f(&d["latency_s"][q]), f(&e[0]), f(&e[1]))
    };
    let m50 = &m["latency_interval95_s"]["p50"];
    want.push_str(&format!(
        "\nIts latency, with 95 % intervals (`softsmart_study::bounds`, distribution-free): median {}, p90 {}; SMART switching's median {:.2} s ({:.2}–{:.2} s).\n",
        iv("p50"),
        iv("p90"),
        f(&m["latency_s"]["p50"]),
        f(&m50[0]),
        f(&m50[1])
    ));
    // How close the chosen point sits to its floor: its largest free-motion peak, and what the peaks' tail expects.
    let top = free_peak_max(&s, &d["detector"]);
    let (e, eu) = (f(&d["expected_false"]), f(&d["expected_false_upper95"]));
    assert!(f(&d["threshold_nm"]) > top && e <= eu, "the chosen point has no false detection: above every peak");
    want.push_str(&format!(
        "\nThe chosen point's threshold is {:.2} times the largest free-motion peak of its statistic over these trials ({top:.4} N·m, `free_peak_max`). There the tail of the peaks (`softsmart_study::tail`) expects {e:.2} false detections over these trials, which the count cannot show, and cannot exclude {eu:.2}.\n",
        f(&d["threshold_nm"]) / top
    ));
    // The physical limit: how long the plant's own contact torque takes to reach each level, against the
    // zero-false floor of each detector on τ̂.
    let levels = s["contact_torque_reached"].as_array().unwrap();
    want.push_str(
        "\n| contact torque |τ_c| | contacts reaching it | contact → reaching it, p50 / p90 |\n|---|---|---|\n",
    );
    for l in levels {
        want.push_str(&format!(
            "| {} N·m | {} | {:.2} s / {:.2} s |\n",
            l["level_nm"],
            l["reached"],
            f(&l["latency_s"]["p50"]),
            f(&l["latency_s"]["p90"])
        ));
    }
    let need =
        levels.iter().filter(|l| f(&l["latency_s"]["p50"]) <= 1.0).map(|l| f(&l["level_nm"])).fold(f64::NAN, f64::max);
    let floor = |name: &str| {
        s["detectors"].as_array().unwrap().iter().find(|d| d["name"] == name).and_then(|d| {
            d["operating_points"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["false_detections"] == 0)
                .map(|p| f(&p["threshold_nm"]))
        })
    };
    let reach = |x: f64| {
        levels.iter().find(|l| (f(&l["level_nm"]) - x).abs() < 1e-12).map_or("beyond the table".to_string(), |l| {
            format!("reached by {} contacts, in a median {:.2} s", l["reached"], f(&l["latency_s"]["p50"]))
        })
    };
    let (ft, fc) = (floor("threshold"), floor("change-2deg"));
    let show = |v: Option<f64>| v.map_or("none".to_string(), |x| format!("{x} N·m ({})", reach(x)));
    want.push_str(&format!(
        "\nA detector reading τ̂ cannot detect before the contact torque reaches its zero-false floor: a median latency ≤ 1.0 s needs a floor of at most {need} N·m. The lowest zero-false floor of `threshold` is {}; of `change-2deg`, {}; `change-2deg` then detects in a median {} s.\n",
        show(ft),
        show(fc),
        fc.and_then(|x| {
            s["detectors"].as_array().unwrap().iter().find(|d| d["name"] == "change-2deg").and_then(|d| {
                d["operating_points"].as_array().unwrap().iter().find(|p| (f(&p["threshold_nm"]) - x).abs() < 1e-12)
            })
        })
        .map_or("–".to_string(), |p| format!("{:.2}", f(&p["latency_s"]["p50"])))
    ));
    expect_block("study", &want);
    // README's prose after it ("Which detector wins, and why", "What is left, and why") quotes these figures.
    let every: Vec<&str> = s["detectors"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| {
            x["operating_points"]
                .as_array()
                .unwrap()
                .iter()
                .any(|p| p["false_detections"] == 0 && p["detected"] == p["contact_trials"])
        })
        .map(|x| x["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        every,
        [d["detector"].as_str().unwrap(), "change-2deg-knee"],
        "the only detectors detecting every contact without a false one"
    );
    // "The input's knee": at the default's threshold the knee variant ties it on the rule (the same latencies)
    // and the arm presses less until detection; the rule keeps the first.
    let knee = s["detectors"].as_array().unwrap().iter().find(|x| x["name"] == "change-2deg-knee").unwrap();
    let knee = knee["operating_points"].as_array().unwrap().iter().find(|p| p["threshold_nm"] == d["threshold_nm"]);
    let knee = knee.unwrap();
    assert!(knee["false_detections"] == 0 && knee["detected"] == knee["contact_trials"]);
    assert_eq!(
        (&knee["latency_s"]["p50"], &knee["latency_s"]["p90"]),
        (&d["latency_s"]["p50"], &d["latency_s"]["p90"])
    );
    assert!(f(&knee["peak_force_n"]["max"]) < f(&d["peak_force_n"]["max"]));
    let (ft, fc) = (ft.unwrap(), fc.unwrap());
    assert!(
        f(&m["peak_force_n"]["max"]) > f(&d["peak_force_n"]["max"]) && m["back_in_tracking"] == m["contact_trials"]
    );
    let prose = readme().replace('\n', " ");
    for said in [
        format!(
            "every contact without a false detection, in a median {:.2} s, while the arm presses with {:.2} N (median) and \
             at most {:.2} N until then.",
            f(&d["latency_s"]["p50"]),
            f(&d["peak_force_n"]["p50"]),
            f(&d["peak_force_n"]["max"])
        ),
        format!("`threshold` must sit above it ({ft} N·m)"),
        format!("What makes `change`'s floor {:.0} times lower", ft / fc),
        format!(
            "SMART's peak force over the whole trial ({:.2} N at most, above) exceeds the peak until detection ({:.2} N)",
            f(&m["peak_force_n"]["max"]),
            f(&d["peak_force_n"]["max"])
        ),
        "Every contact trial ends back in tracking.".to_string(),
        format!(
            "Its knee variant keeps a margin there: at most {:.2} N until detection.",
            f(&knee["peak_force_n"]["max"])
        ),
    ] {
        assert!(prose.contains(&said), "README should say {said:?}");
    }
    // SMART per band of obstacle stiffness, as `study detection` prints it after its summary line.
    let o = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
    let bands = s["smart_by_stiffness"].as_array().unwrap();
    let mut want = String::from(
        "| obstacle stiffness | contacts detected | latency p50 / p90 | contact torque reaching the threshold, p50 / p90 | peak force over the trial, p50 / max |\n|---|---|---|---|---|\n",
    );
    for b in bands {
        let e = &b["stiffness_n_per_m"];
        let t = &b["torque_at_threshold_s"];
        want.push_str(&format!(
            "| {:.0}–{:.0} N/m | {}/{} | {} s / {} s | {} s / {} s | {} N / {} N |\n",
            f(&e[0]),
            f(&e[1]),
            b["detected"],
            b["contact_trials"],
            o(&b["latency_s"]["p50"]),
            o(&b["latency_s"]["p90"]),
            o(&t["p50"]),
            o(&t["p90"]),
            o(&b["peak_force_n"]["p50"]),
            o(&b["peak_force_n"]["max"])
        ));
    }
    expect_block("study-by-stiffness", &want);
    // README's prose after it, physics first: a stiffer obstacle loads the threshold sooner (the plant's own torque,
    // whatever the detector); SMART detects latest and presses hardest on the softest, where its own delay beyond
    // that loading (latency − loading, at the median and at p90) is the longest.
    let g = |b: &Value, k: &str, q: &str| f(&b[k][q]);
    let torque: Vec<f64> = bands.iter().map(|b| g(b, "torque_at_threshold_s", "p50")).collect();
    assert!(torque.windows(2).all(|w| w[1] <= w[0]), "stiffer loads sooner: {torque:?}");
    let soft = &bands[0];
    for b in &bands[1..] {
        assert!(g(soft, "latency_s", "p50") > g(b, "latency_s", "p50"));
        assert!(g(soft, "peak_force_n", "max") > g(b, "peak_force_n", "max"));
        for q in ["p50", "p90"] {
            let delay = |b: &Value| g(b, "latency_s", q) - g(b, "torque_at_threshold_s", q);
            assert!(delay(soft) > delay(b), "{q}: {soft} against {b}");
        }
    }
}

/// README's prose under "By obstacle stiffness": the slowest detections of the softest band are obstacles met on
/// the slowest ramp by an actuator well above the nominal one, whose extra torque on the growing input assists the
/// motion in τ̂ and so hides the contact's resistance (the `change` detector discounts the opposite, a weak
/// actuator's share).
fn slowest_soft_contacts(study: &Value, records: &Value) {
    let spec = softsmart_study::StudySpec::new(1000, 7, None, None);
    assert_eq!(study["spec_sha256"], softsmart_study::spec_hash(&spec), "the study is the default one");
    let soft = softsmart_study::STIFFNESS_BANDS[1];
    let mut slow: Vec<(f64, softsmart_study::Draw)> = records
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["free"] == false)
        .map(|r| {
            (r["smart"]["fired"].as_f64().unwrap_or(f64::INFINITY), spec.draw(r["index"].as_u64().unwrap() as u32))
        })
        .filter(|(_, d)| d.stiffness < soft)
        .collect();
    slow.sort_by(|a, b| b.0.total_cmp(&a.0));
    let id = &spec.model.identified;
    let longest = slow.iter().map(|(_, d)| d.ramp).fold(0.0, f64::max);
    for (latency, d) in &slow[..5] {
        assert!(d.ramp == longest && d.alpha >= 1.3 * id.alpha, "{latency} s: {d:?}");
    }
    let said = "The five slowest detections of the softest band were all on the slowest ramp, with an actuator at \
                least 30 % stronger than the nominal one";
    assert!(readme().replace('\n', " ").contains(said), "README should say {said:?}");
}

/// The same study with the settings `softsmart tune` made (settings/tuned-study.toml).
#[test]
fn tuned_study_figures() {
    let (s, out) = study("tuned", &["--settings", "settings/tuned-study.toml"]);
    let _ = std::fs::remove_dir_all(&out);
    let text = std::fs::read_to_string(root().join("settings/tuned-study.toml")).unwrap();
    let tuned: softsmart_control::Settings = toml::from_str(&text).unwrap();
    let th = detector_threshold(&tuned);
    // The tuning's model is the study's default robot today: `tune`, as README gives it, makes this file again
    // (when settings/identified-sysid.toml is regenerated, so must this be).
    let robot: softsmart_model::Model =
        toml::from_str(&std::fs::read_to_string(root().join("settings/identified-sysid.toml")).unwrap()).unwrap();
    assert_eq!(tuned.model, robot, "settings/tuned-study.toml was tuned on another model: run README's `tune` again");
    let header: Value = serde_json::from_str(text.lines().next().unwrap().split_once(": ").unwrap().1).unwrap();
    let evaluations = format!("({}\nevaluations, about two minutes)", header["evaluations"]);
    assert!(readme().contains(&evaluations), "README should say {evaluations:?}");
    // README's Tuning paragraph: the held-out p90s' 95 % intervals overlap.
    let (g, t) = (&header["given_held_out"], &header["tuned_held_out"]);
    let (gi, ti) = (&g["latency_p90_interval95_s"], &t["latency_p90_interval95_s"]);
    assert!(f(&gi[0]).max(f(&ti[0])) <= f(&gi[1]).min(f(&ti[1])), "{gi} {ti}");
    let said = format!(
        "on `settings/tuned-study.toml`'s {} held-out contacts the two p90s' intervals overlap",
        g["contact_trials"]
    );
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
    let d = &s["default"];
    let m = &s["smart"];
    let n = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{x:.2}"));
    let level = s["contact_torque_reached"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| (f(&l["level_nm"]) - f(&d["threshold_nm"])).abs() < 1e-12);
    let want = format!(
        "Tuned: λ = {:.1} 1/s, k_sf = {:.1} 1/s, η = {:.1} rad/s², k_w = {:.2} 1/s, `change` threshold {:.4} N·m. Over the same 1000 trials the chosen point is `{}` at {} N·m: {}/{} contacts detected, latency p50 {} s, p90 {} s, peak force p50 {} N, max {} N, {} false detections; the plant's contact torque reaches that level in a median {} s. SMART switching with the tuned settings: {}/{} detected, latency p50 {} s, {} false detections, back in tracking at the end of {}/{} contact trials.\n",
        tuned.law.lambda,
        tuned.law.k_sf,
        tuned.law.eta,
        tuned.observer.k_w,
        th,
        d["detector"].as_str().unwrap(),
        d["threshold_nm"],
        d["detected"],
        d["contact_trials"],
        n(&d["latency_s"]["p50"]),
        n(&d["latency_s"]["p90"]),
        n(&d["peak_force_n"]["p50"]),
        n(&d["peak_force_n"]["max"]),
        d["false_detections"],
        level.map_or("–".to_string(), |l| n(&l["latency_s"]["p50"])),
        m["detected"],
        m["contact_trials"],
        n(&m["latency_s"]["p50"]),
        m["false_detections"],
        m["back_in_tracking"],
        m["contact_trials"]
    );
    let mut want = want;
    for det in s["detectors"].as_array().unwrap().iter().filter(|x| x["name"] == "change-2deg") {
        let best = det["operating_points"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["false_detections"] == 0 && p["detected"].as_u64().unwrap() > 0)
            .min_by(|a, b| best_first(a, b));
        if let Some(p) = best {
            want.push_str(&format!(
                "\n`change-2deg`'s best point without a false detection: {} N·m, {}/{} contacts detected, latency p50 {} s, p90 {} s, peak force p50 {} N, max {} N.\n",
                p["threshold_nm"],
                p["detected"],
                p["contact_trials"],
                n(&p["latency_s"]["p50"]),
                n(&p["latency_s"]["p90"]),
                n(&p["peak_force_n"]["p50"]),
                n(&p["peak_force_n"]["max"])
            ));
        }
    }
    // Where the tuned threshold sits against the largest free-motion peak of its detector with the tuned gains (the
    // exact zero-false floor of these trials: above it no false detection, at or below it at least one).
    let top = free_peak_max(&s, &Value::from("change-2deg"));
    assert_eq!(m["false_detections"] == 0, th > top, "SMART's false detections follow its threshold against the floor");
    want.push_str(&format!(
        "\nThe tuned threshold is {:.2} times the largest free-motion peak of `change-2deg`'s statistic with the tuned gains over these trials ({top:.4} N·m, its `free_peak_max`).\n",
        th / top
    ));
    expect_block("study-tuned", &want);
}

/// The default detector on studies of other seeds than the one it was chosen on.
#[test]
fn study_held_out_seeds() {
    let mut want = String::new();
    let mut over = Vec::new();
    // Seed 1 is `study detection`'s own default.
    for seed in ["1", "8", "9"] {
        let (s, out) = study_seed(&format!("held-out-{seed}"), seed, &[]);
        let _ = std::fs::remove_dir_all(&out);
        // The default's point in the sweep: the force until detection, which the target is on.
        let (_, p) = smart_point(&s);
        let until = f(&p["peak_force_n"]["max"]);
        if until > 1.5 {
            over.push(seed);
            // README's prose: on the softest obstacles (SMART's largest force over the trial is in that band).
            let bands = s["smart_by_stiffness"].as_array().unwrap();
            let top = bands.iter().map(|b| f(&b["peak_force_n"]["max"])).fold(f64::MIN, f64::max);
            assert_eq!(f(&bands[0]["peak_force_n"]["max"]), top, "seed {seed}");
        }
        want.push_str(&format!(
            "- `--seed {seed}`: {}; until detection at most {until:.2} N.\n",
            smart_outcome(&s["smart"])
        ));
    }
    expect_block("study-held-out", &want);
    // README's prose after the 10⁴-trial block: the force until detection passed 1.5 N on some of these seeds.
    let seeds = over.iter().map(|s| format!("seed {s}")).collect::<Vec<_>>().join(", ");
    let said = format!("(as on {seeds} of the held-out seeds above; on seed 7's 1000 trials it stayed within it)");
    assert!(readme().replace('\n', " ").contains(&said), "README should say {said:?}");
}

/// SMART with the input's knee (`settings/change-knee.toml`) on the seed-7 study and three other seeds, beside the
/// sweep's `change-2deg` and `change-2deg-knee` at the default's threshold: the force until detection.
#[test]
fn study_knee() {
    let settings = root().join("settings/change-knee.toml");
    // README and the file say `knee_ratio = 3`: the sweep's ratio.
    let file: softsmart_control::Settings = toml::from_str(&std::fs::read_to_string(&settings).unwrap()).unwrap();
    use softsmart_control::detector::Detector;
    let ratio = softsmart_study::KNEE_RATIO;
    assert!(matches!(file.switching.detector, Detector::Change { knee_ratio: Some(r), .. } if r == ratio));
    assert!(readme().contains(&format!("`knee_ratio = {ratio}`")), "README should give knee_ratio = {ratio}");
    let (mut want, mut over) = (String::new(), 0);
    for seed in ["7", "1", "8", "9"] {
        let (s, out) = study_seed(&format!("knee-{seed}"), seed, &["--settings", settings.to_str().unwrap()]);
        let records: Value = serde_json::from_str(&std::fs::read_to_string(out.join("trials.json")).unwrap()).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        // README's prose: where SMART passes 1.5 N over the whole trial, it had detected within a second.
        let records = records["records"].as_array().unwrap();
        let top =
            records.iter().max_by(|a, b| f(&a["smart"]["peak_force_n"]).total_cmp(&f(&b["smart"]["peak_force_n"])));
        let top = &top.unwrap()["smart"];
        if f(&top["peak_force_n"]) > 1.5 {
            over += 1;
            assert!(f(&top["fired"]) >= 0.0 && f(&top["fired"]) < 1.0, "seed {seed}: {top}");
        }
        let (name, knee) = smart_point(&s);
        assert_eq!(name, "change-2deg-knee", "the file's detector is the sweep's knee variant");
        let plain = s["detectors"].as_array().unwrap().iter().find(|d| d["name"] == "change-2deg").unwrap();
        let plain =
            plain["operating_points"].as_array().unwrap().iter().find(|p| p["threshold_nm"] == knee["threshold_nm"]);
        let plain = plain.unwrap();
        let (fk, fp) = (f(&knee["peak_force_n"]["max"]), f(&plain["peak_force_n"]["max"]));
        // README's prose: under the target with the knee on each seed, with no false detection, where the plain
        // point passed it on seed 1; the knee's point detects every contact the plain one does.
        assert!(fk <= 1.5 && knee["false_detections"] == 0 && s["smart"]["false_detections"] == 0, "seed {seed}");
        assert!(knee["detected"].as_u64() >= plain["detected"].as_u64());
        assert_eq!(fp > 1.5, seed == "1", "seed {seed}: {fp} N until detection without the knee");
        want.push_str(&format!(
            "- `--seed {seed}`: SMART switching with `settings/change-knee.toml`: {}. In the sweep at {} N*m, until \
             detection at most {fk:.2} N with the knee, {fp:.2} N without (`change-2deg`).\n",
            smart_outcome(&s["smart"]),
            knee["threshold_nm"],
        ));
    }
    assert_eq!(over, 1, "SMART passes 1.5 N over the trial on one seed");
    expect_block("study-knee", &want);
}

/// SMART's own detector in a study's sweep: the name of the sweep that runs it (its `detector` with SMART's threshold
/// is SMART's) and its point at SMART's threshold.
fn smart_point(s: &Value) -> (String, Value) {
    let smart = &s["smart"]["detector"];
    let d = s["detectors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| {
            let mut x = d["detector"].clone();
            x["threshold"] = smart["threshold"].clone();
            &x == smart
        })
        .expect("SMART's detector in the sweep");
    let p = d["operating_points"].as_array().unwrap().iter().find(|p| p["threshold_nm"] == smart["threshold"]);
    (d["name"].as_str().unwrap().to_string(), p.expect("SMART's threshold in the sweep").clone())
}

/// The defaults at the scale of a lab's study: 10⁴ trials of a seed they were not chosen on, against what the tail
/// of the seed-7 study's free-motion peaks expected there, scaled by the hours watched.
#[test]
fn study_held_out_at_scale() {
    let (s, out) = study_of("held-out-10k", "10000", "8", &[]);
    let _ = std::fs::remove_dir_all(&out);
    let (s7, out7) = study("held-out-10k-seed-7", &[]);
    let _ = std::fs::remove_dir_all(&out7);
    let points = |st: &Value, name: &str| -> Vec<Value> {
        let d = st["detectors"].as_array().unwrap().iter().find(|d| d["name"] == name).unwrap();
        d["operating_points"].as_array().unwrap().clone()
    };
    let sm = &s["smart"];
    let ((name, p7), (_, p)) = (smart_point(&s7), smart_point(&s));
    let (name, threshold) = (name.as_str(), &p["threshold_nm"]);
    // Hours watched: the tail's expectation over them against the same per hour.
    let hours = |p: &Value| f(&p["expected_false"]) / f(&p["expected_false_per_hour"]);
    let expected = f(&p7["expected_false_per_hour"]) * hours(&p);
    // README's prose on the knee: at the default's threshold it adds no false detection to the default's point.
    let knee = points(&s, "change-2deg-knee").into_iter().find(|q| &q["threshold_nm"] == threshold).unwrap();
    assert_eq!(knee["false_detections"], p["false_detections"]);
    assert!(f(&knee["peak_force_n"]["max"]) <= 1.5 && f(&p["peak_force_n"]["max"]) > 1.5);
    assert_eq!(s["default"]["detector"], "change-2deg-knee");
    let every = points(&s, name)
        .into_iter()
        .filter(|q| q["false_detections"] == 0 && q["detected"] == q["contact_trials"])
        .map(|q| format!("{} N*m", q["threshold_nm"]))
        .collect::<Vec<_>>();
    let want = format!(
        "Over {} trials ({} with a contact, {} free):\n\
         - SMART with its default detector, switching: {}.\n\
         - Its point in the sweep, `{name}` at {}.\n\
         - The study's rule chooses `{}` at {}.\n\
         - `{name}`'s points that detect every contact without a false detection: {}.\n\
         - Its knee variant, `change-2deg-knee` at {}.\n\n\
         At the default's point the tail of the seed-7 study's free-motion peaks expected {:.2} false detections in its \
         {:.1} h watched: {:.2} in these trials' {:.1} h. They counted {}.\n",
        s["trials"],
        p["contact_trials"],
        p["free_trials"],
        smart_outcome(sm),
        point_line(&p),
        s["default"]["detector"].as_str().unwrap(),
        point_line(&s["default"]),
        if every.is_empty() { "none".to_string() } else { every.join(", ") },
        point_line(&knee),
        f(&p7["expected_false"]),
        hours(&p7),
        expected,
        hours(&p),
        p["false_detections"],
    );
    // README's prose after the block: at this scale the default makes a false detection and misses contacts, the
    // rule moves up to a point that makes none but misses more, and the force until detection passes 1.5 N.
    assert!(sm["false_detections"].as_u64() > Some(0) && sm["detected"].as_u64() < sm["contact_trials"].as_u64());
    let chosen = &s["default"];
    assert!(f(&chosen["threshold_nm"]) > f(threshold) && chosen["false_detections"] == 0);
    assert!(chosen["detected"].as_u64() < p["detected"].as_u64() && every.is_empty());
    assert!(f(&chosen["latency_s"]["p50"]) > f(&p["latency_s"]["p50"]));
    // ... and the count is one the tail's expectation allows: inside the central 95 % of a Poisson law of that mean.
    let count = p["false_detections"].as_u64().unwrap();
    let pmf = |k: u64| (1..=k).fold((-expected).exp(), |acc, i| acc * expected / i as f64);
    let below: f64 = (0..=count).map(pmf).sum();
    let above = 1.0 - below + pmf(count);
    assert!(below >= 0.025 && above >= 0.025, "{count} against a Poisson mean {expected}: {below}, {above}");
    assert!(f(&p["peak_force_n"]["max"]) > 1.5 && f(&p7["peak_force_n"]["max"]) <= 1.5);
    expect_block("study-held-out-10k", &want);
}

/// The study's default model (the constant class's file) drawn like its trials, SMART discounting the bounds and
/// the trials' spread.
#[test]
fn constant_class_study_drawn_like_the_trials() {
    let settings = root().join("settings/change-trials.toml");
    let run = |tag: &str, extra: &[&str]| {
        let (s, out) = study(tag, &[&["--plants", "trials"], extra].concat());
        let _ = std::fs::remove_dir_all(&out);
        s
    };
    let (b, t) =
        (run("constant-trials", &[]), run("constant-trials-discount", &["--settings", settings.to_str().unwrap()]));
    let (mb, mt) = (&b["smart"], &t["smart"]);
    // README's prose: the trials' discount detects sooner, with no false detection either way.
    assert!(mb["false_detections"] == 0 && mt["false_detections"] == 0);
    assert!(
        f(&mt["latency_s"]["p50"]) < f(&mb["latency_s"]["p50"]) && mt["detected"].as_u64() >= mb["detected"].as_u64()
    );
    assert!(f(&mb["peak_force_n"]["max"]) > 1.5 && f(&mt["peak_force_n"]["max"]) > 1.5, "neither under 1.5 N");
    let want = format!(
        "- SMART with its default detector (the bounds' discount): {}.\n- With `settings/change-trials.toml`: {}.\n",
        smart_outcome(mb),
        smart_outcome(mt)
    );
    expect_block("study-constant-trials", &want);
}

/// The threshold SMART's settings detect at (its detector's own, or Δ_th1 for the paper's rule).
fn detector_threshold(s: &softsmart_control::Settings) -> f64 {
    softsmart_control::detector::DetectorState::threshold(&s.switching.detector, s.switching.tracking_to_compliance_tau)
}

/// The largest free-motion peak of detector `name` in `study.json` (its `free_peak_max`).
fn free_peak_max(study: &Value, name: &Value) -> f64 {
    study["detectors"].as_array().unwrap().iter().find(|x| &x["name"] == name).unwrap()["free_peak_max"]
        .as_f64()
        .unwrap()
}

/// SMART switching, as `study.json`'s `smart` holds it: detections, latency, false detections, release, force.
fn smart_outcome(m: &Value) -> String {
    let n = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{x:.2}"));
    format!(
        "{}/{} contacts detected, latency p50 {} s, p90 {} s, {} false detections in {} free trials, back in tracking \
         at the end of {}/{} contact trials, peak force over the trial p50 {} N, max {} N",
        m["detected"],
        m["contact_trials"],
        n(&m["latency_s"]["p50"]),
        n(&m["latency_s"]["p90"]),
        m["false_detections"],
        m["free_trials"],
        m["back_in_tracking"],
        m["contact_trials"],
        n(&m["peak_force_n"]["p50"]),
        n(&m["peak_force_n"]["max"]),
    )
}

/// The 2-DOF detection study's line in README (`study detection --dof 2 --trials 100 --seed 1`; 100 trials so
/// the suite stays short: the 2-DOF trial is slower than the planar one), and its counts against its records.
#[test]
fn segment_study_figures() {
    let out = std::env::temp_dir().join(format!("softsmart-readme-segment-study-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_softsmart"))
        .current_dir(root())
        .args(["study", "detection", "--dof", "2", "--trials", "100", "--seed", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let walls = s["records"].as_array().unwrap().iter().filter(|r| r["draw"]["kind"] == "wall").count();
    assert_eq!(s["contact_trials"].as_u64(), Some(walls as u64));
    // README says that on these 100 trials the 2-DOF detector matches the planar defaults' record: every wall
    // detected, no false detection (free reaches among the free trials), every trial back in tracking.
    let missed = s["contact_trials"].as_u64().unwrap() - s["detected"].as_u64().unwrap();
    let reaches = s["records"].as_array().unwrap().iter().filter(|r| r["draw"]["kind"] == "reach").count();
    assert_eq!(s["free_reach_trials"].as_u64(), Some(reaches as u64));
    let text = readme().split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        s["false_detections"].as_u64() == Some(0)
            && s["back_in_tracking"] == s["trials"]
            && missed == 0
            && reaches > 0
            && text.contains(
                "So on the 100 trials of the line above the 2-DOF detector matches the planar defaults' record of \
                 every contact detected, no false detection and every release back in tracking."
            ),
        "README's sentence on the 2-DOF detector no longer holds: {} false detections, {missed} walls missed, \
         {reaches} free reaches",
        s["false_detections"]
    );
    expect_block("segment-study", &format!("{}\n", String::from_utf8_lossy(&o.stdout).trim_end()));
    for f in ["latency", "direction-error", "peak-force"] {
        let (made, shown) = (out.join(format!("{f}.png")), format!("docs/figures/segment-study-{f}.png"));
        let same = std::fs::read(&made).unwrap() == std::fs::read(root().join(&shown)).unwrap();
        assert!(same, "{shown} is not what the study draws: copy {f}.png from the study's folder");
        assert!(readme().contains(&shown), "README should show {shown}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// README's figures of the default 2-DOF study (1000 trials of seeds 1 and 2, about 10 s each): the walls
/// detected, the latencies, the direction errors and their tail above 10° and 20°, and the false detections.
#[test]
fn segment_study_1000_trials() {
    let run = |seed: &str| -> Value {
        let (s, out) = study_seed(&format!("segment-{seed}"), seed, &["--dof", "2"]);
        let _ = std::fs::remove_dir_all(&out);
        s
    };
    let (a, b) = (run("1"), run("2"));
    let f = |s: &Value, k: &str, q: &str| s[k][q].as_f64().unwrap();
    let n = |s: &Value, k: &str| s[k].as_u64().unwrap();
    let above = |s: &Value, deg: f64| {
        s["records"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|r| r["metrics"]["contact_direction_error_rad"].as_f64())
            .filter(|e| e.to_degrees() > deg)
            .count()
    };
    let record = |s: &Value, trial: u64| {
        let records = s["records"].as_array().unwrap();
        records.iter().find(|r| r["trial"].as_u64() == Some(trial)).unwrap().clone()
    };
    let trial_52 = record(&a, 52);
    assert_eq!(trial_52["metrics"]["unresolved_steps"].as_u64(), Some(0), "README: trial 52 has no unresolved step");
    let count = |k: u64| if k == 0 { "none".to_string() } else { k.to_string() };
    let text = readme().split_whitespace().collect::<Vec<_>>().join(" ");
    let stated = [
        format!(
            "the 1000 trials of seed 1 detect {} of {} walls, latency p50 {:.2} s, p90 {:.2} s, max {:.2} s",
            n(&a, "detected"),
            n(&a, "contact_trials"),
            f(&a, "latency_s", "p50"),
            f(&a, "latency_s", "p90"),
            f(&a, "latency_s", "max")
        ),
        format!("the same detections and latencies (direction error p90 {:.2}°)", f(&a, "direction_error_deg", "p90")),
        format!(
            "seed 2's: {} of {} walls, latency p50 {:.2} s, p90 {:.2} s, direction error p50 {:.2}°, p90 {:.2}°, max \
             {:.1}°, and {} false detection in {} free trials",
            n(&b, "detected"),
            n(&b, "contact_trials"),
            f(&b, "latency_s", "p50"),
            f(&b, "latency_s", "p90"),
            f(&b, "direction_error_deg", "p50"),
            f(&b, "direction_error_deg", "p90"),
            f(&b, "direction_error_deg", "max"),
            if n(&b, "false_detections") == 0 { "no".to_string() } else { n(&b, "false_detections").to_string() },
            n(&b, "free_trials")
        ),
        format!(
            "{} of seed 1's {} detected walls ({} of seed 2's {}) are above the 10°",
            above(&a, 10.0),
            n(&a, "detected"),
            above(&b, 10.0),
            n(&b, "detected")
        ),
        format!("{} ({}) above 20°", above(&a, 20.0), above(&b, 20.0)),
        format!(
            "{} of seed 1's 1000 trials, {} of seed 2's and none of the 10⁴ have an unresolved step",
            count(n(&a, "trials_with_unresolved_steps")),
            count(n(&b, "trials_with_unresolved_steps"))
        ),
        format!(
            "snaps through the straight pose, gravity pulling the arm off it, and reaches {:.2} rad",
            trial_52["metrics"]["max_error_rad"].as_f64().unwrap()
        ),
    ];
    for s in stated {
        assert!(text.contains(&s), "README should state: {s}");
    }
    assert_eq!((n(&a, "false_detections"), n(&a, "free_trials")), (0, 393), "seed 1: README says none in 393");
    assert_eq!(n(&a, "back_in_tracking") + n(&b, "back_in_tracking"), 2000, "README: every trial back in tracking");
}
