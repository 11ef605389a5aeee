//! The virtual rig: the plant, its regulators and obstacles, and the motion capture, as one node of the
//! executor, behind the rig's own protocol. The simulator runs it with the rig's controller and pressure nodes
//! on a simulated clock over memory links; `softsmart rig virtual` runs it on CLOCK_MONOTONIC over UDP.
//!
//! It wakes when something happens: a capture frame (at `capture.rate`), a pose due out (a frame plus the capture
//! latency), a pressure report (every `report_period`), a command arriving, a command taking effect (after the
//! regulator's transport delay), an obstacle appearing or going. Between wakes the inputs are constant, and the
//! plant is integrated over the interval by ROS2 with steps ≤ `max_step` and one Jacobian (SPEC §7).

use std::collections::VecDeque;

use softsmart_nodes::{Link, Nanos, Node, Schedule, Sender, drain, nanos, secs};
use softsmart_noise::Noise;
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::obstacle::{Obstacle, ObstacleSpec};
use crate::plant::{Bend, Inputs, PlantParams, State};

/// How the virtual rig runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigTiming {
    /// Period of the pressure reports to the pressure node (ns).
    pub report_period: Nanos,
    /// Largest integration step (s).
    pub max_step: f64,
}

impl Default for RigTiming {
    fn default() -> Self {
        Self { report_period: 10_000_000, max_step: crate::runner::MAX_STEP }
    }
}

/// The plant's truth at the rig's time (what no rig can measure: for the simulator's trace and metrics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// The state.
    pub state: State,
    /// Total contact force on the tip (N), at the last pressure report.
    pub contact_force: f64,
}

const PENDING: usize = 32;

/// The virtual rig node.
pub struct VirtualRig<C: Link, P: Link> {
    plant: PlantParams,
    bend: Bend,
    obstacles: Vec<Obstacle>,
    capture: CaptureParams,
    timing: RigTiming,
    origin: Nanos,
    t: Nanos,
    state: State,
    applied: [f64; 3],
    pending: VecDeque<(Nanos, [f64; 3])>,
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
    contact_force: f64,
    /// Obstacle appearances and removals (ns), sorted.
    events: Vec<Nanos>,
    /// The Jacobian approximation W of the ROS2 steps and the inputs it was evaluated for: ROS2 keeps its order
    /// for any W, so W is reused until the regulator command changes or a control period has passed.
    w: Option<(crate::plant::Jacobian, [f64; 3], Nanos)>,
    /// Stop sending poses (a stalled capture), for fault tests.
    pub stall_capture: bool,
    /// Largest contact force so far (N), over the pressure reports.
    pub peak_force: f64,
    /// When an obstacle was crushed (s from the origin).
    pub crushed_at: Option<f64>,
    /// θ of the last pose sent (rad, noise included).
    pub last_pose_theta: Option<f64>,
    /// The first failure (the integration diverged); the rig then stops advancing.
    pub error: Option<SimError>,
}

impl<C: Link, P: Link> VirtualRig<C, P> {
    /// A rig of `plant` starting at `origin` (ns) from `initial`, with `obstacles` (their times from the
    /// origin), capture and pressure monitors as `capture`, noise seeded by `seed`, packets under `key`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        plant: PlantParams,
        initial: State,
        obstacles: &[ObstacleSpec],
        capture: CaptureParams,
        timing: RigTiming,
        origin: Nanos,
        seed: u64,
        pose_link: C,
        regulator_link: P,
        key: Option<Vec<u8>>,
    ) -> Self {
        let frame = (1e9 / capture.rate).round() as Nanos;
        let mut r = Self {
            obstacles: obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect(),
            bend: plant.bend(),
            plant,
            capture,
            timing,
            origin,
            t: origin,
            state: initial,
            applied: initial.p,
            pending: VecDeque::with_capacity(PENDING),
            frames: Schedule::new(origin, frame),
            poses_out: VecDeque::with_capacity(PENDING),
            reports: Schedule::new(origin, timing.report_period),
            pose_link,
            regulator_link,
            rx: Receiver::new(key.clone(), Kind::Command),
            pose_tx: Sender::new(key.clone()),
            report_tx: Sender::new(key),
            noise: Noise::new(seed),
            contact_force: 0.0,
            events: {
                let mut e: Vec<Nanos> = obstacles
                    .iter()
                    .flat_map(|o| [Some(o.appear_at), o.remove_at])
                    .flatten()
                    .map(|t| origin + nanos(t))
                    .collect();
                e.sort_unstable();
                e
            },
            w: None,
            stall_capture: false,
            peak_force: 0.0,
            crushed_at: None,
            last_pose_theta: None,
            error: None,
        };
        r.contact_force = r.force_now();
        r
    }

    /// The plant's truth now.
    pub fn truth(&self) -> Truth {
        Truth { state: self.state, contact_force: self.contact_force }
    }

    /// The plant's θ (rad).
    pub fn theta(&self) -> f64 {
        self.state.theta
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    fn rel(&self, t: Nanos) -> f64 {
        secs(t - self.origin)
    }

    fn force_now(&self) -> f64 {
        let inp = Inputs {
            command: self.applied,
            obstacles: &self.obstacles,
            t: self.rel(self.t),
            bend: &self.bend,
            pressure_rate: None,
        };
        self.plant.acceleration(&self.state, &inp).1
    }

    fn next_obstacle_event(&self) -> Option<Nanos> {
        self.events.iter().copied().find(|&e| e > self.t)
    }

    /// Integrates from `self.t` to `to` with constant inputs.
    fn advance(&mut self, to: Nanos) {
        if to <= self.t || self.error.is_some() {
            self.t = self.t.max(to);
            return;
        }
        let (t0, t1) = (self.rel(self.t), self.rel(to));
        let n = ((t1 - t0) / self.timing.max_step).ceil().max(1.0) as usize;
        let h = (t1 - t0) / n as f64;
        let plant = self.plant;
        let fresh = self.w.is_some_and(|(_, c, at)| c == self.applied && self.t - at < self.timing.report_period);
        if !fresh {
            let inp = Inputs {
                command: self.applied,
                obstacles: &self.obstacles,
                t: t0 + 0.5 * h,
                bend: &self.bend,
                pressure_rate: None,
            };
            self.w = Some((plant.jacobian(&self.state, &inp), self.applied, self.t));
        }
        let w = self.w.expect("set above").0;
        for j in 0..n {
            let ts = t0 + j as f64 * h;
            let crushable = self.obstacles.iter().any(|o| o.spec.crush_force.is_some() && o.crushed_at.is_none());
            let inp = Inputs {
                command: self.applied,
                obstacles: &self.obstacles,
                t: ts + 0.5 * h,
                bend: &self.bend,
                pressure_rate: None,
            };
            let f0 = if crushable { plant.acceleration(&self.state, &inp).1 } else { 0.0 };
            self.state = plant.ros2_step_with(&self.state, h, &inp, &w);
            if !(self.state.theta.is_finite() && self.state.theta_dot.is_finite()) {
                self.error =
                    Some(SimError::Diverged { t: ts + h, theta: self.state.theta, theta_dot: self.state.theta_dot });
                break;
            }
            // Crushing, checked at every integration step, the time interpolated within it.
            if crushable {
                let (pos, jac) = crate::obstacle::tip_in_plane(
                    &plant.model,
                    self.state.theta,
                    plant.model.signed_offset(plant.psi, self.state.theta),
                );
                for o in self.obstacles.iter_mut() {
                    if let (Some(limit), None) = (o.spec.crush_force, o.crushed_at) {
                        let (f1, _) = o.contact(ts + 0.5 * h, pos, jac, self.state.theta_dot);
                        if f1 >= limit {
                            let w = if f1 > f0 { ((limit - f0) / (f1 - f0)).clamp(0.0, 1.0) } else { 1.0 };
                            o.crushed_at = Some(ts + w * h);
                            self.crushed_at = o.crushed_at;
                        }
                    }
                }
            }
        }
        self.t = to;
    }
}

impl<C: Link, P: Link> Node for VirtualRig<C, P> {
    fn next_wake(&self) -> Nanos {
        let mut t = self.frames.due().min(self.reports.due());
        if let Some(p) = self.poses_out.front() {
            t = t.min(p.0);
        }
        if let Some(c) = self.pending.front() {
            t = t.min(c.0);
        }
        if let Some(d) = self.regulator_link.next_delivery() {
            t = t.min(d.max(self.t));
        }
        if let Some(e) = self.next_obstacle_event() {
            t = t.min(e);
        }
        t
    }

    fn tick(&mut self, now: Nanos) {
        // The plant is advanced only when its state is needed or its inputs change (a frame, a report, a command
        // taking effect, an obstacle event); a wake that only sends a held pose or takes a command in leaves it
        // where it was, so the integration is not cut more often than the physics asks.
        let reg = self.plant.regulator;
        let delay = nanos(reg.delay);
        let pending = &mut self.pending;
        drain(&mut self.regulator_link, now, &mut self.rx, |p| {
            if let Message::Command { p } = p.msg {
                if pending.len() == PENDING {
                    pending.pop_front();
                }
                pending.push_back((now + delay, p.map(|x| x.clamp(reg.p_min, reg.p_max))));
            }
        });
        let needs_state = self.frames.due() <= now
            || self.reports.due() <= now
            || self.pending.front().is_some_and(|c| c.0 <= now)
            || self.next_obstacle_event().is_some_and(|e| e <= now);
        if needs_state {
            self.advance(now);
        }
        while self.pending.front().is_some_and(|c| c.0 <= now) {
            self.applied = self.pending.pop_front().expect("non-empty").1;
        }
        if self.frames.due() <= now {
            if !self.stall_capture {
                let c = self.capture;
                let theta = self.state.theta + c.theta_noise * self.noise.normal();
                let psi = self.plant.psi + c.psi_noise * self.noise.normal();
                if self.poses_out.len() == PENDING {
                    self.poses_out.pop_front();
                }
                self.poses_out.push_back((now + nanos(c.latency), theta, psi, self.rel(now)));
            }
            self.frames.advance(now);
        }
        while self.poses_out.front().is_some_and(|p| p.0 <= now) {
            let (_, theta, psi, frame_time) = self.poses_out.pop_front().expect("non-empty");
            self.last_pose_theta = Some(theta);
            self.pose_tx.send(&mut self.pose_link, now, Message::Pose { theta, psi, frame_time });
        }
        if self.reports.due() <= now {
            // The truth the simulator's trace reads is taken at the report instants (the control ticks).
            self.contact_force = self.force_now();
            self.peak_force = self.peak_force.max(self.contact_force);
            let n = self.capture.pressure_noise;
            let p = self.state.p;
            let meas = [0, 1, 2].map(|i| p[i] + n * self.noise.normal());
            self.report_tx.send(&mut self.regulator_link, now, Message::Report { p: meas, status: 0 });
            self.reports.advance(now);
        }
    }
}

/// The pressure node's virtual regulators: set points to the virtual rig, readings from it, over a link.
pub struct VirtualBackend<L: Link> {
    /// Link to the virtual rig.
    pub link: L,
    rx: Receiver,
    tx: Sender,
    latest: [f64; 3],
}

impl<L: Link> VirtualBackend<L> {
    /// Talking to the virtual rig over `link`; readings start at `initial` (MPa).
    pub fn new(link: L, initial: [f64; 3], key: Option<Vec<u8>>) -> Self {
        Self { link, rx: Receiver::new(key.clone(), Kind::Report), tx: Sender::new(key), latest: initial }
    }
}

impl<L: Link> softsmart_nodes::PressureBackend for VirtualBackend<L> {
    fn set(&mut self, now: Nanos, p: [f64; 3]) {
        self.tx.send(&mut self.link, now, Message::Command { p });
    }
    fn read(&mut self, now: Nanos) -> [f64; 3] {
        let mut latest = self.latest;
        drain(&mut self.link, now, &mut self.rx, |p| {
            if let Message::Report { p, .. } = p.msg {
                latest = p;
            }
        });
        self.latest = latest;
        latest
    }
}

softsmart_nodes::node_is_graph!(C, P; VirtualRig<C, P>);
