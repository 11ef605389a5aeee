//! Forward and inverse kinematics (issue 2, item 4): FK → IK round trip ≤ 1e-12 m, the tip Jacobian
//! against finite differences, the torque of a tip force.

use core::f64::consts::TAU;

use proptest::prelude::*;
use softsmart_model::{
    BendSide, Frame, Geometry, OffsetModel, Triangle, bend_from_positions, tip_force_torque, tip_jacobian, top_position,
};

fn round_trip(offset: OffsetModel, psi: f64, theta: f64, frame: Frame) -> f64 {
    let g = Geometry::default();
    let r_s = offset.signed_offset(&g, psi, theta);
    let p = top_position(g.length, psi, theta, r_s);
    let base = [0.1, -0.2, 0.3];
    // Express base and top in the requested frame.
    let to_frame = |v: [f64; 3]| match frame {
        Frame::Base => v,
        Frame::CameraYUp => [v[0], v[2], -v[1]],
    };
    let top = [base[0] + p[0], base[1] + p[1], base[2] + p[2]];
    let s = bend_from_positions(&g, &offset, to_frame(base), to_frame(top), frame).unwrap();
    let q = top_position(g.length, s.psi, s.theta, s.r_s);
    (0..3).map(|i| (p[i] - q[i]).abs()).fold(0.0, f64::max)
}

proptest! {
    #[test]
    fn fk_ik_round_trip_negative_side(psi in 0.0f64..TAU, theta in -1.5f64..0.0, tri in 0usize..3, cam: bool) {
        let triangle = [Triangle::Authors, Triangle::Paper, Triangle::Pcc][tri];
        let offset = OffsetModel { triangle, ..OffsetModel::default() };
        let frame = if cam { Frame::CameraYUp } else { Frame::Base };
        let err = round_trip(offset, psi, theta, frame);
        prop_assert!(err <= 1e-12, "error {err:e} m");
    }

    #[test]
    fn fk_ik_round_trip_positive_side(psi in 0.0f64..TAU, theta in 0.0f64..1.5) {
        let offset = OffsetModel { bend_side: BendSide::Positive, ..OffsetModel::default() };
        let err = round_trip(offset, psi, theta, Frame::Base);
        prop_assert!(err <= 1e-12, "error {err:e} m");
    }

    #[test]
    fn ik_recovers_the_angles(psi in 0.01f64..6.27, theta in -1.5f64..-1e-3) {
        let g = Geometry::default();
        let o = OffsetModel::default();
        let r_s = o.signed_offset(&g, psi, theta);
        let p = top_position(g.length, psi, theta, r_s);
        let s = bend_from_positions(&g, &o, [0.0; 3], p, Frame::Base).unwrap();
        prop_assert!((s.theta - theta).abs() < 1e-12);
        prop_assert!((s.psi - psi).abs() < 1e-9, "{} vs {}", s.psi, psi);
        prop_assert!((s.r_s - r_s).abs() < 1e-9 * r_s.abs().max(1e-3));
    }

    #[test]
    fn tip_jacobian_is_the_derivative_of_the_top_position(psi in 0.0f64..TAU, theta in -1.5f64..1.5, r in -0.036f64..0.036) {
        // Central difference, h = 1e-6: truncation ≈ 1e-12·|p‴|, rounding ≈ 1e-16·0.2/1e-6 ≈ 2e-11 m/rad.
        let l = 0.185;
        let j = tip_jacobian(l, psi, theta, r);
        let a = top_position(l, psi, theta + 1e-6, r);
        let b = top_position(l, psi, theta - 1e-6, r);
        for i in 0..3 {
            let fd = (a[i] - b[i]) / 2e-6;
            prop_assert!((j[i] - fd).abs() < 1e-9, "component {i}: {} vs {fd}", j[i]);
        }
    }
}

#[test]
fn ik_at_theta_zero_is_straight() {
    let g = Geometry::default();
    let o = OffsetModel::default();
    let s = bend_from_positions(&g, &o, [0.0; 3], [0.0, 0.0, 0.185], Frame::Base).unwrap();
    assert_eq!((s.psi, s.theta), (0.0, 0.0));
    assert_eq!(s.r_s, -Triangle::Authors.offset(&g, 0.0));
}

#[test]
fn authors_log_row_gives_a_plausible_bend() {
    // First row of an authors' log (camera frame, y up): base and top positions in metres. The authors
    // logged x1 = −0.1249 rad for this row. We use the relative position only, so the value agrees to the
    // accuracy of the base's tilt (≈ 1e-3 rad here).
    let g = Geometry::default();
    let o = OffsetModel::default();
    let base = [0.119968, 0.002363, -0.079658];
    let top = [0.126967, 0.180106, -0.07102];
    let s = bend_from_positions(&g, &o, base, top, Frame::CameraYUp).unwrap();
    assert!((s.theta - (-0.1249)).abs() < 0.01, "theta {}", s.theta);
    assert!(s.psi > 4.5 && s.psi < 6.0, "psi {}", s.psi);
}

#[test]
fn tip_force_maps_to_torque_by_virtual_work() {
    // τ = J_tipᵀ f: a force along the tip velocity direction does positive work, one normal to it none.
    let (l, psi, th, r) = (0.185, 1.0, -0.6, -0.02);
    let j = tip_jacobian(l, psi, th, r);
    let n = (j[0] * j[0] + j[1] * j[1] + j[2] * j[2]).sqrt();
    let along = [j[0] / n, j[1] / n, j[2] / n];
    assert!((tip_force_torque(l, psi, th, r, along) - n).abs() < 1e-15);
    let normal = [-along[2] * psi.cos(), -along[2] * psi.sin(), (j[0] * psi.cos() + j[1] * psi.sin()) / n];
    assert!(tip_force_torque(l, psi, th, r, normal).abs() < 1e-15);
}
