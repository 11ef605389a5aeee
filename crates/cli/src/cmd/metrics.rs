//! `softsmart metrics`: the metrics of real logs (or of our traces), next to the paper's table.

use std::path::PathBuf;

use anyhow::Result;
use softsmart_data::{MPA_PER_PSI, Metrics, MetricsSettings, compute_metrics};

#[derive(clap::Args)]
pub struct Args {
    /// Closed-loop logs of the authors' format, our trace.csv files, or rig tick logs (CSV or MCAP).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Pressure NCAP is normalised by (psi).
    #[arg(long, default_value_t = 40.0)]
    p_max_psi: f64,
    /// Skip malformed rows (each reported) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
    /// The contact interval T0:T1 (s), instead of the rules that find it (README, Metrics).
    #[arg(long)]
    contact: Option<String>,
    /// 2-DOF logs: the direction of the contact's generalised force in the (θx, θy) plane (degrees), with --contact.
    #[arg(long, requires = "contact")]
    contact_direction: Option<f64>,
}

pub fn run(a: Args) -> Result<()> {
    if !(a.p_max_psi.is_finite() && a.p_max_psi > 0.0) {
        anyhow::bail!("--p-max-psi {}: expected a pressure > 0 psi", a.p_max_psi);
    }
    let contact = a.contact.as_deref().map(MetricsSettings::parse_contact).transpose()?;
    let ms = MetricsSettings { p_max: a.p_max_psi * MPA_PER_PSI, contact, ..MetricsSettings::default() };
    let (mut out, mut skips): (Vec<(String, Metrics)>, Vec<usize>) = (Vec::new(), Vec::new());
    let (segment, planar) = softsmart_data::segment_runs_metrics(&a.logs, contact, a.contact_direction)?;
    for p in &planar {
        let (trace, skipped) = softsmart_data::read_any_trace(p, a.skip_malformed)?;
        for s in &skipped {
            eprintln!("warning: skipped {}", s.error);
        }
        out.push((p.display().to_string(), compute_metrics(&trace, &ms)));
        skips.push(skipped.len());
    }
    if a.json {
        let logs: Vec<_> = out
            .iter()
            .zip(&skips)
            .map(|((f, m), n)| serde_json::json!({ "file": f, "metrics": m, "skipped_rows": n }))
            .chain(segment.iter().map(|(f, m)| serde_json::json!({ "file": f, "dof": 2, "metrics": m })))
            .collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "logs": logs }))?);
        return Ok(());
    }
    // The mean NCAP of every log given, for the summary line (statrs).
    let ncap: Vec<f64> = out.iter().filter_map(|(_, m)| m.ncap).collect();
    print!("{}", softsmart_data::metrics::text_table(&out));
    print!("{}", softsmart_data::segment_metrics::segment_text_table(&segment));
    if !ncap.is_empty() {
        let mean = statrs::statistics::Statistics::mean(ncap.iter());
        println!("\nmean NCAP over the {} logs with a contact: {mean:.4}", ncap.len());
    }
    Ok(())
}
