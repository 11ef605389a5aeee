//! Velocity estimation from the motion-capture angle (SPEC §7: the authors used a raw difference).

use crate::settings::{VelocityKind, VelocitySettings};

/// Estimates θ̇ from successive (t, θ) samples. No allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityEstimator {
    kind: VelocityKind,
    alpha: f64,
    beta: f64,
    last: Option<(f64, f64)>,
    theta: f64,
    theta_dot: f64,
}

/// Steady-state gains (α, β) of the Kalman filter of a constant-velocity model with white acceleration
/// noise σ_a sampled every T and measurement noise σ_v (Kalata 1984): tracking index λ = σ_a·T²/σ_v,
/// r = (4 + λ − √(8λ + λ²))/4, α = 1 − r², β = 2(2 − α) − 4√(1 − α).
pub fn alpha_beta_gains(measurement_noise: f64, acceleration_noise: f64, period: f64) -> (f64, f64) {
    let lambda = acceleration_noise * period * period / measurement_noise;
    let r = (4.0 + lambda - (8.0 * lambda + lambda * lambda).sqrt()) / 4.0;
    let alpha = 1.0 - r * r;
    let beta = 2.0 * (2.0 - alpha) - 4.0 * (1.0 - alpha).sqrt();
    (alpha, beta)
}

impl VelocityEstimator {
    /// From settings.
    pub fn new(s: &VelocitySettings) -> Self {
        let (alpha, beta) = alpha_beta_gains(s.measurement_noise, s.acceleration_noise, s.period);
        Self { kind: s.estimator, alpha, beta, last: None, theta: 0.0, theta_dot: 0.0 }
    }

    /// The filter gains (α, β) (only used by the α-β estimator).
    pub fn gains(&self) -> (f64, f64) {
        (self.alpha, self.beta)
    }

    /// Forgets the past.
    pub fn reset(&mut self) {
        self.last = None;
        self.theta_dot = 0.0;
    }

    /// Feeds one sample taken at `t` (s), returns the θ̇ estimate (rad/s). The first sample gives 0.
    /// A sample at a time not after the previous one is ignored (the previous estimate is returned).
    pub fn update(&mut self, t: f64, theta: f64) -> f64 {
        let Some((t0, theta0)) = self.last else {
            self.last = Some((t, theta));
            self.theta = theta;
            self.theta_dot = 0.0;
            return 0.0;
        };
        let dt = t - t0;
        if dt <= 0.0 {
            return self.theta_dot;
        }
        match self.kind {
            VelocityKind::Raw => {
                self.theta_dot = (theta - theta0) / dt;
                self.theta = theta;
            }
            VelocityKind::AlphaBeta => {
                let predicted = self.theta + dt * self.theta_dot;
                let residual = theta - predicted;
                self.theta = predicted + self.alpha * residual;
                self.theta_dot += self.beta / dt * residual;
            }
        }
        self.last = Some((t, theta));
        self.theta_dot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_are_stable_and_limits_make_sense() {
        for &(sv, sa) in &[(1e-4, 1.0), (1e-3, 50.0), (2e-3, 50.0), (1e-5, 1e4)] {
            let (a, b) = alpha_beta_gains(sv, sa, 0.01);
            // Jury stability of the α-β filter: 0 < α < 1, 0 < β < 4 − 2α.
            assert!(a > 0.0 && a < 1.0 && b > 0.0 && b < 4.0 - 2.0 * a, "{a} {b}");
        }
        // Noisy measurements → small gains; clean ones → α → 1.
        assert!(alpha_beta_gains(1.0, 1.0, 0.01).0 < 0.05);
        assert!(alpha_beta_gains(1e-9, 1.0, 0.01).0 > 0.99);
    }

    #[test]
    fn both_track_a_ramp_exactly_after_transients() {
        for kind in [VelocityKind::Raw, VelocityKind::AlphaBeta] {
            let s = VelocitySettings { estimator: kind, ..VelocitySettings::default() };
            let mut v = VelocityEstimator::new(&s);
            let mut est = 0.0;
            for k in 0..2000 {
                let t = k as f64 * 0.01;
                est = v.update(t, 0.3 - 0.5 * t);
            }
            assert!((est + 0.5).abs() < 1e-9, "{kind:?}: {est}");
        }
    }
}
