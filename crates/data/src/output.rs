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
            replace(&from, &to).map_err(io(&to))?;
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

/// Moves `from` to `to`, replacing a file there. Readers see the old file or the whole new one.
///
/// Where `to` is a file, the two are exchanged (Linux's `renameat2` with `RENAME_EXCHANGE`), and the old file is
/// left at `from`, in the staging folder that [`Staged::commit`] removes. A plain rename over an existing file
/// makes ext4 write the new file back at once (its `auto_da_alloc`, against a crash): `softsmart simulate`'s commit
/// of its 1.1-MB trace took 1.7–2.3 ms so, and 0.8 ms exchanged, 0.6 ms of which removing the old files (README,
/// section Speed). Elsewhere, and where the file system cannot exchange, it is a plain rename.
fn replace(from: &Path, to: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    if std::fs::symlink_metadata(to).is_ok_and(|m| m.is_file()) {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, from, CWD, to, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(()),
            // Not supported here (the kernel or the file system): rename.
            Err(rustix::io::Errno::INVAL | rustix::io::Errno::NOSYS | rustix::io::Errno::OPNOTSUPP) => {}
            Err(e) => return Err(e.into()),
        }
    }
    std::fs::rename(from, to)
}

/// Writes `text` to `path` through a temporary file beside it and a rename: readers see the old file or the
/// whole new one.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), DataError> {
    let tmp = temporary_beside(path)?;
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// The temporary file [`write_atomic`] writes `path` through, its folder made.
fn temporary_beside(path: &Path) -> Result<PathBuf, DataError> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(parent.join(format!(".{name}.tmp-{}", std::process::id())))
}

/// Whether [`write_atomic`] can write `path`: its folder made, its temporary file created and removed, and no folder
/// where the file goes. For a command to check before work that takes long; the error is the write's.
pub fn check_writable(path: &Path) -> Result<(), DataError> {
    if path.is_dir() {
        return Err(DataError::Write { file: path.display().to_string(), message: "is a folder".into() });
    }
    let tmp = temporary_beside(path)?;
    std::fs::write(&tmp, "").map_err(io(&tmp))?;
    std::fs::remove_file(&tmp).map_err(io(&tmp))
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
        let e = check_writable(&under).unwrap_err().to_string();
        assert!(e.contains("cannot write") && e.contains("a-file"), "{e}");
        let e = check_writable(&d).unwrap_err().to_string();
        assert!(e.contains("cannot write") && e.contains("is a folder"), "{e}");
        check_writable(&d.join("fine.toml")).unwrap();
        let e = Staged::new(&file.join("dir")).err().unwrap().to_string();
        assert!(e.contains("cannot write") && e.contains("a-file"), "{e}");
        // A file where the output folder should be.
        let e = Staged::new(&file).err().unwrap().to_string();
        assert!(e.contains("cannot write") && e.contains("not a folder"), "{e}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "only the file");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A commit over an earlier output replaces its files (exchanged where the system can) and keeps the others; the
    /// old files go with the staging folder. A folder where a file should go is refused, and kept with its contents.
    #[test]
    fn a_commit_replaces_the_staged_files_and_nothing_else() {
        let d = std::env::temp_dir().join(format!("softsmart-commit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let out = d.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("trace.csv"), "old trace").unwrap();
        std::fs::write(out.join("plot.png"), "an earlier plot").unwrap();
        let mut st = Staged::new(&out).unwrap();
        std::fs::write(st.path("trace.csv"), "new trace").unwrap();
        std::fs::write(st.path("metrics.json"), "{}").unwrap();
        st.commit().unwrap();
        assert_eq!(std::fs::read_to_string(out.join("trace.csv")).unwrap(), "new trace");
        assert_eq!(std::fs::read_to_string(out.join("metrics.json")).unwrap(), "{}");
        assert_eq!(std::fs::read_to_string(out.join("plot.png")).unwrap(), "an earlier plot");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "no staging folder left, the old trace with it");
        std::fs::remove_file(out.join("metrics.json")).unwrap();
        std::fs::create_dir_all(out.join("metrics.json").join("inside")).unwrap();
        let mut st = Staged::new(&out).unwrap();
        std::fs::write(st.path("metrics.json"), "{}").unwrap();
        let e = st.commit().unwrap_err().to_string();
        assert!(e.contains("cannot write") && e.contains("metrics.json"), "{e}");
        assert!(out.join("metrics.json").join("inside").is_dir(), "the folder is kept");
        let _ = std::fs::remove_dir_all(&d);
    }
}
