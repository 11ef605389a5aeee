//! The nonlinear disturbance observer and SMC+NDOB (eq. 8–14, SPEC §5).

use crate::law::{Allocated, Front, Tick, allocate, sat};
use crate::settings::{ObserverForm, ObserverInput};
use crate::{ControlError, Controller, Measurement, Mode, Output, RefSample, Settings, Telemetry};

/// Δ̂ = z + k_w·σ with ż from the chosen form (eq. 9, 13). Explicit Euler per update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observer {
    /// Observer state z (rad/s²).
    pub z: f64,
}

/// The sliding-mode law of eq. 10 at one tick, against the tracked reference θ_a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    /// e = θ − θ_a (rad).
    pub e: f64,
    /// ė (rad/s).
    pub e_dot: f64,
    /// σ = ė + λe (rad/s).
    pub sigma: f64,
    /// Δ̂ (rad/s²).
    pub disturbance_estimate: f64,
    /// u_eq, u_s, u_n and their sum u (MPa).
    pub u_eq: f64,
    /// Switching part.
    pub u_s: f64,
    /// Disturbance compensation.
    pub u_n: f64,
    /// Total.
    pub u: f64,
    /// θ̈_a (rad/s²).
    pub theta_ddot_a: f64,
    /// Switching gain η (rad/s²).
    pub eta: f64,
}

impl Observer {
    /// Δ̂ = z + k_w·σ.
    #[inline]
    pub fn disturbance_estimate(&self, s: &Settings, sigma: f64) -> f64 {
        self.z + s.observer.k_w * sigma
    }

    /// The law of eq. 10 tracking `a` (θ_a and its derivatives) with this observer's estimate.
    pub fn law(&self, s: &Settings, k: &Tick, theta: f64, a: &RefSample) -> Law {
        let lambda = s.law.lambda;
        let e = theta - a.theta;
        let e_dot = k.theta_dot - a.theta_dot;
        let sigma = e_dot + lambda * e;
        let d_hat = self.disturbance_estimate(s, sigma);
        let u_eq = (-k.f - lambda * e_dot + a.theta_ddot - s.law.k_sf * sigma) / k.b;
        let u_n = -d_hat / k.b;
        let u_s = -s.law.eta * sat(sigma, s.law.mu) / k.b;
        Law {
            e,
            e_dot,
            sigma,
            disturbance_estimate: d_hat,
            u_eq,
            u_s,
            u_n,
            u: u_eq + u_s + u_n,
            theta_ddot_a: a.theta_ddot,
            eta: s.law.eta,
        }
    }

    /// One observer update over `dt` after the command `alloc` was computed from `law`.
    pub fn update(&mut self, s: &Settings, k: &Tick, law: &Law, alloc: &Allocated) {
        let k_w = s.observer.k_w;
        let d_hat = self.disturbance_estimate(s, law.sigma);
        let u_in = observer_input(s, law, alloc);
        let z_dot = match s.observer.form {
            ObserverForm::General => -k_w * (s.law.lambda * law.e_dot - law.theta_ddot_a + k.f + k.b * u_in + d_hat),
            // b(u_n + u_s) with the chosen input: u_in − u_eq (= u_n + u_s exactly when commanded).
            ObserverForm::Eq13 => -k_w * (-s.law.k_sf * law.sigma + k.b * (u_in - law.u_eq) + d_hat),
            ObserverForm::Authors0531 => -k_w * (k.b * (u_in - law.u_eq) + d_hat),
        };
        self.z += k.dt * z_dot;
    }
}

/// SMC with the NDOB and no switching: always tracks θ_d.
#[derive(Debug, Clone)]
pub struct SmcNdob {
    settings: Settings,
    front: Front,
    observer: Observer,
}

impl SmcNdob {
    /// From validated settings.
    pub fn new(settings: &Settings) -> Result<Self, ControlError> {
        settings.validate()?;
        settings.check_sampled_loop(settings.law.k_sf)?;
        Ok(Self { settings: *settings, front: Front::new(settings), observer: Observer::default() })
    }

    /// The observer's state.
    pub fn observer(&self) -> &Observer {
        &self.observer
    }
}

/// The input the observer is fed (`observer.input`).
pub(crate) fn observer_input(s: &Settings, law: &Law, alloc: &Allocated) -> f64 {
    match s.observer.input {
        ObserverInput::Applied => alloc.u_applied,
        ObserverInput::Commanded => law.u,
        ObserverInput::Measured => alloc.u_measured,
    }
}

/// M·b·u_in, the torque the nominal model credits the observer's input with (N·m).
pub(crate) fn input_torque(s: &Settings, k: &Tick, law: &Law, alloc: &Allocated) -> f64 {
    k.dynamics.inertia * k.b * observer_input(s, law, alloc)
}

/// Fills the telemetry common to SMC+NDOB and SMART.
pub(crate) fn telemetry(
    k: &Tick,
    law: &Law,
    alloc: &Allocated,
    error: f64,
    tau_post: f64,
    mode: Mode,
    theta_a: f64,
) -> Telemetry {
    Telemetry {
        theta_dot: k.theta_dot,
        error,
        sliding_surface: law.sigma,
        disturbance_estimate: law.disturbance_estimate,
        tau_hat: k.dynamics.inertia * law.disturbance_estimate,
        tau_hat_post: tau_post,
        u_eq: law.u_eq,
        u_s: law.u_s,
        u_n: law.u_n,
        u: law.u,
        u_applied: alloc.u_applied,
        eta: law.eta,
        mode,
        theta_a,
        r_s: k.r_s,
        inertia: k.dynamics.inertia,
        detector_statistic: 0.0,
        input_torque: 0.0,
    }
}

impl Controller for SmcNdob {
    fn step(&mut self, m: &Measurement, r: &RefSample) -> Result<Output, ControlError> {
        let s = &self.settings;
        let k = self.front.begin(s, m)?;
        let mut law = self.observer.law(s, &k, m.theta, r);
        let mut alloc = allocate(s, law.u, m)?;
        for i in 0..s.observer.updates_in_tracking {
            if i > 0 && s.observer.recompute_law {
                law = self.observer.law(s, &k, m.theta, r);
                alloc = allocate(s, law.u, m)?;
            }
            self.observer.update(s, &k, &law, &alloc);
        }
        let tau_post = k.dynamics.inertia * self.observer.disturbance_estimate(s, law.sigma);
        let mut t = telemetry(&k, &law, &alloc, law.e, tau_post, Mode::Tracking, r.theta);
        t.input_torque = input_torque(s, &k, &law, &alloc);
        Ok(Output { command: alloc.command, telemetry: t })
    }

    fn reset(&mut self) {
        self.front.reset();
        self.observer = Observer::default();
    }
}
