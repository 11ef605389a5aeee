//! `softsmart validate`: a model file against excitation trials.

use std::path::PathBuf;

use anyhow::{Context, Result};
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::{FitOptions, ModelKind, Params, Trial, validate_trial};
use softsmart_model::{Model, Triangle};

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
}

pub fn load_model(p: &std::path::Path) -> Result<Model> {
    let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read model", p.display()))?;
    let m: Model = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
    m.validate().with_context(|| format!("{}: invalid model", p.display()))?;
    Ok(m)
}

pub fn run(a: Args) -> Result<()> {
    let m = load_model(&a.model)?;
    let opts = FitOptions {
        model: if m.offset.triangle == Triangle::Pcc { ModelKind::Pcc } else { ModelKind::Extended },
        sign: m.offset.sign,
        triangle: if m.offset.triangle == Triangle::Pcc { Triangle::Authors } else { m.offset.triangle },
        geometry: m.geometry,
        ..FitOptions::default()
    };
    let p = Params { k: m.identified.k, d: m.identified.d, alpha: m.identified.alpha };
    let mut out = Vec::new();
    for t in &a.trials {
        let log = read_authors_log(t, &ReadOptions::default())?;
        let tr = Trial::from_log(&log)?;
        out.push(validate_trial(&tr, &p, &opts).0);
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "trials": out }))?);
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
