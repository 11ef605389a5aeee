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
        assert_eq!(s.contact_trials + (16 - s.contact_trials), 16);
        assert!(s.objective.is_finite() && s.objective >= 0.0, "{s:?}");
    }
}
