//! The tick log: an observer of the controller node that hands each tick to a writer thread of its own, so
//! disk I/O never blocks the control loop. The hand-over is a bounded channel (4096 ticks, 41 s at 100 Hz): if
//! the disk falls that far behind, ticks are dropped and counted rather than memory growing. The writer writes
//! our trace CSV with one unbuffered `write` per tick and, if asked, an MCAP file (unchunked, uncompressed, one
//! JSON message per tick on `/softsmart/tick`, so robotics viewers open it). What reached the writer survives a
//! `kill -9` in both files; the MCAP summary and footer are written on a clean stop (readers take an unfinished
//! file with `IgnoreEndMagic`, as `softsmart metrics` does). A write that fails stops that file at its last tick
//! (no hole, even once the disk has room again) without holding up the loop; [`TickLog::close`] returns it
//! ([`WriteFailure`]), and the runtime ends the run with it.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;

use softsmart_nodes::{ControllerNode, Link, Nanos, Observer, SegmentControllerNode, SegmentTickRecord, TickRecord};

/// Ticks the hand-over holds.
pub const CAPACITY: usize = 4096;

/// What a tick log holds: one record per tick, its CSV line and its MCAP message.
pub trait LogRecord: serde::Serialize + Send + 'static {
    /// The CSV header line, with its newline.
    const HEADER: &'static [u8];
    /// The MCAP channel's topic, and its schema's name and JSON schema.
    const TOPIC: &'static str;
    /// See [`Self::TOPIC`].
    const SCHEMA_NAME: &'static str;
    /// See [`Self::TOPIC`].
    const SCHEMA: &'static [u8];
    /// Appends the record's CSV line, with its newline, to `line`.
    fn csv_line(&self, line: &mut String);
    /// The tick's time (s).
    fn time(&self) -> f64;
}

impl LogRecord for TickRecord {
    const HEADER: &'static [u8] = b"t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force\n";
    const TOPIC: &'static str = softsmart_data::TICK_TOPIC;
    const SCHEMA_NAME: &'static str = "softsmart.TraceRow";
    const SCHEMA: &'static [u8] = br#"{"type":"object","title":"softsmart controller tick","properties":{"trace":{"type":"object"},"psi":{"type":"number"},"pressures":{"type":"array"},"command":{"type":"array"},"pose_age":{"type":"number"},"telemetry":{"type":["object","null"]},"status":{"type":"integer"}}}"#;
    fn csv_line(&self, line: &mut String) {
        use std::fmt::Write as _;
        let r = self.trace;
        let _ = writeln!(
            line,
            "{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},",
            r.t, r.theta, r.theta_measured, r.theta_d, r.theta_a, r.p1_cmd, r.p1, r.tau_hat, r.mode
        );
    }
    fn time(&self) -> f64 {
        self.trace.t
    }
}

impl LogRecord for SegmentTickRecord {
    const HEADER: &'static [u8] = b"t,theta_x,theta_y,theta_x_d,theta_y_d,theta_x_a,theta_y_a,p1_cmd,p2_cmd,p3_cmd,p1,p2,p3,tau_hat_x,tau_hat_y,mode,statistic,direction_x,direction_y,status\n";
    const TOPIC: &'static str = softsmart_data::SEGMENT_TICK_TOPIC;
    const SCHEMA_NAME: &'static str = "softsmart.SegmentTickRecord";
    const SCHEMA: &'static [u8] = br#"{"type":"object","title":"softsmart 2-DOF controller tick","properties":{"t":{"type":"number"},"theta_x":{"type":"number"},"theta_y":{"type":"number"},"mode":{"type":"integer"},"status":{"type":"integer"}}}"#;
    fn csv_line(&self, line: &mut String) {
        use std::fmt::Write as _;
        let r = self;
        let v = [
            r.t,
            r.theta_x,
            r.theta_y,
            r.theta_x_d,
            r.theta_y_d,
            r.theta_x_a,
            r.theta_y_a,
            r.p1_cmd,
            r.p2_cmd,
            r.p3_cmd,
            r.p1,
            r.p2,
            r.p3,
            r.tau_hat_x,
            r.tau_hat_y,
        ];
        for x in v {
            let _ = write!(line, "{x},");
        }
        let _ = writeln!(line, "{},{},{},{},{}", r.mode, r.statistic, r.direction_x, r.direction_y, r.status);
    }
    fn time(&self) -> f64 {
        self.t
    }
}

/// The first write the tick log's writer could not make: the log holds every tick before `tick`, perhaps part of
/// `tick`'s line, and nothing after it, in the file that failed (a full disk, a removed drive). The writer stops
/// writing that file at its first error (an MCAP file gets no summary after it either), so the log never has a hole
/// in it, and the control loop goes on: the run reports it at its end.
#[derive(Debug)]
pub struct WriteFailure {
    /// The file that could not be written.
    pub file: std::path::PathBuf,
    /// The first tick not written (counted from 0); with `lost` 0, the ticks written before closing failed.
    pub tick: u64,
    /// Its time (s).
    pub t: f64,
    /// Ticks handed over that this file lacks (0: every tick is in it, but closing it failed).
    pub lost: u64,
    /// The error.
    pub error: std::io::Error,
}

impl std::fmt::Display for WriteFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = self.file.display();
        match self.lost {
            0 => write!(f, "{file}: could not close it after its {} ticks: {}", self.tick, self.error),
            n => write!(
                f,
                "{file}: could not write tick {} (t = {} s) or the {} after it: {}",
                self.tick,
                self.t,
                n - 1,
                self.error
            ),
        }
    }
}

/// One file the writer writes, and its first failure.
struct Sink<W> {
    out: W,
    path: std::path::PathBuf,
    failure: Option<WriteFailure>,
}

impl<W> Sink<W> {
    fn new(out: W, path: &std::path::Path) -> Self {
        Self { out, path: path.to_path_buf(), failure: None }
    }

    /// Runs `write` unless this file has failed; counts a tick it lacks.
    fn write(&mut self, tick: u64, t: f64, write: impl FnOnce(&mut W) -> std::io::Result<()>) {
        match &mut self.failure {
            Some(f) => f.lost += 1,
            None => {
                if let Err(error) = write(&mut self.out) {
                    self.failure = Some(WriteFailure { file: self.path.clone(), tick, t, lost: 1, error });
                }
            }
        }
    }
}

/// The writer thread's loop: every record from `rx` to the CSV and, if any, the MCAP file (its channel `cid`);
/// returns the first failure (the CSV's before the MCAP's).
fn write_ticks<R: LogRecord, W: Write, M: Write + std::io::Seek>(
    rx: mpsc::Receiver<R>,
    mut csv: Sink<W>,
    mut mcap: Option<(Sink<mcap::Writer<M>>, u16)>,
) -> Option<WriteFailure> {
    let (mut line, mut ticks, mut last) = (String::with_capacity(256), 0, f64::NAN);
    for (seq, rec) in rx.into_iter().enumerate() {
        let (tick, t) = (seq as u64, rec.time());
        (ticks, last) = (tick + 1, t);
        line.clear();
        rec.csv_line(&mut line);
        csv.write(tick, t, |f| f.write_all(line.as_bytes()));
        if let Some((m, cid)) = mcap.as_mut() {
            let ns = (t.max(0.0) * 1e9) as u64;
            let header =
                mcap::records::MessageHeader { channel_id: *cid, sequence: seq as u32, log_time: ns, publish_time: ns };
            m.write(tick, t, |w| {
                let json = serde_json::to_vec(&rec).map_err(std::io::Error::other)?;
                w.write_to_known_channel(&header, &json).map_err(mcap_error)
            });
        }
    }
    let mcap = match mcap {
        None => None,
        // No summary after a failed write (the writer's drop would append one): the file ends where it failed.
        Some((m, _)) if m.failure.is_some() => {
            drop(m.out.into_inner());
            m.failure
        }
        // The summary and footer: every message is in the file, which readers take without them.
        Some((mut m, _)) => m.out.finish().err().map(|e| WriteFailure {
            file: m.path.clone(),
            tick: ticks,
            t: last,
            lost: 0,
            error: mcap_error(e),
        }),
    };
    csv.failure.or(mcap)
}

fn mcap_error(e: mcap::McapError) -> std::io::Error {
    match e {
        mcap::McapError::Io(e) => e,
        e => std::io::Error::other(e.to_string()),
    }
}

/// The tick log of records `R` ([`TickRecord`] for the planar controller, [`SegmentTickRecord`] for the 2-DOF).
pub struct TickLog<R: LogRecord = TickRecord> {
    tx: Option<mpsc::SyncSender<R>>,
    writer: Option<std::thread::JoinHandle<Option<WriteFailure>>>,
    dropped: Arc<AtomicU64>,
    /// Wait for the writer instead of dropping ([`Self::waiting`]).
    wait: bool,
}

impl<R: LogRecord> TickLog<R> {
    /// Creates the CSV log at `path` and, with `mcap`, an MCAP log beside it.
    pub fn create(path: &std::path::Path, mcap: Option<&std::path::Path>) -> std::io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let mcap = mcap.map(|p| std::fs::File::create(p).map(|f| (f, p))).transpose()?;
        Self::from_writers(file, path, mcap)
    }

    /// [`Self::create`] on writers already open (`path` and the MCAP's path name them in a [`WriteFailure`]).
    fn from_writers<W: Write + Send + 'static, M: Write + std::io::Seek + Send + 'static>(
        mut csv: W,
        path: &std::path::Path,
        mcap: Option<(M, &std::path::Path)>,
    ) -> std::io::Result<Self> {
        csv.write_all(R::HEADER)?;
        let m = match mcap {
            Some((file, p)) => {
                let other = |e: mcap::McapError| std::io::Error::other(format!("{}: {e}", p.display()));
                let mut w =
                    mcap::WriteOptions::new().use_chunks(false).compression(None).create(file).map_err(other)?;
                let sid = w.add_schema(R::SCHEMA_NAME, "jsonschema", R::SCHEMA).map_err(other)?;
                let cid = w.add_channel(sid, R::TOPIC, "json", &std::collections::BTreeMap::new()).map_err(other)?;
                Some((Sink::new(w, p), cid))
            }
            None => None,
        };
        let (tx, rx) = mpsc::sync_channel::<R>(CAPACITY);
        let csv = Sink::new(csv, path);
        let writer = std::thread::spawn(move || write_ticks(rx, csv, m));
        Ok(Self { tx: Some(tx), writer: Some(writer), dropped: Arc::new(AtomicU64::new(0)), wait: false })
    }

    /// This log, handing each tick over by waiting for the writer when it is [`CAPACITY`] ticks behind instead of
    /// dropping the tick: for the controller node on a simulated clock, which runs a minute's ticks in a fraction
    /// of a second, and has no deadline to keep.
    pub fn waiting(mut self) -> Self {
        self.wait = true;
        self
    }

    /// Hands one tick to the writer; drops and counts it if the writer is [`CAPACITY`] ticks behind (unless
    /// [`Self::waiting`]).
    pub fn log(&self, rec: R) {
        let Some(tx) = &self.tx else { return };
        let sent = if self.wait { tx.send(rec).is_ok() } else { tx.try_send(rec).is_ok() };
        if !sent {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Ticks dropped because the writer fell behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Waits until every tick handed over is written, and closes the files; the first write that failed, if any
    /// (once: a second call returns `Ok`).
    pub fn close(&mut self) -> Result<(), WriteFailure> {
        self.tx.take();
        match self.writer.take().map(|w| w.join()) {
            Some(Ok(Some(failure))) => Err(failure),
            Some(Err(_)) => Err(WriteFailure {
                file: std::path::PathBuf::from("the tick log"),
                tick: 0,
                t: f64::NAN,
                lost: 0,
                error: std::io::Error::other("its writer thread panicked"),
            }),
            _ => Ok(()),
        }
    }
}

impl<R: LogRecord> Drop for TickLog<R> {
    fn drop(&mut self) {
        // A log closed by its owner has already reported its failure; one dropped unclosed has no one to tell.
        let _ = self.close();
    }
}

impl<M: Link, P: Link> Observer<SegmentControllerNode<M, P>> for TickLog<SegmentTickRecord> {
    fn after_tick(&mut self, node: &SegmentControllerNode<M, P>, _: usize, _: Nanos) {
        if let Some(r) = node.record() {
            self.log(r);
        }
    }
}

impl<M: Link, P: Link> Observer<ControllerNode<M, P>> for TickLog {
    fn after_tick(&mut self, node: &ControllerNode<M, P>, _: usize, _: Nanos) {
        // Only ticks after the first pose: before it the controller has not started.
        if node.started()
            && let Some((rec, _)) = node.last()
        {
            self.log(*rec);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 2-DOF CSV line is what the `csv` crate writes for the record under the header (field names, order and
    /// values read back equal), so every CSV reader of `SegmentTickRecord` reads the streamed log.
    #[test]
    fn the_2dof_csv_line_matches_the_record() {
        let r = SegmentTickRecord {
            t: 1.25,
            theta_x: -0.1,
            theta_y: 0.2,
            theta_x_d: 0.3,
            theta_y_d: -0.4,
            theta_x_a: 0.5,
            theta_y_a: 0.6,
            p1_cmd: 0.07,
            p2_cmd: 0.08,
            p3_cmd: 0.09,
            p1: 0.1,
            p2: 0.11,
            p3: 0.12,
            tau_hat_x: 1e-3,
            tau_hat_y: -2e-3,
            mode: 2,
            statistic: 0.0125,
            direction_x: 0.6,
            direction_y: -0.8,
            status: 1,
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(r).unwrap();
        let want = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let header = want.lines().next().unwrap();
        assert_eq!(std::str::from_utf8(SegmentTickRecord::HEADER).unwrap().trim_end(), header);
        let mut line = String::new();
        r.csv_line(&mut line);
        let text = format!("{header}\n{line}");
        let back: SegmentTickRecord = csv::Reader::from_reader(text.as_bytes()).deserialize().next().unwrap().unwrap();
        assert_eq!(back, r);
    }

    /// `softsmart metrics` reads the 2-DOF tick log as streamed: measured q against q_d, the modes, the vented
    /// ticks (status ≠ 0) left out; with the contact given, a detection 0.2 s into it and its direction's error.
    #[test]
    fn the_2dof_log_reads_as_a_run() {
        let mut text = String::from_utf8(SegmentTickRecord::HEADER.to_vec()).unwrap();
        for k in 0..200u32 {
            let t = 0.01 * f64::from(k);
            let mode = if (120..150).contains(&k) { 1 } else { 0 };
            let r = SegmentTickRecord {
                t,
                theta_x: 0.1 + if k == 50 { 1.0 } else { 0.001 },
                theta_x_d: 0.1,
                mode,
                direction_x: if k >= 120 { 1.0 } else { 0.0 },
                status: if k == 50 { 1 } else { 0 },
                ..SegmentTickRecord::default()
            };
            r.csv_line(&mut text);
        }
        let p = std::env::temp_dir().join(format!("softsmart-ticklog-run-{}.csv", std::process::id()));
        std::fs::write(&p, text).unwrap();
        assert!(softsmart_data::is_segment_run(&p));
        let contact = softsmart_data::SegmentContact { interval: (1.0, 1.6), direction: Some(0.5) };
        let rows = softsmart_data::read_segment_run(&p, Some(contact)).unwrap();
        assert_eq!(rows.len(), 199, "the vented tick is left out");
        let m = softsmart_data::segment_run_metrics(&rows);
        assert!((m.rmse_rad - 0.001).abs() < 1e-12 && (m.max_error_rad - 0.001).abs() < 1e-12, "{m:?}");
        assert!((m.detection_latency_s.unwrap() - 0.2).abs() < 1e-9 && m.false_detections == 0, "{m:?}");
        assert!((m.contact_direction_error_rad.unwrap() - 0.5).abs() < 1e-12, "{m:?}");
        assert_eq!((m.switches, m.final_mode.as_str()), (2, "tracking"));
    }

    /// The 2-DOF MCAP tick log (`--mcap`) reads as its CSV: the same rows for `metrics` (`read_segment_run`) and for
    /// identification (`read_segment_log`), both written by the log's own writer; it is told a 2-DOF run by its
    /// topic, which a planar MCAP tick log is not; the planar readers refuse it, saying `--dof 2` reads it, and the
    /// 2-DOF ones refuse a planar one, naming its topic.
    #[test]
    fn the_2dof_mcap_reads_as_its_csv() {
        let dir = std::env::temp_dir().join(format!("softsmart-ticklog-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (csv, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
        let log = TickLog::<SegmentTickRecord>::create(&csv, Some(&mcap)).unwrap().waiting();
        for k in 0..200u32 {
            let t = 0.01 * f64::from(k);
            log.log(SegmentTickRecord {
                t,
                theta_x: 0.1 * (3.0 * t).sin(),
                theta_y: -0.05 * t,
                theta_x_d: 0.1,
                p1: 0.05 + 0.01 * t,
                p2: 0.02,
                p3: 0.006,
                mode: u8::from((120..150).contains(&k)),
                direction_x: if k >= 120 { 1.0 } else { 0.0 },
                status: u8::from(k == 50),
                ..SegmentTickRecord::default()
            });
        }
        let mut log = log;
        log.close().unwrap();
        assert!(softsmart_data::is_segment_run(&mcap) && softsmart_data::is_segment_run(&csv));
        let run = |p: &std::path::Path| softsmart_data::read_segment_run(p, None).unwrap();
        assert_eq!(run(&mcap), run(&csv));
        assert_eq!(run(&mcap).len(), 199, "the vented tick left out");
        let ident = |p: &std::path::Path| softsmart_data::read_segment_log(p).unwrap();
        assert_eq!(ident(&mcap), ident(&csv));
        assert_eq!(ident(&mcap).t.len(), 200);
        // The planar readers refuse it, saying which reads it.
        let e = softsmart_data::read_rig_ticks(&mcap).unwrap_err().to_string();
        assert!(e.contains("run.mcap") && e.contains("--dof 2"), "{e}");
        // A planar tick log in MCAP is no 2-DOF run.
        let (pcsv, pmcap) = (dir.join("planar.csv"), dir.join("planar.mcap"));
        let mut planar = TickLog::<TickRecord>::create(&pcsv, Some(&pmcap)).unwrap().waiting();
        planar.log(TickRecord {
            trace: softsmart_data::TraceRow {
                t: 0.01,
                theta: -0.1,
                theta_measured: -0.1,
                theta_d: -0.1,
                theta_a: -0.1,
                p1_cmd: 0.05,
                p1: 0.05,
                tau_hat: 0.0,
                mode: 0,
                contact_force: None,
            },
            psi: 5.3,
            pressures: [0.05, 0.006, 0.006],
            command: [0.05, 0.006, 0.006],
            pose_age: 0.004,
            telemetry: None,
            status: 0,
        });
        planar.close().unwrap();
        assert!(!softsmart_data::is_segment_run(&pmcap));
        let e = softsmart_data::read_segment_log(&pmcap).unwrap_err().to_string();
        assert!(e.contains("planar.mcap") && e.contains("segment_tick"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A disk that fills: it takes `room` more bytes, the write that reaches the end short (as `write(2)` does),
    /// then refuses with "no space left"; the bytes shared so the test reads what reached it. `regain` bytes of
    /// room come back after the first refusal, as when another process frees space.
    #[derive(Clone)]
    struct FillingDisk {
        bytes: Arc<std::sync::Mutex<std::io::Cursor<Vec<u8>>>>,
        room: Arc<AtomicU64>,
        regain: u64,
    }

    impl FillingDisk {
        fn new(room: u64, regain: u64) -> Self {
            Self { bytes: Arc::default(), room: Arc::new(AtomicU64::new(room)), regain }
        }
        fn text(&self) -> String {
            String::from_utf8_lossy(self.bytes.lock().unwrap().get_ref()).into_owned()
        }
    }

    impl Write for FillingDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let room = self.room.load(Ordering::Relaxed);
            if room == 0 {
                self.room.store(self.regain, Ordering::Relaxed);
                return Err(std::io::Error::from(std::io::ErrorKind::StorageFull));
            }
            let n = buf.len().min(room as usize);
            self.room.store(room - n as u64, Ordering::Relaxed);
            self.bytes.lock().unwrap().write(&buf[..n])
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl std::io::Seek for FillingDisk {
        fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
            self.bytes.lock().unwrap().seek(to)
        }
    }

    fn tick(k: u32) -> SegmentTickRecord {
        SegmentTickRecord { t: 0.01 * f64::from(k), theta_x: 0.1, ..SegmentTickRecord::default() }
    }

    /// A disk that fills mid-run: the CSV holds the ticks before the failure whole and nothing after it, even once
    /// the disk has room again (no hole in the log), and closing the log reports the file, the first tick not
    /// written, its time and how many are missing. The control loop is not held up: every tick is handed over.
    #[test]
    fn a_full_disk_is_reported_and_leaves_no_hole() {
        let line = |k: u32| {
            let mut l = String::new();
            tick(k).csv_line(&mut l);
            l
        };
        // Room for the header, 40 lines and 10 bytes of the 41st.
        let room = (SegmentTickRecord::HEADER.len() + (0..40).map(|k| line(k).len()).sum::<usize>() + 10) as u64;
        let disk = FillingDisk::new(room, 1 << 20);
        let path = std::path::Path::new("/mnt/usb/run.csv");
        let mut log =
            TickLog::<SegmentTickRecord>::from_writers(disk.clone(), path, None::<(FillingDisk, _)>).unwrap().waiting();
        for k in 0..100 {
            log.log(tick(k));
        }
        let f = log.close().unwrap_err();
        assert_eq!((f.file.as_path(), f.tick, f.lost), (path, 40, 60), "{f}");
        assert!((f.t - 0.40).abs() < 1e-12 && f.error.kind() == std::io::ErrorKind::StorageFull, "{f:?}");
        let e = f.to_string();
        assert!(e.starts_with("/mnt/usb/run.csv: could not write tick 40 (t = 0.4 s) or the 59 after it"), "{e}");
        let text = disk.text();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 40 + 1, "the header, 40 whole lines and the part of the 41st");
        for (k, l) in (0..).zip(&lines[1..41]) {
            assert_eq!(format!("{l}\n"), line(k), "tick {k} whole");
        }
        assert_eq!(lines[41], &line(40)[..10], "the line cut by the full disk");
        assert_eq!(text.len() as u64, room, "nothing written once space came back");
        assert!(log.close().is_ok(), "reported once");
        // A disk with room enough: no failure.
        let disk = FillingDisk::new(1 << 20, 0);
        let mut log =
            TickLog::<SegmentTickRecord>::from_writers(disk.clone(), path, None::<(FillingDisk, _)>).unwrap().waiting();
        (0..100).for_each(|k| log.log(tick(k)));
        assert!(log.close().is_ok());
        assert_eq!(disk.text().lines().count(), 101);
    }

    /// The MCAP log on a disk that fills: its failure names the MCAP file, and the CSV beside it is whole; on one
    /// with room for every message but not the summary, closing it is what fails, with every tick in it.
    #[test]
    fn a_full_disk_under_the_mcap_log_is_reported() {
        let path = std::path::Path::new("/mnt/usb/run.csv");
        let mpath = std::path::Path::new("/mnt/usb/run.mcap");
        let run = |room: u64| {
            // Space comes back after the failure: nothing more is written, no summary either.
            let (csv, mcap) = (FillingDisk::new(1 << 20, 0), FillingDisk::new(room, 1 << 20));
            let mut log = TickLog::<SegmentTickRecord>::from_writers(csv.clone(), path, Some((mcap.clone(), mpath)))
                .unwrap()
                .waiting();
            (0..100).for_each(|k| log.log(tick(k)));
            (log.close(), csv.text().lines().count(), mcap.bytes.lock().unwrap().get_ref().len())
        };
        let (whole, _, size) = run(1 << 20);
        assert!(whole.is_ok());
        let (closed, lines, written) = run(size as u64 / 2);
        assert_eq!(written, size / 2, "the MCAP file ends where the disk filled");
        let f = closed.unwrap_err();
        assert_eq!(f.file.as_path(), mpath, "{f}");
        assert!(f.tick > 0 && f.tick < 100 && f.lost == 100 - f.tick, "{f}");
        assert_eq!(lines, 101, "the CSV has every tick");
        // Room for the messages and not the summary: every tick is in, closing fails.
        let f = run(size as u64 - 1).0.unwrap_err();
        assert_eq!((f.file.as_path(), f.tick, f.lost), (mpath, 100, 0), "{f}");
        assert!(f.to_string().starts_with("/mnt/usb/run.mcap: could not close it after its 100 ticks"), "{f}");
    }
}
