//! The simulator's plant parameters from closed-loop logs (issue 12, item 3), instead of a grid search against the
//! check that grades them: the regulator's fill and vent time constants and transport delay, and the plant's
//! damping at speed (d_fast, v_knee; the identified d holds for slow motion only, SPEC §8).
//!
//! - The regulator: per log, the lag model fitted to commanded → measured chamber-1 pressure
//!   (`softsmart_sim::regulator_fit`); the plant takes the median over the logs.
//! - The damping at speed: Nelder–Mead (argmin) in (ln d_fast, ln v_knee), minimising the mean over the logs of
//!   the RMS of simulated − logged θ plus, for a log with a release, |MPO simulated − MPO logged| (both rad), each
//!   log simulated as it was run (`softsmart_sim::validation::compare`: the logged controller and reference, a
//!   plate where the arm stopped, removed at the logged release). The release is where the speed reaches several
//!   rad/s, so that is what the damping at speed is seen through; the RMS alone weighs its 0.1-s overshoot so
//!   little that the fit leaves the overshoot half the logged one.
//!
//! The excitation trials (`identify --class speed-damping`) cannot pin it: they move at under 0.3 rad/s, where
//! d(θ̇) is d (README: condition number 3·10⁴).
//!
//! Logs of both kinds are taken: every log fits the regulator (open-loop excitation trials too), the closed-loop
//! ones the damping at speed and the grading.
//!
//! Logs of two sources ([`FitLog`]): the authors' (SPEC §9), each simulated as it was run, and a lab's own rig logs of
//! a scenario's runs (`rig controller --scenario S.toml --mcap run.mcap`), each simulated as that scenario on the
//! candidate plant and graded as `validate-sim --scenario` grades it (the simulated θ as its capture measures it).
//!
//! [`k_fold`] grades the fit out of sample: the logs in `k` folds (log i in fold i mod k, in the order given), each
//! fold simulated with the plant fitted on the others, beside the in-sample figures of the plant fitted on all.

use argmin::core::{CostFunction, Error, Executor, State};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::Serialize;
use softsmart_data::{AuthorsLog, Trace};
use softsmart_sim::regulator_fit::{PressureRecord, RegulatorFit, fit_record};
use softsmart_sim::validation::{
    AuthorsControllers, Comparison, RigLog, RigRuns, compare, compare_with_scenario, logged_controller,
};
use softsmart_sim::{LoadedScenario, PlantParams, Regulator, SimError};

use crate::IdentError;

/// Nelder–Mead iterations of the damping fit: the cost changes by under 10⁻⁴ rad past 40 on the shared logs.
pub const ITERATIONS: u64 = 40;

/// A plant fitted to logs.
#[derive(Debug, Clone, Serialize)]
pub struct PlantFit {
    /// The plant: `base` with the fitted regulator and damping at speed.
    #[serde(skip)]
    pub plant: PlantParams,
    /// Damping at speed d_fast (N·m·s/rad).
    pub fast_damping: f64,
    /// Its knee v_knee (rad/s).
    pub damping_knee: f64,
    /// Whether the logs resolve them.
    pub damping: DampingStatus,
    /// The cost's change (rad) at half and at twice the best d_fast found, its knee kept.
    pub damping_rise_rad: [f64; 2],
    /// The capture's θ noise (rad, the largest of the logs'): the least rise that counts.
    pub theta_noise_rad: f64,
    /// Fill, vent (s) and delay (s) of the regulator: the medians of the `regulators` that resolve it
    /// (`RegulatorFit::resolved`), or the base plant's if none does; the delay the base plant's also where none of
    /// them pins it ([`PlantFit::delay_pinned`]).
    pub regulator: [f64; 3],
    /// Per log, the regulator's own fit.
    pub regulators: Vec<RegulatorFit>,
    /// Whether a log that resolves the regulator also pins its delay (`RegulatorFit::delay_pinned`); if none
    /// does, the delay is the base plant's.
    pub delay_pinned: bool,
    /// The cost at the fitted plant ([`cost`], rad).
    pub cost_rad: f64,
    /// Cost evaluations.
    pub evaluations: u64,
}

/// Whether the closed-loop logs resolve the damping at speed (an outcome, not a failure).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DampingStatus {
    /// Halving and doubling the best d_fast found each move the cost by at least the capture's θ noise: the plant
    /// has the fitted d_fast and v_knee.
    Fitted,
    /// One of them does not (logs that never move fast, such as SMART holding a plate until it is removed): the
    /// search wanders where the cost is flat, so the plant keeps the base's d_fast and v_knee, and the cost is
    /// theirs.
    Unresolved,
}

/// One log the plant is fitted to and graded on.
#[derive(Debug, Clone, Copy)]
pub enum FitLog<'a> {
    /// An authors' log, simulated as it was run with the settings of the controller it shows
    /// ([`compare`]): open loop (an excitation trial), it fits the regulator only.
    Authors(&'a AuthorsLog, &'a AuthorsControllers),
    /// A lab's rig log (a tick log or a trace) of a run of trial `trial` of `scenario`, simulated as that scenario
    /// on the candidate plant ([`compare_with_scenario`]); of an open-loop scenario, it fits the regulator only.
    Rig {
        /// The log's file.
        file: &'a str,
        /// What it logged.
        logged: &'a Trace,
        /// The scenario the rig ran.
        scenario: &'a LoadedScenario,
        /// Its trial (noise seed).
        trial: u32,
    },
}

impl<'a> FitLog<'a> {
    /// The logs of a lab's rig runs, each with its scenario and trial.
    pub fn of_rig_runs(runs: &'a RigRuns) -> Vec<Self> {
        let rig = |(i, trial, l): &'a (usize, u32, RigLog)| FitLog::Rig {
            file: &l.name,
            logged: &l.logged,
            scenario: &runs.scenarios[*i],
            trial: *trial,
        };
        runs.logs.iter().map(rig).collect()
    }

    /// The θ noise of the capture it is simulated with (rad): the scenario's, or for an authors' log the default
    /// capture's (`validation::scenario_for_log`).
    pub fn theta_noise(&self) -> f64 {
        match self {
            FitLog::Authors(..) => softsmart_sim::capture::CaptureParams::default().theta_noise,
            FitLog::Rig { scenario, .. } => scenario.scenario.capture.theta_noise,
        }
    }

    /// Whether it is of a closed-loop run, so that it fits the damping at speed and is graded.
    pub fn closed_loop(&self) -> bool {
        match self {
            FitLog::Authors(l, _) => logged_controller(l).is_some(),
            FitLog::Rig { scenario, .. } => scenario.scenario.controller.controller().is_some(),
        }
    }

    /// The regulator's lag fitted to chamber 1's command and measured pressure (`fit-regulator`).
    pub fn regulator(&self, base: &Regulator) -> RegulatorFit {
        let record = match self {
            FitLog::Authors(l, _) => PressureRecord::of_log(l),
            FitLog::Rig { logged, .. } => PressureRecord::of_trace(logged),
        };
        fit_record(&record, base)
    }

    /// The log against its simulation on `plant`.
    pub fn simulate(&self, plant: &PlantParams) -> Result<Comparison, SimError> {
        match *self {
            FitLog::Authors(l, authors) => compare(l, &|k| authors.for_kind(k), plant).map(|(c, _)| c),
            FitLog::Rig { file, logged, scenario, trial } => {
                let mut ls = scenario.clone();
                ls.set_plant(plant);
                compare_with_scenario(file, logged, &ls, trial).map(|(c, _)| c)
            }
        }
    }
}

/// The median (`statrs`: the middle value, or the mean of the two middle ones).
fn median(v: Vec<f64>) -> f64 {
    use statrs::statistics::{Data, OrderStatistics};
    Data::new(v).median()
}

/// The fit's cost (rad) of `logs` simulated on `plant`: the mean over the logs of the θ RMS plus, where the log has
/// a release, |MPO simulated − MPO logged|. A log that cannot be simulated is an error.
pub fn cost(logs: &[FitLog], plant: &PlantParams) -> Result<f64, IdentError> {
    let r: Vec<f64> = logs
        .par_iter()
        .map(|l| {
            l.simulate(plant).map(|c| {
                let mpo = match (c.mpo_sim_rad, c.mpo_log_rad) {
                    (Some(a), Some(b)) => (a - b).abs(),
                    _ => 0.0,
                };
                c.theta_rms_rad + mpo
            })
        })
        .collect::<Result<_, _>>()
        .map_err(|e| IdentError::Simulation(e.to_string()))?;
    Ok(r.iter().sum::<f64>() / r.len().max(1) as f64)
}

struct Damping<'a> {
    logs: &'a [FitLog<'a>],
    base: PlantParams,
}

impl Damping<'_> {
    fn plant(&self, x: &[f64]) -> PlantParams {
        PlantParams { fast_damping: x[0].exp(), damping_knee: x[1].exp(), ..self.base }
    }
}

impl CostFunction for Damping<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, Error> {
        let p = self.plant(x);
        // An invalid plant (d_fast above d, a knee out of range) or a diverged run costs the most rather than
        // stopping the search.
        if p.validate().is_err() || p.fast_damping > p.model.identified.d {
            return Ok(f64::MAX);
        }
        Ok(cost(self.logs, &p).unwrap_or(f64::MAX))
    }
}

/// The plant's regulator from the logs' own fits: fill and vent the medians over the logs that resolve them, the
/// delay the median over those logs if one of them pins it; what no log resolves (pins) stays `base`'s.
pub fn regulator_of(fits: &[RegulatorFit], base: &Regulator) -> Regulator {
    let seen: Vec<&RegulatorFit> = fits.iter().filter(|r| r.resolved).collect();
    if seen.is_empty() {
        return *base;
    }
    let of = |v: fn(&RegulatorFit) -> f64| median(seen.iter().map(|r| v(r)).collect());
    Regulator {
        tau_fill: of(|r| r.tau_fill),
        tau_vent: of(|r| r.tau_vent),
        // The delay only where a log pins it: one that does not (10 ms either way within the sensing noise) fits
        // any delay along a flat valley, such as an excitation trial's 165 ms, so logs none of which pin it keep
        // the base's. Where some do, the median is over every resolving log (its robustness takes the others).
        delay: if delay_pinned(fits) { of(|r| r.delay) } else { base.delay },
        ..*base
    }
}

/// Whether a log that resolves the regulator also pins its delay.
fn delay_pinned(fits: &[RegulatorFit]) -> bool {
    fits.iter().any(|r| r.resolved && r.delay_pinned())
}

/// Fits the regulator of `base` to every log and its damping at speed to the closed-loop ones (at least one).
pub fn fit_plant(all: &[FitLog], base: &PlantParams) -> Result<PlantFit, IdentError> {
    if all.is_empty() {
        return Err(IdentError::NoTrials);
    }
    let regulators: Vec<RegulatorFit> = all.par_iter().map(|l| l.regulator(&base.regulator)).collect();
    let logs: Vec<FitLog> = all.iter().copied().filter(FitLog::closed_loop).collect();
    let logs = &logs[..];
    if logs.is_empty() {
        return Err(IdentError::NoClosedLoop { logs: all.len() });
    }
    let plant = PlantParams { regulator: regulator_of(&regulators, &base.regulator), ..*base };
    let problem = Damping { logs, base: plant };
    let x0 = vec![base.fast_damping.ln(), base.damping_knee.ln()];
    // The initial simplex: the base and a step of ln 2 along each axis.
    let simplex =
        vec![x0.clone(), vec![x0[0] + std::f64::consts::LN_2, x0[1]], vec![x0[0], x0[1] + std::f64::consts::LN_2]];
    let res = Executor::new(problem, NelderMead::new(simplex).with_sd_tolerance(1e-5).expect("a positive tolerance"))
        .configure(|s| s.max_iters(ITERATIONS))
        .run()
        .map_err(|e| IdentError::Simulation(e.to_string()))?;
    let best = res.state().get_best_param().cloned().unwrap_or_else(|| x0.clone());
    let problem = Damping { logs, base: plant };
    let mut evaluations: u64 = res.state().get_func_counts().values().sum();
    let mut cost_rad = res.state().get_best_cost();
    // Whether the logs see the damping at speed: the cost's change at half and at twice the fitted d_fast (its knee
    // kept), against the capture's θ noise. A fall (the search stopped short of the minimum) is seen as much as a
    // rise; a side the plant refuses (d_fast above d) is bounded, not flat.
    let noise_rad = logs.iter().map(FitLog::theta_noise).fold(0.0, f64::max);
    let rise = |f: f64| problem.cost(&vec![best[0] + f64::ln(f), best[1]]).unwrap_or(f64::MAX) - cost_rad;
    let damping_rise_rad = [rise(0.5), rise(2.0)];
    evaluations += 2;
    let (plant, damping) = if damping_rise_rad.iter().all(|r| r.abs() >= noise_rad) {
        (problem.plant(&best), DampingStatus::Fitted)
    } else {
        evaluations += 1;
        cost_rad = problem.cost(&x0).unwrap_or(f64::MAX);
        (problem.plant(&x0), DampingStatus::Unresolved)
    };
    Ok(PlantFit {
        plant,
        fast_damping: plant.fast_damping,
        damping_knee: plant.damping_knee,
        damping,
        damping_rise_rad,
        theta_noise_rad: noise_rad,
        regulator: [plant.regulator.tau_fill, plant.regulator.tau_vent, plant.regulator.delay],
        delay_pinned: delay_pinned(&regulators),
        regulators,
        cost_rad,
        evaluations,
    })
}

/// One log, in and out of sample.
#[derive(Debug, Clone, Serialize)]
pub struct Graded {
    /// Its fold.
    pub fold: usize,
    /// Simulated with the plant fitted on every log (in sample).
    pub in_sample: Comparison,
    /// Simulated with the plant fitted on the other folds (out of sample).
    pub out_of_sample: Comparison,
}

/// A k-fold validation of the plant fit.
#[derive(Debug, Clone, Serialize)]
pub struct KFold {
    /// The fit on every log.
    pub all: PlantFit,
    /// Per fold, the fit on the other folds.
    pub folds: Vec<PlantFit>,
    /// Per log, in the order given.
    pub logs: Vec<Graded>,
}

/// Fits on all `logs` and on each `k`-fold split of the closed-loop ones (2 ≤ k ≤ their number; the open-loop
/// logs fit the regulator of every fold), and simulates every closed-loop log both ways.
pub fn k_fold(all: &[FitLog], k: usize, base: &PlantParams) -> Result<KFold, IdentError> {
    let (logs, open): (Vec<FitLog>, Vec<FitLog>) = all.iter().partition(|l| l.closed_loop());
    let logs = &logs[..];
    if k < 2 || k > logs.len() {
        return Err(IdentError::Folds { folds: k, logs: logs.len() });
    }
    let all = fit_plant(all, base)?;
    let folds: Vec<PlantFit> = (0..k)
        .map(|f| {
            let mut train: Vec<FitLog> = logs.iter().enumerate().filter(|(i, _)| i % k != f).map(|(_, l)| *l).collect();
            train.extend(&open);
            fit_plant(&train, base)
        })
        .collect::<Result<_, _>>()?;
    let sim = |l: &FitLog, p: &PlantParams| l.simulate(p).map_err(|e| IdentError::Simulation(e.to_string()));
    let graded = logs
        .par_iter()
        .enumerate()
        .map(|(i, l)| {
            Ok(Graded { fold: i % k, in_sample: sim(l, &all.plant)?, out_of_sample: sim(l, &folds[i % k].plant)? })
        })
        .collect::<Result<Vec<_>, IdentError>>()?;
    Ok(KFold { all, folds, logs: graded })
}

/// With `k`, [`k_fold`]; without, only the fit on all `logs` (no folds, no logs graded).
pub fn fit_and_grade(logs: &[FitLog], k: Option<usize>, base: &PlantParams) -> Result<KFold, IdentError> {
    match k {
        Some(k) => k_fold(logs, k, base),
        None => Ok(KFold { all: fit_plant(logs, base)?, folds: Vec::new(), logs: Vec::new() }),
    }
}

impl KFold {
    /// The figures as a text table: per log, θ RMS, MPO and SMART's detection time, logged, in sample, out of
    /// sample; then the plants.
    pub fn text_table(&self) -> String {
        use std::fmt::Write;
        let o = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
        let mut s = String::new();
        if !self.logs.is_empty() {
            let _ = writeln!(
                s,
                "{:<40} {:>4} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
                "log", "fold", "rms in", "rms out", "MPO log", "MPO in", "MPO out", "det log", "det in", "det out"
            );
        }
        for g in &self.logs {
            let (a, b) = (&g.in_sample, &g.out_of_sample);
            let _ = writeln!(
                s,
                "{:<40} {:>4} {:>9.4} {:>9.4} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
                softsmart_data::metrics::tail(&a.file, 40),
                g.fold + 1,
                a.theta_rms_rad,
                b.theta_rms_rad,
                o(a.mpo_log_rad),
                o(a.mpo_sim_rad),
                o(b.mpo_sim_rad),
                o(a.detection_log_s),
                o(a.detection_sim_s),
                o(b.detection_sim_s)
            );
        }
        for (name, f) in std::iter::once(("all logs".to_string(), &self.all))
            .chain(self.folds.iter().enumerate().map(|(i, f)| (format!("without fold {}", i + 1), f)))
        {
            let _ = writeln!(
                s,
                "plant fitted on {name}: d_fast {:.3} N*m*s/rad, v_knee {:.3} rad/s, fill {:.2} s, vent {:.2} s, delay {:.3} s, cost {:.4} rad",
                f.fast_damping, f.damping_knee, f.regulator[0], f.regulator[1], f.regulator[2], f.cost_rad
            );
            let seen = f.regulators.iter().filter(|r| r.resolved).count();
            if seen < f.regulators.len() {
                let _ = writeln!(
                    s,
                    "  the regulator from {seen} of the {} logs (the others do not resolve its fill and vent{})",
                    f.regulators.len(),
                    if seen == 0 { "; the base plant's kept" } else { "" }
                );
            }
            if seen > 0 && !f.delay_pinned {
                let _ = writeln!(
                    s,
                    "  the delay is the base plant's: no log that resolves the regulator pins it (10 ms either way moves the RMS by less than the sensing noise)"
                );
            }
            if f.damping == DampingStatus::Unresolved {
                let [a, b] = f.damping_rise_rad;
                let _ = writeln!(
                    s,
                    "  the logs do not resolve the damping at speed: half or twice the best d_fast found moves the cost by {a:.2e} and {b:.2e} rad, one of them by less than the capture's theta noise of {:.2e} rad; d_fast and v_knee are the base plant's",
                    f.theta_noise_rad
                );
            }
        }
        s
    }
}
