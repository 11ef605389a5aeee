//! What the CLI's behaviour tests share.

use std::path::{Path, PathBuf};

/// The rig's tick logs `DIR/NAME.csv` and `DIR/NAME.mcap` of trial `trial` of `ls`: its rig's nodes on a simulated
/// clock, the controller node's ticks written by the rig's tick log (`softsmart_rig::runtime::run_simulated_logged`,
/// what `rig demo --simulated-clock` writes, as `rig controller --log --mcap` write them; waiting for its writer, as
/// a simulated clock can, so no tick is dropped), the log a lab's robot gives when the scenario's plant is the robot.
/// Returns (CSV, MCAP).
pub fn rig_tick_logs(dir: &Path, name: &str, ls: &softsmart_sim::LoadedScenario, trial: u32) -> (PathBuf, PathBuf) {
    let (csv, mcap) = (dir.join(format!("{name}.csv")), dir.join(format!("{name}.mcap")));
    softsmart_rig::runtime::run_simulated_logged(ls, trial, None, None, &csv, Some(&mcap)).unwrap();
    (csv, mcap)
}
