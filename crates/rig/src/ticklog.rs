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

use softsmart_nodes::{ControllerNode, Link, Nanos, Observer, TickRecord};

/// Ticks the hand-over holds.
pub const CAPACITY: usize = 4096;

/// The tick log.
pub struct TickLog {
    tx: Option<mpsc::SyncSender<TickRecord>>,
    writer: Option<std::thread::JoinHandle<()>>,
    dropped: Arc<AtomicU64>,
}

impl TickLog {
    /// Creates the CSV log at `path` and, with `mcap`, an MCAP log beside it.
    pub fn create(path: &std::path::Path, mcap: Option<&std::path::Path>) -> std::io::Result<Self> {
        let mut f = std::fs::File::create(path)?;
        f.write_all(b"t,theta,theta_measured,theta_d,theta_a,p1_cmd,p1,tau_hat,mode,contact_force\n")?;
        let mut m = match mcap {
            Some(p) => {
                let file = std::fs::File::create(p)?;
                let mut w = mcap::WriteOptions::new()
                    .use_chunks(false)
                    .compression(None)
                    .create(file)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let schema = br#"{"type":"object","title":"softsmart controller tick","properties":{"trace":{"type":"object"},"psi":{"type":"number"},"pressures":{"type":"array"},"command":{"type":"array"},"pose_age":{"type":"number"},"telemetry":{"type":["object","null"]},"status":{"type":"integer"}}}"#;
                let sid = w
                    .add_schema("softsmart.TraceRow", "jsonschema", schema)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let cid = w
                    .add_channel(sid, "/softsmart/tick", "json", &std::collections::BTreeMap::new())
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                Some((w, cid))
            }
            None => None,
        };
        let (tx, rx) = mpsc::sync_channel::<TickRecord>(CAPACITY);
        let writer = std::thread::spawn(move || {
            let mut line = String::with_capacity(256);
            for (seq, rec) in rx.into_iter().enumerate() {
                let r = rec.trace;
                line.clear();
                use std::fmt::Write as _;
                let _ = writeln!(
                    line,
                    "{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},",
                    r.t, r.theta, r.theta_measured, r.theta_d, r.theta_a, r.p1_cmd, r.p1, r.tau_hat, r.mode
                );
                let _ = f.write_all(line.as_bytes());
                if let Some((w, cid)) = m.as_mut() {
                    let ns = (r.t.max(0.0) * 1e9) as u64;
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
        Ok(Self { tx: Some(tx), writer: Some(writer), dropped: Arc::new(AtomicU64::new(0)) })
    }

    /// Hands one tick to the writer; drops and counts it if the writer is [`CAPACITY`] ticks behind.
    pub fn log(&self, rec: TickRecord) {
        if let Some(tx) = &self.tx
            && tx.try_send(rec).is_err()
        {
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

impl Drop for TickLog {
    fn drop(&mut self) {
        self.close();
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
