//! Fitting the regulator-and-chamber model (first-order lag with separate fill and vent time constants and a
//! transport delay, SPEC §7) to the commanded → measured chamber-1 pressure of a closed-loop log.

use serde::Serialize;
use softsmart_data::{AuthorsLog, MPA_PER_PSI};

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

/// RMS error (psi) of the lag model on the log's commanded (clamped to the regulator's range) and measured p1.
/// The model is integrated exactly between rows: p ← c + (p − c)·exp(−Δt/τ).
pub fn rms(log: &AuthorsLog, reg: &Regulator) -> f64 {
    let rows = &log.rows;
    let mut p = rows[0].p_meas[0];
    let (mut se, mut n) = (0.0, 0usize);
    let mut j = 0usize;
    for i in 1..rows.len() {
        // The command in force over (t_{i−1}, t_i] is the last one issued at or before t_{i−1} − delay.
        let tc = rows[i - 1].t - reg.delay;
        while j + 1 < rows.len() && rows[j + 1].t <= tc {
            j += 1;
        }
        let c = if rows[j].t <= tc { rows[j].p_cmd[0] } else { rows[0].p_cmd[0] };
        let c = c.clamp(reg.p_min, reg.p_max);
        let tau = if c > p { reg.tau_fill } else { reg.tau_vent };
        p = c + (p - c) * (-(rows[i].t - rows[i - 1].t) / tau).exp();
        se += ((p - rows[i].p_meas[0]) / MPA_PER_PSI).powi(2);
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
                let e = rms(log, &reg);
                if e < best.rms_psi {
                    best =
                        RegulatorFit { tau_fill: reg.tau_fill, tau_vent: reg.tau_vent, delay: reg.delay, rms_psi: e };
                }
            }
        }
    }
    best
}
