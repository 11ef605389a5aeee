//! Kinematics of the segment bending in any direction (issue 13, item 1, begun): the augmented rigid arm of
//! SPEC §1 in the coordinates q = (θx, θy) = θ·(cos ψ, sin ψ), θ = |q| ≥ 0 the bend and ψ the direction the tip
//! moves in, which have no singularity at the straight pose (srl-ethz/3d-soft-trunk's `thetax` coordinates).
//!
//! The planar model is a special case: in the plane ψ its angle is θ₁ = −|q| (the authors' convention, θ₁ ≤ 0,
//! SPEC §1), i.e. q = −θ₁·d(ψ), with its signed offset r_s = −κ·r(ψ) (κ = 1 for [`crate::OffsetSign::Signed`]).
//! With x = θ/2, d = q/θ and e = (−sin ψ, cos ψ):
//! - l = (L/2)·sinc x + r_s·sin x (the planar l at θ₁ = −θ), and the top-plate centre
//!   p_top = 2l·(sin x·d, cos x) = (l·sinc x·q, 2l·cos x): the PCC part (r_s = 0) is analytic in q through the
//!   straight pose, every removable singularity being one of [`crate::series`]'s;
//! - ∂p_top/∂q = ∂p_top/∂θ·dᵀ + (1/θ)·∂p_top/∂ψ·eᵀ, with ∂l/∂θ = (L/4)·sinc′ x + (r_s/2)·cos x and
//!   ∂l/∂ψ = r_s′(ψ)·sin x, each 1/θ taken into a sinc.
//!
//! The offset is not analytic at the straight pose: the layer the segment hinges on sits r(ψ) from the centre on
//! the side it bends to, so the height is L + r_s(ψ)·θ + O(θ²), a cone over q = 0, and r(ψ) has corners at the
//! triangle's vertices. The Jacobian is bounded there but depends on the direction of approach; at q = 0 it is
//! the limit along ψ = 0, as [`crate::bend_from_positions`] takes ψ = 0 for a straight arm.
//!
//! The dynamics built on these (C(q, q̇)·q̇, which through the offset's ψ-dependence grows as 1/θ near the straight
//! pose, and the control form) are [`crate::segment_dynamics`]'s.

use crate::series::{dsinc, sinc};
use crate::{Geometry, OffsetModel};

/// The bend θ = |q| (rad), its direction ψ ∈ (−π, π] (0 at q = 0) and the unit vectors d(ψ), e(ψ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polar {
    /// θ = |q| (rad).
    pub theta: f64,
    /// ψ (rad).
    pub psi: f64,
    /// d(ψ) = (cos ψ, sin ψ).
    pub d: [f64; 2],
    /// e(ψ) = (−sin ψ, cos ψ).
    pub e: [f64; 2],
}

impl Polar {
    /// Of q = (θx, θy).
    #[inline]
    pub fn of(q: [f64; 2]) -> Self {
        let theta = q[0].hypot(q[1]);
        let psi = if theta > 0.0 { q[1].atan2(q[0]) } else { 0.0 };
        let (s, c) = psi.sin_cos();
        Self { theta, psi, d: [c, s], e: [-s, c] }
    }
}

/// The segment's signed offset r_s(ψ) (m) and dr_s/dψ (m/rad): the planar model's at θ₁ = −|q| ≤ 0.
#[inline]
pub fn signed_offset(geometry: &Geometry, offset: &OffsetModel, psi: f64) -> (f64, f64) {
    let [r, r1, _] = signed_radial(geometry, offset, psi);
    (r, r1)
}

/// r_s(ψ), dr_s/dψ and d²r_s/dψ² (m, m/rad, m/rad²): [`signed_offset`] with the second derivative the dynamics read.
#[inline]
pub fn signed_radial(geometry: &Geometry, offset: &OffsetModel, psi: f64) -> [f64; 3] {
    let kappa = offset.kappa();
    offset.radial(geometry, psi).map(|v| -kappa * v)
}

/// The top-plate centre (m) and the 3×2 tip Jacobian ∂p_top/∂q (m/rad, rows x, y, z) at q (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentKinematics {
    /// q = (θx, θy) (rad).
    pub q: [f64; 2],
    /// Its polar form.
    pub polar: Polar,
    /// r_s(ψ) (m).
    pub r_s: f64,
    /// dr_s/dψ (m/rad) and d²r_s/dψ² (m/rad²).
    pub r_s_psi: [f64; 2],
    /// sinc(θ/2) and sinc′(θ/2).
    pub half_sinc: [f64; 2],
    /// p_top (m).
    pub top: [f64; 3],
    /// ∂p_top/∂q (m/rad): `jacobian[row][column]`, rows x, y, z, columns θx, θy.
    pub jacobian: [[f64; 2]; 3],
}

impl SegmentKinematics {
    /// At q (rad).
    pub fn new(geometry: &Geometry, offset: &OffsetModel, q: [f64; 2]) -> Self {
        let polar = Polar::of(q);
        let [r_s, r_s_prime, r_s_second] = signed_radial(geometry, offset, polar.psi);
        let x = 0.5 * polar.theta;
        let (sin_x, cos_x) = x.sin_cos();
        let (sinc_x, dsinc_x) = (sinc(x), dsinc(x));
        let length = geometry.length;
        let l = 0.5 * length * sinc_x + r_s * sin_x;
        let dl = 0.25 * length * dsinc_x + 0.5 * r_s * cos_x;
        // p_top = (l·sinc x·q, 2l·cos x).
        let top = [l * sinc_x * q[0], l * sinc_x * q[1], 2.0 * l * cos_x];
        // Radial: ∂p/∂θ = ((2l′ sin x + l cos x)·d, 2l′ cos x − l sin x). Tangential: (1/θ)·∂p/∂ψ =
        // (l·sinc x·e + r_s′·sin x·sinc x·d, r_s′·sinc x·cos x), from 2 sin x/θ = sinc x.
        let radial_h = 2.0 * dl * sin_x + l * cos_x;
        let radial_z = 2.0 * dl * cos_x - l * sin_x;
        let (d, e) = (polar.d, polar.e);
        let tangential_e = l * sinc_x;
        let tangential_d = r_s_prime * sin_x * sinc_x;
        let tangential_z = r_s_prime * sinc_x * cos_x;
        let mut jacobian = [[0.0; 2]; 3];
        for c in 0..2 {
            for row in 0..2 {
                jacobian[row][c] =
                    radial_h * d[row] * d[c] + tangential_e * e[row] * e[c] + tangential_d * d[row] * e[c];
            }
            jacobian[2][c] = radial_z * d[c] + tangential_z * e[c];
        }
        Self { q, polar, r_s, r_s_psi: [r_s_prime, r_s_second], half_sinc: [sinc_x, dsinc_x], top, jacobian }
    }

    /// M(q) (kg·m²) for the lumped mass at the chord midpoint, p_m = p_top/2: m·(J_mᵀ·J_m + (r_s²/4)·I), J_m =
    /// J/2. In the plane ψ, d·M·d is the planar M(θ₁) = m·(r_s²/4 + h² + l²/4) (SPEC §2). The r_s²/4 term, the
    /// paper's, taken isotropic (m·r_s²/8·|q̇|² of kinetic energy): a choice, which the planar case cannot decide.
    pub fn inertia(&self, geometry: &Geometry) -> [[f64; 2]; 2] {
        let j = &self.jacobian;
        let m = geometry.mass;
        let mut out = [[0.0; 2]; 2];
        for (a, row) in out.iter_mut().enumerate() {
            for (b, v) in row.iter_mut().enumerate() {
                let jtj: f64 = (0..3).map(|i| j[i][a] * j[i][b]).sum();
                *v = m * (0.25 * jtj + if a == b { 0.25 * self.r_s * self.r_s } else { 0.0 });
            }
        }
        out
    }

    /// G(q) = ∇U (N·m), U = m·g·z_m = m·g·p_top,z/2: m·g/2 times the Jacobian's vertical row. In the plane ψ,
    /// d·G = −G(θ₁) (the planar angle runs the other way).
    pub fn gravity_torque(&self, geometry: &Geometry) -> [f64; 2] {
        let w = 0.5 * geometry.mass * geometry.gravity;
        [w * self.jacobian[2][0], w * self.jacobian[2][1]]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::Triangle;
    use crate::kinematics::{tip_jacobian, top_position};

    /// The offsets the segment's tests run on: the authors' triangle, the paper's, none (PCC), and the authors'
    /// with its vertices rounded over ±0.17 rad.
    pub(crate) fn models() -> [OffsetModel; 4] {
        let o = OffsetModel::default();
        [
            o,
            OffsetModel { triangle: Triangle::Paper, ..o },
            OffsetModel { triangle: Triangle::Pcc, ..o },
            OffsetModel { vertex_rounding: 0.17, ..o },
        ]
    }

    /// In a fixed plane ψ the segment is the planar arm at θ₁ = −|q|: the same top-plate centre and, along
    /// d(ψ), the planar tip Jacobian with its sign flipped (∂/∂|q| = −∂/∂θ₁), to 1e-12 relative.
    #[test]
    fn in_a_fixed_plane_it_is_the_planar_arm() {
        let g = Geometry::default();
        for o in models() {
            for k in 0..72 {
                let psi = (5.0 * k as f64 + 0.3).to_radians();
                let psi_wrapped = if psi > core::f64::consts::PI { psi - core::f64::consts::TAU } else { psi };
                for theta in [1e-9, 1e-4, 0.07, 0.4, 0.77, 1.5, 3.0] {
                    let q = [theta * psi.cos(), theta * psi.sin()];
                    let s = SegmentKinematics::new(&g, &o, q);
                    assert!((s.polar.psi - psi_wrapped).abs() < 1e-12);
                    // ψ back from atan2 differs from the given one by round-off, and so does r(ψ).
                    let r_s = o.signed_offset(&g, psi, -theta);
                    assert!((s.r_s - r_s).abs() <= 1e-15, "ψ {psi}: r_s {} vs {r_s}", s.r_s);
                    let p = top_position(g.length, psi, -theta, s.r_s);
                    let j = tip_jacobian(g.length, psi, -theta, s.r_s);
                    let scale = g.length;
                    for i in 0..3 {
                        assert!((s.top[i] - p[i]).abs() <= 1e-12 * scale, "ψ {psi} θ {theta}: {:?} vs {p:?}", s.top);
                        let along = s.jacobian[i][0] * psi.cos() + s.jacobian[i][1] * psi.sin();
                        assert!(
                            (along + j[i]).abs() <= 1e-12 * scale,
                            "ψ {psi} θ {theta}: row {i} {along} vs {}",
                            -j[i]
                        );
                    }
                }
            }
        }
    }

    /// In a fixed plane, M(q) along d(ψ) is the planar inertia and G(q) along d(ψ) minus the planar gravity
    /// torque, to 1e-12 relative; M is symmetric positive definite everywhere tried.
    #[test]
    fn in_a_fixed_plane_inertia_and_gravity_are_the_planar_ones() {
        let g = Geometry::default();
        for o in models() {
            for k in 0..72 {
                let psi = (5.0 * k as f64 + 0.3).to_radians();
                for theta in [1e-9, 1e-4, 0.07, 0.4, 0.77, 1.5, 3.0] {
                    let (c, s_) = (psi.cos(), psi.sin());
                    let s = SegmentKinematics::new(&g, &o, [theta * c, theta * s_]);
                    let m = s.inertia(&g);
                    let along = c * (m[0][0] * c + m[0][1] * s_) + s_ * (m[1][0] * c + m[1][1] * s_);
                    let planar = crate::dynamics::inertia(&g, -theta, s.r_s);
                    assert!((along - planar).abs() <= 1e-12 * planar, "ψ {psi} θ {theta}: {along} vs {planar}");
                    assert_eq!(m[0][1], m[1][0]);
                    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
                    assert!(m[0][0] > 0.0 && det > 0.0, "M = {m:?}");
                    let gq = s.gravity_torque(&g);
                    let g_along = c * gq[0] + s_ * gq[1];
                    let g_planar = crate::dynamics::gravity_torque(&g, -theta, s.r_s);
                    let scale = g.mass * g.gravity * g.length;
                    assert!(
                        (g_along + g_planar).abs() <= 1e-12 * scale,
                        "ψ {psi} θ {theta}: {g_along} vs {}",
                        -g_planar
                    );
                }
            }
        }
    }

    /// The Jacobian against central differences of the top-plate centre (step 1e-6 rad: truncation ≈ 1e-12 m,
    /// round-off ≈ 1e-10 m/rad), tolerance 1e-8 m/rad, away from the straight pose and the triangle's vertices.
    #[test]
    fn the_jacobian_is_the_derivative_of_the_position() {
        let g = Geometry::default();
        for o in models() {
            for (theta, psi_deg) in [(0.3, 10.0), (0.05, 75.0), (1.2, 200.0), (0.6, 304.0), (2.5, 160.0)] {
                let psi = f64::to_radians(psi_deg);
                let q = [theta * psi.cos(), theta * psi.sin()];
                let s = SegmentKinematics::new(&g, &o, q);
                let h = 1e-6;
                for c in 0..2 {
                    let (mut qp, mut qm) = (q, q);
                    qp[c] += h;
                    qm[c] -= h;
                    let (pp, pm) = (SegmentKinematics::new(&g, &o, qp).top, SegmentKinematics::new(&g, &o, qm).top);
                    for i in 0..3 {
                        let fd = (pp[i] - pm[i]) / (2.0 * h);
                        assert!(
                            (s.jacobian[i][c] - fd).abs() < 1e-8,
                            "θ {theta} ψ {psi_deg}°: J[{i}][{c}] {} vs {fd}",
                            s.jacobian[i][c]
                        );
                    }
                }
            }
        }
    }

    /// Analytic through the straight pose: the PCC segment's top plate and Jacobian at θ ∈ [1e-9, 1e-3] against
    /// their Taylor series with exact rational coefficients, ρ = L(θ/2 − θ³/24 + θ⁵/720 − θ⁷/40320),
    /// z = L(1 − θ²/6 + θ⁴/120 − θ⁶/5040), ρ/θ, ∂ρ/∂θ, ∂z/∂θ likewise: a reference exact to far below one ulp there
    /// (the first neglected term is below 1e-22 relative at θ = 1e-3), to 1e-12 relative per entry, the horizontal
    /// block of J normwise (M and G are algebraic in these).
    #[test]
    fn analytic_through_the_straight_pose_against_the_series() {
        let g = Geometry::default();
        let pcc = OffsetModel { triangle: Triangle::Pcc, ..OffsetModel::default() };
        let l = g.length;
        for theta in [1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 3e-4, 1e-3] {
            let t2 = theta * theta;
            let rho = l * theta * (0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2 * t2 * t2 / 40320.0);
            let rho_over = l * (0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2 * t2 * t2 / 40320.0);
            let rho_t = l * (0.5 - t2 / 8.0 + t2 * t2 / 144.0 - t2 * t2 * t2 / 5760.0);
            let z = l * (1.0 - t2 / 6.0 + t2 * t2 / 120.0 - t2 * t2 * t2 / 5040.0);
            let z_t = l * theta * (-1.0 / 3.0 + t2 / 30.0 - t2 * t2 / 840.0 + t2 * t2 * t2 / 45360.0);
            for k in 0..8 {
                let psi = (45.0 * k as f64 + 10.0).to_radians();
                let (d, e) = ([psi.cos(), psi.sin()], [-psi.sin(), psi.cos()]);
                let s = SegmentKinematics::new(&g, &pcc, [theta * d[0], theta * d[1]]);
                let close = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.abs();
                for i in 0..2 {
                    assert!(close(s.top[i], rho * d[i]), "θ {theta}: top {:?}", s.top);
                    for c in 0..2 {
                        // The horizontal block, normwise (its off-diagonal entries are differences of O(L) terms).
                        let want = rho_t * d[i] * d[c] + rho_over * e[i] * e[c];
                        let err = (s.jacobian[i][c] - want).abs();
                        assert!(err <= 1e-12 * rho_over, "θ {theta} J[{i}][{c}] {} vs {want}", s.jacobian[i][c]);
                    }
                    assert!(close(s.jacobian[2][i], z_t * d[i]), "θ {theta} J[2][{i}]");
                }
                assert!(close(s.top[2], z), "θ {theta}: z {} vs {z}", s.top[2]);
            }
        }
    }

    /// Straight: the PCC segment's Jacobian is isotropic, (L/2)·I sideways and nothing vertical, from every
    /// direction; with an offset the vertical row is (r_s, r_s′) in the (d, e) frame of the approach (the cone).
    #[test]
    fn at_the_straight_pose() {
        let g = Geometry::default();
        let pcc = OffsetModel { triangle: Triangle::Pcc, ..OffsetModel::default() };
        for k in 0..12 {
            let psi = (30.0 * k as f64).to_radians();
            let q = [1e-12 * psi.cos(), 1e-12 * psi.sin()];
            let s = SegmentKinematics::new(&g, &pcc, q);
            let want = [[0.5 * g.length, 0.0], [0.0, 0.5 * g.length], [0.0, 0.0]];
            for (row, want_row) in s.jacobian.iter().zip(&want) {
                for (got, w) in row.iter().zip(want_row) {
                    assert!((got - w).abs() < 1e-13, "ψ {psi}: J = {:?}", s.jacobian);
                }
            }
        }
        let o = OffsetModel::default();
        let s = SegmentKinematics::new(&g, &o, [0.0, 0.0]);
        assert_eq!(s.top, [0.0, 0.0, g.length]);
        let (r_s, r_s_prime) = signed_offset(&g, &o, 0.0);
        assert!((s.jacobian[2][0] - r_s).abs() < 1e-15 && (s.jacobian[2][1] - r_s_prime).abs() < 1e-15);
        assert!(r_s < 0.0, "the layer on the side the tip moves to lowers the plate");
    }
}
