//! The 2-DOF controller node (issue 13): at its period, the latest pose and pressure report in, the 2-DOF control
//! task's step (`softsmart_control::segment`), the three pressures out. The same wire protocol as the planar
//! node: a pose carries (θ, ψ), which the task reads as q = −θ·d(ψ).

use softsmart_control::segment::{SegmentStatus, SegmentTask, SegmentTaskOutput};
use softsmart_wire::{DropCounts, Message};

use crate::PoseInput;
use crate::Sender;
use crate::controller::TickInputs;
use crate::executor::Node;
use crate::link::Link;
use crate::time::{Durations, Nanos, Schedule, secs};

/// One 2-DOF controller tick as the rig's tick log writes it: what the controller saw, computed and sent.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct SegmentTickRecord {
    /// Time since the first tick (s).
    pub t: f64,
    /// Measured θx (rad).
    pub theta_x: f64,
    /// Measured θy (rad).
    pub theta_y: f64,
    /// θx_d (rad).
    pub theta_x_d: f64,
    /// θy_d (rad).
    pub theta_y_d: f64,
    /// Tracked target θx_a (rad).
    pub theta_x_a: f64,
    /// Tracked target θy_a (rad).
    pub theta_y_a: f64,
    /// Commanded p1 (MPa).
    pub p1_cmd: f64,
    /// Commanded p2 (MPa).
    pub p2_cmd: f64,
    /// Commanded p3 (MPa).
    pub p3_cmd: f64,
    /// Measured p1 (MPa).
    pub p1: f64,
    /// Measured p2 (MPa).
    pub p2: f64,
    /// Measured p3 (MPa).
    pub p3: f64,
    /// τ̂x (N·m).
    pub tau_hat_x: f64,
    /// τ̂y (N·m).
    pub tau_hat_y: f64,
    /// Mode code: 0 tracking, 1 compliance, 2 recovery.
    pub mode: u8,
    /// The detector's statistic (N·m).
    pub statistic: f64,
    /// Estimated contact direction x (unit; 0 before any detection).
    pub direction_x: f64,
    /// Estimated contact direction y.
    pub direction_y: f64,
    /// 0 controlled, 1 stale pose (vented), 2 failed step (vented).
    pub status: u8,
}

/// The 2-DOF controller node.
pub struct SegmentControllerNode<M: Link, P: Link> {
    task: SegmentTask,
    schedule: Schedule,
    /// Capture in.
    pub mocap: M,
    /// Pressure node in and out.
    pub pressure: P,
    inputs: TickInputs,
    tx: Sender,
    last: Option<SegmentTaskOutput>,
    /// Pose sent → command sent (ns), per controlled tick, as the planar node's.
    pub latencies: Durations,
}

impl<M: Link, P: Link> SegmentControllerNode<M, P> {
    /// Runs `task` every `period` from `start`, poses from `poses` on `mocap` (our stream or NatNet, whose (θ, ψ)
    /// the task reads as q), reports and commands on `pressure`, packets under `key`; the pressures read `p_vent`
    /// until the first report.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        task: SegmentTask,
        start: Nanos,
        period: Nanos,
        p_vent: f64,
        mocap: M,
        pressure: P,
        poses: PoseInput,
        key: Option<Vec<u8>>,
    ) -> Self {
        Self {
            task,
            schedule: Schedule::new(start, period),
            mocap,
            pressure,
            inputs: TickInputs::new(poses, key.clone(), p_vent),
            tx: Sender::new(key),
            last: None,
            latencies: Durations::new(),
        }
    }

    /// The last tick's output, once a pose has arrived.
    pub fn last(&self) -> Option<&SegmentTaskOutput> {
        self.last.as_ref().filter(|_| self.inputs.pose.is_some())
    }

    /// The last tick as the tick log writes it, once a pose has arrived.
    pub fn record(&self) -> Option<SegmentTickRecord> {
        let o = self.last()?;
        let q = o.q.unwrap_or([f64::NAN; 2]);
        let tel = o.telemetry.unwrap_or_default();
        let dir = tel.contact_direction.unwrap_or([0.0; 2]);
        let p = self.inputs.pressures;
        Some(SegmentTickRecord {
            t: o.t,
            theta_x: q[0],
            theta_y: q[1],
            theta_x_d: o.reference.q[0],
            theta_y_d: o.reference.q[1],
            theta_x_a: tel.q_a[0],
            theta_y_a: tel.q_a[1],
            p1_cmd: o.command[0],
            p2_cmd: o.command[1],
            p3_cmd: o.command[2],
            p1: p[0],
            p2: p[1],
            p3: p[2],
            tau_hat_x: tel.tau_hat[0],
            tau_hat_y: tel.tau_hat[1],
            mode: tel.mode.code(),
            statistic: tel.statistic,
            direction_x: dir[0],
            direction_y: dir[1],
            status: match o.status {
                SegmentStatus::Ok => 0,
                SegmentStatus::StalePose => 1,
                SegmentStatus::StepFailed(_) => 2,
            },
        })
    }

    /// The task.
    pub fn task(&self) -> &SegmentTask {
        &self.task
    }

    /// Drops on both receivers.
    pub fn drops(&self) -> DropCounts {
        self.inputs.drops()
    }

    /// NatNet datagrams that did not parse.
    pub fn natnet_errors(&self) -> u64 {
        self.inputs.natnet_errors
    }

    /// Deadlines missed.
    pub fn missed(&self) -> u64 {
        self.schedule.missed
    }
}

impl<M: Link, P: Link> Node for SegmentControllerNode<M, P> {
    fn next_wake(&self) -> Nanos {
        self.schedule.due()
    }

    fn period(&self) -> Option<Nanos> {
        Some(self.schedule.period)
    }

    fn tick(&mut self, now: Nanos) {
        self.inputs.read(&mut self.mocap, &mut self.pressure, now);
        let out = self.task.step(secs(now), self.inputs.pose.map(|p| p.0), self.inputs.pressures);
        self.tx.send(&mut self.pressure, now, Message::Command { p: out.command });
        if let (SegmentStatus::Ok, Some((_, sent))) = (&out.status, self.inputs.pose) {
            self.latencies.record(now.saturating_sub(sent));
        }
        self.last = Some(out);
        self.schedule.advance(now);
    }
}

crate::node_is_graph!(M, P; SegmentControllerNode<M, P>);
