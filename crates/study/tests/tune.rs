//! Tuning: the best point found is no worse than the start on the training trials, the tuned settings are
//! valid, and both are scored on held-out trials.

use softsmart_study::StudySpec;
use softsmart_study::tune::{NAMES, score, tune};

#[test]
fn tuning_never_ends_worse_than_it_started_and_reports_held_out_scores() {
    let base = StudySpec::new(16, 11, None, None);
    let t = tune(&base, 16, 4).unwrap();
    t.settings.validate().unwrap();
    assert_eq!(t.values.len(), NAMES.len());
    let start = score(&base, &base.settings, base.seed, 16).unwrap();
    let end = score(&base, &t.settings, base.seed, 16).unwrap();
    assert!(end.objective <= start.objective, "training J {} -> {}", start.objective, end.objective);
    assert!(t.evaluations >= 6, "the simplex alone is six evaluations: {}", t.evaluations);
    for s in [t.given_held_out, t.tuned_held_out] {
        // Some of the 16 held-out trials have a contact (70 % on average), and no more are detected than there are.
        assert!((1..16).contains(&s.contact_trials) && s.detected <= s.contact_trials, "{s:?}");
        // J = p90 latency (≥ 0) + p90 peak force + 10 per false detection (README, Tuning).
        let floor = s.peak_force_p90_n + 10.0 * f64::from(s.false_detections);
        assert!(s.objective.is_finite() && s.objective >= floor - 1e-12, "{s:?}");
    }
}

#[test]
fn zero_iterations_are_refused() {
    let base = StudySpec::new(4, 11, None, None);
    let e = tune(&base, 4, 0).unwrap_err().to_string();
    assert!(e.contains("iterations = 0") && e.contains("at least 1"), "{e}");
}
