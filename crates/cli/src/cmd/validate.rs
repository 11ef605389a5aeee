//! `softsmart validate`: a model file against excitation trials.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_ident::{FitOptions, Params, Trial, validate_trial};

#[derive(clap::Args)]
pub struct Args {
    /// Model file (TOML, as written by `identify`).
    model: PathBuf,
    /// Trials to validate on: the authors' format, the rig's MCAP tick logs (as `identify`), or 2-DOF logs (a CSV
    /// header naming theta_x, as `identify --dof 2`).
    #[arg(required = true)]
    trials: Vec<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Skip malformed rows (each reported, and counted in the JSON) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
}

pub fn run(a: Args) -> Result<()> {
    let m = softsmart_sim::scenario::load_model(&a.model)?;
    if softsmart_data::is_segment_run(&a.trials[0]) {
        let v = softsmart_ident::segment_protocol::validate_segment_files(&m, &a.trials)?;
        let json = || serde_json::to_string_pretty(&serde_json::json!({ "logs": v }));
        print!(
            "{}",
            if a.json { json()? + "\n" } else { softsmart_ident::segment_protocol::segment_validation_text(&v) }
        );
        return Ok(());
    }
    let opts = FitOptions::for_model(&m);
    let p = Params::of_model(&m);
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    for t in &a.trials {
        let (trial, skip) = Trial::read(t, a.skip_malformed)?;
        skip.iter().for_each(|s| eprintln!("warning: skipped {}", s.error));
        out.push(validate_trial(&trial, &p, &opts).0);
        skipped.push(skip.len());
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "trials": out, "skipped_rows": skipped }))?);
    } else {
        print!("{}", softsmart_ident::validation_text(&out));
    }
    Ok(())
}
