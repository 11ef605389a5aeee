//! The virtual rig: the plant, its regulators and obstacles, and the motion capture, as one node of the
//! executor, behind the rig's own protocol. The simulator runs it with the rig's controller and pressure nodes
//! on a simulated clock over memory links; `softsmart rig virtual` runs it on CLOCK_MONOTONIC over UDP.
//!
//! It wakes when something is due out: a pose (a capture frame, taken at `capture.rate`, plus the capture
//! latency) or a pressure report (every `report_period`). The frames exposed and the commands that arrived
//! since its last wake are taken first, in time order, each at its own instant.
//!
//! The plant is integrated by ROS3 (SPEC §7; `PlantParams::ros3_step_evaluated`) in steps that end where its inputs change: a command taking effect
//! (after the regulator's transport delay), an obstacle appearing or going, and never later than `max_step`
//! after the step's start. It may run ahead of the rig's time, up to the earliest instant an input could still
//! change: a command not yet received takes effect no sooner than now + delay. The state at a frame or a report
//! instant inside a step is the step's cubic Hermite interpolant (θ with θ̇, p with ṗ: fourth order, above the
//! integrator's second), so frames and reports never cut a step. With the default timing that is one 10-ms step
//! per control period.

use std::collections::VecDeque;

use softsmart_nodes::{Link, Nanos, Node, Schedule, Sender, drain, drain_at, nanos, secs};
use softsmart_noise::Noise;
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::obstacle::{Obstacle, ObstacleSpec};
use crate::plant::{Bend, Hysteresis, Inputs, PlantParams, State};
use crate::stepping::{Hermite, MIN_STEP, TOL_THETA, TOL_THETA_DOT, control, step_end, unresolved};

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
    /// Its bending torque τ_c (N·m), at the last pressure report.
    pub contact_torque: f64,
}

const PENDING: usize = 32;

/// A capture frame: taken at `exposed`, its θ known once the integration has passed that instant.
#[derive(Debug, Clone, Copy)]
struct Frame {
    due: Nanos,
    exposed: Nanos,
    theta: Option<f64>,
    theta_noise: f64,
    psi: f64,
}

/// The virtual rig node.
pub struct VirtualRig<C: Link, P: Link> {
    plant: PlantParams,
    bend: Bend,
    obstacles: Vec<Obstacle>,
    capture: CaptureParams,
    /// `timing.max_step`, the regulator's delay and the capture latency in ns, converted once (the rounding
    /// was 2 % of a simulated trial when done at every wake).
    max_step_ns: Nanos,
    delay_ns: Nanos,
    latency_ns: Nanos,
    origin: Nanos,
    /// The integrated state and its time (≥ the rig's own at a wake's end, up to the input horizon).
    state: State,
    t_int: Nanos,
    /// The last step: its start, start state and command, to interpolate within [start, `t_int`].
    last: (Nanos, State, [f64; 3]),
    /// The state at the last pressure report (the truth the trace reads).
    reported: State,
    /// The next step's length (ns), from the error control.
    h_hint: Nanos,
    applied: [f64; 3],
    /// The hysteresis's state (a model of that class): from the initial state, taken as a rest.
    hysteresis: Hysteresis,
    pending: VecDeque<(Nanos, [f64; 3])>,
    frames: Schedule,
    /// Frames taken, oldest first: (due out, exposure time, θ once known, θ noise, ψ measured).
    poses_out: VecDeque<Frame>,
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
    contact_torque: f64,
    /// Whether an obstacle moves (`final_contact_angle`): its surface can meet a tip that stands still.
    moving: bool,
    /// Obstacle appearances and removals (ns), sorted.
    events: Vec<Nanos>,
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
            max_step_ns: nanos(timing.max_step).max(1),
            delay_ns: nanos(plant.regulator.delay),
            latency_ns: nanos(capture.latency),
            origin,
            state: initial,
            t_int: origin,
            last: (origin, initial, initial.p),
            reported: initial,
            h_hint: nanos(timing.max_step).max(1),
            applied: initial.p,
            hysteresis: Hysteresis::default(),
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
            contact_torque: 0.0,
            moving: obstacles.iter().any(|o| o.final_contact_angle.is_some()),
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
            stall_capture: false,
            peak_force: 0.0,
            crushed_at: None,
            last_pose_theta: None,
            error: None,
        };
        // The hysteresis's state makes the initial state a rest (a plant of that class).
        let m = r.bend.map;
        r.hysteresis =
            r.plant.hysteresis_at_rest(initial.theta, m[0] * initial.p[0] + m[1] * initial.p[1] + m[2] * initial.p[2]);
        (r.contact_force, r.contact_torque) = r.contact_at(&initial, 0.0);
        r
    }

    /// The plant's truth at the last pressure report (the control ticks).
    pub fn truth(&self) -> Truth {
        Truth { state: self.reported, contact_force: self.contact_force, contact_torque: self.contact_torque }
    }

    /// The plant's θ (rad) at the last pressure report.
    pub fn theta(&self) -> f64 {
        self.reported.theta
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    fn rel(&self, t: Nanos) -> f64 {
        secs(t - self.origin)
    }

    /// The contact force (N) and torque (N·m) at a state.
    fn contact_at(&self, state: &State, t: f64) -> (f64, f64) {
        if self.obstacles.is_empty() {
            return (0.0, 0.0);
        }
        let inp = Inputs {
            command: self.applied,
            obstacles: &self.obstacles,
            t,
            bend: &self.bend,
            pressure_rate: None,
            hysteresis: self.hysteresis,
        };
        self.plant.contact(state, &inp)
    }

    /// The first obstacle event after the integrated time.
    fn next_obstacle_event(&self) -> Option<Nanos> {
        self.events.iter().copied().find(|&e| e > self.t_int)
    }

    /// The state at `at` ∈ [last step's start, `t_int`]: the step's cubic Hermite interpolant.
    fn sample(&self, at: Nanos) -> State {
        let (t0, y0, command) = self.last;
        let (y1, Some(i)) = (&self.state, Hermite::within(t0, self.t_int, at)) else {
            return self.state;
        };
        let p = i.pressures(&self.plant.regulator, command, y0.p, y1.p);
        let (a, b) = ([y0.theta, y0.theta_dot], [y1.theta, y1.theta_dot]);
        State { theta: i.value(a, b), theta_dot: i.rate(a, b), p }
    }

    /// Integrates until `t_int` ≥ `at` (≤ `now`), applying commands as they take effect. Each step ends at the
    /// input horizon: the next command taking effect, the next obstacle event, now + delay (the soonest a command
    /// not yet received can act), and at most `max_step` after its start.
    fn integrate_to(&mut self, at: Nanos, now: Nanos) {
        loop {
            while self.pending.front().is_some_and(|c| c.0 <= self.t_int) {
                self.applied = self.pending.pop_front().expect("non-empty").1;
            }
            if self.t_int >= at || self.error.is_some() {
                return;
            }
            // Error control: a step whose local error estimate exceeds the tolerance is halved and retried (the
            // fast motion after a release); after an easy step the next may be twice as long, up to `max_step`.
            let to = step_end(
                self.t_int,
                now,
                [self.delay_ns, self.max_step_ns, self.h_hint],
                self.pending.front().map(|c| c.0),
                self.next_obstacle_event(),
            );
            if self.step(to) {
                self.resolve_frames();
            }
        }
    }

    /// One ROS3 step from `t_int` to `to` with the inputs constant; false (and nothing changed but the step
    /// hint) when its local error is above tolerance and the step can still be halved.
    fn step(&mut self, to: Nanos) -> bool {
        let (t0, t1) = (self.rel(self.t_int), self.rel(to));
        let h = t1 - t0;
        let plant = &self.plant;
        let crushable = self.obstacles.iter().any(|o| o.spec.crush_force.is_some() && o.crushed_at.is_none());
        let inp = Inputs {
            command: self.applied,
            obstacles: &self.obstacles,
            t: t0 + 0.5 * h,
            bend: &self.bend,
            pressure_rate: None,
            hysteresis: self.hysteresis,
        };
        let (next, e0, err) = plant.ros3_step_estimated(&self.state, h, &inp);
        let norm = (err[0] / TOL_THETA).abs().max((err[1] / TOL_THETA_DOT).abs());
        // A contact that begins or ends within the step is a kink of the right-hand side, and the error estimate
        // cannot see it when the stages sit on one side (a 5-ms step into a 3·10⁶-N/m plate ended 5·10⁻⁵ rad
        // deep, 13.7 N, with its estimate at 3·10⁻⁴ of the tolerance). Such a step is halved, down to the
        // shortest, unless the contact's torque over it is below the rate tolerance (|τ_c|·h/M ≤ 1e-4 rad/s).
        // The tip cannot reach or leave a surface that stands still within the step when its distance to the nearest
        // (its clearance, or its depth inside) exceeds twice its largest motion: |J_tip| = √(4h² + l²) ≤ L + 2|r_s| times
        // the bend's motion, bounded by |Δθ| + |θ̇|·h + ½|θ̈|·h² at the start. Then the end's contact is not needed.
        let s0 = &self.state;
        let motion = (next.theta - s0.theta).abs() + h * (s0.theta_dot.abs() + 0.5 * h * e0.acceleration.abs());
        let lever = plant.model.geometry.length + 2.0 * self.bend.r_s(s0.theta).abs();
        let near = self.moving || e0.clearance <= 2.0 * lever * motion;
        if near && to - self.t_int > MIN_STEP {
            let (f1, tau1) = plant.contact(&next, &inp);
            let tau = if f1 > 0.0 { tau1 } else { e0.contact_torque };
            if (e0.force > 0.0) != (f1 > 0.0) && tau.abs() * h / e0.inertia > TOL_THETA_DOT {
                self.h_hint = (to - self.t_int) / 2;
                return false;
            }
        }
        match control(norm, to - self.t_int, self.h_hint, self.max_step_ns) {
            Err(retry) => {
                self.h_hint = retry;
                return false;
            }
            Ok(next) => self.h_hint = next,
        }
        // Above the tolerance at the shortest step: the trial stops with the error rather than go on with a state
        // the error control could not vouch for (a contact far stiffer than the shortest step resolves).
        if unresolved(norm, to - self.t_int) {
            let min_step_us = MIN_STEP as f64 / 1e3;
            self.error = Some(SimError::Unresolved { t: t1, norm, min_step_us, theta: self.state.theta });
            return true;
        }
        self.last = (self.t_int, self.state, self.applied);
        self.state = next;
        self.t_int = to;
        self.hysteresis.follow(next.theta, plant.model.terms.play);
        if !(next.theta.is_finite() && next.theta_dot.is_finite()) {
            self.error = Some(SimError::Diverged { t: t1, theta: next.theta, theta_dot: next.theta_dot });
            return true;
        }
        // Crushing, checked at every integration step, the time interpolated within it.
        if crushable {
            let f0 = e0.force;
            let (pos, jac) = crate::obstacle::tip_in_plane(
                &plant.model,
                next.theta,
                plant.model.signed_offset(plant.psi, next.theta),
            );
            for o in self.obstacles.iter_mut() {
                if let (Some(limit), None) = (o.spec.crush_force, o.crushed_at) {
                    let (f1, _) = o.contact(t0 + 0.5 * h, pos, jac, next.theta_dot);
                    if f1 >= limit {
                        let w = if f1 > f0 { ((limit - f0) / (f1 - f0)).clamp(0.0, 1.0) } else { 1.0 };
                        o.crushed_at = Some(t0 + w * h);
                        self.crushed_at = o.crushed_at;
                    }
                }
            }
        }
        true
    }

    /// Gives the frames exposed within the last step their θ.
    fn resolve_frames(&mut self) {
        for i in 0..self.poses_out.len() {
            let f = self.poses_out[i];
            if f.theta.is_none() && f.exposed <= self.t_int {
                let theta = self.sample(f.exposed).theta + f.theta_noise;
                self.poses_out[i].theta = Some(theta);
            }
        }
    }
}

impl<C: Link, P: Link> Node for VirtualRig<C, P> {
    /// The next pose due out (a frame taken, or the next frame's exposure plus the latency) or pressure report.
    /// Neither a frame's exposure nor a command's arrival needs a wake of its own: frames exposed by a wake are
    /// taken at its start, in the order of their exposures, and commands are stamped with their delivery time,
    /// before anything is integrated (the plant is integrated only within wakes, never past the next command's
    /// earliest effect). So a trial's values are those of a wake at every exposure and every arrival, with half
    /// the wakes (`tests/virtual_rig.rs`).
    fn next_wake(&self) -> Nanos {
        let mut t = self.reports.due().min(self.frames.due().saturating_add(self.latency_ns));
        if let Some(p) = self.poses_out.front() {
            t = t.min(p.due);
        }
        t
    }

    fn tick(&mut self, now: Nanos) {
        // The plant is integrated only as far as a value is needed (a pose out, a report), and then in steps
        // that end where its inputs change (`integrate_to`), so frames and reports never cut a step.
        let reg = self.plant.regulator;
        let delay = self.delay_ns;
        let pending = &mut self.pending;
        // A command takes effect the regulator's delay after it arrived (a memory link tells when; a datagram
        // link's arrival is when it is read).
        drain_at(&mut self.regulator_link, now, &mut self.rx, |at, p| {
            if let Message::Command { p } = p.msg {
                if pending.len() == PENDING {
                    pending.pop_front();
                }
                pending.push_back((at + delay, p.map(|x| x.clamp(reg.p_min, reg.p_max))));
            }
        });
        // The frames exposed since the last wake, oldest first; the camera takes each whenever the rig runs.
        while self.frames.due() <= now {
            let exposed = self.frames.due();
            if !self.stall_capture {
                let c = self.capture;
                // The noise is drawn in the order of the frames, whenever their θ becomes known.
                let theta_noise = c.theta_noise * self.noise.normal();
                let psi = self.plant.psi + c.psi_noise * self.noise.normal();
                if self.poses_out.len() == PENDING {
                    self.poses_out.pop_front();
                }
                self.poses_out.push_back(Frame {
                    due: exposed + self.latency_ns,
                    exposed,
                    theta: None,
                    theta_noise,
                    psi,
                });
                self.resolve_frames();
            }
            self.frames.advance(exposed);
        }
        while self.poses_out.front().is_some_and(|p| p.due <= now) {
            let f = *self.poses_out.front().expect("non-empty");
            if f.theta.is_none() {
                self.integrate_to(f.exposed, now);
                self.resolve_frames();
            }
            let f = self.poses_out.pop_front().expect("non-empty");
            let theta = f.theta.unwrap_or(f64::NAN);
            self.last_pose_theta = Some(theta);
            let frame_time = self.rel(f.exposed);
            self.pose_tx.send(&mut self.pose_link, now, Message::Pose { theta, psi: f.psi, frame_time });
        }
        if self.reports.due() <= now {
            // The truth the simulator's trace reads is taken at the report instants (the control ticks).
            self.integrate_to(now, now);
            let state = self.sample(now);
            self.reported = state;
            (self.contact_force, self.contact_torque) = self.contact_at(&state, self.rel(now));
            self.peak_force = self.peak_force.max(self.contact_force);
            let n = self.capture.pressure_noise;
            let meas = [0, 1, 2].map(|i| state.p[i] + n * self.noise.normal());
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
