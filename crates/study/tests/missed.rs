//! The trials a study missed, as scenario files (`softsmart_study::missed`): the file runs the trial as the study
//! ran SMART switching on it, and the files are named and capped as said.

use softsmart_sim::scenario::Drive;
use softsmart_sim::{LoadedScenario, RunOptions, run_trial};
use softsmart_study::StudySpec;
use softsmart_study::missed::{self, MOST, Missed};

/// Trial 6115 of seed 1's 10⁴ is free motion in which SMART switched at 7.19 s (its one false detection). Its file,
/// loaded and simulated, gives the trace of the study's own SMART run on it, switching at the time the record has.
#[test]
fn a_missed_trials_file_runs_it_as_the_study_did() {
    let spec = StudySpec::new(10_000, 1, None, None);
    let rec = softsmart_study::run_trial(&spec, 6115).unwrap();
    assert!(Missed::FalseDetection.of(&rec) && rec.free, "{:?}", rec.smart);
    assert!(!Missed::Undetected.of(&rec) && !Missed::NotBackInTracking.of(&rec));
    let text = missed::scenario_file(&spec, 6115, Missed::FalseDetection).unwrap();
    assert!(text.starts_with("# Trial 6115 of the detection study of seed 1 (10000 trials)"), "{text}");
    let dir = std::env::temp_dir().join(format!("softsmart-missed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("trial.toml");
    std::fs::write(&file, &text).unwrap();
    let ls = LoadedScenario::load(&file).unwrap();
    let from_file = run_trial(&ls, 0, &RunOptions::default()).unwrap().trace.rows;
    let mut direct = spec.scenario(6115);
    direct.scenario.controller = Drive::Smart;
    assert_eq!(from_file, run_trial(&direct, 0, &RunOptions::default()).unwrap().trace.rows);
    let switched = from_file.iter().find(|r| r.mode == 1).expect("it switches").t;
    let fired = rec.smart.fired.unwrap();
    assert!((switched - fired).abs() < 0.011, "the file switches at {switched} s, the study's record at {fired} s");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Files are named by trial and kind, false detections first, at most [`MOST`] of each kind, the first in index
/// order; a trial that met every target has none.
#[test]
fn the_files_are_named_and_capped() {
    let spec = StudySpec::new(1000, 7, None, None);
    let good = softsmart_study::run_trial(&spec, 0).unwrap();
    assert!(Missed::ALL.iter().all(|k| !k.of(&good)), "{:?}", good.smart);
    let mut records = vec![good.clone()];
    for i in (1..=12).rev() {
        let mut r = good.clone();
        r.index = i;
        r.free = true;
        r.smart.fired = Some(3.0);
        records.push(r);
    }
    let mut held = good.clone();
    (held.index, held.free, held.smart.back_in_tracking) = (40, false, false);
    records.push(held);
    let names: Vec<String> = missed::files(&spec, &records).unwrap().into_iter().map(|f| f.0).collect();
    let mut want: Vec<String> = (1..=MOST as u32).map(|i| format!("trial-{i}-false-detection.toml")).collect();
    want.push("trial-40-not-back-in-tracking.toml".into());
    assert_eq!(names, want);
    assert!(missed::files(&spec, &[good]).unwrap().is_empty());
}
