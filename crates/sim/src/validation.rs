//! Simulating a logged closed-loop experiment as it was run, and comparing with the log (issue 4, item 2).
//!
//! From the log: θ_d (column `xd`, piecewise linear), ψ (median of the poses), the duration; the contact
//! interval and release by the rules of [`softsmart_data::metrics`]; an obstacle (a plane) where the logged arm
//! met it, removed at the logged release. The controller is the one the log shows: SMART (modes and τ̂ in
//! column 31), SMC+NDOB (τ̂ in column 28 only) or SMC (neither), with the settings given for it.

use serde::Serialize;
use softsmart_control::{ControllerKind, ReferenceSpec, Settings};
use softsmart_data::metrics::find_contact;
use softsmart_data::{AuthorsLog, MPA_PER_PSI, MetricsSettings, Trace, TraceRow, compute_metrics};

use crate::SimError;
use crate::capture::CaptureParams;
use crate::obstacle::{ObstacleSpec, Shape};
use crate::plant::PlantParams;
use crate::runner::{RunOptions, run_trial};
use crate::scenario::{Drive, LoadedScenario, Scenario};

/// The authors' controllers as they ran for `0531` (`settings/authors-0531*.toml`, compiled in so the
/// validation works from any folder): SMART, the SMC, and SMC+NDOB (SMART's settings with one observer update
/// per tick and no recomputed law, as that code ran; docs/replay.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuthorsControllers {
    /// SMART.
    pub smart: Settings,
    /// The SMC.
    pub smc: Settings,
}

/// `settings/authors-0531.toml`.
pub const AUTHORS_SMART_TOML: &str = include_str!("../../../settings/authors-0531.toml");
/// `settings/authors-0531-smc.toml`.
pub const AUTHORS_SMC_TOML: &str = include_str!("../../../settings/authors-0531-smc.toml");

impl AuthorsControllers {
    /// The compiled-in settings.
    pub fn compiled() -> Self {
        let parse = |name: &str, text: &str| -> Settings {
            let s: Settings = toml::from_str(text).unwrap_or_else(|e| panic!("{name} is a valid settings file: {e}"));
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            s
        };
        Self {
            smart: parse("settings/authors-0531.toml", AUTHORS_SMART_TOML),
            smc: parse("settings/authors-0531-smc.toml", AUTHORS_SMC_TOML),
        }
    }

    /// The settings for a log made with `kind`.
    pub fn for_kind(&self, kind: ControllerKind) -> Settings {
        match kind {
            ControllerKind::Smart => self.smart,
            ControllerKind::Smc => self.smc,
            ControllerKind::SmcNdob => {
                let mut s = self.smart;
                s.observer.updates_in_tracking = 1;
                s.observer.recompute_law = false;
                s
            }
        }
    }
}

/// Which controller a closed-loop log was made with, from its columns.
pub fn logged_controller(log: &AuthorsLog) -> Option<ControllerKind> {
    let closed: Vec<_> = log.rows.iter().filter_map(|r| r.closed).collect();
    if closed.is_empty() {
        return None;
    }
    if closed.iter().any(|c| c.tau_hat != 0.0 || c.mode != 0) {
        Some(ControllerKind::Smart)
    } else if closed.iter().any(|c| c.tau_hat_outer != 0.0) {
        Some(ControllerKind::SmcNdob)
    } else {
        Some(ControllerKind::Smc)
    }
}

/// One log compared with its simulation. Keys as in `validate-sim --json`.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The log.
    pub file: String,
    /// Controller the log was made with.
    pub controller: &'static str,
    /// RMS of simulated − logged θ at the log's rows (rad).
    pub theta_rms_rad: f64,
    /// RMS of simulated − logged chamber-1 pressure (psi).
    pub pm1_rms_psi: f64,
    /// MPO of the log (rad), if it has a release.
    pub mpo_log_rad: Option<f64>,
    /// MPO of the simulation (rad).
    pub mpo_sim_rad: Option<f64>,
    /// NCAP of the log.
    pub ncap_log: Option<f64>,
    /// NCAP of the simulation.
    pub ncap_sim: Option<f64>,
    /// First tracking → compliance in the log (s), SMART only.
    pub detection_log_s: Option<f64>,
    /// First tracking → compliance in the simulation (s), SMART only.
    pub detection_sim_s: Option<f64>,
    /// Contact angle used for the obstacle (rad), if any.
    pub contact_angle_rad: Option<f64>,
    /// Release time used (s), if any.
    pub release_s: Option<f64>,
    /// Obstacle stiffness estimated from the log (N/m), if any.
    pub obstacle_stiffness_n_per_m: Option<f64>,
}

fn first_compliance(tr: &Trace) -> Option<f64> {
    tr.rows.windows(2).find(|w| w[0].mode == 0 && w[1].mode == 1).map(|w| w[1].t)
}

/// Where the obstacle of a logged run was put.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Contact angle (rad).
    pub contact_angle: f64,
    /// Release time (s).
    pub release_s: f64,
    /// Stiffness (N/m).
    pub stiffness: f64,
}

/// Builds the scenario of a logged run.
pub fn scenario_for_log(
    log: &AuthorsLog,
    kind: ControllerKind,
    settings: &Settings,
    plant: &PlantParams,
) -> Result<(Scenario, Option<Placement>), SimError> {
    let trace = log.to_trace().ok_or_else(|| SimError::Scenario {
        file: log.file.clone(),
        message: "an open-loop log cannot be validated in closed loop (expected the 32-column layout)".into(),
    })?;
    let mut psis: Vec<f64> = log.rows.iter().map(|r| r.psi).collect();
    psis.sort_by(f64::total_cmp);
    let psi = psis[psis.len() / 2];
    let points: Vec<(f64, f64)> = trace.rows.iter().map(|r| (r.t, r.theta_d)).collect();
    let ms = MetricsSettings::default();
    let contact = find_contact(&trace, &ms);
    let mut obstacles = Vec::new();
    let mut placed = None;
    if let Some(c) = contact.filter(|c| c.release.is_some()) {
        let r = c.release.unwrap();
        // The arm met the obstacle where it stopped following θ_d (the contact start of the metrics rule):
        // a stiff plate there (2000 N/m, 1.5 N at 0.75 mm), removed at the logged release.
        let angle = trace.rows[c.start].theta;
        let release = trace.rows[r].t;
        let stiffness = 2000.0;
        obstacles.push(ObstacleSpec {
            shape: Shape::Plane,
            contact_angle: angle,
            radius: None,
            final_contact_angle: None,
            stiffness,
            exponent: 1.0,
            damping: 5.0,
            appear_at: 0.0,
            remove_at: Some(release),
            crush_force: None,
        });
        placed = Some(Placement { contact_angle: angle, release_s: release, stiffness });
    }
    let t_end = trace.rows.last().unwrap().t;
    let drive = match kind {
        ControllerKind::Smc => Drive::Smc,
        ControllerKind::SmcNdob => Drive::SmcNdob,
        ControllerKind::Smart => Drive::Smart,
    };
    let scenario = Scenario {
        experiment: "validation".into(),
        controller: drive,
        trials: 1,
        seed: 1,
        duration: (t_end / settings.period).floor() * settings.period,
        reference: Some(ReferenceSpec::Piecewise { points }),
        reference_relative_to_rest: false,
        initial_theta: Some(trace.rows[0].theta.min(0.0)),
        pressure_command: None,
        excitation: None,
        settings: *settings,
        plant: PlantParams { psi, ..*plant },
        capture: CaptureParams::default(),
        obstacles,
    };
    Ok((scenario, placed))
}

/// Simulates a logged run and compares.
pub fn compare(
    log: &AuthorsLog,
    settings_for: &dyn Fn(ControllerKind) -> Settings,
    plant: &PlantParams,
) -> Result<(Comparison, Trace), SimError> {
    let kind = logged_controller(log).ok_or_else(|| SimError::Scenario {
        file: log.file.clone(),
        message: "an open-loop log cannot be validated in closed loop (expected the 32-column layout)".into(),
    })?;
    // Every error names the log once: those that already do pass as they are, the others are given its name.
    let named = |e: SimError| match e {
        SimError::Scenario { ref file, .. } if *file == log.file => e,
        e => SimError::Scenario { file: log.file.clone(), message: e.to_string() },
    };
    let (scenario, placed) = scenario_for_log(log, kind, &settings_for(kind), plant).map_err(named)?;
    scenario.validate().map_err(named)?;
    let ls = LoadedScenario { scenario, file: log.file.clone().into(), command_points: None };
    let sim = run_trial(&ls, 0, &RunOptions::default()).map_err(named)?.trace;
    let logged = log.to_trace().expect("closed loop");
    // The simulation's true θ against the authors' θ (the table in README and the plant fit's cost are of it).
    Ok((grade(&log.file, kind, &logged, &sim, |r| r.theta, placed), sim))
}

/// The comparison of a logged run with its simulation, at the log's rows (the simulated tick at or before each):
/// the simulated θ (`sim_theta` of its row) against the logged θ as measured, the simulated chamber-1 pressure
/// against the measured one, the metrics of both (the simulation's MPO and NCAP only where an obstacle was placed
/// or the scenario has one: `placed`), and SMART's first detection in each.
fn grade(
    file: &str,
    kind: ControllerKind,
    logged: &Trace,
    sim: &Trace,
    sim_theta: fn(&TraceRow) -> f64,
    placed: Option<Placement>,
) -> Comparison {
    let (mut se_t, mut se_p, mut n) = (0.0, 0.0, 0usize);
    for r in &logged.rows {
        // The last simulated tick at or before the row (1 ns of slack for the times' round-off); the first before
        // any. (floor(t/period) indexed the tick after it: the rows start at the first tick with a pose, t = period.)
        let k = sim.rows.partition_point(|s| s.t <= r.t + 1e-9).saturating_sub(1);
        se_t += (sim_theta(&sim.rows[k]) - r.theta_measured).powi(2);
        se_p += ((sim.rows[k].p1 - r.p1) / MPA_PER_PSI).powi(2);
        n += 1;
    }
    let ms = MetricsSettings::default();
    // A trace with contact forces has its contact interval from them (the simulation's release is the obstacle's
    // removal); one without, from the motion.
    let (ml, msim) = (compute_metrics(logged, &ms), compute_metrics(sim, &ms));
    let smart = kind == ControllerKind::Smart;
    Comparison {
        file: file.to_string(),
        controller: kind.name(),
        theta_rms_rad: (se_t / n as f64).sqrt(),
        pm1_rms_psi: (se_p / n as f64).sqrt(),
        mpo_log_rad: ml.mpo_rad,
        mpo_sim_rad: placed.and(msim.mpo_rad),
        ncap_log: ml.ncap,
        ncap_sim: placed.and(msim.ncap),
        detection_log_s: if smart { first_compliance(logged) } else { None },
        detection_sim_s: if smart { first_compliance(sim) } else { None },
        contact_angle_rad: placed.map(|p| p.contact_angle),
        release_s: placed.map(|p| p.release_s),
        obstacle_stiffness_n_per_m: placed.map(|p| p.stiffness),
    }
}

/// A lab's own run: simulates trial `trial` of the scenario the rig ran (`softsmart rig controller --scenario`), on
/// the scenario's plant, and compares it with the rig's log of that run (its tick log, CSV or MCAP, or any trace
/// `softsmart_data::read_any_trace` reads) as [`compare`] does an authors' log: the simulated θ against the θ the
/// rig measured, the chamber pressures, the metrics and SMART's first detection. The obstacle is the scenario's
/// own (its first, for `contact_angle_rad` and `release_s`).
pub fn compare_with_scenario(
    file: &str,
    logged: &Trace,
    ls: &LoadedScenario,
    trial: u32,
) -> Result<(Comparison, Trace), SimError> {
    let named = |e: SimError| SimError::Scenario { file: file.to_string(), message: e.to_string() };
    let kind = ls.scenario.controller.controller().ok_or_else(|| {
        named(SimError::Scenario {
            file: ls.file.display().to_string(),
            message: "an open-loop scenario: expected the closed-loop scenario the rig ran".into(),
        })
    })?;
    if logged.rows.is_empty() {
        return Err(SimError::Scenario {
            file: file.to_string(),
            message: "no ticks logged: expected a run's log".into(),
        });
    }
    let last = logged.rows[logged.rows.len() - 1].t;
    let seconds = (last + ls.scenario.settings.period).max(ls.scenario.settings.period);
    let sim = crate::run_graph(ls, trial, &RunOptions::default(), Some(seconds), None).map_err(named)?.result.trace;
    let placed = ls.scenario.obstacles.first().map(|o| Placement {
        contact_angle: o.contact_angle,
        release_s: o.remove_at.unwrap_or(seconds),
        stiffness: o.stiffness,
    });
    // The simulation's θ as its capture measures it (the scenario's latency and noise, as the rig's camera) against
    // the rig's: like with like, so the capture's lag is no model error. A robot's log knows no contact force, and its
    // metrics find the contact from the motion (`softsmart_data::metrics`): the simulation's are found the same way,
    // not from its forces, so that the two NCAP and MPO answer one question.
    let blind = (!logged.knows_contact()).then(|| {
        let mut b = sim.clone();
        b.rows.iter_mut().for_each(|r| r.contact_force = None);
        b
    });
    let graded = blind.as_ref().unwrap_or(&sim);
    Ok((grade(file, kind, logged, graded, |r| r.theta_measured, placed), sim))
}

/// One log graded against its simulation: a rig log against its scenario ([`compare_with_scenario`]), or an
/// authors' log as it was run ([`compare`]).
#[derive(Debug, Clone)]
pub struct RigRun {
    /// The log.
    pub file: std::path::PathBuf,
    /// What it logged.
    pub logged: Trace,
    /// The grades.
    pub comparison: Comparison,
    /// The simulation.
    pub sim: Trace,
    /// The rows skipped as malformed (with `skip_malformed`).
    pub skipped: Vec<softsmart_data::SkippedLine>,
}

impl RigRun {
    /// The stem of its files in an output folder, as the `i`th log: `NN-FOLDER-NAME`.
    pub fn stem(&self, i: usize) -> String {
        let name = |p: Option<&std::ffi::OsStr>| p.map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let folder = self.file.parent().and_then(|p| p.file_name());
        format!("{:02}-{}-{}", i + 1, name(folder), name(self.file.file_stem()))
    }
}

/// The grades as `validate-sim --json` prints them: `{"logs": [comparison…], "skipped_rows": [count…]}`.
pub fn runs_json(runs: &[RigRun]) -> serde_json::Value {
    let results: Vec<&Comparison> = runs.iter().map(|r| &r.comparison).collect();
    let skipped: Vec<usize> = runs.iter().map(|r| r.skipped.len()).collect();
    serde_json::json!({ "logs": results, "skipped_rows": skipped })
}

/// One of the rig's logs, read.
#[derive(Debug, Clone)]
pub struct RigLog {
    /// Its file, as given.
    pub file: std::path::PathBuf,
    /// The file's name as the grades give it.
    pub name: String,
    /// What it logged.
    pub logged: Trace,
    /// The rows skipped as malformed (with `skip_malformed`).
    pub skipped: Vec<softsmart_data::SkippedLine>,
}

/// Reads each of the rig's logs at `paths` (`softsmart_data::read_any_trace`: tick logs, CSV or MCAP, or traces) of
/// runs of trial `trial` of `ls`, which must have it.
pub fn read_rig_logs(
    paths: &[std::path::PathBuf],
    ls: &LoadedScenario,
    trial: u32,
    skip_malformed: bool,
) -> Result<Vec<RigLog>, SimError> {
    if trial >= ls.scenario.trials {
        return Err(SimError::InvalidParameter {
            field: "trial".into(),
            value: trial.into(),
            expected: "one of the scenario's trials (0 to trials - 1)",
        });
    }
    paths
        .iter()
        .map(|p| {
            let (logged, skipped) = softsmart_data::read_any_trace(p, skip_malformed)?;
            Ok(RigLog { file: p.clone(), name: p.display().to_string(), logged, skipped })
        })
        .collect()
}

/// A lab's rig runs: the scenarios they ran and, per log, which scenario and trial (`validate-sim --scenario S
/// LOG...`, or a runs file of several scenarios, [`RigRuns::read`]).
#[derive(Debug, Clone)]
pub struct RigRuns {
    /// The scenarios, each loaded once.
    pub scenarios: Vec<LoadedScenario>,
    /// The logs: (index into `scenarios`, trial, the log).
    pub logs: Vec<(usize, u32, RigLog)>,
}

/// One run of a runs file.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RunEntry {
    /// The scenario the rig ran (relative to the runs file).
    scenario: std::path::PathBuf,
    /// Its log (relative to the runs file).
    log: std::path::PathBuf,
    /// Its trial (noise seed) [default: 0].
    #[serde(default)]
    trial: u32,
}

/// A runs file: `[[run]]` tables of `scenario`, `log` and `trial`.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RunsFile {
    run: Vec<RunEntry>,
}

impl RigRuns {
    /// The rig's logs at `paths` of trial `trial` of the scenario at `scenario`, on `plant` if given
    /// ([`LoadedScenario::set_plant`]).
    pub fn of_scenario(
        scenario: &std::path::Path,
        paths: &[std::path::PathBuf],
        trial: u32,
        plant: Option<&PlantParams>,
        skip_malformed: bool,
    ) -> Result<Self, SimError> {
        let mut ls = LoadedScenario::load(scenario)?;
        if let Some(p) = plant {
            ls.set_plant(p);
        }
        let logs = read_rig_logs(paths, &ls, trial, skip_malformed)?.into_iter().map(|l| (0, trial, l)).collect();
        Ok(Self { scenarios: vec![ls], logs })
    }

    /// The runs of a runs file (TOML, unknown fields refused): `[[run]]` tables of `scenario` and `log` (paths
    /// relative to the file) and `trial` (default 0), so that one fit or one table takes runs of several
    /// scenarios. With `plant`, every scenario runs on it ([`LoadedScenario::set_plant`]).
    pub fn read(path: &std::path::Path, plant: Option<&PlantParams>, skip_malformed: bool) -> Result<Self, SimError> {
        let file = path.display().to_string();
        let err = |message: String| SimError::Scenario { file: file.clone(), message };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let runs: RunsFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        if runs.run.is_empty() {
            return Err(err("no [[run]]: expected one per log, its scenario, log and trial".into()));
        }
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        let mut out = Self { scenarios: Vec::new(), logs: Vec::new() };
        let mut files: Vec<std::path::PathBuf> = Vec::new();
        for (n, r) in runs.run.iter().enumerate() {
            // An error of a run's own files names them; one of the run itself (its trial) names the run.
            let in_run = |e: SimError| match e {
                SimError::InvalidParameter { .. } => err(format!("[[run]] {}: {e}", n + 1)),
                e => e,
            };
            let s = dir.join(&r.scenario);
            let i = match files.iter().position(|f| *f == s) {
                Some(i) => i,
                None => {
                    let mut ls = LoadedScenario::load(&s)?;
                    if let Some(p) = plant {
                        ls.set_plant(p);
                    }
                    files.push(s);
                    out.scenarios.push(ls);
                    files.len() - 1
                }
            };
            let log = read_rig_logs(&[dir.join(&r.log)], &out.scenarios[i], r.trial, skip_malformed)
                .map_err(in_run)?
                .remove(0);
            out.logs.push((i, r.trial, log));
        }
        Ok(out)
    }

    /// The runs simulated with the settings file `settings` over every scenario's `[settings]`, if given, as the rig
    /// read it (`rig … --settings`, a study's `settings.toml`; [`crate::scenario::load_settings_over`]).
    pub fn with_settings(mut self, settings: Option<&std::path::Path>) -> Result<Self, SimError> {
        if let Some(path) = settings {
            for ls in &mut self.scenarios {
                ls.scenario.settings = crate::scenario::load_settings_over(&ls.scenario.settings, path)?;
            }
        }
        Ok(self)
    }

    /// The rows skipped as malformed, over every log.
    pub fn skipped(&self) -> impl Iterator<Item = &softsmart_data::SkippedLine> {
        self.logs.iter().flat_map(|l| &l.2.skipped)
    }

    /// Each log graded against its simulation ([`compare_with_scenario`]).
    pub fn compare(self) -> Result<Vec<RigRun>, SimError> {
        let scenarios = self.scenarios;
        self.logs
            .into_iter()
            .map(|(i, trial, l)| {
                let (comparison, sim) = compare_with_scenario(&l.name, &l.logged, &scenarios[i], trial)?;
                Ok(RigRun { file: l.file, logged: l.logged, comparison, sim, skipped: l.skipped })
            })
            .collect()
    }
}

/// Each authors' log (read from the path beside it) graded as it was run ([`compare`]) with `authors`' settings.
pub fn compare_authors_logs(
    logs: &[(std::path::PathBuf, AuthorsLog)],
    authors: &AuthorsControllers,
    plant: &PlantParams,
) -> Result<Vec<RigRun>, SimError> {
    logs.iter()
        .map(|(file, log)| {
            let (comparison, sim) = compare(log, &|k| authors.for_kind(k), plant)?;
            let logged = log.to_trace().expect("compared, so closed loop");
            Ok(RigRun { file: file.clone(), logged, comparison, sim, skipped: log.skipped.clone() })
        })
        .collect()
}

/// Comparisons as a text table.
pub fn text_table(results: &[Comparison]) -> String {
    use std::fmt::Write;
    let mut s = format!(
        "{:<44} {:>9} {:>10} {:>10} {:>8} {:>8} {:>9} {:>9}\n",
        "log", "controller", "theta rms", "pm1 rms", "MPO log", "MPO sim", "det log", "det sim"
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for c in results {
        let name = softsmart_data::metrics::tail(&c.file, 44);
        let (a, b, d, e) = (f(c.mpo_log_rad), f(c.mpo_sim_rad), f(c.detection_log_s), f(c.detection_sim_s));
        let _ = writeln!(
            s,
            "{name:<44} {:>9} {:>10.4} {:>10.2} {a:>8} {b:>8} {d:>9} {e:>9}",
            c.controller, c.theta_rms_rad, c.pm1_rms_psi
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compiled_settings_parse_and_ndob_steps_once() {
        let a = AuthorsControllers::compiled();
        assert_eq!(a.for_kind(ControllerKind::SmcNdob).observer.updates_in_tracking, 1);
        assert_eq!(a.for_kind(ControllerKind::Smart), a.smart);
    }
}
