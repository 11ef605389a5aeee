//! One module per subcommand, and the helpers they share.
pub mod fit_regulator;
pub mod identify;
pub mod metrics;
pub mod model;
pub mod replay;
pub mod reproduce;
pub mod rig;
pub mod simulate;
pub mod validate;
pub mod validate_sim;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use softsmart_control::Settings;

/// Loads controller settings from TOML (unknown fields rejected) and validates them.
pub fn load_settings(path: &Path) -> Result<Settings> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read settings", path.display()))?;
    let s: Settings = toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    s.validate().with_context(|| format!("{}: invalid settings", path.display()))?;
    Ok(s)
}

/// Files written to a staging folder beside `dir` and moved into `dir` only when all are complete, so an
/// error never leaves `dir` half-overwritten.
pub struct Staged {
    dir: PathBuf,
    stage: PathBuf,
    files: Vec<String>,
}

impl Staged {
    /// Starts staging output for `dir`.
    pub fn new(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            bail!("--out {}: exists and is not a folder", dir.display());
        }
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).with_context(|| format!("cannot create {}", parent.display()))?;
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let stage = parent.join(format!(".{name}.staging-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&stage);
        std::fs::create_dir_all(&stage).with_context(|| format!("cannot create {}", stage.display()))?;
        Ok(Self { dir: dir.to_path_buf(), stage, files: Vec::new() })
    }

    /// Path to write `name` to while staging.
    pub fn path(&mut self, name: &str) -> PathBuf {
        self.files.push(name.to_owned());
        self.stage.join(name)
    }

    /// Moves every staged file into the output folder.
    pub fn commit(self) -> Result<()> {
        std::fs::create_dir_all(&self.dir).with_context(|| format!("cannot create {}", self.dir.display()))?;
        for f in &self.files {
            let (from, to) = (self.stage.join(f), self.dir.join(f));
            if let Some(p) = to.parent() {
                std::fs::create_dir_all(p)?;
            }
            std::fs::rename(&from, &to)
                .with_context(|| format!("cannot move {} to {}", from.display(), to.display()))?;
        }
        let _ = std::fs::remove_dir_all(&self.stage);
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.stage);
    }
}
