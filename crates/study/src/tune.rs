//! Tuning SMART without derivatives (argmin's Nelder–Mead): k_sf, k_w, η, λ and its detector's threshold (Δ_th1
//! for the paper's rule, `threshold` for `change` and `cusum`, `hold` for `stall`), in log space, to minimise,
//! over the training trials of a study,
//!
//! J = p90(latency, an undetected contact counting [`MISSED_S`]) + p90(peak contact force until detection, N)
//!     + [`FALSE_COST`] · (max(false detections, F̂) + obstacles never reached + contacts not back in tracking),
//!
//! seconds and newtons weighted one to one, a false detection costing as much as 10 s of latency. F̂ is the number of
//! false detections the training trials cannot exclude at the threshold: the exponential tail of their free-motion
//! peaks, its scale at its upper 95 % bound ([`crate::tail::expected_false_upper`]). Without it a threshold just above
//! the largest of the training trials' peaks scores no false detection, and the tuner goes there: on the trials of
//! another seed, or of a longer study, some peak is higher (README, Tuning). A trial with an
//! obstacle in the path that the arm never reaches failed its task: it counts as an undetected contact and costs
//! as much as a false detection (without this, gains too low to follow θ_d score J = 0, no contact and so nothing
//! to detect late; counted as a missed contact only, they would still score below settings that reach the
//! obstacle and miss it, by that contact's force). A contact trial that SMART, switching, does not end in tracking
//! (the obstacle gone, θ_d back at rest) failed its release and costs as much: the sweep cannot see the release, and
//! without this term a tuning that detects sooner could leave the arm compliant after the obstacle is gone. The
//! tuned and
//! the given settings are then compared on trials drawn from another seed, not used for tuning.

use argmin::core::{CostFunction, Error, Executor, State};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::Serialize;
use softsmart_control::Settings;
use softsmart_control::detector::DetectorState;

use crate::{StudyError, StudySpec, Sweep, Tally, run_trial_with, spread, unreached};

/// The latency an undetected contact counts for (s).
pub const MISSED_S: f64 = 30.0;
/// What one false detection costs in J.
pub const FALSE_COST: f64 = 10.0;

/// The tuned quantities, in order; the last is the detector's threshold (see the module docs).
pub const NAMES: [&str; 5] = ["law.k_sf", "observer.k_w", "law.eta", "law.lambda", "switching.detector threshold"];

fn get(s: &Settings) -> [f64; 5] {
    let th = DetectorState::threshold(&s.switching.detector, s.switching.tracking_to_compliance_tau);
    [s.law.k_sf, s.observer.k_w, s.law.eta, s.law.lambda, th]
}

fn set(s: &Settings, x: &[f64]) -> Settings {
    let mut t = *s;
    t.law.k_sf = x[0].exp();
    t.observer.k_w = x[1].exp();
    t.law.eta = x[2].exp();
    t.law.lambda = x[3].exp();
    crate::chosen::with_detector(&t, t.switching.detector, x[4].exp())
}

/// How a setting did on a set of trials (its detector at its threshold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// J.
    pub objective: f64,
    /// Contacts.
    pub contact_trials: u32,
    /// Trials with an obstacle in the path that the arm never reached (each counted as an undetected contact).
    pub unreached: u32,
    /// Contact trials that SMART, switching, did not end in tracking.
    pub not_back_in_tracking: u32,
    /// Detected.
    pub detected: u32,
    /// False detections.
    pub false_detections: u32,
    /// Latency p50, p90 over the detected (s).
    pub latency_s: (f64, f64),
    /// The p90's distribution-free 95 % interval (s; [`crate::QuantileIntervals`]): whether two settings' p90s differ
    /// by more than their trials can tell.
    pub latency_p90_interval95_s: (Option<f64>, Option<f64>),
    /// Peak force p90 (N).
    pub peak_force_p90_n: f64,
    /// The false detections expected at the threshold from the tail of the free-motion peaks
    /// ([`crate::tail::expected_false`]), and what they cannot exclude (the tail's scale at its upper 95 % bound:
    /// [`crate::tail::expected_false_upper`], the F̂ of J); each at least the count.
    pub expected_false: (f64, f64),
}

/// Scores `settings` on trials `0..trials` of a study like `base` from `seed`.
pub fn score(base: &StudySpec, settings: &Settings, seed: u64, trials: u32) -> Result<Score, StudyError> {
    let spec = StudySpec { trials, seed, settings: Settings { model: base.model, ..*settings }, ..base.clone() };
    spec.validate()?;
    let detector = settings.switching.detector;
    let th = DetectorState::threshold(&detector, settings.switching.tracking_to_compliance_tau);
    let sweep = vec![Sweep { name: "tuned", detector, thresholds: vec![th], unit: "" }];
    let recs: Vec<_> =
        (0..trials).into_par_iter().map(|i| run_trial_with(&spec, i, sweep.clone())).collect::<Result<_, _>>()?;
    let t = Tally::of(&recs, 0, 0);
    let unreached = unreached(&spec, &recs);
    let not_back = recs.iter().filter(|r| !r.free && !r.smart.back_in_tracking).count() as u32;
    let missed = (t.contact - t.detected + unreached) as usize;
    let all_lat = spread(t.latency_s.iter().copied().chain(std::iter::repeat_n(MISSED_S, missed)).collect());
    let ((lat, intervals), peak) = (crate::spread_and_intervals(t.latency_s), spread(t.peak_force_n));
    let latency_p90_interval95_s = intervals.p90;
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let peaks = crate::free_peaks(&recs, 0);
    let expected_false = (peaks.expected(th), peaks.expected_upper(th, crate::bounds::CONFIDENCE));
    let objective = nan(all_lat.p90).max(0.0)
        + nan(peak.p90).max(0.0)
        + FALSE_COST * (f64::from(t.false_).max(expected_false.1) + f64::from(unreached + not_back));
    Ok(Score {
        objective: if objective.is_finite() { objective } else { f64::MAX },
        contact_trials: t.contact,
        unreached,
        not_back_in_tracking: not_back,
        detected: t.detected,
        false_detections: t.false_,
        latency_s: (nan(lat.p50), nan(lat.p90)),
        latency_p90_interval95_s,
        peak_force_p90_n: nan(peak.p90),
        expected_false,
    })
}

struct Problem<'a> {
    base: &'a StudySpec,
    seed: u64,
    trials: u32,
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
        // Invalid settings (a gain out of range) cost the most rather than stopping the search.
        Ok(score(self.base, &set(&self.base.settings, x), self.seed, self.trials).map_or(f64::MAX, |s| s.objective))
    }
}

/// A tuning's result.
#[derive(Debug, Clone, Serialize)]
pub struct Tuning {
    /// The tuned settings.
    #[serde(skip)]
    pub settings: Settings,
    /// (name, given, tuned) of each tuned quantity.
    pub values: Vec<(&'static str, f64, f64)>,
    /// Cost evaluations.
    pub evaluations: u64,
    /// The given settings on the held-out trials.
    pub given_held_out: Score,
    /// The tuned settings on the held-out trials.
    pub tuned_held_out: Score,
}

impl Tuning {
    /// The tuned settings as a file: a comment line with the command that made them (`options` as
    /// [`crate::StudyFiles::options`] gives them) and this tuning as JSON, then the settings (TOML).
    pub fn settings_file(&self, trials: u32, seed: u64, iterations: u64, options: &str) -> Result<String, StudyError> {
        let failed = |value: String| StudyError::Setting { field: "tune", value, expected: "a tuning that serialises" };
        let json = serde_json::to_string(self).map_err(|e| failed(e.to_string()))?;
        let body = toml::to_string(&self.settings).map_err(|e| failed(e.to_string()))?;
        Ok(format!(
            "# Tuned by `softsmart tune --trials {trials} --seed {seed} --iterations {iterations}{options}`: {json}\n{body}"
        ))
    }
}

/// Tunes `base.settings` on `trials` training trials from `base.seed` for `iterations` Nelder–Mead iterations,
/// and scores both on as many trials from `base.seed + 1_000_003`.
pub fn tune(base: &StudySpec, trials: u32, iterations: u64) -> Result<Tuning, StudyError> {
    if iterations == 0 {
        return Err(StudyError::Setting {
            field: "iterations",
            value: iterations.to_string(),
            expected: "at least 1 Nelder–Mead iteration",
        });
    }
    let x0: Vec<f64> = get(&base.settings).iter().map(|v| v.ln()).collect();
    // The initial simplex: the given point and one step of ln 2 along each axis.
    let mut simplex = vec![x0.clone()];
    for k in 0..x0.len() {
        let mut x = x0.clone();
        x[k] += std::f64::consts::LN_2;
        simplex.push(x);
    }
    let problem = Problem { base, seed: base.seed, trials };
    let solver = NelderMead::new(simplex);
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(iterations))
        .run()
        .map_err(|e| StudyError::Setting { field: "tune", value: e.to_string(), expected: "a search that runs" })?;
    let best = res.state().get_best_param().cloned().unwrap_or(x0);
    let tuned = set(&base.settings, &best);
    let held = base.seed.wrapping_add(1_000_003);
    let given_held_out = score(base, &base.settings, held, trials)?;
    let tuned_held_out = score(base, &tuned, held, trials)?;
    let values = NAMES.iter().zip(get(&base.settings)).zip(get(&tuned)).map(|((n, a), b)| (*n, a, b)).collect();
    Ok(Tuning {
        settings: tuned,
        values,
        evaluations: res.state().get_func_counts().values().sum(),
        given_held_out,
        tuned_held_out,
    })
}
