//! The one executor that owns time (copper-rs's task runtime, argmin's `Executor`): nodes are state machines
//! that say when they next want to run; the executor sleeps on its clock until the earliest of them, runs it,
//! and hands the graph to an observer after every tick. On a simulated clock that is a deterministic
//! discrete-event simulation; on CLOCK_MONOTONIC it is the rig's real-time loop. The executor also keeps each
//! node's timing: lateness, period jitter, overruns, in bounded memory.

use crate::time::{Clock, Durations, Nanos, Quantiles};

/// A node: a state machine stepped by the executor.
pub trait Node {
    /// The next time the node wants to run (ns). Must move past `now` after a tick at `now` unless new work
    /// arrived for that same instant.
    fn next_wake(&self) -> Nanos;
    /// Runs at `now` (the time asked for, or later when the executor comes back late).
    fn tick(&mut self, now: Nanos);
    /// The nominal period of a periodic node (ns): its jitter is then |interval between wake-ups − period|.
    fn period(&self) -> Option<Nanos> {
        None
    }
}

/// The nodes of a run, in the order they run when due at the same instant.
pub trait Graph {
    /// Number of nodes.
    fn len(&self) -> usize;
    /// Whether there is none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Node `i`.
    fn node(&mut self, i: usize) -> &mut dyn Node;
    /// Node `i`, to read.
    fn node_ref(&self, i: usize) -> &dyn Node;
}

/// Takes the telemetry: called after every tick with the whole graph.
pub trait Observer<G: ?Sized> {
    /// After node `node` ran at `now`.
    fn after_tick(&mut self, graph: &G, node: usize, now: Nanos);
}

impl<G: ?Sized> Observer<G> for () {
    fn after_tick(&mut self, _: &G, _: usize, _: Nanos) {}
}

impl<G: ?Sized, F: FnMut(&G, usize, Nanos)> Observer<G> for F {
    fn after_tick(&mut self, graph: &G, node: usize, now: Nanos) {
        self(graph, node, now)
    }
}

/// Two observers of one run, in turn: each takes every tick.
pub struct Both<'a, A, B>(pub &'a mut A, pub &'a mut B);

impl<G: ?Sized, A: Observer<G>, B: Observer<G>> Observer<G> for Both<'_, A, B> {
    #[inline]
    fn after_tick(&mut self, graph: &G, node: usize, now: Nanos) {
        self.0.after_tick(graph, node, now);
        self.1.after_tick(graph, node, now);
    }
}

/// One node's timing under the executor.
#[derive(Debug, Clone, Default)]
pub struct NodeTiming {
    /// Ticks run.
    pub ticks: u64,
    /// Wake-up − asked time (ns).
    pub lateness: Durations,
    /// |interval between wake-ups − nominal period| (ns) for a periodic node, |interval − asked interval| for
    /// others.
    pub jitter: Durations,
    /// Ticks of a periodic node whose own work (wake-up to return) took longer than its period.
    pub overruns: u64,
    last: Option<(Nanos, Nanos)>,
}

/// A node's timing in microseconds, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct TimingReport {
    /// Ticks run.
    pub ticks: u64,
    /// Lateness quantiles (µs).
    pub lateness_us: Quantiles,
    /// Period jitter quantiles (µs).
    pub period_jitter_us: Quantiles,
    /// Overruns.
    pub overruns: u64,
}

impl NodeTiming {
    /// The report.
    pub fn report(&self) -> TimingReport {
        TimingReport {
            ticks: self.ticks,
            lateness_us: self.lateness.quantiles(),
            period_jitter_us: self.jitter.quantiles(),
            overruns: self.overruns,
        }
    }
}

/// The executor.
#[derive(Debug)]
pub struct Executor<C: Clock> {
    /// Its clock.
    pub clock: C,
    /// Per node, its timing.
    pub timing: Vec<NodeTiming>,
}

impl<C: Clock> Executor<C> {
    /// On `clock`.
    pub fn new(clock: C) -> Self {
        Self { clock, timing: Vec::new() }
    }

    /// Runs `graph` until the earliest wake is at or after `until` (ns; exclusive), calling `observer` after
    /// every tick; or until `stop` says so (checked between ticks).
    pub fn run<G: Graph + ?Sized, O: Observer<G>>(
        &mut self,
        graph: &mut G,
        until: Nanos,
        observer: &mut O,
        stop: &dyn Fn() -> bool,
    ) {
        if self.timing.len() < graph.len() {
            self.timing.resize_with(graph.len(), NodeTiming::default);
        }
        loop {
            let mut best: Option<(usize, Nanos)> = None;
            for i in 0..graph.len() {
                let t = graph.node_ref(i).next_wake();
                if best.is_none_or(|b| t < b.1) {
                    best = Some((i, t));
                }
            }
            let Some((i, t)) = best else { return };
            if t >= until || stop() {
                return;
            }
            self.clock.sleep_until(t);
            let woke = self.clock.now();
            let tm = &mut self.timing[i];
            let period = graph.node_ref(i).period();
            tm.lateness.record(woke.saturating_sub(t));
            if let Some((asked, at)) = tm.last {
                let actual = woke.saturating_sub(at) as i128;
                let wanted = period.unwrap_or(t.saturating_sub(asked)) as i128;
                tm.jitter.record((actual - wanted).unsigned_abs() as Nanos);
            }
            tm.last = Some((t, woke));
            tm.ticks += 1;
            graph.node(i).tick(woke);
            // An overrun is a tick whose own work took longer than the node's period, as it was before the tick (a
            // late wake-up is lateness, not an overrun).
            if let Some(period) = period
                && self.clock.now().saturating_sub(woke) > period
            {
                self.timing[i].overruns += 1;
            }
            observer.after_tick(graph, i, woke);
        }
    }
}

/// A graph of one node (a rig process), for nodes that are not already one.
pub struct One<'a>(pub &'a mut dyn Node);

/// Makes a node type a graph of itself (a rig process: one node under the executor, observed directly).
#[macro_export]
macro_rules! node_is_graph {
    ($($g:ident),* ; $t:ty) => {
        impl<$($g: $crate::Link),*> $crate::Graph for $t {
            fn len(&self) -> usize {
                1
            }
            fn node(&mut self, _: usize) -> &mut dyn $crate::Node {
                self
            }
            fn node_ref(&self, _: usize) -> &dyn $crate::Node {
                self
            }
        }
    };
}

impl Graph for One<'_> {
    fn len(&self) -> usize {
        1
    }
    fn node(&mut self, _: usize) -> &mut dyn Node {
        self.0
    }
    fn node_ref(&self, _: usize) -> &dyn Node {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::{Schedule, SimClock};

    struct Periodic {
        s: Schedule,
        work: Nanos,
        ran: Vec<Nanos>,
        clock: *const SimClock,
    }

    impl Node for Periodic {
        fn next_wake(&self) -> Nanos {
            self.s.due()
        }
        fn period(&self) -> Option<Nanos> {
            Some(self.s.period)
        }
        fn tick(&mut self, now: Nanos) {
            self.ran.push(now);
            // SAFETY: the test's clock outlives the node.
            unsafe { (*self.clock).advance(self.work) };
            self.s.advance(now + self.work);
        }
    }

    struct Two(Periodic, Periodic);

    impl Graph for Two {
        fn len(&self) -> usize {
            2
        }
        fn node(&mut self, i: usize) -> &mut dyn Node {
            if i == 0 { &mut self.0 } else { &mut self.1 }
        }
        fn node_ref(&self, i: usize) -> &dyn Node {
            if i == 0 { &self.0 } else { &self.1 }
        }
    }

    #[test]
    fn runs_the_earliest_node_first_in_graph_order_on_ties() {
        let mut ex = Executor::new(SimClock::new(0));
        let c: *const SimClock = &ex.clock;
        let mut g = Two(
            Periodic { s: Schedule::new(0, 10), work: 0, ran: vec![], clock: c },
            Periodic { s: Schedule::new(0, 25), work: 0, ran: vec![], clock: c },
        );
        let mut order = Vec::new();
        ex.run(&mut g, 50, &mut |_: &Two, i: usize, t: Nanos| order.push((i, t)), &|| false);
        assert_eq!(order, [(0, 0), (1, 0), (0, 10), (0, 20), (1, 25), (0, 30), (0, 40)]);
        assert_eq!(ex.timing[0].ticks, 5);
        assert_eq!(ex.timing[0].jitter.quantiles().max, 0.0);
    }

    #[test]
    fn a_late_tick_runs_at_once_counts_its_lateness_and_the_missed_deadlines() {
        let mut ex = Executor::new(SimClock::new(0));
        let c: *const SimClock = &ex.clock;
        let mut p = Periodic { s: Schedule::new(0, 10_000), work: 0, ran: vec![], clock: c };
        ex.run(&mut One(&mut p), 30_000, &mut (), &|| false);
        p.work = 35_000; // the tick at 30 µs takes 35 µs: deadlines 40, 50 and 60 µs pass
        ex.run(&mut One(&mut p), 40_000, &mut (), &|| false);
        p.work = 0;
        ex.run(&mut One(&mut p), 100_000, &mut (), &|| false);
        // The tick for 60 µs runs at once, at 65 µs; 40 and 50 µs are missed.
        assert_eq!(p.ran, [0, 10_000, 20_000, 30_000, 65_000, 70_000, 80_000, 90_000]);
        assert_eq!(p.s.missed, 2);
        assert_eq!(ex.timing[0].overruns, 1);
        // Its lateness (5 µs) and its period (35 µs against 10 µs) are counted.
        assert_eq!(ex.timing[0].lateness.quantiles().max, 5.0);
        assert_eq!(ex.timing[0].jitter.quantiles().max, 25.0);
    }
}
