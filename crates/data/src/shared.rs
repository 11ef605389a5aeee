//! Where the authors' logs are (SPEC §9): `$SOFTSMART_DATA`, else `../shared/data` beside the repository.
//! They come from the authors' public repository and are never copied into this one; tests that need them
//! skip, saying so, when they are absent, unless `SOFTSMART_REQUIRE_DATA=1` (CI), which makes absence a
//! failure.

use std::io::Write;
use std::path::PathBuf;

/// Environment variable naming the folder of the authors' logs (with `0531/` and `sysid/` inside).
pub const DATA_ENV: &str = "SOFTSMART_DATA";
/// Environment variable that turns a missing folder into a test failure.
pub const REQUIRE_ENV: &str = "SOFTSMART_REQUIRE_DATA";

/// The folder of the authors' logs: `$SOFTSMART_DATA`, else `../shared/data` from the repository root.
pub fn authors_data_dir() -> PathBuf {
    match std::env::var_os(DATA_ENV) {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
}

/// For tests: the folder when it holds the authors' logs. Absent, it writes one line to the terminal
/// (not captured by the test harness) saying `test` was skipped and why, and returns `None`; with
/// `SOFTSMART_REQUIRE_DATA=1` it panics instead.
pub fn authors_data_or_skip(test: &str) -> Option<PathBuf> {
    let d = authors_data_dir();
    if d.join("0531").is_dir() && d.join("sysid").is_dir() {
        return Some(d);
    }
    let why = format!(
        "the authors' logs are not at {} (set {DATA_ENV}; they come from the authors' public repository, see README)",
        d.display()
    );
    if std::env::var(REQUIRE_ENV).is_ok_and(|v| v == "1") {
        panic!("{test}: {REQUIRE_ENV}=1 and {why}");
    }
    // Straight to the stderr handle: the harness captures print macros, and this line must be seen.
    let _ = writeln!(std::io::stderr(), "skipped {test}: {why}");
    None
}
