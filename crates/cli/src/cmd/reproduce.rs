//! `softsmart reproduce`: every scenario, every trial, in parallel (softsmart_report); writes summary.json,
//! summary.md and the figures of Fig. 5–12.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use softsmart_report::{FIGURES, Reproduction, reproduce, summary_md};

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
    /// Folder of the authors' logs, for their table beside ours (default: $SOFTSMART_DATA, else ../shared/data).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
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

pub fn run(a: Args) -> Result<()> {
    let dir = scenario_dir(&a.scenarios)?;
    let data = a.data.clone().unwrap_or_else(softsmart_data::shared::authors_data_dir);
    let bar = ProgressBar::new(softsmart_report::scenario_files(&dir).map_or(0, |f| f.len() as u64 * 3));
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos} runs {elapsed}").expect("valid template"));
    let r = reproduce(&dir, &data, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let mut out = Staged::new(&a.out)?;
    let summary = serde_json::json!({
        "runs": r.runs, "trends": r.trends, "checks": r.checks, "crush_window": r.window,
        "authors_logs": match &r.authors { Ok(t) => serde_json::to_value(t)?, Err(e) => serde_json::json!({ "error": e }) },
        "simulation_seconds": r.seconds,
        "segment": r.segment_json(),
    });
    std::fs::write(out.path("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    std::fs::write(out.path("summary.md"), summary_md(&r))?;
    if !a.no_plots {
        figures(&mut out, &r)?;
    }
    out.commit()?;
    let held = r.trends.iter().filter(|t| t.holds).count() + r.checks.iter().filter(|c| c.holds).count();
    println!(
        "{} runs of {} scenarios in {:.2} s; {held}/{} findings hold; summary in {}",
        r.runs.len(),
        r.scenarios.len(),
        r.seconds,
        r.trends.len() + r.checks.len(),
        a.out.display()
    );
    Ok(())
}

fn figures(out: &mut Staged, r: &Reproduction) -> Result<()> {
    let (paths, axes) = (r.segment_paths(), ("θx (rad)", "θy (rad)"));
    if !paths.is_empty() {
        crate::plots::xy(&out.path("segment.png"), "2-DOF: the paths in the (θx, θy) plane", axes, &paths, false)?;
    }
    let find = |exp: &str, ctl: &str| {
        r.results.iter().find(|(i, t)| {
            t.trial == 0
                && r.scenarios[*i].scenario.experiment == exp
                && r.scenarios[*i].scenario.controller.name() == ctl
        })
    };
    for spec in FIGURES {
        let runs: Vec<Run> = spec
            .parts
            .iter()
            .filter_map(|(e, c, l)| find(e, c).map(|(_, t)| Run { label: l.to_string(), trace: &t.trace }))
            .collect();
        let Some(&(e0, c0, _)) = spec.parts.first() else { continue };
        if runs.is_empty() {
            continue;
        }
        let thresholds = find(e0, c0).filter(|_| c0 == "smart").map(|(i, _)| {
            let s = r.scenarios[*i].scenario.settings.switching;
            (s.tracking_to_compliance_tau, s.compliance_to_recovery_tau)
        });
        let fig = Figure { title: spec.title.into(), runs, theta_a: spec.shade, shade_modes: spec.shade, thresholds };
        draw(&out.path(spec.file), &fig)?;
    }
    Ok(())
}
