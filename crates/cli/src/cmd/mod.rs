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

pub use softsmart_data::output::Staged;

/// Reads an authors' log; with `skip`, malformed rows are skipped instead of stopping the read, each reported.
pub fn read_log(path: &std::path::Path, skip: bool) -> anyhow::Result<softsmart_data::AuthorsLog> {
    let opts = softsmart_data::ReadOptions { skip_malformed: skip, ..Default::default() };
    let log = softsmart_data::read_authors_log(path, &opts)?;
    log.skipped.iter().for_each(|s| eprintln!("warning: skipped {}", s.error));
    Ok(log)
}
