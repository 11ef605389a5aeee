//! Kinematics of the augmented rigid arm (SPEC §1): half chord l, its derivatives, the top-plate
//! centre, the tip Jacobian and the inverse from motion capture.
//!
//! All functions take the bending angle θ (rad) and the **signed** offset r_s (m), and are analytic
//! in θ for fixed r_s (see [`crate::series`]). With x = θ/2:
//! - l = (L/θ − r_s)·sin x = (L/2)·sinc x − r_s·sin x (eq. 2),
//! - h = dl/dθ = (L/4)·sinc′ x − (r_s/2)·cos x (the Jacobian entry of Table 1),
//! - h′ = d²l/dθ² = (L/8)·sinc″ x + (r_s/4)·sin x.

use core::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::series::{d2sinc, dsinc, sinc};
use crate::{BendSide, Geometry, ModelError, OffsetModel};

/// The half chord and its first two θ-derivatives at one state, with sin(θ/2) and cos(θ/2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    /// Half chord l (m), eq. 2.
    pub l: f64,
    /// h = dl/dθ (m/rad), the prismatic entries of J_Γ (Table 1).
    pub h: f64,
    /// h′ = d²l/dθ² (m/rad²).
    pub h_prime: f64,
    /// sin(θ/2).
    pub sin_half: f64,
    /// cos(θ/2).
    pub cos_half: f64,
    /// sinc(θ/2), sinc′(θ/2) and sinc″(θ/2) ([`crate::series`]): what the dynamics take from the arm too.
    pub sinc: [f64; 3],
}

impl Arm {
    /// Evaluates l, h, h′ for segment length `length` (m), θ (rad) and signed offset `r_s` (m).
    #[inline]
    pub fn new(length: f64, theta: f64, r_s: f64) -> Self {
        let x = 0.5 * theta;
        let (sin_half, cos_half) = x.sin_cos();
        let sinc = [sinc(x), dsinc(x), d2sinc(x)];
        Self {
            l: 0.5 * length * sinc[0] - r_s * sin_half,
            h: 0.25 * length * sinc[1] - 0.5 * r_s * cos_half,
            h_prime: 0.125 * length * sinc[2] + 0.25 * r_s * sin_half,
            sin_half,
            cos_half,
            sinc,
        }
    }

    /// Augmented joint vector Γ = [θ/2, l, l, θ/2] (RPPR, Table 1).
    pub fn joints(&self, theta: f64) -> [f64; 4] {
        [0.5 * theta, self.l, self.l, 0.5 * theta]
    }

    /// Its Jacobian J_Γ = ∂Γ/∂θ = [½, h, h, ½].
    pub fn joint_jacobian(&self) -> [f64; 4] {
        [0.5, self.h, self.h, 0.5]
    }
}

/// Unit vector d(ψ) = (cos ψ, sin ψ, 0) of the bending plane.
#[inline]
fn plane_direction(psi: f64) -> [f64; 3] {
    let (s, c) = psi.sin_cos();
    [c, s, 0.0]
}

/// Top-plate centre in the base frame (m): p_top = 2l·(−sin(θ/2)·d(ψ) + cos(θ/2)·ẑ) (SPEC §1).
/// With `r_s = 0` this is the PCC model.
#[inline]
pub fn top_position(length: f64, psi: f64, theta: f64, r_s: f64) -> [f64; 3] {
    let a = Arm::new(length, theta, r_s);
    let d = plane_direction(psi);
    let horizontal = -2.0 * a.l * a.sin_half;
    [horizontal * d[0], horizontal * d[1], 2.0 * a.l * a.cos_half]
}

/// Tip Jacobian ∂p_top/∂θ (m/rad) for fixed ψ and r_s:
/// (−2h·sin(θ/2) − l·cos(θ/2))·d(ψ) + (2h·cos(θ/2) − l·sin(θ/2))·ẑ.
#[inline]
pub fn tip_jacobian(length: f64, psi: f64, theta: f64, r_s: f64) -> [f64; 3] {
    let a = Arm::new(length, theta, r_s);
    let d = plane_direction(psi);
    let horizontal = -2.0 * a.h * a.sin_half - a.l * a.cos_half;
    [horizontal * d[0], horizontal * d[1], 2.0 * a.h * a.cos_half - a.l * a.sin_half]
}

/// Bending torque of a force applied at the top-plate centre, τ = J_tipᵀ·f (N·m), SPEC §2.
#[inline]
pub fn tip_force_torque(length: f64, psi: f64, theta: f64, r_s: f64, force: [f64; 3]) -> f64 {
    let j = tip_jacobian(length, psi, theta, r_s);
    j[0] * force[0] + j[1] * force[1] + j[2] * force[2]
}

/// Frame the motion-capture positions are given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Already in the base frame, z along the actuator axis.
    #[default]
    Base,
    /// The authors' OptiTrack frame, y up: base-frame (x, y, z) = camera (x, −z, y) (SPEC §9).
    CameraYUp,
}

impl Frame {
    /// Converts a vector from this frame to the base frame.
    #[inline]
    pub fn to_base(self, v: [f64; 3]) -> [f64; 3] {
        match self {
            Frame::Base => v,
            Frame::CameraYUp => [v[0], -v[2], v[1]],
        }
    }
}

/// The bending state recovered from the top-plate position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendState {
    /// Bending-plane angle ψ ∈ [0, 2π) (rad).
    pub psi: f64,
    /// Bending angle θ (rad), of the sign of [`BendSide`].
    pub theta: f64,
    /// Signed offset r_s (m) at (ψ, θ) from the offset model.
    pub r_s: f64,
}

/// Smallest base-to-top distance accepted by [`bend_from_positions`] (m).
pub const MIN_CHORD: f64 = 1e-6;

/// Inverse kinematics from motion capture (SPEC §1): ψ from the top position's horizontal direction,
/// θ from the angle of the chord to the base axis. The authors compute θ = −2·asin(|horizontal| / |p_top|);
/// we use the equivalent θ = −2·atan2(|horizontal|, vertical), which is well conditioned at every angle.
/// For [`BendSide::Negative`] (the authors' rig) θ ≤ 0 and ψ points along the horizontal displacement;
/// for [`BendSide::Positive`] θ ≥ 0 and ψ is flipped by π. At θ = 0 the direction is undefined and ψ = 0.
/// The offset r_s is evaluated at the recovered (ψ, θ); with [`BendSide::Negative`] and θ = 0 exactly it is −r(ψ).
pub fn bend_from_positions(
    geometry: &Geometry,
    offset: &OffsetModel,
    base: [f64; 3],
    top: [f64; 3],
    frame: Frame,
) -> Result<BendState, ModelError> {
    let rel = frame.to_base([top[0] - base[0], top[1] - base[1], top[2] - base[2]]);
    let dist = (rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]).sqrt();
    if !(dist.is_finite() && dist > MIN_CHORD) {
        return Err(ModelError::DegeneratePose { distance_m: dist, min_m: MIN_CHORD });
    }
    let horizontal = rel[0].hypot(rel[1]);
    let half = horizontal.atan2(rel[2]);
    let (psi, theta) = match offset.bend_side {
        BendSide::Negative => (rel[1].atan2(rel[0]), -2.0 * half),
        BendSide::Positive => ((-rel[1]).atan2(-rel[0]), 2.0 * half),
    };
    let psi = if horizontal == 0.0 { 0.0 } else { psi.rem_euclid(TAU) };
    // rem_euclid may round up to exactly 2π for tiny negative angles.
    let psi = if psi >= TAU { 0.0 } else { psi };
    let r_s = offset.signed_offset(geometry, psi, theta);
    Ok(BendState { psi, theta, r_s })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_actuator_points_up() {
        let p = top_position(0.185, 1.0, 0.0, -0.02);
        assert_eq!(p, [0.0, 0.0, 0.185]);
        let j = tip_jacobian(0.185, 0.0, 0.0, 0.0);
        // At θ = 0 (PCC) the tip moves sideways by L/2 per radian: −l·d(ψ) with l = L/2.
        assert!((j[0] + 0.0925).abs() < 1e-15 && j[2].abs() < 1e-15);
    }

    #[test]
    fn camera_frame() {
        assert_eq!(Frame::CameraYUp.to_base([1.0, 2.0, 3.0]), [1.0, -3.0, 2.0]);
    }

    #[test]
    fn degenerate_pose_is_refused() {
        let g = Geometry::default();
        let o = OffsetModel::default();
        let e = bend_from_positions(&g, &o, [0.0; 3], [0.0; 3], Frame::Base).unwrap_err();
        assert!(matches!(e, ModelError::DegeneratePose { .. }));
        let e = bend_from_positions(&g, &o, [0.0; 3], [f64::NAN, 0.0, 0.1], Frame::Base).unwrap_err();
        assert!(matches!(e, ModelError::DegeneratePose { .. }));
    }
}
