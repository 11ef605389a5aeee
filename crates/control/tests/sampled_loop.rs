//! The sampled loop's bound on λ and k_sf (`Settings::check_sampled_loop`): the error of eq. 10's law on a plant the
//! model matches, the command held over each period T, is stable iff (λ + k_sf)·T < 2, and the controllers refuse
//! gains past it.

use softsmart_control::{ControlError, ControlTask, ControllerKind, Settings, TaskSettings};

/// |e| after `ticks` periods of ë = −λ·ė_k − k·σ_k (σ = ė + λe) held between ticks, from e = 1 mrad at rest,
/// integrated by RK4 in 20 substeps a period (exact for a held acceleration, to round-off).
fn held_loop(lambda: f64, k: f64, period: f64, ticks: usize) -> f64 {
    let (mut e, mut v) = (1e-3, 0.0);
    let h = period / 20.0;
    for _ in 0..ticks {
        let a = -lambda * v - k * (v + lambda * e);
        for _ in 0..20 {
            // ẋ = (v, a) with a held: RK4 of the two-state system.
            let (k1e, k1v) = (v, a);
            let (k2e, k2v) = (v + 0.5 * h * k1v, a);
            let (k3e, k3v) = (v + 0.5 * h * k2v, a);
            let (k4e, k4v) = (v + h * k3v, a);
            e += h / 6.0 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
    e.abs()
}

/// On both sides of a + b = 2 (a = λT, b = kT), 1 % away, for several splits and periods: below the edge the
/// error falls under 10⁻⁶ of its start within 4000 ticks, above it it grows past 10³ of its start. (At 1 % from
/// the edge the slowest root's modulus is 0.99 or 1.01 per tick for the splits tested.)
#[test]
fn the_held_loop_is_stable_exactly_below_the_bound() {
    for period in [0.01, 0.002] {
        for split in [0.1, 0.5, 0.9] {
            for (edge, stable) in [(0.99, true), (1.01, false)] {
                let sum = 2.0 * edge / period;
                let (lambda, k) = (split * sum, (1.0 - split) * sum);
                let e = held_loop(lambda, k, period, 4000);
                if stable {
                    assert!(e < 1e-9, "(λ + k)T = {}: |e| = {e}", 2.0 * edge);
                } else {
                    assert!(e > 1.0, "(λ + k)T = {}: |e| = {e}", 2.0 * edge);
                }
            }
        }
    }
}

/// The controllers refuse λ and k_sf past the bound, naming the field; the SMC, whose law has no k_sf, takes any
/// k_sf; the defaults sit well inside ((10 + 30)·0.01 = 0.4).
#[test]
fn the_controllers_refuse_gains_past_the_sampled_loop_bound() {
    let task = |kind, s: &Settings| ControlTask::new(kind, s, None, TaskSettings::default()).map(|_| ());
    let field_of = |r: Result<(), ControlError>| match r {
        Err(ControlError::InvalidSetting { field, .. }) => Some(field),
        _ => None,
    };
    let d = Settings::default();
    for kind in [ControllerKind::Smc, ControllerKind::SmcNdob, ControllerKind::Smart] {
        task(kind, &d).unwrap();
        let mut s = d;
        s.law.lambda = 200.0; // λT = 2
        assert_eq!(field_of(task(kind, &s)), Some("law.lambda"), "{kind:?}");
        s.law.lambda = 1e300;
        assert_eq!(field_of(task(kind, &s)), Some("law.lambda"), "{kind:?}");
        let mut s = d;
        s.law.k_sf = 190.0; // (10 + 190)·0.01 = 2
        let r = task(kind, &s);
        if kind == ControllerKind::Smc {
            r.unwrap();
        } else {
            assert_eq!(field_of(r), Some("law.k_sf"), "{kind:?}");
        }
        s.law.k_sf = 189.0;
        task(kind, &s).unwrap();
    }
    // At 1 kHz the same gains pass: the bound is the product with the period.
    let fast = Settings { period: 0.001, law: softsmart_control::settings::LawSettings { k_sf: 190.0, ..d.law }, ..d };
    task(ControllerKind::Smart, &fast).unwrap();
}
