//! Baseline sliding-mode controller (eq. 6–7, SPEC §4).

use crate::law::{Front, allocate, switching};
use crate::settings::BoundFactor;
use crate::{ControlError, Controller, Measurement, Mode, Output, RefSample, Settings, Telemetry};

/// The SMC of eq. 7: u = b⁻¹(θ̈_d − λė − f − η·sgn σ), η recomputed every step from eq. 7 when
/// `eta_bound.adaptive`: η = (α_m·|λė − θ̈_d + f| + K_m|θ|/M + D_m|θ̇|/M + τ_m/M)·c + ε, with
/// c = 1/(1 + α_m) (paper) or 1/(1 − α_m) (robust), as `eta_bound.factor` says.
#[derive(Debug, Clone)]
pub struct Smc {
    settings: Settings,
    front: Front,
}

impl Smc {
    /// From validated settings.
    pub fn new(settings: &Settings) -> Result<Self, ControlError> {
        settings.validate()?;
        Ok(Self { settings: *settings, front: Front::new(settings) })
    }

    /// The bound factor c in use.
    pub fn bound_factor(&self) -> f64 {
        let am = self.settings.model.identified.alpha_relative_bound();
        match self.settings.eta_bound.factor {
            BoundFactor::Paper => 1.0 / (1.0 + am),
            BoundFactor::Robust => 1.0 / (1.0 - am),
        }
    }
}

impl Controller for Smc {
    fn step(&mut self, m: &Measurement, r: &RefSample) -> Result<Output, ControlError> {
        let s = &self.settings;
        let k = self.front.begin(s, m)?;
        let lambda = s.law.lambda;
        let e = m.theta - r.theta;
        let e_dot = k.theta_dot - r.theta_dot;
        let sigma = e_dot + lambda * e;
        let inertia = k.dynamics.inertia;
        let eta = if s.eta_bound.adaptive {
            let id = &s.model.identified;
            (id.alpha_relative_bound() * (lambda * e_dot - r.theta_ddot + k.f).abs()
                + id.k_bound * m.theta.abs() / inertia
                + id.d_bound * k.theta_dot.abs() / inertia
                + s.eta_bound.tau_m / inertia)
                * self.bound_factor()
                + s.eta_bound.epsilon
        } else {
            s.law.eta
        };
        let u_eq = (r.theta_ddot - lambda * e_dot - k.f) / k.b;
        let u_s = -eta * switching(s, sigma) / k.b;
        let u = u_eq + u_s;
        let a = allocate(s, u, m)?;
        Ok(Output {
            command: a.command,
            telemetry: Telemetry {
                theta_dot: k.theta_dot,
                error: e,
                sliding_surface: sigma,
                u_eq,
                u_s,
                u,
                u_applied: a.u_applied,
                eta,
                mode: Mode::Tracking,
                theta_a: r.theta,
                r_s: k.r_s,
                inertia,
                ..Telemetry::default()
            },
        })
    }

    fn reset(&mut self) {
        self.front.reset();
    }
}
