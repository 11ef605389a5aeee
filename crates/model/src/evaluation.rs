//! Every model quantity at one state, as `softsmart model` prints it (SPEC §1–3).

use serde::Serialize;

use crate::{Arm, Model, ModelError, tip_jacobian, top_position};

/// The model at (θ, θ̇, ψ) with the signed offset r_s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Evaluation {
    /// θ (rad).
    pub theta: f64,
    /// θ̇ (rad/s).
    pub theta_dot: f64,
    /// ψ (rad).
    pub psi: f64,
    /// Signed offset r_s (m).
    pub r: f64,
    /// Half chord l (m).
    pub l: f64,
    /// h = dl/dθ (m/rad).
    pub h: f64,
    /// M (kg·m²).
    #[serde(rename = "M")]
    pub inertia: f64,
    /// C·θ̇ (N·m).
    pub coriolis: f64,
    /// G (N·m).
    #[serde(rename = "G")]
    pub gravity: f64,
    /// f of eq. 5 (rad/s²).
    pub f: f64,
    /// b of eq. 5 (rad/s² per MPa).
    pub b: f64,
    /// Top-plate centre (m, base frame).
    pub p_top: [f64; 3],
    /// Tip Jacobian (m/rad).
    #[serde(rename = "J_tip")]
    pub j_tip: [f64; 3],
}

impl Evaluation {
    /// Checks the state (finite; |θ| ≤ π; |r_s| < L/π, so the half chord stays positive) and evaluates it.
    pub fn new(model: &Model, theta: f64, theta_dot: f64, psi: f64, r_s: f64) -> Result<Self, ModelError> {
        for (quantity, value) in
            [("theta (rad)", theta), ("theta_dot (rad/s)", theta_dot), ("psi (rad)", psi), ("r (m)", r_s)]
        {
            if !value.is_finite() {
                return Err(ModelError::NonFinite { quantity, value });
            }
        }
        if theta.abs() > core::f64::consts::PI {
            return Err(ModelError::InvalidParameter { field: "theta", value: theta, expected: "|theta| <= pi rad" });
        }
        let max = model.geometry.max_offset();
        if r_s.abs() >= max {
            return Err(ModelError::InvalidParameter {
                field: "r",
                value: r_s,
                expected: "|r| < L/pi (m), so the half chord stays positive",
            });
        }
        let len = model.geometry.length;
        let arm = Arm::new(len, theta, r_s);
        let d = model.dynamics(theta, theta_dot, r_s);
        Ok(Self {
            theta,
            theta_dot,
            psi,
            r: r_s,
            l: arm.l,
            h: arm.h,
            inertia: d.inertia,
            coriolis: d.coriolis_torque,
            gravity: d.gravity_torque,
            f: d.f,
            b: d.b,
            p_top: top_position(len, psi, theta, r_s),
            j_tip: tip_jacobian(len, psi, theta, r_s),
        })
    }

    /// (name, value, unit) of the scalar quantities, in print order.
    pub fn scalars(&self) -> [(&'static str, f64, &'static str); 11] {
        [
            ("theta", self.theta, "rad"),
            ("theta_dot", self.theta_dot, "rad/s"),
            ("psi", self.psi, "rad"),
            ("r (signed)", self.r, "m"),
            ("l", self.l, "m"),
            ("h", self.h, "m/rad"),
            ("M", self.inertia, "kg m^2"),
            ("C*thetadot", self.coriolis, "N m"),
            ("G", self.gravity, "N m"),
            ("f", self.f, "rad/s^2"),
            ("b", self.b, "rad/s^2/MPa"),
        ]
    }
}
