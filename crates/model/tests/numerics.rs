//! Accuracy against high-precision values (mpmath at 150 significant digits, `reference/generate.py`, written with 20 digits), including
//! |θ| < 1e-6 and θ = 0 exactly, and finiteness for every finite input.
//!
//! Tolerance: relative error ≤ 1e-12 (issue 2). The series and closed forms are accurate to a few ulps
//! (≈ 1e-15); 1e-12 leaves room for the rounding of the 20-digit fixture and of the sums of terms. Where the
//! reference value is exactly zero, ours must be exactly zero too.

use proptest::prelude::*;
use softsmart_model::{
    Geometry, Model, coriolis_torque, gravity_torque, inertia, inertia_derivative, kinematics::Arm, tip_jacobian,
    top_position,
};

const PSI: f64 = 5.3;
const REL_TOL: f64 = 1e-12;

struct Row {
    theta: f64,
    r_s: f64,
    vals: [f64; 11],
}

fn reference_rows() -> Vec<Row> {
    let text = include_str!("reference/reference.csv");
    text.lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("fixture is numeric")).collect();
            assert_eq!(v.len(), 13, "fixture row width");
            Row { theta: v[0], r_s: v[1], vals: v[2..].try_into().unwrap() }
        })
        .collect()
}

fn ours(g: &Geometry, theta: f64, r_s: f64) -> [f64; 11] {
    let a = Arm::new(g.length, theta, r_s);
    let p = top_position(g.length, PSI, theta, r_s);
    let j = tip_jacobian(g.length, PSI, theta, r_s);
    [
        a.l,
        a.h,
        inertia(g, theta, r_s),
        inertia_derivative(g, theta, r_s),
        gravity_torque(g, theta, r_s),
        p[0],
        p[1],
        p[2],
        j[0],
        j[1],
        j[2],
    ]
}

#[test]
fn relative_error_against_high_precision_values() {
    const NAMES: [&str; 11] = ["l", "h", "M", "M'", "G", "p_x", "p_y", "p_z", "J_x", "J_y", "J_z"];
    let g = Geometry::default();
    let rows = reference_rows();
    assert!(rows.len() > 150, "fixture has {} rows", rows.len());
    assert!(rows.iter().any(|r| r.theta == 0.0) && rows.iter().any(|r| r.theta != 0.0 && r.theta.abs() < 1e-6));
    let mut worst = 0.0f64;
    for row in &rows {
        let got = ours(&g, row.theta, row.r_s);
        for (i, (&want, &have)) in row.vals.iter().zip(&got).enumerate() {
            assert!(have.is_finite());
            if want == 0.0 {
                assert_eq!(have, 0.0, "{} at theta {} r_s {}: want exactly 0", NAMES[i], row.theta, row.r_s);
                continue;
            }
            let rel = ((have - want) / want).abs();
            worst = worst.max(rel);
            assert!(
                rel <= REL_TOL,
                "{} at theta {:e} r_s {}: {have:e} vs {want:e} (rel {rel:.2e})",
                NAMES[i],
                row.theta,
                row.r_s
            );
        }
    }
    eprintln!("worst relative error over {} rows: {worst:.2e}", rows.len());
}

#[test]
fn coriolis_torque_at_zero_is_the_limit() {
    // SPEC §2: C(0)·θ̇ = −m·r·L·θ̇²/24, approached continuously from both sides.
    let g = Geometry::default();
    let r = -0.021;
    let want = -g.mass * r * g.length * 2.0f64.powi(2) / 24.0;
    for th in [0.0, 1e-9, -1e-9, 1e-7] {
        let c = coriolis_torque(&g, th, 2.0, r);
        // C·θ̇ has slope ≈ 2e-4 N·m/rad at 0 for θ̇ = 2, so at θ the limit holds to 1e-3·|θ|.
        assert!((c - want).abs() <= 1e-12 * want.abs() + 1e-3 * th.abs(), "theta {th}: {c} vs {want}");
    }
}

proptest! {
    /// Every geometric and dynamic term is finite for any finite θ (sin/cos of huge arguments are
    /// finite and the closed forms are written so that no intermediate overflows).
    #[test]
    fn finite_for_any_finite_theta(
        theta in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO,
        theta_dot in -1e6f64..1e6,
        r_s in -0.058f64..0.058,
    ) {
        let g = Geometry::default();
        let a = Arm::new(g.length, theta, r_s);
        for v in [a.l, a.h, a.h_prime, inertia(&g, theta, r_s), inertia_derivative(&g, theta, r_s),
                  coriolis_torque(&g, theta, theta_dot, r_s), gravity_torque(&g, theta, r_s)] {
            prop_assert!(v.is_finite(), "at theta {}", theta);
        }
        for v in top_position(0.185, 1.0, theta, r_s).into_iter().chain(tip_jacobian(0.185, 1.0, theta, r_s)) {
            prop_assert!(v.is_finite());
        }
    }

    /// M > 0, and f and b of eq. 5 are finite, for |θ| up to 1e6 rad (far past any physical bend; beyond
    /// about 1e150 rad the PCC inertia ~ (L/θ)² underflows to zero and k·θ/M overflows).
    #[test]
    fn positive_inertia_and_finite_control_form(
        theta in -1e6f64..1e6,
        theta_dot in -1e6f64..1e6,
        r_s in -0.058f64..0.058,
    ) {
        let d = Model::default().dynamics(theta, theta_dot, r_s);
        prop_assert!(d.inertia > 0.0);
        prop_assert!(d.f.is_finite() && d.b.is_finite(), "{:?} at theta {}", d, theta);
    }
}
