//! Terms of eq. 4 beyond constant k, d and α: the model classes of identification (issue 12). All zero is the
//! paper's model. Each keeps eq. 5 control-affine, θ̈ = f(θ, θ̇) + b(θ)·u, so the controllers' nominal model can
//! carry them unchanged:
//! - a cubic spring, τ_k = k·θ + k₃·θ³ (a stiffness that depends on the bending angle);
//! - a gain that depends on the angle, τ_u = α·(1 + a_θ·θ)·u. It is also a stiffness that depends on the pressure:
//!   α·u − (k + k_u·u)·θ with k_u = −α·a_θ;
//! - damping that falls with speed, d(θ̇) = d_fast + (d − d_fast)/(1 + (θ̇/v_knee)²), as the simulator's plant has
//!   (SPEC §8); v_knee = 0 is the constant d;
//! - hysteresis: a stop element, a spring k_h in series with a slider of play ±w, torque −k_h·(θ − z) with z the
//!   play operator of θ (a one-element Prandtl–Ishlinskii model). It has a state, z, with the fabric's set θ_s:
//!   the plant (`softsmart_sim::plant::Hysteresis`, also identification's) and the controllers' front end
//!   (`softsmart_control::law::Front`) carry it.

use serde::{Deserialize, Serialize};

use crate::ModelError;

/// The terms beyond constant k, d, α (units beside each field). The default, all zero, is the paper's model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Terms {
    /// Cubic stiffness k₃ (N·m/rad³): the spring torque is k·θ + k₃·θ³.
    pub k3: f64,
    /// Angle dependence of the gain a_θ (1/rad): the input torque is α·(1 + a_θ·θ)·u.
    pub alpha_theta: f64,
    /// Damping at speed d_fast (N·m·s/rad), used when `v_knee` > 0.
    pub d_fast: f64,
    /// Speed at which the damping has fallen halfway from d to d_fast (rad/s); 0: constant d.
    pub v_knee: f64,
    /// Stiffness of the hysteresis's stop element k_h (N·m/rad): a spring in series with a slider, torque
    /// −k_h·(θ − z), z the play operator of θ; 0: none.
    pub k_h: f64,
    /// The slider's play ±w (rad): the half-width of the play operator.
    pub play: f64,
    /// The regulator's lag τ_u (s) between the commanded input and the chamber's, for a model identified from the
    /// commanded pressure alone; 0: the input is measured. The simulator's regulator and the controllers' observer
    /// (fed the measured pressure) have their own.
    pub input_lag: f64,
}

impl Terms {
    /// Checks every field: finite, the gain positive for |θ| ≤ π (|a_θ| < 1/π), d_fast and v_knee ≥ 0.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &'static str, value: f64, expected: &'static str| {
            Err(ModelError::InvalidParameter { field, value, expected })
        };
        if !self.k3.is_finite() {
            return bad("terms.k3", self.k3, "a finite cubic stiffness in N*m/rad^3");
        }
        if !self.alpha_theta.is_finite() || self.alpha_theta.abs() >= core::f64::consts::FRAC_1_PI {
            return bad("terms.alpha_theta", self.alpha_theta, "|a_theta| < 1/pi 1/rad, so the gain stays positive");
        }
        if !self.d_fast.is_finite() || self.d_fast < 0.0 {
            return bad("terms.d_fast", self.d_fast, "a finite damping >= 0 N*m*s/rad");
        }
        if !self.v_knee.is_finite() || self.v_knee < 0.0 {
            return bad("terms.v_knee", self.v_knee, "a finite speed >= 0 rad/s (0: constant damping)");
        }
        if !self.k_h.is_finite() || self.k_h < 0.0 {
            return bad("terms.k_h", self.k_h, "a finite stiffness >= 0 N*m/rad (0: no hysteresis)");
        }
        if !self.play.is_finite() || self.play < 0.0 {
            return bad("terms.play", self.play, "a finite play >= 0 rad");
        }
        if !self.input_lag.is_finite() || self.input_lag < 0.0 {
            return bad("terms.input_lag", self.input_lag, "a finite lag >= 0 s (0: the measured input)");
        }
        Ok(())
    }

    /// Whether these are the paper's terms (all zero).
    pub fn is_constant(&self) -> bool {
        *self == Self::default()
    }

    /// The spring torque k·θ + k₃·θ³ (N·m) and its θ-derivative (N·m/rad).
    #[inline]
    pub fn spring(&self, k: f64, theta: f64) -> (f64, f64) {
        let t2 = theta * theta;
        (k * theta + self.k3 * t2 * theta, k + 3.0 * self.k3 * t2)
    }

    /// The gain α·(1 + a_θ·θ) (N·m/MPa) and its θ-derivative.
    #[inline]
    pub fn gain(&self, alpha: f64, theta: f64) -> (f64, f64) {
        (alpha * (1.0 + self.alpha_theta * theta), alpha * self.alpha_theta)
    }

    /// The damping torque d(θ̇)·θ̇ (N·m) and its θ̇-derivative (N·m·s/rad), for the slow-motion damping `d`.
    #[inline]
    pub fn damping(&self, d: f64, theta_dot: f64) -> (f64, f64) {
        if self.v_knee <= 0.0 {
            return (d * theta_dot, d);
        }
        let x = theta_dot / self.v_knee;
        let q = 1.0 + x * x;
        let value = (self.d_fast + (d - self.d_fast) / q) * theta_dot;
        // d(d(θ̇)·θ̇)/dθ̇ = d_fast + (d − d_fast)(1 − x²)/(1 + x²)².
        (value, self.d_fast + (d - self.d_fast) * (1.0 - x * x) / (q * q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_terms_are_the_constant_model_and_derivatives_match_differences() {
        let z = Terms::default();
        assert!(z.is_constant());
        assert_eq!(z.spring(0.7, -0.3), (0.7 * -0.3, 0.7));
        assert_eq!(z.gain(1.7, -0.3), (1.7, 0.0));
        assert_eq!(z.damping(1.1, 0.4), (1.1 * 0.4, 1.1));
        let t = Terms { k3: 0.4, alpha_theta: -0.2, d_fast: 0.08, v_knee: 0.2, ..z };
        t.validate().unwrap();
        let h = 1e-6;
        // Central differences: O(h²) ≈ 1e-12 of terms of order 1; tolerance 1e-8.
        for x in [-0.9, -0.3, 0.0, 0.2, 1.1] {
            let ds = (t.spring(0.7, x + h).0 - t.spring(0.7, x - h).0) / (2.0 * h);
            assert!((ds - t.spring(0.7, x).1).abs() < 1e-8);
            let dg = (t.gain(1.7, x + h).0 - t.gain(1.7, x - h).0) / (2.0 * h);
            assert!((dg - t.gain(1.7, x).1).abs() < 1e-8);
            let dd = (t.damping(1.1, x + h).0 - t.damping(1.1, x - h).0) / (2.0 * h);
            assert!((dd - t.damping(1.1, x).1).abs() < 1e-8);
        }
        // The damping falls from d at rest to d_fast at speed, halfway at the knee.
        assert!((t.damping(1.1, 1e-9).0 / 1e-9 - 1.1).abs() < 1e-9);
        assert!((t.damping(1.1, 0.2).0 / 0.2 - (0.08 + 0.51)).abs() < 1e-12);
        assert!((t.damping(1.1, 100.0).0 / 100.0 - 0.08).abs() < 1e-4);
        let hysteretic = crate::Model { terms: Terms { k_h: 0.1, play: 0.1, ..z }, ..crate::Model::default() };
        hysteretic.validate().unwrap();
        let no_spring =
            crate::Model { identified: crate::Identified { k: 0.0, ..crate::Identified::default() }, ..hysteretic };
        assert!(matches!(no_spring.validate(), Err(ModelError::InvalidParameter { field: "identified.k", .. })));
        for (bad, field) in [
            (Terms { alpha_theta: 0.4, ..z }, "terms.alpha_theta"),
            (Terms { k3: f64::NAN, ..z }, "terms.k3"),
            (Terms { v_knee: -1.0, ..z }, "terms.v_knee"),
        ] {
            assert!(matches!(bad.validate(), Err(ModelError::InvalidParameter { field: f, .. }) if f == field));
        }
    }
}
