//! `softsmart metrics`: the metrics of real logs (or of our traces), next to the paper's table.

use std::collections::BTreeMap;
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
}

pub fn run(a: Args) -> Result<()> {
    if !(a.p_max_psi.is_finite() && a.p_max_psi > 0.0) {
        anyhow::bail!("--p-max-psi {}: expected a pressure > 0 psi", a.p_max_psi);
    }
    let ms = MetricsSettings { p_max: a.p_max_psi * MPA_PER_PSI, ..MetricsSettings::default() };
    let mut out: Vec<(String, Metrics)> = Vec::new();
    for p in &a.logs {
        let (trace, skipped) = softsmart_data::read_any_trace(p, a.skip_malformed)?;
        for s in &skipped {
            eprintln!("warning: skipped {}", s.error);
        }
        out.push((p.display().to_string(), compute_metrics(&trace, &ms)));
    }
    if a.json {
        let logs: Vec<_> = out.iter().map(|(f, m)| serde_json::json!({ "file": f, "metrics": m })).collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "logs": logs }))?);
        return Ok(());
    }
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    println!(
        "{:<46} {:>7} {:>8} {:>8} {:>9} {:>6} {:>6}",
        "log", "NCAP", "MPO rad", "RMSE", "detect s", "false", "modes"
    );
    for (file, m) in &out {
        let name: String = file.chars().rev().take(46).collect::<Vec<_>>().into_iter().rev().collect();
        println!(
            "{name:<46} {:>7} {:>8} {:>8} {:>9} {:>6} {:>6}",
            f(m.ncap),
            f(m.mpo_rad),
            f(m.rmse_rad),
            f(m.detection_latency_s),
            m.false_detections,
            m.mode_switches
        );
    }
    // Means by folder (an experiment's trials), next to the paper where it reports the experiment.
    let mut groups: BTreeMap<String, Vec<&Metrics>> = BTreeMap::new();
    for (file, m) in &out {
        let dir = std::path::Path::new(file)
            .parent()
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        groups.entry(dir).or_default().push(m);
    }
    println!("\n{:<16} {:>7} {:>10} {:>10} {:>12}", "set (mean)", "trials", "NCAP", "MPO rad", "paper");
    for (dir, ms) in &groups {
        let mean = |g: fn(&Metrics) -> Option<f64>| {
            use statrs::statistics::Statistics;
            let v: Vec<f64> = ms.iter().filter_map(|m| g(m)).collect();
            (!v.is_empty()).then(|| v.iter().mean())
        };
        use softsmart_model::paper::{TABLE_SMART, TABLE_SMC};
        let paper = match dir.as_str() {
            "smc_contact" => format!("SMC: NCAP {}, MPO {}", TABLE_SMC.ncap, TABLE_SMC.mpo_rad),
            "nssmc_contact" => format!("SMART: NCAP {}, MPO {}", TABLE_SMART.ncap, TABLE_SMART.mpo_rad),
            _ => String::new(),
        };
        println!("{dir:<16} {:>7} {:>10} {:>10}   {paper}", ms.len(), f(mean(|m| m.ncap)), f(mean(|m| m.mpo_rad)));
    }
    Ok(())
}
