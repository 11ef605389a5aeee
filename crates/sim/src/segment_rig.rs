//! The 2-DOF virtual rig (issue 13, items 4–5): the segment plant, its three regulators, obstacles anywhere and
//! the motion capture, as one node behind the rig's own protocol: the planar rig's node ([`RigNode`]), with the
//! segment's side ([`Segment`]).
//!
//! The plant is integrated by ROS3 ([`SegmentPlant::ros3_step_estimated`]) in the node's steps to the input
//! horizon, halved while the local error estimate is above the planar rig's tolerances (on |q| and |q̇|), and cut
//! at the edges of the vertices' rounding. A frame measures q with independent Gaussian noise of
//! `capture.theta_noise` on each component and is sent as the pose (θ, ψ) of the planar convention, θ = −|q|
//! (what `softsmart_model::bend_from_positions` gives for the top plate there).

use softsmart_nodes::{Link, Nanos, secs};
use softsmart_noise::Noise;

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::plant::Regulator;
use crate::rig_node::{Integration, RigNode, RigPlant};
use crate::segment_plant::{SegmentInputs, SegmentObstacle, SegmentObstacleSpec, SegmentPlant, SegmentState};
use crate::stepping::{MIN_STEP, TOL_THETA, TOL_THETA_DOT, unresolved};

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

/// The 2-DOF segment's side of the virtual rig ([`RigPlant`]): the plant, its obstacles, the located edges of the
/// vertices' rounding, the steps above tolerance, and the truth at the last report.
pub struct Segment {
    plant: SegmentPlant,
    obstacles: Vec<SegmentObstacle>,
    truth: SegmentTruth,
    /// Steps accepted above the error control's tolerance at its shortest step: a wall too stiff for that step,
    /// or the cone's straight pose (`offset.straight_rounding = 0`: the offset's Coriolis terms grow as 1/|q|,
    /// `softsmart_model::segment_dynamics`). The jumps at the edges of the vertices' rounding are located instead
    /// (`Segment::edge_crossing`).
    unresolved: u64,
    /// The first of them.
    first_unresolved: Option<UnresolvedStep>,
    /// Where the next step ends, just past the edge of a vertex's rounding ([`Self::edge_crossing`]).
    edge_end: Option<Nanos>,
}

/// The 2-DOF virtual rig node.
pub type SegmentRig<C, P> = RigNode<Segment, C, P>;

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
        let mut side = Segment {
            obstacles: obstacles.iter().map(|o| SegmentObstacle::new(*o, &plant.model)).collect(),
            plant,
            truth: SegmentTruth::default(),
            unresolved: 0,
            first_unresolved: None,
            edge_end: None,
        };
        side.truth = side.truth_of(initial.p, initial, 0.0);
        RigNode::with_plant(
            side,
            initial,
            obstacles.iter().map(|o| (o.appear_at, o.remove_at)),
            capture,
            report_period,
            max_step,
            origin,
            seed,
            pose_link,
            regulator_link,
            key,
        )
    }

    /// The plant's truth at the last pressure report.
    pub fn truth(&self) -> SegmentTruth {
        self.plant.truth
    }

    /// The steps accepted above the error control's tolerance at its shortest step, and where the first began.
    pub fn unresolved(&self) -> (u64, Option<UnresolvedStep>) {
        (self.plant.unresolved, self.plant.first_unresolved)
    }
}

impl Segment {
    fn inputs(&self, command: [f64; 3], t: f64) -> SegmentInputs<'_> {
        SegmentInputs { command, obstacles: &self.obstacles, t, pressure_rate: None }
    }

    fn truth_of(&self, command: [f64; 3], state: SegmentState, t: f64) -> SegmentTruth {
        let (contact_force, contact_tau) = self.plant.contact(&state, &self.inputs(command, t));
        SegmentTruth { state, contact_force, contact_tau }
    }

    /// Where the step from `t_int` to `to` (giving `next`) should end instead, if it crosses the edge of a vertex's
    /// rounding: the first instant, to [`EDGE_LOCATION`], at which a step from `t_int` ends past it (bisected on
    /// the step's length, about 17 ROS3 steps from 10 ms), when that is more than `EDGE_LOCATION` before `to`. The
    /// next step ends there, however short ([`Self::edge_end`]). A sharp vertex is left to the error control: the
    /// arm can slide along it (Filippov's motion, `segment_plant` tests), crossing it at every step.
    fn edge_crossing(
        &self,
        it: &Integration<SegmentState>,
        to: Nanos,
        next: &SegmentState,
        inp: &SegmentInputs,
    ) -> Option<Nanos> {
        let offset = &self.plant.model.offset;
        if offset.vertex_rounding == 0.0 || to - it.t_int <= EDGE_LOCATION {
            return None;
        }
        let piece = |q: [f64; 2]| offset.piece(q[1].atan2(q[0]));
        let start = piece(it.state.q);
        if piece(next.q) == start {
            return None;
        }
        let (mut before, mut past) = (it.t_int, to);
        while past - before > EDGE_LOCATION {
            let mid = before + (past - before) / 2;
            let (at, _) = self.plant.ros3_step_estimated(&it.state, secs(mid - it.t_int), inp);
            if piece(at.q) == start { before = mid } else { past = mid }
        }
        (to - past > EDGE_LOCATION).then_some(past)
    }
}

impl RigPlant for Segment {
    type State = SegmentState;
    /// The noise of q's two components.
    type Draw = [f64; 2];
    /// q measured.
    type Measured = [f64; 2];

    #[inline]
    fn regulator(&self) -> &Regulator {
        &self.plant.regulator
    }

    #[inline]
    fn draw(&self, c: &CaptureParams, noise: &mut Noise) -> [f64; 2] {
        [0, 1].map(|_| c.theta_noise * noise.normal())
    }

    #[inline]
    fn measure(&self, state: &SegmentState, draw: &[f64; 2]) -> [f64; 2] {
        [state.q[0] + draw[0], state.q[1] + draw[1]]
    }

    /// The pose of the planar convention: θ = −|q|, ψ its direction.
    #[inline]
    fn pose(&self, measured: Option<[f64; 2]>, _: &[f64; 2]) -> (f64, f64) {
        let q = measured.unwrap_or([f64::NAN; 2]);
        let theta = q[0].hypot(q[1]);
        let psi = if theta > 0.0 { q[1].atan2(q[0]) } else { 0.0 };
        (-theta, psi)
    }

    #[inline]
    fn pressures(state: &SegmentState) -> [f64; 3] {
        state.p
    }

    /// q with q̇, p with ṗ, as the planar rig's.
    #[inline]
    fn sample(&self, it: &Integration<SegmentState>, at: Nanos) -> SegmentState {
        let Some((i, y0, y1, command)) = it.interpolant(at) else {
            return it.state;
        };
        let ends = |k: usize| ([y0.q[k], y0.q_dot[k]], [y1.q[k], y1.q_dot[k]]);
        SegmentState {
            q: core::array::from_fn(|k| i.value(ends(k).0, ends(k).1)),
            q_dot: core::array::from_fn(|k| i.rate(ends(k).0, ends(k).1)),
            p: i.pressures(&self.plant.regulator, command, y0.p, y1.p),
        }
    }

    /// An edge of a vertex's rounding located ahead ends the step as an obstacle event does.
    #[inline]
    fn next_event(&mut self, t_int: Nanos, obstacle_event: Option<Nanos>) -> Option<Nanos> {
        self.edge_end = self.edge_end.filter(|&e| e > t_int);
        obstacle_event.into_iter().chain(self.edge_end).min()
    }

    /// One ROS3 step ([`SegmentPlant::ros3_step_estimated`]), halved while its local error estimate is above the
    /// planar rig's tolerances (on |q| and |q̇|).
    fn step(&mut self, it: &mut Integration<SegmentState>, to: Nanos) -> bool {
        let (t0, t1) = (it.rel(it.t_int), it.rel(to));
        let inp = self.inputs(it.applied, 0.5 * (t0 + t1));
        let (next, err) = self.plant.ros3_step_estimated(&it.state, t1 - t0, &inp);
        let norm = (err[0] / TOL_THETA).max(err[1] / TOL_THETA_DOT);
        // A contact beginning or ending within the step: halved as the planar rig's (`Planar::step`) until
        // the contact's acceleration over it, |M⁻¹·τ_c|·h, is below the rate tolerance.
        if !self.obstacles.is_empty() && to - it.t_int > MIN_STEP {
            let (f0, tau0) = self.plant.contact(&it.state, &inp);
            let (f1, tau1) = self.plant.contact(&next, &inp);
            if (f0 > 0.0) != (f1 > 0.0) {
                let tau = if f1 > 0.0 { tau1 } else { tau0 };
                let minv = self.plant.model.segment_dynamics(it.state.q, it.state.q_dot).inertia_inverse;
                let a = softsmart_model::segment_dynamics::mul2(&minv, tau);
                if a[0].hypot(a[1]) * (t1 - t0) > TOL_THETA_DOT {
                    it.h_hint = (to - it.t_int) / 2;
                    return false;
                }
            }
        }
        // The edge of a vertex's rounding within the step, where r″ and with it C jump (the rounding is C¹): the
        // error estimate sees such a jump only when the step's second stage lands past it, and no step shrinks
        // it. The step is cut to end just past the edge (`EDGE_LOCATION`), both its stages before it, and the next
        // begins on the edge's other side (with W's differences on that side, `SegmentPlant::jacobian`). A step
        // across more than one edge (near the straight pose ψ can sweep past several) is cut at one of them.
        if let Some(end) = self.edge_crossing(it, to, &next, &inp) {
            self.edge_end = Some(end);
            return false;
        }
        if !it.control(norm, to) {
            return false;
        }
        if unresolved(norm, to - it.t_int) {
            let (q, q_dot) = (it.state.q, it.state.q_dot);
            self.first_unresolved.get_or_insert(UnresolvedStep {
                t_s: t0,
                bend_rad: q[0].hypot(q[1]),
                direction_rad: q[1].atan2(q[0]),
                speed_rad_s: q_dot[0].hypot(q_dot[1]),
            });
            self.unresolved += 1;
        }
        if !next.is_finite() {
            let theta = it.state.q[0].hypot(it.state.q[1]);
            it.error = Some(SimError::Diverged { t: t1, theta, theta_dot: f64::NAN });
            return true;
        }
        it.accept(next, to);
        true
    }

    #[inline]
    fn report(&mut self, it: &Integration<SegmentState>, state: SegmentState, t: f64) -> f64 {
        self.truth = self.truth_of(it.applied, state, t);
        self.truth.contact_force
    }
}
