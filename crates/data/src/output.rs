//! Outputs written whole or not at all: files are staged beside the output folder and moved into it only
//! when every one is complete, so an error never leaves a half-written output.

use std::path::{Path, PathBuf};

use crate::DataError;

fn io(file: &Path) -> impl Fn(std::io::Error) -> DataError + '_ {
    move |e| DataError::Write { file: file.display().to_string(), message: e.to_string() }
}

/// Files staged for an output folder.
pub struct Staged {
    dir: PathBuf,
    stage: PathBuf,
    files: Vec<String>,
}

impl Staged {
    /// Starts staging output for `dir` (which must be a folder if it exists).
    pub fn new(dir: &Path) -> Result<Self, DataError> {
        if dir.exists() && !dir.is_dir() {
            return Err(DataError::Write {
                file: dir.display().to_string(),
                message: "exists and is not a folder".into(),
            });
        }
        let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(io(parent))?;
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let stage = parent.join(format!(".{name}.staging-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&stage);
        std::fs::create_dir_all(&stage).map_err(io(&stage))?;
        Ok(Self { dir: dir.to_path_buf(), stage, files: Vec::new() })
    }

    /// Path to write `name` to while staging.
    pub fn path(&mut self, name: &str) -> PathBuf {
        self.files.push(name.to_owned());
        self.stage.join(name)
    }

    /// Moves every staged file into the output folder.
    pub fn commit(self) -> Result<(), DataError> {
        std::fs::create_dir_all(&self.dir).map_err(io(&self.dir))?;
        for f in &self.files {
            let (from, to) = (self.stage.join(f), self.dir.join(f));
            if let Some(p) = to.parent() {
                std::fs::create_dir_all(p).map_err(io(p))?;
            }
            std::fs::rename(&from, &to).map_err(io(&to))?;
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

/// Writes `text` to `path` through a temporary file beside it and a rename: readers see the old file or the
/// whole new one.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), DataError> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Writes `rows` as CSV (a header of the field names) to `path` through [`write_atomic`]: whole or not at all.
pub fn write_csv_rows<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), DataError> {
    let bad = |message: String| DataError::Write { file: path.display().to_string(), message };
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| bad(e.to_string()))?;
    }
    let bytes = w.into_inner().map_err(|e| bad(e.to_string()))?;
    write_atomic(path, &String::from_utf8(bytes).map_err(|e| bad(e.to_string()))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that cannot be made says so, naming the path (not "cannot read"), and leaves nothing behind.
    #[test]
    fn a_write_that_cannot_be_made_says_so() {
        let d = std::env::temp_dir().join(format!("softsmart-output-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let file = d.join("a-file");
        std::fs::write(&file, "x").unwrap();
        // Under a file: neither the atomic write nor a staged folder can be made.
        let under = file.join("out.toml");
        let e = write_atomic(&under, "y").unwrap_err().to_string();
        assert!(e.contains("cannot write") && e.contains("a-file"), "{e}");
        let e = Staged::new(&file.join("dir")).err().unwrap().to_string();
        assert!(e.contains("cannot write") && e.contains("a-file"), "{e}");
        // A file where the output folder should be.
        let e = Staged::new(&file).err().unwrap().to_string();
        assert!(e.contains("cannot write") && e.contains("not a folder"), "{e}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "only the file");
        let _ = std::fs::remove_dir_all(&d);
    }
}
