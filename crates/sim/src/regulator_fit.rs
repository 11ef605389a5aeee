//! Fitting the regulator-and-chamber model (first-order lag with separate fill and vent time constants and a
//! transport delay, SPEC §7) to the commanded → measured chamber-1 pressure of a closed-loop log.

use serde::Serialize;
use softsmart_data::{AuthorsLog, MPA_PER_PSI, Trace};

use crate::plant::Regulator;

/// The best fit on one log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RegulatorFit {
    /// Fill time constant (s).
    pub tau_fill: f64,
    /// Vent time constant (s).
    pub tau_vent: f64,
    /// Transport delay (s).
    pub delay: f64,
    /// RMS of simulated − measured chamber-1 pressure (psi).
    pub rms_psi: f64,
}

/// Chamber 1's commanded and measured pressure over time (s, MPa): what the fit reads from a log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PressureRecord {
    /// Time (s).
    pub t: Vec<f64>,
    /// Commanded p1 (MPa).
    pub commanded: Vec<f64>,
    /// Measured p1 (MPa).
    pub measured: Vec<f64>,
}

impl PressureRecord {
    /// From an authors' log (closed or open loop).
    pub fn of_log(log: &AuthorsLog) -> Self {
        let r = &log.rows;
        Self {
            t: r.iter().map(|x| x.t).collect(),
            commanded: r.iter().map(|x| x.p_cmd[0]).collect(),
            measured: r.iter().map(|x| x.p_meas[0]).collect(),
        }
    }

    /// From a trace: the rig's tick log (its p1 the measured pressure the controller read) or any trace.
    pub fn of_trace(trace: &Trace) -> Self {
        let r = &trace.rows;
        Self {
            t: r.iter().map(|x| x.t).collect(),
            commanded: r.iter().map(|x| x.p1_cmd).collect(),
            measured: r.iter().map(|x| x.p1).collect(),
        }
    }
}

/// Reads chamber 1's pressures from a log at `path`: the rig's tick log (MCAP, or CSV) or a trace, else an authors'
/// log; at least two rows, or an error naming the file.
pub fn read_record(path: &std::path::Path) -> Result<PressureRecord, crate::SimError> {
    let record = match softsmart_data::log_format(path) {
        // An authors' log may be open loop (no θ_d, so no trace): read as a log.
        softsmart_data::LogFormat::Authors => {
            PressureRecord::of_log(&softsmart_data::read_authors_log(path, &Default::default())?)
        }
        _ => PressureRecord::of_trace(&softsmart_data::read_any_trace(path, false)?.0),
    };
    if record.t.len() < 2 {
        let message = format!("{} rows: expected at least two to fit the regulator", record.t.len());
        return Err(crate::SimError::Scenario { file: path.display().to_string(), message });
    }
    Ok(record)
}

/// RMS error (psi) of the lag model on the log's commanded (clamped to the regulator's range) and measured p1.
/// The model is integrated exactly between rows: p ← c + (p − c)·exp(−Δt/τ).
pub fn rms(log: &AuthorsLog, reg: &Regulator) -> f64 {
    rms_of(&PressureRecord::of_log(log), reg)
}

/// [`rms`] of a record; +∞ for one of fewer than two samples (nothing to fit).
pub fn rms_of(r: &PressureRecord, reg: &Regulator) -> f64 {
    let (t, cmd, meas) = (&r.t, &r.commanded, &r.measured);
    if t.len() < 2 {
        return f64::INFINITY;
    }
    let mut p = meas[0];
    let (mut se, mut n) = (0.0, 0usize);
    let mut j = 0usize;
    for i in 1..t.len() {
        // The command in force over (t_{i−1}, t_i] is the last one issued at or before t_{i−1} − delay.
        let tc = t[i - 1] - reg.delay;
        while j + 1 < t.len() && t[j + 1] <= tc {
            j += 1;
        }
        let c = if t[j] <= tc { cmd[j] } else { cmd[0] };
        let c = c.clamp(reg.p_min, reg.p_max);
        let tau = if c > p { reg.tau_fill } else { reg.tau_vent };
        p = c + (p - c) * (-(t[i] - t[i - 1]) / tau).exp();
        se += ((p - meas[i]) / MPA_PER_PSI).powi(2);
        n += 1;
    }
    (se / n.max(1) as f64).sqrt()
}

/// Per log (its name and fit), fill, vent, delay and RMS as a text table.
pub fn text_table(fits: &[(String, RegulatorFit)]) -> String {
    let mut s = format!("{:<50} {:>9} {:>9} {:>9} {:>10}\n", "log", "fill (s)", "vent (s)", "delay (s)", "rms (psi)");
    for (f, r) in fits {
        s.push_str(&format!("{f:<50} {:>9.2} {:>9.2} {:>9.3} {:>10.3}\n", r.tau_fill, r.tau_vent, r.delay, r.rms_psi));
    }
    s
}

/// Grid search: τ_fill, τ_vent in 0.1…1.5 s by 0.05 s, delay 0…40 ms by 5 ms; clamps from `base`.
pub fn fit(log: &AuthorsLog, base: &Regulator) -> RegulatorFit {
    fit_record(&PressureRecord::of_log(log), base)
}

/// [`fit`] of a record.
pub fn fit_record(record: &PressureRecord, base: &Regulator) -> RegulatorFit {
    let mut best =
        RegulatorFit { tau_fill: base.tau_fill, tau_vent: base.tau_vent, delay: base.delay, rms_psi: f64::INFINITY };
    for d in 0..=8 {
        for f in 2..=30 {
            for v in 2..=30 {
                let reg = Regulator {
                    tau_fill: f as f64 * 0.05,
                    tau_vent: v as f64 * 0.05,
                    delay: d as f64 * 0.005,
                    ..*base
                };
                let e = rms_of(record, &reg);
                if e < best.rms_psi {
                    best =
                        RegulatorFit { tau_fill: reg.tau_fill, tau_vent: reg.tau_vent, delay: reg.delay, rms_psi: e };
                }
            }
        }
    }
    best
}
