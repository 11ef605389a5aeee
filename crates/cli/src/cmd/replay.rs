//! `softsmart replay`: a controller over a recorded closed-loop log, beside what was logged.

use std::path::PathBuf;

use anyhow::{Context, Result};
use softsmart_control::{ControllerKind, Settings};
use softsmart_replay::{ReplayOptions, TicksPerRow, replay};

use super::Staged;

#[derive(clap::Args)]
pub struct Args {
    /// A closed-loop log of the authors' format (SPEC §9).
    log: PathBuf,
    /// Which controller to run: smc, smc-ndob or smart.
    #[arg(long, value_parser = ControllerKind::from_name)]
    controller: ControllerKind,
    /// Controller settings (TOML) over our defaults: what the file leaves out stays ours.
    #[arg(long)]
    settings: Option<PathBuf>,
    /// A model file (as `identify` writes) for the controller's nominal model and its η bounds.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output folder: replay.csv and replay.json.
    #[arg(long)]
    out: PathBuf,
    /// Run one controller tick per log row instead of round(dt / period).
    #[arg(long)]
    one_tick_per_row: bool,
    /// Longest time between two rows filled with interpolated ticks (s); a longer gap is an error.
    #[arg(long, default_value_t = ReplayOptions::default().max_gap_s)]
    max_gap: f64,
    /// Skip malformed rows (each reported) instead of stopping at the first.
    #[arg(long)]
    skip_malformed: bool,
}

pub fn run(a: Args) -> Result<()> {
    let settings =
        softsmart_sim::scenario::settings_with(Settings::default(), a.settings.as_deref(), a.model.as_deref())?;
    let log = super::read_log(&a.log, a.skip_malformed)?;
    let ticks_per_row = if a.one_tick_per_row { TicksPerRow::One } else { TicksPerRow::Auto };
    let r = replay(&log, a.controller, &settings, &ReplayOptions { ticks_per_row, max_gap_s: a.max_gap })?;
    let mut out = Staged::new(&a.out)?;
    let csv_path = out.path("replay.csv");
    softsmart_replay::write_rows_csv(&csv_path, &r.rows)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    let mut v = serde_json::to_value(&r.summary)?;
    v["skipped_rows"] = log.skipped.len().into();
    let json = serde_json::to_string_pretty(&v)?;
    std::fs::write(out.path("replay.json"), format!("{json}\n"))?;
    out.commit()?;
    println!("{json}");
    Ok(())
}
