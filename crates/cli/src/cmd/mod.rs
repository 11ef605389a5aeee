//! One module per subcommand, and the helpers they share.
pub mod fit_regulator;
pub mod identify;
pub mod metrics;
pub mod model;
pub mod replay;
pub mod reproduce;
pub mod rig;
pub mod simulate;
pub mod study;
pub mod validate;
pub mod validate_sim;

use std::path::Path;

use anyhow::{Context, Result};
use softsmart_control::Settings;

/// Loads controller settings from TOML (unknown fields rejected) and validates them.
pub fn load_settings(path: &Path) -> Result<Settings> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read settings", path.display()))?;
    let s: Settings = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    s.validate().with_context(|| format!("{}: invalid settings", path.display()))?;
    Ok(s)
}

pub use softsmart_data::output::Staged;
