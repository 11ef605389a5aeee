//! The 2-DOF virtual rig (issue 13, items 4–5): the segment plant, its three regulators, obstacles anywhere and
//! the motion capture, as one node behind the rig's own protocol, as the planar [`crate::virtual_rig`], whose
//! integration it shares.
//!
//! It wakes when a pose or a pressure report is due out; the frames exposed and the commands arrived since its
//! last wake are taken at its start, each at its own instant. The plant is integrated by ROS3
//! ([`SegmentPlant::ros3_step_estimated`]) in steps that end where an input changes (a command taking effect after
//! the regulator's delay, an obstacle appearing or going), at most `max_step` long, halved while the local error
//! estimate is above the planar rig's tolerances (on |q| and |q̇|). It may run ahead of the rig's time up to the
//! soonest a command not yet received could act (now + delay); the state at a frame or a report inside a step is
//! the step's cubic Hermite interpolant, so frames and reports never cut a step. A frame measures q with
//! independent Gaussian noise of `capture.theta_noise` on each component and is sent as the pose (θ, ψ) of the
//! planar convention, θ = −|q| (what `softsmart_model::bend_from_positions` gives for the top plate there).

use std::collections::VecDeque;

use softsmart_nodes::{Link, Nanos, Node, Schedule, Sender, drain_at, nanos, secs};
use softsmart_noise::Noise;
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::segment_plant::{SegmentInputs, SegmentObstacle, SegmentObstacleSpec, SegmentPlant, SegmentState};
use crate::stepping::{Hermite, MIN_STEP, TOL_THETA, TOL_THETA_DOT, control, step_end, unresolved};

/// The 2-DOF rig's largest integration step (s), the planar rig's ([`crate::runner::MAX_STEP`]): with the default
/// timing, one step per control period in smooth motion.
pub const MAX_STEP: f64 = crate::runner::MAX_STEP;

/// How closely a step is cut to end past the edge of a vertex's rounding (ns): the jump of C acts over at most this
/// much of it, 10⁻⁵ rad/s at a jump of 100 rad/s² in q̈ (`segment_plant` tests), a tenth of the rate tolerance.
const EDGE_LOCATION: Nanos = 100;

/// Where a step the error control could not bring under its tolerance at its shortest step began.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnresolvedStep {
    /// Its start (s of the trial).
    pub t_s: f64,
    /// The bend |q| there (rad).
    pub bend_rad: f64,
    /// The bending direction ψ there (rad, in (−π, π]).
    pub direction_rad: f64,
    /// The speed |q̇| there (rad/s).
    pub speed_rad_s: f64,
}

/// A capture frame: exposed at `exposed`, its q known once the integration has passed that instant.
#[derive(Debug, Clone, Copy)]
struct Frame {
    due: Nanos,
    exposed: Nanos,
    q: Option<[f64; 2]>,
    noise: [f64; 2],
}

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
    /// The integrated state and its time (≥ the rig's own at a wake's end, up to the input horizon).
    state: SegmentState,
    t_int: Nanos,
    /// The last step: its start, start state and command, to interpolate within [start, `t_int`].
    last: (Nanos, SegmentState, [f64; 3]),
    /// The next step's length (ns), from the error control.
    h_hint: Nanos,
    applied: [f64; 3],
    pending: VecDeque<(Nanos, [f64; 3])>,
    events: Vec<Nanos>,
    frames: Schedule,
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
    truth: SegmentTruth,
    /// Largest contact force so far (N), over the pressure reports.
    pub peak_force: f64,
    /// The first failure (the integration diverged); the rig then stops advancing.
    pub error: Option<SimError>,
    /// Steps accepted above the error control's tolerance at its shortest step: a wall too stiff for that step,
    /// or the cone's straight pose (`offset.straight_rounding = 0`: the offset's Coriolis terms grow as 1/|q|,
    /// `softsmart_model::segment_dynamics`). The jumps at the edges of the vertices' rounding are located instead
    /// (`SegmentRig::edge_crossing`).
    pub unresolved: u64,
    /// The first of them.
    pub first_unresolved: Option<UnresolvedStep>,
    /// Where the next step ends, just past the edge of a vertex's rounding ([`Self::edge_crossing`]).
    edge_end: Option<Nanos>,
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
        let max_step = nanos(max_step).max(1);
        let mut r = Self {
            obstacles: obstacles.iter().map(|o| SegmentObstacle::new(*o, &plant.model)).collect(),
            plant,
            capture,
            origin,
            max_step,
            delay: nanos(plant.regulator.delay),
            latency: nanos(capture.latency),
            state: initial,
            t_int: origin,
            last: (origin, initial, initial.p),
            h_hint: max_step,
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
            unresolved: 0,
            first_unresolved: None,
            edge_end: None,
        };
        r.truth = r.truth_of(initial, 0.0);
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

    fn truth_of(&self, state: SegmentState, t: f64) -> SegmentTruth {
        let (contact_force, contact_tau) = self.plant.contact(&state, &self.inputs(t));
        SegmentTruth { state, contact_force, contact_tau }
    }

    /// The state at `at` ∈ [last step's start, `t_int`]: the step's cubic Hermite interpolant (q with q̇, p with
    /// ṗ, as the planar rig's `sample`).
    fn sample(&self, at: Nanos) -> SegmentState {
        let (t0, y0, command) = self.last;
        let (y1, Some(i)) = (&self.state, Hermite::within(t0, self.t_int, at)) else {
            return self.state;
        };
        let ends = |k: usize| ([y0.q[k], y0.q_dot[k]], [y1.q[k], y1.q_dot[k]]);
        SegmentState {
            q: core::array::from_fn(|k| i.value(ends(k).0, ends(k).1)),
            q_dot: core::array::from_fn(|k| i.rate(ends(k).0, ends(k).1)),
            p: i.pressures(&self.plant.regulator, command, y0.p, y1.p),
        }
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
            // An edge of a vertex's rounding located ahead ends the step as an obstacle event does.
            self.edge_end = self.edge_end.filter(|&e| e > self.t_int);
            let event = self.events.iter().copied().find(|&e| e > self.t_int);
            let to = step_end(
                self.t_int,
                now,
                [self.delay, self.max_step, self.h_hint],
                self.pending.front().map(|c| c.0),
                event.into_iter().chain(self.edge_end).min(),
            );
            if self.step(to) {
                self.resolve_frames();
            }
        }
    }

    /// Where the step from `t_int` to `to` (giving `next`) should end instead, if it crosses the edge of a vertex's
    /// rounding: the first instant, to [`EDGE_LOCATION`], at which a step from `t_int` ends past it (bisected on
    /// the step's length, about 17 ROS3 steps from 10 ms), when that is more than `EDGE_LOCATION` before `to`. The
    /// next step ends there, however short ([`Self::edge_end`]). A sharp vertex is left to the error control: the
    /// arm can slide along it (Filippov's motion, `segment_plant` tests), crossing it at every step.
    fn edge_crossing(&self, to: Nanos, next: &SegmentState, inp: &SegmentInputs) -> Option<Nanos> {
        let offset = &self.plant.model.offset;
        if offset.vertex_rounding == 0.0 || to - self.t_int <= EDGE_LOCATION {
            return None;
        }
        let piece = |q: [f64; 2]| offset.piece(q[1].atan2(q[0]));
        let start = piece(self.state.q);
        if piece(next.q) == start {
            return None;
        }
        let (mut before, mut past) = (self.t_int, to);
        while past - before > EDGE_LOCATION {
            let mid = before + (past - before) / 2;
            let (at, _) = self.plant.ros3_step_estimated(&self.state, secs(mid - self.t_int), inp);
            if piece(at.q) == start { before = mid } else { past = mid }
        }
        (to - past > EDGE_LOCATION).then_some(past)
    }

    /// One ROS3 step from `t_int` to `to` with the inputs constant; false (and nothing changed but the step hint)
    /// when its local error is above the planar rig's tolerance and the step can still be halved.
    fn step(&mut self, to: Nanos) -> bool {
        let (t0, t1) = (secs(self.t_int - self.origin), secs(to - self.origin));
        let inp = self.inputs(0.5 * (t0 + t1));
        let (next, err) = self.plant.ros3_step_estimated(&self.state, t1 - t0, &inp);
        let norm = (err[0] / TOL_THETA).max(err[1] / TOL_THETA_DOT);
        // A contact beginning or ending within the step: halved as the planar rig's (`VirtualRig::step`) until
        // the contact's acceleration over it, |M⁻¹·τ_c|·h, is below the rate tolerance.
        if !self.obstacles.is_empty() && to - self.t_int > MIN_STEP {
            let (f0, tau0) = self.plant.contact(&self.state, &inp);
            let (f1, tau1) = self.plant.contact(&next, &inp);
            if (f0 > 0.0) != (f1 > 0.0) {
                let tau = if f1 > 0.0 { tau1 } else { tau0 };
                let minv = self.plant.model.segment_dynamics(self.state.q, self.state.q_dot).inertia_inverse;
                let a = softsmart_model::segment_dynamics::mul2(&minv, tau);
                if a[0].hypot(a[1]) * (t1 - t0) > TOL_THETA_DOT {
                    self.h_hint = (to - self.t_int) / 2;
                    return false;
                }
            }
        }
        // The edge of a vertex's rounding within the step, where r″ and with it C jump (the rounding is C¹): the
        // error estimate sees such a jump only when the step's second stage lands past it, and no step shrinks
        // it. The step is cut to end just past the edge (`EDGE_LOCATION`), both its stages before it, and the next
        // begins on the edge's other side (with W's differences on that side, `SegmentPlant::jacobian`). A step
        // across more than one edge (near the straight pose ψ can sweep past several) is cut at one of them.
        if let Some(end) = self.edge_crossing(to, &next, &inp) {
            self.edge_end = Some(end);
            return false;
        }
        match control(norm, to - self.t_int, self.h_hint, self.max_step) {
            Err(retry) => {
                self.h_hint = retry;
                return false;
            }
            Ok(next) => self.h_hint = next,
        }
        if unresolved(norm, to - self.t_int) {
            let (q, q_dot) = (self.state.q, self.state.q_dot);
            self.first_unresolved.get_or_insert(UnresolvedStep {
                t_s: t0,
                bend_rad: q[0].hypot(q[1]),
                direction_rad: q[1].atan2(q[0]),
                speed_rad_s: q_dot[0].hypot(q_dot[1]),
            });
            self.unresolved += 1;
        }
        if !next.is_finite() {
            let theta = self.state.q[0].hypot(self.state.q[1]);
            self.error = Some(SimError::Diverged { t: t1, theta, theta_dot: f64::NAN });
            return true;
        }
        self.last = (self.t_int, self.state, self.applied);
        self.state = next;
        self.t_int = to;
        true
    }

    /// Gives the frames exposed within the last step their q.
    fn resolve_frames(&mut self) {
        for i in 0..self.poses_out.len() {
            let f = self.poses_out[i];
            if f.q.is_none() && f.exposed <= self.t_int {
                let q = self.sample(f.exposed).q;
                self.poses_out[i].q = Some([q[0] + f.noise[0], q[1] + f.noise[1]]);
            }
        }
    }
}

impl<C: Link, P: Link> Node for SegmentRig<C, P> {
    /// The next pose due out (a frame taken, or the next frame's exposure plus the latency) or pressure report,
    /// as the planar rig's.
    fn next_wake(&self) -> Nanos {
        let mut t = self.reports.due().min(self.frames.due().saturating_add(self.latency));
        if let Some(p) = self.poses_out.front() {
            t = t.min(p.due);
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
        // The frames exposed since the last wake, oldest first, their noise drawn in that order.
        while self.frames.due() <= now {
            let exposed = self.frames.due();
            let noise = [0, 1].map(|_| self.capture.theta_noise * self.noise.normal());
            self.poses_out.push_back(Frame { due: exposed + self.latency, exposed, q: None, noise });
            self.resolve_frames();
            self.frames.advance(exposed);
        }
        while self.poses_out.front().is_some_and(|p| p.due <= now) {
            let f = *self.poses_out.front().expect("non-empty");
            if f.q.is_none() {
                self.integrate_to(f.exposed, now);
                self.resolve_frames();
            }
            let f = self.poses_out.pop_front().expect("non-empty");
            let q = f.q.unwrap_or([f64::NAN; 2]);
            let theta = q[0].hypot(q[1]);
            let psi = if theta > 0.0 { q[1].atan2(q[0]) } else { 0.0 };
            let frame_time = secs(f.exposed - self.origin);
            self.pose_tx.send(&mut self.pose_link, now, Message::Pose { theta: -theta, psi, frame_time });
        }
        if self.reports.due() <= now {
            self.integrate_to(now, now);
            self.truth = self.truth_of(self.sample(now), secs(now - self.origin));
            self.peak_force = self.peak_force.max(self.truth.contact_force);
            let n = self.capture.pressure_noise;
            let meas = [0, 1, 2].map(|i| self.truth.state.p[i] + n * self.noise.normal());
            self.report_tx.send(&mut self.regulator_link, now, Message::Report { p: meas, status: 0 });
            self.reports.advance(now);
        }
    }
}

softsmart_nodes::node_is_graph!(C, P; SegmentRig<C, P>);
