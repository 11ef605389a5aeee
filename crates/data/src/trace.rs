//! The trace: one row per control tick, shared by simulation, replay, identification and rig logs.

use serde::{Deserialize, Serialize};

/// One control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// True bending angle θ (rad) — the plant's in simulation, the measured one for real logs.
    pub theta: f64,
    /// θ as the controller measured it (rad).
    pub theta_measured: f64,
    /// Desired angle θ_d (rad).
    pub theta_d: f64,
    /// Tracked reference θ_a (rad).
    pub theta_a: f64,
    /// Commanded chamber-1 pressure (MPa).
    pub p1_cmd: f64,
    /// Chamber-1 pressure (MPa): the plant's in simulation, the measured one for real logs.
    pub p1: f64,
    /// τ̂ = M·Δ̂ (N·m); 0 for controllers without an observer.
    pub tau_hat: f64,
    /// Mode: 0 tracking, 1 compliance, 2 recovery.
    pub mode: u8,
    /// Contact force magnitude at the tip (N); `None` where unknown (real logs).
    pub contact_force: Option<f64>,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Rows in time order.
    pub rows: Vec<TraceRow>,
    /// When a compliant obstacle was crushed (s); `None` if not crushed or unknown.
    pub crushed_at: Option<f64>,
    /// Whether the run had a crushable obstacle (so `crushed` is meaningful).
    pub crushable: bool,
}

impl Trace {
    /// Whether contact forces are known (simulation) or must be inferred (real logs).
    pub fn knows_contact(&self) -> bool {
        self.rows.first().is_some_and(|r| r.contact_force.is_some())
    }
}

/// Writes a trace as our CSV (header `t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force`).
/// A long trace is formatted in chunks on every core (`std::thread::scope`), then written in order: the bytes
/// are those of one writer, and formatting the floats was a third of `softsmart simulate`'s time.
pub fn write_trace_csv(path: &std::path::Path, trace: &Trace) -> Result<(), crate::DataError> {
    let file = path.display().to_string();
    let io = |e: &dyn std::fmt::Display| crate::DataError::Io { file: file.clone(), message: e.to_string() };
    let format = |rows: &[TraceRow], header: bool| -> Result<Vec<u8>, csv::Error> {
        let mut w = csv::WriterBuilder::new().has_headers(header).from_writer(Vec::with_capacity(rows.len() * 160));
        for r in rows {
            w.serialize(r)?;
        }
        w.into_inner().map_err(|e| e.into_error().into())
    };
    const CHUNK_MIN: usize = 2000;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    let chunks = (trace.rows.len() / CHUNK_MIN).clamp(1, threads);
    let size = trace.rows.len().div_ceil(chunks).max(1);
    let parts: Vec<Result<Vec<u8>, csv::Error>> = if chunks == 1 {
        vec![format(&trace.rows, true)]
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = trace
                .rows
                .chunks(size)
                .enumerate()
                .map(|(i, c)| {
                    let format = &format;
                    s.spawn(move || format(c, i == 0))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("formatting a trace chunk does not panic")).collect()
        })
    };
    let mut f = std::fs::File::create(path).map_err(|e| io(&e))?;
    for part in parts {
        std::io::Write::write_all(&mut f, &part.map_err(|e| io(&e))?).map_err(|e| io(&e))?;
    }
    Ok(())
}

/// Reads one of our trace CSV files (`softsmart simulate`'s `trace.csv`, header
/// `t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force`). Errors name the file and line.
pub fn read_trace_csv(path: &std::path::Path) -> Result<Trace, crate::DataError> {
    let file = path.display().to_string();
    let mut rdr = csv::Reader::from_path(path)
        .map_err(|e| crate::DataError::Io { file: file.clone(), message: e.to_string() })?;
    let mut rows: Vec<TraceRow> = Vec::new();
    for (i, rec) in rdr.deserialize::<TraceRow>().enumerate() {
        let line = i + 2;
        let r = rec.map_err(|e| crate::DataError::Malformed {
            file: file.clone(),
            line,
            column: 0,
            field: "row",
            value: e.to_string(),
            expected: "the trace columns t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force",
        })?;
        let finite = [r.t, r.theta, r.theta_measured, r.theta_d, r.theta_a, r.p1_cmd, r.p1, r.tau_hat]
            .iter()
            .all(|v| v.is_finite());
        if !finite || r.mode > 2 || rows.last().is_some_and(|p| r.t <= p.t) {
            return Err(crate::DataError::Malformed {
                file: file.clone(),
                line,
                column: 0,
                field: "row",
                value: format!("{r:?}"),
                expected: "finite values, a mode of 0, 1 or 2, and increasing time",
            });
        }
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(crate::DataError::Empty { file, expected: "trace rows after the header" });
    }
    let crushable = false;
    Ok(Trace { rows, crushed_at: None, crushable })
}

/// One controller tick of a planar rig's tick log, as its MCAP holds it (`softsmart rig controller --mcap`): the
/// measurement and the command beside the trace row. What planar identification reads from a robot's log.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct RigTick {
    /// The trace row, as the controller saw it (θ measured).
    pub trace: TraceRow,
    /// Measured ψ (rad).
    pub psi: f64,
    /// Measured p1, p2, p3 (MPa).
    pub pressures: [f64; 3],
    /// Commanded p1, p2, p3 (MPa).
    pub command: [f64; 3],
    /// 0 controlled (or excited), 1 stale pose (vented), 2 failed step (vented).
    #[serde(default)]
    pub status: u8,
}

/// Reads the ticks of a planar tick log in MCAP (`softsmart rig controller --mcap`): the JSON messages on
/// `/softsmart/tick`. An unfinished file (the process was killed) is read up to its last complete record.
pub fn read_rig_ticks(path: &std::path::Path) -> Result<Vec<RigTick>, crate::DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| crate::DataError::Io { file: file.clone(), message: e.to_string() })?;
    let bad = |line: usize, value: String| crate::DataError::Malformed {
        file: file.clone(),
        line,
        column: 0,
        field: "message",
        value,
        expected: "an MCAP file of JSON tick records on /softsmart/tick",
    };
    let stream = mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
        .map_err(|e| bad(0, e.to_string()))?;
    let mut ticks: Vec<RigTick> = Vec::new();
    for (i, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            // A file cut by a kill ends in a partial record: keep what came before it.
            Err(_) if !ticks.is_empty() => break,
            Err(e) => return Err(bad(i + 1, e.to_string())),
        };
        if m.channel.topic != "/softsmart/tick" {
            continue;
        }
        ticks.push(serde_json::from_slice(&m.data).map_err(|e| bad(i + 1, e.to_string()))?);
    }
    if ticks.is_empty() {
        return Err(crate::DataError::Empty { file, expected: "trace rows on /softsmart/tick" });
    }
    Ok(ticks)
}

/// Reads a tick log in MCAP (`softsmart rig controller --mcap`): the `trace` member of each tick
/// ([`read_rig_ticks`]; each also carries the measurement, the command and the controller's telemetry).
pub fn read_trace_mcap(path: &std::path::Path) -> Result<Trace, crate::DataError> {
    let rows = read_rig_ticks(path)?.into_iter().map(|t| t.trace).collect();
    Ok(Trace { rows, crushed_at: None, crushable: false })
}

/// Reads a trace from any file the tools write or read: our trace CSV (`t,theta…` header), an MCAP tick log
/// (`\x89MCAP` magic), else an authors' closed-loop log (with `skip_malformed`, malformed rows are skipped and
/// returned with the trace). An open-loop log is refused: it has no θ_d.
pub fn read_any_trace(
    path: &std::path::Path,
    skip_malformed: bool,
) -> Result<(Trace, Vec<crate::SkippedLine>), crate::DataError> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| crate::DataError::Io { file: path.display().to_string(), message: e.to_string() })?;
    let head = &head[..n];
    if head.starts_with(b"t,theta") {
        return Ok((read_trace_csv(path)?, Vec::new()));
    }
    if head.starts_with(b"\x89MCAP") {
        return Ok((read_trace_mcap(path)?, Vec::new()));
    }
    let log = crate::read_authors_log(path, &crate::ReadOptions { skip_malformed, ..crate::ReadOptions::default() })?;
    let trace = log.to_trace().ok_or_else(|| crate::DataError::Empty {
        file: log.file.clone(),
        expected: "a closed-loop log (an open-loop log has no θ_d: metrics need a closed-loop log)",
    })?;
    Ok((trace, log.skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_written_in_chunks_is_the_bytes_of_one_writer_and_reads_back() {
        let rows: Vec<TraceRow> = (0..7001)
            .map(|i| {
                let t = i as f64 * 0.01;
                TraceRow {
                    t,
                    theta: -0.3 * t.sin(),
                    theta_measured: -0.3 * t.sin() + 1e-4,
                    theta_d: -0.3,
                    theta_a: -0.3,
                    p1_cmd: 0.1 + 0.01 * t.cos(),
                    p1: 0.1,
                    tau_hat: 1e-3 * t,
                    mode: (i % 3) as u8,
                    contact_force: (i % 2 == 0).then_some(0.5 * t),
                }
            })
            .collect();
        let trace = Trace { rows, crushed_at: None, crushable: false };
        let dir = std::env::temp_dir().join(format!("softsmart-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trace.csv");
        write_trace_csv(&path, &trace).unwrap();
        let mut one = csv::Writer::from_writer(Vec::new());
        for r in &trace.rows {
            one.serialize(r).unwrap();
        }
        assert_eq!(std::fs::read(&path).unwrap(), one.into_inner().unwrap(), "the same bytes as one writer");
        assert_eq!(read_trace_csv(&path).unwrap().rows, trace.rows);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
