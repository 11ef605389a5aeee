//! What every controller does each tick before and after its law: time step, velocity, model terms
//! (SPEC §3), the switching function, and allocation of u to chamber 1 (SPEC §2).

use softsmart_model::{Dynamics, allocate_chamber1};

use crate::interface::check_measurement;
use crate::settings::{Feedforward, SwitchingFunction};
use crate::{Command, ControlError, Measurement, Settings, VelocityEstimator};

/// sat(σ/μ) = sign σ if |σ| > μ, else σ/μ (eq. 10).
#[inline]
pub fn sat(sigma: f64, mu: f64) -> f64 {
    (sigma / mu).clamp(-1.0, 1.0)
}

/// sign(σ), with sign(0) = 0.
#[inline]
pub fn sign(sigma: f64) -> f64 {
    if sigma > 0.0 {
        1.0
    } else if sigma < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The switching function chosen in the settings.
#[inline]
pub fn switching(s: &Settings, sigma: f64) -> f64 {
    match s.law.switching {
        SwitchingFunction::Sign => sign(sigma),
        SwitchingFunction::Sat => sat(sigma, s.law.mu),
    }
}

/// The state of one tick as the law sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Time step since the previous tick (s), bounded to 5 control periods.
    pub dt: f64,
    /// Estimated θ̇ (rad/s).
    pub theta_dot: f64,
    /// Signed offset (m).
    pub r_s: f64,
    /// Model terms at (θ, θ̇).
    pub dynamics: Dynamics,
    /// f as the law uses it (the paper's, or flipped by the authors' quirk) (rad/s²).
    pub f: f64,
    /// b = α0/M (rad/s² per MPa).
    pub b: f64,
}

/// Time keeping, velocity estimation and the nominal model's own state, shared by all controllers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Front {
    velocity: VelocityEstimator,
    last_t: Option<f64>,
    /// The hysteresis of a model of that class (`Terms::k_h` > 0): the play operator's z (rad) and the set θ_s
    /// (rad), from the first measurement, taken as a rest at zero input with the slider at its edge, as
    /// identification takes each trial's start (`softsmart_ident::fit`). The fabric's state: it survives `reset`.
    hysteresis: Option<(f64, f64)>,
}

impl Front {
    /// From settings.
    pub fn new(s: &Settings) -> Self {
        Self { velocity: VelocityEstimator::new(&s.velocity), last_t: None, hysteresis: None }
    }

    /// The hysteresis's torque on the arm (N·m) at `theta`, −k_h·(θ − z) + k·θ_s, its state moved to `theta`;
    /// 0 for a model without one.
    fn hysteresis_torque(&mut self, s: &Settings, theta: f64, r_s: f64) -> f64 {
        let t = s.model.terms;
        if t.k_h <= 0.0 {
            return 0.0;
        }
        let k = s.model.identified.k;
        let (z, theta_s) = self.hysteresis.get_or_insert_with(|| {
            let g = s.model.dynamics(theta, 0.0, r_s).gravity_torque;
            let z0 = theta - t.play;
            (z0, theta + (g + t.k_h * (theta - z0)) / k)
        });
        *z = z.clamp(theta - t.play, theta + t.play);
        -t.k_h * (theta - *z) + k * *theta_s
    }

    /// Forgets the past.
    pub fn reset(&mut self) {
        self.velocity.reset();
        self.last_t = None;
    }

    /// Validates the measurement and evaluates the model at it.
    pub fn begin(&mut self, s: &Settings, m: &Measurement) -> Result<Tick, ControlError> {
        check_measurement(m)?;
        let dt = match self.last_t {
            None => s.period,
            Some(prev) if m.t <= prev => return Err(ControlError::TimeNotIncreasing { t: m.t, previous: prev }),
            // A stalled clock integrates as at most five periods: the observer's explicit update is
            // stable for k_w·dt < 2, and nothing was learned during the stall.
            Some(prev) => (m.t - prev).min(5.0 * s.period),
        };
        self.last_t = Some(m.t);
        let theta_dot = self.velocity.update(m.t, m.theta);
        let r_s = s.model.signed_offset(m.psi, m.theta);
        let mut dynamics = s.model.dynamics(m.theta, theta_dot, r_s);
        dynamics.f += self.hysteresis_torque(s, m.theta, r_s) / dynamics.inertia;
        // f of eq. 5 with only the fraction c_d of d0·θ̇ cancelled (c_d = 1: the paper).
        let f = dynamics.f + (1.0 - s.law.damping_compensation) * s.model.identified.d * theta_dot / dynamics.inertia;
        let f = match s.law.feedforward {
            Feedforward::Paper => f,
            Feedforward::Flipped => -f,
        };
        Ok(Tick { dt, theta_dot, r_s, dynamics, f, b: dynamics.b })
    }
}

/// The allocated command with the inputs it realises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated {
    /// What to send.
    pub command: Command,
    /// The input realised by the clamped command (MPa, in the law's units).
    pub u_applied: f64,
    /// The input realised by the measured pressures (MPa, in the law's units).
    pub u_measured: f64,
}

/// Solves u for p1 with the measured p2, p3 and clamps (SPEC §2); p2, p3 are commanded to p_min.
/// With the authors' `divide_by_alpha` quirk, u/α0 is allocated and the realised inputs scaled back by α0.
pub fn allocate(s: &Settings, u: f64, m: &Measurement) -> Result<Allocated, ControlError> {
    let scale = if s.law.divide_by_alpha { s.model.identified.alpha } else { 1.0 };
    if !u.is_finite() {
        return Err(ControlError::NonFiniteMeasurement { field: "computed input u (MPa)", value: u });
    }
    let a = allocate_chamber1(u / scale, m.psi, m.pressures[1], m.pressures[2], &s.limits)?;
    let r = a.map;
    let u_measured = scale * (r[0] * m.pressures[0] + r[1] * m.pressures[1] + r[2] * m.pressures[2]);
    Ok(Allocated {
        command: Command {
            pressures: [a.p1, s.limits.p_min, s.limits.p_min],
            clamp: a.clamp,
            p1_unclamped: a.p1_requested,
        },
        u_applied: scale * a.u_applied,
        u_measured,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use softsmart_model::Terms;

    /// A nominal model of the hysteresis class: its first measurement is a rest at zero input (f = 0 at θ̇ = 0, to
    /// round-off); the slider, starting at its edge θ(0) − w, stays while θ moves inside the play and follows at
    /// θ + w once θ drags it down.
    #[test]
    fn the_hysteresis_state_starts_at_rest_and_follows_the_play_operator() {
        let mut s = Settings::default();
        s.model.terms = Terms { k_h: 0.05, play: 0.1, ..Terms::default() };
        let mut front = Front::new(&s);
        let m = |t: f64, theta: f64| Measurement { t, theta, psi: 5.3, pressures: [0.006; 3] };
        let k0 = front.begin(&s, &m(0.0, -0.1)).unwrap();
        assert!(k0.f.abs() < 1e-9, "f at the first pose: {}", k0.f);
        let slider = |front: &Front| front.hysteresis.unwrap().0;
        // Inside the play (the slider starts at its lower edge, θ(0) − w) the slider does not move.
        front.begin(&s, &m(0.01, -0.15)).unwrap();
        assert!((slider(&front) - (-0.2)).abs() < 1e-15);
        // Dragged down past it, the slider follows at θ + w.
        front.begin(&s, &m(0.02, -0.35)).unwrap();
        assert!((slider(&front) - (-0.25)).abs() < 1e-15);
        // A model without hysteresis has no such state.
        let plain = Settings::default();
        let mut f2 = Front::new(&plain);
        f2.begin(&plain, &m(0.0, -0.1)).unwrap();
        assert!(f2.hysteresis.is_none());
    }
}
