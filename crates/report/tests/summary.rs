//! The summary's sentences and the findings are made from the run's numbers: change an input, and the sentence
//! or the finding changes with it.

use std::path::{Path, PathBuf};

use softsmart_report::{AuthorsTable, Reproduction, reproduce, summary_md};

fn scenarios() -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let d = std::env::temp_dir().join(format!("softsmart-report-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for f in [
        "stiff-smart",
        "stiff-smc",
        "grape-smart",
        "grape-smc",
        "free-smart",
        "sweep-eta-10",
        "sweep-eta-100",
        "sweep-eta-eq13-10",
        "sweep-eta-eq13-100",
    ] {
        let text = std::fs::read_to_string(src.join(format!("{f}.toml"))).unwrap();
        std::fs::write(d.join(format!("{f}.toml")), text.replace("trials = 3", "trials = 1")).unwrap();
    }
    d
}

fn run() -> Reproduction {
    let d = scenarios();
    let r = reproduce(&d, Path::new("/nonexistent/authors-logs"), &|| {}).unwrap();
    let _ = std::fs::remove_dir_all(&d);
    r
}

fn scale(r: &mut Reproduction, scenario: &str, f: impl Fn(&mut softsmart_data::Metrics)) {
    for x in r.runs.iter_mut().filter(|x| x.scenario == scenario) {
        f(&mut x.metrics);
    }
}

#[test]
fn sentences_follow_the_numbers() {
    let mut r = run();
    let md = summary_md(&r);
    assert!(md.contains("The authors' logs were not read"), "{md}");
    let tv = |r: &Reproduction, sc: &str| {
        r.runs.iter().find(|x| x.scenario == sc).unwrap().metrics.pressure_total_variation_mpa
    };
    let ratio = tv(&r, "sweep-eta-eq13-100") / tv(&r, "sweep-eta-eq13-10");
    assert!(md.contains(&format!("by {ratio:.2} with eq. 13")), "{md}");

    // The η sweep's pressure variation: ten times more at η = 100 → the sentence says so.
    scale(&mut r, "sweep-eta-eq13-100", |m| m.pressure_total_variation_mpa *= 10.0);
    let md2 = summary_md(&r);
    assert!(md2.contains(&format!("by {:.2} with eq. 13", ratio * 10.0)), "{md2}");

    // The authors' table, when their logs are read.
    r.authors = Ok(AuthorsTable { smc: (0.9, 0.2), smart: (0.5, 0.03) });
    let md3 = summary_md(&r);
    assert!(md3.contains("The authors' logs give 0.900 / 0.500 (NCAP) and 0.200 / 0.030 rad (MPO)"), "{md3}");

    // Our SMART's NCAP against the paper's, and the threshold it detects at, from the scenario's settings.
    assert!(md3.contains("is lower than the paper's"), "{md3}");
    scale(&mut r, "stiff", |m| m.ncap = Some(0.9));
    let i =
        r.scenarios.iter().position(|l| l.scenario.experiment == "stiff" && l.scenario.controller.name() == "smart");
    r.scenarios[i.unwrap()].scenario.settings.switching.tracking_to_compliance_tau = 0.2;
    let md4 = summary_md(&r);
    assert!(md4.contains("(0.9000) is higher than the paper's"), "{md4}");
    assert!(md4.contains("Δ_th1 = 0.200 N·m"), "{md4}");
}

#[test]
fn trends_carry_what_they_compare_and_flip_with_the_runs() {
    let r = run();
    assert!(!r.trends.is_empty());
    for t in &r.trends {
        for s in [&t.left, &t.right] {
            let v: Vec<f64> = r
                .runs
                .iter()
                .filter(|x| x.file == s.file)
                .filter_map(|x| softsmart_report::metric_value(&x.metrics, &s.metric))
                .collect();
            assert!(!v.is_empty(), "{}: no runs of {}", t.name, s.file);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            assert!((mean - s.value).abs() <= 1e-12 * mean.abs().max(1.0), "{}: {} vs {mean}", t.name, s.value);
        }
        assert_eq!(
            t.holds,
            if t.relation.symbol() == "<" { t.left.value < t.right.value } else { t.left.value > t.right.value }
        );
    }
    // Swap SMART's and SMC's release overshoot: the MPO finding no longer holds.
    let mut runs = r.runs.clone();
    let smc = runs.iter().find(|x| x.scenario == "stiff" && x.controller == "smc").unwrap().metrics.mpo_rad;
    for x in runs.iter_mut().filter(|x| x.scenario == "stiff" && x.controller == "smart") {
        x.metrics.mpo_rad = smc.map(|v| v * 2.0);
    }
    let t = softsmart_report::trends(&runs);
    let mpo = t.iter().find(|t| t.name.contains("release overshoot")).unwrap();
    assert!(!mpo.holds, "{mpo:?}");
    // The grape's window comes from the peak forces, not from a crush force.
    assert_eq!(r.window.len(), softsmart_report::window::STIFFNESS_FACTORS.len());
    for w in &r.window {
        assert_eq!(w.window_n.is_some(), w.smart_peak_n < w.smc_peak_n);
    }
}
