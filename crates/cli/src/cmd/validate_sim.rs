//! `softsmart validate-sim`: simulate logged closed-loop experiments as they were run and compare.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_sim::validation::{AuthorsControllers, Comparison, RigRun, compare};

use super::{Staged, load_settings};

#[derive(clap::Args)]
pub struct Args {
    /// Closed-loop logs of the authors' format (SPEC §9); with --scenario, the rig's logs of that scenario's runs
    /// (`rig controller --log` CSV or `--mcap` tick logs, or traces).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The scenario the rig ran (`softsmart rig controller --scenario`): each log is compared with its simulation,
    /// on the scenario's plant (or --plant's), its obstacles and its controller.
    #[arg(long, conflicts_with_all = ["fit_plant", "k_fold", "smart_settings", "smc_settings"])]
    scenario: Option<PathBuf>,
    /// With --scenario: which of its trials (its noise seed) to simulate [default: 0].
    #[arg(long, requires = "scenario")]
    trial: Option<u32>,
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
    /// Fit the plant's regulator (every log) and damping at speed (the closed-loop ones); write it as `[plant]` TOML.
    #[arg(long)]
    fit_plant: Option<PathBuf>,
    /// Grade that fit out of sample: K folds (log i in fold i mod K), each simulated on the plant of the others.
    #[arg(long)]
    k_fold: Option<usize>,
}

/// `--scenario`: the rig's logs of a scenario's runs (tick logs or traces) against its simulation.
fn scenario_runs(a: &Args, path: &std::path::Path) -> Result<Vec<RigRun>> {
    let mut ls = softsmart_sim::LoadedScenario::load(path)?;
    if let Some(p) = &a.plant {
        ls.scenario.plant = softsmart_sim::scenario::load_plant(p)?;
    }
    let runs = softsmart_sim::validation::compare_rig_logs(&a.logs, &ls, a.trial.unwrap_or(0), a.skip_malformed)?;
    runs.iter().flat_map(|r| &r.skipped).for_each(|s| eprintln!("warning: skipped {}", s.error));
    Ok(runs)
}

pub fn run(a: Args) -> Result<()> {
    let runs = match &a.scenario {
        Some(p) => scenario_runs(&a, p)?,
        None => {
            let mut authors = AuthorsControllers::compiled();
            if let Some(p) = &a.smart_settings {
                authors.smart = load_settings(p)?;
            }
            if let Some(p) = &a.smc_settings {
                authors.smc = load_settings(p)?;
            }
            let plant = a.plant.as_deref().map(softsmart_sim::scenario::load_plant).transpose()?.unwrap_or_default();
            let logs = a.logs.iter().map(|p| super::read_log(p, a.skip_malformed)).collect::<Result<Vec<_>>>()?;
            if a.fit_plant.is_some() || a.k_fold.is_some() {
                let logs: Vec<_> = logs.iter().collect();
                let kf = softsmart_ident::plant_fit::fit_and_grade(&logs, a.k_fold, &authors, &plant)?;
                if let Some(out) = &a.fit_plant {
                    softsmart_data::output::write_atomic(out, &toml::to_string(&kf.all.plant)?)?;
                }
                print!("{}", if a.json { serde_json::to_string_pretty(&kf)? + "\n" } else { kf.text_table() });
                return Ok(());
            }
            let mut runs = Vec::new();
            for (p, log) in a.logs.iter().zip(&logs) {
                let (comparison, sim) = compare(log, &|k| authors.for_kind(k), &plant)?;
                let logged = log.to_trace().expect("compared, so closed loop");
                runs.push(RigRun { file: p.clone(), logged, comparison, sim, skipped: log.skipped.clone() });
            }
            runs
        }
    };
    let results: Vec<Comparison> = runs.iter().map(|r| r.comparison.clone()).collect();
    let skipped: Vec<usize> = runs.iter().map(|r| r.skipped.len()).collect();
    let json = serde_json::to_string_pretty(&serde_json::json!({ "logs": results, "skipped_rows": skipped }))?;
    if let Some(dir) = &a.out {
        let mut out = Staged::new(dir)?;
        for (i, RigRun { file: path, logged, comparison: c, sim, .. }) in runs.iter().enumerate() {
            let name = |p: Option<&std::ffi::OsStr>| p.map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let stem =
                format!("{:02}-{}-{}", i + 1, name(path.parent().and_then(|p| p.file_name())), name(path.file_stem()));
            softsmart_data::write_trace_csv(&out.path(&format!("{stem}-sim.csv")), sim)?;
            crate::plots::validation_figure(&mut out, &stem, &c.file, logged, sim)?;
        }
        std::fs::write(out.path("validate-sim.json"), &json)?;
        out.commit()?;
    }
    if a.json {
        println!("{json}");
    } else {
        print!("{}", softsmart_sim::validation::text_table(&results));
    }
    Ok(())
}
