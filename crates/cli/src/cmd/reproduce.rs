//! `softsmart reproduce`: every scenario, every trial, in parallel; the summary, the trends of SPEC §8, the
//! paper's table beside ours, and the figures of Fig. 5–12.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use softsmart_data::Metrics;
use softsmart_sim::{LoadedScenario, RunOptions, TrialResult, run_trial};

use super::Staged;
use crate::plots::{Figure, Run, draw};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder: summary.md, summary.json and the figures.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
    /// Folder of scenario files (default: ./scenarios, else the repository's).
    #[arg(long)]
    scenarios: Option<PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
}

/// One run in summary.json.
#[derive(Serialize)]
pub struct RunRecord {
    /// Experiment name (`free`, `stiff`, `grape`, `sweep-k_sf-10`, …).
    pub scenario: String,
    /// `smc`, `smc-ndob`, `smart` or `open-loop`.
    pub controller: &'static str,
    /// Trial number.
    pub trial: u32,
    /// Its noise seed.
    pub seed: u64,
    /// Scenario file.
    pub file: String,
    /// Mode at the end of the run.
    pub final_mode: u8,
    /// Whether the run ever entered compliance.
    pub entered_compliance: bool,
    /// The metrics.
    pub metrics: Metrics,
}

/// A finding of SPEC §8 and whether our runs show it.
#[derive(Serialize)]
pub struct Trend {
    /// The finding.
    pub name: String,
    /// Whether it holds (means over the trials).
    pub holds: bool,
    /// The numbers behind it.
    pub detail: String,
}

fn scenario_dir(arg: &Option<PathBuf>) -> Result<PathBuf> {
    if let Some(d) = arg {
        return Ok(d.clone());
    }
    let here = PathBuf::from("scenarios");
    if here.is_dir() {
        return Ok(here);
    }
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    if repo.is_dir() {
        return Ok(repo);
    }
    bail!("no scenarios folder: run from the repository root or pass --scenarios DIR")
}

fn mean_of(runs: &[RunRecord], scenario: &str, controller: &str, f: impl Fn(&Metrics) -> Option<f64>) -> Option<f64> {
    let v: Vec<f64> = runs
        .iter()
        .filter(|r| r.scenario == scenario && r.controller == controller)
        .filter_map(|r| f(&r.metrics))
        .collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn less(name: &str, a: (&str, Option<f64>), b: (&str, Option<f64>)) -> Trend {
    let holds = matches!((a.1, b.1), (Some(x), Some(y)) if x < y);
    let f = |v: Option<f64>| v.map_or("n/a".into(), |x| format!("{x:.4}"));
    Trend { name: name.into(), holds, detail: format!("{} {} < {} {}", a.0, f(a.1), b.0, f(b.1)) }
}

/// The findings of SPEC §8, each as a comparison of trial means.
pub fn trends(runs: &[RunRecord]) -> Vec<Trend> {
    let m = |s: &str, c: &str, f: fn(&Metrics) -> Option<f64>| mean_of(runs, s, c, f);
    let ncap = |x: &Metrics| x.ncap;
    let mpo = |x: &Metrics| x.mpo_rad;
    let rmse = |x: &Metrics| x.rmse_rad;
    let lat = |x: &Metrics| x.detection_latency_s;
    let tv = |x: &Metrics| Some(x.pressure_total_variation_mpa);
    let mut t = vec![
        less(
            "stiff obstacle: SMART's NCAP is below SMC's",
            ("SMART", m("stiff", "smart", ncap)),
            ("SMC", m("stiff", "smc", ncap)),
        ),
        less(
            "stiff obstacle: SMART's release overshoot is below SMC's",
            ("SMART", m("stiff", "smart", mpo)),
            ("SMC", m("stiff", "smc", mpo)),
        ),
    ];
    let crushed = |c: &str| {
        runs.iter()
            .filter(|r| r.scenario == "grape" && r.controller == c)
            .map(|r| r.metrics.crushed == Some(true))
            .collect::<Vec<_>>()
    };
    let (cs, ct) = (crushed("smc"), crushed("smart"));
    t.push(Trend {
        name: "grape: SMC crushes it, SMART does not".into(),
        holds: !cs.is_empty() && cs.iter().all(|&x| x) && !ct.is_empty() && !ct.iter().any(|&x| x),
        detail: format!("crushed: SMC {cs:?}, SMART {ct:?}"),
    });
    let fd: Vec<u32> = runs
        .iter()
        .filter(|r| r.scenario == "free" && r.controller == "smart")
        .map(|r| r.metrics.false_detections)
        .collect();
    t.push(Trend {
        name: "no obstacle: SMART makes no false detection".into(),
        holds: !fd.is_empty() && fd.iter().all(|&x| x == 0),
        detail: format!("false detections per trial {fd:?}"),
    });
    let back: Vec<(bool, u8)> = runs
        .iter()
        .filter(|r| r.scenario == "stiff" && r.controller == "smart")
        .map(|r| (r.entered_compliance, r.final_mode))
        .collect();
    t.push(Trend {
        name: "stiff obstacle: SMART detects it and returns to tracking after the release".into(),
        holds: !back.is_empty() && back.iter().all(|&(c, m)| c && m == 0),
        detail: format!("(entered compliance, final mode) per trial {back:?}"),
    });
    t.push(less(
        "k_sf: larger k_sf detects the contact faster",
        ("k_sf = 100", m("sweep-k_sf-100", "smart", lat)),
        ("k_sf = 10", m("sweep-k_sf-10", "smart", lat)),
    ));
    t.push(less(
        "k_sf: larger k_sf oscillates more (pressure total variation)",
        ("k_sf = 10", m("sweep-k_sf-10", "smart", tv)),
        ("k_sf = 100", m("sweep-k_sf-100", "smart", tv)),
    ));
    t.push(less(
        "k_w: larger k_w detects the contact faster",
        ("k_w = 20", m("sweep-k_w-20", "smart", lat)),
        ("k_w = 1", m("sweep-k_w-1", "smart", lat)),
    ));
    t.push(less(
        "k_w: larger k_w oscillates more (pressure total variation)",
        ("k_w = 1", m("sweep-k_w-1", "smart", tv)),
        ("k_w = 20", m("sweep-k_w-20", "smart", tv)),
    ));
    t.push(less(
        "k_w: small k_w converges slowly (tracking RMSE before contact)",
        ("k_w = 20", m("sweep-k_w-20", "smart", rmse)),
        ("k_w = 1", m("sweep-k_w-1", "smart", rmse)),
    ));
    t.push(less(
        "eta: small eta reaches the path slowly (tracking RMSE)",
        ("eta = 10", m("sweep-eta-10", "smart", rmse)),
        ("eta = 0.1", m("sweep-eta-0.1", "smart", rmse)),
    ));
    // The paper's η study ran with its observer (eq. 13 fed the command), where η scales the integral action;
    // the finding is tested there. With ours (eq. 9 fed the measured pressure) η only enters u_s, scaled by
    // M/α0 ≈ 1e-3: summary.md reports that sweep beside it.
    t.push(less(
        "eta: large eta oscillates more and detects falsely (pressure total variation; the paper's observer, eq. 13)",
        ("eta = 10", m("sweep-eta-eq13-10", "smart", tv)),
        ("eta = 100", m("sweep-eta-eq13-100", "smart", tv)),
    ));
    t.push(less(
        "lambda: small lambda reaches the path slowly (tracking RMSE)",
        ("lambda = 10", m("sweep-lambda-10", "smart", rmse)),
        ("lambda = 0.1", m("sweep-lambda-0.1", "smart", rmse)),
    ));
    t.push(less(
        "lambda: large lambda oscillates more (pressure total variation)",
        ("lambda = 10", m("sweep-lambda-10", "smart", tv)),
        ("lambda = 100", m("sweep-lambda-100", "smart", tv)),
    ));
    t
}

pub fn run(a: Args) -> Result<()> {
    let dir = scenario_dir(&a.scenarios)?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("{}: cannot list scenarios", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no scenario files (*.toml)", dir.display());
    }
    let loaded: Vec<LoadedScenario> = files.iter().map(|f| LoadedScenario::load(f)).collect::<Result<_, _>>()?;
    let jobs: Vec<(usize, u32)> =
        loaded.iter().enumerate().flat_map(|(i, l)| (0..l.scenario.trials).map(move |t| (i, t))).collect();
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed}").expect("valid template"));
    let started = std::time::Instant::now();
    let results: Vec<(usize, TrialResult)> = jobs
        .par_iter()
        .map(|&(i, t)| {
            let r = run_trial(&loaded[i], t, &RunOptions::default())
                .with_context(|| format!("{}: trial {t}", loaded[i].file.display()));
            bar.inc(1);
            r.map(|r| (i, r))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    let runs: Vec<RunRecord> = results
        .iter()
        .map(|(i, r)| RunRecord {
            scenario: loaded[*i].scenario.experiment.clone(),
            controller: loaded[*i].scenario.controller.name(),
            trial: r.trial,
            seed: r.seed,
            file: loaded[*i].file.display().to_string(),
            final_mode: r.trace.rows.last().map_or(0, |x| x.mode),
            entered_compliance: r.trace.rows.iter().any(|x| x.mode == 1),
            metrics: r.metrics,
        })
        .collect();
    let trends = trends(&runs);
    let mut out = Staged::new(&a.out)?;
    let summary = serde_json::json!({ "runs": runs, "trends": trends, "simulation_seconds": elapsed });
    std::fs::write(out.path("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    std::fs::write(out.path("summary.md"), summary_md(&runs, &trends, elapsed))?;
    if !a.no_plots {
        figures(&mut out, &loaded, &results)?;
    }
    out.commit()?;
    let held = trends.iter().filter(|t| t.holds).count();
    println!(
        "{} runs of {} scenarios in {elapsed:.2} s; {held}/{} findings hold; summary in {}",
        runs.len(),
        loaded.len(),
        trends.len(),
        a.out.display()
    );
    Ok(())
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.4}"))
}

fn stats(runs: &[RunRecord], s: &str, c: &str, f: fn(&Metrics) -> Option<f64>) -> String {
    let v: Vec<f64> =
        runs.iter().filter(|r| r.scenario == s && r.controller == c).filter_map(|r| f(&r.metrics)).collect();
    if v.is_empty() {
        return "–".into();
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt();
    format!("{m:.4} ± {sd:.4}")
}

fn summary_md(runs: &[RunRecord], trends: &[Trend], elapsed: f64) -> String {
    let mut s = String::new();
    s.push_str("# softsmart reproduce\n\n");
    s.push_str(&format!(
        "{} simulated runs in {elapsed:.2} s (three trials per scenario, different noise seeds).\n\n",
        runs.len()
    ));
    s.push_str("## The paper's table beside ours (stiff obstacle, mean of three trials)\n\n");
    s.push_str("| metric | paper SMC | paper SMART | simulated SMC | simulated SMART |\n|---|---|---|---|---|\n");
    let m = |sc: &str, c: &str, f: fn(&Metrics) -> Option<f64>| fmt(mean_of(runs, sc, c, f));
    s.push_str(&format!(
        "| NCAP | 0.9293 | 0.7538 | {} | {} |\n",
        m("stiff", "smc", |x| x.ncap),
        m("stiff", "smart", |x| x.ncap)
    ));
    s.push_str(&format!(
        "| MPO (rad) | 0.1511 | 0.0427 | {} | {} |\n\n",
        m("stiff", "smc", |x| x.mpo_rad),
        m("stiff", "smart", |x| x.mpo_rad)
    ));
    s.push_str("The authors' logs give 0.976 / 0.751 (NCAP) and 0.155 / 0.044 rad (MPO) by the same rules: `softsmart metrics`.\n");
    s.push_str(
        "Our SMART's NCAP is lower than the paper's: with our thresholds (from the torque budget) it detects at\n",
    );
    s.push_str("a third of the actuator's torque and holds that, where the authors' controller wound its estimate up to\n0.5 N·m with p1 near the limit.\n\n");
    s.push_str("## Findings of the paper (SPEC §8)\n\n| finding | holds | numbers |\n|---|---|---|\n");
    for t in trends {
        s.push_str(&format!("| {} | {} | {} |\n", t.name, if t.holds { "yes" } else { "**no**" }, t.detail));
    }
    let m2 = |sc: &str, f: fn(&Metrics) -> Option<f64>| fmt(mean_of(runs, sc, "smart", f));
    s.push_str("\n## Where our SMART differs from the paper's\n\n");
    s.push_str(
        "The η study: with the paper's observer (eq. 13 fed the command) η scales the observer's integral action\n",
    );
    s.push_str(
        "(ż ∋ −k_w·b·u_s = k_w·η·sat(σ/μ)), and η = 100 oscillates; with ours (eq. 9 fed the measured pressure) η\n",
    );
    s.push_str("only enters u_s, scaled by M/α0 ≈ 10⁻³, and the sweep changes little:\n\n");
    s.push_str("| η | pressure TV, eq. 13 (MPa) | false detections, eq. 13 | pressure TV, ours (MPa) | false detections, ours |\n|---|---|---|---|---|\n");
    for v in ["0.1", "10", "100"] {
        let (a, b) = (format!("sweep-eta-eq13-{v}"), format!("sweep-eta-{v}"));
        s.push_str(&format!(
            "| {v} | {} | {} | {} | {} |\n",
            m2(&a, |x| Some(x.pressure_total_variation_mpa)),
            m2(&a, |x| Some(x.false_detections as f64)),
            m2(&b, |x| Some(x.pressure_total_variation_mpa)),
            m2(&b, |x| Some(x.false_detections as f64)),
        ));
    }
    s.push_str("\n## All experiments (mean ± sd over trials)\n\n");
    s.push_str("| experiment | controller | NCAP | MPO (rad) | RMSE (rad) | peak force (N) | crushed | detection latency (s) | false detections | mode switches | pressure TV (MPa) | control energy (MPa²·s) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut keys: Vec<(String, &str)> = runs.iter().map(|r| (r.scenario.clone(), r.controller)).collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    for (sc, c) in keys {
        let crushed: Vec<String> = runs
            .iter()
            .filter(|r| r.scenario == sc && r.controller == c)
            .map(|r| r.metrics.crushed.map_or("–".into(), |b| b.to_string()))
            .collect();
        let fd: Vec<u32> =
            runs.iter().filter(|r| r.scenario == sc && r.controller == c).map(|r| r.metrics.false_detections).collect();
        s.push_str(&format!(
            "| {sc} | {c} | {} | {} | {} | {} | {} | {} | {:?} | {} | {} | {} |\n",
            stats(runs, &sc, c, |x| x.ncap),
            stats(runs, &sc, c, |x| x.mpo_rad),
            stats(runs, &sc, c, |x| x.rmse_rad),
            stats(runs, &sc, c, |x| x.peak_contact_force_n),
            crushed.join(" "),
            stats(runs, &sc, c, |x| x.detection_latency_s),
            fd,
            stats(runs, &sc, c, |x| Some(x.mode_switches as f64)),
            stats(runs, &sc, c, |x| Some(x.pressure_total_variation_mpa)),
            stats(runs, &sc, c, |x| Some(x.control_energy)),
        ));
    }
    s.push_str("\nMetric definitions: the docs of `softsmart_data::metrics` (README, section Metrics).\n");
    s
}

fn figures(out: &mut Staged, loaded: &[LoadedScenario], results: &[(usize, TrialResult)]) -> Result<()> {
    let find = |exp: &str, ctl: &str| {
        results.iter().find(|(i, r)| {
            r.trial == 0 && loaded[*i].scenario.experiment == exp && loaded[*i].scenario.controller.name() == ctl
        })
    };
    let sw = |exp: &str, ctl: &str| {
        find(exp, ctl).map(|(i, _)| {
            let s = loaded[*i].scenario.settings.switching;
            (s.tracking_to_compliance_tau, s.compliance_to_recovery_tau)
        })
    };
    /// (file, title, [(experiment, controller, label)], shade modes)
    type Spec<'a> = (&'a str, &'a str, Vec<(&'a str, &'a str, &'a str)>, bool);
    let specs: Vec<Spec> = vec![
        (
            "fig05-free.png",
            "Fig. 5: no obstacle, SMART and SMC",
            vec![("free", "smart", "SMART"), ("free", "smc", "SMC")],
            false,
        ),
        ("fig06-stiff-smc.png", "Fig. 6: SMC, stiff obstacle removed at 22 s", vec![("stiff", "smc", "SMC")], false),
        (
            "fig07-stiff-smart.png",
            "Fig. 7: SMART, stiff obstacle removed at 22 s (compliance red, recovery blue)",
            vec![("stiff", "smart", "SMART")],
            true,
        ),
        (
            "fig08-grape.png",
            "Fig. 8: compliant obstacle (grape), SMART and SMC",
            vec![("grape", "smart", "SMART"), ("grape", "smc", "SMC")],
            true,
        ),
        (
            "fig09-k_sf.png",
            "Fig. 9: stiff obstacle, k_sf = 10, 50, 100",
            vec![
                ("sweep-k_sf-10", "smart", "k_sf 10"),
                ("sweep-k_sf-50", "smart", "k_sf 50"),
                ("sweep-k_sf-100", "smart", "k_sf 100"),
            ],
            false,
        ),
        (
            "fig10-k_w.png",
            "Fig. 10: stiff obstacle, k_w = 1, 5, 20",
            vec![
                ("sweep-k_w-1", "smart", "k_w 1"),
                ("sweep-k_w-5", "smart", "k_w 5"),
                ("sweep-k_w-20", "smart", "k_w 20"),
            ],
            false,
        ),
        (
            "fig11-eta.png",
            "Fig. 11: no obstacle, eta = 0.1, 10, 100",
            vec![
                ("sweep-eta-0.1", "smart", "eta 0.1"),
                ("sweep-eta-10", "smart", "eta 10"),
                ("sweep-eta-100", "smart", "eta 100"),
            ],
            false,
        ),
        (
            "fig12-lambda.png",
            "Fig. 12: no obstacle, lambda = 0.1, 10, 100",
            vec![
                ("sweep-lambda-0.1", "smart", "lambda 0.1"),
                ("sweep-lambda-10", "smart", "lambda 10"),
                ("sweep-lambda-100", "smart", "lambda 100"),
            ],
            false,
        ),
    ];
    for (file, title, parts, shade) in specs {
        let runs: Vec<Run> = parts
            .iter()
            .filter_map(|(e, c, l)| find(e, c).map(|(_, r)| Run { label: l.to_string(), trace: &r.trace }))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let (e0, c0, _) = parts[0];
        let fig = Figure {
            title: title.into(),
            runs,
            theta_a: shade,
            shade_modes: shade,
            thresholds: sw(e0, c0).filter(|_| c0 == "smart"),
        };
        draw(&out.path(file), &fig)?;
    }
    Ok(())
}
