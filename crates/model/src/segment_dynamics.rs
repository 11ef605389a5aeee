//! Dynamics of the segment bending in any direction (issue 13, item 1): the extended augmented rigid-arm model of
//! eq. 4 (SPEC §2) in q = (θx, θy) ([`crate::segment`]),
//!
//! M(q)·q̈ + C(q, q̇)·q̇ + G(q) + k·q + d·q̇ = α·A·p + τ_ext,
//!
//! with A the chambers' directions ([`crate::segment_allocation`]), M and G of [`SegmentKinematics`], and C from
//! the kinetic energy T = ½m|ṗ_m|² + ½μ(ψ)|q̇|² (p_m = p_top/2, μ = m·r_s²/4, the isotropic choice of
//! [`SegmentKinematics::inertia`]):
//! - the point mass gives m·J_mᵀ·J̇_m·q̇ = (m/4)·Jᵀ·a, a = J̇·q̇ the tip's acceleration at q̈ = 0. With p = (ρ·d, z),
//!   ω_d = d·q̇, ω_e = e·q̇: a = p_θθ·ω_d² + 2X·ω_d·ω_e + Y·ω_e², X = p_θψ/θ − p_ψ/θ², Y = p_ψψ/θ² + p_θ/θ,
//!   ρ = L·(1 − cos θ)/θ + r_s·(1 − cos θ) and z = L·sinc θ + r_s·sin θ; every 1/θ is taken into a series
//!   except Y_z's (r_s + r_s″)·cos-like/θ;
//! - the isotropic part gives (μ′/θ)·(ω_e·q̇ − ½|q̇|²·e), μ′ = dμ/dψ = m·r_s·r_s′/2.
//!
//! q̇ᵀ·C·q̇ = ½·q̇ᵀ·Ṁ·q̇ (tested), so with d = 0, constant pressures and no contact the energy
//! ½q̇ᵀMq̇ + U + ½k|q|² − α(A·p)·q is conserved (tested). The PCC segment (r = 0) is analytic through the straight
//! pose; with an offset the 1/θ terms of the cone (see [`crate::segment`]) remain: the model holds for θ > 0, and
//! at θ below [`MIN_BEND`] they are evaluated at `MIN_BEND`.
//!
//! With the straight pose rounded ([`crate::OffsetModel::straight_rounding`]) r_s(ψ) becomes R = r_s(ψ)·φ(θ): every
//! term above takes R and its ψ-partials, and gains those of its θ-partials, ρ_θθ += 2R_θ·sin θ + R_θθ·(1 − cos θ),
//! z_θθ += 2R_θ·cos θ + R_θθ·sin θ, X_e += R_θ·θ·s₂, X_d += R_θψ·θ·s₂, X_z += R_θψ·sinc θ, Y_z += R_θ·sinc θ
//! (s₂ = (1 − cos θ)/θ²), and the isotropic part μ_θ·(ω_d·q̇ − ½|q̇|²·d), μ_θ = m·R·R_θ/2. The cone's 1/θ then
//! multiplies φ, and φ/θ → 0: the terms are bounded through the straight pose (tested) and the energy is
//! conserved across it (tested). In a fixed plane the d-component equals the planar ½M′θ̇² with its sign flipped
//! (θ₁ = −|q|), to 1e-12, for the cone at every bend and with the rounding beyond its fade (tested).
//!
//! Only the paper's constant k, d and α are modelled here (`Terms::is_constant`).

use crate::segment::SegmentKinematics;
use crate::segment_allocation::pressure_force;
use crate::series::{d2sinc, dsinc, dsinc_over_x, sinc};
use crate::{Geometry, Model, OffsetModel};

/// The bend below which the offset's 1/θ terms are evaluated at this bend instead (rad).
pub const MIN_BEND: f64 = 1e-6;

/// (1 − cos θ)/θ² = ½·sinc²(θ/2) and its first two derivatives, from sinc(θ/2) and sinc′(θ/2).
#[inline]
fn versine_over_square(theta: f64, [s, ds]: [f64; 2]) -> [f64; 3] {
    let dds = d2sinc(0.5 * theta);
    [0.5 * s * s, 0.5 * s * ds, 0.25 * (ds * ds + s * dds)]
}

/// All terms of the segment's dynamics at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentTerms {
    /// The kinematics at q.
    pub kinematics: SegmentKinematics,
    /// M(q) (kg·m²).
    pub inertia: [[f64; 2]; 2],
    /// C(q, q̇)·q̇ (N·m).
    pub coriolis: [f64; 2],
    /// G(q) (N·m).
    pub gravity: [f64; 2],
    /// J̇·q̇: the top plate's acceleration at q̈ = 0 (m/s²).
    pub tip_bias: [f64; 3],
}

/// The part of [`SegmentTerms`] that depends on q alone: the kinematics, M, G, and the coefficients of the tip's
/// acceleration bias and of the Coriolis term, which q̇ then only multiplies. An integrator's Jacobian by
/// differences in q̇ evaluates four states at one q: they share this.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPose {
    /// The kinematics at q.
    pub kinematics: SegmentKinematics,
    /// M(q) (kg·m²).
    pub inertia: [[f64; 2]; 2],
    /// G(q) (N·m).
    pub gravity: [f64; 2],
    /// The tip acceleration's coefficients of ω_d², ω_d·ω_e and ω_e² in the (d, e, z) frame (m/rad²): ρ_θθ, z_θθ,
    /// X_d, X_e, X_z, Y_d, Y_e, Y_z of the module's formulas.
    bias: [f64; 8],
    /// m·r_s·r_s′/(2θ) (kg·m²/rad), the isotropic part's coefficient along e (θ at least [`MIN_BEND`]; with a
    /// straight-pose rounding m·R·r_s′·φ/(2θ)).
    iso: f64,
    /// ∂μ/∂θ = m·R·∂R/∂θ/2 (kg·m²/rad), its coefficient along d: zero without a straight-pose rounding.
    iso_theta: f64,
    /// The point mass m (kg).
    mass: f64,
}

impl SegmentPose {
    /// At q (rad).
    pub fn new(geometry: &Geometry, offset: &OffsetModel, q: [f64; 2]) -> Self {
        let kinematics = SegmentKinematics::new(geometry, offset, q);
        let inertia = kinematics.inertia(geometry);
        let gravity = kinematics.gravity_torque(geometry);
        let polar = kinematics.polar;
        // R = r_s(ψ)·φ(θ) and its partials (R = r_s, R_θ = 0 without a straight-pose rounding).
        let (r_s, [r1, r2]) = (kinematics.r_s, kinematics.r_s_psi);
        let [r_t, r_tt, r_tp] = kinematics.r_s_theta;
        let [raw, _, raw2] = kinematics.radial;
        let fade = kinematics.fade;
        let theta = polar.theta;
        let len = geometry.length;
        let (s, c) = theta.sin_cos();
        let [s2, s2p, s2pp] = versine_over_square(theta, kinematics.half_sinc);
        let c1pp = 2.0 * s2p + theta * s2pp;
        // 1 − cos θ = θ²·s2, without the cancellation.
        let versine = theta * theta * s2;
        let rho_tt = len * c1pp + r_s * c + 2.0 * r_t * s + r_tt * versine;
        let z_tt = len * d2sinc(theta) - r_s * s + 2.0 * r_t * c + r_tt * s;
        let sinc_t = sinc(theta);
        // X and Y in the (d, e, z) frame, each 1/θ inside a series or the fade.
        let x_e = len * s2p + r_s * (sinc_t - s2) + r_t * theta * s2;
        let x_d = r1 * (sinc_t - s2) + r_tp * theta * s2;
        let x_z = r1 * dsinc(theta) + r_tp * sinc_t;
        let y_d = r2 * s2 + x_e;
        let y_e = 2.0 * r1 * s2;
        let y_z = len * dsinc_over_x(theta) + r_t * sinc_t + fade.per_bend(raw2 * sinc_t + raw * c);
        let m = geometry.mass;
        // ∇μ = μ_θ·d + (μ_ψ/θ)·e, μ = m·R²/4: μ_ψ/θ = m·R·r_s′·(φ/θ)/2.
        let mu_prime = 0.5 * m * r_s * kinematics.radial[1];
        let iso = fade.per_bend(mu_prime);
        let iso_theta = 0.5 * m * r_s * r_t;
        Self {
            kinematics,
            inertia,
            gravity,
            bias: [rho_tt, z_tt, x_d, x_e, x_z, y_d, y_e, y_z],
            iso,
            iso_theta,
            mass: m,
        }
    }

    /// The terms at this q and `q_dot` (rad/s).
    #[inline]
    pub fn terms(&self, q_dot: [f64; 2]) -> SegmentTerms {
        let [rho_tt, z_tt, x_d, x_e, x_z, y_d, y_e, y_z] = self.bias;
        let (d, e) = (self.kinematics.polar.d, self.kinematics.polar.e);
        let (w_d, w_e) = (d[0] * q_dot[0] + d[1] * q_dot[1], e[0] * q_dot[0] + e[1] * q_dot[1]);
        let a_d = rho_tt * w_d * w_d + 2.0 * x_d * w_d * w_e + y_d * w_e * w_e;
        let a_e = 2.0 * x_e * w_d * w_e + y_e * w_e * w_e;
        let a_z = z_tt * w_d * w_d + 2.0 * x_z * w_d * w_e + y_z * w_e * w_e;
        let tip_bias = [a_d * d[0] + a_e * e[0], a_d * d[1] + a_e * e[1], a_z];
        let j = &self.kinematics.jacobian;
        let m = self.mass;
        let speed2 = q_dot[0] * q_dot[0] + q_dot[1] * q_dot[1];
        let (iso, iso_theta) = (self.iso, self.iso_theta);
        let coriolis = core::array::from_fn(|col| {
            let point: f64 = (0..3).map(|i| j[i][col] * tip_bias[i]).sum();
            0.25 * m * point
                + iso * (w_e * q_dot[col] - 0.5 * speed2 * e[col])
                + iso_theta * (w_d * q_dot[col] - 0.5 * speed2 * d[col])
        });
        SegmentTerms { kinematics: self.kinematics, inertia: self.inertia, coriolis, gravity: self.gravity, tip_bias }
    }
}

impl SegmentTerms {
    /// At (q, q̇) (rad, rad/s).
    #[inline]
    pub fn new(geometry: &Geometry, offset: &OffsetModel, q: [f64; 2], q_dot: [f64; 2]) -> Self {
        SegmentPose::new(geometry, offset, q).terms(q_dot)
    }
}

/// The segment's dynamics in control form, q̈ = f(q, q̇) + B(q)·p + M⁻¹·τ_ext (eq. 5 in two dimensions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentDynamics {
    /// The terms.
    pub terms: SegmentTerms,
    /// M⁻¹ (1/(kg·m²)).
    pub inertia_inverse: [[f64; 2]; 2],
    /// f = −M⁻¹·(C·q̇ + G + k·q + d·q̇) (rad/s²).
    pub f: [f64; 2],
}

/// M·v for a 2×2 M.
#[inline]
pub fn mul2(m: &[[f64; 2]; 2], v: [f64; 2]) -> [f64; 2] {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

/// The inverse of a 2×2 matrix (the inertia is symmetric positive definite, so it never vanishes).
#[inline]
pub fn inverse2(m: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]]
}

impl Model {
    /// The segment's dynamics at (q, q̇) with the model's nominal k, d and α, the damping `damping` (N·m·s/rad;
    /// the plant passes its speed-dependent one).
    #[inline]
    pub fn segment_dynamics_with(&self, q: [f64; 2], q_dot: [f64; 2], damping: f64) -> SegmentDynamics {
        self.segment_dynamics_at(&SegmentPose::new(&self.geometry, &self.offset, q), q_dot, damping)
    }

    /// [`Self::segment_dynamics_with`] at the q of `pose`, its q-only part already evaluated.
    #[inline]
    pub fn segment_dynamics_at(&self, pose: &SegmentPose, q_dot: [f64; 2], damping: f64) -> SegmentDynamics {
        let q = pose.kinematics.q;
        let terms = pose.terms(q_dot);
        let inertia_inverse = inverse2(&terms.inertia);
        let k = self.identified.k;
        let rest: [f64; 2] =
            core::array::from_fn(|i| -(terms.coriolis[i] + terms.gravity[i] + k * q[i] + damping * q_dot[i]));
        SegmentDynamics { terms, inertia_inverse, f: mul2(&inertia_inverse, rest) }
    }

    /// [`Self::segment_dynamics_with`] at the nominal d.
    #[inline]
    pub fn segment_dynamics(&self, q: [f64; 2], q_dot: [f64; 2]) -> SegmentDynamics {
        self.segment_dynamics_with(q, q_dot, self.identified.d)
    }

    /// q̈ for chamber pressures `p` (MPa) and the generalised external force `tau_ext` (N·m).
    #[inline]
    pub fn segment_acceleration(&self, q: [f64; 2], q_dot: [f64; 2], p: [f64; 3], tau_ext: [f64; 2]) -> [f64; 2] {
        let dy = self.segment_dynamics(q, q_dot);
        let force = pressure_force(p);
        let a = self.identified.alpha;
        let extra = mul2(&dy.inertia_inverse, [a * force[0] + tau_ext[0], a * force[1] + tau_ext[1]]);
        [dy.f[0] + extra[0], dy.f[1] + extra[1]]
    }

    /// ½q̇ᵀMq̇ + U + ½k|q|² − α(A·p)·q (J): conserved with d = 0, constant `p` and no contact.
    pub fn segment_energy(&self, q: [f64; 2], q_dot: [f64; 2], p: [f64; 3]) -> f64 {
        let kin = SegmentKinematics::new(&self.geometry, &self.offset, q);
        let m = kin.inertia(&self.geometry);
        let mq = mul2(&m, q_dot);
        let g = &self.geometry;
        let force = pressure_force(p);
        0.5 * (q_dot[0] * mq[0] + q_dot[1] * mq[1])
            + 0.5 * g.mass * g.gravity * kin.top[2]
            + 0.5 * self.identified.k * (q[0] * q[0] + q[1] * q[1])
            - self.identified.alpha * (force[0] * q[0] + force[1] * q[1])
    }
}

/// Every quantity of the segment's model at one state, as `softsmart model --theta-x --theta-y` prints it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SegmentEvaluation {
    /// q = (θx, θy) (rad).
    pub q: [f64; 2],
    /// q̇ (rad/s).
    pub q_dot: [f64; 2],
    /// θ = |q| (rad).
    pub theta: f64,
    /// ψ (rad).
    pub psi: f64,
    /// The offset R = r_s(ψ)·φ(θ) (m): the signed offset r_s(ψ) beyond the straight pose's rounding.
    pub r: f64,
    /// Top-plate centre (m).
    pub p_top: [f64; 3],
    /// ∂p_top/∂q (m/rad), rows x, y, z.
    #[serde(rename = "J_tip")]
    pub j_tip: [[f64; 2]; 3],
    /// M(q) (kg·m²).
    #[serde(rename = "M")]
    pub inertia: [[f64; 2]; 2],
    /// C(q, q̇)·q̇ (N·m).
    #[serde(rename = "C_qdot")]
    pub coriolis: [f64; 2],
    /// G(q) (N·m).
    #[serde(rename = "G")]
    pub gravity: [f64; 2],
    /// f(q, q̇) (rad/s²).
    pub f: [f64; 2],
    /// B(q) = α·M⁻¹·A (rad/s² per MPa), rows θx, θy, columns chambers 1–3.
    #[serde(rename = "B")]
    pub b: [[f64; 3]; 2],
}

impl SegmentEvaluation {
    /// Checks the state (finite; |q| < π) and the model, and evaluates.
    pub fn new(model: &Model, q: [f64; 2], q_dot: [f64; 2]) -> Result<Self, crate::ModelError> {
        for (quantity, value) in [
            ("theta_x (rad)", q[0]),
            ("theta_y (rad)", q[1]),
            ("theta_x_dot (rad/s)", q_dot[0]),
            ("theta_y_dot (rad/s)", q_dot[1]),
        ] {
            if !value.is_finite() {
                return Err(crate::ModelError::NonFinite { quantity, value });
            }
        }
        let theta = q[0].hypot(q[1]);
        if theta >= core::f64::consts::PI {
            return Err(crate::ModelError::InvalidParameter {
                field: "theta",
                value: theta,
                expected: "|(theta_x, theta_y)| < pi rad",
            });
        }
        model.validate()?;
        let dy = model.segment_dynamics(q, q_dot);
        let k = &dy.terms.kinematics;
        let alpha = model.identified.alpha;
        let cols = crate::segment_allocation::CHAMBER_DIRECTIONS
            .map(|a| mul2(&dy.inertia_inverse, [alpha * a[0], alpha * a[1]]));
        Ok(Self {
            q,
            q_dot,
            theta,
            psi: k.polar.psi,
            r: k.r_s,
            p_top: k.top,
            j_tip: k.jacobian,
            inertia: dy.terms.inertia,
            coriolis: dy.terms.coriolis,
            gravity: dy.terms.gravity,
            f: dy.f,
            b: [[cols[0][0], cols[1][0], cols[2][0]], [cols[0][1], cols[1][1], cols[2][1]]],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Triangle;
    use crate::segment::tests::{models, rounded_models};

    /// In a fixed plane, moving along d(ψ), the d-component of C·q̇ is minus the planar ½M′(θ₁)θ̇₁² (θ₁ = −|q|,
    /// θ̇₁ = −ω), to 1e-12 of m·L²·ω²; for the PCC segment nothing pushes out of the plane.
    #[test]
    fn in_a_fixed_plane_the_coriolis_term_is_the_planar_one() {
        let g = Geometry::default();
        for o in models() {
            for k in 0..36 {
                let psi = (10.0 * k as f64 + 0.7).to_radians();
                let (c, s) = (psi.cos(), psi.sin());
                for theta in [1e-4, 0.07, 0.4, 1.2, 2.5] {
                    for w in [0.3, -1.5] {
                        let t = SegmentTerms::new(&g, &o, [theta * c, theta * s], [w * c, w * s]);
                        let along = t.coriolis[0] * c + t.coriolis[1] * s;
                        let planar = crate::dynamics::coriolis_torque(&g, -theta, -w, t.kinematics.r_s);
                        let scale = g.mass * g.length * g.length * w * w;
                        assert!((along + planar).abs() <= 1e-12 * scale, "ψ {psi} θ {theta}: {along} vs {}", -planar);
                        if o.triangle == Triangle::Pcc {
                            let across = -t.coriolis[0] * s + t.coriolis[1] * c;
                            assert!(across.abs() <= 1e-15 * scale, "{across}");
                        }
                    }
                }
            }
        }
    }

    /// C·q̇ is Lagrange's Ṁq̇ − ½∇(q̇ᵀMq̇), with ∂M/∂q by central differences (step 1e-6 rad; truncation ≈ 1e-12,
    /// round-off ≈ 1e-10 relative), tolerance 1e-6 of m·L²·|q̇|², away from the straight pose and the vertices.
    #[test]
    fn the_coriolis_term_is_lagranges() {
        let g = Geometry::default();
        for o in models() {
            for (theta, psi_deg, qd) in [
                (0.3, 10.0, [0.4, -1.1]),
                (0.05, 75.0, [-0.7, 0.2]),
                (1.2, 200.0, [1.0, 1.0]),
                (0.6, 304.0, [0.0, 2.0]),
            ] {
                let psi = f64::to_radians(psi_deg);
                let q = [theta * psi.cos(), theta * psi.sin()];
                let t = SegmentTerms::new(&g, &o, q, qd);
                let (want, half_power) = lagrange(&g, &o, q, qd, 1e-6);
                let scale = g.mass * g.length * g.length * (qd[0] * qd[0] + qd[1] * qd[1]);
                for i in 0..2 {
                    assert!(
                        (t.coriolis[i] - want[i]).abs() <= 1e-6 * scale,
                        "θ {theta} ψ {psi_deg}: C·q̇ {:?} vs {want:?}",
                        t.coriolis
                    );
                }
                // Power: q̇ᵀCq̇ = ½q̇ᵀṀq̇.
                let power = qd[0] * t.coriolis[0] + qd[1] * t.coriolis[1];
                assert!((power - half_power).abs() <= 1e-6 * scale);
            }
        }
    }

    /// With the straight pose rounded, C·q̇ is Lagrange's at bends inside the fade too (the central differences
    /// of M as in [`the_coriolis_term_is_lagranges`], step 1e-7 rad where θ ≤ 0.005), to 1e-6 of m·L²·|q̇|². The
    /// differences' error falls as h² there (2.3e-6, 2.1e-7, 2.3e-8, 2.1e-9 of it at h = 1e-5, 3e-6, 1e-6, 3e-7 rad,
    /// θ = 0.012 rad): what is left is theirs, not the terms'.
    #[test]
    fn with_the_straight_pose_rounded_the_coriolis_term_is_lagranges_there_too() {
        let g = Geometry::default();
        for o in rounded_models() {
            for (theta, psi_deg, qd) in [
                (0.004, 10.0, [0.4, -1.1]),
                (0.012, 75.0, [-0.7, 0.2]),
                (0.02, 200.0, [1.0, 1.0]),
                (0.05, 304.0, [0.0, 2.0]),
                (0.1, 160.0, [1.5, -0.3]),
            ] {
                let psi = f64::to_radians(psi_deg);
                let q = [theta * psi.cos(), theta * psi.sin()];
                let t = SegmentTerms::new(&g, &o, q, qd);
                let h = if theta <= 0.005 { 1e-7 } else { 1e-6 };
                let (want, _) = lagrange(&g, &o, q, qd, h);
                let scale = g.mass * g.length * g.length * (qd[0] * qd[0] + qd[1] * qd[1]);
                for i in 0..2 {
                    assert!(
                        (t.coriolis[i] - want[i]).abs() <= 1e-6 * scale,
                        "{o:?} θ {theta} ψ {psi_deg}: C·q̇ {:?} vs {want:?}",
                        t.coriolis
                    );
                }
            }
        }
    }

    /// One classical RK4 step of `h` (s) of y′ = `rhs`(y), y = (q, q̇).
    fn rk4(rhs: &impl Fn([f64; 4]) -> [f64; 4], y: [f64; 4], h: f64) -> [f64; 4] {
        let k1 = rhs(y);
        let k2 = rhs(core::array::from_fn(|i| y[i] + 0.5 * h * k1[i]));
        let k3 = rhs(core::array::from_fn(|i| y[i] + 0.5 * h * k2[i]));
        let k4 = rhs(core::array::from_fn(|i| y[i] + h * k3[i]));
        core::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }

    /// Lagrange's Ṁq̇ − ½∇(q̇ᵀMq̇), and ½q̇ᵀṀq̇, with ∂M/∂q by central differences of step `h` (rad).
    fn lagrange(g: &Geometry, o: &OffsetModel, q: [f64; 2], qd: [f64; 2], h: f64) -> ([f64; 2], f64) {
        let dm = |c: usize| {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let mp = SegmentKinematics::new(g, o, qp).inertia(g);
            let mm = SegmentKinematics::new(g, o, qm).inertia(g);
            let mut out = [[0.0; 2]; 2];
            for a in 0..2 {
                for b in 0..2 {
                    out[a][b] = (mp[a][b] - mm[a][b]) / (2.0 * h);
                }
            }
            out
        };
        let (d0, d1) = (dm(0), dm(1));
        let quad = |m: &[[f64; 2]; 2]| {
            let v = mul2(m, qd);
            qd[0] * v[0] + qd[1] * v[1]
        };
        let mut mdot = [[0.0; 2]; 2];
        for a in 0..2 {
            for b in 0..2 {
                mdot[a][b] = d0[a][b] * qd[0] + d1[a][b] * qd[1];
            }
        }
        let md = mul2(&mdot, qd);
        ([md[0] - 0.5 * quad(&d0), md[1] - 0.5 * quad(&d1)], 0.5 * quad(&mdot))
    }

    /// The limit at the straight pose: passing through it at 1.6 rad/s, |C·q̇| stays below 2·m·L·r_max·|q̇|²/θ_r
    /// with the straight pose rounded (r_max = 2a, the triangle's circumradius) and tends to zero there; the cone's
    /// grows as 1/θ, a thousand times from θ = 10⁻³ to 10⁻⁶ rad, to 1 %.
    #[test]
    fn at_the_straight_pose_the_rounded_coriolis_term_is_bounded_and_the_cones_is_not() {
        let g = Geometry::default();
        let w = 1.6;
        let speed2 = w * w;
        for o in rounded_models() {
            let (a, _) = o.triangle.inradius_and_phase(&g);
            let bound = 2.0 * g.mass * g.length * 2.0 * a * speed2 / o.straight_rounding;
            let mut at_straight: f64 = 0.0;
            for k in 0..36 {
                // Lines through the straight pose at 10° steps, passing 0 to 3·θ_r off it.
                let psi = (10.0 * k as f64 + 3.0).to_radians();
                let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
                for miss in [0.0, 1e-9, 1e-5, 1e-3, 0.01, 0.03] {
                    let q = [miss * e[0], miss * e[1]];
                    let t = SegmentTerms::new(&g, &o, q, [w * d[0], w * d[1]]);
                    let size = t.coriolis[0].hypot(t.coriolis[1]);
                    assert!(size <= bound, "{o:?} ψ {psi} off {miss}: |C·q̇| {size} above {bound}");
                    if miss <= 1e-9 {
                        at_straight = at_straight.max(size);
                    }
                }
            }
            assert!(at_straight <= 1e-6 * bound, "{o:?}: |C·q̇| {at_straight} at the straight pose");
        }
        let cone = OffsetModel { straight_rounding: 0.0, ..OffsetModel::default() };
        let psi = 33f64.to_radians();
        let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
        let size = |miss: f64| {
            let t = SegmentTerms::new(&g, &cone, [miss * e[0], miss * e[1]], [w * d[0], w * d[1]]);
            t.coriolis[0].hypot(t.coriolis[1])
        };
        let ratio = size(1e-6) / size(1e-3);
        assert!((ratio / 1000.0 - 1.0).abs() < 0.01, "the cone's C·q̇ grows by {ratio} from 1e-3 to 1e-6 rad");
    }

    /// Energy balance through the straight pose: with d = 0, constant pressures and no contact, RK4 at h = 1e-5 s
    /// over 0.3 s, in motions aimed 10⁻³ rad beside the straight pose from four directions that pass within θ_r/2
    /// of it, with the straight pose and the vertices rounded. The vertices' rounding is C¹: r″ jumps at its edges,
    /// and a step across one has the error of a kink in the right-hand side. Those steps (a few per motion) are
    /// left out; over all the others the energy changes by at most 1e-9 of the kinetic energy's swing.
    #[test]
    fn energy_is_conserved_through_the_rounded_straight_pose() {
        let g = Geometry::default();
        for o in rounded_models() {
            let o = OffsetModel { vertex_rounding: 0.17, ..o };
            let mut model = Model { offset: o, ..Model::default() };
            model.identified.d = 0.0;
            let p = [0.02; 3];
            let rhs = |y: [f64; 4]| {
                let a = model.segment_acceleration([y[0], y[1]], [y[2], y[3]], p, [0.0, 0.0]);
                [y[2], y[3], a[0], a[1]]
            };
            // Which piece of r(ψ) a state is on: within the rounding of a vertex or not.
            let psi0 = o.triangle.inradius_and_phase(&g).1;
            let rounded = |y: &[f64; 4]| {
                let s =
                    (y[1].atan2(y[0]) - psi0).rem_euclid(core::f64::consts::TAU / 3.0) - core::f64::consts::FRAC_PI_3;
                core::f64::consts::FRAC_PI_3 - s.abs() < o.vertex_rounding
            };
            for start_deg in [40.0f64, 150.0, 265.0, 280.0] {
                let psi = start_deg.to_radians();
                let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
                let mut y = [0.03 * d[0] + 1e-3 * e[0], 0.03 * d[1] + 1e-3 * e[1], -1.6 * d[0], -1.6 * d[1]];
                let mut en = model.segment_energy([y[0], y[1]], [y[2], y[3]], p);
                let (mut lo, mut hi, mut change, mut closest) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, f64::INFINITY);
                let mut kinks = 0;
                let h = 1e-5;
                for _ in 0..30_000 {
                    let next = rk4(&rhs, y, h);
                    let after = model.segment_energy([next[0], next[1]], [next[2], next[3]], p);
                    if rounded(&y) == rounded(&next) {
                        change += (after - en).abs();
                    } else {
                        kinks += 1;
                    }
                    (y, en) = (next, after);
                    let kinetic = en - model.segment_energy([y[0], y[1]], [0.0, 0.0], p);
                    lo = lo.min(kinetic);
                    hi = hi.max(kinetic);
                    closest = closest.min(y[0].hypot(y[1]));
                }
                let at = format!("{o:?} from {start_deg}°");
                assert!(closest < 0.5 * o.straight_rounding, "{at}: the motion passes {closest} rad from straight");
                assert!(hi - lo > 1e-4, "{at}: the motion exchanges energy: {lo}..{hi} J");
                assert!(kinks <= 12, "{at}: {kinks} steps across the vertices' rounding");
                assert!(
                    change <= 1e-9 * (hi - lo),
                    "{at}: energy changed by {change} J against a swing of {} J",
                    hi - lo
                );
            }
        }
    }

    /// Energy balance: with d = 0, constant pressures and no contact, RK4 at h = 1e-5 s over 0.3 s keeps the
    /// energy to 1e-9 of the kinetic energy's swing (RK4's error, ≈ h⁴ per unit time, is far below), in a motion
    /// that swings in θ and ψ inside one sector of the triangle. Across a vertex r′ jumps, and with it M (the
    /// tangential row of J carries r′): the kinetic energy jumps at a continuous q̇, so the offset model conserves
    /// energy only between vertices (the PCC segment everywhere).
    #[test]
    fn energy_is_conserved_without_damping() {
        for o in models() {
            let mut model = Model { offset: o, ..Model::default() };
            model.identified.d = 0.0;
            // The chambers push along an edge normal of the triangle (150° for the authors', 120° for the paper's),
            // the middle of a sector.
            let normal = if o.triangle == Triangle::Paper { 120f64 } else { 150.0 }.to_radians();
            let v = [0.1 * normal.cos(), 0.1 * normal.sin()];
            let limits = crate::PressureLimits::default();
            let p = crate::allocate_segment(v, &limits, crate::NullCriterion::MinimumPressure).unwrap().pressures;
            let rhs = |y: [f64; 4]| {
                let a = model.segment_acceleration([y[0], y[1]], [y[2], y[3]], p, [0.0, 0.0]);
                [y[2], y[3], a[0], a[1]]
            };
            let psi0 = normal - 10f64.to_radians();
            let (c, s) = (psi0.cos(), psi0.sin());
            let mut y = [0.3 * c, 0.3 * s, 0.8 * c - 0.2 * s, 0.8 * s + 0.2 * c];
            let e0 = model.segment_energy([y[0], y[1]], [y[2], y[3]], p);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut drift, mut psi_lo, mut psi_hi): (f64, f64, f64) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
            let h = 1e-5;
            for _ in 0..30_000 {
                y = rk4(&rhs, y, h);
                let e = model.segment_energy([y[0], y[1]], [y[2], y[3]], p);
                drift = drift.max((e - e0).abs());
                let kinetic = e - model.segment_energy([y[0], y[1]], [0.0, 0.0], p);
                lo = lo.min(kinetic);
                hi = hi.max(kinetic);
                let psi = y[1].atan2(y[0]).to_degrees();
                psi_lo = psi_lo.min(psi);
                psi_hi = psi_hi.max(psi);
            }
            assert!(hi - lo > 1e-4, "the motion exchanges energy: {lo}..{hi} J");
            let mid = normal.to_degrees();
            assert!(psi_hi - psi_lo > 5.0 && psi_lo > mid - 55.0 && psi_hi < mid + 55.0, "ψ in {psi_lo}..{psi_hi}°");
            assert!(drift <= 1e-9 * (hi - lo), "{o:?}: drift {drift} J against a swing of {} J", hi - lo);
        }
    }

    /// In a fixed plane at rest the segment's acceleration along d(ψ) is minus the planar eq. 4's, for any
    /// pressures, to 1e-12 relative (A projected on d is −R(ψ)).
    #[test]
    fn at_rest_in_a_plane_the_acceleration_is_the_planar_one() {
        let model = Model::default();
        for k in 0..24 {
            let psi = (15.0 * k as f64 + 0.4).to_radians();
            let (c, s) = (psi.cos(), psi.sin());
            let theta = 0.35;
            let q = [theta * c, theta * s];
            let p = [0.2, 0.05, 0.1];
            let a = model.segment_acceleration(q, [0.0, 0.0], p, [0.0, 0.0]);
            let r_s = model.signed_offset(psi, -theta);
            let r = crate::pressure_map(psi);
            let u = r[0] * p[0] + r[1] * p[1] + r[2] * p[2];
            let dy = model.dynamics(-theta, 0.0, r_s);
            // Along d the planar inertia is d·M·d, but the 2-D acceleration along d is (M⁻¹τ)·d: equal when the
            // force is along d. Compare the forces instead: d·(M·q̈) = −(planar M·θ̈₁).
            let kin = SegmentKinematics::new(&model.geometry, &model.offset, q);
            let mq = mul2(&kin.inertia(&model.geometry), a);
            let along = mq[0] * c + mq[1] * s;
            let planar = dy.inertia * (dy.f + dy.b * u);
            assert!((along + planar).abs() <= 1e-12 * planar.abs().max(1.0), "ψ {psi}: {along} vs {}", -planar);
        }
    }
}
