//! `softsmart reproduce`: every scenario, every trial, in parallel (softsmart_report); writes summary.json,
//! summary.md and the figures of Fig. 5–12.

use std::path::PathBuf;

use anyhow::Result;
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

pub fn run(a: Args) -> Result<()> {
    let dir = softsmart_report::scenario_dir(a.scenarios.as_deref())?;
    let data = a.data.clone().unwrap_or_else(softsmart_data::shared::authors_data_dir);
    let bar = ProgressBar::new(softsmart_report::scenario_files(&dir).map_or(0, |f| f.len() as u64 * 3));
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos} runs {elapsed}").expect("valid template"));
    let r = reproduce(&dir, &data, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let mut out = Staged::new(&a.out)?;
    std::fs::write(out.path("summary.json"), serde_json::to_string_pretty(&r.summary_json())?)?;
    std::fs::write(out.path("summary.md"), summary_md(&r))?;
    if !a.no_plots {
        figures(&mut out, &r)?;
    }
    out.commit()?;
    println!("{}", r.summary_line(&a.out));
    Ok(())
}

fn figures(out: &mut Staged, r: &Reproduction) -> Result<()> {
    let (paths, axes) = (r.segment_paths(), ("θx (rad)", "θy (rad)"));
    if !paths.is_empty() {
        crate::plots::xy(&out.path("segment.png"), "2-DOF: the paths in the (θx, θy) plane", axes, &paths, false)?;
    }
    for spec in FIGURES {
        let (runs, thresholds) = r.figure_runs(spec);
        if !runs.is_empty() {
            let runs = runs.into_iter().map(|(label, trace)| Run { label, trace }).collect();
            let fig =
                Figure { title: spec.title.into(), runs, theta_a: spec.shade, shade_modes: spec.shade, thresholds };
            draw(&out.path(spec.file), &fig)?;
        }
    }
    Ok(())
}
