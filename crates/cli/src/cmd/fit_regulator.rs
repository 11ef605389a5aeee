//! `softsmart fit-regulator`: the regulator-and-chamber lag fitted to commanded → measured chamber-1 pressure.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_data::MPA_PER_PSI;
use softsmart_sim::Regulator;
use softsmart_sim::regulator_fit::{fit_record, read_record};

#[derive(clap::Args)]
pub struct Args {
    /// Logs of the authors' format (closed or open loop), or the rig's tick logs (`--mcap` or `--log`) or traces.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    // The authors' command range: 1–40 psi.
    let base = Regulator { p_min: MPA_PER_PSI, p_max: 40.0 * MPA_PER_PSI, ..Regulator::default() };
    let mut out = Vec::new();
    for p in &a.logs {
        out.push((p.display().to_string(), fit_record(&read_record(p)?, &base)));
    }
    if a.json {
        let v: Vec<_> = out.iter().map(|(f, r)| serde_json::json!({ "file": f, "fit": r })).collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "logs": v }))?);
    } else {
        print!("{}", softsmart_sim::regulator_fit::text_table(&out));
    }
    Ok(())
}
