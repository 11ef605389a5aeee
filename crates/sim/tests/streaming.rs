//! A trial's rows given to a sink as they are recorded (`run_graph_streaming`, what `softsmart simulate` formats
//! on a second core) are the trace's rows, in order, in chunks of `STREAM_CHUNK`, and the trial is the same.

use std::path::PathBuf;

use softsmart_data::TraceRow;
use softsmart_sim::runner::STREAM_CHUNK;
use softsmart_sim::{LoadedScenario, RunOptions, run_graph_streaming, run_trial};

#[test]
fn the_rows_streamed_are_the_trace_in_order_and_the_trial_is_unchanged() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    let mut ls = LoadedScenario::load(&p).unwrap();
    ls.scenario.duration = 12.345;
    let mut got: Vec<TraceRow> = Vec::new();
    let mut sizes = Vec::new();
    let mut sink = |rows: &[TraceRow]| {
        sizes.push(rows.len());
        got.extend_from_slice(rows);
    };
    let streamed = run_graph_streaming(&ls, 1, &RunOptions::default(), None, None, Some(&mut sink)).unwrap().result;
    let plain = run_trial(&ls, 1, &RunOptions::default()).unwrap();
    assert_eq!(streamed.trace, plain.trace);
    assert_eq!(got, plain.trace.rows);
    let n = plain.trace.rows.len();
    assert!(n > 2 * STREAM_CHUNK, "{n} rows: more than two chunks");
    let (last, full) = sizes.split_last().unwrap();
    assert!(full.iter().all(|&s| s == STREAM_CHUNK), "{sizes:?}");
    assert_eq!(*last, n - full.len() * STREAM_CHUNK);
}
