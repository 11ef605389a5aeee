//! The 2-DOF plant (issue 13, item 4): the segment of `softsmart_model::segment_dynamics` with the plant's own
//! speed-dependent damping, the three regulators and chambers, and obstacles anywhere in space (planes with any
//! normal, spheres), with W from central differences of the acceleration in (q, q̇) and the exact ∂q̈/∂p: the rig
//! integrates it by ROS3 (Sandu et al. 1997: order 3, L-stable, with an embedded error estimate), identification
//! by ROS2 (Verwer et al. 1999: order 2 for any W, L-stable) with W taken once a sample.
//!
//! M(q)q̈ + C(q,q̇)q̇ + G(q) + k·q + d(|q̇|)·q̇ = α·A·p + Jᵀ·Σ f_c, ṗ_i = (c_i − p_i)/τ_i (τ_fill or τ_vent).
//! A contact at the top-plate centre p_top pushes along the obstacle's normal n with the planar obstacles'
//! Hunt–Crossley force k·δ^e·(1 + c·δ̇) ≥ 0 (`crate::obstacle`).

use serde::{Deserialize, Serialize};
use softsmart_model::segment_dynamics::mul2;
use softsmart_model::{Model, SegmentKinematics, SegmentPose, pressure_force};

use crate::error::{SimError, check};
use crate::plant::Regulator;

/// The 2-DOF plant's true parameters (the planar plant's, without its fixed bending plane).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentPlant {
    /// Geometry, k, d, α and the offset convention of the real segment (SPEC §1–2); constant terms only.
    pub model: Model,
    /// Damping at high bending rates (N·m·s/rad), as the planar plant's.
    pub fast_damping: f64,
    /// Rate |q̇| at which the damping has fallen halfway from d to `fast_damping` (rad/s).
    pub damping_knee: f64,
    /// Regulators and chambers (all three alike).
    pub regulator: Regulator,
}

impl Default for SegmentPlant {
    fn default() -> Self {
        let p = crate::PlantParams::default();
        Self { model: p.model, fast_damping: p.fast_damping, damping_knee: p.damping_knee, regulator: p.regulator }
    }
}

/// The 2-DOF state: q (rad), q̇ (rad/s), chamber pressures (MPa).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentState {
    /// q = (θx, θy) (rad).
    pub q: [f64; 2],
    /// q̇ (rad/s).
    pub q_dot: [f64; 2],
    /// p1, p2, p3 (MPa).
    pub p: [f64; 3],
}

impl SegmentState {
    fn to_array(self) -> [f64; 7] {
        [self.q[0], self.q[1], self.q_dot[0], self.q_dot[1], self.p[0], self.p[1], self.p[2]]
    }
    fn from_array(y: [f64; 7]) -> Self {
        Self { q: [y[0], y[1]], q_dot: [y[2], y[3]], p: [y[4], y[5], y[6]] }
    }
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// An obstacle's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentShape {
    /// A plane through the touching point, its normal pointing into free space.
    Plane,
    /// A sphere touching the tip at the touching point.
    Sphere,
}

/// An obstacle as a scenario writes it: placed where the top plate touches it, the tip at bend `at`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentObstacleSpec {
    /// Plane or sphere.
    pub shape: SegmentShape,
    /// q = (θx, θy) (rad) at which the top-plate centre touches the surface.
    pub at: [f64; 2],
    /// The surface's normal there, into free space (normalised on load); default: horizontal, from the touching
    /// point back toward the base axis (a wall across the bending direction).
    #[serde(default)]
    pub normal: Option<[f64; 3]>,
    /// Sphere radius (m).
    #[serde(default)]
    pub radius: Option<f64>,
    /// Contact stiffness k (N/m^e).
    pub stiffness: f64,
    /// Exponent e of the penetration (1: plate, 1.5: Hertzian sphere).
    #[serde(default = "one")]
    pub exponent: f64,
    /// Hunt–Crossley damping c (s/m).
    #[serde(default)]
    pub damping: f64,
    /// Appears at (s).
    #[serde(default)]
    pub appear_at: f64,
    /// Removed at (s); never if absent.
    #[serde(default)]
    pub remove_at: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// An obstacle placed in space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentObstacle {
    /// As written.
    pub spec: SegmentObstacleSpec,
    /// A point of the plane, or the sphere's centre (m).
    pub point: [f64; 3],
    /// The plane's unit normal (m/m).
    pub normal: [f64; 3],
}

/// One contact: the force's size (N), its generalised force Jᵀ·f (N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentContact {
    /// |f| (N).
    pub force: f64,
    /// Jᵀ·f (N·m).
    pub tau: [f64; 2],
}

impl SegmentObstacleSpec {
    /// Checks the fields; `i` is the obstacle's index for the message.
    pub fn validate(&self, i: usize) -> Result<(), SimError> {
        let f = |name: &str| format!("obstacles[{i}].{name}");
        for (c, v) in self.at.iter().enumerate() {
            check(&f(&format!("at[{c}]")), *v, v.abs() < 2.5, "a bend component within (-2.5, 2.5) rad")?;
        }
        check(&f("at"), self.at[0].hypot(self.at[1]), self.at[0].hypot(self.at[1]) > 1e-3, "a bend |at| > 1e-3 rad")?;
        crate::obstacle::check_radius(&f, self.shape == SegmentShape::Sphere, self.radius)?;
        if let Some(n) = self.normal {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            check(&f("normal"), len, len > 1e-9, "a nonzero normal vector")?;
        }
        crate::obstacle::check_contact_law(
            &f,
            self.stiffness,
            self.exponent,
            self.damping,
            self.appear_at,
            self.remove_at,
        )
    }
}

impl SegmentObstacle {
    /// Places `spec` for the segment of `model`.
    pub fn new(spec: SegmentObstacleSpec, model: &Model) -> Self {
        let kin = SegmentKinematics::new(&model.geometry, &model.offset, spec.at);
        let d = kin.polar.d;
        let n = spec.normal.unwrap_or([-d[0], -d[1], 0.0]);
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        let normal = n.map(|v| v / len);
        let point = match spec.shape {
            SegmentShape::Plane => kin.top,
            SegmentShape::Sphere => {
                let r = spec.radius.unwrap_or(0.0);
                core::array::from_fn(|i| kin.top[i] - r * normal[i])
            }
        };
        Self { spec, point, normal }
    }

    /// Whether it is there at `t` (s).
    #[inline]
    pub fn present(&self, t: f64) -> bool {
        t >= self.spec.appear_at && self.spec.remove_at.is_none_or(|r| t < r)
    }

    /// The contact with the top plate at `top` moving at `velocity` (m, m/s), its Jacobian `jacobian`.
    pub fn contact(&self, t: f64, top: [f64; 3], velocity: [f64; 3], jacobian: &[[f64; 2]; 3]) -> SegmentContact {
        if !self.present(t) {
            return SegmentContact::default();
        }
        let rel: [f64; 3] = core::array::from_fn(|i| top[i] - self.point[i]);
        let (n, delta) = match self.spec.shape {
            SegmentShape::Plane => {
                (self.normal, -(rel[0] * self.normal[0] + rel[1] * self.normal[1] + rel[2] * self.normal[2]))
            }
            SegmentShape::Sphere => {
                let dist = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt().max(1e-12);
                (rel.map(|v| v / dist), self.spec.radius.unwrap_or(0.0) - dist)
            }
        };
        if delta <= 0.0 {
            return SegmentContact::default();
        }
        let delta_dot = -(velocity[0] * n[0] + velocity[1] * n[1] + velocity[2] * n[2]);
        let force = self.spec.stiffness * delta.powf(self.spec.exponent) * (1.0 + self.spec.damping * delta_dot);
        if force <= 0.0 {
            return SegmentContact::default();
        }
        let tau = core::array::from_fn(|c| force * (0..3).map(|i| jacobian[i][c] * n[i]).sum::<f64>());
        SegmentContact { force, tau }
    }
}

/// The right-hand side's inputs besides the state.
#[derive(Debug, Clone, Copy)]
pub struct SegmentInputs<'a> {
    /// Regulator set points (MPa), clamped.
    pub command: [f64; 3],
    /// The obstacles.
    pub obstacles: &'a [SegmentObstacle],
    /// Time (s), for obstacle presence (constant within a step).
    pub t: f64,
    /// Chamber pressures prescribed as ramps (MPa/s) instead of following the regulators: identification drives
    /// the segment with measured pressures, linear between samples. `None`: the regulators of `command`.
    pub pressure_rate: Option<[f64; 3]>,
}

/// q̈ and the contacts at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentEvaluation {
    /// q̈ (rad/s²).
    pub acceleration: [f64; 2],
    /// Σ |f_c| (N).
    pub force: f64,
    /// Σ Jᵀ·f_c (N·m).
    pub contact_tau: [f64; 2],
}

/// The Jacobian W of the right-hand side in (q, q̇, p) ([`SegmentPlant::jacobian`]).
#[derive(Debug, Clone, Copy)]
struct SegmentJacobian {
    /// The (q, q̇) block: [0, I; ∂q̈/∂q, ∂q̈/∂q̇].
    w4: nalgebra::Matrix4<f64>,
    /// ∂q̈/∂p_i = α·M⁻¹·a_i (rad/s² per MPa).
    b: [[f64; 2]; 3],
    /// ∂ṗ_i/∂p_i (1/s).
    lam: [f64; 3],
}

/// I − γh·W factored for the stages' solves.
struct Factored {
    gh: f64,
    lu: nalgebra::LU<f64, nalgebra::U4, nalgebra::U4>,
    b: [[f64; 2]; 3],
    lam: [f64; 3],
}

impl SegmentJacobian {
    fn factor(&self, gh: f64) -> Factored {
        let lu = (nalgebra::Matrix4::<f64>::identity() - self.w4 * gh).lu();
        Factored { gh, lu, b: self.b, lam: self.lam }
    }
}

impl Factored {
    /// Solves (I − γh·W)·x = rhs: the diagonal pressure rows eliminated, then the 4×4 (q, q̇) block by LU.
    fn solve(&self, rhs: &[f64; 7]) -> [f64; 7] {
        let gh = self.gh;
        let mut x = [0.0; 7];
        let mut r = nalgebra::Vector4::new(rhs[0], rhs[1], rhs[2], rhs[3]);
        for i in 0..3 {
            x[4 + i] = rhs[4 + i] / (1.0 - gh * self.lam[i]);
            r[2] += gh * self.b[i][0] * x[4 + i];
            r[3] += gh * self.b[i][1] * x[4 + i];
        }
        let sol = self.lu.solve(&r).unwrap_or(r);
        x[..4].copy_from_slice(sol.as_slice());
        x
    }
}

impl SegmentPlant {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.model.validate().map_err(SimError::PlantModel)?;
        if !self.model.terms.is_constant() {
            return Err(SimError::Scenario {
                file: String::new(),
                message: "plant.model.terms: the 2-DOF segment models the paper's constant k, d and alpha only; \
                          expected every term at 0"
                    .into(),
            });
        }
        let d = crate::PlantParams {
            model: self.model,
            fast_damping: self.fast_damping,
            damping_knee: self.damping_knee,
            regulator: self.regulator,
            ..crate::PlantParams::default()
        };
        d.validate()
    }

    /// d(|q̇|) (N·m·s/rad), the planar plant's speed-dependent damping at |θ̇| = |q̇|.
    #[inline]
    pub fn damping(&self, speed: f64) -> f64 {
        crate::plant::speed_damping(self.model.identified.d, self.fast_damping, self.damping_knee, speed)
    }

    /// q̈ and the contacts at state `s`.
    pub fn evaluate(&self, s: &SegmentState, inp: &SegmentInputs) -> SegmentEvaluation {
        self.evaluate_at(&self.pose(s.q), s, inp)
    }

    /// The q-only part of the model at q.
    #[inline]
    fn pose(&self, q: [f64; 2]) -> SegmentPose {
        SegmentPose::new(&self.model.geometry, &self.model.offset, q)
    }

    /// [`Self::evaluate`] with the q-only part `pose` evaluated at `s.q`.
    #[inline]
    fn evaluate_at(&self, pose: &SegmentPose, s: &SegmentState, inp: &SegmentInputs) -> SegmentEvaluation {
        let speed = s.q_dot[0].hypot(s.q_dot[1]);
        let dy = self.model.segment_dynamics_at(pose, s.q_dot, self.damping(speed));
        let (force, contact_tau) = self.contacts(&dy.terms.kinematics, s.q_dot, inp);
        let a = self.model.identified.alpha;
        let pf = pressure_force(s.p);
        let extra = mul2(&dy.inertia_inverse, [a * pf[0] + contact_tau[0], a * pf[1] + contact_tau[1]]);
        SegmentEvaluation { acceleration: [dy.f[0] + extra[0], dy.f[1] + extra[1]], force, contact_tau }
    }

    /// The contacts' total force (N) and generalised force (N·m) at state `s`.
    pub fn contact(&self, s: &SegmentState, inp: &SegmentInputs) -> (f64, [f64; 2]) {
        if inp.obstacles.is_empty() {
            return (0.0, [0.0; 2]);
        }
        let kin = SegmentKinematics::new(&self.model.geometry, &self.model.offset, s.q);
        self.contacts(&kin, s.q_dot, inp)
    }

    fn contacts(&self, kin: &SegmentKinematics, q_dot: [f64; 2], inp: &SegmentInputs) -> (f64, [f64; 2]) {
        let (mut force, mut tau) = (0.0, [0.0; 2]);
        if inp.obstacles.is_empty() {
            return (force, tau);
        }
        let j = &kin.jacobian;
        let v: [f64; 3] = core::array::from_fn(|i| j[i][0] * q_dot[0] + j[i][1] * q_dot[1]);
        for o in inp.obstacles {
            let c = o.contact(inp.t, kin.top, v, j);
            force += c.force;
            tau[0] += c.tau[0];
            tau[1] += c.tau[1];
        }
        (force, tau)
    }

    #[inline]
    fn tau_p(&self, c: f64, p: f64) -> f64 {
        if c > p { self.regulator.tau_fill } else { self.regulator.tau_vent }
    }

    fn derivative(&self, y: &[f64; 7], inp: &SegmentInputs) -> [f64; 7] {
        self.derivative_at(&self.pose([y[0], y[1]]), y, inp)
    }

    /// [`Self::derivative`] with the q-only part `pose` evaluated at y's q.
    fn derivative_at(&self, pose: &SegmentPose, y: &[f64; 7], inp: &SegmentInputs) -> [f64; 7] {
        let s = SegmentState::from_array(*y);
        let a = self.evaluate_at(pose, &s, inp).acceleration;
        let mut out = [y[2], y[3], a[0], a[1], 0.0, 0.0, 0.0];
        for i in 0..3 {
            out[4 + i] = match inp.pressure_rate {
                Some(r) => r[i],
                None => (inp.command[i] - s.p[i]) / self.tau_p(inp.command[i], s.p[i]),
            };
        }
        out
    }

    /// W at `s`, with the q-only part of the model there: ∂q̈/∂(q, q̇) by central differences (steps 1e-7 rad,
    /// 1e-6 rad/s; truncation and round-off near 1e-9 relative, exact for the steppers' orders), ∂q̈/∂p = α·M⁻¹·A
    /// exact, the pressure rows −1/τ_i (0 for prescribed pressure ramps).
    fn jacobian(&self, s: &SegmentState, inp: &SegmentInputs) -> (SegmentPose, SegmentJacobian) {
        let y = s.to_array();
        // The columns in q̇ and the first stage evaluate at s's q: they share its q-only part.
        let at_s = self.pose(s.q);
        let mut w4 = nalgebra::Matrix4::<f64>::zeros();
        w4[(0, 2)] = 1.0;
        w4[(1, 3)] = 1.0;
        // A difference in q across the edge of a vertex's rounding would take the jump of r″ for a slope: there the
        // difference is one-sided, on s's side. At a sharp vertex the central difference is kept: the arm can
        // slide along it (`tests::the_rest_pose_balances`), and a one-sided W would push it off.
        let offset = &self.model.offset;
        let piece = |y: &[f64; 7]| if offset.vertex_rounding > 0.0 { offset.piece(y[1].atan2(y[0])) } else { 0 };
        let here = piece(&y);
        for (col, step) in [(0usize, 1e-7), (1, 1e-7), (2, 1e-6), (3, 1e-6)] {
            let (mut yp, mut ym) = (y, y);
            yp[col] += step;
            ym[col] -= step;
            let (ap, am, span) = if col < 2 {
                match (piece(&yp) == here, piece(&ym) == here) {
                    (false, true) => (self.derivative(&y, inp), self.derivative(&ym, inp), step),
                    (true, false) => (self.derivative(&yp, inp), self.derivative(&y, inp), step),
                    _ => (self.derivative(&yp, inp), self.derivative(&ym, inp), 2.0 * step),
                }
            } else {
                (self.derivative_at(&at_s, &yp, inp), self.derivative_at(&at_s, &ym, inp), 2.0 * step)
            };
            w4[(2, col)] = (ap[2] - am[2]) / span;
            w4[(3, col)] = (ap[3] - am[3]) / span;
        }
        let minv = softsmart_model::segment_dynamics::inverse2(&at_s.inertia);
        let alpha = self.model.identified.alpha;
        let b =
            softsmart_model::segment_allocation::CHAMBER_DIRECTIONS.map(|a| mul2(&minv, [alpha * a[0], alpha * a[1]]));
        let lam = core::array::from_fn(|i| match inp.pressure_rate {
            Some(_) => 0.0,
            None => -1.0 / self.tau_p(inp.command[i], s.p[i]),
        });
        (at_s, SegmentJacobian { w4, b, lam })
    }

    /// One ROS2 step of `h` (s): (I − γhW)k₁ = F(y); (I − γhW)k₂ = F(y + hk₁) − 2k₁; y⁺ = y + h(3k₁ + k₂)/2,
    /// γ = 1 + 1/√2. W: ∂q̈/∂(q, q̇) by central differences (steps 1e-7 rad, 1e-6 rad/s), ∂q̈/∂p = α·M⁻¹·A exact,
    /// the pressure rows −1/τ_i. The pressure rows are eliminated, then a 4×4 LU solve.
    pub fn ros2_step(&self, s: &SegmentState, h: f64, inp: &SegmentInputs) -> SegmentState {
        self.ros2_steps(s, h, 1, inp)
    }

    /// `n` ROS2 steps of `h` (s) with W taken once, at `s` ([`Self::ros2_step`]'s W). ROS2 is a W-method, of
    /// order 2 whatever W is; over a short span (identification takes ten 1-ms steps a 10-ms sample) the frozen W
    /// costs two evaluations a step instead of ten, within a few µrad of W at every step
    /// (`tests::ros2_with_a_frozen_w_keeps_the_order`).
    pub fn ros2_steps(&self, s: &SegmentState, h: f64, n: usize, inp: &SegmentInputs) -> SegmentState {
        const GAMMA: f64 = 1.0 + core::f64::consts::FRAC_1_SQRT_2;
        let (at_s, w) = self.jacobian(s, inp);
        let g = w.factor(GAMMA * h);
        let mut y = s.to_array();
        for i in 0..n {
            let f0 = if i == 0 { self.derivative_at(&at_s, &y, inp) } else { self.derivative(&y, inp) };
            let k1 = g.solve(&f0);
            let y1: [f64; 7] = core::array::from_fn(|i| y[i] + h * k1[i]);
            let f1 = self.derivative(&y1, inp);
            let k2 = g.solve(&core::array::from_fn(|i| f1[i] - 2.0 * k1[i]));
            y = core::array::from_fn(|i| y[i] + h * (1.5 * k1[i] + 0.5 * k2[i]));
        }
        SegmentState::from_array(y)
    }

    /// One ROS3 step of `h` (s), the 2-DOF rig's stepper, as the planar plant's (SPEC §7,
    /// `PlantParams::ros3_step_estimated`: Sandu et al. 1997, order 3, L-stable, two right-hand sides a step) with
    /// [`Self::ros2_step`]'s W; with the embedded second-order solution's difference as the local error estimate,
    /// its Euclidean norms in q (rad) and q̇ (rad/s).
    pub fn ros3_step_estimated(&self, s: &SegmentState, h: f64, inp: &SegmentInputs) -> (SegmentState, [f64; 2]) {
        use crate::stepping::ros3::{C21, C31, C32, E, GAMMA, M};
        let (at_s, w) = self.jacobian(s, inp);
        let gh = GAMMA * h;
        let g = w.factor(gh);
        let y = s.to_array();
        let f0 = self.derivative_at(&at_s, &y, inp);
        let k1 = g.solve(&f0.map(|v| gh * v));
        let f2 = self.derivative(&core::array::from_fn(|i| y[i] + k1[i]), inp);
        let k2 = g.solve(&core::array::from_fn(|i| gh * (f2[i] + C21 * k1[i] / h)));
        let k3 = g.solve(&core::array::from_fn(|i| gh * (f2[i] + (C31 * k1[i] + C32 * k2[i]) / h)));
        let next = core::array::from_fn(|i| y[i] + M[0] * k1[i] + M[1] * k2[i] + M[2] * k3[i]);
        let err: [f64; 4] = core::array::from_fn(|i| E[0] * k1[i] + E[1] * k2[i] + E[2] * k3[i]);
        (SegmentState::from_array(next), [err[0].hypot(err[1]), err[2].hypot(err[3])])
    }

    /// G(q) + k·q (N·m): the generalised force the chambers must supply to hold q at rest (∇ of U + ½k|q|²).
    pub fn holding_torque(&self, q: [f64; 2]) -> [f64; 2] {
        let m = &self.model;
        let g = SegmentKinematics::new(&m.geometry, &m.offset, q).gravity_torque(&m.geometry);
        [g[0] + m.identified.k * q[0], g[1] + m.identified.k * q[1]]
    }

    /// The rest pose with every chamber at `p` (MPa) and no contact: the minimum of U + ½k|q|² − α(A·p)·q, found
    /// by a scan of ψ in 1° steps with the radial balance bisected, then Newton's method on the gradient. The
    /// bisection brackets the balance from the first bend at which the radial force pushes outward: with the
    /// straight pose rounded (`offset.straight_rounding`) the spring holds the first few 10⁻⁴ rad, a well far
    /// shallower than the bent one beyond; the straight pose is the rest pose only where no bent one is lower.
    pub fn rest_pose(&self, p: [f64; 3]) -> [f64; 2] {
        let m = &self.model;
        let force = pressure_force(p).map(|v| v * m.identified.alpha);
        let grad = |q: [f64; 2]| -> [f64; 2] {
            let h = self.holding_torque(q);
            [h[0] - force[0], h[1] - force[1]]
        };
        let energy = |q: [f64; 2]| m.segment_energy(q, [0.0; 2], p);
        let mut best = ([0.0, 0.0], energy([0.0, 0.0]));
        for k in 0..360 {
            let psi = (k as f64).to_radians();
            let d = [psi.cos(), psi.sin()];
            let radial = |t: f64| {
                let gr = grad([t * d[0], t * d[1]]);
                gr[0] * d[0] + gr[1] * d[1]
            };
            // From 1e-6 rad outward in steps of 1.5 times, to the first bend pushed outward.
            let Some(mut lo) = (0..36).map(|i| 1e-6 * 1.5f64.powi(i)).find(|&t| radial(t) <= 0.0) else { continue };
            let mut hi = 2.5;
            if radial(hi) < 0.0 {
                continue;
            }
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if radial(mid) < 0.0 { lo = mid } else { hi = mid }
            }
            let q = [lo * d[0], lo * d[1]];
            let e = energy(q);
            if e < best.1 {
                best = (q, e);
            }
        }
        let mut q = best.0;
        for _ in 0..20 {
            let g0 = grad(q);
            let h = 1e-7;
            let hx = grad([q[0] + h, q[1]]);
            let hy = grad([q[0], q[1] + h]);
            let hess = [[(hx[0] - g0[0]) / h, (hy[0] - g0[0]) / h], [(hx[1] - g0[1]) / h, (hy[1] - g0[1]) / h]];
            let det = hess[0][0] * hess[1][1] - hess[0][1] * hess[1][0];
            if !(det.is_finite() && det > 0.0 && hess[0][0] > 0.0) {
                break;
            }
            let step =
                [(hess[1][1] * g0[0] - hess[0][1] * g0[1]) / det, (hess[0][0] * g0[1] - hess[1][0] * g0[0]) / det];
            let next = [q[0] - step[0], q[1] - step[1]];
            if energy(next) > energy(q) {
                break;
            }
            q = next;
            if step[0].hypot(step[1]) < 1e-13 {
                break;
            }
        }
        q
    }
}

/// An open-loop excitation trial of all three chambers (issue 13, item 7): what a lab records to identify its
/// segment, made by this plant.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentExcitation {
    /// Sample times (s), every 10 ms.
    pub t: Vec<f64>,
    /// Measured q (rad): the capture's noise on each component.
    pub q: Vec<[f64; 2]>,
    /// Measured chamber pressures (MPa): the monitors' noise.
    pub p: Vec<[f64; 3]>,
}

impl SegmentPlant {
    /// `duration` s of independent random steps on each chamber's regulator (held 0.6–1.8 s, levels uniform in
    /// [p_min, `p_high`] MPa), from the rest pose at p_min, sampled every 10 ms with the capture's and monitors'
    /// noise (`capture`), seeded by `seed`.
    pub fn excitation(
        &self,
        duration: f64,
        p_high: f64,
        capture: &crate::capture::CaptureParams,
        seed: u64,
    ) -> SegmentExcitation {
        let mut noise = softsmart_noise::Noise::new(seed);
        let reg = self.regulator;
        let p_high = p_high.clamp(reg.p_min, reg.p_max);
        let mut command = [reg.p_min; 3];
        let mut next_change = [0.0; 3];
        let mut s = SegmentState { q: self.rest_pose([reg.p_min; 3]), q_dot: [0.0; 2], p: [reg.p_min; 3] };
        let (dt, n) = (0.01, (duration / 0.01).round() as usize);
        let mut out =
            SegmentExcitation { t: Vec::with_capacity(n), q: Vec::with_capacity(n), p: Vec::with_capacity(n) };
        for k in 0..n {
            let t = k as f64 * dt;
            for i in 0..3 {
                if t >= next_change[i] {
                    command[i] = noise.uniform(reg.p_min, p_high);
                    next_change[i] = t + noise.uniform(0.6, 1.8);
                }
            }
            out.t.push(t);
            out.q.push([0, 1].map(|i| s.q[i] + capture.theta_noise * noise.normal()));
            out.p.push([0, 1, 2].map(|i| s.p[i] + capture.pressure_noise * noise.normal()));
            let inp = SegmentInputs { command, obstacles: &[], t, pressure_rate: None };
            for _ in 0..10 {
                s = self.ros2_step(&s, dt / 10.0, &inp);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free(command: [f64; 3]) -> SegmentInputs<'static> {
        SegmentInputs { command, obstacles: &[], t: 0.0, pressure_rate: None }
    }

    /// The convergence tests' motion: the default plant from q = (0.2, 0.05) at rest, chambers at 0.006 MPa, toward
    /// the command of a 0.1-MPa force along the edge normal at 30°.
    fn edge_motion() -> (SegmentPlant, SegmentInputs<'static>, SegmentState) {
        let dir = 30f64.to_radians();
        let v = [0.1 * dir.cos(), 0.1 * dir.sin()];
        let limits = softsmart_model::PressureLimits::default();
        let p = softsmart_model::allocate_segment(v, &limits, softsmart_model::NullCriterion::MinimumPressure);
        let start = SegmentState { q: [0.2, 0.05], q_dot: [0.0, 0.0], p: [0.006; 3] };
        (SegmentPlant::default(), free(p.unwrap().pressures), start)
    }

    /// ROS2 is second order: halving the step divides the error at 0.5 s (against h = 1e-5 s) by 4 ± 20 % at steps
    /// h·d/M ≤ 0.5 (coarser, the stiff velocity mode reduces the order, as for the planar plant), in a free
    /// motion inside one sector of the triangle (across a vertex r′ jumps, and with it G: the order drops there),
    /// toward a command along its edge normal (30°).
    #[test]
    fn ros2_converges_at_second_order() {
        let (plant, inp, start) = edge_motion();
        let run = |h: f64| {
            let mut s = start;
            let n = (0.5 / h).round() as usize;
            for _ in 0..n {
                s = plant.ros2_step(&s, h, &inp);
            }
            s
        };
        let fine = run(1e-5);
        let errs: Vec<f64> = [4e-4, 2e-4, 1e-4]
            .iter()
            .map(|&h| {
                let s = run(h);
                (s.q[0] - fine.q[0]).hypot(s.q[1] - fine.q[1])
            })
            .collect();
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!((3.2..=4.8).contains(&ratio), "errors {errs:?}");
        }
    }

    /// ROS3 is third order: on the motion above over 0.5 s against ROS3 at h = 1e-5 s (within 5e-10 rad of ROS2 at
    /// that step), halving the step from 1.25 ms to 156 µs divides the error by 8 within [5, 11] (6.0, 7.2, 7.6
    /// when written). Above, the stiff velocity mode (h·d/M ≥ 1) lowers the order, as for the planar plant, but
    /// 10-ms steps (the rig's longest) stay within 1e-5 rad, a fifteenth of the capture's noise (5.5e-6 when
    /// written). The embedded estimate (the error of the embedded second-order solution) bounds the error of a step
    /// from above, within a factor of 30 (7.9 when written): conservative, as step-size control needs.
    #[test]
    fn ros3_converges_at_third_order() {
        let (plant, inp, start) = edge_motion();
        let run = |h: f64| {
            let mut s = start;
            for _ in 0..(0.5 / h).round() as usize {
                s = plant.ros3_step_estimated(&s, h, &inp).0;
            }
            s
        };
        let fine = run(1e-5);
        let err = |s: SegmentState| (s.q[0] - fine.q[0]).hypot(s.q[1] - fine.q[1]);
        assert!(err(run(1e-2)) < 1e-5, "10-ms steps: {}", err(run(1e-2)));
        let errs: Vec<f64> = [1.25e-3, 6.25e-4, 3.125e-4, 1.5625e-4].iter().map(|&h| err(run(h))).collect();
        let ratios: Vec<f64> = errs.windows(2).map(|w| w[0] / w[1]).collect();
        assert!(ratios.iter().all(|r| (5.0..=11.0).contains(r)), "errors {errs:?}, ratios {ratios:?}");
        // One step of 5 ms from 0.1 s into the motion: the estimate against the error of that step.
        let mid = (0..10).fold(start, |s, _| plant.ros3_step_estimated(&s, 1e-2, &inp).0);
        let (one, est) = plant.ros3_step_estimated(&mid, 5e-3, &inp);
        let exact = (0..500).fold(mid, |s, _| plant.ros3_step_estimated(&s, 1e-5, &inp).0);
        let err = (one.q[0] - exact.q[0]).hypot(one.q[1] - exact.q[1]);
        assert!(est[0] >= err && est[0] < 30.0 * err, "estimate {est:?}, error {err}");
    }

    /// The W's columns in q̇ and the first stage share the q-only part of the model evaluated at the step's start
    /// (`SegmentPose`): at q̇ perturbed, or any q̇, the derivative is the fresh evaluation's bit for bit, in free
    /// motion and pressed into a wall (the contact's damping reads q̇).
    #[test]
    fn a_shared_pose_gives_the_fresh_derivative() {
        let (plant, free_inputs, start) = edge_motion();
        let wall = [SegmentObstacle::new(
            SegmentObstacleSpec {
                shape: SegmentShape::Plane,
                at: [0.19, 0.05],
                normal: None,
                radius: None,
                stiffness: 2000.0,
                exponent: 1.0,
                damping: 5.0,
                appear_at: 0.0,
                remove_at: None,
            },
            &plant.model,
        )];
        let pressed = SegmentInputs { obstacles: &wall, ..free_inputs };
        assert!(plant.contact(&start, &pressed).0 > 1.0, "the start is pressed into the wall");
        for inp in [free_inputs, pressed] {
            for q_dot in [[0.0, 0.0], [0.1, -0.03], [-2.0, 1.5]] {
                let y = SegmentState { q_dot, ..start }.to_array();
                let pose = plant.pose(start.q);
                for col in 2..4 {
                    for step in [-1e-6, 1e-6] {
                        let mut yp = y;
                        yp[col] += step;
                        assert_eq!(plant.derivative_at(&pose, &yp, &inp), plant.derivative(&yp, &inp));
                    }
                }
            }
        }
    }

    /// With W taken once a 10-ms sample (`ros2_steps`, as identification takes it), ROS2 converges as with W taken
    /// at every step, on the motion above over 0.5 s against h = 1e-5 s (W at every step), steps 1 ms to 62.5 µs.
    #[test]
    fn ros2_with_a_frozen_w_keeps_the_order() {
        let (plant, inp, start) = edge_motion();
        let run = |h: f64, frozen: bool| {
            let (mut s, per) = (start, (1e-2 / h).round() as usize);
            for _ in 0..50 {
                s = if frozen {
                    plant.ros2_steps(&s, h, per, &inp)
                } else {
                    (0..per).fold(s, |s, _| plant.ros2_step(&s, h, &inp))
                };
            }
            s
        };
        let fine = run(1e-5, false);
        let err = |s: SegmentState| (s.q[0] - fine.q[0]).hypot(s.q[1] - fine.q[1]);
        let steps = [1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5];
        let frozen: Vec<f64> = steps.iter().map(|&h| err(run(h, true))).collect();
        let each: Vec<f64> = steps.iter().map(|&h| err(run(h, false))).collect();
        // At the fit's step, 15 times below the capture's noise (1.5e-4 rad), and at most 2.5 times the error of W
        // taken at every step (3.7e-6 against 1.9e-6 rad when written).
        assert!(frozen[0] < 1e-5 && frozen[0] < 2.5 * each[0], "frozen {frozen:?}, W at every step {each:?}");
        // The order rises toward 2 as h·d/M falls (ratios 2.4, 2.7, 3.1, 3.4 when written; 2.9 to 3.7 with W at
        // every step): each halving divides the error by more than the last, and by at least 3.2 at the finest.
        let ratios: Vec<f64> = frozen.windows(2).map(|w| w[0] / w[1]).collect();
        assert!(ratios.windows(2).all(|r| r[1] > r[0]) && ratios[3] >= 3.2, "frozen {frozen:?}, ratios {ratios:?}");
    }

    /// Why the 2-DOF rig locates the edges of the vertices' rounding (`segment_rig::Segment::edge_crossing`, README): the
    /// rounding is C¹, r″ jumps at its edges, and with it the Coriolis term, most at a small bend where ψ turns
    /// fast (here q̈ jumps by about 100 rad/s²). A 10-µs ROS3 step across the edge at ψ = −20° (the authors' vertex
    /// at 330°, rounded over ±10°), 0.03 rad off the straight pose and moving across at 1.6 rad/s (ψ̇ = 53 rad/s),
    /// its second stage past the edge, has an error estimate above the rigs' tolerance; the same step 5° to either
    /// side of the edge, where the right-hand side is smooth, is a hundred times below it. A step whose second
    /// stage falls short of the edge does not see the jump at all.
    #[test]
    fn a_step_across_the_edge_of_a_vertex_rounding_is_above_the_tolerance() {
        use crate::stepping::{TOL_THETA, TOL_THETA_DOT};
        let mut plant = SegmentPlant::default();
        plant.model.offset.vertex_rounding = 10f64.to_radians();
        let (theta, w, h) = (0.03, 1.6, 1e-5);
        let norm = |psi_deg: f64| {
            let psi = psi_deg.to_radians();
            let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
            let s = SegmentState { q: [theta * d[0], theta * d[1]], q_dot: [w * e[0], w * e[1]], p: [0.1; 3] };
            let (next, err) = plant.ros3_step_estimated(&s, h, &free([0.1; 3]));
            (next.q[1].atan2(next.q[0]).to_degrees(), (err[0] / TOL_THETA).max(err[1] / TOL_THETA_DOT))
        };
        let accel = |psi_deg: f64| {
            let psi = f64::to_radians(psi_deg);
            let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
            plant.model.segment_acceleration([theta * d[0], theta * d[1]], [w * e[0], w * e[1]], [0.1; 3], [0.0; 2])
        };
        let (a, b) = (accel(-20.001), accel(-19.999));
        let jump = (a[0] - b[0]).hypot(a[1] - b[1]);
        assert!((50.0..200.0).contains(&jump), "q̈ jumps by {jump} rad/s² across the edge");
        // ψ advances 0.030° over the step, its second stage (at γ·h, γ = 0.436) 0.013°: both across the edge.
        let (end, across) = norm(-20.008);
        assert!(end > -20.0, "the step ends at ψ {end}°, short of the edge");
        assert!(across > 1.0, "across the edge: {across} of the tolerance");
        for psi in [-25.008, -15.008] {
            let (_, smooth) = norm(psi);
            assert!(smooth < 0.01 * across, "at {psi}°: {smooth} of the tolerance, against {across} across the edge");
        }
    }

    /// W's differences in q stay on the state's side of the edge of a vertex's rounding. 10⁻⁶ rad of ψ inside the
    /// rounding at ψ = −20°, 0.03 rad off the straight pose (a difference of 10⁻⁷ rad in q reaches 3·10⁻⁶ rad of ψ,
    /// across the edge), W's q-columns equal those 10⁻⁴ rad further inside to 1 % of their size; a central
    /// difference across would take the jump of q̈ there (about 100 rad/s², the test above) over 2·10⁻⁷ rad for a
    /// slope of 5·10⁸.
    #[test]
    fn the_differences_for_w_do_not_reach_across_the_edge_of_a_vertex_rounding() {
        let mut plant = SegmentPlant::default();
        plant.model.offset.vertex_rounding = 10f64.to_radians();
        let w_at = |psi: f64| {
            let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
            let s = SegmentState { q: [0.03 * d[0], 0.03 * d[1]], q_dot: [1.6 * e[0], 1.6 * e[1]], p: [0.1; 3] };
            plant.jacobian(&s, &free([0.1; 3])).1.w4
        };
        let edge = (-20f64).to_radians();
        let (near, far) = (w_at(edge - 1e-6), w_at(edge - 1e-4));
        let size = (2..4).flat_map(|r| (0..2).map(move |c| (r, c))).map(|i| far[i].abs()).fold(0.0, f64::max);
        for r in 2..4 {
            for c in 0..2 {
                assert!(
                    (near[(r, c)] - far[(r, c)]).abs() <= 0.01 * size,
                    "W[{r}][{c}] {} vs {}",
                    near[(r, c)],
                    far[(r, c)]
                );
            }
        }
    }

    /// With the straight pose rounded (the default 1°) the spring holds the first 10⁻⁴ rad (the radial holding
    /// force points back to straight), and from 2·10⁻³ rad gravity, through the offset, pulls the arm off it, in
    /// every direction (36 tried): the straight pose is unstable beyond a well of a few 10⁻⁴ rad, as the cone's is
    /// at any bend. The rest pose is the bent one, the same as the cone's to 10⁻⁶ rad.
    #[test]
    fn the_rounded_straight_pose_is_a_shallow_well() {
        let plant = SegmentPlant::default();
        assert_eq!(plant.model.offset.straight_rounding, softsmart_model::OffsetModel::STRAIGHT_ROUNDING);
        let radial = |psi: f64, t: f64| {
            let d = [psi.cos(), psi.sin()];
            let h = plant.holding_torque([t * d[0], t * d[1]]);
            h[0] * d[0] + h[1] * d[1]
        };
        for k in 0..36 {
            let psi = (10.0 * k as f64 + 1.0).to_radians();
            assert!(
                radial(psi, 1e-4) > 0.0 && radial(psi, 2e-3) < 0.0,
                "ψ {psi}: {} / {}",
                radial(psi, 1e-4),
                radial(psi, 2e-3)
            );
        }
        let mut cone = plant;
        cone.model.offset.straight_rounding = 0.0;
        let (a, b) = (plant.rest_pose([0.006; 3]), cone.rest_pose([0.006; 3]));
        assert!(a[0].hypot(a[1]) > 0.1 && (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-6, "{a:?} against the cone's {b:?}");
    }

    /// The rest pose with all chambers alike is where the offset is largest, a vertex of the triangle, where r(ψ)
    /// has a corner: there the radial forces balance (≤ 1e-9 N·m), the tangential gravity flips sign across it, and
    /// the energy is a minimum against every direction (16 tried, 1e-4 rad away). The plant does not stay there:
    /// across the vertex M's cross term m/4·(J_d·J_e) flips sign with r′, so the sliding motion along the corner
    /// (Filippov's) has a radial acceleration the static balance does not show; it creeps inward, slowly.
    #[test]
    fn the_rest_pose_balances() {
        let plant = SegmentPlant::default();
        let q = plant.rest_pose([0.006; 3]);
        let m = &plant.model;
        let grad = |q: [f64; 2]| plant.holding_torque(q);
        let psi = q[1].atan2(q[0]);
        let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
        let g0 = grad(q);
        assert!((g0[0] * d[0] + g0[1] * d[1]).abs() < 1e-9, "{g0:?} at {q:?}");
        let side = |s: f64| {
            let gs = grad([q[0] + s * 1e-6 * e[0], q[1] + s * 1e-6 * e[1]]);
            gs[0] * e[0] + gs[1] * e[1]
        };
        assert!(side(1.0) > 0.0 && side(-1.0) < 0.0, "tangential {} / {}", side(1.0), side(-1.0));
        let deg = psi.to_degrees().rem_euclid(360.0);
        let vertex = [90.0, 210.0, 330.0].iter().map(|v: &f64| (deg - v).abs()).fold(f64::INFINITY, f64::min);
        assert!(vertex < 1e-6, "ψ {deg}°");
        let e0 = m.segment_energy(q, [0.0; 2], [0.006; 3]);
        for k in 0..16 {
            let a = (22.5 * k as f64).to_radians();
            let qq = [q[0] + 1e-4 * a.cos(), q[1] + 1e-4 * a.sin()];
            assert!(m.segment_energy(qq, [0.0; 2], [0.006; 3]) > e0, "direction {k}");
        }
        let mut s = SegmentState { q, q_dot: [0.0; 2], p: [0.006; 3] };
        for _ in 0..1000 {
            s = plant.ros2_step(&s, 1e-3, &free([0.006; 3]));
        }
        let (theta, theta0) = (s.q[0].hypot(s.q[1]), q[0].hypot(q[1]));
        assert!(theta < theta0 && theta > 0.5 * theta0, "θ {theta} from {theta0}");
        assert!((s.q[1].atan2(s.q[0]) - psi).abs() < 1e-5, "it slides along the vertex: {:?}", s.q);
    }

    /// A plane's contact pushes along its normal and only inside it; a sphere's along the line from its centre.
    #[test]
    fn contacts_push_out_of_the_obstacle() {
        let m = Model::default();
        for shape in [SegmentShape::Plane, SegmentShape::Sphere] {
            let spec = SegmentObstacleSpec {
                shape,
                at: [0.2, 0.1],
                normal: None,
                radius: (shape == SegmentShape::Sphere).then_some(0.01),
                stiffness: 2000.0,
                exponent: 1.0,
                damping: 0.0,
                appear_at: 0.0,
                remove_at: None,
            };
            let o = SegmentObstacle::new(spec, &m);
            let inside = SegmentKinematics::new(&m.geometry, &m.offset, [0.22, 0.11]);
            let outside = SegmentKinematics::new(&m.geometry, &m.offset, [0.18, 0.09]);
            let c = o.contact(1.0, inside.top, [0.0; 3], &inside.jacobian);
            assert!(c.force > 0.0, "{shape:?}");
            // Bent further than the touching pose, the generalised force points back toward the base.
            assert!(c.tau[0] * 0.2 + c.tau[1] * 0.1 < 0.0, "{c:?}");
            assert_eq!(o.contact(1.0, outside.top, [0.0; 3], &outside.jacobian), SegmentContact::default());
        }
    }
}
