//! The study's chosen point as SMART's settings (`softsmart_study::chosen`): SMART switching with them on the same
//! trials detects what the point detected, as soon, with the same false detections; a study.json of another spec is
//! refused.

use softsmart_control::detector::{Detector, DetectorState};
use softsmart_study::{Shard, StudySpec, aggregate, default_settings, run};

#[test]
fn smart_with_the_chosen_settings_switches_as_the_chosen_point_detected() {
    // From the paper's rule, so that the point the study chooses is another detector than the one it ran.
    let mut paper = default_settings();
    paper.switching.detector = Detector::Threshold;
    let spec = StudySpec::new(80, 5, Some(paper), None);
    let study = aggregate(&spec, "1/1", &run(&spec, Shard::ALL, &|| ()).unwrap());
    let chosen = study.chosen_settings(&spec).unwrap();
    let p = &study.default.point;
    assert_ne!(chosen.switching.detector, Detector::Threshold, "the study chose {}", study.default.detector);
    let th = DetectorState::threshold(&chosen.switching.detector, chosen.switching.tracking_to_compliance_tau);
    assert_eq!(th, p.threshold_nm);
    // The file: the same settings, read as any settings file (unknown fields refused), under a header with the point.
    let text = study.settings_file(&spec).unwrap();
    let dir = std::env::temp_dir().join(format!("softsmart-chosen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("settings.toml");
    std::fs::write(&file, &text).unwrap();
    assert_eq!(softsmart_sim::scenario::load_settings(&file).unwrap(), chosen);
    let _ = std::fs::remove_dir_all(&dir);
    let said = format!("{}/{} contacts detected", p.detected, p.contact_trials);
    assert!(text.starts_with("# SMART's settings at the detection study's chosen point") && text.contains(&said));
    // Its margin over the free-motion floor, from the chosen detector's peaks.
    let floor = study.detectors.iter().find(|d| d.name == study.default.detector).unwrap().free_peak_max.unwrap();
    let said = format!("# Its margin: {:.2} times the largest free-motion peak", p.threshold_nm / floor);
    assert!(floor < p.threshold_nm && text.contains(&said), "{text}");
    // SMART with them, on the same trials: until its first switch it runs as the sweep did, so it switches when the
    // point fired, neither more often nor later.
    let again = StudySpec { settings: chosen, ..spec.clone() };
    let s = aggregate(&again, "1/1", &run(&again, Shard::ALL, &|| ()).unwrap()).smart;
    assert_eq!(s.detector, chosen.switching.detector);
    assert_eq!((s.contact_trials, s.detected, s.false_detections), (p.contact_trials, p.detected, p.false_detections));
    assert_eq!(s.latency_s, p.latency_s);
    // With the paper's rule SMART itself switched otherwise on these trials.
    assert_ne!((study.smart.detected, study.smart.latency_s), (s.detected, s.latency_s));
}

#[test]
fn a_chosen_point_the_spec_does_not_sweep_is_refused() {
    let spec = StudySpec::new(6, 2, None, None);
    let records = run(&spec, Shard::ALL, &|| ()).unwrap();
    let mut study = aggregate(&spec, "1/1", &records);
    // Only a study drawing its plants like the trials sweeps the trials' discount.
    study.default.detector = "change-1deg-trials".into();
    let e = study.chosen_settings(&spec).unwrap_err().to_string();
    assert!(e.starts_with("default.detector = change-1deg-trials: expected one of the study's detectors"), "{e}");
    assert!(study.files(&spec, &records).is_err());
    // A shard's folder holds no settings.
    let half = run(&spec, Shard::parse("1/2").unwrap(), &|| ()).unwrap();
    let shard = aggregate(&spec, "1/2", &half);
    assert_eq!(shard.files(&spec, &half).unwrap().iter().map(|f| f.0.as_str()).collect::<Vec<_>>(), ["study.json"]);
}
