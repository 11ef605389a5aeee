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
//!
//! Model classes (issue 12). A [`ModelClass`] frees terms of eq. 4 beyond constant k, d, α
//! ([`softsmart_model::Terms`]): a cubic spring, an angle-dependent gain (equally a pressure-dependent stiffness),
//! damping that falls with speed. Every class is fitted by this same output-error problem, its extra parameters
//! beside log k, log d, log α, with the same ridge and the same well-posedness report.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{DMatrix, DVector, Dyn, Owned, Vector3};
use serde::{Deserialize, Serialize};
use softsmart_model::{Geometry, Identified, Model, OffsetModel, OffsetSign, Terms, Triangle};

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

impl std::str::FromStr for ModelKind {
    type Err = String;
    /// `extended` or `pcc`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "extended" => Ok(Self::Extended),
            "pcc" => Ok(Self::Pcc),
            other => Err(format!("{other:?}: expected extended or pcc")),
        }
    }
}

/// Which terms of eq. 4 a fit frees beside k, d, α (the model class).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModelClass {
    /// Constant k, d, α: the paper's model (3 parameters).
    #[default]
    Constant,
    /// A cubic spring kθ + k₃θ³: stiffness that depends on the bending angle (4).
    CubicStiffness,
    /// A gain α(1 + a_θθ) that depends on the angle, equally a stiffness k + k_u·u that depends on the pressure (4).
    AngleGain,
    /// Damping that falls with speed, d(θ̇) = d_fast + (d − d_fast)/(1 + (θ̇/v_knee)²), as the simulator's plant (5).
    SpeedDamping,
    /// The fabric's hysteresis: a stop element (a spring k_h in series with a slider of play ±w, a
    /// Prandtl–Ishlinskii operator of one element) and a set, the rest angle read from the trial's initial rest (5).
    Hysteresis,
    /// The input through the regulator's lag from the commanded pressure, fitted with the arm, for when only the
    /// command is trusted (4).
    RegulatorLag,
}

impl ModelClass {
    /// Every class, in the order reports list them.
    pub const ALL: [ModelClass; 6] = [
        ModelClass::Constant,
        ModelClass::CubicStiffness,
        ModelClass::AngleGain,
        ModelClass::SpeedDamping,
        ModelClass::Hysteresis,
        ModelClass::RegulatorLag,
    ];

    /// Its name (as the CLI and the JSON spell it).
    pub fn name(self) -> &'static str {
        match self {
            ModelClass::Constant => "constant",
            ModelClass::CubicStiffness => "cubic-stiffness",
            ModelClass::AngleGain => "angle-gain",
            ModelClass::SpeedDamping => "speed-damping",
            ModelClass::Hysteresis => "hysteresis",
            ModelClass::RegulatorLag => "regulator-lag",
        }
    }

    /// Number of fitted parameters.
    pub fn parameter_count(self) -> usize {
        3 + match self {
            ModelClass::Constant => 0,
            ModelClass::CubicStiffness | ModelClass::AngleGain | ModelClass::RegulatorLag => 1,
            ModelClass::SpeedDamping | ModelClass::Hysteresis => 2,
        }
    }

    /// The class a model's terms belong to (the first whose terms are set; constant when none is).
    pub fn of_terms(t: &Terms) -> Self {
        if t.input_lag > 0.0 {
            ModelClass::RegulatorLag
        } else if t.k_h > 0.0 {
            ModelClass::Hysteresis
        } else if t.v_knee > 0.0 {
            ModelClass::SpeedDamping
        } else if t.alpha_theta != 0.0 {
            ModelClass::AngleGain
        } else if t.k3 != 0.0 {
            ModelClass::CubicStiffness
        } else {
            ModelClass::Constant
        }
    }

    /// From its name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Every name, comma-separated (for messages).
    pub fn names() -> String {
        Self::ALL.map(|c| c.name()).join(", ")
    }
}

impl std::str::FromStr for ModelClass {
    type Err = String;
    /// From its name; the error names the value and every class.
    fn from_str(s: &str) -> Result<Self, String> {
        Self::from_name(s).ok_or_else(|| format!("unknown model class {s:?}: expected one of {}", Self::names()))
    }
}

impl std::fmt::Display for ModelClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Stiffness, damping, gain, and the class's terms beyond them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// k (N·m/rad).
    pub k: f64,
    /// d (N·m·s/rad).
    pub d: f64,
    /// α (N·m/MPa).
    pub alpha: f64,
    /// The terms beyond them (all zero for the constant class).
    #[serde(default)]
    pub terms: Terms,
}

impl Params {
    /// Constant k, d, α.
    pub const fn constant(k: f64, d: f64, alpha: f64) -> Self {
        Self {
            k,
            d,
            alpha,
            terms: Terms { k3: 0.0, alpha_theta: 0.0, d_fast: 0.0, v_knee: 0.0, k_h: 0.0, play: 0.0, input_lag: 0.0 },
        }
    }

    /// The nominal parameters of a model file, its terms with them.
    pub fn of_model(m: &Model) -> Self {
        Self { k: m.identified.k, d: m.identified.d, alpha: m.identified.alpha, terms: m.terms }
    }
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
    /// The model class.
    pub class: ModelClass,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            model: ModelKind::Extended,
            sign: OffsetSign::Signed,
            triangle: Triangle::Authors,
            geometry: Geometry::default(),
            max_step: 0.05,
            ridge: 1e-8,
            max_evaluations: 400,
            class: ModelClass::Constant,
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
            class: ModelClass::of_terms(&m.terms),
            ..Self::default()
        }
    }

    /// The model of parameters `p` under these options.
    pub fn model(&self, p: &Params) -> Model {
        let triangle = match self.model {
            ModelKind::Extended => self.triangle,
            ModelKind::Pcc => Triangle::Pcc,
        };
        Model {
            geometry: self.geometry,
            identified: Identified { k: p.k, d: p.d, alpha: p.alpha, ..Identified::default() },
            offset: OffsetModel { triangle, sign: self.sign, ..OffsetModel::default() },
            terms: p.terms,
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
    /// Correlations of the fitted coordinates from (JᵀJ)⁻¹: log k, log d, log α, then the class's own (k₃; a_θ;
    /// log d_fast, log v_knee; log k_h, log w; log τ_u), in the order of `coordinates`.
    pub correlations: Vec<Vec<f64>>,
    /// The residual sum of squares over all rows (rad²), for AIC and BIC.
    pub rss: f64,
    /// Data rows.
    pub rows: usize,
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
    simulate_theta_at(trial, trial.median_psi(), p, opts)
}

/// [`simulate_theta`] at a given ψ (rad): a fit takes each trial's median ψ once, not at every simulation (sorting
/// the ψ column was a tenth of `identify`'s time).
pub fn simulate_theta_at(trial: &Trial, psi: f64, p: &Params, opts: &FitOptions) -> Vec<f64> {
    use softsmart_sim::plant::{Bend, Inputs, State};
    let model = opts.model(p);
    // The damping at speed is the plant's own d(θ̇) (constant when v_knee = 0).
    let (fast_damping, damping_knee) = if p.terms.v_knee > 0.0 { (p.terms.d_fast, p.terms.v_knee) } else { (p.d, 1.0) };
    // The regulator-lag class: the input is a state that follows the commanded one (held over each step) with the
    // lag τ_u, from the measured input at the start; a trial without commanded pressures is commanded its measured
    // ones.
    let lag = p.terms.input_lag;
    let command = if trial.u_cmd.len() == trial.u.len() { &trial.u_cmd } else { &trial.u };
    let mut plant =
        softsmart_sim::PlantParams { model, fast_damping, damping_knee, psi, ..softsmart_sim::PlantParams::default() };
    if lag > 0.0 {
        (plant.regulator.tau_fill, plant.regulator.tau_vent) = (lag, lag);
    }
    let bend = Bend {
        map: [1.0, 0.0, 0.0],
        direction: [psi.cos(), psi.sin()],
        r_s: [model.signed_offset(psi, -1.0), model.signed_offset(psi, 0.0), model.signed_offset(psi, 1.0)],
    };
    // The hysteresis class (`Terms::k_h`, `Terms::play`; the plant's `Hysteresis`): a stop element, the spring k_h
    // in series with a slider, whose torque −k_h·(θ − z) has z the play operator of θ (half-width w), and a set:
    // the spring's rest angle θ_s, which the fabric carries over from trial to trial (the shared trials rest at
    // −0.03 to −0.12 rad). Each trial is taken to start at rest at zero input, with the slider at its edge from the
    // unloading that ended the previous excitation (z = θ(0) − w): θ_s is the angle that makes θ(0) that
    // equilibrium. z is moved once a step (it moves only while θ drags it, slowly against the arm's d/k ≈ 1–2 s).
    let play = p.terms.play;
    let theta0 = trial.theta[0];
    let mut hysteresis = plant.hysteresis_at_rest(theta0, 0.0);
    let mut s = State { theta: theta0, theta_dot: 0.0, p: [trial.u[0], 0.0, 0.0] };
    let mut out = Vec::with_capacity(trial.t.len());
    out.push(s.theta);
    let mut w = None;
    let mut steps = 0usize;
    let mut i0 = 0;
    let last = trial.t.len() - 1;
    while i0 < last {
        // A step spans as many rows as fit in `max_step` (at least one; a long row is cut into equal steps), the
        // input linear across it; θ at the rows inside is the step's cubic Hermite interpolant (θ with θ̇).
        let mut i1 = i0 + 1;
        while i1 < last && trial.t[i1 + 1] - trial.t[i0] <= opts.max_step {
            i1 += 1;
        }
        let (t0, t1) = (trial.t[i0], trial.t[i1]);
        let n = ((t1 - t0) / opts.max_step).ceil().max(1.0) as usize;
        let h = (t1 - t0) / n as f64;
        let rate = (trial.u[i1] - trial.u[i0]) / (t1 - t0);
        let inp = if lag > 0.0 {
            Inputs {
                command: [command[i0], 0.0, 0.0],
                obstacles: &[],
                t: t0,
                bend: &bend,
                pressure_rate: None,
                hysteresis,
            }
        } else {
            let pressure_rate = Some([rate, 0.0, 0.0]);
            Inputs { command: [0.0; 3], obstacles: &[], t: t0, bend: &bend, pressure_rate, hysteresis }
        };
        // W every 8 steps (a W-method keeps order 2 for any W; the slow state changes little in 8 steps).
        if steps.is_multiple_of(8) || w.is_none() {
            w = Some(plant.jacobian(&s, &inp));
        }
        steps += 1;
        let wj = w.as_ref().expect("set above");
        let start = s;
        for _ in 0..n {
            s = plant.ros2_step_with(&s, h, &inp, wj);
        }
        let span = t1 - t0;
        for i in i0 + 1..i1 {
            let x = (trial.t[i] - t0) / span;
            let (x2, x3) = (x * x, x * x * x);
            let (h00, h10, h01, h11) = (2.0 * x3 - 3.0 * x2 + 1.0, x3 - 2.0 * x2 + x, -2.0 * x3 + 3.0 * x2, x3 - x2);
            out.push(h00 * start.theta + h10 * span * start.theta_dot + h01 * s.theta + h11 * span * s.theta_dot);
        }
        if !s.theta.is_finite() {
            // Diverged (parameters far off): the rest is not a number, which the fit refuses.
            out.resize(trial.t.len(), f64::NAN);
            return out;
        }
        hysteresis.follow(s.theta, play);
        if lag <= 0.0 {
            s.p[0] = trial.u[i1];
        }
        out.push(s.theta);
        i0 = i1;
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
    let unit = Params::constant(1.0, 1.0, 1.0);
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
        Some(x) if x.iter().all(|v| v.is_finite() && *v > 0.0) => Params::constant(x[1], x[2], x[0]),
        _ => Params::constant(0.5, 1.0, 1.0),
    }
}

const LOG_MIN: f64 = -6.907_755_278_982_137; // ln 1e-3
const LOG_MAX: f64 = 4.605_170_185_988_092; // ln 1e2
/// The residual of a row whose simulation diverged or left ±10 rad (rad): far above any real output error.
const DIVERGED: f64 = 10.0;
/// Bounds of the linear coordinates: k₃ (N·m/rad³) and a_θ (1/rad, inside the |a_θ| < 1/π of a positive gain).
const K3_MAX: f64 = 50.0;
const A_THETA_MAX: f64 = 0.3;

/// The fitted coordinates of a class: log k, log d, log α, then the class's own.
fn coordinates(class: ModelClass, p: &Params) -> DVector<f64> {
    let mut x = vec![p.k.ln(), p.d.ln(), p.alpha.ln()];
    match class {
        ModelClass::Constant => {}
        ModelClass::CubicStiffness => x.push(p.terms.k3),
        ModelClass::AngleGain => x.push(p.terms.alpha_theta),
        ModelClass::SpeedDamping => {
            x.push(p.terms.d_fast.ln());
            x.push(p.terms.v_knee.ln());
        }
        ModelClass::Hysteresis => {
            x.push(p.terms.k_h.ln());
            x.push(p.terms.play.ln());
        }
        ModelClass::RegulatorLag => x.push(p.terms.input_lag.ln()),
    }
    clamp(class, &DVector::from_vec(x))
}

fn clamp(class: ModelClass, x: &DVector<f64>) -> DVector<f64> {
    let mut y = x.map(|v| v.clamp(LOG_MIN, LOG_MAX));
    match class {
        ModelClass::CubicStiffness => y[3] = x[3].clamp(-K3_MAX, K3_MAX),
        ModelClass::AngleGain => y[3] = x[3].clamp(-A_THETA_MAX, A_THETA_MAX),
        ModelClass::Constant | ModelClass::SpeedDamping | ModelClass::Hysteresis | ModelClass::RegulatorLag => {}
    }
    y
}

fn params_of(class: ModelClass, x: &DVector<f64>, held: &Terms) -> Params {
    let mut p = Params { terms: *held, ..Params::constant(x[0].exp(), x[1].exp(), x[2].exp()) };
    match class {
        ModelClass::Constant => {}
        ModelClass::CubicStiffness => p.terms.k3 = x[3],
        ModelClass::AngleGain => p.terms.alpha_theta = x[3],
        ModelClass::SpeedDamping => {
            p.terms.d_fast = x[3].exp();
            p.terms.v_knee = x[4].exp();
        }
        ModelClass::Hysteresis => {
            p.terms.k_h = x[3].exp();
            p.terms.play = x[4].exp();
        }
        ModelClass::RegulatorLag => p.terms.input_lag = x[3].exp(),
    }
    p
}

/// Where a class's fit starts: the static regression for k, d, α; no cubic spring, a constant gain; the damping
/// halving at 0.2 rad/s (at d_fast = d the knee would have no gradient).
fn start(class: ModelClass, g: Params) -> Params {
    let mut p = g;
    if class == ModelClass::SpeedDamping {
        p.terms.d_fast = 0.5 * g.d;
        p.terms.v_knee = 0.2;
    }
    if class == ModelClass::Hysteresis {
        p.terms.k_h = 0.3 * g.k;
        p.terms.play = 0.1;
    }
    if class == ModelClass::RegulatorLag {
        p.terms.input_lag = 0.5;
    }
    p
}

/// The constant fit `c` as a start for `class`: its terms neutral (none, or the damping falling a tenth at speed,
/// where an exactly constant damping would leave v_knee without a gradient; a stop element of a thousandth of k).
pub fn neutral(class: ModelClass, c: Params) -> Params {
    let mut p = Params::constant(c.k, c.d, c.alpha);
    match class {
        ModelClass::SpeedDamping => {
            p.terms.d_fast = 0.9 * c.d;
            p.terms.v_knee = 0.2;
        }
        ModelClass::Hysteresis => {
            p.terms.k_h = 1e-3 * c.k;
            p.terms.play = 0.1;
        }
        ModelClass::RegulatorLag => p.terms.input_lag = 0.05,
        _ => {}
    }
    p
}

struct Problem<'a> {
    trials: &'a [&'a Trial],
    /// Each trial's median ψ (rad).
    psi: Vec<f64>,
    /// The data residuals at `x`, kept by `residuals` for the Jacobian's base point.
    cache: std::cell::RefCell<Option<(DVector<f64>, Vec<f64>)>>,
    opts: FitOptions,
    /// The terms the class does not fit, held at the start's.
    held: Terms,
    x: DVector<f64>,
    x0: DVector<f64>,
    n_data: usize,
}

impl Problem<'_> {
    fn params(&self, x: &DVector<f64>) -> Params {
        params_of(self.opts.class, x, &self.held)
    }

    /// The data residuals at `x`: the last point's are reused (LM asks for the residuals and then the Jacobian at
    /// the same point, a fifth of the simulations).
    fn data_residuals(&self, x: &DVector<f64>) -> Option<Vec<f64>> {
        if let Some((cx, r)) = &*self.cache.borrow()
            && cx == x
        {
            return Some(r.clone());
        }
        let r = self.simulate_residuals(x)?;
        *self.cache.borrow_mut() = Some((x.clone(), r.clone()));
        Some(r)
    }

    fn simulate_residuals(&self, x: &DVector<f64>) -> Option<Vec<f64>> {
        let p = self.params(x);
        let mut r = Vec::with_capacity(self.n_data);
        for (tr, &psi) in self.trials.iter().zip(&self.psi) {
            let sim = simulate_theta_at(tr, psi, &p, &self.opts);
            for (a, b) in sim.iter().zip(&tr.theta) {
                // A simulation that diverged costs DIVERGED per row: LM rejects the step and shrinks its trust
                // region instead of stopping the fit (the hysteresis class's first steps can overshoot that far).
                r.push(if a.is_finite() { (a - b).clamp(-DIVERGED, DIVERGED) } else { DIVERGED });
            }
        }
        Some(r)
    }

    fn all_residuals(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        let mut r = self.data_residuals(x)?;
        let w = (self.opts.ridge * self.n_data as f64).sqrt();
        for j in 0..x.len() {
            r.push(w * (x[j] - self.x0[j]));
        }
        Some(DVector::from_vec(r))
    }

    fn data_jacobian(&self, x: &DVector<f64>) -> Option<DMatrix<f64>> {
        let base = self.data_residuals(x)?;
        let mut j = DMatrix::<f64>::zeros(base.len(), x.len());
        for c in 0..x.len() {
            let h = 1e-6;
            let mut xp = x.clone();
            xp[c] += h;
            let rp = self.simulate_residuals(&xp)?;
            for (i, (a, b)) in rp.iter().zip(&base).enumerate() {
                j[(i, c)] = (a - b) / h;
            }
        }
        Some(j)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x = clamp(self.opts.class, x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.all_residuals(&self.x)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let jd = self.data_jacobian(&self.x)?;
        let w = (self.opts.ridge * self.n_data as f64).sqrt();
        let (n, m) = (jd.nrows(), jd.ncols());
        let mut j = DMatrix::<f64>::zeros(n + m, m);
        j.view_mut((0, 0), (n, m)).copy_from(&jd);
        for c in 0..m {
            j[(n + c, c)] = w;
        }
        Some(j)
    }
}

/// Fits one parameter set of `opts.class` to all `trials` at once, from the static regression.
pub fn fit_trials(trials: &[&Trial], opts: &FitOptions) -> Fit {
    fit_trials_from(trials, opts, None)
}

/// [`fit_trials`] from `start` when given (a fit of the same class on related data: a trial's fit from the pooled
/// one takes a third of the iterations). The ridge pulls toward the start.
pub fn fit_trials_from(trials: &[&Trial], opts: &FitOptions, from: Option<Params>) -> Fit {
    let g = from.unwrap_or_else(|| start(opts.class, initial_guess(trials, opts)));
    let x0 = coordinates(opts.class, &g);
    let n_data = trials.iter().map(|t| t.t.len()).sum();
    let psi = trials.iter().map(|t| t.median_psi()).collect();
    let problem =
        Problem { trials, psi, cache: Default::default(), opts: *opts, held: g.terms, x: x0.clone(), x0, n_data };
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
    let x = problem.x.clone();
    let params = problem.params(&x);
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
    let m = x.len();
    let (condition_number, correlations) = match problem.data_jacobian(&x) {
        Some(j) => {
            let sv = j.clone().svd(false, false).singular_values;
            let (mx, mn) = (sv.max(), sv.min());
            let cond = if mn > 0.0 { mx / mn } else { f64::INFINITY };
            let jtj = j.transpose() * &j;
            let corr = match jtj.try_inverse() {
                Some(c) => {
                    (0..m).map(|a| (0..m).map(|b| c[(a, b)] / (c[(a, a)] * c[(b, b)]).sqrt()).collect()).collect()
                }
                None => vec![vec![f64::NAN; m]; m],
            };
            (cond, corr)
        }
        None => (f64::INFINITY, vec![vec![f64::NAN; m]; m]),
    };
    let rms_rad = (se / n.max(1) as f64).sqrt();
    Fit {
        params,
        rms_rad: if rms_rad.is_finite() { rms_rad } else { f64::INFINITY },
        fit_percent: fit_pct,
        condition_number,
        correlations,
        rss: if se.is_finite() { se } else { f64::INFINITY },
        rows: n,
        status,
        evaluations: report.number_of_evaluations,
    }
}
