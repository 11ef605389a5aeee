//! The plant: eq. 4 with its own true parameters, a speed-dependent damping, the regulators and chambers,
//! and contact; integrated with L-stable linearly implicit (Rosenbrock) methods: ROS3 with the exact Jacobian and
//! an error estimate for the simulator, ROS2-W (any W) for identification's prescribed-pressure runs.

use serde::{Deserialize, Serialize};
use softsmart_model::{Model, pressure_map};

use crate::error::{SimError, check};
use crate::obstacle::Obstacle;

/// Regulator and chamber: the measured chamber pressure follows the clamped command after a transport delay
/// as a first-order lag, with separate time constants for filling and venting (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Regulator {
    /// Time constant while filling (s).
    pub tau_fill: f64,
    /// Time constant while venting (s).
    pub tau_vent: f64,
    /// Transport delay from command to regulator (s).
    pub delay: f64,
    /// Lowest pressure the regulator delivers (MPa).
    pub p_min: f64,
    /// Highest pressure the regulator delivers (MPa).
    pub p_max: f64,
}

impl Regulator {
    /// ṗ = (c − p)/τ (MPa/s) toward the set point `c` from `p`, τ the filling or the venting time constant.
    #[inline]
    pub fn rate(&self, c: f64, p: f64) -> f64 {
        (c - p) / if c > p { self.tau_fill } else { self.tau_vent }
    }
}

impl Default for Regulator {
    /// Within what `softsmart fit-regulator` finds on the commanded → measured chamber-1 pressure of the `0531`
    /// smc_contact, nssmc_contact and smc_base logs (README, section Simulator, checked by a test against the
    /// command's output; SPEC §7's own fit: 0.4–0.9 s, 13–22 ms).
    fn default() -> Self {
        Self { tau_fill: 0.9, tau_vent: 0.4, delay: 0.015, p_min: 0.006, p_max: 0.275 }
    }
}

/// The plant's true parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// Geometry, k, d, α and the offset convention of the real actuator (SPEC §1–2).
    pub model: Model,
    /// Damping at high bending rates (N·m·s/rad): the identified d holds for slow motion only (SPEC §8).
    pub fast_damping: f64,
    /// Rate at which the damping has fallen halfway from d to `fast_damping` (rad/s).
    pub damping_knee: f64,
    /// Bending-plane angle ψ (rad), fixed.
    pub psi: f64,
    /// Regulators and chambers.
    pub regulator: Regulator,
    /// Which model gives M, C·θ̇, G and the top plate: the planar arm's, or the 2-DOF segment's restricted to the
    /// plane ψ (issue 13: the planar plant as the special case of the segment).
    pub configuration: Configuration,
}

/// Where the plant's configuration-dependent terms come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Configuration {
    /// The planar arm (SPEC §1–2), `softsmart_model::ArmTerms`.
    #[default]
    Planar,
    /// The segment of `softsmart_model::segment_dynamics` at q = −θ·d(ψ), q̇ = −θ̇·d(ψ): M = d·M(q)·d,
    /// C·θ̇ = −d·C(q, q̇)·q̇, G = −d·G(q), the top plate and its Jacobian along d. Equal to the planar terms to 1e-12
    /// for θ ≤ 0, the bending side of the authors' rig (`softsmart_model` tests); the partials of the Rosenbrock W
    /// stay the planar ones.
    SegmentInPlane,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            model: Model::default(),
            fast_damping: 0.08,
            damping_knee: 0.2,
            psi: 5.3,
            regulator: Regulator::default(),
            configuration: Configuration::Planar,
        }
    }
}

impl PlantParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.model.validate().map_err(SimError::PlantModel)?;
        check("plant.fast_damping", self.fast_damping, self.fast_damping > 0.0, "a damping > 0 N*m*s/rad")?;
        check("plant.damping_knee", self.damping_knee, self.damping_knee > 0.0, "a rate > 0 rad/s")?;
        check("plant.psi", self.psi, true, "a finite angle (rad)")?;
        let r = &self.regulator;
        check("plant.regulator.tau_fill", r.tau_fill, r.tau_fill > 0.0, "a time constant > 0 s")?;
        check("plant.regulator.tau_vent", r.tau_vent, r.tau_vent > 0.0, "a time constant > 0 s")?;
        check("plant.regulator.delay", r.delay, (0.0..1.0).contains(&r.delay), "a delay in [0, 1) s")?;
        check("plant.regulator.p_min", r.p_min, r.p_min > 0.0, "a pressure > 0 MPa")?;
        check("plant.regulator.p_max", r.p_max, r.p_max > r.p_min, "a pressure above p_min (MPa)")?;
        Ok(())
    }

    /// Damping d(θ̇) (N·m·s/rad), [`speed_damping`] of this plant.
    #[inline]
    pub fn damping(&self, theta_dot: f64) -> f64 {
        speed_damping(self.model.identified.d, self.fast_damping, self.damping_knee, theta_dot)
    }

    /// The hysteresis's state that makes `theta` a rest under the input `u` (MPa, through R(ψ) already) with the
    /// slider at its edge θ − w, as after an unloading: the set θ_s solves α(θ)·u − G(θ) − k(θ)·θ − k_h·w + k·θ_s = 0.
    /// Zero for a model without hysteresis.
    pub fn hysteresis_at_rest(&self, theta: f64, u: f64) -> Hysteresis {
        let m = &self.model;
        if m.terms.k_h <= 0.0 {
            return Hysteresis::default();
        }
        let r_s = self.bend().r_s(theta);
        let g = softsmart_model::ArmTerms::new(&m.geometry, theta, r_s).gravity_torque;
        let z = theta - m.terms.play;
        let (gain, _) = m.terms.gain(m.identified.alpha, theta);
        let (spring, _) = m.terms.spring(m.identified.k, theta);
        let set = (g + spring + m.terms.k_h * (theta - z) - gain * u) / m.identified.k;
        Hysteresis { z, set }
    }

    /// The rest angle with all chambers at p_min and no contact: k·θ + G(θ) = α·R(ψ)·p (bisection).
    pub fn rest_angle(&self) -> f64 {
        let r = pressure_map(self.psi);
        let p = self.regulator.p_min;
        let u = (r[0] + r[1] + r[2]) * p;
        let g = |th: f64| {
            let m = &self.model;
            m.identified.k * th + m.dynamics(th, 0.0, m.signed_offset(self.psi, th)).gravity_torque
                - m.identified.alpha * u
        };
        let (mut a, mut b) = (-1.5, 0.0);
        if g(b) <= 0.0 {
            return 0.0;
        }
        for _ in 0..100 {
            let c = 0.5 * (a + b);
            if g(c) > 0.0 { b = c } else { a = c }
        }
        0.5 * (a + b)
    }
}

impl PlantParams {
    /// The chamber-1 pressure (MPa) that holds `theta` statically with p2 = p3 = p_min, clamped to the
    /// regulator's range.
    pub fn holding_pressure(&self, theta: f64) -> f64 {
        let m = &self.model;
        let r = pressure_map(self.psi);
        let need = (m.identified.k * theta + m.dynamics(theta, 0.0, m.signed_offset(self.psi, theta)).gravity_torque)
            / m.identified.alpha;
        let p_min = self.regulator.p_min;
        ((need - (r[1] + r[2]) * p_min) / r[0]).clamp(p_min, self.regulator.p_max)
    }
}

/// Continuous state: θ (rad), θ̇ (rad/s), chamber pressures (MPa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// θ (rad).
    pub theta: f64,
    /// θ̇ (rad/s).
    pub theta_dot: f64,
    /// p1, p2, p3 (MPa).
    pub p: [f64; 3],
}

/// The quantities fixed by the bending plane ψ of a run, computed once: R(ψ) and r_s for θ < 0, θ = 0, θ > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    /// R(ψ).
    pub map: [f64; 3],
    /// d(ψ) = (cos ψ, sin ψ).
    pub direction: [f64; 2],
    /// r_s for θ < 0, θ = 0 and θ > 0 (m).
    pub r_s: [f64; 3],
}

impl Bend {
    /// r_s at θ.
    #[inline]
    pub fn r_s(&self, theta: f64) -> f64 {
        if theta < 0.0 {
            self.r_s[0]
        } else if theta > 0.0 {
            self.r_s[2]
        } else {
            self.r_s[1]
        }
    }
}

impl PlantParams {
    /// R(ψ) and the offsets of this plant's bending plane.
    pub fn bend(&self) -> Bend {
        let m = &self.model;
        Bend {
            map: pressure_map(self.psi),
            direction: [self.psi.cos(), self.psi.sin()],
            r_s: [m.signed_offset(self.psi, -1.0), m.signed_offset(self.psi, 0.0), m.signed_offset(self.psi, 1.0)],
        }
    }
}

/// What the right-hand side needs besides the state: regulator inputs, obstacles, the bending plane.
pub struct Inputs<'a> {
    /// Clamped regulator set points (MPa).
    pub command: [f64; 3],
    /// The obstacles.
    pub obstacles: &'a [Obstacle],
    /// Time (s), for obstacle presence (constant within a segment).
    pub t: f64,
    /// The bending plane's fixed quantities.
    pub bend: &'a Bend,
    /// Chamber pressures prescribed as ramps (MPa/s) instead of following the regulators: identification
    /// drives the arm with measured pressures, linear between samples. `None`: the regulators of `command`.
    pub pressure_rate: Option<[f64; 3]>,
    /// The hysteresis's state, held over a step (used when the model's `terms.k_h` > 0).
    pub hysteresis: Hysteresis,
}

impl Inputs<'_> {
    /// Whether any obstacle is there at `t` (before it appears and after its removal it exerts nothing).
    #[inline]
    fn obstacle_present(&self) -> bool {
        self.obstacles.iter().any(|o| o.present(self.t))
    }
}

/// d(v) = d_fast + (d − d_fast)/(1 + (v/v_knee)²) (N·m·s/rad): the identified d at slow rates, `fast` at high ones,
/// halfway at the knee (SPEC §8). Shared by the planar plant and the 2-DOF segment (v = |q̇|).
#[inline]
pub fn speed_damping(d: f64, fast: f64, knee: f64, v: f64) -> f64 {
    let x = v / knee;
    fast + (d - fast) / (1.0 + x * x)
}

/// The state of the hysteresis class (`softsmart_model::Terms::k_h`, `play`): the stop element's slider z and the
/// fabric's set θ_s (rad). The arm feels −k_h·(θ − z) − k·(θ − θ_s) in place of −k·θ; z is the play operator of θ,
/// moved after each step (it moves only while θ drags it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Hysteresis {
    /// The slider's position z (rad).
    pub z: f64,
    /// The set θ_s (rad).
    pub set: f64,
}

impl Hysteresis {
    /// The play operator of half-width `play` moved to `theta`.
    #[inline]
    pub fn follow(&mut self, theta: f64, play: f64) {
        self.z = self.z.clamp(theta - play, theta + play);
    }
}

impl PlantParams {
    /// θ̈ and the total contact force (N) at a state.
    #[inline]
    pub fn acceleration(&self, s: &State, inp: &Inputs) -> (f64, f64) {
        let e = self.evaluate::<false>(s, inp);
        (e.acceleration, e.force)
    }

    /// θ̈, the contact force and torque at a state (no partials).
    #[inline]
    pub fn evaluation(&self, s: &State, inp: &Inputs) -> Evaluation {
        self.evaluate::<false>(s, inp)
    }

    /// The contacts' total force (N) and bending torque τ_c (N·m) at a state: [`Self::evaluation`]'s `force` and
    /// `contact_torque`, bit for bit, from the arm alone (no dynamics: the rig reads them at every report).
    #[inline]
    pub fn contact(&self, s: &State, inp: &Inputs) -> (f64, f64) {
        if inp.obstacles.is_empty() {
            return (0.0, 0.0);
        }
        let c = match self.configuration {
            // No obstacle there at this instant (before it appears, after its removal): no arm to evaluate.
            Configuration::Planar if !inp.obstacle_present() => return (0.0, 0.0),
            Configuration::Planar => {
                let a = softsmart_model::Arm::new(self.model.geometry.length, s.theta, inp.bend.r_s(s.theta));
                contacts(&a, s.theta_dot, inp)
            }
            Configuration::SegmentInPlane => self.segment_in_plane(s, inp).3,
        };
        (c[0], c[1])
    }

    /// M, C·θ̇ and G of the segment restricted to the plane, and its contacts ([`Configuration::SegmentInPlane`]).
    fn segment_in_plane(&self, s: &State, inp: &Inputs) -> (f64, f64, f64, [f64; 5]) {
        use softsmart_model::segment_dynamics::mul2;
        let d = inp.bend.direction;
        let q = [-s.theta * d[0], -s.theta * d[1]];
        let q_dot = [-s.theta_dot * d[0], -s.theta_dot * d[1]];
        let t = softsmart_model::SegmentTerms::new(&self.model.geometry, &self.model.offset, q, q_dot);
        let dot = |v: [f64; 2]| v[0] * d[0] + v[1] * d[1];
        let (top, j) = (t.kinematics.top, t.kinematics.jacobian);
        let jd = [j[0][0] * d[0] + j[0][1] * d[1], j[1][0] * d[0] + j[1][1] * d[1], j[2][0] * d[0] + j[2][1] * d[1]];
        // The planar tip is (ρ, z) = (−2l·sin(θ/2), 2l·cos(θ/2)) for θ ≤ 0 (`crate::obstacle::tip_from_arm`), and
        // ∂/∂θ = −∂/∂|q| along d.
        let pos = [top[0] * d[0] + top[1] * d[1], top[2]];
        let jac = [-(jd[0] * d[0] + jd[1] * d[1]), -jd[2]];
        let c = contacts_at(pos, jac, s.theta_dot, inp);
        (dot(mul2(&t.inertia, d)), -dot(t.coriolis), -dot(t.gravity), c)
    }

    /// θ̈, the contact force and the analytic partials ∂θ̈/∂θ, ∂θ̈/∂θ̇ at a state, from one evaluation of the arm.
    #[inline]
    pub fn evaluate_with_partials(&self, s: &State, inp: &Inputs) -> Evaluation {
        self.evaluate::<true>(s, inp)
    }

    /// The right-hand side of eq. 4 at a state, and with `PARTIALS` its derivatives for the Rosenbrock W:
    /// with τ = α(θ)·u − ½M′θ̇² − G − k(θ)·θ − d(θ̇)θ̇ + τ_c and θ̈ = τ/M (α(θ) = α·(1 + a_θθ) and k(θ)·θ = kθ + k₃θ³
    /// by the model's [`softsmart_model::Terms`]; constant for the paper's model),
    /// ∂θ̈/∂θ̇ = (−M′θ̇ − (d(θ̇) + θ̇·d′(θ̇)) + ∂τ_c/∂θ̇)/M and
    /// ∂θ̈/∂θ = (−G′ − (k + 3k₃θ²) + α·a_θ·u + ∂τ_c/∂θ)/M − θ̈·M′/M. The ½M″θ̇² term is left out of ∂θ̈/∂θ (2·10⁻⁴ of
    /// ∂θ̈/∂θ at 1.5 rad/s, and ROS2 keeps its order for any W).
    #[inline]
    fn evaluate<const PARTIALS: bool>(&self, s: &State, inp: &Inputs) -> Evaluation {
        let m = &self.model;
        let g = &m.geometry;
        let r_s = inp.bend.r_s(s.theta);
        // One evaluation of the arm serves the inertia, M′, G, the tip position and the tip Jacobian (SPEC §1–2).
        let terms = softsmart_model::ArmTerms::new(g, s.theta, r_s);
        let (a, mut inertia, m_prime, mut gravity) =
            (terms.arm, terms.inertia, terms.inertia_derivative, terms.gravity_torque);
        let mut coriolis = 0.5 * m_prime * s.theta_dot * s.theta_dot;
        let r = inp.bend.map;
        let u = r[0] * s.p[0] + r[1] * s.p[1] + r[2] * s.p[2];
        let [force, tau, tau_theta, tau_omega, clearance] = match self.configuration {
            Configuration::Planar => contacts(&a, s.theta_dot, inp),
            Configuration::SegmentInPlane => {
                let (m, c, g, contact) = self.segment_in_plane(s, inp);
                (inertia, coriolis, gravity) = (m, c, g);
                contact
            }
        };
        // The model's terms beyond constant k and α (all zero: the paper's); the damping is the plant's own.
        let (gain, gain_rate) = m.terms.gain(m.identified.alpha, s.theta);
        let (spring, spring_rate) = m.terms.spring(m.identified.k, s.theta);
        let (h_torque, h_rate) = if m.terms.k_h > 0.0 {
            let h = inp.hysteresis;
            (m.terms.k_h * (s.theta - h.z) - m.identified.k * h.set, m.terms.k_h)
        } else {
            (0.0, 0.0)
        };
        let torque = gain * u - coriolis - gravity - spring - h_torque - self.damping(s.theta_dot) * s.theta_dot + tau;
        let acceleration = torque / inertia;
        let (mut a_theta, mut a_omega) = (0.0, 0.0);
        if PARTIALS {
            let x = s.theta_dot / self.damping_knee;
            let q = 1.0 + x * x;
            // d(d(θ̇)·θ̇)/dθ̇ = d_fast + (d − d_fast)(1 − x²)/(1 + x²)².
            let damping_rate = self.fast_damping + (m.identified.d - self.fast_damping) * (1.0 - x * x) / (q * q);
            let sin_theta = 2.0 * a.sin_half * a.cos_half;
            let gravity_rate = g.mass
                * g.gravity
                * (0.5 * g.length * softsmart_model::series::d2sinc(s.theta) + 0.5 * r_s * sin_theta);
            a_omega = (-m_prime * s.theta_dot - damping_rate + tau_omega) / inertia;
            a_theta = (-gravity_rate - spring_rate - h_rate + gain_rate * u + tau_theta) / inertia
                - acceleration * m_prime / inertia;
        }
        Evaluation { acceleration, force, contact_torque: tau, a_theta, a_omega, inertia, clearance }
    }

    #[inline]
    fn tau_p(&self, c: f64, p: f64) -> f64 {
        if c > p { self.regulator.tau_fill } else { self.regulator.tau_vent }
    }

    /// Time derivative of the state (the velocity, the acceleration, the pressure rates).
    #[inline]
    pub fn derivative(&self, s: &State, inp: &Inputs) -> [f64; 5] {
        let (a, _) = self.acceleration(s, inp);
        self.derivative_from(s, inp, a)
    }

    #[inline]
    fn derivative_from(&self, s: &State, inp: &Inputs, a: f64) -> [f64; 5] {
        let mut out = [s.theta_dot, a, 0.0, 0.0, 0.0];
        for i in 0..3 {
            out[2 + i] = match inp.pressure_rate {
                Some(r) => r[i],
                None => (inp.command[i] - s.p[i]) / self.tau_p(inp.command[i], s.p[i]),
            };
        }
        out
    }

    /// The Jacobian W of the ROS2 step at `y`, analytic ([`Self::evaluate_with_partials`]): the acceleration
    /// row in θ, θ̇ and p, the pressure rows diagonal (−1/τ).
    pub fn jacobian(&self, y: &State, inp: &Inputs) -> Jacobian {
        self.jacobian_of(y, inp, &self.evaluate_with_partials(y, inp))
    }

    #[inline]
    fn jacobian_of(&self, y: &State, inp: &Inputs, e: &Evaluation) -> Jacobian {
        let r = inp.bend.map;
        let gain = self.model.terms.gain(self.model.identified.alpha, y.theta).0;
        let b = core::array::from_fn(|i| gain * r[i] / e.inertia);
        let lam = core::array::from_fn(|i| match inp.pressure_rate {
            Some(_) => 0.0,
            None => -1.0 / self.tau_p(inp.command[i], y.p[i]),
        });
        Jacobian { a_theta: e.a_theta, a_omega: e.a_omega, b, lam }
    }

    /// One step of ROS2 (Verwer et al. 1999), a 2-stage Rosenbrock-W method with γ = 1 + 1/√2: second order for
    /// any Jacobian approximation W and L-stable, so the fast velocity mode (d/M ≈ 10³ s⁻¹) and stiff contacts are
    /// damped at steps far beyond an explicit method's limit (RK4: 2.8/(d/M) ≈ 3 ms). Because any W keeps the
    /// order, identification evaluates W once every few rows and reuses it (`softsmart_ident::fit`).
    /// (I − γhW)k₁ = F(y); (I − γhW)k₂ = F(y + h·k₁) − 2k₁; y⁺ = y + h(3k₁ + k₂)/2.
    /// The linear systems are solved by eliminating the (diagonal) pressure rows, then a 2×2 solve.
    pub fn ros2_step_with(&self, y: &State, h: f64, inp: &Inputs, w: &Jacobian) -> State {
        self.ros2_stages(y, h, inp, w, self.derivative(y, inp))
    }

    #[inline]
    fn ros2_stages(&self, y: &State, h: f64, inp: &Inputs, w: &Jacobian, f0: [f64; 5]) -> State {
        const GAMMA: f64 = 1.0 + core::f64::consts::FRAC_1_SQRT_2;
        let gh = GAMMA * h;
        let k1 = solve(w, gh, &f0);
        let f1 = self.derivative(&add(y, &k1, h), inp);
        let k2 = solve(w, gh, &core::array::from_fn(|i| f1[i] - 2.0 * k1[i]));
        let k: [f64; 5] = core::array::from_fn(|i| 1.5 * k1[i] + 0.5 * k2[i]);
        add(y, &k, h)
    }

    /// One step of ROS3 (Sandu et al. 1997, the KPP `Ros3`), the simulator's stepper: 3 stages, order 3, L-stable,
    /// and two evaluations of the right-hand side (its third stage reuses the second's), with the exact Jacobian
    /// at `y` from the first ([`Self::evaluate_with_partials`]). In the form of Hairer & Wanner (IV.7.25) with
    /// G = I − γhJ: G·k₁ = hγ·F(y); G·k₂ = hγ·(F(y + k₁) + c₂₁k₁/h); G·k₃ = hγ·(F(y + k₁) + (c₃₁k₁ + c₃₂k₂)/h);
    /// y⁺ = y + m₁k₁ + m₂k₂ + m₃k₃. Also returns the evaluation at `y` (its acceleration and contact force).
    pub fn ros3_step_evaluated(&self, y: &State, h: f64, inp: &Inputs) -> (State, Evaluation) {
        let (next, e, _) = self.ros3_step_estimated(y, h, inp);
        (next, e)
    }

    /// [`Self::ros3_step_evaluated`] with the embedded second-order solution's difference (e₁k₁ + e₂k₂ + e₃k₃ of
    /// the same method): the local error estimate in θ (rad) and θ̇ (rad/s), for step-size control.
    pub fn ros3_step_estimated(&self, y: &State, h: f64, inp: &Inputs) -> (State, Evaluation, [f64; 2]) {
        use crate::stepping::ros3::{C21, C31, C32, E, GAMMA, M};
        let e = self.evaluate_with_partials(y, inp);
        let w = self.jacobian_of(y, inp, &e);
        let gh = GAMMA * h;
        let f0 = self.derivative_from(y, inp, e.acceleration);
        let k1 = solve(&w, gh, &f0.map(|v| gh * v));
        let y2 = add(y, &k1, 1.0);
        let f2 = self.derivative(&y2, inp);
        let k2 = solve(&w, gh, &core::array::from_fn(|i| gh * (f2[i] + C21 * k1[i] / h)));
        let k3 = solve(&w, gh, &core::array::from_fn(|i| gh * (f2[i] + (C31 * k1[i] + C32 * k2[i]) / h)));
        let k: [f64; 5] = core::array::from_fn(|i| M[0] * k1[i] + M[1] * k2[i] + M[2] * k3[i]);
        let err = [0, 1].map(|i| E[0] * k1[i] + E[1] * k2[i] + E[2] * k3[i]);
        (add(y, &k, 1.0), e, err)
    }

    /// [`Self::ros2_step_with`] with the exact W at `y`: one evaluation of the arm gives F(y) and W.
    pub fn ros2_step_evaluated(&self, y: &State, h: f64, inp: &Inputs) -> (State, Evaluation) {
        let e = self.evaluate_with_partials(y, inp);
        let w = self.jacobian_of(y, inp, &e);
        let f0 = self.derivative_from(y, inp, e.acceleration);
        (self.ros2_stages(y, h, inp, &w, f0), e)
    }

    /// [`Self::ros2_step_evaluated`]'s new state.
    pub fn ros2_step(&self, y: &State, h: f64, inp: &Inputs) -> State {
        self.ros2_step_evaluated(y, h, inp).0
    }
}

/// The obstacles' total force (N), bending torque τ_c (N·m) and its partials ∂τ_c/∂θ, ∂τ_c/∂θ̇ at the arm `a`
/// moving at θ̇ = `theta_dot`, and the tip's distance to the nearest of their surfaces, inside or out (m, +∞ with
/// none there): what both [`PlantParams::evaluate`] and [`PlantParams::contact`] sum.
#[inline]
fn contacts(a: &softsmart_model::Arm, theta_dot: f64, inp: &Inputs) -> [f64; 5] {
    // What the sum over obstacles that are not there gives (`Contact::NONE`), without the tip's kinematics.
    if !inp.obstacle_present() {
        return [0.0, 0.0, 0.0, 0.0, f64::INFINITY];
    }
    let (pos, jac) = crate::obstacle::tip_from_arm(a);
    contacts_at(pos, jac, theta_dot, inp)
}

/// [`contacts`] of the tip at `pos` with the Jacobian `jac` (planar, m and m/rad).
#[inline]
fn contacts_at(pos: [f64; 2], jac: [f64; 2], theta_dot: f64, inp: &Inputs) -> [f64; 5] {
    let mut sum = [0.0, 0.0, 0.0, 0.0, f64::INFINITY];
    for o in inp.obstacles {
        let c = o.contact_with_partials(inp.t, pos, jac, theta_dot);
        sum[0] += c.force;
        sum[1] += c.torque;
        sum[2] += c.torque_theta;
        sum[3] += c.torque_omega;
        sum[4] = sum[4].min(c.clearance.abs());
    }
    sum
}

/// The right-hand side at one state, with the partials W needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// θ̈ (rad/s²).
    pub acceleration: f64,
    /// Total contact force (N).
    pub force: f64,
    /// The contacts' bending torque τ_c (N·m).
    pub contact_torque: f64,
    /// ∂θ̈/∂θ (1/s²); 0 unless evaluated with partials.
    pub a_theta: f64,
    /// ∂θ̈/∂θ̇ (1/s); 0 unless evaluated with partials.
    pub a_omega: f64,
    /// M(θ) (kg·m²).
    pub inertia: f64,
    /// The tip's distance to the nearest obstacle surface, from inside or out (m); +∞ with none there.
    pub clearance: f64,
}

/// The Jacobian approximation W used by the ROS2 step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jacobian {
    /// ∂θ̈/∂θ (1/s²).
    pub a_theta: f64,
    /// ∂θ̈/∂θ̇ (1/s).
    pub a_omega: f64,
    /// ∂θ̈/∂p_i (rad/s² per MPa).
    pub b: [f64; 3],
    /// ∂ṗ_i/∂p_i = −1/τ_i (1/s).
    pub lam: [f64; 3],
}

/// Solves (I − γh·W)·x = rhs: the diagonal pressure rows eliminated, then the 2×2 arm block
/// [1, −γh; −γh·a_θ, 1 − γh·a_ω]·[x0, x1] = [rhs0, rhs1 + γh·Σ b_i x_i].
#[inline]
fn solve(w: &Jacobian, gh: f64, rhs: &[f64; 5]) -> [f64; 5] {
    let (m01, m10, m11) = (-gh, -gh * w.a_theta, 1.0 - gh * w.a_omega);
    let det = m11 - m01 * m10;
    let mut x = [0.0; 5];
    let mut coupling = 0.0;
    for i in 0..3 {
        x[2 + i] = rhs[2 + i] / (1.0 - gh * w.lam[i]);
        coupling += w.b[i] * x[2 + i];
    }
    let (r0, r1) = (rhs[0], rhs[1] + gh * coupling);
    x[0] = (r0 * m11 - m01 * r1) / det;
    x[1] = (r1 - m10 * r0) / det;
    x
}

#[inline]
fn add(y: &State, k: &[f64; 5], h: f64) -> State {
    State {
        theta: y.theta + h * k[0],
        theta_dot: y.theta_dot + h * k[1],
        p: [y.p[0] + h * k[2], y.p[1] + h * k[3], y.p[2] + h * k[4]],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obstacle::{ObstacleSpec, Shape};

    /// The analytic partials against central differences of the acceleration (steps 1e-6 rad, 1e-5 rad/s;
    /// truncation ≈ 1e-10 relative), in free motion at speed and pressed into a plane and a Hertzian sphere.
    /// Tolerance, from the terms W leaves out: 1e-3 of the partial's scale in free motion (½M″θ̇², 2·10⁻⁴ at 1.5 rad/s), 5e-3 in contact
    /// (∂(J·n)/∂θ, which enters with the contact's damping and θ̇). With the paper's model and with a cubic spring
    /// and an angle-dependent gain (`Terms`).
    #[test]
    fn analytic_partials_match_central_differences() {
        let terms = softsmart_model::Terms { k3: 0.8, alpha_theta: -0.25, k_h: 0.3, play: 0.1, ..Default::default() };
        for model in [Model::default(), Model { terms, ..Model::default() }] {
            analytic_partials_match_for(PlantParams { model, ..PlantParams::default() });
        }
    }

    /// The inputs the evaluation tests take at t = 1 s: chamber 1 commanded to 0.1 MPa, the others to 0.01 MPa,
    /// no pressure rate given.
    fn inputs<'a>(obstacles: &'a [Obstacle], bend: &'a Bend, hysteresis: Hysteresis) -> Inputs<'a> {
        Inputs { command: [0.1, 0.01, 0.01], obstacles, t: 1.0, bend, pressure_rate: None, hysteresis }
    }

    /// A stiff plate (2000 N/m, Hunt–Crossley damping 5 s/m) met at bend `angle`, there from the start.
    fn plate(angle: f64) -> ObstacleSpec {
        ObstacleSpec {
            shape: Shape::Plane,
            contact_angle: angle,
            radius: None,
            final_contact_angle: None,
            stiffness: 2000.0,
            exponent: 1.0,
            damping: 5.0,
            appear_at: 0.0,
            remove_at: None,
            crush_force: None,
        }
    }

    /// The evaluation's clearance is the distance to the nearest surface, inside or out: with the tip 0.05 rad deep
    /// in one plate and 0.001 rad short of another, it is the second's (|J|·0.001 rad), not the first's depth.
    #[test]
    fn the_clearance_is_to_the_nearest_surface() {
        let plant = PlantParams::default();
        let (bend, rest) = (plant.bend(), plant.rest_angle());
        let theta = rest - 0.1;
        let at = |specs: &[ObstacleSpec]| {
            let obstacles: Vec<Obstacle> = specs.iter().map(|s| Obstacle::new(*s, &plant.model, plant.psi)).collect();
            let inp = inputs(&obstacles, &bend, Hysteresis::default());
            plant.evaluation(&State { theta, theta_dot: 0.0, p: [0.08, 0.01, 0.01] }, &inp).clearance
        };
        let (deep, near) = (at(&[plate(theta + 0.05)]), at(&[plate(theta - 0.001)]));
        assert!(deep > 40.0 * near && near > 0.0, "deep {deep} m, near {near} m");
        assert_eq!(at(&[plate(theta + 0.05), plate(theta - 0.001)]), near);
        assert_eq!(at(&[]), f64::INFINITY);
    }

    fn analytic_partials_match_for(plant: PlantParams) {
        let bend = plant.bend();
        let rest = plant.rest_angle();
        let plate = plate(rest - 0.1);
        let sphere = ObstacleSpec { shape: Shape::Sphere, radius: Some(0.01), exponent: 1.5, stiffness: 2e5, ..plate };
        for (spec, tol) in [(None, 1e-3), (Some(plate), 5e-3), (Some(sphere), 5e-3)] {
            let obstacles: Vec<Obstacle> =
                spec.into_iter().map(|s| Obstacle::new(s, &plant.model, plant.psi)).collect();
            for (theta, theta_dot) in [(rest - 0.05, 0.02), (rest - 0.12, -0.3), (rest - 0.11, 0.0), (0.3, 1.5)] {
                let inp = inputs(&obstacles, &bend, Hysteresis { z: theta + 0.05, set: -0.05 });
                let y = State { theta, theta_dot, p: [0.08, 0.01, 0.01] };
                let e = plant.evaluate_with_partials(&y, &inp);
                let acc = |t: f64, v: f64| plant.acceleration(&State { theta: t, theta_dot: v, ..y }, &inp).0;
                let (ht, hv) = (1e-6, 1e-5);
                let a_theta = (acc(theta + ht, theta_dot) - acc(theta - ht, theta_dot)) / (2.0 * ht);
                let a_omega = (acc(theta, theta_dot + hv) - acc(theta, theta_dot - hv)) / (2.0 * hv);
                let scale_t = a_theta.abs().max(plant.model.identified.k / e.inertia);
                let scale_v = a_omega.abs().max(plant.model.identified.d / e.inertia);
                assert!(
                    (e.a_theta - a_theta).abs() <= tol * scale_t,
                    "θ {theta} θ̇ {theta_dot}: {} vs {a_theta}",
                    e.a_theta
                );
                assert!(
                    (e.a_omega - a_omega).abs() <= tol * scale_v,
                    "θ {theta} θ̇ {theta_dot}: {} vs {a_omega}",
                    e.a_omega
                );
                assert_eq!(e.acceleration, acc(theta, theta_dot));
                // The contact alone is the evaluation's, bit for bit.
                let ev = plant.evaluation(&y, &inp);
                assert_eq!(plant.contact(&y, &inp), (ev.force, ev.contact_torque));
                assert!(spec.is_none() || theta > rest - 0.1 || ev.force > 0.0, "θ {theta}: in contact");
            }
        }
    }
}
