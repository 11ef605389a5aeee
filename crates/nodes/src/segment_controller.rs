//! The 2-DOF controller node (issue 13): at its period, the latest pose and pressure report in, the 2-DOF control
//! task's step (`softsmart_control::segment`), the three pressures out. The same wire protocol as the planar
//! node: a pose carries (θ, ψ), which the task reads as q = −θ·d(ψ).

use softsmart_control::segment::{SegmentTask, SegmentTaskOutput};
use softsmart_wire::{DropCounts, Message};

use crate::PoseInput;
use crate::Sender;
use crate::controller::TickInputs;
use crate::executor::Node;
use crate::link::Link;
use crate::time::{Nanos, Schedule, secs};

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
        }
    }

    /// The last tick's output, once a pose has arrived.
    pub fn last(&self) -> Option<&SegmentTaskOutput> {
        self.last.as_ref().filter(|_| self.inputs.pose.is_some())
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
        self.last = Some(out);
        self.schedule.advance(now);
    }
}

crate::node_is_graph!(M, P; SegmentControllerNode<M, P>);
