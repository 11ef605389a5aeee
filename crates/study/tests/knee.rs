//! The `change` detector's input knee (`knee_ratio`, `softsmart_control::knee`): what it adds to `change` on the
//! study's trials, and what SMART does with a contact it detects.

use softsmart_control::Mode;
use softsmart_control::detector::Detector;
use softsmart_sim::scenario::Drive;
use softsmart_sim::{RunOptions, run_trial};
use softsmart_study::{Shard, StudySpec, run, sweeps};

/// Its statistic is max(τ̂ − b less the discounts, κ/knee_ratio), on the same trials as `change-2deg`: at every
/// threshold it fires whenever `change-2deg` does and no later, so the arm has pressed no harder by then. What is
/// not given is that it adds anything: on these trials it fires sooner on some.
#[test]
fn the_knee_fires_whenever_change_does_and_no_later() {
    let spec = StudySpec::new(150, 7, None, None);
    let recs = run(&spec, Shard { index: 1, count: 1 }, &|| {}).unwrap();
    let names: Vec<&str> = sweeps().iter().map(|s| s.name).collect();
    let (plain, knee) = (
        names.iter().position(|&n| n == "change-2deg").unwrap(),
        names.iter().position(|&n| n == "change-2deg-knee").unwrap(),
    );
    assert!(
        matches!(sweeps()[knee].detector, Detector::Change { knee_ratio: Some(r), .. } if r == softsmart_study::KNEE_RATIO)
    );
    let mut sooner = 0;
    for r in &recs {
        for (j, (p, k)) in r.fired[plain].iter().zip(&r.fired[knee]).enumerate() {
            assert!(k.is_some() || p.is_none(), "trial {}: change fired, the knee's not", r.index);
            if let (Some(p), Some(k)) = (p, k) {
                assert!(k <= p, "trial {}: {k} after {p}", r.index);
                assert!(r.peak_force_n[knee][j] <= r.peak_force_n[plain][j], "trial {}", r.index);
                sooner += usize::from(k < p);
            }
        }
    }
    assert!(sooner > 0, "the knee fired sooner on none of 150 trials");
}

/// SMART switching with the knee (`settings/change-knee.toml`'s detector) on the same trials switches where the
/// sweep's `change-2deg-knee` fired at its threshold: until its first switch it runs as the sweep did, and the
/// knee's bookkeeping after a detection (the contact read against τ̃ from before the knee) does not move it.
#[test]
fn smart_with_the_knee_switches_where_the_sweeps_knee_fired() {
    let mut settings = softsmart_study::default_settings();
    let Detector::Change { knee_ratio, threshold, .. } = &mut settings.switching.detector else { panic!() };
    *knee_ratio = Some(softsmart_study::KNEE_RATIO);
    let threshold = *threshold;
    let spec = StudySpec::new(120, 1, Some(settings), None);
    let study = softsmart_study::aggregate(&spec, "1/1", &run(&spec, Shard::ALL, &|| ()).unwrap());
    let knee = study.detectors.iter().find(|d| d.name == "change-2deg-knee").unwrap();
    let p = knee.operating_points.iter().find(|p| p.threshold_nm == threshold).unwrap();
    let s = &study.smart;
    assert_eq!((s.contact_trials, s.detected, s.false_detections), (p.contact_trials, p.detected, p.false_detections));
    assert_eq!(s.latency_s, p.latency_s);
}

/// SMART with its default `change` detector, or with the knee added, on trial `i` of the study `seed`: per tick
/// (t, mode code, contact force), and when the obstacle goes (s).
fn smart(seed: u64, i: u32, knee_ratio: Option<f64>) -> (Vec<(f64, u8, f64)>, f64) {
    let mut settings = softsmart_study::default_settings();
    if let Detector::Change { knee_ratio: k, .. } = &mut settings.switching.detector {
        *k = knee_ratio;
    }
    let spec = StudySpec::new(1000, seed, Some(settings), None);
    let mut ls = spec.scenario(i);
    ls.scenario.controller = Drive::Smart;
    let removed = ls.scenario.obstacles[0].remove_at.expect("the study removes its obstacles");
    let r = run_trial(&ls, 0, &RunOptions::default()).unwrap();
    (r.trace.rows.iter().map(|row| (row.t, row.mode, row.contact_force.unwrap_or(0.0))).collect(), removed)
}

/// Trial 302 of the held-out seed 1: the softest obstacle (206 N/m) met by an actuator strong for its spring (α/k
/// = 5.45 against the nominal 2.96), where `change` alone detected 7.4 s after the contact began and the arm
/// pressed with 2.4 N. With the knee SMART detects it seconds sooner, holds compliance until the obstacle goes
/// (the release comes after its removal: the held arm creeping into the yielding obstacle is no release), is back
/// in tracking at the end, and the arm presses with less than 1.5 N over the whole trial.
#[test]
fn on_a_soft_obstacle_and_a_strong_actuator_the_knee_detects_sooner_and_holds_until_it_goes() {
    let (compliance, recovery, tracking) = (Mode::Compliance.code(), Mode::Recovery.code(), Mode::Tracking.code());
    let first = |rows: &[(f64, u8, f64)]| rows.iter().find(|r| r.1 == compliance).map(|r| r.0);
    let contact = |rows: &[(f64, u8, f64)]| rows.iter().find(|r| r.2 > 0.0).unwrap().0;
    let peak = |rows: &[(f64, u8, f64)]| rows.iter().map(|r| r.2).fold(0.0, f64::max);
    let (plain, _) = smart(1, 302, None);
    let (knee, removed) = smart(1, 302, Some(softsmart_study::KNEE_RATIO));
    let (lp, lk) = (first(&plain).unwrap() - contact(&plain), first(&knee).unwrap() - contact(&knee));
    assert!(lp > 7.0 && lk < lp - 2.0, "change alone after {lp:.2} s, with the knee after {lk:.2} s");
    assert!(
        peak(&plain) > 2.0 && peak(&knee) < 1.5,
        "peak force {:.2} N alone, {:.2} N with the knee",
        peak(&plain),
        peak(&knee)
    );
    let releases: Vec<f64> =
        knee.windows(2).filter(|w| w[0].1 == compliance && w[1].1 == recovery).map(|w| w[1].0).collect();
    assert!(
        !releases.is_empty() && releases.iter().all(|&t| t > removed),
        "released at {releases:?}, gone at {removed}"
    );
    assert_eq!(knee.last().unwrap().1, tracking);
}
