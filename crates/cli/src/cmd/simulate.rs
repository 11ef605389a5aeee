//! `softsmart simulate`: one trial of a scenario: trace, metrics and plots.

use std::path::PathBuf;

use anyhow::{Context, Result};
use softsmart_sim::{LoadedScenario, RunOptions, run_graph_streaming};

use super::Staged;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output folder: trace.csv, metrics.json and the plots.
    #[arg(long)]
    out: PathBuf,
    /// Which trial (0-based; each has its own noise seed).
    #[arg(long, default_value_t = 0)]
    trial: u32,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
    /// Controller settings (TOML) over the scenario's `[settings]`: what the file gives replaces theirs, the rest stays.
    #[arg(long)]
    settings: Option<PathBuf>,
    /// A model file (as `identify` writes) for the controller's nominal model and its η bounds.
    #[arg(long)]
    model: Option<PathBuf>,
    /// A planar `[plant]` table (TOML, as `validate-sim --fit-plant` writes) for the scenario's, its ψ kept.
    #[arg(long)]
    plant: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    // The scenario's settings, replaced by --settings, their nominal model by --model (planar and 2-DOF alike).
    let settings = |s| softsmart_sim::scenario::settings_with(s, a.settings.as_deref(), a.model.as_deref());
    if let Some(mut ls) = softsmart_sim::segment_run::load_if_segment(&a.scenario)? {
        anyhow::ensure!(a.plant.is_none(), "--plant: a planar [plant]; {} is a 2-DOF scenario", a.scenario.display());
        ls.with_settings(a.settings.as_deref(), a.model.as_deref())?;
        ls.check_trial(a.trial)?;
        let run = softsmart_sim::segment_run::run_segment_trial(&ls, a.trial)
            .with_context(|| format!("{}: trial {}", a.scenario.display(), a.trial))?;
        println!("{}", run.write_outputs(&a.out)?);
        return Ok(());
    }
    let mut ls = LoadedScenario::load(&a.scenario)?;
    ls.scenario.settings = settings(ls.scenario.settings)?;
    a.plant.as_deref().map(softsmart_sim::scenario::load_plant).transpose()?.inspect(|p| ls.set_plant(p));
    ls.scenario.validate()?;
    ls.check_trial(a.trial)?;
    let mut out = Staged::new(&a.out)?;
    let mut text = softsmart_data::TraceWriter::create(&out.path("trace.csv"))?;
    let r = run_graph_streaming(&ls, a.trial, &RunOptions::default(), None, None, Some(&mut |rows| text.push(rows)))
        .with_context(|| format!("{}: trial {}", a.scenario.display(), a.trial))?
        .result;
    text.finish()?;
    let json = serde_json::to_string_pretty(&r.metrics)?;
    std::fs::write(out.path("metrics.json"), format!("{json}\n"))?;
    if !a.no_plots {
        let title = format!("{} / {} / trial {}", ls.scenario.experiment, ls.scenario.controller.name(), a.trial);
        crate::plots::run_figures(&mut out, &r.trace, &ls.scenario.settings.switching, &title)?;
    }
    out.commit()?;
    println!("{json}");
    Ok(())
}
