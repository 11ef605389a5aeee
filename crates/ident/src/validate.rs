//! Model validation on a trial: output-error fit %, RMSE, and the forward-kinematics error of the top-plate
//! position, extended model vs PCC (the paper's Fig. 3 claim: under 3 %).

use serde::Serialize;
use softsmart_model::{OffsetModel, Triangle, top_position};

use crate::Trial;
use crate::fit::{FitOptions, Params, fit_percent, simulate_theta};

/// One trial validated. Keys as in `validate --json`.
#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    /// The trial's file.
    pub file: String,
    /// NRMSE fit % of the simulated θ.
    pub fit_percent: f64,
    /// RMSE of the simulated θ (rad).
    pub rmse_rad: f64,
    /// Mean ‖p_FK(θ, ψ) − p_measured‖ / mean ‖p_measured‖ with the extended model; NaN where the log has no top
    /// positions (a rig's tick log).
    pub fk_error_extended: f64,
    /// The same with PCC (r = 0).
    pub fk_error_pcc: f64,
}

/// The validations as `softsmart validate` prints them.
pub fn validation_text(v: &[Validation]) -> String {
    use std::fmt::Write;
    let mut s = format!("{:<44} {:>8} {:>10} {:>12} {:>10}\n", "trial", "fit %", "RMSE rad", "FK ext. %", "FK PCC %");
    for v in v {
        let name = softsmart_data::metrics::tail(&v.file, 44);
        let (ext, pcc) = (100.0 * v.fk_error_extended, 100.0 * v.fk_error_pcc);
        let fk = |x: f64| if x.is_nan() { "-".to_string() } else { format!("{x:.2}") };
        let _ = writeln!(s, "{name:<44} {:>8.1} {:>10.4} {:>12} {:>10}", v.fit_percent, v.rmse_rad, fk(ext), fk(pcc));
    }
    s
}

/// Validates `p` on `trial`.
pub fn validate_trial(trial: &Trial, p: &Params, opts: &FitOptions) -> (Validation, Vec<f64>) {
    let sim = simulate_theta(trial, p, opts);
    let n = trial.t.len() as f64;
    let rmse = (sim.iter().zip(&trial.theta).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n).sqrt();
    let offset = OffsetModel { triangle: opts.triangle, sign: opts.sign, ..OffsetModel::default() };
    // The forward kinematics against the measured top plate, where the log has it (NaN: a rig's tick log has θ
    // and ψ only).
    let fk = |tri: Triangle| {
        if trial.top.is_empty() {
            return f64::NAN;
        }
        let o = OffsetModel { triangle: tri, ..offset };
        let (mut err, mut norm) = (0.0, 0.0);
        for i in 0..trial.t.len() {
            let (psi, th) = (trial.psi[i], trial.theta[i]);
            let q = top_position(opts.geometry.length, psi, th, o.signed_offset(&opts.geometry, psi, th));
            let m = trial.top[i];
            err += ((q[0] - m[0]).powi(2) + (q[1] - m[1]).powi(2) + (q[2] - m[2]).powi(2)).sqrt();
            norm += (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        }
        err / norm
    };
    let v = Validation {
        file: trial.file.clone(),
        fit_percent: fit_percent(&trial.theta, &sim),
        rmse_rad: rmse,
        fk_error_extended: fk(opts.triangle),
        fk_error_pcc: fk(Triangle::Pcc),
    };
    (v, sim)
}
