//! Tuning: the best point found is no worse than the start on the training trials, the tuned settings are
//! valid, and both are scored on held-out trials.

use softsmart_study::tune::{NAMES, score, tune};
use softsmart_study::{Shard, StudySpec};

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
        // J = p90 latency (≥ 0) + p90 peak force + 10 per false detection or unreached obstacle (README, Tuning).
        let floor = s.peak_force_p90_n + 10.0 * f64::from(s.false_detections + s.unreached);
        assert!(s.objective.is_finite() && s.objective >= floor - 1e-12, "{s:?}");
    }
}

#[test]
fn zero_iterations_are_refused() {
    let base = StudySpec::new(4, 11, None, None);
    let e = tune(&base, 4, 0).unwrap_err().to_string();
    assert!(e.contains("iterations = 0") && e.contains("at least 1"), "{e}");
}

/// Gains too low to follow θ_d (λ = 0.066 1/s, k_sf = 2.4 1/s, η = 9.3 rad/s², where a tuning on the default
/// identification's model once went) never bring the arm to the obstacles: those trials count as undetected
/// contacts that cost as much as a false detection each, so J is above the given settings' instead of 0 for
/// "nothing to detect".
#[test]
fn an_obstacle_the_arm_never_reaches_counts_as_a_missed_contact() {
    let base = StudySpec::new(16, 11, None, None);
    let mut lazy = base.settings;
    (lazy.law.lambda, lazy.law.k_sf, lazy.law.eta) = (0.066, 2.4, 9.3);
    let s = score(&base, &lazy, base.seed, 16).unwrap();
    let obstacles = (0..16).filter(|&i| !base.draw(i).free).count() as u32;
    assert!(s.unreached > 0 && s.contact_trials + s.unreached == obstacles, "{s:?} of {obstacles} obstacle trials");
    let floor = softsmart_study::tune::MISSED_S + softsmart_study::tune::FALSE_COST * f64::from(s.unreached);
    assert!(s.objective >= floor, "{s:?}");
    // And more than the given settings, which reach the obstacles and press on them.
    let given = score(&base, &base.settings, base.seed, 16).unwrap();
    assert!(s.objective > given.objective, "{s:?} against {given:?}");
    // The study says so too: those trials are counted as free motion, and named apart.
    let spec = StudySpec { settings: lazy, ..base.clone() };
    let study = softsmart_study::aggregate(&spec, "1/1", &softsmart_study::run(&spec, Shard::ALL, &|| {}).unwrap());
    assert_eq!(study.unreached_obstacle_trials, s.unreached);
    let line = study.summary_line();
    assert!(line.contains(&format!("{} trials with an obstacle never reached it", s.unreached)), "{line}");
    // The default settings reach every obstacle, and the line does not mention it.
    let reached = softsmart_study::aggregate(&base, "1/1", &softsmart_study::run(&base, Shard::ALL, &|| {}).unwrap());
    assert_eq!(reached.unreached_obstacle_trials, 0);
    assert!(!reached.summary_line().contains("never reached"));
}

/// A threshold just above the largest free-motion peak of the training trials counts no false detection there, but
/// the trials cannot exclude one: J charges F̂, the tail's expectation at its scale's upper 95 % bound, which falls
/// as the threshold rises (softsmart_study::tail).
#[test]
fn a_threshold_just_above_the_training_peaks_still_pays_for_what_they_cannot_exclude() {
    let base = StudySpec::new(40, 11, None, None);
    let recs = softsmart_study::run(&base, Shard::ALL, &|| {}).unwrap();
    let k = softsmart_study::sweeps().iter().position(|s| s.name == "change-2deg").unwrap();
    let sw = &softsmart_study::sweeps()[k];
    assert_eq!(sw.detector.discount(), base.settings.switching.detector.discount());
    let top = recs.iter().filter_map(|r| r.free_peak[k]).reduce(f64::max).unwrap();
    let at = |x: f64| {
        let mut s = base.settings;
        if let softsmart_control::detector::Detector::Change { threshold, .. } = &mut s.switching.detector {
            *threshold = x;
        }
        score(&base, &s, base.seed, 40).unwrap()
    };
    let (near, far) = (at(top * 1.001), at(top * 1.5));
    assert_eq!((near.false_detections, far.false_detections), (0, 0), "above every training peak");
    let (f_near, f_far) = (near.expected_false.1, far.expected_false.1);
    assert!(f_near > 0.0 && f_far < f_near && near.expected_false.0 < f_near, "{near:?} {far:?}");
    // J is the p90s plus 10 per false detection F̂ cannot exclude (no obstacle unreached with the given gains).
    assert_eq!(near.unreached, 0);
    let p90s = near.latency_s.1.max(0.0) + near.peak_force_p90_n;
    assert!(near.objective >= p90s + 10.0 * f_near - 1e-9, "{near:?}");
    // Just below the top peak, a false detection is counted.
    assert!(at(top * 0.999).false_detections >= 1);
}

/// A compliance that never lets go leaves the contact trials SMART detected out of tracking at their end: each costs
/// J as much as a false detection, where the sweep alone would not see it. The paper's rule on τ̂ releases when
/// |τ̂| < Δ_th2 (SPEC §6); at Δ_th2 = 0 it never does.
#[test]
fn a_contact_never_released_costs_as_much_as_a_false_detection() {
    let base = StudySpec::new(16, 11, None, None);
    let mut paper = base.settings;
    paper.switching.detector = softsmart_control::detector::Detector::Threshold;
    let given = score(&base, &paper, base.seed, 16).unwrap();
    let mut held = paper;
    held.switching.compliance_to_recovery_tau = 0.0;
    let s = score(&base, &held, base.seed, 16).unwrap();
    // The sweep is the same run: the same detections; only the release differs.
    assert_eq!((s.detected, s.false_detections), (given.detected, given.false_detections));
    assert!(s.detected > 0 && s.not_back_in_tracking > given.not_back_in_tracking, "{s:?} against {given:?}");
    assert!(s.not_back_in_tracking <= s.contact_trials, "{s:?}");
    let extra = 10.0 * f64::from(s.not_back_in_tracking - given.not_back_in_tracking);
    assert!((s.objective - given.objective - extra).abs() < 1e-9, "{s:?} against {given:?}");
}
