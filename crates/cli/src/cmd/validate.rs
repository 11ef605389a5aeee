//! `softsmart validate`: a model file against excitation trials.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_ident::{FitOptions, Params, Trial, validate_trial};
use softsmart_model::Model;

#[derive(clap::Args)]
pub struct Args {
    /// Model file (TOML, as written by `identify`).
    model: PathBuf,
    /// Trials to validate on.
    #[arg(required = true)]
    trials: Vec<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Skip malformed rows (each reported, and counted in the JSON) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
}

pub fn load_model(p: &std::path::Path) -> Result<Model> {
    Ok(softsmart_sim::scenario::load_model(p)?)
}

pub fn run(a: Args) -> Result<()> {
    let m = load_model(&a.model)?;
    let opts = FitOptions::for_model(&m);
    let p = Params::of_model(&m);
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    for t in &a.trials {
        let log = super::read_log(t, a.skip_malformed)?;
        out.push(validate_trial(&Trial::from_log(&log)?, &p, &opts).0);
        skipped.push(log.skipped.len());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "trials": out, "skipped_rows": skipped }))?);
    } else {
        println!("{:<44} {:>8} {:>10} {:>12} {:>10}", "trial", "fit %", "RMSE rad", "FK ext. %", "FK PCC %");
        for v in &out {
            let name = softsmart_data::metrics::tail(&v.file, 44);
            println!(
                "{name:<44} {:>8.1} {:>10.4} {:>12.2} {:>10.2}",
                v.fit_percent,
                v.rmse_rad,
                100.0 * v.fk_error_extended,
                100.0 * v.fk_error_pcc
            );
        }
    }
    Ok(())
}
