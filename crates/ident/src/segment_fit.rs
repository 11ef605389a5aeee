//! Identification of the segment bending in any direction (issue 13, item 7): k, d and α of the 2-DOF model
//! (`softsmart_model::segment_dynamics`) from excitation of all three chambers. The authors' logs excite chamber 1
//! alone, in one plane; this is tested on trials the simulator's 2-DOF plant makes
//! (`softsmart_sim::segment_plant::SegmentPlant::excitation`).
//!
//! Output error, as the planar fit (`crate::fit`): each trial is simulated from its first measured pose at rest,
//! driven by its measured pressures (linear between samples) through the plant's own stepper (ROS2, ten steps a
//! sample with W taken once a sample, `SegmentPlant::ros2_steps`) with a constant damping d, and
//! Levenberg–Marquardt (`levenberg-marquardt`) minimises the squared error of both angles over every trial, in the
//! coordinates (ln k, ln d, ln α) so every parameter stays positive. The Jacobian is by forward differences
//! (relative step 1e-6); the trials and the Jacobian's columns are simulated in parallel. Three 64-s logs
//! (`scenarios/excitation-segment.toml`) took 89 s on 2 cores with W taken at every step and in sequence, 16 s so
//! (k, d and α equal to 5 digits).

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use softsmart_model::Model;
use softsmart_sim::segment_plant::{SegmentInputs, SegmentPlant, SegmentState};

use crate::fit::{FitStatus, fit_percent};

/// One 2-DOF excitation trial: samples of the measured q and chamber pressures.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentTrial {
    /// Its name (a file, or how it was made).
    pub name: String,
    /// Sample times (s), increasing.
    pub t: Vec<f64>,
    /// Measured q = (θx, θy) (rad).
    pub q: Vec<[f64; 2]>,
    /// Measured p1, p2, p3 (MPa).
    pub p: Vec<[f64; 3]>,
}

impl From<(&str, softsmart_sim::segment_plant::SegmentExcitation)> for SegmentTrial {
    fn from((name, e): (&str, softsmart_sim::segment_plant::SegmentExcitation)) -> Self {
        Self { name: name.into(), t: e.t, q: e.q, p: e.p }
    }
}

/// The result of [`fit_segment`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SegmentFit {
    /// Stiffness k (N·m/rad).
    pub k: f64,
    /// Damping d (N·m·s/rad).
    pub d: f64,
    /// Pressure gain α (N·m/MPa).
    pub alpha: f64,
    /// Fit % of θx and θy, per trial.
    pub fit_percent: Vec<[f64; 2]>,
    /// RMS of |q − q_sim| over every sample (rad).
    pub rms_rad: f64,
    /// How the solver ended.
    pub status: FitStatus,
    /// Residual evaluations.
    pub evaluations: usize,
}

/// q simulated over `trial` by the model `model` (its k, d, α; geometry and offset), with a constant damping.
pub fn simulate_segment(trial: &SegmentTrial, model: &Model) -> Vec<[f64; 2]> {
    let plant = SegmentPlant { model: *model, fast_damping: model.identified.d, ..SegmentPlant::default() };
    let mut s = SegmentState { q: trial.q[0], q_dot: [0.0; 2], p: trial.p[0] };
    let mut out = Vec::with_capacity(trial.t.len());
    out.push(s.q);
    for i in 1..trial.t.len() {
        let h = trial.t[i] - trial.t[i - 1];
        let rate = core::array::from_fn(|c| (trial.p[i][c] - trial.p[i - 1][c]) / h);
        let inp = SegmentInputs { command: trial.p[i], obstacles: &[], t: trial.t[i - 1], pressure_rate: Some(rate) };
        s.p = trial.p[i - 1];
        s = plant.ros2_steps(&s, h / 10.0, 10, &inp);
        out.push(if s.is_finite() { s.q } else { [f64::NAN; 2] });
    }
    out
}

struct Problem<'a> {
    trials: &'a [SegmentTrial],
    base: Model,
    x: DVector<f64>,
}

impl Problem<'_> {
    fn model(&self, x: &DVector<f64>) -> Model {
        let mut m = self.base;
        (m.identified.k, m.identified.d, m.identified.alpha) = (x[0].exp(), x[1].exp(), x[2].exp());
        m
    }

    /// The residuals at `x`: the trials simulated in parallel (each is independent; the result is the same as in
    /// sequence, bit for bit).
    fn residuals_at(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        use rayon::prelude::*;
        let m = self.model(x);
        let sims: Vec<Vec<[f64; 2]>> = self.trials.par_iter().map(|tr| simulate_segment(tr, &m)).collect();
        let mut r = Vec::with_capacity(2 * self.trials.iter().map(|t| t.q.len()).sum::<usize>());
        for (sim, tr) in sims.iter().zip(self.trials) {
            for (s, meas) in sim.iter().zip(&tr.q) {
                r.extend([s[0] - meas[0], s[1] - meas[1]]);
            }
        }
        r.iter().all(|v| v.is_finite()).then(|| DVector::from_vec(r))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        // ln of each parameter within a factor 20 of the start either way.
        self.x = x.map(|v| v.clamp(-10.0, 10.0));
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x)
    }

    /// Forward differences: the residuals at x and at x + h·e_c for the three parameters, computed in parallel.
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        use rayon::prelude::*;
        let h = 1e-6;
        let at: Vec<Option<DVector<f64>>> = (0..4)
            .into_par_iter()
            .map(|c| {
                let mut xp = self.x.clone();
                if c < 3 {
                    xp[c] += h;
                }
                self.residuals_at(&xp)
            })
            .collect();
        let base = at[3].as_ref()?;
        let mut j = DMatrix::<f64>::zeros(base.len(), 3);
        for c in 0..3 {
            for (i, (a, b)) in at[c].as_ref()?.iter().zip(base).enumerate() {
                j[(i, c)] = (a - b) / h;
            }
        }
        Some(j)
    }
}

/// Fits k, d and α to every trial at once, from the model `start` (its geometry and offset are kept).
pub fn fit_segment(trials: &[SegmentTrial], start: &Model) -> SegmentFit {
    let id = &start.identified;
    let x0 = DVector::from_vec(vec![id.k.ln(), id.d.ln(), id.alpha.ln()]);
    let problem = Problem { trials, base: *start, x: x0 };
    let (problem, report) =
        LevenbergMarquardt::new().with_patience(60).with_ftol(1e-9).with_xtol(1e-9).minimize(problem);
    let status = match report.termination {
        TerminationReason::Converged { .. } | TerminationReason::Orthogonal | TerminationReason::ResidualsZero => {
            FitStatus::Converged
        }
        TerminationReason::LostPatience => FitStatus::MaxEvaluations,
        other => FitStatus::Stopped(format!("{other:?}")),
    };
    let m = problem.model(&problem.x);
    let (mut se, mut n) = (0.0, 0usize);
    let fit_percent = trials
        .iter()
        .map(|tr| {
            let sim = simulate_segment(tr, &m);
            for (a, b) in sim.iter().zip(&tr.q) {
                se += (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
                n += 1;
            }
            [0, 1].map(|c| {
                let (meas, s): (Vec<f64>, Vec<f64>) = tr.q.iter().zip(&sim).map(|(a, b)| (a[c], b[c])).unzip();
                fit_percent(&meas, &s)
            })
        })
        .collect();
    SegmentFit {
        k: m.identified.k,
        d: m.identified.d,
        alpha: m.identified.alpha,
        fit_percent,
        rms_rad: (se / n.max(1) as f64).sqrt(),
        status,
        evaluations: report.number_of_evaluations,
    }
}
