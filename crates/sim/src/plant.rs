//! The plant: eq. 4 with its own true parameters, a speed-dependent damping, the regulators and chambers,
//! and contact; integrated with an L-stable linearly implicit (Rosenbrock) method.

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
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            model: Model::default(),
            fast_damping: 0.08,
            damping_knee: 0.2,
            psi: 5.3,
            regulator: Regulator::default(),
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

    /// Damping d(θ̇) = d_fast + (d − d_fast)/(1 + (θ̇/v_knee)²) (N·m·s/rad).
    #[inline]
    pub fn damping(&self, theta_dot: f64) -> f64 {
        let x = theta_dot / self.damping_knee;
        self.fast_damping + (self.model.identified.d - self.fast_damping) / (1.0 + x * x)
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
}

impl PlantParams {
    /// θ̈ and the total contact force (N) at a state.
    #[inline]
    pub fn acceleration(&self, s: &State, inp: &Inputs) -> (f64, f64) {
        let m = &self.model;
        let g = &m.geometry;
        let r_s = inp.bend.r_s(s.theta);
        // One evaluation of the arm serves the inertia, M′, G, the tip position and the tip Jacobian (SPEC §1–2).
        let terms = softsmart_model::ArmTerms::new(g, s.theta, r_s);
        let (a, inertia, m_prime, gravity) = (terms.arm, terms.inertia, terms.inertia_derivative, terms.gravity_torque);
        let r = inp.bend.map;
        let u = r[0] * s.p[0] + r[1] * s.p[1] + r[2] * s.p[2];
        let (mut force, mut tau) = (0.0, 0.0);
        if !inp.obstacles.is_empty() {
            let (pos, jac) = crate::obstacle::tip_from_arm(&a);
            for o in inp.obstacles {
                let (f, t) = o.contact(inp.t, pos, jac, s.theta_dot);
                force += f;
                tau += t;
            }
        }
        let torque = m.identified.alpha * u
            - 0.5 * m_prime * s.theta_dot * s.theta_dot
            - gravity
            - m.identified.k * s.theta
            - self.damping(s.theta_dot) * s.theta_dot
            + tau;
        (torque / inertia, force)
    }

    #[inline]
    fn tau_p(&self, c: f64, p: f64) -> f64 {
        if c > p { self.regulator.tau_fill } else { self.regulator.tau_vent }
    }

    /// Time derivative of the state (the velocity, the acceleration, the pressure rates).
    #[inline]
    pub fn derivative(&self, s: &State, inp: &Inputs) -> [f64; 5] {
        let (a, _) = self.acceleration(s, inp);
        let mut out = [s.theta_dot, a, 0.0, 0.0, 0.0];
        for i in 0..3 {
            out[2 + i] = match inp.pressure_rate {
                Some(r) => r[i],
                None => (inp.command[i] - s.p[i]) / self.tau_p(inp.command[i], s.p[i]),
            };
        }
        out
    }

    /// The Jacobian approximation W of the ROS2 step at `y`: the acceleration row differentiated numerically
    /// in θ and θ̇ and exactly in p, the pressure rows diagonal (−1/τ).
    pub fn jacobian(&self, y: &State, inp: &Inputs) -> Jacobian {
        let (a0, _) = self.acceleration(y, inp);
        let eps_t = 1e-7 * (1.0 + y.theta.abs());
        let eps_v = 1e-6 * (1.0 + y.theta_dot.abs());
        let a_theta = (self.acceleration(&State { theta: y.theta + eps_t, ..*y }, inp).0 - a0) / eps_t;
        let a_omega = (self.acceleration(&State { theta_dot: y.theta_dot + eps_v, ..*y }, inp).0 - a0) / eps_v;
        let m = &self.model;
        let inertia = softsmart_model::inertia(&m.geometry, y.theta, inp.bend.r_s(y.theta));
        let r = inp.bend.map;
        let b = core::array::from_fn(|i| m.identified.alpha * r[i] / inertia);
        let lam = core::array::from_fn(|i| match inp.pressure_rate {
            Some(_) => 0.0,
            None => -1.0 / self.tau_p(inp.command[i], y.p[i]),
        });
        Jacobian { a_theta, a_omega, b, lam }
    }

    /// One step of ROS2 (Verwer et al. 1999), a 2-stage Rosenbrock-W method with γ = 1 + 1/√2: second order for
    /// any Jacobian approximation W and L-stable, so the fast velocity mode (d/M ≈ 10³ s⁻¹) and stiff contacts are
    /// damped at steps far beyond an explicit method's limit (RK4: 2.8/(d/M) ≈ 3 ms). Because any W keeps the
    /// order, the runner evaluates W once per segment (the inputs are constant there) and reuses it.
    /// (I − γhW)k₁ = F(y); (I − γhW)k₂ = F(y + h·k₁) − 2k₁; y⁺ = y + h(3k₁ + k₂)/2.
    /// The linear systems are solved by eliminating the (diagonal) pressure rows, then a 2×2 solve.
    pub fn ros2_step_with(&self, y: &State, h: f64, inp: &Inputs, w: &Jacobian) -> State {
        const GAMMA: f64 = 1.0 + core::f64::consts::FRAC_1_SQRT_2;
        let gh = GAMMA * h;
        let (m01, m10, m11) = (-gh, -gh * w.a_theta, 1.0 - gh * w.a_omega);
        let det = m11 - m01 * m10;
        let solve = |rhs: [f64; 5]| -> [f64; 5] {
            let mut x = [0.0; 5];
            let mut coupling = 0.0;
            for i in 0..3 {
                x[2 + i] = rhs[2 + i] / (1.0 - gh * w.lam[i]);
                coupling += w.b[i] * x[2 + i];
            }
            // [1, −γh; −γh·a_θ, 1 − γh·a_ω]·[x0, x1] = [rhs0, rhs1 + γh·Σ b_i x_i]
            let (r0, r1) = (rhs[0], rhs[1] + gh * coupling);
            x[0] = (r0 * m11 - m01 * r1) / det;
            x[1] = (r1 - m10 * r0) / det;
            x
        };
        let k1 = solve(self.derivative(y, inp));
        let f1 = self.derivative(&add(y, &k1, h), inp);
        let k2 = solve(core::array::from_fn(|i| f1[i] - 2.0 * k1[i]));
        let k: [f64; 5] = core::array::from_fn(|i| 1.5 * k1[i] + 0.5 * k2[i]);
        add(y, &k, h)
    }

    /// [`Self::ros2_step_with`] with W evaluated at `y`.
    pub fn ros2_step(&self, y: &State, h: f64, inp: &Inputs) -> State {
        let w = self.jacobian(y, inp);
        self.ros2_step_with(y, h, inp, &w)
    }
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

#[inline]
fn add(y: &State, k: &[f64; 5], h: f64) -> State {
    State {
        theta: y.theta + h * k[0],
        theta_dot: y.theta_dot + h * k[1],
        p: [y.p[0] + h * k[2], y.p[1] + h * k[3], y.p[2] + h * k[4]],
    }
}
