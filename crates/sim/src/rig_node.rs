//! The virtual rig's node, for the planar arm ([`crate::virtual_rig`]) and the 2-DOF segment
//! ([`crate::segment_rig`]): the plant, its regulators and obstacles, and the motion capture, behind the rig's own
//! protocol. What the two share is here once: the commands' transport delay, the capture's frames, the pressure
//! reports, and the integration to the input horizon. What differs, the plant's state, its step and its truth, is
//! a [`RigPlant`].
//!
//! The node wakes when something is due out: a pose (a capture frame, taken at `capture.rate`, plus the capture
//! latency) or a pressure report (every `report_period`). The frames exposed and the commands that arrived since
//! its last wake are taken first, in time order, each at its own instant. The plant is integrated in steps that end
//! where its inputs change: a command taking effect (after the regulator's transport delay), an obstacle appearing
//! or going, and never later than `max_step` after the step's start. It may run ahead of the rig's time, up to the
//! earliest instant an input could still change: a command not yet received takes effect no sooner than now +
//! delay. The state at a frame or a report instant inside a step is the step's cubic Hermite interpolant, so frames
//! and reports never cut a step. With the default timing that is one 10-ms step per control period.

use std::collections::VecDeque;

use softsmart_nodes::{Link, Nanos, Node, Schedule, Sender, drain_at, nanos, secs};
use softsmart_noise::Noise;
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::plant::Regulator;
use crate::stepping::{Hermite, control, step_end};

/// Commands waiting for their transport delay, and frames waiting for their latency, held at most: the oldest is
/// dropped beyond (a flood of commands on a datagram link).
const PENDING: usize = 32;

/// The integration a [`RigPlant`] steps: the state, its time and its last step.
#[derive(Debug)]
pub struct Integration<S> {
    /// The trial's origin (ns): a step's times are taken from it (s).
    pub(crate) origin: Nanos,
    /// The largest step (ns).
    pub(crate) max_step: Nanos,
    /// The integrated state and its time (≥ the rig's own at a wake's end, up to the input horizon).
    pub(crate) state: S,
    pub(crate) t_int: Nanos,
    /// The last step: its start, start state and command, to interpolate within [start, `t_int`].
    pub(crate) last: (Nanos, S, [f64; 3]),
    /// The next step's length (ns), from the error control.
    pub(crate) h_hint: Nanos,
    /// The regulators' set point in effect (MPa).
    pub(crate) applied: [f64; 3],
    /// The first failure (the integration diverged); the rig then stops advancing.
    pub(crate) error: Option<SimError>,
}

impl<S: Copy> Integration<S> {
    /// Seconds from the origin at `t` (ns).
    pub(crate) fn rel(&self, t: Nanos) -> f64 {
        secs(t - self.origin)
    }

    /// The error control ([`control`]) after a step to `to` whose error estimate is `norm` times the tolerance:
    /// false, with the hint halved, when the step is to be retried; else true, with the next step's hint.
    #[inline]
    pub(crate) fn control(&mut self, norm: f64, to: Nanos) -> bool {
        match control(norm, to - self.t_int, self.h_hint, self.max_step) {
            Err(retry) => {
                self.h_hint = retry;
                false
            }
            Ok(next) => {
                self.h_hint = next;
                true
            }
        }
    }

    /// The last step's cubic Hermite interpolant at `at` ∈ [its start, `t_int`), with its start and end states and
    /// its command; `None` at or past its end, where the state is `state`.
    #[inline]
    pub(crate) fn interpolant(&self, at: Nanos) -> Option<(Hermite, &S, &S, [f64; 3])> {
        let (t0, y0, command) = &self.last;
        Hermite::within(*t0, self.t_int, at).map(|i| (i, y0, &self.state, *command))
    }

    /// Takes the step to `to`, which ended at `next`.
    #[inline]
    pub(crate) fn accept(&mut self, next: S, to: Nanos) {
        self.last = (self.t_int, self.state, self.applied);
        self.state = next;
        self.t_int = to;
    }
}

/// The plant's side of a virtual rig: its state, how a step is taken, what a frame measures and what a report
/// reads.
pub trait RigPlant {
    /// The integrated state.
    type State: Copy;
    /// What a frame draws when it is taken (its noise, in the draw order).
    type Draw: Copy;
    /// What a frame measures of the state at its exposure, noise included.
    type Measured: Copy;
    /// The regulators.
    fn regulator(&self) -> &Regulator;
    /// Draws a frame's noise from `noise` as the capture `c` has it.
    fn draw(&self, c: &CaptureParams, noise: &mut Noise) -> Self::Draw;
    /// What the frame with `draw` measures of `state`, the state at its exposure.
    fn measure(&self, state: &Self::State, draw: &Self::Draw) -> Self::Measured;
    /// The pose sent for a frame, (θ, ψ) in the planar convention (rad); `None`: never measured (the rig failed).
    fn pose(&self, measured: Option<Self::Measured>, draw: &Self::Draw) -> (f64, f64);
    /// The pressures of a state (MPa).
    fn pressures(state: &Self::State) -> [f64; 3];
    /// The state at `at` ∈ [the last step's start, `t_int`]: the step's cubic Hermite interpolant.
    fn sample(&self, it: &Integration<Self::State>, at: Nanos) -> Self::State;
    /// What ends the next step besides a command: `obstacle_event`, the first obstacle event after `t_int`, or an
    /// event of the plant's own.
    fn next_event(&mut self, t_int: Nanos, obstacle_event: Option<Nanos>) -> Option<Nanos> {
        let _ = t_int;
        obstacle_event
    }
    /// One step from `it.t_int` to `to` with the inputs constant: true when taken (or failed, with `it.error` set),
    /// false when it is to be retried (nothing changed but the hint).
    fn step(&mut self, it: &mut Integration<Self::State>, to: Nanos) -> bool;
    /// Takes the truth at a report, `state` at `t` (s from the origin); returns the contact force (N).
    fn report(&mut self, it: &Integration<Self::State>, state: Self::State, t: f64) -> f64;
}

/// A capture frame: taken at `exposed`, measured once the integration has passed that instant.
#[derive(Debug, Clone, Copy)]
struct Frame<D, M> {
    due: Nanos,
    exposed: Nanos,
    measured: Option<M>,
    draw: D,
}

/// The virtual rig's node, of the plant `X`.
pub struct RigNode<X: RigPlant, C: Link, P: Link> {
    /// The plant's side.
    pub plant: X,
    it: Integration<X::State>,
    capture: CaptureParams,
    /// The regulator's delay and the capture latency in ns, converted once (the rounding was 2 % of a simulated
    /// trial when done at every wake).
    delay: Nanos,
    latency: Nanos,
    pending: VecDeque<(Nanos, [f64; 3])>,
    /// Obstacle appearances and removals (ns), sorted.
    events: Vec<Nanos>,
    frames: Schedule,
    /// Frames taken, oldest first.
    poses_out: VecDeque<Frame<X::Draw, X::Measured>>,
    reports: Schedule,
    /// The controller's capture link.
    pub pose_link: C,
    /// The pressure node's regulator link.
    pub regulator_link: P,
    rx: Receiver,
    pose_tx: Sender,
    report_tx: Sender,
    noise: Noise,
    /// Stop sending poses (a stalled capture), for fault tests.
    pub stall_capture: bool,
    /// Largest contact force so far (N), over the pressure reports.
    pub peak_force: f64,
    /// θ of the last pose sent (rad, noise included).
    pub last_pose_theta: Option<f64>,
}

impl<X: RigPlant, C: Link, P: Link> RigNode<X, C, P> {
    /// The node of `plant` from `initial` at `origin` (ns), with obstacles appearing and going at `events` (s from
    /// the origin), reports every `report_period` (ns), steps of at most `max_step` (s), the capture `capture`,
    /// noise seeded by `seed`, packets under `key`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn with_plant(
        plant: X,
        initial: X::State,
        events: impl Iterator<Item = (f64, Option<f64>)>,
        capture: CaptureParams,
        report_period: Nanos,
        max_step: f64,
        origin: Nanos,
        seed: u64,
        pose_link: C,
        regulator_link: P,
        key: Option<Vec<u8>>,
    ) -> Self {
        let mut events: Vec<Nanos> =
            events.flat_map(|(appear, remove)| [Some(appear), remove]).flatten().map(|t| origin + nanos(t)).collect();
        events.sort_unstable();
        let max_step = nanos(max_step).max(1);
        let p0 = X::pressures(&initial);
        Self {
            delay: nanos(plant.regulator().delay),
            plant,
            it: Integration {
                origin,
                max_step,
                state: initial,
                t_int: origin,
                last: (origin, initial, p0),
                h_hint: max_step,
                applied: p0,
                error: None,
            },
            capture,
            latency: nanos(capture.latency),
            pending: VecDeque::with_capacity(PENDING),
            events,
            frames: Schedule::new(origin, (1e9 / capture.rate).round() as Nanos),
            poses_out: VecDeque::with_capacity(PENDING),
            reports: Schedule::new(origin, report_period),
            pose_link,
            regulator_link,
            rx: Receiver::new(key.clone(), Kind::Command),
            pose_tx: Sender::new(key.clone()),
            report_tx: Sender::new(key),
            noise: Noise::new(seed),
            stall_capture: false,
            peak_force: 0.0,
            last_pose_theta: None,
        }
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    /// The first failure (the integration diverged), taken: the rig stops advancing once there is one.
    pub fn take_error(&mut self) -> Option<SimError> {
        self.it.error.take()
    }

    /// Integrates until `t_int` ≥ `at` (≤ `now`), applying commands as they take effect. Each step ends at the
    /// input horizon: the next command taking effect, the next event, now + delay (the soonest a command not yet
    /// received can act), and at most `max_step` after its start.
    fn integrate_to(&mut self, at: Nanos, now: Nanos) {
        loop {
            while self.pending.front().is_some_and(|c| c.0 <= self.it.t_int) {
                self.it.applied = self.pending.pop_front().expect("non-empty").1;
            }
            if self.it.t_int >= at || self.it.error.is_some() {
                return;
            }
            let t_int = self.it.t_int;
            let event = self.plant.next_event(t_int, self.events.iter().copied().find(|&e| e > t_int));
            let to = step_end(
                t_int,
                now,
                [self.delay, self.it.max_step, self.it.h_hint],
                self.pending.front().map(|c| c.0),
                event,
            );
            if self.plant.step(&mut self.it, to) {
                self.resolve_frames();
            }
        }
    }

    /// Measures the frames exposed within the last step.
    #[inline]
    fn resolve_frames(&mut self) {
        for i in 0..self.poses_out.len() {
            let f = self.poses_out[i];
            if f.measured.is_none() && f.exposed <= self.it.t_int {
                let state = self.plant.sample(&self.it, f.exposed);
                self.poses_out[i].measured = Some(self.plant.measure(&state, &f.draw));
            }
        }
    }
}

impl<X: RigPlant, C: Link, P: Link> Node for RigNode<X, C, P> {
    /// The next pose due out (a frame taken, or the next frame's exposure plus the latency) or pressure report.
    /// Neither a frame's exposure nor a command's arrival needs a wake of its own: frames exposed by a wake are
    /// taken at its start, in the order of their exposures, and commands are stamped with their delivery time,
    /// before anything is integrated (the plant is integrated only within wakes, never past the next command's
    /// earliest effect). So a trial's values are those of a wake at every exposure and every arrival, with half
    /// the wakes (`tests/virtual_rig.rs`).
    fn next_wake(&self) -> Nanos {
        let mut t = self.reports.due().min(self.frames.due().saturating_add(self.latency));
        if let Some(p) = self.poses_out.front() {
            t = t.min(p.due);
        }
        t
    }

    fn tick(&mut self, now: Nanos) {
        // The plant is integrated only as far as a value is needed (a pose out, a report), and then in steps
        // that end where its inputs change (`integrate_to`), so frames and reports never cut a step.
        let reg = *self.plant.regulator();
        let delay = self.delay;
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
        // The frames exposed since the last wake, oldest first; the camera takes each whenever the rig runs, and
        // the noise is drawn in the order of the frames.
        while self.frames.due() <= now {
            let exposed = self.frames.due();
            if !self.stall_capture {
                let draw = self.plant.draw(&self.capture, &mut self.noise);
                if self.poses_out.len() == PENDING {
                    self.poses_out.pop_front();
                }
                self.poses_out.push_back(Frame { due: exposed + self.latency, exposed, measured: None, draw });
                self.resolve_frames();
            }
            self.frames.advance(exposed);
        }
        while self.poses_out.front().is_some_and(|p| p.due <= now) {
            let f = *self.poses_out.front().expect("non-empty");
            if f.measured.is_none() {
                self.integrate_to(f.exposed, now);
                self.resolve_frames();
            }
            let f = self.poses_out.pop_front().expect("non-empty");
            let (theta, psi) = self.plant.pose(f.measured, &f.draw);
            self.last_pose_theta = Some(theta);
            let frame_time = self.it.rel(f.exposed);
            self.pose_tx.send(&mut self.pose_link, now, Message::Pose { theta, psi, frame_time });
        }
        if self.reports.due() <= now {
            // The truth the simulator's trace reads is taken at the report instants (the control ticks).
            self.integrate_to(now, now);
            let state = self.plant.sample(&self.it, now);
            let force = self.plant.report(&self.it, state, self.it.rel(now));
            self.peak_force = self.peak_force.max(force);
            let n = self.capture.pressure_noise;
            let p = X::pressures(&state);
            let meas = [0, 1, 2].map(|i| p[i] + n * self.noise.normal());
            self.report_tx.send(&mut self.regulator_link, now, Message::Report { p: meas, status: 0 });
            self.reports.advance(now);
        }
    }
}

impl<X: RigPlant, C: Link, P: Link> softsmart_nodes::Graph for RigNode<X, C, P> {
    fn len(&self) -> usize {
        1
    }
    fn node(&mut self, _: usize) -> &mut dyn Node {
        self
    }
    fn node_ref(&self, _: usize) -> &dyn Node {
        self
    }
}
