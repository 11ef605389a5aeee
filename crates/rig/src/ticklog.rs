//! The tick log: an observer of the controller node that hands each tick to a writer thread of its own, so
//! disk I/O never blocks the control loop. The hand-over is a bounded channel (4096 ticks, 41 s at 100 Hz): if
//! the disk falls that far behind, ticks are dropped and counted rather than memory growing. The writer writes
//! our trace CSV with one unbuffered `write` per tick and, if asked, an MCAP file (unchunked, uncompressed, one
//! JSON message per tick on `/softsmart/tick`, so robotics viewers open it). What reached the writer survives a
//! `kill -9` in both files; the MCAP summary and footer are written on a clean stop (readers take an unfinished
//! file with `IgnoreEndMagic`, as `softsmart metrics` does).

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

/// The tick log of records `R` ([`TickRecord`] for the planar controller, [`SegmentTickRecord`] for the 2-DOF).
pub struct TickLog<R: LogRecord = TickRecord> {
    tx: Option<mpsc::SyncSender<R>>,
    writer: Option<std::thread::JoinHandle<()>>,
    dropped: Arc<AtomicU64>,
    /// Wait for the writer instead of dropping ([`Self::waiting`]).
    wait: bool,
}

impl<R: LogRecord> TickLog<R> {
    /// Creates the CSV log at `path` and, with `mcap`, an MCAP log beside it.
    pub fn create(path: &std::path::Path, mcap: Option<&std::path::Path>) -> std::io::Result<Self> {
        let mut f = std::fs::File::create(path)?;
        f.write_all(R::HEADER)?;
        let mut m = match mcap {
            Some(p) => {
                let file = std::fs::File::create(p)?;
                let mut w = mcap::WriteOptions::new()
                    .use_chunks(false)
                    .compression(None)
                    .create(file)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let sid = w
                    .add_schema(R::SCHEMA_NAME, "jsonschema", R::SCHEMA)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let cid = w
                    .add_channel(sid, R::TOPIC, "json", &std::collections::BTreeMap::new())
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                Some((w, cid))
            }
            None => None,
        };
        let (tx, rx) = mpsc::sync_channel::<R>(CAPACITY);
        let writer = std::thread::spawn(move || {
            let mut line = String::with_capacity(256);
            for (seq, rec) in rx.into_iter().enumerate() {
                line.clear();
                rec.csv_line(&mut line);
                let _ = f.write_all(line.as_bytes());
                if let Some((w, cid)) = m.as_mut() {
                    let ns = (rec.time().max(0.0) * 1e9) as u64;
                    let header = mcap::records::MessageHeader {
                        channel_id: *cid,
                        sequence: seq as u32,
                        log_time: ns,
                        publish_time: ns,
                    };
                    let _ = w.write_to_known_channel(&header, &serde_json::to_vec(&rec).unwrap_or_default());
                }
            }
            if let Some((mut w, _)) = m {
                let _ = w.finish();
            }
        });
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

    /// Waits until every tick handed over is written, and closes the files.
    pub fn close(&mut self) {
        self.tx.take();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

impl<R: LogRecord> Drop for TickLog<R> {
    fn drop(&mut self) {
        self.close();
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
        log.close();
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
        planar.close();
        assert!(!softsmart_data::is_segment_run(&pmcap));
        let e = softsmart_data::read_segment_log(&pmcap).unwrap_err().to_string();
        assert!(e.contains("planar.mcap") && e.contains("segment_tick"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
