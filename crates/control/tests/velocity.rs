//! Velocity estimation on noisy motion capture (issue 3, item 2): 120 Hz, σ = 0.002 rad, seeded.

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use softsmart_control::VelocityEstimator;
use softsmart_control::settings::{VelocityKind, VelocitySettings};

/// A standard normal sample (`rand_distr`).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

/// A motion like the experiments': a 1°/s trapezoid flank plus a 0.3 Hz, 0.05 rad oscillation.
fn truth(t: f64) -> (f64, f64) {
    let w = std::f64::consts::TAU * 0.3;
    let flank = if t < 15.0 { -0.0175 * t } else { -0.0175 * 15.0 };
    let flank_rate = if t < 15.0 { -0.0175 } else { 0.0 };
    (-0.1 + flank + 0.05 * (w * t).sin(), flank_rate + 0.05 * w * (w * t).cos())
}

fn rms_error(kind: VelocityKind, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut est = VelocityEstimator::new(&VelocitySettings { estimator: kind, ..VelocitySettings::default() });
    let (mut sum, mut n) = (0.0, 0);
    for k in 0..(30 * 120) {
        let t = k as f64 / 120.0;
        let (theta, rate) = truth(t);
        let v = est.update(t, theta + 0.002 * normal(&mut rng));
        if t > 1.0 {
            sum += (v - rate).powi(2);
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn default_estimator_beats_the_raw_difference_on_noisy_capture() {
    // Raw difference: error ≈ √2·σ·120 ≈ 0.34 rad/s. The default α-β filter (tuned for σ_v = 2 mrad,
    // σ_a = 20 rad/s² at 100 Hz, here fed at 120 Hz) must do better on every seed, by at least a factor of 2.
    let (mut raws, mut abs) = (Vec::new(), Vec::new());
    for seed in 0..5 {
        let raw = rms_error(VelocityKind::Raw, seed);
        let ab = rms_error(VelocityKind::AlphaBeta, seed);
        eprintln!("seed {seed}: RMS velocity error raw {raw:.4} rad/s, alpha-beta {ab:.4} rad/s");
        assert!((raw - 0.002 * 2f64.sqrt() * 120.0).abs() < 0.03, "raw difference error {raw}");
        assert!(ab < 0.5 * raw, "alpha-beta {ab} vs raw {raw}");
        raws.push(raw);
        abs.push(ab);
    }
    // README states the spread over the five seeds: each end to its third decimal (±0.0005 rad/s).
    let span = |v: &[f64]| (v.iter().cloned().fold(f64::INFINITY, f64::min), v.iter().cloned().fold(0.0, f64::max));
    let ((r0, r1), (a0, a1)) = (span(&raws), span(&abs));
    let stated = format!("velocity error **{r0:.3}–{r1:.3} rad/s raw, {a0:.3}–{a1:.3} rad/s α-β**");
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    assert!(readme.contains(&stated), "README should state: {stated}");
}
