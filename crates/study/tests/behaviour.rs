//! This crate's behaviour tests, one topic a file (`tests/<topic>.rs`), built as one test binary. Each binary
//! links the whole dependency tree once: a binary per topic, the workspace's 40, took 104 s to build on 2 cores,
//! one per crate 27 s (`cargo test --release --workspace --no-run` after touching the tests, 2026-12-18).
//! Run one topic with `cargo test -p <crate> --test behaviour <topic>::`.

mod chosen;
mod knee;
mod missed;
mod plant;
mod plants;
mod release;
mod segment_study;
mod shards;
mod tune;
