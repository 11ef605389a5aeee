//! The paper's findings (SPEC §8) as data: each trend compares the means of one metric over the runs of two
//! scenario files, so anyone can recompute it from `summary.json`'s runs; the checks are the findings that are
//! rules over every trial rather than comparisons.

use serde::Serialize;

use crate::runs::{RunRecord, file_mean, file_of};

/// `<` or `>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// left < right.
    Less,
    /// left > right.
    Greater,
}

impl Relation {
    /// As written in summary.json.
    pub fn symbol(self) -> &'static str {
        match self {
            Relation::Less => "<",
            Relation::Greater => ">",
        }
    }

    fn holds(self, l: f64, r: f64) -> bool {
        match self {
            Relation::Less => l < r,
            Relation::Greater => l > r,
        }
    }
}

impl Serialize for Relation {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.symbol())
    }
}

/// One side of a finding: the runs of an experiment and controller, and a metric (its `metrics.json` key).
#[derive(Debug, Clone, Copy)]
pub struct Operand {
    /// Experiment name.
    pub experiment: &'static str,
    /// Controller name.
    pub controller: &'static str,
    /// Metric key.
    pub metric: &'static str,
}

/// A finding of the paper: `left relation right`.
#[derive(Debug, Clone, Copy)]
pub struct Finding {
    /// What it says, naming exactly what is compared.
    pub name: &'static str,
    /// Left side.
    pub left: Operand,
    /// Relation.
    pub relation: Relation,
    /// Right side.
    pub right: Operand,
}

const fn op(experiment: &'static str, controller: &'static str, metric: &'static str) -> Operand {
    Operand { experiment, controller, metric }
}

const fn less(name: &'static str, left: Operand, right: Operand) -> Finding {
    Finding { name, left, relation: Relation::Less, right }
}

/// The comparisons of SPEC §8 (the paper's Figs. 6–12).
pub const FINDINGS: &[Finding] = &[
    less("stiff obstacle: SMART's NCAP is below SMC's", op("stiff", "smart", "ncap"), op("stiff", "smc", "ncap")),
    less(
        "stiff obstacle: SMART's release overshoot (MPO) is below SMC's",
        op("stiff", "smart", "mpo_rad"),
        op("stiff", "smc", "mpo_rad"),
    ),
    less(
        "k_sf: k_sf = 100 detects the contact sooner than k_sf = 10 (detection latency)",
        op("sweep-k_sf-100", "smart", "detection_latency_s"),
        op("sweep-k_sf-10", "smart", "detection_latency_s"),
    ),
    less(
        "k_sf: k_sf = 10 varies the pressure less than k_sf = 100 (pressure total variation)",
        op("sweep-k_sf-10", "smart", "pressure_total_variation_mpa"),
        op("sweep-k_sf-100", "smart", "pressure_total_variation_mpa"),
    ),
    less(
        "k_w: k_w = 20 detects the contact sooner than k_w = 1 (detection latency)",
        op("sweep-k_w-20", "smart", "detection_latency_s"),
        op("sweep-k_w-1", "smart", "detection_latency_s"),
    ),
    less(
        "k_w: k_w = 1 varies the pressure less than k_w = 20 (pressure total variation)",
        op("sweep-k_w-1", "smart", "pressure_total_variation_mpa"),
        op("sweep-k_w-20", "smart", "pressure_total_variation_mpa"),
    ),
    less(
        "k_w: k_w = 20 tracks better before the contact than k_w = 1 (tracking RMSE)",
        op("sweep-k_w-20", "smart", "rmse_rad"),
        op("sweep-k_w-1", "smart", "rmse_rad"),
    ),
    less(
        "eta: eta = 10 tracks better than eta = 0.1 (tracking RMSE)",
        op("sweep-eta-10", "smart", "rmse_rad"),
        op("sweep-eta-0.1", "smart", "rmse_rad"),
    ),
    less(
        "eta, the paper's observer (eq. 13): eta = 10 varies the pressure less than eta = 100 (pressure total variation only)",
        op("sweep-eta-eq13-10", "smart", "pressure_total_variation_mpa"),
        op("sweep-eta-eq13-100", "smart", "pressure_total_variation_mpa"),
    ),
    less(
        "eta, the paper's observer (eq. 13): eta = 10 makes fewer false detections than eta = 100 (false detections)",
        op("sweep-eta-eq13-10", "smart", "false_detections"),
        op("sweep-eta-eq13-100", "smart", "false_detections"),
    ),
    less(
        "lambda: lambda = 10 tracks better than lambda = 0.1 (tracking RMSE)",
        op("sweep-lambda-10", "smart", "rmse_rad"),
        op("sweep-lambda-0.1", "smart", "rmse_rad"),
    ),
    less(
        "lambda: lambda = 10 varies the pressure less than lambda = 100 (pressure total variation)",
        op("sweep-lambda-10", "smart", "pressure_total_variation_mpa"),
        op("sweep-lambda-100", "smart", "pressure_total_variation_mpa"),
    ),
];

/// One side of a trend as summary.json holds it: the scenario file, the metric, its mean over the file's runs.
#[derive(Debug, Clone, Serialize)]
pub struct Side {
    /// Scenario file, as in `runs[].file`.
    pub file: String,
    /// Metric key.
    pub metric: String,
    /// Mean of the metric over the file's runs that have it.
    pub value: f64,
}

/// A finding and whether our runs show it.
#[derive(Debug, Clone, Serialize)]
pub struct Trend {
    /// What is compared.
    pub name: String,
    /// Whether `left.value relation right.value`.
    pub holds: bool,
    /// `<` or `>`.
    pub relation: Relation,
    /// Left side.
    pub left: Side,
    /// Right side.
    pub right: Side,
}

fn side(runs: &[RunRecord], o: &Operand) -> Option<Side> {
    let file = file_of(runs, o.experiment, o.controller)?;
    let (value, _) = file_mean(runs, &file, o.metric)?;
    Some(Side { file, metric: o.metric.into(), value })
}

/// A trend between two sides already resolved.
pub fn trend(name: String, left: Side, relation: Relation, right: Side) -> Trend {
    Trend { name, holds: relation.holds(left.value, right.value), relation, left, right }
}

/// The findings whose runs are present (a folder without a sweep has no trend for it).
pub fn trends(runs: &[RunRecord]) -> Vec<Trend> {
    FINDINGS
        .iter()
        .filter_map(|f| Some(trend(f.name.into(), side(runs, &f.left)?, f.relation, side(runs, &f.right)?)))
        .collect()
}

/// A finding that every trial of a file must satisfy.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What it says.
    pub name: String,
    /// Whether every run satisfies it (and there are runs).
    pub holds: bool,
    /// Scenario file.
    pub file: String,
    /// The rule, in words.
    pub rule: String,
    /// Per run, the value the rule reads.
    pub values: Vec<f64>,
}

fn check(
    runs: &[RunRecord],
    experiment: &str,
    name: &str,
    rule: &str,
    value: impl Fn(&RunRecord) -> (f64, bool),
) -> Option<Check> {
    let file = file_of(runs, experiment, "smart")?;
    let v: Vec<(f64, bool)> = runs.iter().filter(|r| r.file == file).map(value).collect();
    Some(Check {
        name: name.into(),
        holds: !v.is_empty() && v.iter().all(|x| x.1),
        file,
        rule: rule.into(),
        values: v.iter().map(|x| x.0).collect(),
    })
}

/// The rules over every trial: SMART never detects without an obstacle; it detects the stiff obstacle and is
/// back in tracking at the end.
pub fn checks(runs: &[RunRecord]) -> Vec<Check> {
    [
        check(runs, "free", "no obstacle: SMART makes no false detection", "false_detections == 0 in every run", |r| {
            (f64::from(r.metrics.false_detections), r.metrics.false_detections == 0)
        }),
        check(
            runs,
            "stiff",
            "stiff obstacle: SMART detects it and ends in tracking",
            "entered compliance and final mode 0 (tracking) in every run; value = final mode",
            |r| (f64::from(r.final_mode), r.entered_compliance && r.final_mode == 0),
        ),
    ]
    .into_iter()
    .flatten()
    .collect()
}
