//! Test fixtures: a plant of eq. 4 with its own (true) parameters, integrated with RK4 at 1e-4 s
//! (d/M ≈ 10³ s⁻¹, so RK4's stability limit is ≈ 2.8e-3 s: 1e-4 s is well inside and accurate to ≈ 1e-12 rad
//! per tick), pressures applied instantly, and a scripted external torque.

#![allow(dead_code)]

use softsmart_control::{Controller, Measurement, Mode, Output, RefSample};
use softsmart_model::{Model, pressure_map};

pub const PSI: f64 = 5.3;
pub const PERIOD: f64 = 0.01;

/// External torque τ_ext(t, θ, θ̇) (N·m).
pub type Torque = dyn Fn(f64, f64, f64) -> f64;

pub struct Plant {
    pub model: Model,
    pub theta: f64,
    pub theta_dot: f64,
    pub t: f64,
    pub p: [f64; 3],
}

impl Plant {
    pub fn new(model: Model, theta: f64) -> Self {
        Self { model, theta, theta_dot: 0.0, t: 0.0, p: [0.006; 3] }
    }

    fn acc(&self, t: f64, th: f64, w: f64, tau: &Torque) -> f64 {
        let r = pressure_map(PSI);
        let u = r[0] * self.p[0] + r[1] * self.p[1] + r[2] * self.p[2];
        let r_s = self.model.signed_offset(PSI, th);
        self.model.acceleration(th, w, r_s, u, tau(t, th, w))
    }

    /// Advances by `dt` with the current pressures.
    pub fn advance(&mut self, dt: f64, tau: &Torque) {
        let n = (dt / 1e-4).round().max(1.0) as usize;
        let h = dt / n as f64;
        for _ in 0..n {
            let (t, x, v) = (self.t, self.theta, self.theta_dot);
            let k1 = (v, self.acc(t, x, v, tau));
            let k2 = (v + 0.5 * h * k1.1, self.acc(t + 0.5 * h, x + 0.5 * h * k1.0, v + 0.5 * h * k1.1, tau));
            let k3 = (v + 0.5 * h * k2.1, self.acc(t + 0.5 * h, x + 0.5 * h * k2.0, v + 0.5 * h * k2.1, tau));
            let k4 = (v + h * k3.1, self.acc(t + h, x + h * k3.0, v + h * k3.1, tau));
            self.theta += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            self.theta_dot += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            self.t += h;
        }
    }

    pub fn measurement(&self) -> Measurement {
        Measurement { t: self.t, theta: self.theta, psi: PSI, pressures: self.p }
    }
}

/// One logged tick of a closed-loop run.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    pub t: f64,
    pub theta: f64,
    pub theta_dot: f64,
    pub reference: RefSample,
    pub out: Output,
    pub tau_ext: f64,
}

/// Runs `ctl` on `plant` for `seconds` at 100 Hz with zero-order hold.
pub fn run(
    ctl: &mut impl Controller,
    plant: &mut Plant,
    seconds: f64,
    reference: &dyn Fn(f64) -> RefSample,
    tau: &Torque,
) -> Vec<Tick> {
    let n = (seconds / PERIOD).round() as usize;
    let mut log = Vec::with_capacity(n);
    for _ in 0..n {
        let m = plant.measurement();
        let r = reference(m.t);
        let out = ctl.step(&m, &r).expect("controller step");
        log.push(Tick {
            t: m.t,
            theta: plant.theta,
            theta_dot: plant.theta_dot,
            reference: r,
            out,
            tau_ext: tau(m.t, plant.theta, plant.theta_dot),
        });
        plant.p = out.command.pressures;
        plant.advance(PERIOD, tau);
    }
    log
}

/// The sequence of distinct modes visited.
pub fn mode_sequence(log: &[Tick]) -> Vec<Mode> {
    let mut v: Vec<Mode> = Vec::new();
    for t in log {
        if v.last() != Some(&t.out.telemetry.mode) {
            v.push(t.out.telemetry.mode);
        }
    }
    v
}

pub fn constant(theta: f64) -> impl Fn(f64) -> RefSample {
    move |_| RefSample { theta, theta_dot: 0.0, theta_ddot: 0.0 }
}

pub fn no_torque() -> Box<Torque> {
    Box::new(|_, _, _| 0.0)
}

/// A stiff wall at `theta_w` (the arm moves toward negative θ into it), present while `present(t)`:
/// τ = K·(θ_w − θ) − c·θ̇ while penetrating and pushing.
pub fn wall(theta_w: f64, stiffness: f64, present: impl Fn(f64) -> bool + 'static) -> Box<Torque> {
    Box::new(
        move |t, th, w| {
            if present(t) && th < theta_w { (stiffness * (theta_w - th) - 0.05 * w).max(0.0) } else { 0.0 }
        },
    )
}
