//! The nonlinear disturbance observer in closed loop on a synthetic plant (issue 3, item 7).

use crate::common;

use common::*;
use softsmart_control::settings::ObserverInput;
use softsmart_control::{Controller, RefSample, Settings, SmcNdob};
use softsmart_model::{Model, PressureLimits};

/// The law cancels the whole nominal model (c_d = 1) and the plant equals it, so the lumped disturbance of
/// eq. 5 is exactly Δ = τ_ext/M(θ). Theorem 1 and eq. 14 are continuous-time statements: with the identified
/// d = 0.86 N·m·s/rad the plant's velocity settles in M/d ≈ 1 ms, ten times faster than the 100 Hz loop
/// samples it, and the sampled loop rings (see `law.damping_compensation`). The synthetic nominal model here
/// has d = 0.02 N·m·s/rad (M/d ≈ 45 ms), which the loop resolves, so the sampled system is the one the
/// theorem describes.
fn exact_settings() -> Settings {
    let mut s = Settings::default();
    s.law.damping_compensation = 1.0;
    s.model.identified.d = 0.02;
    s
}

fn true_disturbance(model: &Model, t: &Tick) -> f64 {
    t.tau_ext / model.dynamics(t.theta, t.theta_dot, model.signed_offset(PSI, t.theta)).inertia
}

#[test]
fn estimate_of_a_constant_disturbance_converges_at_rate_k_w() {
    // Δ̂̇ = k_w(Δ − Δ̂) (eq. 14): after a step of τ_ext, ln|Δ − Δ̂| falls with slope −k_w. Explicit Euler at
    // 100 Hz gives −ln(1 − k_w·dt)/dt (5 % above k_w at k_w = 10); velocity estimation adds a little more:
    // tolerance 12 %.
    for k_w in [2.0, 5.0, 10.0] {
        let mut s = exact_settings();
        s.observer.k_w = k_w;
        let model = s.model;
        let mut plant = Plant::new(model, -0.3);
        let mut c = SmcNdob::new(&s).unwrap();
        let t0 = 3.0;
        let tau: Box<Torque> = Box::new(move |t, _, _| if t >= t0 { 0.04 } else { 0.0 });
        let log = run(&mut c, &mut plant, t0 + 8.0 / k_w + 1.0, &constant(-0.3), &*tau);
        let err: Vec<(f64, f64)> = log
            .iter()
            .filter(|t| t.t > t0)
            .map(|t| (t.t, true_disturbance(&model, t) - t.out.telemetry.disturbance_estimate))
            .collect();
        let e0 = err[0].1.abs();
        assert!(e0 > 30.0, "the step must be a real disturbance: |Δ̃(t0)| = {e0}");
        // Least-squares slope of ln|Δ̃| where it lies between 50 % and 2 % of its initial value.
        let pts: Vec<(f64, f64)> = err
            .iter()
            .filter(|p| p.1.abs() < 0.5 * e0 && p.1.abs() > 0.02 * e0)
            .map(|p| (p.0, p.1.abs().ln()))
            .collect();
        assert!(pts.len() > 10, "k_w {k_w}: {} points in the fit window", pts.len());
        let n = pts.len() as f64;
        let (mt, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let slope = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
        let rate = -slope;
        assert!((rate - k_w).abs() <= 0.12 * k_w, "k_w {k_w}: fitted rate {rate:.3} /s");
        // And it converges: the final error is below 1 % of the step.
        assert!(err.last().unwrap().1.abs() < 0.01 * e0);
    }
}

#[test]
fn theorem_1_bounds_hold_under_a_slowly_varying_disturbance() {
    // τ_ext = 0.01·sin(2π·0.5·t) N·m, so Δ ≈ 11·sin(πt) rad/s². γ = max|Δ̇| is measured on the run itself.
    // Theorem 1 (k_w, k_sf > ½, no clamp): ultimately |Δ̃| ≤ β = γ/(k_w − ½), and |σ| ≤ (β − η)/k_sf if
    // β > η + k_sf·μ, else βμ/(k_sf·μ + η). "Ultimately": after 8/k_w s. The steady error of a first-order
    // estimator of a sinusoid is Δ·ω/√(k_w² + ω²), about 0.8·β here: the bound is tested close to its edge.
    let mut s = exact_settings();
    s.observer.k_w = 5.0;
    s.law.k_sf = 10.0;
    s.law.eta = 2.0;
    s.law.mu = 0.05;
    s.limits = PressureLimits { p_max: 1.0, ..PressureLimits::default() };
    let model = s.model;
    let mut plant = Plant::new(model, -0.3);
    let mut c = SmcNdob::new(&s).unwrap();
    let tau: Box<Torque> = Box::new(|t, _, _| 0.01 * (std::f64::consts::PI * t).sin());
    let log = run(&mut c, &mut plant, 12.0, &constant(-0.3), &*tau);
    // The run starts at rest away from equilibrium; from 1 s on the command never clamps (Theorem 1's premise).
    let clamps = log.iter().filter(|t| t.t > 1.0 && t.out.command.clamp != softsmart_model::Clamp::None).count();
    assert_eq!(clamps, 0, "Theorem 1 needs the applied input equal to the computed one");
    let delta: Vec<f64> = log.iter().map(|t| true_disturbance(&model, t)).collect();
    let gamma = delta.windows(2).map(|w| ((w[1] - w[0]) / PERIOD).abs()).fold(0.0, f64::max);
    let (k_w, k_sf, eta, mu) = (s.observer.k_w, s.law.k_sf, s.law.eta, s.law.mu);
    let beta = gamma / (k_w - 0.5);
    let sigma_bound = if beta > eta + k_sf * mu { (beta - eta) / k_sf } else { beta * mu / (k_sf * mu + eta) };
    let settle = (8.0 / k_w).max(2.0);
    let late: Vec<(f64, f64)> = log
        .iter()
        .zip(&delta)
        .filter(|(t, _)| t.t > settle)
        .map(|(t, d)| ((d - t.out.telemetry.disturbance_estimate).abs(), t.out.telemetry.sliding_surface.abs()))
        .collect();
    let max_dt = late.iter().map(|p| p.0).fold(0.0, f64::max);
    let max_sigma = late.iter().map(|p| p.1).fold(0.0, f64::max);
    assert!(max_dt <= beta, "max|Δ̃| = {max_dt:.3} exceeds β = {beta:.3} (γ = {gamma:.2})");
    assert!(max_dt > 0.5 * beta, "the test must come near the bound: {max_dt:.3} vs β = {beta:.3}");
    assert!(max_sigma <= sigma_bound, "max|σ| = {max_sigma:.4} exceeds {sigma_bound:.4}");
    eprintln!(
        "gamma {gamma:.2}, max|dtilde| {max_dt:.3} <= beta {beta:.3}; max|sigma| {max_sigma:.4} <= {sigma_bound:.4}"
    );
}

fn pushing_into_a_wall(input: ObserverInput) -> Vec<Tick> {
    let mut s = Settings::default();
    s.observer.input = input;
    let mut plant = Plant::new(s.model, -0.1);
    let mut c = SmcNdob::new(&s).unwrap();
    let reference = |t: f64| {
        let th = (-0.1 - 0.02 * t).max(-0.5);
        RefSample { theta: th, theta_dot: if th > -0.5 { -0.02 } else { 0.0 }, theta_ddot: 0.0 }
    };
    let w = wall(-0.2, 20.0, |_| true);
    run(&mut c, &mut plant, 30.0, &reference, &*w)
}

#[test]
fn applied_input_observer_stays_bounded_where_the_commanded_one_winds_up() {
    // The wall at −0.2 rad blocks a reference going to −0.5 rad: p1 saturates at p_max. Fed the clamped
    // command, Δ̂ estimates the real disturbance, bounded by the torque budget of SPEC §5 (≈ 0.31 N·m; allow
    // 0.35). Fed the unclamped command, the observer attributes the missing input to the disturbance and τ̂
    // keeps growing for as long as the clamp holds.
    let applied = pushing_into_a_wall(ObserverInput::Applied);
    let commanded = pushing_into_a_wall(ObserverInput::Commanded);
    let clamped = |log: &[Tick]| log.iter().filter(|t| t.out.command.clamp == softsmart_model::Clamp::High).count();
    assert!(clamped(&applied) > 1000 && clamped(&commanded) > 1000, "the clamp must be active for > 10 s");
    let max_tau = |log: &[Tick]| log.iter().map(|t| t.out.telemetry.tau_hat.abs()).fold(0.0, f64::max);
    let (a, c) = (max_tau(&applied), max_tau(&commanded));
    assert!(a < 0.35, "applied-input τ̂ peaked at {a:.3} N·m");
    // The real contact torque is about what the applied-input observer says (within 0.05 N·m at the end).
    let last = applied.last().unwrap();
    assert!(
        (last.out.telemetry.tau_hat - last.tau_ext).abs() < 0.05,
        "{} vs {}",
        last.out.telemetry.tau_hat,
        last.tau_ext
    );
    assert!(c > 3.0 * a, "commanded-input τ̂ peaked at {c:.3} N·m, applied {a:.3}");
    let tau_at = |log: &[Tick], t: f64| log.iter().find(|x| x.t >= t).unwrap().out.telemetry.tau_hat.abs();
    assert!(tau_at(&commanded, 29.0) > tau_at(&commanded, 20.0) + 0.1, "the commanded one keeps winding up");
}

#[test]
fn non_finite_measurements_are_refused() {
    let mut c = SmcNdob::new(&Settings::default()).unwrap();
    let mut m = Plant::new(Model::default(), -0.2).measurement();
    m.theta = f64::NAN;
    assert!(c.step(&m, &RefSample::default()).is_err());
    m.theta = -0.2;
    c.step(&m, &RefSample::default()).unwrap();
    assert!(c.step(&m, &RefSample::default()).is_err(), "time must advance");
}
