//! `softsmart validate-sim`: simulate logged closed-loop experiments as they were run and compare.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_ident::plant_fit::FitLog;
use softsmart_sim::validation::{self, AuthorsControllers, Comparison};
use softsmart_sim::{PlantParams, scenario::load_plant};

use super::Staged;
use softsmart_sim::scenario::load_settings_over;

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("rig_runs").args(["scenario", "runs"])))]
pub struct Args {
    /// Closed-loop logs of the authors' format (SPEC §9); with --scenario, the rig's logs of that scenario's runs
    /// (`rig controller --log` CSV or `--mcap` tick logs, or traces).
    #[arg(required_unless_present = "runs")]
    logs: Vec<PathBuf>,
    /// The scenario the rig ran (`softsmart rig controller --scenario`): each log is compared with its simulation,
    /// on the scenario's plant (or --plant's), its obstacles and its controller.
    #[arg(long, conflicts_with_all = ["smart_settings", "smc_settings"])]
    scenario: Option<PathBuf>,
    /// With --scenario: which of its trials (its noise seed) to simulate [default: 0].
    #[arg(long, requires = "scenario")]
    trial: Option<u32>,
    /// The rig's runs of several scenarios: a TOML of `[[run]]` tables, each `scenario`, `log` and `trial`.
    #[arg(long, conflicts_with_all = ["logs", "scenario", "trial", "smart_settings", "smc_settings"])]
    runs: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Folder for the plots (simulated vs logged θ and pm1) and the simulated traces.
    #[arg(long)]
    out: Option<PathBuf>,
    /// With --scenario or --runs: the settings the rig ran (`rig … --settings`) over the scenarios' [settings].
    #[arg(long, requires = "rig_runs")]
    settings: Option<PathBuf>,
    /// Settings for logs made with SMART (default: settings/authors-0531.toml, compiled in).
    #[arg(long)]
    smart_settings: Option<PathBuf>,
    /// Settings for logs made with the SMC (default: settings/authors-0531-smc.toml, compiled in).
    #[arg(long)]
    smc_settings: Option<PathBuf>,
    /// A `[plant]` table (TOML): the authors' logs' plant (default: the default), or the scenarios' (their ψ kept).
    #[arg(long)]
    plant: Option<PathBuf>,
    /// Skip malformed rows (each reported, and counted in the JSON) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
    /// Fit the plant's regulator (every log) and damping at speed (the closed-loop ones), from --plant's or the
    /// scenario's; write it as `[plant]` TOML.
    #[arg(long)]
    fit_plant: Option<PathBuf>,
    /// Grade that fit out of sample: K folds (log i in fold i mod K), each simulated on the plant of the others.
    #[arg(long)]
    k_fold: Option<usize>,
}

/// `--fit-plant`/`--k-fold`: the plant fitted to `logs` from `base`, written and printed.
fn fit(a: &Args, logs: &[FitLog], base: &PlantParams) -> Result<()> {
    a.fit_plant.as_deref().map(softsmart_data::output::check_writable).transpose()?; // before the fit's seconds
    let kf = softsmart_ident::plant_fit::fit_and_grade(logs, a.k_fold, base)?;
    if let Some(out) = &a.fit_plant {
        softsmart_data::output::write_atomic(out, &toml::to_string(&kf.all.plant)?)?;
    }
    print!("{}", if a.json { serde_json::to_string_pretty(&kf)? + "\n" } else { kf.text_table() });
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let fitting = a.fit_plant.is_some() || a.k_fold.is_some();
    let runs = if a.scenario.is_some() || a.runs.is_some() {
        // The rig's logs of a scenario's runs (tick logs or traces), or of a runs file's, against their simulations.
        let (plant, skip, trial) = (a.plant.as_deref().map(load_plant).transpose()?, a.skip_malformed, a.trial);
        let rig = match (&a.scenario, &a.runs) {
            (Some(s), _) => validation::RigRuns::of_scenario(s, &a.logs, trial.unwrap_or(0), plant.as_ref(), skip)?,
            (None, f) => validation::RigRuns::read(f.as_deref().expect("--scenario or --runs"), plant.as_ref(), skip)?,
        };
        let rig = rig.with_settings(a.settings.as_deref())?;
        rig.skipped().for_each(|s| eprintln!("warning: skipped {}", s.error));
        if fitting {
            return fit(&a, &FitLog::of_rig_runs(&rig), &rig.scenarios[0].scenario.plant);
        }
        rig.compare()?
    } else {
        let mut authors = AuthorsControllers::compiled();
        authors.smart =
            a.smart_settings.as_deref().map_or(Ok(authors.smart), |p| load_settings_over(&authors.smart, p))?;
        authors.smc = a.smc_settings.as_deref().map_or(Ok(authors.smc), |p| load_settings_over(&authors.smc, p))?;
        let plant = a.plant.as_deref().map(load_plant).transpose()?.unwrap_or_default();
        let read = |p: &PathBuf| super::read_log(p, a.skip_malformed).map(|l| (p.clone(), l));
        let logs = a.logs.iter().map(read).collect::<Result<Vec<_>>>()?;
        if fitting {
            return fit(&a, &logs.iter().map(|l| FitLog::Authors(&l.1, &authors)).collect::<Vec<_>>(), &plant);
        }
        validation::compare_authors_logs(&logs, &authors, &plant)?
    };
    let json = serde_json::to_string_pretty(&validation::runs_json(&runs))?;
    if let Some(dir) = &a.out {
        let mut out = Staged::new(dir)?;
        for (i, r) in runs.iter().enumerate() {
            softsmart_data::write_trace_csv(&out.path(&format!("{}-sim.csv", r.stem(i))), &r.sim)?;
            crate::plots::validation_figure(&mut out, &r.stem(i), &r.comparison.file, &r.logged, &r.sim)?;
        }
        std::fs::write(out.path("validate-sim.json"), &json)?;
        out.commit()?;
    }
    let results: Vec<Comparison> = runs.into_iter().map(|r| r.comparison).collect();
    print!("{}", if a.json { json + "\n" } else { validation::text_table(&results) });
    Ok(())
}
