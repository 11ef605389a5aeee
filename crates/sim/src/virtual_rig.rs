//! The planar arm's virtual rig: the plant, its regulators and obstacles, and the motion capture, as one node of
//! the executor ([`RigNode`], which the 2-DOF rig shares), behind the rig's own protocol. The simulator runs it
//! with the rig's controller and pressure nodes on a simulated clock over memory links; `softsmart rig virtual`
//! runs it on CLOCK_MONOTONIC over UDP.
//!
//! The plant is integrated by ROS3 (SPEC §7; [`PlantParams::ros3_step_estimated`]) in the node's steps to the
//! input horizon; the state at a frame or a report instant inside a step is the step's cubic Hermite interpolant
//! (θ with θ̇, p with ṗ: fourth order, above the integrator's second). A step is halved while its local error
//! estimate is above tolerance, or while a contact begins or ends within it; obstacles that can be crushed are
//! checked at every step.

use softsmart_nodes::{Link, Nanos, Sender, drain};
use softsmart_noise::Noise;
use softsmart_wire::{Kind, Message, Receiver};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::obstacle::{Obstacle, ObstacleSpec};
use crate::plant::{Bend, Hysteresis, Inputs, PlantParams, Regulator, State};
pub use crate::rig_node::{Integration, RigNode, RigPlant};
use crate::stepping::{MIN_STEP, TOL_THETA, TOL_THETA_DOT, unresolved};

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

/// The planar plant's side of the virtual rig ([`RigPlant`]): the plant, its bend and obstacles, the hysteresis's
/// state, and the truth at the last report.
pub struct Planar {
    plant: PlantParams,
    bend: Bend,
    obstacles: Vec<Obstacle>,
    /// Whether an obstacle moves (`final_contact_angle`): its surface can meet a tip that stands still.
    moving: bool,
    /// The hysteresis's state (a model of that class): from the initial state, taken as a rest.
    hysteresis: Hysteresis,
    /// The state at the last pressure report (the truth the trace reads).
    reported: State,
    contact_force: f64,
    contact_torque: f64,
    /// When an obstacle was crushed (s from the origin).
    crushed_at: Option<f64>,
}

/// The virtual rig of the planar arm.
pub type VirtualRig<C, P> = RigNode<Planar, C, P>;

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
        let bend = plant.bend();
        // The hysteresis's state makes the initial state a rest (a plant of that class).
        let m = bend.map;
        let hysteresis =
            plant.hysteresis_at_rest(initial.theta, m[0] * initial.p[0] + m[1] * initial.p[1] + m[2] * initial.p[2]);
        let mut side = Planar {
            obstacles: obstacles.iter().map(|o| Obstacle::new(*o, &plant.model, plant.psi)).collect(),
            bend,
            plant,
            moving: obstacles.iter().any(|o| o.final_contact_angle.is_some()),
            hysteresis,
            reported: initial,
            contact_force: 0.0,
            contact_torque: 0.0,
            crushed_at: None,
        };
        (side.contact_force, side.contact_torque) = side.contact_at(initial.p, &initial, 0.0);
        RigNode::with_plant(
            side,
            initial,
            obstacles.iter().map(|o| (o.appear_at, o.remove_at)),
            capture,
            timing.report_period,
            timing.max_step,
            origin,
            seed,
            pose_link,
            regulator_link,
            key,
        )
    }

    /// The plant's truth at the last pressure report (the control ticks).
    pub fn truth(&self) -> Truth {
        let s = &self.plant;
        Truth { state: s.reported, contact_force: s.contact_force, contact_torque: s.contact_torque }
    }

    /// The plant's θ (rad) at the last pressure report.
    pub fn theta(&self) -> f64 {
        self.plant.reported.theta
    }

    /// When an obstacle was crushed (s from the origin).
    pub fn crushed_at(&self) -> Option<f64> {
        self.plant.crushed_at
    }
}

impl Planar {
    /// The contact force (N) and torque (N·m) at a state, under the set point `command`.
    fn contact_at(&self, command: [f64; 3], state: &State, t: f64) -> (f64, f64) {
        if self.obstacles.is_empty() {
            return (0.0, 0.0);
        }
        let inp = Inputs {
            command,
            obstacles: &self.obstacles,
            t,
            bend: &self.bend,
            pressure_rate: None,
            hysteresis: self.hysteresis,
        };
        self.plant.contact(state, &inp)
    }
}

impl RigPlant for Planar {
    type State = State;
    /// The θ noise and the ψ measured.
    type Draw = (f64, f64);
    /// θ measured.
    type Measured = f64;

    #[inline]
    fn regulator(&self) -> &Regulator {
        &self.plant.regulator
    }

    #[inline]
    fn draw(&self, c: &CaptureParams, noise: &mut Noise) -> (f64, f64) {
        let theta_noise = c.theta_noise * noise.normal();
        (theta_noise, self.plant.psi + c.psi_noise * noise.normal())
    }

    #[inline]
    fn measure(&self, state: &State, draw: &(f64, f64)) -> f64 {
        state.theta + draw.0
    }

    #[inline]
    fn pose(&self, measured: Option<f64>, draw: &(f64, f64)) -> (f64, f64) {
        (measured.unwrap_or(f64::NAN), draw.1)
    }

    #[inline]
    fn pressures(state: &State) -> [f64; 3] {
        state.p
    }

    #[inline]
    fn sample(&self, it: &Integration<State>, at: Nanos) -> State {
        let Some((i, y0, y1, command)) = it.interpolant(at) else {
            return it.state;
        };
        let p = i.pressures(&self.plant.regulator, command, y0.p, y1.p);
        let (a, b) = ([y0.theta, y0.theta_dot], [y1.theta, y1.theta_dot]);
        State { theta: i.value(a, b), theta_dot: i.rate(a, b), p }
    }

    /// One ROS3 step ([`PlantParams::ros3_step_estimated`]).
    fn step(&mut self, it: &mut Integration<State>, to: Nanos) -> bool {
        let (t0, t1) = (it.rel(it.t_int), it.rel(to));
        let h = t1 - t0;
        let plant = &self.plant;
        let crushable = self.obstacles.iter().any(|o| o.spec.crush_force.is_some() && o.crushed_at.is_none());
        let inp = Inputs {
            command: it.applied,
            obstacles: &self.obstacles,
            t: t0 + 0.5 * h,
            bend: &self.bend,
            pressure_rate: None,
            hysteresis: self.hysteresis,
        };
        let (next, e0, err) = plant.ros3_step_estimated(&it.state, h, &inp);
        let norm = (err[0] / TOL_THETA).abs().max((err[1] / TOL_THETA_DOT).abs());
        // A contact that begins or ends within the step is a kink of the right-hand side, and the error estimate
        // cannot see it when the stages sit on one side (a 5-ms step into a 3·10⁶-N/m plate ended 5·10⁻⁵ rad
        // deep, 13.7 N, with its estimate at 3·10⁻⁴ of the tolerance). Such a step is halved, down to the
        // shortest, unless the contact's torque over it is below the rate tolerance (|τ_c|·h/M ≤ 1e-4 rad/s).
        // The tip cannot reach or leave a surface that stands still within the step when its distance to the nearest
        // (its clearance, or its depth inside) exceeds twice its largest motion: |J_tip| = √(4h² + l²) ≤ L + 2|r_s| times
        // the bend's motion, bounded by |Δθ| + |θ̇|·h + ½|θ̈|·h² at the start. Then the end's contact is not needed.
        let s0 = &it.state;
        let motion = (next.theta - s0.theta).abs() + h * (s0.theta_dot.abs() + 0.5 * h * e0.acceleration.abs());
        let lever = plant.model.geometry.length + 2.0 * self.bend.r_s(s0.theta).abs();
        let near = self.moving || e0.clearance <= 2.0 * lever * motion;
        if near && to - it.t_int > MIN_STEP {
            let (f1, tau1) = plant.contact(&next, &inp);
            let tau = if f1 > 0.0 { tau1 } else { e0.contact_torque };
            if (e0.force > 0.0) != (f1 > 0.0) && tau.abs() * h / e0.inertia > TOL_THETA_DOT {
                it.h_hint = (to - it.t_int) / 2;
                return false;
            }
        }
        if !it.control(norm, to) {
            return false;
        }
        // Above the tolerance at the shortest step: the trial stops with the error rather than go on with a state
        // the error control could not vouch for (a contact far stiffer than the shortest step resolves).
        if unresolved(norm, to - it.t_int) {
            let min_step_us = MIN_STEP as f64 / 1e3;
            it.error = Some(SimError::Unresolved { t: t1, norm, min_step_us, theta: it.state.theta });
            return true;
        }
        it.accept(next, to);
        self.hysteresis.follow(next.theta, plant.model.terms.play);
        if !(next.theta.is_finite() && next.theta_dot.is_finite()) {
            it.error = Some(SimError::Diverged { t: t1, theta: next.theta, theta_dot: next.theta_dot });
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

    #[inline]
    fn report(&mut self, it: &Integration<State>, state: State, t: f64) -> f64 {
        self.reported = state;
        (self.contact_force, self.contact_torque) = self.contact_at(it.applied, &state, t);
        self.contact_force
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
