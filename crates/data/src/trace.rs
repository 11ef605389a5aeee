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

impl TraceRow {
    /// The first field a log's row cannot hold, as (column of [`TRACE_HEADER`], name, value, what it must be):
    /// every value finite, the angles within ±2π rad (more than a turn is no pose), the pressures within −1 to
    /// 150 psi (as the authors' reader's), a mode of 0, 1 or 2, a contact force ≥ 0. `None` for a good row.
    pub fn first_bad_field(&self) -> Option<(usize, &'static str, f64, &'static str)> {
        use core::f64::consts::TAU;
        let angle = "an angle within ±2π rad";
        let pressure = "a pressure between -1 and 150 psi (-0.0069 to 1.034 MPa)";
        let (lo, hi) = (-crate::MPA_PER_PSI, 150.0 * crate::MPA_PER_PSI);
        let checks = [
            (0, "t", self.t, self.t.is_finite(), "a finite time (s)"),
            (1, "theta", self.theta, self.theta.abs() <= TAU, angle),
            (2, "theta_measured", self.theta_measured, self.theta_measured.abs() <= TAU, angle),
            (3, "theta_d", self.theta_d, self.theta_d.abs() <= TAU, angle),
            (4, "theta_a", self.theta_a, self.theta_a.abs() <= TAU, angle),
            (5, "p1_cmd", self.p1_cmd, (lo..=hi).contains(&self.p1_cmd), pressure),
            (6, "p1", self.p1, (lo..=hi).contains(&self.p1), pressure),
            (7, "tau_hat", self.tau_hat, self.tau_hat.is_finite(), "a finite torque (N*m)"),
            (8, "mode", f64::from(self.mode), self.mode <= 2, "a mode of 0, 1 or 2"),
            (
                9,
                "contact_force",
                self.contact_force.unwrap_or(0.0),
                self.contact_force.is_none_or(|f| f >= 0.0),
                "a force >= 0 N",
            ),
        ];
        checks.into_iter().find(|c| !c.3).map(|(i, f, v, _, e)| (i, f, v, e))
    }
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

/// The header of our trace CSV.
pub const TRACE_HEADER: &str = "t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force";

/// Appends `rows` as CSV lines to `out`: the bytes `csv::Writer::serialize` gives (floats by `ryu`, the shortest
/// representation that reads back to the same f64; `None` as an empty field), written directly. None of those
/// fields can need quoting, and skipping the writer's per-field quoting scan and serde's dispatch saves 40 %: 3.2 ms
/// against 5.6 ms for the 7001 rows of a 70-s trace (`cargo bench -p softsmart-data`, one core, 2026-12-18).
pub fn format_trace_rows(rows: &[TraceRow], out: &mut Vec<u8>) {
    let mut f = ryu::Buffer::new();
    let mut i = itoa::Buffer::new();
    for r in rows {
        for v in [r.t, r.theta, r.theta_measured, r.theta_d, r.theta_a, r.p1_cmd, r.p1, r.tau_hat] {
            out.extend_from_slice(f.format(v).as_bytes());
            out.push(b',');
        }
        out.extend_from_slice(i.format(r.mode).as_bytes());
        out.push(b',');
        if let Some(c) = r.contact_force {
            out.extend_from_slice(f.format(c).as_bytes());
        }
        out.push(b'\n');
    }
}

/// Appends a chunk of rows, preceded by the header if it is the trace's first: as a CSV writer, which writes the
/// header with the first row, so an empty trace is an empty file.
fn format_chunk(rows: &[TraceRow], first: bool, out: &mut Vec<u8>) {
    if first && !rows.is_empty() {
        out.extend_from_slice(TRACE_HEADER.as_bytes());
        out.push(b'\n');
    }
    format_trace_rows(rows, out);
}

/// Writes a trace as our CSV (header [`TRACE_HEADER`]), the rows by [`format_trace_rows`]. A long trace is
/// formatted in chunks on every core (`std::thread::scope`), then written in order: the bytes are those of one
/// writer.
pub fn write_trace_csv(path: &std::path::Path, trace: &Trace) -> Result<(), crate::DataError> {
    let file = path.display().to_string();
    let io = |e: &dyn std::fmt::Display| crate::DataError::Write { file: file.clone(), message: e.to_string() };
    let format = |rows: &[TraceRow], first: bool| -> Vec<u8> {
        let mut out = Vec::with_capacity(rows.len() * 170 + TRACE_HEADER.len() + 1);
        format_chunk(rows, first, &mut out);
        out
    };
    const CHUNK_MIN: usize = 2000;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    let chunks = (trace.rows.len() / CHUNK_MIN).clamp(1, threads);
    let size = trace.rows.len().div_ceil(chunks).max(1);
    let parts: Vec<Vec<u8>> = if chunks == 1 {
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
        std::io::Write::write_all(&mut f, &part).map_err(|e| io(&e))?;
    }
    Ok(())
}

/// Formats trace rows on another thread as they are produced and appends them to its file, the bytes of
/// [`write_trace_csv`]: `softsmart simulate` runs its trial on one core while its trace is formatted and written on
/// the other (formatting was a fifth of the command's time, and writing the whole 1.1-MB text after the trial
/// another 0.8 ms).
pub struct TraceWriter {
    file: String,
    tx: Option<std::sync::mpsc::Sender<Vec<TraceRow>>>,
    handle: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

impl TraceWriter {
    /// Creates `path` (empty) and starts the formatting thread.
    pub fn create(path: &std::path::Path) -> Result<Self, crate::DataError> {
        let file = path.display().to_string();
        let mut f = std::fs::File::create(path)
            .map_err(|e| crate::DataError::Write { file: file.clone(), message: e.to_string() })?;
        let (tx, rx) = std::sync::mpsc::channel::<Vec<TraceRow>>();
        let (beside, (moved, has_moved)) = (Beside::now(), std::sync::mpsc::channel::<()>());
        let handle = std::thread::spawn(move || {
            beside.leave();
            let _ = moved.send(());
            let mut out = Vec::with_capacity(170 * STREAM_CHUNK_ROWS);
            let mut first = true;
            for rows in rx {
                out.clear();
                format_chunk(&rows, first, &mut out);
                first &= rows.is_empty();
                std::io::Write::write_all(&mut f, &out)?;
            }
            Ok(())
        });
        // Waiting lets the new thread run at once, on this CPU where it was put, and leave it (see `Beside`).
        let _ = has_moved.recv();
        Ok(Self { file, tx: Some(tx), handle: Some(handle) })
    }

    /// Rows to append, in order.
    pub fn push(&mut self, rows: &[TraceRow]) {
        if let Some(tx) = &self.tx {
            // The send fails only when the thread has stopped on a write error, which `finish` reports.
            let _ = tx.send(rows.to_vec());
        }
    }

    /// Waits for the last rows to be written; the first write error, if any.
    pub fn finish(mut self) -> Result<(), crate::DataError> {
        let io = |message: String| crate::DataError::Write { file: self.file.clone(), message };
        self.tx = None;
        match self.handle.take().expect("joined only here").join() {
            Ok(written) => written.map_err(|e| io(e.to_string())),
            Err(_) => Err(io("the trace's formatting thread panicked".into())),
        }
    }
}

impl Drop for TraceWriter {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Where the formatting thread should not run: the CPU its creator runs on. Woken by the simulation's thread after
/// every chunk, the formatter is put on the waker's CPU (wake-affine), and the two took turns on one CPU while the
/// other idled (`perf sched timehist` of `simulate`, 2 CPUs: 4.5 ms of formatting among the trial's 7.5 ms on CPU 0,
/// CPU 1 idle). Leaving the creator's CPU to it, when the process may run on another, makes them run side by side.
/// A hint: where the affinity cannot be read or set, the thread runs where the scheduler puts it. The new thread
/// starts on its creator's CPU too, behind it: the creator waits until it has moved.
#[derive(Clone, Copy)]
struct Beside {
    #[cfg(target_os = "linux")]
    cpu: usize,
}

impl Beside {
    fn now() -> Self {
        Self {
            #[cfg(target_os = "linux")]
            cpu: rustix::thread::sched_getcpu(),
        }
    }

    /// Called on the new thread: every CPU the process may use but the creator's, when there is another.
    fn leave(&self) {
        #[cfg(target_os = "linux")]
        if let Ok(mut set) = rustix::thread::sched_getaffinity(None)
            && set.count() > 1
            && set.is_set(self.cpu)
        {
            set.unset(self.cpu);
            let _ = rustix::thread::sched_setaffinity(None, &set);
        }
    }
}

/// Rows a [`TraceWriter`]'s buffer has room for at first (5 s at 100 Hz, the simulator's chunk); it grows for more.
const STREAM_CHUNK_ROWS: usize = 500;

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
        check_row(&file, line, &r, rows.last())?;
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(crate::DataError::Empty { file, expected: "trace rows after the header" });
    }
    let crushable = false;
    Ok(Trace { rows, crushed_at: None, crushable })
}

/// A log's row `r` at `line`, after `prev`: [`TraceRow::first_bad_field`], and time increasing.
fn check_row(file: &str, line: usize, r: &TraceRow, prev: Option<&TraceRow>) -> Result<(), crate::DataError> {
    let bad = |column, field, value: f64, expected| crate::DataError::Malformed {
        file: file.to_string(),
        line,
        column,
        field,
        value: format!("{value:?}"),
        expected,
    };
    if let Some((column, field, value, expected)) = r.first_bad_field() {
        return Err(bad(column, field, value, expected));
    }
    match prev {
        Some(p) if r.t <= p.t => Err(bad(0, "t", r.t, "a time later than the previous row's")),
        _ => Ok(()),
    }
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

/// The topic of a planar tick log's MCAP messages (`softsmart rig controller --mcap`).
pub const TICK_TOPIC: &str = "/softsmart/tick";
/// The topic of a 2-DOF tick log's MCAP messages.
pub const SEGMENT_TICK_TOPIC: &str = "/softsmart/segment_tick";

/// A message of an MCAP file that is not what `expected` says, at message `line` of `file`.
pub(crate) fn bad_message(file: &str, line: usize, value: String, expected: &'static str) -> crate::DataError {
    crate::DataError::Malformed { file: file.to_string(), line, column: 0, field: "message", value, expected }
}

/// The messages on `topic` of the MCAP file at `path`, each with its number in the file (from 1, what errors call
/// its line), in order. An unfinished file (the process was killed) is read up to its last complete record.
/// `expected` says what the file should be.
pub(crate) fn mcap_messages(
    path: &std::path::Path,
    topic: &str,
    expected: &'static str,
) -> Result<Vec<(usize, Vec<u8>)>, crate::DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| crate::DataError::Io { file: file.clone(), message: e.to_string() })?;
    let bad = |line: usize, value: String| bad_message(&file, line, value, expected);
    let stream = mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
        .map_err(|e| bad(0, e.to_string()))?;
    let mut out = Vec::new();
    for (i, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            // A file cut by a kill ends in a partial record: keep what came before it.
            Err(_) if !out.is_empty() => break,
            Err(e) => return Err(bad(i + 1, e.to_string())),
        };
        if m.channel.topic == topic {
            out.push((i + 1, m.data.into_owned()));
        }
    }
    Ok(out)
}

/// Whether the MCAP file at `path` holds a message on `topic`: read up to the first one (false for a file that is
/// unreadable or not MCAP), without keeping the messages [`mcap_messages`] collects.
pub(crate) fn mcap_has_topic(path: &std::path::Path, topic: &str) -> bool {
    let Ok(bytes) = std::fs::read(path) else { return false };
    let Ok(stream) = mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into()) else {
        return false;
    };
    stream.map_while(Result::ok).any(|m| m.channel.topic == topic)
}

/// Reads the ticks of a planar tick log in MCAP (`softsmart rig controller --mcap`): the JSON messages on
/// [`TICK_TOPIC`]. An unfinished file (the process was killed) is read up to its last complete record.
pub fn read_rig_ticks(path: &std::path::Path) -> Result<Vec<RigTick>, crate::DataError> {
    let file = path.display().to_string();
    const EXPECTED: &str = "an MCAP file of JSON tick records on /softsmart/tick";
    let bad = |line: usize, value: String| bad_message(&file, line, value, EXPECTED);
    let mut ticks: Vec<RigTick> = Vec::new();
    for (line, data) in mcap_messages(path, TICK_TOPIC, EXPECTED)? {
        let tick: RigTick = serde_json::from_slice(&data).map_err(|e| bad(line, e.to_string()))?;
        check_row(&file, line, &tick.trace, ticks.last().map(|t| &t.trace))?;
        ticks.push(tick);
    }
    if ticks.is_empty() {
        // A 2-DOF tick log says so: its readers are the 2-DOF ones.
        let expected = match mcap_has_topic(path, SEGMENT_TICK_TOPIC) {
            true => {
                "trace rows on /softsmart/tick, not a 2-DOF tick log's (/softsmart/segment_tick: `--dof 2` reads it)"
            }
            false => "trace rows on /softsmart/tick",
        };
        return Err(crate::DataError::Empty { file, expected });
    }
    Ok(ticks)
}

/// Reads a tick log in MCAP (`softsmart rig controller --mcap`): the `trace` member of each tick
/// ([`read_rig_ticks`]; each also carries the measurement, the command and the controller's telemetry).
pub fn read_trace_mcap(path: &std::path::Path) -> Result<Trace, crate::DataError> {
    let rows = read_rig_ticks(path)?.into_iter().map(|t| t.trace).collect();
    Ok(Trace { rows, crushed_at: None, crushable: false })
}

/// What a log file is, told by its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// Our trace CSV, or the rig's CSV tick log (`t,theta…` header).
    TraceCsv,
    /// The rig's MCAP tick log (`\x89MCAP` magic).
    Mcap,
    /// Anything else: an authors' log (SPEC §9), whose reader says what is wrong with it, an unreadable file too.
    Authors,
}

/// The format of the log at `path` ([`LogFormat`]), from its first bytes.
pub fn log_format(path: &std::path::Path) -> LogFormat {
    let mut head = [0u8; 7];
    let n = std::fs::File::open(path).and_then(|mut f| std::io::Read::read(&mut f, &mut head)).unwrap_or(0);
    match &head[..n] {
        h if h.starts_with(b"t,theta") => LogFormat::TraceCsv,
        h if h.starts_with(b"\x89MCAP") => LogFormat::Mcap,
        _ => LogFormat::Authors,
    }
}

/// Reads a trace from any file the tools write or read ([`log_format`]): our trace CSV, an MCAP tick log, else an
/// authors' closed-loop log (with `skip_malformed`, malformed rows are skipped and returned with the trace). An
/// open-loop log is refused: it has no θ_d.
pub fn read_any_trace(
    path: &std::path::Path,
    skip_malformed: bool,
) -> Result<(Trace, Vec<crate::SkippedLine>), crate::DataError> {
    match log_format(path) {
        LogFormat::TraceCsv => return Ok((read_trace_csv(path)?, Vec::new())),
        LogFormat::Mcap => return Ok((read_trace_mcap(path)?, Vec::new())),
        LogFormat::Authors => {}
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

    /// The formatting thread leaves its creator's CPU when the process may run on another (and stays put when it
    /// may not): after `leave` the kernel has moved it, so the CPU it runs on is another one.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_formatting_thread_leaves_its_creators_cpu() {
        let beside = Beside::now();
        let allowed = rustix::thread::sched_getaffinity(None).unwrap();
        let (cpu, others) = std::thread::spawn(move || {
            beside.leave();
            (rustix::thread::sched_getcpu(), rustix::thread::sched_getaffinity(None).unwrap())
        })
        .join()
        .unwrap();
        if allowed.count() > 1 {
            assert_ne!(cpu, beside.cpu, "the thread still runs on its creator's CPU");
            assert!(!others.is_set(beside.cpu) && others.count() == allowed.count() - 1);
        } else {
            assert_eq!(others, allowed, "one CPU allowed: nothing to leave");
        }
    }

    /// `n` rows at 100 Hz, every mode, the contact force known on every other row.
    fn sample_rows(n: usize) -> Vec<TraceRow> {
        (0..n)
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
            .collect()
    }

    #[test]
    fn a_trace_written_in_chunks_is_the_bytes_of_one_writer_and_reads_back() {
        let rows = sample_rows(7001);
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
        write_trace_csv(&path, &Trace::default()).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"", "an empty trace is an empty file, as one writer makes it");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The format by the first bytes: a trace's header, the MCAP magic, anything else (a missing file too) an
    /// authors' log, whose reader reports what is wrong.
    #[test]
    fn a_logs_format_is_told_by_its_first_bytes() {
        let dir = std::env::temp_dir().join(format!("softsmart-format-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases: [(&[u8], LogFormat); 4] = [
            (b"t,theta,theta_measured\n", LogFormat::TraceCsv),
            (b"\x89MCAP0\r\n", LogFormat::Mcap),
            (b"0.0146|  3.0e+00|", LogFormat::Authors),
            (b"", LogFormat::Authors),
        ];
        for (i, (bytes, want)) in cases.into_iter().enumerate() {
            let p = dir.join(format!("{i}.log"));
            std::fs::write(&p, bytes).unwrap();
            assert_eq!(log_format(&p), want, "{bytes:?}");
        }
        assert_eq!(log_format(&dir.join("missing.log")), LogFormat::Authors);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A row holding a value no log can (an angle past a turn, a pressure past 150 psi, a negative force, time
    /// going back) is refused with its line, field and value: `metrics` printed an RMSE of inf on θ_d = 1e300.
    #[test]
    fn rows_no_log_can_hold_are_refused_with_the_field() {
        let dir = std::env::temp_dir().join(format!("softsmart-trace-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trace.csv");
        type Edit = fn(&mut TraceRow);
        let edits: [(Edit, &str); 5] = [
            (|r| r.theta_d = 1e300, "theta_d"),
            (|r| r.theta = -7.0, "theta"),
            (|r| r.p1 = 2.0, "p1"),
            (|r| r.contact_force = Some(-1.0), "contact_force"),
            (|r| r.t = 0.0, "t"),
        ];
        for (edit, want) in edits {
            let mut rows = sample_rows(20);
            edit(&mut rows[7]);
            write_trace_csv(&path, &Trace { rows, crushed_at: None, crushable: false }).unwrap();
            match read_trace_csv(&path) {
                Err(crate::DataError::Malformed { line: 9, field, .. }) if field == want => {}
                other => panic!("{want}: {other:?}"),
            }
        }
        // The limits themselves are good values.
        let mut rows = sample_rows(3);
        (rows[1].theta, rows[1].p1) = (-core::f64::consts::TAU, 150.0 * crate::MPA_PER_PSI);
        assert!(rows.iter().all(|r| r.first_bad_field().is_none()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn by_csv(rows: &[TraceRow]) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        for r in rows {
            w.serialize(r).unwrap();
        }
        w.into_inner().unwrap()
    }

    /// The direct formatter gives the csv writer's bytes for the values a trace can hold and for the edge cases:
    /// a missing θ (NaN), infinities, −0, subnormals, the extremes of the exponent, every mode code.
    #[test]
    fn the_direct_formatter_writes_what_the_csv_writer_writes_for_edge_values() {
        let odd =
            [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0, 5e-324, f64::MAX, f64::MIN_POSITIVE, 1e16, 1e-7];
        let rows: Vec<TraceRow> = odd
            .iter()
            .enumerate()
            .map(|(i, &v)| TraceRow {
                t: i as f64,
                theta: v,
                theta_measured: -v,
                theta_d: v * 0.5,
                theta_a: 1.0 / v,
                p1_cmd: v,
                p1: 0.1,
                tau_hat: v,
                mode: [0, 1, 2, 9, 10, 255][i % 6],
                contact_force: (i % 2 == 0).then_some(v),
            })
            .collect();
        let mut out = Vec::new();
        format_trace_rows(&rows, &mut out);
        assert_eq!(String::from_utf8(out).unwrap(), String::from_utf8(by_csv(&rows)).unwrap());
    }

    /// Rows given in chunks to the writer's thread are the bytes of one writer ([`write_trace_csv`]).
    #[test]
    fn a_trace_formatted_as_it_comes_is_the_bytes_of_write_trace_csv() {
        let mut rows = sample_rows(1234);
        rows[0].theta = f64::NAN;
        let dir = std::env::temp_dir().join(format!("softsmart-trace-writer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
        let trace = Trace { rows: rows.clone(), crushed_at: None, crushable: false };
        write_trace_csv(&a, &trace).unwrap();
        let mut w = TraceWriter::create(&b).unwrap();
        w.push(&[]);
        for c in rows.chunks(500) {
            w.push(c);
        }
        w.push(&[]);
        w.finish().unwrap();
        assert_eq!(std::fs::read(&b).unwrap(), std::fs::read(&a).unwrap());
        let empty = TraceWriter::create(&b).unwrap();
        empty.finish().unwrap();
        assert_eq!(std::fs::read(&b).unwrap(), b"", "no rows: an empty file, as write_trace_csv");
        // A file that cannot be made is named.
        let e = TraceWriter::create(&a.join("under-a-file.csv")).err().unwrap().to_string();
        assert!(e.contains("cannot write") && e.contains("under-a-file.csv"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    proptest::proptest! {
        /// Any f64 bit patterns and mode codes: the same bytes as the csv writer.
        #[test]
        fn the_direct_formatter_matches_the_csv_writer(bits in proptest::collection::vec(proptest::num::u64::ANY, 10), mode: u8, known: bool) {
            let v: Vec<f64> = bits.iter().map(|&b| f64::from_bits(b)).collect();
            let row = TraceRow {
                t: v[0], theta: v[1], theta_measured: v[2], theta_d: v[3], theta_a: v[4], p1_cmd: v[5], p1: v[6],
                tau_hat: v[7], mode, contact_force: known.then_some(v[8]),
            };
            let mut out = Vec::new();
            format_trace_rows(&[row], &mut out);
            proptest::prop_assert_eq!(out, by_csv(&[row]));
        }
    }
}
