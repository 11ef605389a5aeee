//! The virtual rig wakes only when a pose or a pressure report is due out: a frame's exposure and a command's
//! arrival need no wake of their own (`RigNode::next_wake`, `softsmart_sim::rig_node`). Run with a wake forced at every exposure and every
//! arrival, the rig's schedule before it took them lazily, a trial gives the same values bit for bit, with about
//! half the rig's wakes.

use std::path::PathBuf;

use softsmart_nodes::{Executor, Graph, Link, MemLink, Nanos, Node, PressureNode, SimClock, nanos};
use softsmart_sim::runner::Driver;
use softsmart_sim::virtual_rig::{Truth, VirtualBackend, VirtualRig};
use softsmart_sim::{LoadedScenario, RunOptions, SimGraph};

/// The rig, woken also at every multiple of `frame` (ns), the capture's exposures, and whenever a command
/// arrives on its regulator link.
struct Poked {
    rig: VirtualRig<MemLink, MemLink>,
    frame: Nanos,
    last: Option<Nanos>,
}

impl Node for Poked {
    fn next_wake(&self) -> Nanos {
        let exposure = self.last.map_or(0, |l| (l / self.frame + 1) * self.frame);
        let arrival = self.rig.regulator_link.next_delivery().map_or(Nanos::MAX, |d| d.max(self.last.unwrap_or(0)));
        self.rig.next_wake().min(exposure).min(arrival)
    }
    fn tick(&mut self, now: Nanos) {
        self.rig.tick(now);
        self.last = Some(now);
    }
}

struct PokedGraph {
    rig: Poked,
    driver: Driver<MemLink>,
    pressure: PressureNode<VirtualBackend<MemLink>, MemLink>,
}

impl Graph for PokedGraph {
    fn len(&self) -> usize {
        3
    }
    fn node(&mut self, i: usize) -> &mut dyn Node {
        match (i, &mut self.driver) {
            (0, _) => &mut self.rig,
            (1, Driver::Closed(c)) => c.as_mut(),
            (1, Driver::Open(o)) => o.as_mut(),
            _ => &mut self.pressure,
        }
    }
    fn node_ref(&self, i: usize) -> &dyn Node {
        match (i, &self.driver) {
            (0, _) => &self.rig,
            (1, Driver::Closed(c)) => c.as_ref(),
            (1, Driver::Open(o)) => o.as_ref(),
            _ => &self.pressure,
        }
    }
}

/// Per controller tick: the command it sent, τ̂, the plant's truth at that instant.
type Row = ([f64; 3], f64, Truth);

fn row(driver: &Driver<MemLink>, truth: Truth) -> Option<Row> {
    let Driver::Closed(c) = driver else { return None };
    let (rec, _) = c.last()?;
    Some((rec.command, rec.trace.tau_hat, truth))
}

#[test]
fn a_trial_is_the_same_with_a_wake_at_every_exposure_and_arrival_and_half_the_wakes_without() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    let ls = LoadedScenario::load(&p).unwrap();
    let opts = RunOptions::default();
    let until = nanos(20.0);

    let mut lazy = SimGraph::build(&ls, 0, &opts, None).unwrap();
    let mut ex = Executor::new(SimClock::new(0));
    let mut rows: Vec<Row> = Vec::new();
    ex.run(
        &mut lazy,
        until,
        &mut |g: &SimGraph, i: usize, _: Nanos| {
            if i == 1 {
                rows.extend(row(&g.driver, g.rig.truth()));
            }
        },
        &|| false,
    );
    let lazy_wakes = ex.timing[0].ticks;

    let SimGraph { rig, driver, pressure } = SimGraph::build(&ls, 0, &opts, None).unwrap();
    let frame = (1e9 / ls.scenario.capture.rate).round() as Nanos;
    let mut poked = PokedGraph { rig: Poked { rig, frame, last: None }, driver, pressure };
    let mut ex = Executor::new(SimClock::new(0));
    let mut poked_rows: Vec<Row> = Vec::new();
    ex.run(
        &mut poked,
        until,
        &mut |g: &PokedGraph, i: usize, _: Nanos| {
            if i == 1 {
                poked_rows.extend(row(&g.driver, g.rig.rig.truth()));
            }
        },
        &|| false,
    );
    let poked_wakes = ex.timing[0].ticks;

    assert_eq!(rows.len(), 2000);
    assert!(rows == poked_rows, "the trials differ");
    // 20 s: 2400 poses out and 2000 reports lazily; with the exposures (2400) and the arrivals (2000, at the
    // reports' instants but after them) besides.
    assert!((4398..=4400).contains(&lazy_wakes), "{lazy_wakes} lazy wakes");
    assert!((8798..=8800).contains(&poked_wakes), "{poked_wakes} poked wakes");
}
