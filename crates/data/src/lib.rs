#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod authors;
mod error;

pub use authors::{AuthorsLog, AuthorsRow, ClosedLoopColumns, LogKind, ReadOptions, SkippedLine, read_authors_log};
pub use error::DataError;

/// One psi in MPa.
pub const MPA_PER_PSI: f64 = 0.006_894_757_293_168;
