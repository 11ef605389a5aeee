//! `softsmart_rig::runtime::run_simulated_logged`: the rig's tick log of a simulated run, and none of a failed one.

use std::path::PathBuf;

use softsmart_rig::runtime::run_simulated_logged;
use softsmart_sim::LoadedScenario;

fn scenario() -> LoadedScenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    LoadedScenario::load(&p).unwrap()
}

/// A run writes a row per controlled tick, in CSV and MCAP, the rows those of the controller's own ticks; a run the
/// integration cannot finish (a plate a million times stiffer than the shortest step resolves) fails with the
/// simulator's error, and its half-written log is removed, both files.
#[test]
fn a_run_leaves_its_tick_log_and_a_failed_one_none() {
    let dir = std::env::temp_dir().join(format!("softsmart-simulated-logs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
    let ls = scenario();
    let run = run_simulated_logged(&ls, 0, Some(10.0), None, &csv, Some(&mcap)).unwrap();
    let rows = softsmart_data::read_rig_ticks(&mcap).unwrap();
    assert_eq!(softsmart_data::read_trace_csv(&csv).unwrap().rows.len(), rows.len());
    let ticks = run.timing[1].ticks as usize;
    assert!(rows.len() <= ticks && rows.len() + 3 >= ticks, "{} rows for {ticks} ticks", rows.len());
    let mut stiff = scenario();
    for o in stiff.scenario.obstacles.iter_mut() {
        o.stiffness *= 1e6;
    }
    let Err(e) = run_simulated_logged(&stiff, 0, None, None, &csv, Some(&mcap)) else { panic!("the run finished") };
    let e = e.to_string();
    assert!(e.contains("shortest step") || e.contains("unresolved") || e.contains("tolerance"), "{e}");
    assert!(!csv.exists() && !mcap.exists(), "a failed run leaves no log");
    let _ = std::fs::remove_dir_all(&dir);
}
