//! One record per simulated run, as `summary.json` holds it.

use serde::Serialize;
use softsmart_data::Metrics;
use softsmart_sim::{LoadedScenario, TrialResult};

/// One run in summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// Experiment name (`free`, `stiff`, `grape`, `sweep-k_sf-10`, `crush-window-60000`, …).
    pub scenario: String,
    /// `smc`, `smc-ndob`, `smart` or `open-loop`.
    pub controller: &'static str,
    /// Trial number.
    pub trial: u32,
    /// Its noise seed.
    pub seed: u64,
    /// Scenario file (with the variation applied after `#`, for runs that vary a file).
    pub file: String,
    /// Mode at the end of the run.
    pub final_mode: u8,
    /// Whether the run ever entered compliance.
    pub entered_compliance: bool,
    /// The metrics.
    pub metrics: Metrics,
}

impl RunRecord {
    /// The record of a trial of a scenario.
    pub fn new(l: &LoadedScenario, r: &TrialResult) -> Self {
        Self {
            scenario: l.scenario.experiment.clone(),
            controller: l.scenario.controller.name(),
            trial: r.trial,
            seed: r.seed,
            file: l.file.display().to_string(),
            final_mode: r.trace.rows.last().map_or(0, |x| x.mode),
            entered_compliance: r.trace.rows.iter().any(|x| x.mode == 1),
            metrics: r.metrics,
        }
    }
}

/// The metric called `name` (its key in `metrics.json`) as a number: booleans as 0/1, `None` when it does not
/// apply or there is no such metric.
pub fn metric_value(m: &Metrics, name: &str) -> Option<f64> {
    let v = serde_json::to_value(m).ok()?;
    match v.get(name)? {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// Mean of `metric` over the runs of `file` that have it, and how many runs that is.
pub fn file_mean(runs: &[RunRecord], file: &str, metric: &str) -> Option<(f64, usize)> {
    let v: Vec<f64> = runs.iter().filter(|r| r.file == file).filter_map(|r| metric_value(&r.metrics, metric)).collect();
    (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64, v.len()))
}

/// The scenario file of the runs of (`experiment`, `controller`).
pub fn file_of(runs: &[RunRecord], experiment: &str, controller: &str) -> Option<String> {
    runs.iter().find(|r| r.scenario == experiment && r.controller == controller).map(|r| r.file.clone())
}
