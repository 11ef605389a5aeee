#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod figures;
pub mod findings;
pub mod runs;
pub mod summary;
pub mod window;

pub use figures::{FIGURES, FigureSpec};
pub use findings::{Check, FINDINGS, Finding, Relation, Side, Trend, checks, trends};
pub use runs::{RunRecord, metric_value};
pub use summary::{AuthorsTable, authors_table, summary_md};
pub use window::{CrushWindow, crush_window};

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use softsmart_sim::segment_run::{LoadedSegmentScenario, SegmentTrial, load_if_segment, run_segment_trial};
use softsmart_sim::{LoadedScenario, RunOptions, SimError, TrialResult, run_trial};

/// The report crate's one error type.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The scenarios folder cannot be listed or holds no scenario.
    #[error("{dir}: {message}")]
    Scenarios {
        /// The folder.
        dir: String,
        /// What is wrong.
        message: String,
    },
    /// A scenario failed to load or run.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A trace with its legend label.
pub type Labelled<'a> = (String, &'a softsmart_data::Trace);

/// Everything `softsmart reproduce` computes.
pub struct Reproduction {
    /// The scenarios, in file order.
    pub scenarios: Vec<LoadedScenario>,
    /// Every trial of every scenario: (scenario index, result).
    pub results: Vec<(usize, TrialResult)>,
    /// One record per run, including the crush-window runs.
    pub runs: Vec<RunRecord>,
    /// The paper's findings as comparisons of run means.
    pub trends: Vec<Trend>,
    /// The findings that are not comparisons (every trial must satisfy a rule).
    pub checks: Vec<Check>,
    /// SMC's and SMART's peak force on the grape over a range of stiffnesses, crushing off.
    pub window: Vec<CrushWindow>,
    /// The authors' logs by the same metric rules, when their folder is present.
    pub authors: Result<AuthorsTable, String>,
    /// Wall time of the simulation (s).
    pub seconds: f64,
    /// Beyond the paper: the 2-DOF scenarios (`dof = 2`) and their trials, in file order, closed loop.
    pub segment: Vec<(LoadedSegmentScenario, Vec<SegmentTrial>)>,
    /// The 2-DOF open-loop scenarios (the identification excitation), not run: they are no control experiment;
    /// `softsmart identify --dof 2` fits their traces.
    pub segment_excitations: Vec<String>,
}

impl Reproduction {
    /// The 2-DOF scenarios for `summary.json`: `{file, controller, trials: [metrics]}` each.
    pub fn segment_json(&self) -> serde_json::Value {
        let one = |(l, t): &(LoadedSegmentScenario, Vec<SegmentTrial>)| {
            let trials: Vec<_> = t.iter().map(|t| t.metrics).collect();
            serde_json::json!({ "file": l.file, "controller": l.scenario.controller.name(), "trials": trials })
        };
        serde_json::Value::Array(self.segment.iter().map(one).collect())
    }

    /// `summary.json`: the runs, the findings, the crush window, the authors' table (or why it is missing), the
    /// simulation's wall time and the 2-DOF scenarios.
    pub fn summary_json(&self) -> serde_json::Value {
        let authors = match &self.authors {
            Ok(t) => serde_json::to_value(t).unwrap_or_default(),
            Err(e) => serde_json::json!({ "error": e }),
        };
        serde_json::json!({
            "runs": self.runs, "trends": self.trends, "checks": self.checks, "crush_window": self.window,
            "authors_logs": authors, "simulation_seconds": self.seconds, "segment": self.segment_json(),
        })
    }

    /// The line `softsmart reproduce` prints: runs, scenarios, time and how many findings hold.
    pub fn summary_line(&self, out: &Path) -> String {
        let held = self.trends.iter().filter(|t| t.holds).count() + self.checks.iter().filter(|c| c.holds).count();
        let (runs, scenarios, all) = (self.runs.len(), self.scenarios.len(), self.trends.len() + self.checks.len());
        format!(
            "{runs} runs of {scenarios} scenarios in {:.2} s; {held}/{all} findings hold; summary in {}",
            self.seconds,
            out.display()
        )
    }

    /// What `spec` draws: each part's trial 0 (legend label, trace) that was run, and for a SMART figure the
    /// switching thresholds (tracking → compliance, compliance → recovery; N·m) of its first part's settings.
    pub fn figure_runs(&self, spec: &FigureSpec) -> (Vec<Labelled<'_>>, Option<(f64, f64)>) {
        let find = |exp: &str, ctl: &str| {
            self.results.iter().find(|(i, t)| {
                let s = &self.scenarios[*i].scenario;
                t.trial == 0 && s.experiment == exp && s.controller.name() == ctl
            })
        };
        let runs =
            spec.parts.iter().filter_map(|(e, c, l)| find(e, c).map(|(_, t)| (l.to_string(), &t.trace))).collect();
        let thresholds = spec.parts.first().filter(|p| p.1 == "smart").and_then(|p| find(p.0, p.1)).map(|(i, _)| {
            let s = self.scenarios[*i].scenario.settings.switching;
            (s.tracking_to_compliance_tau, s.compliance_to_recovery_tau)
        });
        (runs, thresholds)
    }

    /// Trial 0's path in the (θx, θy) plane (rad) of each 2-DOF scenario, labelled by its file name.
    pub fn segment_paths(&self) -> Vec<(String, Vec<(f64, f64)>)> {
        let name = |l: &LoadedSegmentScenario| l.file.rsplit('/').next().unwrap_or("").to_string();
        let path = |t: &SegmentTrial| t.rows.iter().map(|x| (x.theta_x, x.theta_y)).collect();
        self.segment.iter().filter_map(|(l, t)| t.first().map(|t| (name(l), path(t)))).collect()
    }
}

/// The scenario of (`experiment`, `controller`) among `scenarios`.
pub fn find_scenario<'a>(
    scenarios: &'a [LoadedScenario],
    experiment: &str,
    controller: &str,
) -> Option<&'a LoadedScenario> {
    scenarios.iter().find(|l| l.scenario.experiment == experiment && l.scenario.controller.name() == controller)
}

/// The scenarios folder: `given`, else `./scenarios`, else the repository's; an error saying so if none is there.
pub fn scenario_dir(given: Option<&Path>) -> Result<PathBuf, ReportError> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    match given {
        Some(d) => Ok(d.to_path_buf()),
        None => [PathBuf::from("scenarios"), repo].into_iter().find(|d| d.is_dir()).ok_or(ReportError::Scenarios {
            dir: "scenarios".into(),
            message: "no scenarios folder: run from the repository root or pass --scenarios DIR".into(),
        }),
    }
}

/// The scenario files of a folder, sorted.
pub fn scenario_files(dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let err = |message: String| ReportError::Scenarios { dir: dir.display().to_string(), message };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| err(format!("cannot list scenarios: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(err("no scenario files (*.toml)".into()));
    }
    Ok(files)
}

/// Runs every trial of every scenario in `dir` (in parallel), the crush window, and the findings; `data` is the
/// folder of the authors' logs (their table is reported beside ours when it is there); `tick` is called once
/// per finished run.
pub fn reproduce(dir: &Path, data: &Path, tick: &(dyn Fn() + Sync)) -> Result<Reproduction, ReportError> {
    let (mut scenarios, mut segment, mut segment_excitations) = (Vec::new(), Vec::new(), Vec::new());
    for f in scenario_files(dir)? {
        match load_if_segment(&f)? {
            Some(s) if s.scenario.controller == softsmart_sim::Drive::OpenLoop => segment_excitations.push(s.file),
            Some(s) => segment.push(s),
            None => scenarios.push(LoadedScenario::load(&f)?),
        }
    }
    let segment = segment
        .into_par_iter()
        .map(|l| {
            let trials = (0..l.scenario.trials).map(|t| run_segment_trial(&l, t)).collect::<Result<Vec<_>, _>>();
            tick();
            trials.map(|t| (l, t))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let jobs: Vec<(usize, u32)> =
        scenarios.iter().enumerate().flat_map(|(i, l)| (0..l.scenario.trials).map(move |t| (i, t))).collect();
    let started = std::time::Instant::now();
    let results: Vec<(usize, TrialResult)> = jobs
        .par_iter()
        .map(|&(i, t)| {
            let r = run_trial(&scenarios[i], t, &RunOptions::default());
            tick();
            r.map(|r| (i, r))
        })
        .collect::<Result<_, _>>()?;
    let mut runs: Vec<RunRecord> = results.iter().map(|(i, r)| RunRecord::new(&scenarios[*i], r)).collect();
    let (window, window_runs) = crush_window(&scenarios)?;
    runs.extend(window_runs);
    let seconds = started.elapsed().as_secs_f64();
    let mut trends = trends(&runs);
    trends.extend(window::trend(&scenarios, &window, &runs));
    let checks = checks(&runs);
    let authors = authors_table(data);
    Ok(Reproduction {
        scenarios,
        results,
        runs,
        trends,
        checks,
        window,
        authors,
        seconds,
        segment,
        segment_excitations,
    })
}
