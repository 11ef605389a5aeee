#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod authors;
mod error;
pub mod metrics;
pub mod output;
pub mod segment_log;
pub mod segment_metrics;
pub mod shared;
pub mod synthetic;
pub mod trace;

pub use authors::{AuthorsLog, AuthorsRow, ClosedLoopColumns, LogKind, ReadOptions, SkippedLine, read_authors_log};
pub use error::DataError;
pub use metrics::{Metrics, MetricsSettings, compute as compute_metrics};
pub use segment_log::{SegmentLog, read_segment_log};
pub use segment_metrics::{
    SegmentContact, SegmentRunMetrics, SegmentSample, is_segment_run, read_segment_run, segment_run_metrics,
    segment_runs_metrics,
};
pub use trace::{
    LogFormat, RigTick, SEGMENT_TICK_TOPIC, TICK_TOPIC, TRACE_HEADER, Trace, TraceRow, TraceWriter, format_trace_rows,
    log_format, read_any_trace, read_rig_ticks, read_trace_csv, read_trace_mcap, write_trace_csv,
};

/// One psi in MPa.
pub const MPA_PER_PSI: f64 = 0.006_894_757_293_168;
