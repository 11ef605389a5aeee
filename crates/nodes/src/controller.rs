//! The controller node: at its period, the latest pose (our stream or NatNet) and pressure report in, the
//! control task's step, the command out. Everything it decides is the control task's (`softsmart_control::task`);
//! the node only moves bytes and keeps the last tick for the observers.

use softsmart_control::{ControlTask, Pose, TaskOutput, TaskStatus, Telemetry};
use softsmart_data::TraceRow;
use softsmart_wire::{DropCounts, Kind, Message, Receiver, status};

use crate::executor::Node;
use crate::link::Link;
use crate::natnet_input::NatNetPoses;
use crate::time::{Durations, Nanos, Schedule, secs};
use crate::{Sender, drain};

/// Everything of one controller tick: the trace row (what `softsmart metrics` reads), the measurement, the
/// command and the controller's telemetry.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct TickRecord {
    /// The trace row, as the controller sees it (θ measured; no contact force).
    pub trace: TraceRow,
    /// Measured ψ (rad).
    pub psi: f64,
    /// Measured p1, p2, p3 (MPa).
    pub pressures: [f64; 3],
    /// Commanded p1, p2, p3 (MPa).
    pub command: [f64; 3],
    /// Age of the pose used (s); infinite without one.
    pub pose_age: f64,
    /// The controller's telemetry (σ, Δ̂, τ̂, u_eq, u_s, u_n, u, mode, θ_a, …); absent when it did not step.
    pub telemetry: Option<Telemetry>,
    /// 0 controlled, 1 stale pose (vented), 2 failed step (vented).
    #[serde(default)]
    pub status: u8,
}

/// Where the poses come from.
pub enum PoseInput {
    /// Our pose stream (the wire protocol's `Pose`).
    Wire(Receiver),
    /// OptiTrack Motive's NatNet frames.
    NatNet(NatNetPoses),
}

/// The controller node.
pub struct ControllerNode<M: Link, P: Link> {
    task: ControlTask,
    schedule: Schedule,
    /// Capture in.
    pub mocap: M,
    /// Pressure node in and out.
    pub pressure: P,
    inputs: TickInputs,
    tx: Sender,
    /// Pose (sender time) → command sent.
    pub latencies: Durations,
    last: Option<(TickRecord, TaskOutput)>,
    started: bool,
}

impl<M: Link, P: Link> ControllerNode<M, P> {
    /// Runs `task` every `period` from `start`, poses from `poses` on `mocap`, reports and commands on
    /// `pressure`, packets under `key`.
    pub fn new(
        task: ControlTask,
        start: Nanos,
        period: Nanos,
        mocap: M,
        pressure: P,
        poses: PoseInput,
        key: Option<Vec<u8>>,
    ) -> Self {
        let p_vent = task.settings().p_vent;
        Self {
            task,
            schedule: Schedule::new(start, period),
            mocap,
            pressure,
            inputs: TickInputs::new(poses, key.clone(), p_vent),
            tx: Sender::new(key),
            latencies: Durations::new(),
            last: None,
            started: false,
        }
    }

    /// The last tick: its record and the task's output.
    pub fn last(&self) -> Option<&(TickRecord, TaskOutput)> {
        self.last.as_ref()
    }

    /// Whether a pose has ever arrived (control has started).
    pub fn started(&self) -> bool {
        self.started
    }

    /// The control task (its counters).
    pub fn task(&self) -> &ControlTask {
        &self.task
    }

    /// Deadlines missed.
    pub fn missed(&self) -> u64 {
        self.schedule.missed
    }

    /// θ of the pose the node holds (rad), as decoded.
    pub fn pose_theta(&self) -> Option<f64> {
        self.inputs.pose.map(|p| p.0.theta)
    }

    /// Drops on both receivers.
    pub fn drops(&self) -> DropCounts {
        self.inputs.drops()
    }

    /// NatNet datagrams that did not parse.
    pub fn natnet_errors(&self) -> u64 {
        self.inputs.natnet_errors
    }
}

/// What both controller nodes (this one and [`crate::SegmentControllerNode`]) read each tick: the latest pose, with
/// its sender time, and the latest valid pressure report.
pub(crate) struct TickInputs {
    poses: PoseInput,
    reports: Receiver,
    buf: Box<[u8]>,
    pub(crate) natnet_errors: u64,
    pub(crate) pose: Option<(Pose, Nanos)>,
    pub(crate) pressures: [f64; 3],
}

impl TickInputs {
    /// Poses from `poses`, reports under `key`; the pressures read `p_vent` until the first report.
    pub(crate) fn new(poses: PoseInput, key: Option<Vec<u8>>, p_vent: f64) -> Self {
        Self {
            poses,
            reports: Receiver::new(key, Kind::Report),
            buf: vec![0u8; 65_536].into_boxed_slice(),
            natnet_errors: 0,
            pose: None,
            pressures: [p_vent; 3],
        }
    }

    pub(crate) fn drops(&self) -> DropCounts {
        let a = match &self.poses {
            PoseInput::Wire(r) => r.drops,
            PoseInput::NatNet(_) => DropCounts::default(),
        };
        a + self.reports.drops
    }

    /// Everything delivered by `now` on `mocap` and `pressure`.
    pub(crate) fn read<M: Link + ?Sized, P: Link + ?Sized>(&mut self, mocap: &mut M, pressure: &mut P, now: Nanos) {
        let mut pose = self.pose;
        match &mut self.poses {
            PoseInput::Wire(rx) => drain(mocap, now, rx, |p| {
                if let Message::Pose { theta, psi, .. } = p.msg {
                    pose = Some((Pose { received: secs(now), theta, psi }, p.t_ns));
                }
            }),
            PoseInput::NatNet(n) => {
                while let Some(len) = mocap.recv(now, &mut self.buf) {
                    match n.pose(&self.buf[..len]) {
                        // NatNet carries no time stamp on our clock: latency is counted from reception.
                        Ok(Some((theta, psi))) => pose = Some((Pose { received: secs(now), theta, psi }, now)),
                        Ok(None) => {}
                        Err(_) => self.natnet_errors += 1,
                    }
                }
            }
        }
        self.pose = pose;
        let mut pr = self.pressures;
        drain(pressure, now, &mut self.reports, |p| {
            if let Message::Report { p, status } = p.msg
                && status & status::VENT_BAD_READING == 0
            {
                pr = p;
            }
        });
        self.pressures = pr;
    }
}

impl<M: Link, P: Link> Node for ControllerNode<M, P> {
    fn next_wake(&self) -> Nanos {
        self.schedule.due()
    }

    fn period(&self) -> Option<Nanos> {
        Some(self.schedule.period)
    }

    fn tick(&mut self, now: Nanos) {
        self.inputs.read(&mut self.mocap, &mut self.pressure, now);
        self.started |= self.inputs.pose.is_some();
        let (pose, pressures) = (self.inputs.pose, self.inputs.pressures);
        let out = self.task.step(secs(now), pose.map(|p| p.0), pressures, None);
        self.tx.send(&mut self.pressure, now, Message::Command { p: out.command });
        if let (TaskStatus::Ok, Some((_, sent))) = (&out.status, pose) {
            self.latencies.record(now.saturating_sub(sent));
        }
        let (ta, tau, mode) =
            out.telemetry.map_or((out.reference.theta, 0.0, 0), |t| (t.theta_a, t.tau_hat, t.mode.code()));
        let theta = pose.map_or(f64::NAN, |p| p.0.theta);
        let rec = TickRecord {
            trace: TraceRow {
                t: out.t,
                theta,
                theta_measured: theta,
                theta_d: out.reference.theta,
                theta_a: ta,
                p1_cmd: out.command[0],
                p1: pressures[0],
                tau_hat: tau,
                mode,
                contact_force: None,
            },
            psi: pose.map_or(f64::NAN, |p| p.0.psi),
            pressures,
            command: out.command,
            pose_age: pose.map_or(f64::INFINITY, |p| secs(now) - p.0.received),
            telemetry: out.telemetry,
            status: match out.status {
                TaskStatus::Ok => 0,
                TaskStatus::StalePose { .. } => 1,
                TaskStatus::StepFailed(_) => 2,
            },
        };
        self.last = Some((rec, out));
        self.schedule.advance(now);
    }
}

crate::node_is_graph!(M, P; ControllerNode<M, P>);
