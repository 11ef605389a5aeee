//! The 2-DOF controller node (issue 13): at its period, the latest pose and pressure report in, the 2-DOF control
//! task's step (`softsmart_control::segment`), the three pressures out. The same wire protocol as the planar
//! node: a pose carries (θ, ψ), which the task reads as q = −θ·d(ψ).

use softsmart_control::Pose;
use softsmart_control::segment::{SegmentTask, SegmentTaskOutput};
use softsmart_wire::{DropCounts, Kind, Message, Receiver, status};

use crate::PoseInput;
use crate::executor::Node;
use crate::link::Link;
use crate::time::{Nanos, Schedule, secs};
use crate::{Sender, drain};

/// The 2-DOF controller node.
pub struct SegmentControllerNode<M: Link, P: Link> {
    task: SegmentTask,
    schedule: Schedule,
    /// Capture in.
    pub mocap: M,
    /// Pressure node in and out.
    pub pressure: P,
    poses: PoseInput,
    reports: Receiver,
    buf: Box<[u8]>,
    /// NatNet datagrams that did not parse.
    pub natnet_errors: u64,
    tx: Sender,
    pose: Option<Pose>,
    pressures: [f64; 3],
    last: Option<SegmentTaskOutput>,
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
            poses,
            buf: vec![0u8; 65_536].into_boxed_slice(),
            natnet_errors: 0,
            reports: Receiver::new(key.clone(), Kind::Report),
            tx: Sender::new(key),
            pose: None,
            pressures: [p_vent; 3],
            last: None,
        }
    }

    /// The last tick's output, once a pose has arrived.
    pub fn last(&self) -> Option<&SegmentTaskOutput> {
        self.last.as_ref().filter(|_| self.pose.is_some())
    }

    /// The task.
    pub fn task(&self) -> &SegmentTask {
        &self.task
    }

    /// Drops on both receivers.
    pub fn drops(&self) -> DropCounts {
        let a = match &self.poses {
            PoseInput::Wire(r) => r.drops,
            PoseInput::NatNet(_) => DropCounts::default(),
        };
        a + self.reports.drops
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
        let mut pose = self.pose;
        match &mut self.poses {
            PoseInput::Wire(rx) => drain(&mut self.mocap, now, rx, |p| {
                if let Message::Pose { theta, psi, .. } = p.msg {
                    pose = Some(Pose { received: secs(now), theta, psi });
                }
            }),
            PoseInput::NatNet(n) => {
                while let Some(len) = self.mocap.recv(now, &mut self.buf) {
                    match n.pose(&self.buf[..len]) {
                        Ok(Some((theta, psi))) => pose = Some(Pose { received: secs(now), theta, psi }),
                        Ok(None) => {}
                        Err(_) => self.natnet_errors += 1,
                    }
                }
            }
        }
        self.pose = pose;
        let mut pr = self.pressures;
        drain(&mut self.pressure, now, &mut self.reports, |p| {
            if let Message::Report { p, status } = p.msg
                && status & status::VENT_BAD_READING == 0
            {
                pr = p;
            }
        });
        self.pressures = pr;
        let out = self.task.step(secs(now), self.pose, self.pressures);
        self.tx.send(&mut self.pressure, now, Message::Command { p: out.command });
        self.last = Some(out);
        self.schedule.advance(now);
    }
}

crate::node_is_graph!(M, P; SegmentControllerNode<M, P>);
