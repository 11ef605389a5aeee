//! Dynamics of eq. 4 and the control-oriented form of eq. 5 (SPEC §2–3).
//!
//! M(θ)θ̈ + C(θ,θ̇)θ̇ + G(θ) + kθ + dθ̇ = α·R(ψ)·p + τ_ext, with, for the lumped mass at the chord
//! midpoint and the signed offset r_s:
//! - M = m·(r_s²/4 + h² + l²/4), which is the paper's expression rewritten with l and h of
//!   [`crate::kinematics`]; M(0) = m(r_s²/2 + L²/16) and M ≥ m·r_s²/4 > 0 (M > 0 also for r_s = 0, since
//!   l and h never vanish together);
//! - M′ = m·h·(2h′ + l/2) = m·h·(L/4)·(sinc x + sinc″ x) (the r_s terms cancel), x = θ/2;
//! - C·θ̇ = ½·M′·θ̇²;
//! - U = m·g·l·cos(θ/2) = m·g·((L/2)·sinc θ − (r_s/2)·sin θ), G = dU/dθ = m·g·((L/2)·sinc′ θ − (r_s/2)·cos θ).

use serde::{Deserialize, Serialize};

use crate::kinematics::Arm;
use crate::series::{dsinc, sinc};
use crate::{Geometry, Identified, ModelError, OffsetModel, Terms};

/// Inertia M(θ) (kg·m²).
#[inline]
pub fn inertia(geometry: &Geometry, theta: f64, r_s: f64) -> f64 {
    inertia_of(geometry, &Arm::new(geometry.length, theta, r_s), r_s)
}

#[inline]
fn inertia_of(geometry: &Geometry, a: &Arm, r_s: f64) -> f64 {
    geometry.mass * (0.25 * r_s * r_s + a.h * a.h + 0.25 * a.l * a.l)
}

#[inline]
fn inertia_derivative_of(geometry: &Geometry, a: &Arm) -> f64 {
    geometry.mass * a.h * 0.25 * geometry.length * (a.sinc[0] + a.sinc[2])
}

/// G(θ) from the arm's half-angle terms, with no further trigonometry or series: sinc θ = sinc x·cos x, so
/// sinc′ θ = ½(sinc′ x·cos x − sinc x·sin x) (two terms of the same sign, no cancellation) and
/// cos θ = 1 − 2 sin² x.
#[inline]
fn gravity_of(geometry: &Geometry, a: &Arm, r_s: f64) -> f64 {
    let dsinc_theta = 0.5 * (a.sinc[1] * a.cos_half - a.sinc[0] * a.sin_half);
    let cos_theta = 1.0 - 2.0 * a.sin_half * a.sin_half;
    geometry.mass * geometry.gravity * (0.5 * geometry.length * dsinc_theta - 0.5 * r_s * cos_theta)
}

/// dM/dθ (kg·m²/rad).
#[inline]
pub fn inertia_derivative(geometry: &Geometry, theta: f64, r_s: f64) -> f64 {
    inertia_derivative_of(geometry, &Arm::new(geometry.length, theta, r_s))
}

/// The configuration-dependent terms of eq. 4 from one evaluation of the arm: what a plant integrator needs at
/// every right-hand side (SPEC §1–2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTerms {
    /// The arm's l, h, h′ and half-angle sines (for the tip kinematics).
    pub arm: Arm,
    /// M(θ) (kg·m²).
    pub inertia: f64,
    /// M′(θ) (kg·m²/rad).
    pub inertia_derivative: f64,
    /// G(θ) (N·m).
    pub gravity_torque: f64,
}

impl ArmTerms {
    /// M, M′ and G at θ for the signed offset r_s.
    #[inline]
    pub fn new(geometry: &Geometry, theta: f64, r_s: f64) -> Self {
        // One sin_cos and three series per evaluation, all in the arm.
        let arm = Arm::new(geometry.length, theta, r_s);
        Self {
            inertia: inertia_of(geometry, &arm, r_s),
            inertia_derivative: inertia_derivative_of(geometry, &arm),
            gravity_torque: gravity_of(geometry, &arm, r_s),
            arm,
        }
    }
}

/// Coriolis/centrifugal torque C(θ,θ̇)·θ̇ = ½·M′(θ)·θ̇² (N·m).
#[inline]
pub fn coriolis_torque(geometry: &Geometry, theta: f64, theta_dot: f64, r_s: f64) -> f64 {
    0.5 * inertia_derivative(geometry, theta, r_s) * theta_dot * theta_dot
}

/// Gravitational potential U = m·g·l·cos(θ/2) of the lumped mass (J), zero reference at the base.
#[inline]
pub fn potential_energy(geometry: &Geometry, theta: f64, r_s: f64) -> f64 {
    geometry.mass * geometry.gravity * (0.5 * geometry.length * sinc(theta) - 0.5 * r_s * theta.sin())
}

/// Gravity torque G(θ) = dU/dθ (N·m); G(0) = −m·g·r_s/2.
#[inline]
pub fn gravity_torque(geometry: &Geometry, theta: f64, r_s: f64) -> f64 {
    geometry.mass * geometry.gravity * (0.5 * geometry.length * dsinc(theta) - 0.5 * r_s * theta.cos())
}

/// Pressure map R(ψ) = [sin ψ, cos ψ]·B, B = [[½, ½, −1], [−√3/2, √3/2, 0]] (SPEC §2):
/// u = R(ψ)·p (MPa). Chamber 1's entry R1 = ½ sin ψ − (√3/2) cos ψ vanishes at ψ = 60° and 240°.
#[inline]
pub fn pressure_map(psi: f64) -> [f64; 3] {
    let (s, c) = psi.sin_cos();
    let h = 0.5 * 3f64.sqrt();
    [0.5 * s - h * c, 0.5 * s + h * c, -s]
}

/// All dynamic terms at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// M(θ) (kg·m²).
    pub inertia: f64,
    /// M′(θ) (kg·m²/rad).
    pub inertia_derivative: f64,
    /// C(θ,θ̇)·θ̇ (N·m).
    pub coriolis_torque: f64,
    /// G(θ) (N·m).
    pub gravity_torque: f64,
    /// f(θ,θ̇) = −(C·θ̇ + d·θ̇ + k·θ + G)/M (rad/s²), eq. 5 with the nominal k, d (with the model's [`Terms`]: the
    /// spring k·θ + k₃·θ³ and the damping d(θ̇)·θ̇).
    pub f: f64,
    /// b(θ) = α/M (rad/s² per MPa), eq. 5 with the nominal α (with the model's [`Terms`]: α·(1 + a_θ·θ)/M).
    pub b: f64,
}

/// The model: geometry, identified parameters and the offset convention. Serde with defaults; unknown
/// fields rejected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    /// Geometry (SPEC §1).
    pub geometry: Geometry,
    /// Identified k, d, α and their bounds (SPEC §2).
    pub identified: Identified,
    /// How r_s follows from ψ and θ (SPEC §1).
    pub offset: OffsetModel,
    /// Terms beyond constant k, d, α (the model class; all zero: the paper's model).
    pub terms: Terms,
}

impl Model {
    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.geometry.validate()?;
        self.identified.validate()?;
        self.terms.validate()?;
        self.offset.validate()?;
        if self.terms.k_h > 0.0 && self.identified.k <= 0.0 {
            // The set θ_s is found through k (the spring's rest angle): without a spring there is none.
            return Err(ModelError::InvalidParameter {
                field: "identified.k",
                value: self.identified.k,
                expected: "a stiffness > 0 N*m/rad for a model with hysteresis (terms.k_h > 0)",
            });
        }
        let (a, _) = self.offset.triangle.inradius_and_phase(&self.geometry);
        if 2.0 * a >= self.geometry.max_offset() {
            return Err(ModelError::InvalidParameter {
                field: "geometry.l_tri",
                value: self.geometry.l_tri,
                expected: "a triangle whose circumradius is below L/pi, so the half chord stays positive",
            });
        }
        Ok(())
    }

    /// Signed offset r_s (m) at (ψ, θ).
    #[inline]
    pub fn signed_offset(&self, psi: f64, theta: f64) -> f64 {
        self.offset.signed_offset(&self.geometry, psi, theta)
    }

    /// All dynamic terms at (θ, θ̇) for the signed offset r_s.
    #[inline]
    pub fn dynamics(&self, theta: f64, theta_dot: f64, r_s: f64) -> Dynamics {
        let g = &self.geometry;
        let p = &self.identified;
        let a = Arm::new(g.length, theta, r_s);
        let inertia = inertia_of(g, &a, r_s);
        let inertia_derivative = inertia_derivative_of(g, &a);
        let coriolis_torque = 0.5 * inertia_derivative * theta_dot * theta_dot;
        let gravity_torque = gravity_of(g, &a, r_s);
        let (spring, _) = self.terms.spring(p.k, theta);
        let (damping, _) = self.terms.damping(p.d, theta_dot);
        let (gain, _) = self.terms.gain(p.alpha, theta);
        let f = -(coriolis_torque + damping + spring + gravity_torque) / inertia;
        Dynamics { inertia, inertia_derivative, coriolis_torque, gravity_torque, f, b: gain / inertia }
    }

    /// θ̈ of eq. 4 for the input u = R(ψ)·p (MPa) and external torque τ_ext (N·m).
    #[inline]
    pub fn acceleration(&self, theta: f64, theta_dot: f64, r_s: f64, u: f64, tau_ext: f64) -> f64 {
        let d = self.dynamics(theta, theta_dot, r_s);
        d.f + d.b * u + tau_ext / d.inertia
    }

    /// Mechanical energy ½Mθ̇² + U + ½kθ² (J): conserved by eq. 4 when d = 0, u = 0, τ_ext = 0.
    pub fn energy(&self, theta: f64, theta_dot: f64, r_s: f64) -> f64 {
        0.5 * inertia(&self.geometry, theta, r_s) * theta_dot * theta_dot
            + potential_energy(&self.geometry, theta, r_s)
            + 0.5 * self.identified.k * theta * theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_at_zero() {
        let g = Geometry::default();
        for r in [0.0, 0.02, -0.02] {
            let m0 = g.mass * (r * r / 2.0 + g.length * g.length / 16.0);
            assert!((inertia(&g, 0.0, r) - m0).abs() <= 1e-15 * m0);
            let g0 = -g.mass * g.gravity * r / 2.0;
            assert!((gravity_torque(&g, 0.0, r) - g0).abs() <= 1e-15);
            let c0 = -g.mass * r * g.length * 1.5 * 1.5 / 24.0;
            assert!((coriolis_torque(&g, 0.0, 1.5, r) - c0).abs() <= 1e-16);
        }
    }

    #[test]
    fn authors_rig_lever() {
        // SPEC §5 torque budget: |R1| ≈ 0.9 on the authors' rig (ψ ≈ 304°).
        let r = pressure_map(304f64.to_radians());
        assert!((r[0].abs() - 0.9).abs() < 0.01);
        assert!(pressure_map(60f64.to_radians())[0].abs() < 1e-15);
        assert!(pressure_map(240f64.to_radians())[0].abs() < 1e-15);
    }
}
