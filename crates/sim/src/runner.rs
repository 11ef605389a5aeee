//! A trial: the rig's own nodes — the virtual rig (plant, regulators, capture), the controller node (the
//! control task) and the pressure node — on a simulated clock over memory links, run by the one executor
//! (`softsmart_nodes::Executor`). An observer records the trace: what the controller saw and did, beside the
//! plant's truth (θ, chamber pressure, contact force) at the same instant.

use softsmart_control::{ControlTask, ReferenceOrigin, TaskSettings, reference::Reference};
use softsmart_data::{Metrics, MetricsSettings, Trace, TraceRow, compute_metrics};
use softsmart_nodes::{
    Both, ControllerNode, Executor, Graph, Link, MemLink, Nanos, Node, Observer, PoseInput, PressureNode, Safety,
    Schedule, Sender, SimClock, TimingReport, drain, mem_pair, mem_pair_with, nanos, secs,
};
use softsmart_wire::{DropCounts, Kind, Message, Receiver};

use crate::error::SimError;
use crate::scenario::{LoadedScenario, PressureCommand};
use crate::virtual_rig::{RigTiming, VirtualBackend, VirtualRig};

/// Largest integration step (s): one ROS3 step per 10-ms control tick (`tests/integrator.rs`: within 10⁻⁷ rad of a
/// 0.1-ms run over 60 s).
pub const MAX_STEP: f64 = 0.01;

/// The result of one trial.
#[derive(Debug, Clone)]
pub struct TrialResult {
    /// Trial number (0-based).
    pub trial: u32,
    /// Its seed.
    pub seed: u64,
    /// The trace.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
}

/// Options of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Largest integration step (s).
    pub max_step: f64,
    /// Metric definitions.
    pub metrics: MetricsSettings,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { max_step: MAX_STEP, metrics: MetricsSettings::default() }
    }
}

fn lerp_points(points: &[(f64, f64)], t: f64) -> f64 {
    let i = points.partition_point(|p| p.0 <= t);
    if i == 0 {
        points[0].1
    } else if i == points.len() {
        points[i - 1].1
    } else {
        let (a, b) = (points[i - 1], points[i]);
        a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
    }
}

/// An open-loop pressure source in the controller's place (`controller = "open-loop"`): the scenario's command
/// on chamber 1, p_min on the others, at the control period.
pub struct OpenLoopNode<M: Link, P: Link> {
    schedule: Schedule,
    command: PressureCommand,
    points: Option<Vec<(f64, f64)>>,
    p_min: f64,
    theta_d: f64,
    /// Capture in.
    pub mocap: M,
    /// Pressure node out.
    pub pressure: P,
    poses: Receiver,
    tx: Sender,
    theta: Option<f64>,
    last: Option<TraceRow>,
}

impl<M: Link, P: Link> OpenLoopNode<M, P> {
    /// The trace row of the last tick.
    pub fn last(&self) -> Option<TraceRow> {
        self.last
    }

    fn p1(&self, t: f64) -> f64 {
        match (&self.command, &self.points) {
            (PressureCommand::Ramp { from, to, duration }, _) => from + (to - from) * (t / duration).clamp(0.0, 1.0),
            (PressureCommand::File { .. }, Some(pts)) => lerp_points(pts, t),
            _ => self.p_min,
        }
    }
}

impl<M: Link, P: Link> Node for OpenLoopNode<M, P> {
    fn next_wake(&self) -> Nanos {
        self.schedule.due()
    }
    fn period(&self) -> Option<Nanos> {
        Some(self.schedule.period)
    }
    fn tick(&mut self, now: Nanos) {
        let mut theta = self.theta;
        drain(&mut self.mocap, now, &mut self.poses, |p| {
            if let Message::Pose { theta: th, .. } = p.msg {
                theta = Some(th);
            }
        });
        self.theta = theta;
        let t = secs(now);
        let cmd = [self.p1(t), self.p_min, self.p_min];
        self.tx.send(&mut self.pressure, now, Message::Command { p: cmd });
        self.last = self.theta.map(|th| TraceRow {
            t,
            theta: th,
            theta_measured: th,
            theta_d: self.theta_d,
            theta_a: self.theta_d,
            p1_cmd: cmd[0],
            p1: f64::NAN,
            tau_hat: 0.0,
            mode: 0,
            contact_force: None,
        });
        self.schedule.advance(now);
    }
}

/// What drives the pressure node.
pub enum Driver<L: Link> {
    /// The controller node.
    Closed(Box<ControllerNode<L, L>>),
    /// An open-loop command.
    Open(Box<OpenLoopNode<L, L>>),
}

/// The nodes of a simulated trial, in the order they run at the same instant: the virtual rig (so the plant
/// has reached the instant), the driver, the pressure node (so a command goes out the tick it is made). Links
/// of type `L`: memory links in the simulator, faulty ones in the fault tests.
pub struct SimGraph<L: Link = MemLink> {
    /// The virtual rig.
    pub rig: VirtualRig<L, L>,
    /// The controller node (or an open-loop source).
    pub driver: Driver<L>,
    /// The pressure node.
    pub pressure: PressureNode<VirtualBackend<L>, L>,
}

/// The three links of a graph, each as its two ends: capture (rig, controller), command (controller,
/// pressure node), regulators (pressure node, rig).
pub struct Links<L> {
    /// Rig → controller.
    pub capture: (L, L),
    /// Controller ⇄ pressure node.
    pub command: (L, L),
    /// Pressure node ⇄ rig.
    pub regulators: (L, L),
}

impl Links<MemLink> {
    /// Instantaneous memory links (the capture's latency is the rig's own).
    pub fn memory() -> Self {
        Self { capture: mem_pair_with(0, 0), command: mem_pair(), regulators: mem_pair() }
    }
}

impl<L: Link> Graph for SimGraph<L> {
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

/// Node names in graph order.
pub const NODES: [&str; 3] = ["virtual_rig", "controller", "pressure_node"];

impl SimGraph<MemLink> {
    /// The graph of trial `trial` of a scenario over memory links, packets under `key` (the simulator needs
    /// none; the rig demo on a simulated clock uses the rig's).
    pub fn build(ls: &LoadedScenario, trial: u32, opts: &RunOptions, key: Option<Vec<u8>>) -> Result<Self, SimError> {
        Self::build_with(ls, trial, opts, key, Links::memory())
    }
}

impl<L: Link> SimGraph<L> {
    /// The graph of trial `trial` of a scenario over `links`.
    pub fn build_with(
        ls: &LoadedScenario,
        trial: u32,
        opts: &RunOptions,
        key: Option<Vec<u8>>,
        links: Links<L>,
    ) -> Result<Self, SimError> {
        let sc = &ls.scenario;
        let seed = sc.seed + trial as u64;
        let plant = sc.plant;
        let reg = plant.regulator;
        let initial = sc.initial_state();
        let rest = initial.theta;
        let period = nanos(sc.settings.period);
        // Capture → controller; controller ⇄ pressure node; pressure node ⇄ rig. The capture's latency is the
        // rig's own (it holds each frame for it); links in memory are instantaneous.
        let Links {
            capture: (rig_pose, ctl_pose),
            command: (ctl_press, press_ctl),
            regulators: (press_rig, rig_press),
        } = links;
        let timing = RigTiming { report_period: period, max_step: opts.max_step };
        let rig = VirtualRig::new(
            plant,
            initial,
            &sc.obstacles,
            sc.capture,
            timing,
            0,
            seed,
            rig_pose,
            rig_press,
            key.clone(),
        );
        let limits = sc.settings.limits;
        // The rig's own control task: a controller, or the identification excitation open loop.
        let origin = if sc.reference_relative_to_rest { ReferenceOrigin::FirstPose } else { ReferenceOrigin::Absolute };
        let gates = TaskSettings { p_vent: limits.p_min, origin, ..TaskSettings::default() };
        let task = match (sc.controller.controller(), sc.excitation) {
            (Some(kind), _) => {
                let reference = sc.reference.clone().map(|r| Reference::new(r).expect("validated at load"));
                Some(ControlTask::new(kind, &sc.settings, reference, gates))
            }
            (None, Some(x)) => Some(ControlTask::excitation(x, &sc.settings, gates)),
            (None, None) => None,
        };
        let driver = match task.transpose().map_err(|error| SimError::Controller { t: 0.0, error })? {
            Some(task) => {
                let poses = PoseInput::Wire(Receiver::new(key.clone(), Kind::Pose));
                Driver::Closed(Box::new(ControllerNode::new(task, 0, period, ctl_pose, ctl_press, poses, key.clone())))
            }
            None => Driver::Open(Box::new(OpenLoopNode {
                schedule: Schedule::new(0, period),
                command: sc.pressure_command.clone().unwrap_or(PressureCommand::Ramp {
                    from: reg.p_min,
                    to: reg.p_min,
                    duration: 1.0,
                }),
                points: ls.command_points.clone(),
                p_min: reg.p_min,
                theta_d: rest,
                mocap: ctl_pose,
                pressure: ctl_press,
                poses: Receiver::new(key.clone(), Kind::Pose),
                tx: Sender::new(key.clone()),
                theta: None,
                last: None,
            })),
        };
        let safety = Safety { p_max: limits.p_max, p_vent: limits.p_min, ..Safety::default() };
        let backend = VirtualBackend::new(press_rig, initial.p, key.clone());
        let pressure = PressureNode::new(backend, press_ctl, safety, 0, period, key);
        Ok(Self { rig, driver, pressure })
    }

    /// The controller's row of the last tick beside the plant's truth at that instant, once control has
    /// started (a pose arrived).
    pub fn row(&self) -> Option<TraceRow> {
        let truth = self.rig.truth();
        let mut r = match &self.driver {
            Driver::Closed(c) => c.started().then(|| c.last().map(|l| l.0.trace)).flatten()?,
            Driver::Open(o) => o.last()?,
        };
        r.theta = truth.state.theta;
        r.p1 = truth.state.p[0];
        r.contact_force = Some(truth.contact_force);
        Some(r)
    }

    /// Drops by every receiver.
    pub fn drops(&self) -> DropCounts {
        let c = match &self.driver {
            Driver::Closed(c) => c.drops(),
            Driver::Open(_) => DropCounts::default(),
        };
        c + self.pressure.drops() + self.rig.drops()
    }
}

/// The trace observer: one row per controller tick once control has started. Its buffer is sized for the
/// run up front.
pub struct TraceRecorder<'a> {
    /// The rows.
    pub rows: Vec<TraceRow>,
    /// Given the rows recorded since its last call, every [`STREAM_CHUNK`] rows and once at the end (none: the
    /// rows are only kept).
    pub sink: Option<RowSink<'a>>,
    /// Rows already given to the sink.
    given: usize,
}

/// What takes a trace's rows as they are recorded ([`TraceRecorder::sink`]).
pub type RowSink<'a> = &'a mut dyn FnMut(&[TraceRow]);

/// Rows a [`TraceRecorder`]'s sink is given at a time: 5 s of a 100-Hz trace. What is left to format and write
/// when the trial ends is at most this much (0.2 ms); chunks of 100 rows left less, but their 70 wake-ups of the
/// formatting thread made `simulate` 0.35 ms slower (median of 80 runs each, alternated).
pub const STREAM_CHUNK: usize = 500;

impl<'a> TraceRecorder<'a> {
    /// Room for `n` rows, and a sink if any.
    pub fn new(n: usize, sink: Option<RowSink<'a>>) -> Self {
        Self { rows: Vec::with_capacity(n), sink, given: 0 }
    }

    /// Gives the sink the rows it has not had.
    fn flush(&mut self) {
        if let Some(sink) = self.sink.as_mut()
            && self.given < self.rows.len()
        {
            sink(&self.rows[self.given..]);
            self.given = self.rows.len();
        }
    }
}

impl<L: Link> softsmart_nodes::Observer<SimGraph<L>> for TraceRecorder<'_> {
    // Inline, so that the wakes of the other nodes (three in four) cost a comparison, not a call.
    #[inline]
    fn after_tick(&mut self, g: &SimGraph<L>, node: usize, _now: Nanos) {
        if node == 1 {
            self.record(g);
        }
    }
}

impl TraceRecorder<'_> {
    /// After a controller tick: its row, once control has started.
    fn record<L: Link>(&mut self, g: &SimGraph<L>) {
        if let Some(r) = g.row() {
            self.rows.push(r);
            if self.sink.is_some() && self.rows.len() - self.given >= STREAM_CHUNK {
                self.flush();
            }
        }
    }
}

/// A finished simulated run: the trial, the graph (its counters) and the executor's timing per node.
pub struct GraphRun {
    /// The trial.
    pub result: TrialResult,
    /// The graph after the run.
    pub graph: SimGraph,
    /// Per node (in [`NODES`] order), its timing.
    pub timing: Vec<TimingReport>,
}

/// Runs trial `trial` of a scenario for `seconds` (the scenario's duration if `None`), packets under `key`.
pub fn run_graph(
    ls: &LoadedScenario,
    trial: u32,
    opts: &RunOptions,
    seconds: Option<f64>,
    key: Option<Vec<u8>>,
) -> Result<GraphRun, SimError> {
    run_graph_streaming(ls, trial, opts, seconds, key, None)
}

/// [`run_graph`] giving the trace's rows to `sink` as they are recorded ([`TraceRecorder::sink`]), so that a
/// caller can format them on another core while the trial runs. The sink has every row once the run returns
/// `Ok`; after an error it may have had part of them.
pub fn run_graph_streaming(
    ls: &LoadedScenario,
    trial: u32,
    opts: &RunOptions,
    seconds: Option<f64>,
    key: Option<Vec<u8>>,
    sink: Option<RowSink<'_>>,
) -> Result<GraphRun, SimError> {
    run_graph_observed(ls, trial, opts, seconds, key, sink, &mut ())
}

/// [`run_graph_streaming`] with `observer` taking every tick after the trace's recorder (the rig's tick log of a
/// simulated run, `softsmart_rig::runtime::run_simulated_logged`).
pub fn run_graph_observed<O: Observer<SimGraph<MemLink>>>(
    ls: &LoadedScenario,
    trial: u32,
    opts: &RunOptions,
    seconds: Option<f64>,
    key: Option<Vec<u8>>,
    sink: Option<RowSink<'_>>,
    observer: &mut O,
) -> Result<GraphRun, SimError> {
    let sc = &ls.scenario;
    let duration = seconds.unwrap_or(sc.duration);
    crate::scenario::check_duration(duration, sc.settings.period)?;
    let mut graph = SimGraph::build(ls, trial, opts, key)?;
    let mut ex = Executor::new(SimClock::new(0));
    let n = (duration / sc.settings.period).round() as usize + 1;
    let mut rec = TraceRecorder::new(n, sink);
    // The last controller tick is at duration − period, as the scenario's `duration / period` ticks.
    let until = nanos(duration) - nanos(sc.settings.period) / 2;
    ex.run(&mut graph, until, &mut Both(&mut rec, observer), &|| false);
    if let Some(e) = graph.rig.take_error() {
        return Err(e);
    }
    rec.flush();
    if rec.rows.is_empty() {
        return Err(SimError::NoTicks {
            duration_s: duration,
            latency_s: sc.capture.latency,
            period_s: sc.settings.period,
        });
    }
    let trace = Trace {
        rows: rec.rows,
        crushed_at: graph.rig.crushed_at(),
        crushable: sc.obstacles.iter().any(|o| o.crush_force.is_some()),
    };
    let metrics = compute_metrics(&trace, &opts.metrics);
    let timing = ex.timing.iter().map(|t| t.report()).collect();
    Ok(GraphRun { result: TrialResult { trial, seed: sc.seed + trial as u64, trace, metrics }, graph, timing })
}

/// Runs trial `trial` of a loaded scenario.
pub fn run_trial(ls: &LoadedScenario, trial: u32, opts: &RunOptions) -> Result<TrialResult, SimError> {
    Ok(run_graph(ls, trial, opts, None, None)?.result)
}
