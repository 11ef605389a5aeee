//! The three processes' state machines. Each `tick(now)` reads its links, acts, and writes; the runner owns
//! time (a [`crate::clock::Clock`]) so tests step them deterministically.

use std::io::Write;
use std::sync::mpsc;

use softsmart_control::{AnyController, Controller, Measurement, RefSample, reference::Reference};
use softsmart_data::TraceRow;
use softsmart_sim::obstacle::Obstacle;
use softsmart_sim::plant::{Inputs, State};
use softsmart_sim::{PlantParams, capture::Noise};

use crate::link::Link;
use crate::wire::{DropCounts, Kind, LEN_AUTH, Message, Packet, Receiver, encode, status};

/// What a node sends: sequence numbers and the key.
pub struct Sender {
    seq: u64,
    key: Option<Vec<u8>>,
    buf: [u8; LEN_AUTH],
}

impl Sender {
    /// With an optional shared key.
    pub fn new(key: Option<Vec<u8>>) -> Self {
        Self { seq: 0, key, buf: [0; LEN_AUTH] }
    }
    /// Sends `msg` stamped with `now` (s) on `link`.
    pub fn send(&mut self, link: &mut dyn Link, now: f64, msg: Message) {
        self.seq += 1;
        let p = Packet { seq: self.seq, t_ns: (now * 1e9) as u64, msg };
        let n = encode(&p, self.key.as_deref(), &mut self.buf);
        link.send(&self.buf[..n]);
    }
}

fn drain(link: &mut dyn Link, rx: &mut Receiver, mut f: impl FnMut(Packet)) {
    let mut buf = [0u8; 256];
    while let Some(n) = link.recv(&mut buf) {
        if let Some(p) = rx.accept(&buf[..n]) {
            f(p);
        }
    }
    rx.set_foreign(link.foreign());
}

/// Safety limits the pressure node enforces whatever the controller says (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    /// Hard upper clamp (MPa).
    pub p_max: f64,
    /// Pre-inflation pressure vented to (MPa).
    pub p_vent: f64,
    /// No valid command for this long → vent (s).
    pub command_timeout: f64,
    /// Readings outside [min, max] are invalid (MPa).
    pub reading_range: (f64, f64),
}

impl Default for Safety {
    fn default() -> Self {
        Self { p_max: 0.275, p_vent: 0.006, command_timeout: 0.1, reading_range: (-0.01, 0.9) }
    }
}

/// The pressure backend: regulators out, monitors in.
pub trait PressureBackend {
    /// Drives the regulators to `p` (MPa).
    fn set(&mut self, p: [f64; 3]);
    /// Reads the pressure monitors (MPa).
    fn read(&mut self) -> [f64; 3];
}

/// The pressure node (low-level loop).
pub struct PressureNode<B: PressureBackend> {
    /// Hardware or virtual regulators.
    pub backend: B,
    safety: Safety,
    rx: Receiver,
    tx: Sender,
    last_cmd: Option<(f64, [f64; 3])>,
    /// The set point last applied (MPa).
    pub applied: [f64; 3],
    /// Status bits of the last tick.
    pub status: u32,
    /// Ticks spent venting for lack of commands.
    pub vent_ticks: u64,
    /// When the node first vented after a command stream stopped (s).
    pub vented_at: Option<f64>,
}

impl<B: PressureBackend> PressureNode<B> {
    /// A node.
    pub fn new(backend: B, safety: Safety, key: Option<Vec<u8>>) -> Self {
        let v = safety.p_vent;
        Self {
            backend,
            safety,
            rx: Receiver::new(key.clone(), Kind::Command),
            tx: Sender::new(key),
            last_cmd: None,
            applied: [v; 3],
            status: 0,
            vent_ticks: 0,
            vented_at: None,
        }
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    /// One 100 Hz tick.
    pub fn tick(&mut self, now: f64, controller: &mut dyn Link) {
        let mut latest = None;
        drain(controller, &mut self.rx, |p| {
            if let Message::Command { p } = p.msg {
                latest = Some(p);
            }
        });
        if let Some(p) = latest {
            self.last_cmd = Some((now, p));
        }
        let s = self.safety;
        let mut status = 0;
        let set = match self.last_cmd {
            Some((t, p)) if now - t <= s.command_timeout => {
                if p.iter().any(|&x| x > s.p_max) {
                    status |= status::CLAMPED;
                }
                self.vented_at = None;
                p.map(|x| x.clamp(s.p_vent, s.p_max))
            }
            _ => {
                status |= status::VENT_TIMEOUT;
                self.vent_ticks += 1;
                if self.last_cmd.is_some() && self.vented_at.is_none() {
                    self.vented_at = Some(now);
                }
                [s.p_vent; 3]
            }
        };
        let reading = self.backend.read();
        let bad = reading.iter().any(|r| !r.is_finite() || *r < s.reading_range.0 || *r > s.reading_range.1);
        let set = if bad {
            status |= status::VENT_BAD_READING;
            [s.p_vent; 3]
        } else {
            set
        };
        self.backend.set(set);
        self.applied = set;
        self.status = status;
        // A bad reading is reported as −1 MPa with the status bit, never forwarded as a pressure.
        let report = if bad { [-1.0; 3] } else { reading };
        self.tx.send(controller, now, Message::Report { p: report, status });
    }
}

/// The virtual regulators: set points to the virtual rig, readings from it.
pub struct VirtualBackend<L: Link> {
    /// Link to the virtual rig.
    pub link: L,
    rx: Receiver,
    tx: Sender,
    latest: [f64; 3],
    now: f64,
}

impl<L: Link> VirtualBackend<L> {
    /// Talking to the virtual rig over `link`.
    pub fn new(link: L, key: Option<Vec<u8>>) -> Self {
        Self { link, rx: Receiver::new(key.clone(), Kind::Report), tx: Sender::new(key), latest: [0.006; 3], now: 0.0 }
    }
    /// Sets the time stamp of the next packets (s).
    pub fn at(&mut self, now: f64) {
        self.now = now;
    }
}

impl<L: Link> PressureBackend for VirtualBackend<L> {
    fn set(&mut self, p: [f64; 3]) {
        let now = self.now;
        self.tx.send(&mut self.link, now, Message::Command { p });
    }
    fn read(&mut self) -> [f64; 3] {
        let mut latest = self.latest;
        drain(&mut self.link, &mut self.rx, |p| {
            if let Message::Report { p, .. } = p.msg {
                latest = p;
            }
        });
        self.latest = latest;
        latest
    }
}

/// Everything of one controller tick: the trace row (what `softsmart metrics` reads), the measurement, the
/// command and the controller's telemetry.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct TickRecord {
    /// The trace row.
    pub trace: TraceRow,
    /// Measured ψ (rad).
    pub psi: f64,
    /// Measured p1, p2, p3 (MPa).
    pub pressures: [f64; 3],
    /// Commanded p1, p2, p3 (MPa).
    pub command: [f64; 3],
    /// Age of the pose used (s).
    pub pose_age: f64,
    /// The controller's telemetry (σ, Δ̂, τ̂, u_eq, u_s, u_n, u, mode, θ_a, …); absent if the step failed.
    pub telemetry: Option<softsmart_control::Telemetry>,
}

/// The tick log, written by a thread of its own so that disk I/O never blocks the control loop: the loop
/// hands each row over a channel; the writer thread writes it to our trace CSV with one unbuffered `write`, and,
/// if asked, to an MCAP file (unchunked, uncompressed, one JSON message per tick on `/softsmart/tick`, so that
/// robotics viewers open it). What reached the writer survives a kill -9 of the process in both files; the MCAP
/// summary and footer are written on a clean stop (readers take an unfinished file with `IgnoreEndMagic`, as
/// `softsmart metrics` does). Both files are readable by `softsmart metrics`.
pub struct TickLog {
    tx: Option<mpsc::Sender<TickRecord>>,
    writer: Option<std::thread::JoinHandle<()>>,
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
                let schema = br#"{"type":"object","title":"softsmart controller tick","properties":{"trace":{"type":"object"},"psi":{"type":"number"},"pressures":{"type":"array"},"command":{"type":"array"},"pose_age":{"type":"number"},"telemetry":{"type":["object","null"]}}}"#;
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
        let (tx, rx) = mpsc::channel::<TickRecord>();
        let writer = std::thread::spawn(move || {
            for (seq, rec) in rx.into_iter().enumerate() {
                let r = rec.trace;
                let line = format!(
                    "{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},\n",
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
        Ok(Self { tx: Some(tx), writer: Some(writer) })
    }

    fn log(&self, rec: TickRecord) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(rec);
        }
    }
}

impl Drop for TickLog {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

/// Telemetry of the controller node's last tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerTick {
    /// The pose was too old: the node commanded the vent pressure.
    pub stalled: bool,
    /// Age of the pose used (s).
    pub pose_age: f64,
    /// Pose (sender) time → command sent (s).
    pub latency: f64,
}

/// The controller node (high-level loop).
pub struct ControllerNode {
    controller: AnyController,
    reference: Reference,
    relative_to_start: bool,
    offset: Option<f64>,
    poses: Receiver,
    reports: Receiver,
    tx: Sender,
    pose: Option<(f64, f64, f64, f64)>, // received at, θ, ψ, sender time
    pressures: [f64; 3],
    /// A pose older than this stops control (s).
    pub pose_timeout: f64,
    /// Vent pressure commanded while the pose is stale (MPa).
    pub p_vent: f64,
    log: Option<TickLog>,
    /// Ticks with a stale pose.
    pub stalled_ticks: u64,
    /// Pose → command latencies (bounded memory).
    pub latencies: crate::clock::Durations,
    start: Option<f64>,
    natnet: Option<crate::natnet_input::NatNetPoses>,
    /// NatNet datagrams that did not parse.
    pub natnet_errors: u64,
}

impl ControllerNode {
    /// Takes poses as NatNet frames (OptiTrack Motive) on the capture link instead of our pose stream.
    pub fn with_natnet(mut self, n: crate::natnet_input::NatNetPoses) -> Self {
        self.natnet = Some(n);
        self
    }

    /// A node running `controller` on `reference` (offset by the first measured θ when `relative_to_start`).
    pub fn new(
        controller: AnyController,
        reference: Reference,
        relative_to_start: bool,
        key: Option<Vec<u8>>,
        log: Option<TickLog>,
    ) -> Self {
        Self {
            controller,
            reference,
            relative_to_start,
            offset: None,
            poses: Receiver::new(key.clone(), Kind::Pose),
            reports: Receiver::new(key.clone(), Kind::Report),
            tx: Sender::new(key),
            pose: None,
            pressures: [0.006; 3],
            pose_timeout: 0.05,
            p_vent: 0.006,
            log,
            stalled_ticks: 0,
            latencies: crate::clock::Durations::new(),
            start: None,
            natnet: None,
            natnet_errors: 0,
        }
    }

    /// Closes the tick log: waits until every line handed over is written.
    pub fn close_log(&mut self) {
        self.log.take();
    }

    /// θ of the pose the node holds (rad), as decoded from the capture stream.
    pub fn pose_theta(&self) -> Option<f64> {
        self.pose.map(|p| p.1)
    }

    /// Drops on both receivers.
    pub fn drops(&self) -> DropCounts {
        let (a, b) = (self.poses.drops, self.reports.drops);
        DropCounts {
            malformed: a.malformed + b.malformed,
            unauthenticated: a.unauthenticated + b.unauthenticated,
            stale: a.stale + b.stale,
            foreign: a.foreign + b.foreign,
            unexpected: a.unexpected + b.unexpected,
        }
    }

    /// One 100 Hz tick: read the latest pose and pressures, step the controller, send the command, log.
    pub fn tick(&mut self, now: f64, mocap: &mut dyn Link, pressure: &mut dyn Link) -> ControllerTick {
        let mut pose = self.pose;
        match &self.natnet {
            None => drain(mocap, &mut self.poses, |p| {
                if let Message::Pose { theta, psi, .. } = p.msg {
                    pose = Some((now, theta, psi, p.t_ns as f64 * 1e-9));
                }
            }),
            Some(n) => {
                let mut buf = [0u8; 65536];
                while let Some(len) = mocap.recv(&mut buf) {
                    match n.pose(&buf[..len]) {
                        // NatNet carries no time stamp on our clock: latency is counted from reception.
                        Ok(Some((theta, psi))) => pose = Some((now, theta, psi, now)),
                        Ok(None) => {}
                        Err(_) => self.natnet_errors += 1,
                    }
                }
            }
        }
        self.poses.set_foreign(mocap.foreign());
        self.pose = pose;
        let mut pr = self.pressures;
        drain(pressure, &mut self.reports, |p| {
            if let Message::Report { p, status } = p.msg
                && status & status::VENT_BAD_READING == 0
            {
                pr = p;
            }
        });
        self.pressures = pr;
        let Some((got, theta, psi, sent)) = self.pose.filter(|p| now - p.0 <= self.pose_timeout) else {
            // No pose, or a stalled capture: hold the safe output and say so.
            self.stalled_ticks += 1;
            self.tx.send(pressure, now, Message::Command { p: [self.p_vent; 3] });
            return ControllerTick {
                stalled: true,
                pose_age: self.pose.map_or(f64::INFINITY, |p| now - p.0),
                latency: 0.0,
            };
        };
        let offset = *self.offset.get_or_insert(if self.relative_to_start { theta } else { 0.0 });
        let t_rel = now - self.start_time(now);
        let mut r: RefSample = self.reference.sample(t_rel);
        r.theta += offset;
        let m = Measurement { t: now, theta, psi, pressures: self.pressures };
        let (cmd, tele) = match self.controller.step(&m, &r) {
            Ok(o) => (o.command.pressures, Some(o.telemetry)),
            Err(_) => ([self.p_vent; 3], None),
        };
        self.tx.send(pressure, now, Message::Command { p: cmd });
        let latency = now - sent;
        self.latencies.record(latency);
        if let Some(log) = &self.log {
            let (ta, tau, mode) = tele.map_or((r.theta, 0.0, 0), |t| (t.theta_a, t.tau_hat, t.mode.code()));
            let trace = TraceRow {
                t: t_rel,
                theta,
                theta_measured: theta,
                theta_d: r.theta,
                theta_a: ta,
                p1_cmd: cmd[0],
                p1: self.pressures[0],
                tau_hat: tau,
                mode,
                contact_force: None,
            };
            log.log(TickRecord {
                trace,
                psi,
                pressures: self.pressures,
                command: cmd,
                pose_age: now - got,
                telemetry: tele,
            });
        }
        ControllerTick { stalled: false, pose_age: now - got, latency }
    }

    fn start_time(&mut self, now: f64) -> f64 {
        *self.start.get_or_insert(now)
    }
}

/// The virtual rig: the simulator's plant and regulators behind the protocol, with a pose stream.
pub struct VirtualRig {
    plant: PlantParams,
    obstacles: Vec<Obstacle>,
    state: State,
    setpoint: [f64; 3],
    rx: Receiver,
    pose_tx: Sender,
    pressure_tx: Sender,
    noise: Noise,
    theta_noise: f64,
    last: Option<f64>,
    start: Option<f64>,
    frames: u64,
    /// Stop sending poses (a stalled capture), for fault tests.
    pub stall_capture: bool,
    /// Largest contact force so far (N).
    pub peak_force: f64,
    /// θ of the last pose sent (rad, noise included).
    pub last_pose_theta: Option<f64>,
    bend: softsmart_sim::plant::Bend,
}

impl VirtualRig {
    /// A rig of `plant` with `obstacles` (their times from the rig's start), noise seeded by `seed`.
    pub fn new(
        plant: PlantParams,
        obstacles: &[softsmart_sim::obstacle::ObstacleSpec],
        theta_noise: f64,
        seed: u64,
        key: Option<Vec<u8>>,
    ) -> Self {
        let rest = plant.rest_angle();
        let p0 = plant.regulator.p_min;
        Self {
            obstacles: obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect(),
            plant,
            state: State { theta: rest, theta_dot: 0.0, p: [p0; 3] },
            setpoint: [p0; 3],
            rx: Receiver::new(key.clone(), Kind::Command),
            pose_tx: Sender::new(key.clone()),
            pressure_tx: Sender::new(key),
            noise: Noise::new(seed),
            theta_noise,
            last: None,
            start: None,
            frames: 0,
            stall_capture: false,
            peak_force: 0.0,
            last_pose_theta: None,
            bend: plant.bend(),
        }
    }

    /// The plant's θ (rad).
    pub fn theta(&self) -> f64 {
        self.state.theta
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    /// Advances the plant to `now`, then sends a pose (at 120 Hz) and the measured pressures.
    pub fn tick(&mut self, now: f64, controller: &mut dyn Link, pressure: &mut dyn Link) {
        let start = *self.start.get_or_insert(now);
        let mut sp = self.setpoint;
        drain(pressure, &mut self.rx, |p| {
            if let Message::Command { p } = p.msg {
                sp = p;
            }
        });
        let reg = self.plant.regulator;
        self.setpoint = sp.map(|x| x.clamp(reg.p_min, reg.p_max));
        let t0 = self.last.unwrap_or(now);
        let dt = (now - t0).clamp(0.0, 0.05);
        let n = (dt / 0.0025).ceil() as usize;
        for j in 0..n {
            let h = dt / n as f64;
            let ts = t0 - start + j as f64 * h;
            let inp = Inputs {
                command: self.setpoint,
                obstacles: &self.obstacles,
                t: ts + 0.5 * h,
                bend: &self.bend,
                pressure_rate: None,
            };
            self.state = self.plant.ros2_step(&self.state, h, &inp);
            self.peak_force = self.peak_force.max(self.plant.acceleration(&self.state, &inp).1);
        }
        self.last = Some(now);
        let due = ((now - start) * 120.0).floor() as u64;
        if due >= self.frames && !self.stall_capture {
            self.frames = due + 1;
            let theta = self.state.theta + self.theta_noise * self.noise.normal();
            self.last_pose_theta = Some(theta);
            self.pose_tx.send(controller, now, Message::Pose { theta, psi: self.plant.psi, frame_time: now - start });
        }
        self.pressure_tx.send(pressure, now, Message::Report { p: self.state.p, status: 0 });
    }
}
