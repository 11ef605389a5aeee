//! 2-DOF scenarios (issue 13, item 4): one TOML file per experiment with `dof = 2`, run as the planar ones are: the
//! 2-DOF virtual rig ([`crate::segment_rig`]), the 2-DOF controller node and the rig's own pressure node on a
//! simulated clock over memory links. Trace and metrics of one trial. With `controller = "open-loop"` and an
//! `[excitation]` table the controller node runs the identification excitation (`softsmart_control::excitation`)
//! instead of a controller: its rows carry no telemetry (τ̂ 0, tracking), and q_d is the first pose.
//!
//! Metrics (`metrics.json`; all but the peak force by `softsmart_data::segment_metrics`, which `softsmart metrics`
//! runs on 2-DOF logs):
//! - `rmse_rad`, `max_error_rad`: |q − q_d| over the controlled ticks (the plant's true q);
//! - `contact_start_s`: the first report with a contact force;
//! - `detection_latency_s`: the first entry into compliance at or after the contact's start, less that start;
//! - `false_detections`: entries into compliance with no contact force at that tick nor in the 0.5 s before;
//! - `contact_direction_error_rad`: at that first detection, the angle between the estimated contact direction
//!   and the true contact's generalised force Jᵀ·f (the last nonzero one, if the contact has just gone);
//! - `peak_force_n`, `final_mode`, `switches`.

use std::path::Path;

use serde::{Deserialize, Serialize};
use softsmart_control::excitation::Multisine;
use softsmart_control::segment::{PressureLoop, SegmentReferenceSpec, SegmentStatus, SegmentTask, SegmentTelemetry};
use softsmart_control::{Mode, ReferenceOrigin, Settings, TaskSettings};
use softsmart_model::{AllocationStatus, NullCriterion, allocate_segment};
use softsmart_nodes::{
    Both, Executor, Graph, MemLink, Node, Observer, PressureNode, Safety, SegmentControllerNode, SimClock, mem_pair,
    mem_pair_with, nanos,
};

use crate::capture::CaptureParams;
use crate::error::SimError;
use crate::scenario::Drive;
use crate::segment_plant::{SegmentObstacleSpec, SegmentPlant, SegmentState};
use crate::segment_rig::SegmentRig;
use crate::virtual_rig::VirtualBackend;

/// A 2-DOF scenario as written in `scenarios/*.toml` (unknown fields rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentScenario {
    /// Degrees of freedom: 2 (what marks a 2-DOF scenario).
    pub dof: u8,
    /// Experiment name: `circle`, `wall-<direction>`, `grape-beside`, ….
    pub experiment: String,
    /// The controller, or `open-loop` for the identification excitation (`[excitation]`).
    pub controller: Drive,
    /// Trials, each with its own noise seed (seed, seed + 1, …).
    #[serde(default = "one_trial")]
    pub trials: u32,
    /// Seed of the first trial.
    #[serde(default = "one_seed")]
    pub seed: u64,
    /// Duration (s).
    pub duration: f64,
    /// Initial pose q (rad), held statically by the chambers; the rest pose at p_min if absent.
    #[serde(default)]
    pub initial: Option<[f64; 2]>,
    /// q_d, from the first pose (closed loop; an excitation has none).
    #[serde(default)]
    pub reference: Option<SegmentReferenceSpec>,
    /// The identification excitation of the three chambers (`controller = "open-loop"` only; its defaults if the
    /// table is empty).
    #[serde(default)]
    pub excitation: Option<Multisine>,
    /// How the chambers' common pressure is chosen.
    #[serde(default)]
    pub null: NullCriterion,
    /// The controller's inner pressure loop, if any.
    #[serde(default)]
    pub pressure_loop: Option<PressureLoop>,
    /// The controller's settings (its nominal model, gains, thresholds).
    #[serde(default)]
    pub settings: Settings,
    /// The plant's true parameters.
    #[serde(default)]
    pub plant: SegmentPlant,
    /// Motion capture and pressure sensing (`theta_noise` on each of θx, θy).
    #[serde(default)]
    pub capture: CaptureParams,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<SegmentObstacleSpec>,
}

fn one_trial() -> u32 {
    1
}
fn one_seed() -> u64 {
    1
}

fn scenario_error(file: &str, message: String) -> SimError {
    SimError::Scenario { file: file.into(), message }
}

impl SegmentScenario {
    /// Checks every field; `file` labels the errors, and a value out of its range is named with the line at which
    /// `text` (the file's, or "" for none) writes it, as the parser names a field it cannot read.
    pub fn validate(&self, file: &str, text: &str) -> Result<(), SimError> {
        if self.dof != 2 {
            return Err(scenario_error(file, format!("dof = {}: expected 2 (a planar scenario has no dof)", self.dof)));
        }
        let lined = |e: SimError| scenario_error(file, crate::scenario::with_line(text, &e));
        let open_loop = self.controller.controller().is_none();
        softsmart_control::excitation::check_drive_tables(
            open_loop,
            self.reference.is_some(),
            self.excitation.is_some(),
        )
        .map_err(|m| scenario_error(file, m.into()))?;
        if !(1..=100).contains(&self.trials) {
            return Err(scenario_error(file, format!("trials = {}: expected 1 to 100 trials", self.trials)));
        }
        if let Some(q) = self.initial {
            for (i, v) in q.iter().enumerate() {
                let bound = "a bend component within (-1.5, 1.5) rad";
                crate::error::check(&format!("initial[{i}]"), *v, v.abs() < 1.5, bound).map_err(lined)?;
            }
        }
        let settings = self.settings.validate();
        settings.map_err(|e| scenario_error(file, crate::scenario::invalid_setting(text, "settings.", &e)))?;
        crate::scenario::check_duration(self.duration, self.settings.period).map_err(lined)?;
        self.task().map_err(|e| scenario_error(file, e.to_string()))?;
        self.plant.validate().map_err(lined)?;
        self.capture.validate().map_err(lined)?;
        for (i, o) in self.obstacles.iter().enumerate() {
            o.validate(i).map_err(lined)?;
        }
        self.initial_state().map_err(lined)?;
        Ok(())
    }

    /// The controller node's task: the controller tracking the reference, or the excitation. Errors name the
    /// reference's or the settings' field.
    pub fn task(&self) -> Result<SegmentTask, softsmart_control::ControlError> {
        let limits = self.settings.limits;
        let task = TaskSettings { p_vent: limits.p_min, origin: ReferenceOrigin::FirstPose, ..TaskSettings::default() };
        match (self.controller.controller(), self.excitation) {
            (Some(kind), _) => {
                SegmentTask::new(kind, &self.settings, self.null, self.pressure_loop, self.reference, task)
            }
            (None, x) => SegmentTask::excitation(x.unwrap_or_default(), &self.settings, task),
        }
    }

    /// The plant's state at the start: at rest, every chamber at p_min, or at `initial`, held statically.
    pub fn initial_state(&self) -> Result<SegmentState, SimError> {
        let reg = self.plant.regulator;
        let Some(q) = self.initial else {
            return Ok(SegmentState { q: self.plant.rest_pose([reg.p_min; 3]), q_dot: [0.0; 2], p: [reg.p_min; 3] });
        };
        let m = &self.plant.model;
        let h = self.plant.holding_torque(q);
        let need = [h[0] / m.identified.alpha, h[1] / m.identified.alpha];
        let limits = softsmart_model::PressureLimits { p_min: reg.p_min, p_max: reg.p_max, ..Default::default() };
        let a = allocate_segment(need, &limits, self.null).map_err(SimError::PlantModel)?;
        if a.status != AllocationStatus::Exact {
            return Err(SimError::InvalidParameter {
                field: "initial".into(),
                value: q[0].hypot(q[1]),
                expected: "a pose the chambers can hold within the regulator's range",
            });
        }
        Ok(SegmentState { q, q_dot: [0.0; 2], p: a.pressures })
    }
}

/// A loaded 2-DOF scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedSegmentScenario {
    /// The scenario.
    pub scenario: SegmentScenario,
    /// Its file.
    pub file: String,
}

impl LoadedSegmentScenario {
    /// Whether it has trial `trial` (each trial its own noise seed): refused naming the file and its trials.
    pub fn check_trial(&self, trial: u32) -> Result<(), SimError> {
        crate::scenario::check_trial(&self.file, trial, self.scenario.trials)
    }

    /// Its settings replaced by the file at `settings` and their nominal model by the file at `model`, each if given
    /// ([`crate::scenario::settings_with`]), then checked as the scenario's task takes them: a settings file the 2-DOF
    /// controller refuses (another detector, the trials' discount, an input knee) is refused naming that file.
    pub fn with_settings(&mut self, settings: Option<&Path>, model: Option<&Path>) -> Result<(), SimError> {
        self.scenario.settings = crate::scenario::settings_with(self.scenario.settings, settings, model)?;
        if let Some(p) = settings {
            let why = |e: softsmart_control::ControlError| format!("invalid settings for {}: {e}", self.file);
            self.scenario.task().map_err(|e| scenario_error(&p.display().to_string(), why(e)))?;
        }
        Ok(())
    }
}

/// Reads `path` and, if it is a 2-DOF scenario (`dof = 2` at its top), parses and validates it; `None` for a
/// planar scenario. Errors name the file and, from the parser, the line and field.
pub fn load_if_segment(path: &Path) -> Result<Option<LoadedSegmentScenario>, SimError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| scenario_error(&file, format!("cannot read: {e}")))?;
    // Not TOML (a syntax error, an integer beyond 64 bits): reported here, with its line, since the planar
    // loader would report a 2-DOF file's first field instead (`dof`, unknown to it).
    let value: toml::Table = toml::from_str(&text).map_err(|e| scenario_error(&file, e.to_string()))?;
    if !value.contains_key("dof") {
        return Ok(None);
    }
    let scenario: SegmentScenario = toml::from_str(&text).map_err(|e| scenario_error(&file, e.to_string()))?;
    scenario.validate(&file, &text)?;
    Ok(Some(LoadedSegmentScenario { scenario, file }))
}

/// One row per controller tick once control has started: the controller's view beside the plant's truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentRow {
    /// Time since the first tick (s).
    pub t: f64,
    /// True θx, θy (rad).
    pub theta_x: f64,
    /// True θy (rad).
    pub theta_y: f64,
    /// Measured θx (rad).
    pub theta_x_measured: f64,
    /// Measured θy (rad).
    pub theta_y_measured: f64,
    /// θx_d (rad).
    pub theta_x_d: f64,
    /// θy_d (rad).
    pub theta_y_d: f64,
    /// Tracked target θx_a (rad).
    pub theta_x_a: f64,
    /// Tracked target θy_a (rad).
    pub theta_y_a: f64,
    /// Commanded p1 (MPa).
    pub p1_cmd: f64,
    /// Commanded p2 (MPa).
    pub p2_cmd: f64,
    /// Commanded p3 (MPa).
    pub p3_cmd: f64,
    /// True p1 (MPa).
    pub p1: f64,
    /// True p2 (MPa).
    pub p2: f64,
    /// True p3 (MPa).
    pub p3: f64,
    /// τ̂x (N·m).
    pub tau_hat_x: f64,
    /// τ̂y (N·m).
    pub tau_hat_y: f64,
    /// Mode code: 0 tracking, 1 compliance, 2 recovery.
    pub mode: u8,
    /// The detector's statistic (N·m).
    pub statistic: f64,
    /// Estimated contact direction x, y (unit; 0 before any detection).
    pub direction_x: f64,
    /// Estimated contact direction y.
    pub direction_y: f64,
    /// True contact force (N).
    pub contact_force: f64,
    /// True generalised contact force x (N·m).
    pub contact_tau_x: f64,
    /// True generalised contact force y (N·m).
    pub contact_tau_y: f64,
}

/// What `metrics.json` holds for a 2-DOF trial (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentMetrics {
    /// RMS of |q − q_d| (rad).
    pub rmse_rad: f64,
    /// Largest |q − q_d| (rad).
    pub max_error_rad: f64,
    /// First contact (s).
    pub contact_start_s: Option<f64>,
    /// Detection latency (s).
    pub detection_latency_s: Option<f64>,
    /// Detections without contact.
    pub false_detections: u32,
    /// Angle between estimated and true contact direction at detection (rad).
    pub contact_direction_error_rad: Option<f64>,
    /// Largest contact force (N).
    pub peak_force_n: f64,
    /// Mode at the end.
    pub final_mode: Mode,
    /// Mode changes.
    pub switches: u64,
    /// Integration steps accepted above the tolerance at the shortest step (`SegmentRig::unresolved`, whose docs say
    /// where they come from).
    #[serde(default)]
    pub unresolved_steps: u64,
    /// Where the first of them began.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_unresolved: Option<crate::segment_rig::UnresolvedStep>,
}

/// A finished 2-DOF trial.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentTrial {
    /// The trial.
    pub trial: u32,
    /// Its rows.
    pub rows: Vec<SegmentRow>,
    /// Its metrics.
    pub metrics: SegmentMetrics,
}

/// The nodes of a 2-DOF trial, in the order they run at one instant: rig, controller, pressure node.
pub struct SegmentGraph {
    /// The virtual rig.
    pub rig: SegmentRig<MemLink, MemLink>,
    /// The controller node.
    pub controller: SegmentControllerNode<MemLink, MemLink>,
    /// The pressure node.
    pub pressure: PressureNode<VirtualBackend<MemLink>, MemLink>,
}

impl Graph for SegmentGraph {
    fn len(&self) -> usize {
        3
    }
    fn node(&mut self, i: usize) -> &mut dyn Node {
        match i {
            0 => &mut self.rig,
            1 => &mut self.controller,
            _ => &mut self.pressure,
        }
    }
    fn node_ref(&self, i: usize) -> &dyn Node {
        match i {
            0 => &self.rig,
            1 => &self.controller,
            _ => &self.pressure,
        }
    }
}

impl SegmentGraph {
    /// The graph of trial `trial`, packets unsigned, the default step.
    pub fn build(ls: &LoadedSegmentScenario, trial: u32) -> Result<Self, SimError> {
        Self::build_with(ls, trial, None, crate::segment_rig::MAX_STEP)
    }

    /// The graph of trial `trial`, packets under `key` (the rig demo on a simulated clock uses the rig's),
    /// integration steps of at most `max_step` (s).
    pub fn build_with(
        ls: &LoadedSegmentScenario,
        trial: u32,
        key: Option<Vec<u8>>,
        max_step: f64,
    ) -> Result<Self, SimError> {
        let sc = &ls.scenario;
        let period = nanos(sc.settings.period);
        let initial = sc.initial_state()?;
        let (rig_pose, ctl_pose) = mem_pair_with(0, 0);
        let (ctl_press, press_ctl) = mem_pair();
        let (press_rig, rig_press) = mem_pair();
        let rig = SegmentRig::new(
            sc.plant,
            initial,
            &sc.obstacles,
            sc.capture,
            period,
            max_step,
            0,
            sc.seed + trial as u64,
            rig_pose,
            rig_press,
            key.clone(),
        );
        let limits = sc.settings.limits;
        let task = sc.task().map_err(|error| SimError::Controller { t: 0.0, error })?;
        let poses =
            softsmart_nodes::PoseInput::Wire(softsmart_wire::Receiver::new(key.clone(), softsmart_wire::Kind::Pose));
        let controller =
            SegmentControllerNode::new(task, 0, period, limits.p_min, ctl_pose, ctl_press, poses, key.clone());
        let safety = Safety { p_max: limits.p_max, p_vent: limits.p_min, ..Safety::default() };
        let backend = VirtualBackend::new(press_rig, initial.p, key.clone());
        let pressure = PressureNode::new(backend, press_ctl, safety, 0, period, key);
        Ok(Self { rig, controller, pressure })
    }

    /// The last tick's row, once control has started (an excitation's ticks, with no telemetry, as tracking ones
    /// with τ̂ = 0).
    pub fn row(&self) -> Option<SegmentRow> {
        let o = self.controller.last()?;
        let tel = match (o.telemetry, &o.status) {
            (Some(t), _) => t,
            (None, SegmentStatus::Ok) => SegmentTelemetry::default(),
            (None, _) => return None,
        };
        let q = o.q?;
        let truth = self.rig.truth();
        let dir = tel.contact_direction.unwrap_or([0.0; 2]);
        Some(SegmentRow {
            t: o.t,
            theta_x: truth.state.q[0],
            theta_y: truth.state.q[1],
            theta_x_measured: q[0],
            theta_y_measured: q[1],
            theta_x_d: o.reference.q[0],
            theta_y_d: o.reference.q[1],
            theta_x_a: tel.q_a[0],
            theta_y_a: tel.q_a[1],
            p1_cmd: o.command[0],
            p2_cmd: o.command[1],
            p3_cmd: o.command[2],
            p1: truth.state.p[0],
            p2: truth.state.p[1],
            p3: truth.state.p[2],
            tau_hat_x: tel.tau_hat[0],
            tau_hat_y: tel.tau_hat[1],
            mode: tel.mode.code(),
            statistic: tel.statistic,
            direction_x: dir[0],
            direction_y: dir[1],
            contact_force: truth.contact_force,
            contact_tau_x: truth.contact_tau[0],
            contact_tau_y: truth.contact_tau[1],
        })
    }
}

struct Recorder {
    rows: Vec<SegmentRow>,
}

impl softsmart_nodes::Observer<SegmentGraph> for Recorder {
    fn after_tick(&mut self, g: &SegmentGraph, node: usize, _now: softsmart_nodes::Nanos) {
        if node == 1
            && let Some(r) = g.row()
        {
            self.rows.push(r);
        }
    }
}

/// Runs trial `trial` of a 2-DOF scenario.
pub fn run_segment_trial(ls: &LoadedSegmentScenario, trial: u32) -> Result<SegmentTrial, SimError> {
    Ok(run_segment_graph(ls, trial, &SegmentRunOptions::default())?.trial)
}

/// How a 2-DOF trial runs besides its scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentRunOptions {
    /// How long (s); the scenario's duration if `None`.
    pub seconds: Option<f64>,
    /// The packets' key (unsigned if `None`).
    pub key: Option<Vec<u8>>,
    /// Largest integration step (s).
    pub max_step: f64,
}

impl Default for SegmentRunOptions {
    fn default() -> Self {
        Self { seconds: None, key: None, max_step: crate::segment_rig::MAX_STEP }
    }
}

/// A finished 2-DOF run: the trial, the graph (its counters) and the executor's timing per node (rig, controller,
/// pressure node).
pub struct SegmentGraphRun {
    /// The trial.
    pub trial: SegmentTrial,
    /// The graph after the run.
    pub graph: SegmentGraph,
    /// Per node, its timing.
    pub timing: Vec<softsmart_nodes::TimingReport>,
}

/// Runs trial `trial` of a 2-DOF scenario as `opts` say.
pub fn run_segment_graph(
    ls: &LoadedSegmentScenario,
    trial: u32,
    opts: &SegmentRunOptions,
) -> Result<SegmentGraphRun, SimError> {
    run_segment_graph_observed(ls, trial, opts, &mut ())
}

/// [`run_segment_graph`] with `observer` taking every tick after the trace's recorder (the rig's tick log of a
/// simulated run, `softsmart_rig::runtime::run_simulated_logged`).
pub fn run_segment_graph_observed<O: Observer<SegmentGraph>>(
    ls: &LoadedSegmentScenario,
    trial: u32,
    opts: &SegmentRunOptions,
    observer: &mut O,
) -> Result<SegmentGraphRun, SimError> {
    let sc = &ls.scenario;
    let duration = opts.seconds.unwrap_or(sc.duration);
    crate::scenario::check_duration(duration, sc.settings.period)?;
    let mut graph = SegmentGraph::build_with(ls, trial, opts.key.clone(), opts.max_step)?;
    let mut ex = Executor::new(SimClock::new(0));
    let mut rec = Recorder { rows: Vec::with_capacity((duration / sc.settings.period) as usize + 1) };
    let until = nanos(duration) - nanos(sc.settings.period) / 2;
    ex.run(&mut graph, until, &mut Both(&mut rec, observer), &|| false);
    if let Some(e) = graph.rig.take_error() {
        return Err(e);
    }
    if rec.rows.is_empty() {
        return Err(SimError::NoTicks {
            duration_s: duration,
            latency_s: sc.capture.latency,
            period_s: sc.settings.period,
        });
    }
    let (mode, switches) =
        graph.controller.task().controller().map_or((Mode::Tracking, 0), |c| (c.mode(), c.switches()));
    let mut metrics = segment_metrics(&rec.rows, mode, switches);
    (metrics.unresolved_steps, metrics.first_unresolved) = graph.rig.unresolved();
    let timing = ex.timing.iter().map(|t| t.report()).collect();
    Ok(SegmentGraphRun { trial: SegmentTrial { trial, rows: rec.rows, metrics }, graph, timing })
}

/// The metrics of a 2-DOF trace (module docs): `softsmart_data::segment_metrics`'s on the plant's true q and the
/// contact's truth, with the peak force, and the final mode and switches as the controller counts them.
pub fn segment_metrics(rows: &[SegmentRow], final_mode: Mode, switches: u64) -> SegmentMetrics {
    let samples: Vec<softsmart_data::SegmentSample> = rows
        .iter()
        .map(|r| softsmart_data::SegmentSample {
            t: r.t,
            q: [r.theta_x, r.theta_y],
            q_d: [r.theta_x_d, r.theta_y_d],
            mode: r.mode,
            direction: [r.direction_x, r.direction_y],
            touching: r.contact_force > 0.0,
            contact_tau: (r.contact_force > 0.0).then_some([r.contact_tau_x, r.contact_tau_y]),
        })
        .collect();
    let m = softsmart_data::segment_run_metrics(&samples);
    SegmentMetrics {
        rmse_rad: m.rmse_rad,
        max_error_rad: m.max_error_rad,
        contact_start_s: m.contact_start_s,
        detection_latency_s: m.detection_latency_s,
        false_detections: m.false_detections,
        contact_direction_error_rad: m.contact_direction_error_rad,
        peak_force_n: rows.iter().map(|r| r.contact_force).fold(0.0, f64::max),
        final_mode,
        switches,
        unresolved_steps: 0,
        first_unresolved: None,
    }
}

impl SegmentTrial {
    /// Writes `trace.csv` and `metrics.json` into the folder `out`, whole or not at all (staged, then moved);
    /// returns the metrics as pretty JSON.
    pub fn write_outputs(&self, out: &Path) -> Result<String, SimError> {
        let err = |e: String| scenario_error(&out.display().to_string(), e);
        let mut staged = softsmart_data::output::Staged::new(out).map_err(|e| err(e.to_string()))?;
        self.write_trace(&staged.path("trace.csv"))?;
        let json = serde_json::to_string_pretty(&self.metrics).map_err(|e| err(e.to_string()))?;
        std::fs::write(staged.path("metrics.json"), format!("{json}\n")).map_err(|e| err(e.to_string()))?;
        staged.commit().map_err(|e| err(e.to_string()))?;
        Ok(json)
    }

    /// Writes the rows as CSV (a header of the field names), whole or not at all.
    pub fn write_trace(&self, path: &Path) -> Result<(), SimError> {
        softsmart_data::output::write_csv_rows(path, &self.rows)
            .map_err(|e| scenario_error(&path.display().to_string(), e.to_string()))
    }
}
