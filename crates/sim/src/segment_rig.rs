//! The 2-DOF virtual rig (issue 13, items 4–5): the segment plant, its three regulators, obstacles anywhere and
//! the motion capture, as one node behind the rig's own protocol, as the planar [`crate::virtual_rig`].
//!
//! It wakes at every frame exposure, every pose due out and every pressure report. The plant is integrated up to
//! the wake's instant by ROS2 ([`SegmentPlant::ros2_step`]) in steps of at most `max_step` that end where an input
//! changes (a command taking effect after the regulator's delay, an obstacle appearing or going), and never past
//! the wake: a command not yet received takes effect no sooner than now + delay. A frame measures q with
//! independent Gaussian noise of `capture.theta_noise` on each component and is sent as the pose (θ, ψ) of the
//! planar convention, θ = −|q| (what `softsmart_model::bend_from_positions` gives for the top plate there).

use std::collections::VecDeque;

use softsmart_nodes::{Link, Nanos, Node, Schedule, Sender, drain_at, nanos, secs};
use softsmart_noise::Noise;
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::segment_plant::{SegmentInputs, SegmentObstacle, SegmentObstacleSpec, SegmentPlant, SegmentState};

/// The 2-DOF rig's largest integration step (s), a tenth of the planar ROS3's: ROS2 with a central-difference W
/// is L-stable at any step but shows its second order only below h·d/M ≈ 0.5 (`segment_plant` tests), and the
/// segment has no error control.
pub const MAX_STEP: f64 = 1e-3;

/// The plant's truth at the last pressure report.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentTruth {
    /// The state.
    pub state: SegmentState,
    /// Total contact force on the top plate (N).
    pub contact_force: f64,
    /// Its generalised force Jᵀ·f (N·m).
    pub contact_tau: [f64; 2],
}

/// The 2-DOF virtual rig node.
pub struct SegmentRig<C: Link, P: Link> {
    plant: SegmentPlant,
    obstacles: Vec<SegmentObstacle>,
    capture: CaptureParams,
    origin: Nanos,
    max_step: Nanos,
    delay: Nanos,
    latency: Nanos,
    state: SegmentState,
    t_int: Nanos,
    applied: [f64; 3],
    pending: VecDeque<(Nanos, [f64; 3])>,
    events: Vec<Nanos>,
    frames: Schedule,
    poses_out: VecDeque<(Nanos, f64, f64, f64)>,
    reports: Schedule,
    /// The controller's capture link.
    pub pose_link: C,
    /// The pressure node's regulator link.
    pub regulator_link: P,
    rx: Receiver,
    pose_tx: Sender,
    report_tx: Sender,
    noise: Noise,
    truth: SegmentTruth,
    /// Largest contact force so far (N), over the pressure reports.
    pub peak_force: f64,
    /// The first failure (the integration diverged); the rig then stops advancing.
    pub error: Option<SimError>,
}

impl<C: Link, P: Link> SegmentRig<C, P> {
    /// A rig of `plant` from `initial` at `origin` (ns), reports every `report_period` (ns), steps of at most
    /// `max_step` (s), noise seeded by `seed`, packets under `key`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        plant: SegmentPlant,
        initial: SegmentState,
        obstacles: &[SegmentObstacleSpec],
        capture: CaptureParams,
        report_period: Nanos,
        max_step: f64,
        origin: Nanos,
        seed: u64,
        pose_link: C,
        regulator_link: P,
        key: Option<Vec<u8>>,
    ) -> Self {
        let mut events: Vec<Nanos> = obstacles
            .iter()
            .flat_map(|o| [Some(o.appear_at), o.remove_at])
            .flatten()
            .map(|t| origin + nanos(t))
            .collect();
        events.sort_unstable();
        let mut r = Self {
            obstacles: obstacles.iter().map(|o| SegmentObstacle::new(*o, &plant.model)).collect(),
            plant,
            capture,
            origin,
            max_step: nanos(max_step).max(1),
            delay: nanos(plant.regulator.delay),
            latency: nanos(capture.latency),
            state: initial,
            t_int: origin,
            applied: initial.p,
            pending: VecDeque::new(),
            events,
            frames: Schedule::new(origin, (1e9 / capture.rate).round() as Nanos),
            poses_out: VecDeque::new(),
            reports: Schedule::new(origin, report_period),
            pose_link,
            regulator_link,
            rx: Receiver::new(key.clone(), Kind::Command),
            pose_tx: Sender::new(key.clone()),
            report_tx: Sender::new(key),
            noise: Noise::new(seed),
            truth: SegmentTruth::default(),
            peak_force: 0.0,
            error: None,
        };
        r.truth = r.truth_at(0.0);
        r
    }

    /// The plant's truth at the last pressure report.
    pub fn truth(&self) -> SegmentTruth {
        self.truth
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    fn inputs(&self, t: f64) -> SegmentInputs<'_> {
        SegmentInputs { command: self.applied, obstacles: &self.obstacles, t, pressure_rate: None }
    }

    fn truth_at(&self, t: f64) -> SegmentTruth {
        let (contact_force, contact_tau) = self.plant.contact(&self.state, &self.inputs(t));
        SegmentTruth { state: self.state, contact_force, contact_tau }
    }

    /// Integrates to `to`, applying commands as they take effect, each step ending at the next input change.
    fn integrate_to(&mut self, to: Nanos) {
        while self.t_int < to && self.error.is_none() {
            while self.pending.front().is_some_and(|c| c.0 <= self.t_int) {
                self.applied = self.pending.pop_front().expect("non-empty").1;
            }
            let mut end = to.min(self.t_int + self.max_step);
            if let Some(c) = self.pending.front() {
                end = end.min(c.0);
            }
            if let Some(&e) = self.events.iter().find(|&&e| e > self.t_int) {
                end = end.min(e);
            }
            let (t0, t1) = (secs(self.t_int - self.origin), secs(end - self.origin));
            let next = self.plant.ros2_step(&self.state, t1 - t0, &self.inputs(0.5 * (t0 + t1)));
            if !next.is_finite() {
                let theta = self.state.q[0].hypot(self.state.q[1]);
                self.error = Some(SimError::Diverged { t: t1, theta, theta_dot: f64::NAN });
                return;
            }
            self.state = next;
            self.t_int = end;
        }
        while self.pending.front().is_some_and(|c| c.0 <= self.t_int) {
            self.applied = self.pending.pop_front().expect("non-empty").1;
        }
    }
}

impl<C: Link, P: Link> Node for SegmentRig<C, P> {
    fn next_wake(&self) -> Nanos {
        let mut t = self.reports.due().min(self.frames.due());
        if let Some(p) = self.poses_out.front() {
            t = t.min(p.0);
        }
        t
    }

    fn tick(&mut self, now: Nanos) {
        let reg = self.plant.regulator;
        let delay = self.delay;
        let pending = &mut self.pending;
        drain_at(&mut self.regulator_link, now, &mut self.rx, |at, p| {
            if let Message::Command { p } = p.msg {
                pending.push_back((at + delay, p.map(|x| x.clamp(reg.p_min, reg.p_max))));
            }
        });
        self.integrate_to(now);
        if self.frames.due() <= now {
            let noise = self.capture.theta_noise;
            let q = [self.state.q[0] + noise * self.noise.normal(), self.state.q[1] + noise * self.noise.normal()];
            let theta = q[0].hypot(q[1]);
            let psi = if theta > 0.0 { q[1].atan2(q[0]) } else { 0.0 };
            self.poses_out.push_back((now + self.latency, -theta, psi, secs(now - self.origin)));
            self.frames.advance(now);
        }
        while self.poses_out.front().is_some_and(|p| p.0 <= now) {
            let (_, theta, psi, frame_time) = self.poses_out.pop_front().expect("non-empty");
            self.pose_tx.send(&mut self.pose_link, now, Message::Pose { theta, psi, frame_time });
        }
        if self.reports.due() <= now {
            self.truth = self.truth_at(secs(now - self.origin));
            self.peak_force = self.peak_force.max(self.truth.contact_force);
            let n = self.capture.pressure_noise;
            let meas = [0, 1, 2].map(|i| self.state.p[i] + n * self.noise.normal());
            self.report_tx.send(&mut self.regulator_link, now, Message::Report { p: meas, status: 0 });
            self.reports.advance(now);
        }
    }
}

softsmart_nodes::node_is_graph!(C, P; SegmentRig<C, P>);
