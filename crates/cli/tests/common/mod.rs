//! What the CLI's behaviour tests share.

use std::path::{Path, PathBuf};

/// The rig's tick logs `DIR/NAME.csv` and `DIR/NAME.mcap` of trial `trial` of `ls`: its rig's nodes on a simulated
/// clock, the controller node's ticks written by the rig's tick log (`softsmart_rig::ticklog`, as `rig controller
/// --log --mcap` writes them; waiting for its writer, as a simulated clock can, so no tick is dropped), the log a
/// lab's robot gives when the scenario's plant is the robot. Returns (CSV, MCAP).
pub fn rig_tick_logs(dir: &Path, name: &str, ls: &softsmart_sim::LoadedScenario, trial: u32) -> (PathBuf, PathBuf) {
    use softsmart_nodes::{Executor, SimClock, TickRecord, nanos};
    use softsmart_rig::ticklog::TickLog;
    use softsmart_sim::runner::Driver;
    let mut g = softsmart_sim::SimGraph::build(ls, trial, &softsmart_sim::RunOptions::default(), None).unwrap();
    let (csv, mcap) = (dir.join(format!("{name}.csv")), dir.join(format!("{name}.mcap")));
    let mut log = TickLog::<TickRecord>::create(&csv, Some(&mcap)).unwrap().waiting();
    let mut observe = |g: &softsmart_sim::SimGraph, node: usize, now| {
        if let (1, Driver::Closed(c)) = (node, &g.driver) {
            softsmart_nodes::Observer::after_tick(&mut log, &**c, node, now);
        }
    };
    Executor::new(SimClock::new(0)).run(&mut g, nanos(ls.scenario.duration), &mut observe, &|| false);
    assert_eq!(log.dropped(), 0, "a waiting tick log drops no tick");
    log.close();
    (csv, mcap)
}
