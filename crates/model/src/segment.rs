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
//! With a straight-pose rounding θ_r ([`OffsetModel::straight_rounding`]) r_s(ψ) is replaced by
//! R(θ, ψ) = r_s(ψ)·φ(θ), φ = 1 − e^(−θ²/θ_r²) ([`Fade`]): ∂l/∂θ gains ∂R/∂θ·sin x, and ∂l/∂ψ = ∂R/∂ψ·sin x.
//!
//! Without that rounding the offset is not analytic at the straight pose: the layer the segment hinges on sits r(ψ)
//! from the centre on the side it bends to, so the height is L + r_s(ψ)·θ + O(θ²), a cone over q = 0, and r(ψ) has
//! corners at the triangle's vertices. The Jacobian is bounded there but depends on the direction of approach; at
//! q = 0 it is the limit along ψ = 0, as [`crate::bend_from_positions`] takes ψ = 0 for a straight arm.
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

/// The fade φ(θ) = 1 − e^(−θ²/θ_r²) of the segment's offset near the straight pose
/// ([`OffsetModel::straight_rounding`] θ_r), its derivatives, and division by θ through it: with θ_r = 0, φ = 1
/// (the cone) and a division by θ is one by max(θ, [`crate::segment_dynamics::MIN_BEND`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fade {
    /// φ, dφ/dθ (1/rad) and d²φ/dθ² (1/rad²).
    pub phi: [f64; 3],
    /// φ/θ (1/rad) with θ_r > 0 (0 at θ = 0); unused with θ_r = 0.
    over_theta: f64,
    /// θ at least `MIN_BEND` (rad), the cone's divisor.
    bend: f64,
    /// Whether θ_r > 0.
    rounded: bool,
}

impl Fade {
    /// At the bend `theta` (rad) with θ_r = `rounding` (rad).
    #[inline]
    pub fn new(rounding: f64, theta: f64) -> Self {
        let bend = theta.max(crate::segment_dynamics::MIN_BEND);
        if rounding == 0.0 {
            return Self { phi: [1.0, 0.0, 0.0], over_theta: 0.0, bend, rounded: false };
        }
        let w = 1.0 / (rounding * rounding);
        let u = theta * theta * w;
        let e = (-u).exp();
        // 1 − e^(−u) through exp_m1: exact to an ulp where u is small and φ/θ ≈ θ/θ_r².
        let phi = -(-u).exp_m1();
        let over_theta = if theta > 0.0 { phi / theta } else { 0.0 };
        Self { phi: [phi, 2.0 * theta * w * e, 2.0 * w * (1.0 - 2.0 * u) * e], over_theta, bend, rounded: true }
    }

    /// x·φ/θ: bounded through the straight pose with θ_r > 0, x/max(θ, `MIN_BEND`) with θ_r = 0.
    #[inline]
    pub fn per_bend(&self, x: f64) -> f64 {
        if self.rounded { x * self.over_theta } else { x / self.bend }
    }
}

/// The top-plate centre (m) and the 3×2 tip Jacobian ∂p_top/∂q (m/rad, rows x, y, z) at q (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentKinematics {
    /// q = (θx, θy) (rad).
    pub q: [f64; 2],
    /// Its polar form.
    pub polar: Polar,
    /// The offset R = r_s(ψ)·φ(θ) (m): r_s(ψ) itself without a straight-pose rounding.
    pub r_s: f64,
    /// ∂R/∂ψ (m/rad) and ∂²R/∂ψ² (m/rad²).
    pub r_s_psi: [f64; 2],
    /// ∂R/∂θ (m/rad), ∂²R/∂θ² (m/rad²) and ∂²R/∂θ∂ψ (m/rad²): zero without a straight-pose rounding.
    pub r_s_theta: [f64; 3],
    /// r_s(ψ), r_s′(ψ), r_s″(ψ) before the fade (m, m/rad, m/rad²).
    pub radial: [f64; 3],
    /// The fade φ(θ).
    pub fade: Fade,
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
        let radial = signed_radial(geometry, offset, polar.psi);
        let fade = Fade::new(offset.straight_rounding, polar.theta);
        let [r, r1, r2] = radial;
        let [phi, phi1, phi2] = fade.phi;
        let (r_s, r_s_prime, r_s_second) = (r * phi, r1 * phi, r2 * phi);
        let r_s_theta = [r * phi1, r * phi2, r1 * phi1];
        let x = 0.5 * polar.theta;
        let (sin_x, cos_x) = x.sin_cos();
        let (sinc_x, dsinc_x) = (sinc(x), dsinc(x));
        let length = geometry.length;
        let l = 0.5 * length * sinc_x + r_s * sin_x;
        let dl = 0.25 * length * dsinc_x + 0.5 * r_s * cos_x + r_s_theta[0] * sin_x;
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
        Self {
            q,
            polar,
            r_s,
            r_s_psi: [r_s_prime, r_s_second],
            r_s_theta,
            radial,
            fade,
            half_sinc: [sinc_x, dsinc_x],
            top,
            jacobian,
        }
    }

    /// M(q) (kg·m²) for the lumped mass at the chord midpoint, p_m = p_top/2: m·(J_mᵀ·J_m + (R²/4)·I), J_m =
    /// J/2 (R = r_s without a straight-pose rounding). In the plane ψ, d·M·d is the planar M(θ₁) =
    /// m·(r_s²/4 + h² + l²/4) (SPEC §2). The r_s²/4 term, the paper's, taken isotropic (m·r_s²/8·|q̇|² of kinetic
    /// energy): a choice, which the planar case cannot decide.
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
    /// with its vertices rounded over ±0.17 rad; each with the cone at the straight pose, which in a fixed plane is
    /// the planar arm at every bend.
    pub(crate) fn models() -> [OffsetModel; 4] {
        let o = OffsetModel { straight_rounding: 0.0, ..OffsetModel::default() };
        [
            o,
            OffsetModel { triangle: Triangle::Paper, ..o },
            OffsetModel { triangle: Triangle::Pcc, ..o },
            OffsetModel { vertex_rounding: 0.17, ..o },
        ]
    }

    /// The Jacobian at q = θ·(cos ψ, sin ψ) against central differences of the top-plate centre of step `h` (rad),
    /// to `tol` (m/rad) per entry.
    fn assert_jacobian_is_the_derivative(g: &Geometry, o: &OffsetModel, theta: f64, psi_deg: f64, h: f64, tol: f64) {
        let psi = f64::to_radians(psi_deg);
        let q = [theta * psi.cos(), theta * psi.sin()];
        let s = SegmentKinematics::new(g, o, q);
        for c in 0..2 {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let (pp, pm) = (SegmentKinematics::new(g, o, qp).top, SegmentKinematics::new(g, o, qm).top);
            for i in 0..3 {
                let fd = (pp[i] - pm[i]) / (2.0 * h);
                assert!(
                    (s.jacobian[i][c] - fd).abs() < tol,
                    "{o:?} θ {theta} ψ {psi_deg}°: J[{i}][{c}] {} vs {fd}",
                    s.jacobian[i][c]
                );
            }
        }
    }

    /// 10⁻¹² rad off the straight pose along ψ (rad) the Jacobian is the PCC segment's, (L/2)·I sideways and nothing
    /// vertical, to 1e-13 m/rad.
    fn assert_isotropic_at_the_straight_pose(g: &Geometry, o: &OffsetModel, psi: f64) {
        let s = SegmentKinematics::new(g, o, [1e-12 * psi.cos(), 1e-12 * psi.sin()]);
        let want = [[0.5 * g.length, 0.0], [0.0, 0.5 * g.length], [0.0, 0.0]];
        for (row, want_row) in s.jacobian.iter().zip(&want) {
            for (got, w) in row.iter().zip(want_row) {
                assert!((got - w).abs() < 1e-13, "ψ {psi}: J = {:?}", s.jacobian);
            }
        }
    }

    /// The offsets with the straight pose rounded over θ_r (rad), with and without rounded vertices: the models
    /// the straight-pose tests run on.
    pub(crate) fn rounded_models() -> [OffsetModel; 3] {
        let o = OffsetModel { straight_rounding: 1f64.to_radians(), ..OffsetModel::default() };
        [
            o,
            OffsetModel { vertex_rounding: 0.17, ..o },
            OffsetModel { straight_rounding: 0.05, triangle: Triangle::Paper, ..o },
        ]
    }

    /// The fade's φ′ and φ″ against central differences (step 1e-7 rad, tolerance 1e-6 relative to 1/θ_r and
    /// 1/θ_r²), φ/θ against φ divided by θ, and its limits: 0 at the straight pose, 1 to 1e-12 beyond 5.3·θ_r,
    /// and exactly (1, 0, 0) for the cone.
    #[test]
    fn the_fade_and_its_derivatives() {
        let rounding = 0.02;
        for theta in [1e-9, 1e-4, 0.004, 0.014, 0.02, 0.05, 0.3] {
            let f = Fade::new(rounding, theta);
            // φ is even in θ: the difference at θ < h reaches across the straight pose.
            let h = 1e-7;
            let (p, m) = (Fade::new(rounding, theta + h), Fade::new(rounding, (theta - h).abs()));
            let odd = if theta < h { -1.0 } else { 1.0 };
            assert!(
                ((p.phi[0] - m.phi[0]) / (2.0 * h) - f.phi[1]).abs() <= 1e-6 / rounding,
                "θ {theta}: φ′ {:?}",
                f.phi
            );
            let d2 = (p.phi[1] - odd * m.phi[1]) / (2.0 * h);
            assert!((d2 - f.phi[2]).abs() <= 1e-6 / (rounding * rounding), "θ {theta}: φ″ {d2} vs {:?}", f.phi);
            assert!((f.per_bend(1.0) - f.phi[0] / theta).abs() <= 1e-12 / rounding, "θ {theta}: φ/θ");
            assert!(f.phi[0] >= 0.0 && f.phi[0] <= 1.0);
        }
        assert_eq!(Fade::new(rounding, 0.0).phi[0], 0.0);
        assert_eq!(Fade::new(rounding, 0.0).per_bend(1.0), 0.0);
        assert!(1.0 - Fade::new(rounding, 5.3 * rounding).phi[0] <= 1e-12);
        let cone = Fade::new(0.0, 1e-9);
        assert_eq!(cone.phi, [1.0, 0.0, 0.0]);
        assert_eq!(cone.per_bend(1.0), 1.0 / crate::segment_dynamics::MIN_BEND);
    }

    /// With the straight pose rounded, the Jacobian is the derivative of the position there too: central
    /// differences (step 1e-7 rad where θ ≤ 0.005, else 1e-6) at bends inside the fade, to 1e-7 m/rad; and at
    /// the straight pose it is the PCC segment's, (L/2)·I sideways and nothing vertical, from every direction.
    #[test]
    fn with_the_straight_pose_rounded_the_jacobian_is_the_derivative_there_too() {
        let g = Geometry::default();
        for o in rounded_models() {
            for (theta, psi_deg) in [(0.004, 10.0), (0.012, 75.0), (0.02, 200.0), (0.05, 304.0), (0.1, 160.0)] {
                let h = if theta <= 0.005 { 1e-7 } else { 1e-6 };
                assert_jacobian_is_the_derivative(&g, &o, theta, psi_deg, h, 1e-7);
            }
            for k in 0..12 {
                assert_isotropic_at_the_straight_pose(&g, &o, (30.0 * k as f64 + 5.0).to_radians());
            }
        }
    }

    /// Beyond the fade the rounded segment is the cone's, which in a fixed plane is the planar arm: the top-plate
    /// centre, the Jacobian and M at θ ≥ 8·θ_r (φ = 1 − e^(−64)) equal the cone's to 1e-12 relative.
    #[test]
    fn beyond_the_fade_the_rounded_segment_is_the_cones() {
        let g = Geometry::default();
        for o in rounded_models() {
            let cone = OffsetModel { straight_rounding: 0.0, ..o };
            for k in 0..36 {
                let psi = (10.0 * k as f64 + 0.3).to_radians();
                for theta in [8.0 * o.straight_rounding, 0.77, 1.5, 3.0] {
                    let q = [theta * psi.cos(), theta * psi.sin()];
                    let (a, b) = (SegmentKinematics::new(&g, &o, q), SegmentKinematics::new(&g, &cone, q));
                    let scale = g.length;
                    for i in 0..3 {
                        assert!((a.top[i] - b.top[i]).abs() <= 1e-12 * scale, "ψ {psi} θ {theta}: top");
                        for c in 0..2 {
                            assert!((a.jacobian[i][c] - b.jacobian[i][c]).abs() <= 1e-12 * scale, "ψ {psi} θ {theta}");
                        }
                    }
                    let (ma, mb) = (a.inertia(&g), b.inertia(&g));
                    for (ra, rb) in ma.iter().zip(&mb) {
                        for (x, y) in ra.iter().zip(rb) {
                            assert!((x - y).abs() <= 1e-12 * mb[0][0].abs(), "ψ {psi} θ {theta}: M {ma:?} vs {mb:?}");
                        }
                    }
                }
            }
        }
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
                assert_jacobian_is_the_derivative(&g, &o, theta, psi_deg, 1e-6, 1e-8);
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
    /// direction; with an offset and no straight-pose rounding the vertical row is (r_s, r_s′) in the (d, e) frame
    /// of the approach (the cone).
    #[test]
    fn at_the_straight_pose() {
        let g = Geometry::default();
        let pcc = OffsetModel { triangle: Triangle::Pcc, ..OffsetModel::default() };
        for k in 0..12 {
            assert_isotropic_at_the_straight_pose(&g, &pcc, (30.0 * k as f64).to_radians());
        }
        let o = OffsetModel { straight_rounding: 0.0, ..OffsetModel::default() };
        let s = SegmentKinematics::new(&g, &o, [0.0, 0.0]);
        assert_eq!(s.top, [0.0, 0.0, g.length]);
        let (r_s, r_s_prime) = signed_offset(&g, &o, 0.0);
        assert!((s.jacobian[2][0] - r_s).abs() < 1e-15 && (s.jacobian[2][1] - r_s_prime).abs() < 1e-15);
        assert!(r_s < 0.0, "the layer on the side the tip moves to lowers the plate");
    }
}
