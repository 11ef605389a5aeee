//! Physics checks of the model (issue 2, item 4). Each states its tolerance and why.

use core::f64::consts::{PI, TAU};

use proptest::prelude::*;
use softsmart_model::{
    Geometry, Identified, Model, PressureLimits, allocate_chamber1, coriolis_torque, gravity_torque, inertia,
    inertia_derivative, potential_energy, pressure_map,
};

fn model() -> Model {
    Model::default()
}

/// Central difference of `f` at `x` with step `h`: truncation error f‴h²/6, rounding ≈ ε|f|/h.
fn central(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    (f(x + h) - f(x - h)) / (2.0 * h)
}

#[test]
fn coriolis_is_half_dm_dtheta_times_rate_squared() {
    // C·θ̇ = ½M′θ̇² with M′ from a central difference of M (h = 1e-5: truncation ≈ 1e-10·M‴,
    // rounding ≈ 1e-19/1e-5; relative tolerance 1e-7 covers both with a wide margin).
    let g = Geometry::default();
    for &r in &[0.0, -0.0176, -0.021, -0.036] {
        for i in 0..=60 {
            let th = -1.5 + i as f64 * 0.025; // crosses θ = 0
            let fd = central(|t| inertia(&g, t, r), th, 1e-5);
            let theta_dot = 3.0;
            let c = coriolis_torque(&g, th, theta_dot, r);
            let want = 0.5 * fd * theta_dot * theta_dot;
            assert!((c - want).abs() <= 1e-7 * want.abs() + 1e-13, "theta {th} r {r}: {c} vs {want}");
            assert!((inertia_derivative(&g, th, r) - fd).abs() <= 1e-7 * fd.abs() + 1e-14);
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential() {
    // G = dU/dθ with U = m·g·l·cos(θ/2) computed from the half chord directly (not from the closed form).
    let g = Geometry::default();
    let u = |t: f64, r: f64| {
        let a = softsmart_model::Arm::new(g.length, t, r);
        g.mass * g.gravity * a.l * a.cos_half
    };
    for &r in &[0.0, -0.021, 0.021] {
        for i in 0..=60 {
            let th = -1.5 + i as f64 * 0.05;
            assert!((u(th, r) - potential_energy(&g, th, r)).abs() < 1e-15);
            let fd = central(|t| u(t, r), th, 1e-5);
            let gt = gravity_torque(&g, th, r);
            assert!((gt - fd).abs() <= 1e-8 * (gt.abs() + 1e-3), "theta {th} r {r}: {gt} vs {fd}");
        }
    }
}

/// One classical RK4 step of the unforced model (u = 0, τ_ext = 0) at fixed r_s.
fn rk4(m: &Model, r: f64, th: f64, w: f64, dt: f64) -> (f64, f64) {
    let acc = |t: f64, v: f64| m.acceleration(t, v, r, 0.0, 0.0);
    let (k1x, k1v) = (w, acc(th, w));
    let (k2x, k2v) = (w + 0.5 * dt * k1v, acc(th + 0.5 * dt * k1x, w + 0.5 * dt * k1v));
    let (k3x, k3v) = (w + 0.5 * dt * k2v, acc(th + 0.5 * dt * k2x, w + 0.5 * dt * k2v));
    let (k4x, k4v) = (w + dt * k3v, acc(th + dt * k3x, w + dt * k3v));
    (th + dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x), w + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))
}

#[test]
fn energy_is_conserved_without_damping_and_input() {
    // Undamped, unforced eq. 4 conserves ½Mθ̇² + U + ½kθ². RK4 at dt = 5e-5 s (ω ≈ 20 rad/s, so
    // (ω·dt)⁴ ≈ 1e-12 per step) must keep the relative drift ≤ 1e-8 over 10 s (issue 2).
    for &r in &[0.0, -0.021, -0.036] {
        let m = Model { identified: Identified { d: 0.0, ..Identified::default() }, ..model() };
        let (mut th, mut w) = (-0.5, 2.0);
        let e0 = m.energy(th, w, r);
        let dt = 5e-5;
        let mut worst = 0.0f64;
        let (mut lo, mut hi) = (th, th);
        for _ in 0..200_000 {
            (th, w) = rk4(&m, r, th, w, dt);
            worst = worst.max(((m.energy(th, w, r) - e0) / e0).abs());
            lo = lo.min(th);
            hi = hi.max(th);
        }
        assert!(hi - lo > 0.2, "the test must actually swing the arm: range {lo}..{hi}");
        assert!(worst <= 1e-8, "r {r}: relative energy drift {worst:e}");
    }
}

#[test]
fn damping_dissipates_energy_at_rate_d_theta_dot_squared() {
    // dE/dt = −d·θ̇² for u = 0, τ_ext = 0. Over one RK4 step of 1e-5 s the energy change divided by dt
    // equals −d·θ̇² at the step midpoint to O(dt²) (relative ≈ 1e-6 here); tolerance 1e-4.
    let m = model();
    let r = -0.021;
    let dt = 1e-5;
    for &(th0, w0) in &[(-0.4, 1.0), (-0.1, -3.0), (0.0, 0.5)] {
        let (th1, w1) = rk4(&m, r, th0, w0, dt);
        let rate = (m.energy(th1, w1, r) - m.energy(th0, w0, r)) / dt;
        let w_mid = 0.5 * (w0 + w1);
        let want = -m.identified.d * w_mid * w_mid;
        assert!((rate - want).abs() <= 1e-4 * want.abs(), "at {th0}: {rate} vs {want}");
    }
}

#[test]
fn zero_offset_is_the_pcc_model() {
    // PCC closed forms (r = 0): l = (L/θ)·sin(θ/2), h = (L/2θ)cos(θ/2) − (L/θ²)sin(θ/2), M = m(h² + l²/4),
    // G = −m·g·L·(sin θ − θ cos θ)/(2θ²). Away from θ = 0 they are accurate; relative tolerance 1e-10
    // (their own cancellation near |θ| = 0.1 costs up to ≈ 1e-13).
    let g = Geometry::default();
    let (m, l_len, grav) = (g.mass, g.length, g.gravity);
    for i in 1..=30 {
        let th = -1.5 + (i as f64 - 1.0) * 0.0483; // from −1.5 to −0.1
        let l = l_len / th * (th / 2.0).sin();
        let h = l_len / (2.0 * th) * (th / 2.0).cos() - l_len / (th * th) * (th / 2.0).sin();
        let m_pcc = m * (h * h + l * l / 4.0);
        let g_pcc = -m * grav * l_len * (th.sin() - th * th.cos()) / (2.0 * th * th);
        assert!(((inertia(&g, th, 0.0) - m_pcc) / m_pcc).abs() < 1e-10, "M at {th}");
        assert!(((gravity_torque(&g, th, 0.0) - g_pcc) / g_pcc).abs() < 1e-10, "G at {th}");
        // And r → 0 converges linearly: the difference for r = 1e-9 is O(1e-9) relative.
        let dm = (inertia(&g, th, -1e-9) - m_pcc).abs() / m_pcc;
        assert!(dm < 1e-6, "M(r = 1e-9) - M_pcc at {th}: {dm:e}");
    }
}

#[test]
fn symmetry_under_theta_and_offset_reflection() {
    // Mirroring the bend (θ, r_s) → (−θ, −r_s) leaves M and U unchanged and flips G and M′.
    let g = Geometry::default();
    for i in 0..=30 {
        let th = -1.5 + i as f64 * 0.1;
        for &r in &[0.0, 0.021, -0.036] {
            assert!((inertia(&g, th, r) - inertia(&g, -th, -r)).abs() < 1e-18);
            assert!((gravity_torque(&g, th, r) + gravity_torque(&g, -th, -r)).abs() < 1e-16);
            assert!((inertia_derivative(&g, th, r) + inertia_derivative(&g, -th, -r)).abs() < 1e-18);
        }
    }
}

#[test]
fn pressure_map_columns_are_120_degrees_apart() {
    // R(ψ) = [sin ψ, cos ψ]·B: the columns of B are unit vectors 120° apart, so R(ψ) is the projection of
    // three chamber directions spaced by 120°: R_i(ψ) = sin(ψ + φ_i) with φ_i − φ_j = ±120°.
    let cols: Vec<(f64, f64)> = (0..3)
        .map(|i| {
            // Read the columns back from R at ψ = π/2 (gives B's first row) and ψ = 0 (second row).
            (pressure_map(PI / 2.0)[i], pressure_map(0.0)[i])
        })
        .collect();
    for (i, a) in cols.iter().enumerate() {
        assert!(((a.0 * a.0 + a.1 * a.1) - 1.0).abs() < 1e-15, "column {i} has unit length");
        let b = cols[(i + 1) % 3];
        let cos = a.0 * b.0 + a.1 * b.1;
        assert!((cos - (TAU / 3.0).cos()).abs() < 1e-15, "columns {i}, {}: cos {cos}", (i + 1) % 3);
    }
    // So the three entries sum to zero at every ψ: equal pressures produce no torque.
    for i in 0..100 {
        let r = pressure_map(i as f64 * 0.0634);
        assert!((r[0] + r[1] + r[2]).abs() < 1e-15);
    }
}

proptest! {
    #[test]
    fn allocation_round_trip(
        psi in 0.0f64..TAU,
        u in -0.4f64..0.4,
        p2 in 0.006f64..0.275,
        p3 in 0.006f64..0.275,
    ) {
        let lim = PressureLimits::default();
        let r1 = pressure_map(psi)[0];
        match allocate_chamber1(u, psi, p2, p3, &lim) {
            Err(_) => prop_assert!(r1.abs() < lim.r1_min),
            Ok(a) => {
                prop_assert!(a.p1 >= lim.p_min && a.p1 <= lim.p_max);
                match a.clamp {
                    softsmart_model::Clamp::None => {
                        prop_assert!((a.u_applied - u).abs() <= 1e-12, "{} vs {}", a.u_applied, u);
                        prop_assert_eq!(a.p1, a.p1_requested);
                    }
                    softsmart_model::Clamp::High => prop_assert!(a.p1_requested > lim.p_max),
                    softsmart_model::Clamp::Low => prop_assert!(a.p1_requested < lim.p_min),
                }
                // The applied input never overshoots the requested one: clamping moves it toward the bound.
                let r = pressure_map(psi);
                prop_assert!((a.u_applied - (r[0] * a.p1 + r[1] * p2 + r[2] * p3)).abs() < 1e-15);
            }
        }
    }
}
