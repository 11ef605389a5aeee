//! The 2-DOF identification protocol (`softsmart identify --dof 2`, issue 13, item 7): from logs of the segment
//! bending in any direction (`softsmart_data::segment_log`), the pooled k, d and α of the 2-DOF model
//! (`crate::segment_fit`, one parameter set for all trials) as the nominal model, and each trial fitted alone
//! for the bounds: the 95 % confidence half-width of the per-trial values (Student t, `crate::stats`), as the
//! planar protocol's default (`crate::protocol`). The fit starts from the paper's nominal values on the default
//! geometry with the triangle's vertices rounded over ±[`START_VERTEX_ROUNDING`] (the 2-DOF scenarios' δ), or
//! r = 0 for the PCC model. Each log is simulated from its first pose at rest, driven by its measured pressures:
//! open-loop excitation of all three chambers, or a closed-loop run whose chambers all move.

use serde::Serialize;
use softsmart_data::SegmentLog;
use softsmart_model::{BoundKind, Model, Triangle};

use crate::segment_fit::{SegmentFit, SegmentTrial, fit_segment};
use crate::stats::{Summary, summarise};
use crate::{IdentError, ModelKind};

/// The vertex rounding δ of the start model (rad): 10°, the 2-DOF scenarios' (`scenarios/circle-smart.toml`).
pub const START_VERTEX_ROUNDING: f64 = 0.174_532_925_199_432_95;

/// Fewest samples a log must hold to be fitted.
pub const MIN_SAMPLES: usize = 50;

impl SegmentTrial {
    /// A trial from a 2-DOF log named `name`.
    pub fn from_log(name: &str, log: SegmentLog) -> Self {
        Self { name: name.into(), t: log.t, q: log.q, p: log.p }
    }
}

/// What [`identify_segment`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentIdentification {
    /// The trials' names.
    pub trials: Vec<String>,
    /// One parameter set for all trials: the nominal model's.
    pub pooled: SegmentFit,
    /// Each trial fitted alone, from the pooled values.
    pub per_trial: Vec<SegmentFit>,
    /// k, d and α over the per-trial fits.
    pub k: Summary,
    /// See `k`.
    pub d: Summary,
    /// See `k`.
    pub alpha: Summary,
    /// The model file's model: the pooled values, the per-trial half-widths as bounds.
    pub model: Model,
}

/// The start model of the fit for `kind`.
pub fn start_model(kind: ModelKind) -> Model {
    let mut m = Model::default();
    m.offset.vertex_rounding = START_VERTEX_ROUNDING;
    if kind == ModelKind::Pcc {
        m.offset.triangle = Triangle::Pcc;
    }
    m
}

/// Identifies the segment from `trials` (at least two, for the bounds), starting from `start`.
pub fn identify_segment(trials: &[SegmentTrial], start: &Model) -> Result<SegmentIdentification, IdentError> {
    use rayon::prelude::*;
    if trials.is_empty() {
        return Err(IdentError::NoTrials);
    }
    for t in trials {
        if t.t.len() < MIN_SAMPLES {
            let message = format!("{} samples: expected at least {MIN_SAMPLES} to fit the 2-DOF model", t.t.len());
            return Err(IdentError::Trial { file: t.name.clone(), message });
        }
    }
    if trials.len() < 2 {
        let message = "one log: the bounds need the spread of at least two (give two or more logs)".to_string();
        return Err(IdentError::Trial { file: trials[0].name.clone(), message });
    }
    let pooled = fit_segment(trials, start);
    let mut from = *start;
    (from.identified.k, from.identified.d, from.identified.alpha) = (pooled.k, pooled.d, pooled.alpha);
    let per_trial: Vec<SegmentFit> = trials.par_iter().map(|t| fit_segment(std::slice::from_ref(t), &from)).collect();
    let of = |f: fn(&SegmentFit) -> f64| summarise(&per_trial.iter().map(f).collect::<Vec<_>>());
    let (k, d, alpha) = (of(|f| f.k), of(|f| f.d), of(|f| f.alpha));
    let mut model = from;
    model.identified.k_bound = k.half_width_95;
    model.identified.d_bound = d.half_width_95;
    model.identified.alpha_bound = alpha.half_width_95;
    model.identified.bound_kind = BoundKind::HalfWidth95;
    // The per-trial fits' spread, what `study --dof 2 --plants trials` draws plants from (as the planar file's).
    model.identified.trial_spread =
        softsmart_model::TrialSpread::of(&per_trial.iter().map(|f| [f.k, f.d, f.alpha]).collect::<Vec<_>>());
    model.validate().map_err(IdentError::Model)?;
    let trials = trials.iter().map(|t| t.name.clone()).collect();
    Ok(SegmentIdentification { trials, pooled, per_trial, k, d, alpha, model })
}

/// Reads the 2-DOF logs at `paths` (`softsmart_data::read_segment_log`) and identifies the segment from them,
/// starting from [`start_model`] of `kind` with the robot's `geometry`.
pub fn identify_segment_files(
    paths: &[std::path::PathBuf],
    kind: ModelKind,
    geometry: &softsmart_model::Geometry,
) -> Result<SegmentIdentification, IdentError> {
    let read = |p: &std::path::PathBuf| {
        softsmart_data::read_segment_log(p).map(|l| SegmentTrial::from_log(&p.display().to_string(), l))
    };
    let trials: Vec<SegmentTrial> = paths.iter().map(read).collect::<Result<_, _>>()?;
    identify_segment(&trials, &Model { geometry: *geometry, ..start_model(kind) })
}

/// How a 2-DOF model predicts a log (`softsmart validate MODEL.toml LOG.csv` with a 2-DOF log): the log simulated
/// from its first pose at rest, driven by its measured pressures, as the fit does (`segment_fit::simulate_segment`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentValidation {
    /// The log.
    pub file: String,
    /// NRMSE fit % of θx and θy.
    pub fit_percent: [f64; 2],
    /// RMS of |q − q_sim| (rad).
    pub rmse_rad: f64,
}

/// Validates `model` (its k, d, α, geometry and offset) on the 2-DOF logs at `paths`.
pub fn validate_segment_files(
    model: &Model,
    paths: &[std::path::PathBuf],
) -> Result<Vec<SegmentValidation>, IdentError> {
    paths
        .iter()
        .map(|p| {
            let file = p.display().to_string();
            let trial = SegmentTrial::from_log(&file, softsmart_data::read_segment_log(p)?);
            if trial.t.len() < MIN_SAMPLES {
                let message = format!("{} samples: expected at least {MIN_SAMPLES}", trial.t.len());
                return Err(IdentError::Trial { file, message });
            }
            let sim = crate::segment_fit::simulate_segment(&trial, model);
            let se: f64 = sim.iter().zip(&trial.q).map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sum();
            let fit = [0, 1].map(|c| {
                let (meas, s): (Vec<f64>, Vec<f64>) = trial.q.iter().zip(&sim).map(|(a, b)| (a[c], b[c])).unzip();
                crate::fit::fit_percent(&meas, &s)
            });
            Ok(SegmentValidation { file, fit_percent: fit, rmse_rad: (se / sim.len() as f64).sqrt() })
        })
        .collect()
}

/// The validations as `softsmart validate` prints them.
pub fn segment_validation_text(v: &[SegmentValidation]) -> String {
    use std::fmt::Write;
    let mut s = format!("{:<44} {:>9} {:>9} {:>10}\n", "2-DOF log", "fit x %", "fit y %", "RMSE rad");
    for x in v {
        let name = softsmart_data::metrics::tail(&x.file, 44);
        let _ = writeln!(s, "{name:<44} {:>9.1} {:>9.1} {:>10.4}", x.fit_percent[0], x.fit_percent[1], x.rmse_rad);
    }
    s
}

impl SegmentIdentification {
    /// The report as text: the pooled fit, then k, d, α and fit % per trial, and the spread.
    pub fn text_report(&self) -> String {
        use std::fmt::Write;
        let p = &self.pooled;
        let mut s = format!(
            "2-DOF pooled: k {:.4} d {:.4} alpha {:.4}, rms {:.4} rad, {:?} after {} evaluations\n{:<40} {:>8} {:>8} {:>8} {:>9} {:>9}\n",
            p.k, p.d, p.alpha, p.rms_rad, p.status, p.evaluations, "trial", "k", "d", "alpha", "fit x %", "fit y %"
        );
        for (name, f) in self.trials.iter().zip(&self.per_trial) {
            let (fx, fy) = (f.fit_percent[0][0], f.fit_percent[0][1]);
            let _ = writeln!(s, "{name:<40} {:>8.4} {:>8.4} {:>8.4} {fx:>9.1} {fy:>9.1}", f.k, f.d, f.alpha);
        }
        for (n, x) in [("k", &self.k), ("d", &self.d), ("alpha", &self.alpha)] {
            let _ = writeln!(s, "{n:<6} mean {:.4} sd {:.4} 95% half-width {:.4}", x.mean, x.sd, x.half_width_95);
        }
        s
    }

    /// The model file: a comment on how it was made, then the model as TOML (`softsmart_model::Model`).
    pub fn model_file_text(&self, seconds: f64) -> String {
        let mut s = format!(
            "# Identified by `softsmart identify --dof 2` from {} 2-DOF logs, {seconds:.2} s.\n\
             # Nominal k, d, alpha: the pooled fit, rms {:.4} rad. Bounds: 95 % confidence half-width of the per-trial values (Student t).\n",
            self.trials.len(),
            self.pooled.rms_rad
        );
        for (name, f) in self.trials.iter().zip(&self.pooled.fit_percent) {
            s.push_str(&format!("# {name}: fit {:.1} % (theta_x), {:.1} % (theta_y)\n", f[0], f[1]));
        }
        s.push('\n');
        s.push_str(&toml::to_string(&self.model).expect("a model serialises"));
        s
    }
}
