//! Output-error grey-box fit of k, d, α (SPEC §8): θ simulated from the measured pressures and ψ with the
//! model of eq. 4, compared with the measured θ, minimised by Levenberg–Marquardt.
//!
//! Well-posedness. M ≈ 10⁻³ kg·m² while d ≈ 1 N·m·s/rad, so the plant is nearly first order and k, d, α are
//! identifiable mainly through gravity and inertia; with the wrong offset sign the fit runs off along the
//! common-scale direction (SPEC §8). We (1) fit log k, log d, log α, so the parameters stay positive and the
//! problem is scaled; (2) start from a data-driven static regression (α·u − k·θ − d·θ̇ = G(θ) by linear least
//! squares), not from anybody's published values; (3) add ridge rows √(λN)·(x − x₀) with λ = 10⁻⁸ (N data rows)
//! that leave a well-determined fit alone but bound the drift along a flat direction; (4) bound each log
//! parameter to [ln 10⁻³, ln 10²]. The condition number of the (unregularised) Jacobian and the parameter
//! correlations are reported with every fit.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned, U3, Vector3};
use serde::{Deserialize, Serialize};
use softsmart_model::{Geometry, Identified, Model, OffsetModel, OffsetSign, Triangle};

use crate::Trial;

/// Extended model (signed offset) or PCC (r = 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The extended augmented rigid-arm model with the offset r(ψ).
    Extended,
    /// The conventional PCC model, r = 0.
    Pcc,
}

/// Stiffness, damping, gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// k (N·m/rad).
    pub k: f64,
    /// d (N·m·s/rad).
    pub d: f64,
    /// α (N·m/MPa).
    pub alpha: f64,
}

/// Options of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Model structure.
    pub model: ModelKind,
    /// Offset sign convention.
    pub sign: OffsetSign,
    /// Triangle of the extended model.
    pub triangle: Triangle,
    /// Geometry.
    pub geometry: Geometry,
    /// Largest integration step (s).
    pub max_step: f64,
    /// Ridge weight λ (per data row).
    pub ridge: f64,
    /// Iteration budget (residual evaluations).
    pub max_evaluations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            model: ModelKind::Extended,
            sign: OffsetSign::Signed,
            triangle: Triangle::Authors,
            geometry: Geometry::default(),
            max_step: 0.025,
            ridge: 1e-8,
            max_evaluations: 400,
        }
    }
}

impl FitOptions {
    /// The options that simulate a model file as `identify` wrote it: its structure (the PCC triangle is the
    /// PCC model), offset sign and geometry.
    pub fn for_model(m: &Model) -> Self {
        let pcc = m.offset.triangle == Triangle::Pcc;
        Self {
            model: if pcc { ModelKind::Pcc } else { ModelKind::Extended },
            sign: m.offset.sign,
            triangle: if pcc { Triangle::Authors } else { m.offset.triangle },
            geometry: m.geometry,
            ..Self::default()
        }
    }

    fn model(&self, p: &Params) -> Model {
        let triangle = match self.model {
            ModelKind::Extended => self.triangle,
            ModelKind::Pcc => Triangle::Pcc,
        };
        Model {
            geometry: self.geometry,
            identified: Identified { k: p.k, d: p.d, alpha: p.alpha, ..Identified::default() },
            offset: OffsetModel { triangle, sign: self.sign, ..OffsetModel::default() },
        }
    }
}

/// How a fit ended: outcomes, not failures.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitStatus {
    /// A convergence criterion was met.
    Converged,
    /// The evaluation budget ran out first.
    MaxEvaluations,
    /// The simulation left the finite numbers or the solver stopped for another reason.
    Stopped(String),
}

/// The result of fitting one set of parameters to one or more trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    /// The parameters.
    pub params: Params,
    /// RMS output error over all rows (rad).
    pub rms_rad: f64,
    /// NRMSE fit % per trial (MATLAB `compare`: 100·(1 − ‖θ − θ̂‖/‖θ − mean θ‖)).
    pub fit_percent: Vec<f64>,
    /// Condition number of the Jacobian in log parameters, without the ridge.
    pub condition_number: f64,
    /// Correlations of (log k, log d, log α) from (JᵀJ)⁻¹.
    pub correlations: [[f64; 3]; 3],
    /// How the solver ended.
    pub status: FitStatus,
    /// Residual evaluations.
    pub evaluations: usize,
}

/// θ simulated from the trial's inputs and measured θ(0) (θ̇(0) = 0) by the simulator's own plant and ROS2
/// stepper (`softsmart_sim::PlantParams`), with constant damping d, the pressures prescribed as ramps between
/// rows, and steps ≤ `max_step`. The trial's input u = R(ψ)·p_meas is already mapped row by row (ψ varies a
/// little), so the plant sees it through a unit lever on chamber 1; r_s is the trial's median ψ's.
pub fn simulate_theta(trial: &Trial, p: &Params, opts: &FitOptions) -> Vec<f64> {
    use softsmart_sim::plant::{Bend, Inputs, State};
    let model = opts.model(p);
    let psi = trial.median_psi();
    let plant = softsmart_sim::PlantParams { model, fast_damping: p.d, psi, ..softsmart_sim::PlantParams::default() };
    let bend = Bend {
        map: [1.0, 0.0, 0.0],
        r_s: [model.signed_offset(psi, -1.0), model.signed_offset(psi, 0.0), model.signed_offset(psi, 1.0)],
    };
    let mut s = State { theta: trial.theta[0], theta_dot: 0.0, p: [trial.u[0], 0.0, 0.0] };
    let mut out = Vec::with_capacity(trial.t.len());
    out.push(s.theta);
    let mut w = None;
    for i in 1..trial.t.len() {
        let (t0, t1) = (trial.t[i - 1], trial.t[i]);
        let n = ((t1 - t0) / opts.max_step).ceil().max(1.0) as usize;
        let h = (t1 - t0) / n as f64;
        let rate = (trial.u[i] - trial.u[i - 1]) / (t1 - t0);
        let inp =
            Inputs { command: [0.0; 3], obstacles: &[], t: t0, bend: &bend, pressure_rate: Some([rate, 0.0, 0.0]) };
        // W every 8 rows (a W-method keeps order 2 for any W; the slow state changes little in 8 rows).
        if (i - 1) % 8 == 0 || w.is_none() {
            w = Some(plant.jacobian(&s, &inp));
        }
        let wj = w.as_ref().expect("set above");
        for _ in 0..n {
            s = plant.ros2_step_with(&s, h, &inp, wj);
        }
        s.p[0] = trial.u[i];
        out.push(s.theta);
    }
    out
}

/// NRMSE fit % of `sim` against `meas`.
pub fn fit_percent(meas: &[f64], sim: &[f64]) -> f64 {
    let mean = meas.iter().sum::<f64>() / meas.len() as f64;
    let num: f64 = meas.iter().zip(sim).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let den: f64 = meas.iter().map(|a| (a - mean).powi(2)).sum::<f64>().sqrt();
    100.0 * (1.0 - num / den)
}

/// Static regression α·u − k·θ − d·θ̇ = G(θ) (θ̇ by central differences): a data-driven start.
pub fn initial_guess(trials: &[&Trial], opts: &FitOptions) -> Params {
    let unit = Params { k: 1.0, d: 1.0, alpha: 1.0 };
    let model = opts.model(&unit);
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for tr in trials {
        let psi = tr.median_psi();
        for i in 1..tr.t.len().saturating_sub(1) {
            let th = tr.theta[i];
            let w = (tr.theta[i + 1] - tr.theta[i - 1]) / (tr.t[i + 1] - tr.t[i - 1]);
            let g = model.dynamics(th, 0.0, model.signed_offset(psi, th)).gravity_torque;
            // unknowns (α, k, d): α·u − k·θ − d·θ̇ = G
            let a = Vector3::new(tr.u[i], -th, -w);
            ata += a * a.transpose();
            atb += a * g;
        }
    }
    match ata.try_inverse().map(|inv| inv * atb) {
        Some(x) if x.iter().all(|v| v.is_finite() && *v > 0.0) => Params { k: x[1], d: x[2], alpha: x[0] },
        _ => Params { k: 0.5, d: 1.0, alpha: 1.0 },
    }
}

const LOG_MIN: f64 = -6.907_755_278_982_137; // ln 1e-3
const LOG_MAX: f64 = 4.605_170_185_988_092; // ln 1e2

struct Problem<'a> {
    trials: &'a [&'a Trial],
    opts: FitOptions,
    x: Vector3<f64>,
    x0: Vector3<f64>,
    n_data: usize,
}

impl Problem<'_> {
    fn params(x: &Vector3<f64>) -> Params {
        Params { k: x[0].exp(), d: x[1].exp(), alpha: x[2].exp() }
    }

    fn data_residuals(&self, x: &Vector3<f64>) -> Option<Vec<f64>> {
        let p = Self::params(x);
        let mut r = Vec::with_capacity(self.n_data);
        for tr in self.trials {
            let sim = simulate_theta(tr, &p, &self.opts);
            for (a, b) in sim.iter().zip(&tr.theta) {
                if !a.is_finite() {
                    return None;
                }
                r.push(a - b);
            }
        }
        Some(r)
    }

    fn all_residuals(&self, x: &Vector3<f64>) -> Option<DVector<f64>> {
        let mut r = self.data_residuals(x)?;
        let w = (self.opts.ridge * self.n_data as f64).sqrt();
        for j in 0..3 {
            r.push(w * (x[j] - self.x0[j]));
        }
        Some(DVector::from_vec(r))
    }

    fn data_jacobian(&self, x: &Vector3<f64>) -> Option<DMatrix<f64>> {
        let base = self.data_residuals(x)?;
        let mut j = DMatrix::<f64>::zeros(base.len(), 3);
        for c in 0..3 {
            let h = 1e-6;
            let mut xp = *x;
            xp[c] += h;
            let rp = self.data_residuals(&xp)?;
            for (i, (a, b)) in rp.iter().zip(&base).enumerate() {
                j[(i, c)] = (a - b) / h;
            }
        }
        Some(j)
    }
}

impl LeastSquaresProblem<f64, Dyn, U3> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U3>;
    type ParameterStorage = Owned<f64, U3>;

    fn set_params(&mut self, x: &Vector3<f64>) {
        self.x = x.map(|v| v.clamp(LOG_MIN, LOG_MAX));
    }

    fn params(&self) -> Vector3<f64> {
        self.x
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.all_residuals(&self.x)
    }

    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U3>> {
        let jd = self.data_jacobian(&self.x)?;
        let w = (self.opts.ridge * self.n_data as f64).sqrt();
        let n = jd.nrows();
        let mut j = nalgebra::OMatrix::<f64, Dyn, U3>::zeros(n + 3);
        for r in 0..n {
            for c in 0..3 {
                j[(r, c)] = jd[(r, c)];
            }
        }
        for c in 0..3 {
            j[(n + c, c)] = w;
        }
        Some(j)
    }
}

/// Fits one parameter set to all `trials` at once.
pub fn fit_trials(trials: &[&Trial], opts: &FitOptions) -> Fit {
    let g = initial_guess(trials, opts);
    let x0 = Vector3::new(g.k.ln(), g.d.ln(), g.alpha.ln()).map(|v| v.clamp(LOG_MIN, LOG_MAX));
    let n_data = trials.iter().map(|t| t.t.len()).sum();
    let problem = Problem { trials, opts: *opts, x: x0, x0, n_data };
    // Tolerances 1e-7 on the relative change of cost and parameters: far below the spread between trials.
    let lm = LevenbergMarquardt::new().with_patience(opts.max_evaluations / 4).with_ftol(1e-7).with_xtol(1e-7);
    let (problem, report) = lm.minimize(problem);
    let status = match report.termination {
        TerminationReason::Converged { .. } | TerminationReason::Orthogonal | TerminationReason::ResidualsZero => {
            FitStatus::Converged
        }
        TerminationReason::LostPatience => FitStatus::MaxEvaluations,
        other => FitStatus::Stopped(format!("{other:?}")),
    };
    let x = problem.x;
    let params = Problem::params(&x);
    let mut fit_pct = Vec::new();
    let (mut se, mut n) = (0.0, 0usize);
    for tr in trials {
        let sim = simulate_theta(tr, &params, opts);
        fit_pct.push(if sim.iter().all(|v| v.is_finite()) { fit_percent(&tr.theta, &sim) } else { f64::NEG_INFINITY });
        for (a, b) in sim.iter().zip(&tr.theta) {
            se += (a - b).powi(2);
            n += 1;
        }
    }
    let (condition_number, correlations) = match problem.data_jacobian(&x) {
        Some(j) => {
            let sv = j.clone().svd(false, false).singular_values;
            let (mx, mn) = (sv.max(), sv.min());
            let cond = if mn > 0.0 { mx / mn } else { f64::INFINITY };
            let jtj = j.transpose() * &j;
            let corr = match jtj.try_inverse() {
                Some(c) => {
                    core::array::from_fn(|a| core::array::from_fn(|b| c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt()))
                }
                None => [[f64::NAN; 3]; 3],
            };
            (cond, corr)
        }
        None => (f64::INFINITY, [[f64::NAN; 3]; 3]),
    };
    let rms_rad = (se / n.max(1) as f64).sqrt();
    Fit {
        params,
        rms_rad: if rms_rad.is_finite() { rms_rad } else { f64::INFINITY },
        fit_percent: fit_pct,
        condition_number,
        correlations,
        status,
        evaluations: report.number_of_evaluations,
    }
}
