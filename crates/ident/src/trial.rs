//! An identification trial: time, measured θ and ψ (from the poses), measured pressures, top position.

use softsmart_data::AuthorsLog;
use softsmart_model::pressure_map;

use crate::IdentError;

/// One excitation trial, in SI units and the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Source file.
    pub file: String,
    /// Time (s), strictly increasing.
    pub t: Vec<f64>,
    /// Measured θ (rad).
    pub theta: Vec<f64>,
    /// Measured ψ (rad).
    pub psi: Vec<f64>,
    /// Input u = R(ψ)·p_meas (MPa).
    pub u: Vec<f64>,
    /// The commanded input R(ψ)·p_cmd (MPa), for the regulator-lag class; empty when the trial has none.
    pub u_cmd: Vec<f64>,
    /// Top-plate centre relative to the base, base frame (m).
    pub top: Vec<[f64; 3]>,
}

impl Trial {
    /// A trial of `file` with no rows yet.
    pub fn empty(file: &str) -> Self {
        Trial { file: file.into(), t: vec![], theta: vec![], psi: vec![], u: vec![], u_cmd: vec![], top: vec![] }
    }

    /// From an authors' log (open or closed loop): θ and ψ from the poses, u from the measured pressures.
    pub fn from_log(log: &AuthorsLog) -> Result<Self, IdentError> {
        if log.rows.len() < 50 {
            return Err(IdentError::Trial {
                file: log.file.clone(),
                message: format!("{} rows: expected at least 50", log.rows.len()),
            });
        }
        let mut tr = Trial::empty(&log.file);
        for r in &log.rows {
            let m = pressure_map(r.psi);
            tr.t.push(r.t);
            tr.theta.push(r.theta_pose);
            tr.psi.push(r.psi);
            tr.u.push(m[0] * r.p_meas[0] + m[1] * r.p_meas[1] + m[2] * r.p_meas[2]);
            tr.u_cmd.push(m[0] * r.p_cmd[0] + m[1] * r.p_cmd[1] + m[2] * r.p_cmd[2]);
            tr.top.push([r.top[0] - r.base[0], r.top[1] - r.base[1], r.top[2] - r.base[2]]);
        }
        Ok(tr)
    }

    /// The rows with `a <= t < b`, as a trial of their own.
    pub fn slice(&self, a: f64, b: f64) -> Trial {
        let idx: Vec<usize> = (0..self.t.len()).filter(|&i| self.t[i] >= a && self.t[i] < b).collect();
        Trial {
            file: self.file.clone(),
            t: idx.iter().map(|&i| self.t[i]).collect(),
            theta: idx.iter().map(|&i| self.theta[i]).collect(),
            psi: idx.iter().map(|&i| self.psi[i]).collect(),
            u: idx.iter().map(|&i| self.u[i]).collect(),
            u_cmd: if self.u_cmd.is_empty() { vec![] } else { idx.iter().map(|&i| self.u_cmd[i]).collect() },
            top: idx.iter().map(|&i| self.top[i]).collect(),
        }
    }

    /// Its first and second halves in time.
    pub fn halves(&self) -> (Trial, Trial) {
        let mid = 0.5 * (self.t[0] + self.t[self.t.len() - 1]);
        (self.slice(f64::NEG_INFINITY, mid), self.slice(mid, f64::INFINITY))
    }

    /// Median ψ (rad).
    pub fn median_psi(&self) -> f64 {
        let mut v = self.psi.clone();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
}
