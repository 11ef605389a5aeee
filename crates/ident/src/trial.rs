//! An identification trial: time, measured θ and ψ (from the poses), measured pressures, top position.

use softsmart_data::{AuthorsLog, RigTick, SkippedLine};
use softsmart_model::pressure_map;

use crate::IdentError;

/// u = R(ψ)·p (MPa) for the map `m` = R(ψ) (`softsmart_model::pressure_map`) and the chamber pressures `p`.
fn mapped(m: [f64; 3], p: [f64; 3]) -> f64 {
    m[0] * p[0] + m[1] * p[1] + m[2] * p[2]
}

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
    /// Top-plate centre relative to the base, base frame (m); empty when the log has no positions (a rig's tick
    /// log holds θ and ψ only).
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
            tr.u.push(mapped(m, r.p_meas));
            tr.u_cmd.push(mapped(m, r.p_cmd));
            tr.top.push([r.top[0] - r.base[0], r.top[1] - r.base[1], r.top[2] - r.base[2]]);
        }
        Ok(tr)
    }

    /// From a planar rig's tick log ([`softsmart_data::read_rig_ticks`]: `softsmart rig controller --mcap`, as
    /// of an open-loop `[excitation]`): θ and ψ as measured, u from the measured pressures, the ticks the task
    /// vented for a stale pose or a failed step left out. No top positions.
    pub fn from_rig_ticks(file: &str, ticks: &[RigTick]) -> Result<Self, IdentError> {
        let mut tr = Trial::empty(file);
        for k in ticks.iter().filter(|k| k.status == 0) {
            let m = pressure_map(k.psi);
            tr.t.push(k.trace.t);
            tr.theta.push(k.trace.theta_measured);
            tr.psi.push(k.psi);
            tr.u.push(mapped(m, k.pressures));
            tr.u_cmd.push(mapped(m, k.command));
        }
        if tr.t.len() < 50 {
            return Err(IdentError::Trial {
                file: file.into(),
                message: format!("{} controlled ticks: expected at least 50", tr.t.len()),
            });
        }
        Ok(tr)
    }

    /// Reads a trial from `path`: a planar rig's tick log in MCAP (its `\x89MCAP` magic), else an authors' log
    /// (SPEC §9; with `skip_malformed`, malformed rows are skipped and returned).
    pub fn read(path: &std::path::Path, skip_malformed: bool) -> Result<(Self, Vec<SkippedLine>), IdentError> {
        let file = path.display().to_string();
        let format = softsmart_data::log_format(path);
        if format == softsmart_data::LogFormat::Mcap {
            return Ok((Trial::from_rig_ticks(&file, &softsmart_data::read_rig_ticks(path)?)?, Vec::new()));
        }
        if format == softsmart_data::LogFormat::TraceCsv {
            return Err(IdentError::Trial {
                file,
                message: "a trace or CSV tick log holds no ψ and no p2, p3: expected the rig's MCAP tick log \
                          (`softsmart rig controller --mcap`, as of an open-loop [excitation]) or the authors' \
                          open-loop format (SPEC §9)"
                    .into(),
            });
        }
        let opts = softsmart_data::ReadOptions { skip_malformed, ..Default::default() };
        let log = softsmart_data::read_authors_log(path, &opts)?;
        Ok((Trial::from_log(&log)?, log.skipped))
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
            top: if self.top.is_empty() { vec![] } else { idx.iter().map(|&i| self.top[i]).collect() },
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

#[cfg(test)]
mod tests {
    use super::*;
    use softsmart_data::TraceRow;

    fn tick(i: usize, status: u8) -> RigTick {
        let t = 0.01 * i as f64;
        let row = TraceRow {
            t,
            theta: -0.2,
            theta_measured: -0.2 - 0.001 * t,
            theta_d: -0.2,
            theta_a: -0.2,
            p1_cmd: 0.1,
            p1: 0.09,
            tau_hat: 0.0,
            mode: 0,
            contact_force: None,
        };
        RigTick { trace: row, psi: 5.3, pressures: [0.09, 0.006, 0.007], command: [0.1, 0.006, 0.006], status }
    }

    /// A rig's ticks make a trial of the controlled ones: θ as measured, u = R(ψ)·p of the measured and of the
    /// commanded pressures; the ticks the task vented are left out, and too few controlled ticks are refused.
    #[test]
    fn a_rig_log_makes_a_trial_of_its_controlled_ticks() {
        let ticks: Vec<RigTick> = (0..100).map(|i| tick(i, u8::from(i % 10 == 3))).collect();
        let tr = Trial::from_rig_ticks("log.mcap", &ticks).unwrap();
        assert_eq!(tr.t.len(), 90);
        assert!(tr.t.iter().all(|t| ((t * 100.0).round() as usize) % 10 != 3));
        let m = pressure_map(5.3);
        assert_eq!(tr.u[0], m[0] * 0.09 + m[1] * 0.006 + m[2] * 0.007);
        assert_eq!(tr.u_cmd[0], m[0] * 0.1 + m[1] * 0.006 + m[2] * 0.006);
        assert_eq!((tr.theta[1], tr.psi[1]), (-0.2 - 0.001 * 0.01, 5.3));
        assert!(tr.top.is_empty() && tr.slice(0.2, 0.5).top.is_empty());
        let few: Vec<RigTick> = (0..60).map(|i| tick(i, u8::from(i >= 40))).collect();
        let e = Trial::from_rig_ticks("log.mcap", &few).unwrap_err();
        assert_eq!(e.to_string(), "log.mcap: 40 controlled ticks: expected at least 50");
    }
}
