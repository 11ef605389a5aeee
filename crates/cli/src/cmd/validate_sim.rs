//! `softsmart validate-sim`: simulate logged closed-loop experiments as they were run and compare.

use std::path::PathBuf;

use anyhow::{Context, Result};
use softsmart_sim::validation::{AuthorsControllers, compare};

use super::{Staged, load_settings};

#[derive(clap::Args)]
pub struct Args {
    /// Closed-loop logs of the authors' format (SPEC §9).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Folder for the plots (simulated vs logged θ and pm1) and the simulated traces.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Settings for logs made with SMART (default: settings/authors-0531.toml, compiled in).
    #[arg(long)]
    smart_settings: Option<PathBuf>,
    /// Settings for logs made with the SMC (default: settings/authors-0531-smc.toml, compiled in).
    #[arg(long)]
    smc_settings: Option<PathBuf>,
    /// Plant parameters (TOML of the scenario `[plant]` table); the default plant if not given.
    #[arg(long)]
    plant: Option<PathBuf>,
    /// Skip malformed rows (each reported, and counted in the JSON) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
}

pub fn run(a: Args) -> Result<()> {
    let mut authors = AuthorsControllers::compiled();
    if let Some(p) = &a.smart_settings {
        authors.smart = load_settings(p)?;
    }
    if let Some(p) = &a.smc_settings {
        authors.smc = load_settings(p)?;
    }
    let plant = a.plant.as_deref().map(softsmart_sim::scenario::load_plant).transpose()?.unwrap_or_default();
    let settings_for = |k| authors.for_kind(k);
    let mut results = Vec::new();
    let mut traces = Vec::new();
    for path in &a.logs {
        let log = super::read_log(path, a.skip_malformed)?;
        let (c, sim) = compare(&log, &settings_for, &plant).with_context(|| path.display().to_string())?;
        traces.push((path.clone(), log, sim));
        results.push(c);
    }
    let skipped: Vec<usize> = traces.iter().map(|(_, l, _)| l.skipped.len()).collect();
    if let Some(dir) = &a.out {
        let mut out = Staged::new(dir)?;
        for (i, (path, log, sim)) in traces.iter().enumerate() {
            let stem = format!(
                "{:02}-{}-{}",
                i + 1,
                path.parent().and_then(|p| p.file_name()).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
            );
            softsmart_data::write_trace_csv(&out.path(&format!("{stem}-sim.csv")), sim)?;
            crate::plots::validation_figure(&mut out, &stem, log, sim)?;
        }
        std::fs::write(
            out.path("validate-sim.json"),
            serde_json::to_string_pretty(&serde_json::json!({ "logs": results, "skipped_rows": skipped }))?,
        )?;
        out.commit()?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "logs": results, "skipped_rows": skipped }))?);
    } else {
        print!("{}", softsmart_sim::validation::text_table(&results));
    }
    Ok(())
}
