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
    /// How much the RMS moves (psi), the smaller of the two sides, with the fill time constant halved and doubled,
    /// the vent's, and the delay 10 ms shorter (not below 0) and longer: what the record sees of each.
    pub rise_psi: [f64; 3],
    /// Whether the fill's and the vent's each raise the RMS by at least [`PRESSURE_NOISE_PSI`] (the delay's is
    /// reported, not tested: 10 ms of it moves the RMS little): a record whose command never falls (or never rises,
    /// or holds still) cannot tell the vent (the fill, either) time constant, and the grid's best is then any of
    /// many.
    pub resolved: bool,
}

impl RegulatorFit {
    /// Whether 10 ms of delay either way raises the RMS by at least [`PRESSURE_NOISE_PSI`]: the record pins its
    /// delay (to a row's interval), and the fitted value is a measurement rather than any point of a flat valley.
    pub fn delay_pinned(&self) -> bool {
        self.rise_psi[2] >= PRESSURE_NOISE_PSI
    }
}

/// The yardstick of [`RegulatorFit::resolved`] (psi): the default capture's pressure-sensing noise, 3·10⁻⁴ MPa.
pub const PRESSURE_NOISE_PSI: f64 = 3e-4 / MPA_PER_PSI;

/// Two log times closer than this are the same instant (s): a CSV's times have six decimals, an MCAP's are
/// nanoseconds, so the same tick reads 0.03 from one and 0.030000000000000002 from the other. A delay on the grid
/// that puts a row's command instant exactly on an earlier row (20 ms on 10-ms rows) then gives one model whichever
/// way the log was written: before, the rig's tick log of one run fitted 15 ms as a CSV and 20 ms as an MCAP.
pub const SAME_INSTANT_S: f64 = 1e-6;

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
    let (t, meas) = (&r.t, &r.measured);
    if t.len() < 2 {
        return f64::INFINITY;
    }
    let (mut se, mut n) = (0.0, 0usize);
    lag_model(t, &r.commanded, meas[0], reg, |i, p| {
        se += ((p - meas[i]) / MPA_PER_PSI).powi(2);
        n += 1;
    });
    (se / n.max(1) as f64).sqrt()
}

/// The lag model from `p0` at `t[0]`, driven by the commands `cmd` issued at `t`, integrated exactly between rows:
/// `each(i, p)` is given its pressure at `t[i]`, i ≥ 1. What [`rms_of`] compares with the log, and what the tests'
/// records are made of.
fn lag_model(t: &[f64], cmd: &[f64], p0: f64, reg: &Regulator, mut each: impl FnMut(usize, f64)) {
    let mut p = p0;
    let mut j = 0usize;
    for i in 1..t.len() {
        // The command in force over (t_{i−1}, t_i] is the last one issued at or before t_{i−1} − delay (to within
        // [`SAME_INSTANT_S`]).
        let tc = t[i - 1] - reg.delay + SAME_INSTANT_S;
        while j + 1 < t.len() && t[j + 1] <= tc {
            j += 1;
        }
        let c = if t[j] <= tc { cmd[j] } else { cmd[0] };
        let c = c.clamp(reg.p_min, reg.p_max);
        let tau = if c > p { reg.tau_fill } else { reg.tau_vent };
        p = c + (p - c) * (-(t[i] - t[i - 1]) / tau).exp();
        each(i, p);
    }
}

/// Per log (its name and fit), fill, vent, delay and RMS as a text table.
pub fn text_table(fits: &[(String, RegulatorFit)]) -> String {
    let mut s = format!("{:<50} {:>9} {:>9} {:>9} {:>10}\n", "log", "fill (s)", "vent (s)", "delay (s)", "rms (psi)");
    for (f, r) in fits {
        s.push_str(&format!("{f:<50} {:>9.2} {:>9.2} {:>9.3} {:>10.3}", r.tau_fill, r.tau_vent, r.delay, r.rms_psi));
        if !r.resolved {
            s.push_str("  (unresolved: the log does not pin its fill or vent)");
        }
        // The delay is not part of `resolved`, but a value the record does not pin is said to be one.
        if !r.delay_pinned() {
            s.push_str("  (delay not pinned: 10 ms either way moves the RMS by less than the sensing noise)");
        }
        s.push('\n');
    }
    s
}

/// Grid search: τ_fill, τ_vent in 0.1…1.5 s by 0.05 s, delay 0…40 ms by 5 ms; clamps from `base`. From the grid's
/// best, a descent on the same lattice goes on past the grid's edge (see [`fit_record`]).
pub fn fit(log: &AuthorsLog, base: &Regulator) -> RegulatorFit {
    fit_record(&PressureRecord::of_log(log), base)
}

/// The lattice the fit searches: delay steps of 5 ms, time-constant steps of 0.05 s.
const DELAY_STEP_S: f64 = 0.005;
const TAU_STEP_S: f64 = 0.05;
/// How far the descent past the grid may go, in lattice steps: delays to 0.5 s, time constants from 0.05 s to 6 s
/// (a regulator slower than that is not one a 100-Hz controller drives; a fit that stops there is unresolved, the
/// rise beyond it negative).
const DELAY_STEPS_MAX: i32 = 100;
const TAU_STEPS: (i32, i32) = (1, 120);

/// [`fit`] of a record: the grid's best, then a descent on the same lattice. The grid covers the regulators of the
/// authors' rig with room (fill 0.45–0.95 s, delay 0–30 ms); a lab's may be slower or later, and its best would sit
/// on the grid's edge. So from the grid's best the fit moves to the best of its lattice neighbours while one is strictly
/// better (along the delay, the neighbours up to one row interval away), up to [`DELAY_STEPS_MAX`] and
/// [`TAU_STEPS`]. Inside the grid no neighbour is better than the grid's best, so a best inside it is kept as it is.
pub fn fit_record(record: &PressureRecord, base: &Regulator) -> RegulatorFit {
    let at = |[d, f, v]: [i32; 3]| Regulator {
        tau_fill: f as f64 * TAU_STEP_S,
        tau_vent: v as f64 * TAU_STEP_S,
        delay: d as f64 * DELAY_STEP_S,
        ..*base
    };
    let mut best = (f64::INFINITY, [0, 0, 0]);
    for d in 0..=8 {
        for f in 2..=30 {
            for v in 2..=30 {
                let e = rms_of(record, &at([d, f, v]));
                if e < best.0 {
                    best = (e, [d, f, v]);
                }
            }
        }
    }
    let inside = |[d, f, v]: [i32; 3]| {
        (0..=DELAY_STEPS_MAX).contains(&d) && [f, v].iter().all(|x| (TAU_STEPS.0..=TAU_STEPS.1).contains(x))
    };
    // Delays within one row interval of each other are one model (the command each row takes is the same), so the
    // RMS is flat over such a run of lattice delays: the descent looks as far as one row interval along the delay.
    let mut dts: Vec<f64> = record.t.windows(2).map(|w| w[1] - w[0]).filter(|x| x.is_finite()).collect();
    dts.sort_by(f64::total_cmp);
    let row = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
    let reach = ((row / DELAY_STEP_S).ceil() as i32).clamp(1, DELAY_STEPS_MAX);
    while best.0.is_finite() {
        let mut next = best;
        for dd in -reach..=reach {
            for df in -1..=1 {
                for dv in -1..=1 {
                    let [d, f, v] = best.1;
                    let n = [d + dd, f + df, v + dv];
                    if n != best.1 && inside(n) {
                        let e = rms_of(record, &at(n));
                        if e < next.0 {
                            next = (e, n);
                        }
                    }
                }
            }
        }
        if next.1 == best.1 {
            break;
        }
        best = next;
    }
    let (rms_psi, r) = (best.0, if best.0.is_finite() { at(best.1) } else { *base });
    // The RMS's rise away from the best, the smaller of two sides (negative where the best is not a minimum: at the
    // grid's edge with a better value beyond it; a side that is the best itself, the delay at 0, does not count).
    let moved = |a: Regulator, b: Regulator| {
        let (ea, eb) = (rms_of(record, &a) - rms_psi, rms_of(record, &b) - rms_psi);
        if a == r {
            eb
        } else if b == r {
            ea
        } else {
            ea.min(eb)
        }
    };
    let rise_psi = [
        moved(Regulator { tau_fill: 0.5 * r.tau_fill, ..r }, Regulator { tau_fill: 2.0 * r.tau_fill, ..r }),
        moved(Regulator { tau_vent: 0.5 * r.tau_vent, ..r }, Regulator { tau_vent: 2.0 * r.tau_vent, ..r }),
        moved(Regulator { delay: (r.delay - 0.01).max(0.0), ..r }, Regulator { delay: r.delay + 0.01, ..r }),
    ];
    RegulatorFit {
        tau_fill: r.tau_fill,
        tau_vent: r.tau_vent,
        delay: r.delay,
        rms_psi,
        rise_psi,
        resolved: rise_psi[..2].iter().all(|x| *x >= PRESSURE_NOISE_PSI),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10-ms samples of the lag model itself driven by `command(t)` (the update of [`rms_of`]): its measured
    /// pressure is the model's, exactly.
    fn record_of(reg: &Regulator, seconds: f64, command: impl Fn(f64) -> f64) -> PressureRecord {
        let t: Vec<f64> = (0..(seconds / 0.01) as usize).map(|i| i as f64 * 0.01).collect();
        let commanded: Vec<f64> = t.iter().map(|&x| command(x)).collect();
        let mut measured = vec![commanded[0]];
        lag_model(&t, &commanded, commanded[0], reg, |_, p| measured.push(p));
        PressureRecord { t, commanded, measured }
    }

    /// One record's times as a CSV gives them (k·0.01 s, six decimals) and as an MCAP does (k·10⁷ ns · 10⁻⁹) fit
    /// the same regulator, at every delay of the grid: 20 ms on 10-ms rows, where each row's command instant falls on
    /// an earlier row, fitted 15 ms from one and 20 ms from the other before the times were compared to within
    /// [`SAME_INSTANT_S`].
    #[test]
    fn the_same_log_in_either_formats_times_fits_the_same_regulator() {
        // A command that changes every row, as a controller's does.
        let wave = |t: f64| 0.05 + 0.04 * (3.0 * t).sin() + 0.01 * (17.0 * t).sin();
        for ms in [0, 10, 15, 20, 30] {
            let truth = Regulator { tau_fill: 0.6, tau_vent: 0.3, delay: ms as f64 * 1e-3, ..Regulator::default() };
            let made = record_of(&truth, 8.0, wave);
            let csv = PressureRecord {
                t: (0..made.t.len()).map(|k| format!("{:.6}", k as f64 / 100.0).parse().unwrap()).collect(),
                ..made.clone()
            };
            let mcap = PressureRecord {
                t: (0..made.t.len()).map(|k| (k as u64 * 10_000_000) as f64 * 1e-9).collect(),
                ..made
            };
            assert!(csv.t.iter().zip(&mcap.t).any(|(a, b)| a != b), "the two forms of the times differ somewhere");
            for d in 0..=8 {
                let reg = Regulator { delay: d as f64 * 0.005, ..truth };
                // The rows' intervals differ by an ulp, so the RMS by rounding alone (10⁻¹⁴ psi here); a command
                // taken one row early or late moves it by 10⁻³ psi or more.
                let (a, b) = (rms_of(&csv, &reg), rms_of(&mcap, &reg));
                assert!((a - b).abs() < 1e-9, "delay {ms} ms, grid delay {} ms: {a} against {b}", 5 * d);
            }
            let (a, b) = (fit_record(&csv, &truth), fit_record(&mcap, &truth));
            assert_eq!((a.tau_fill, a.tau_vent, a.delay), (b.tau_fill, b.tau_vent, b.delay), "delay {ms} ms");
        }
    }

    /// The table says which logs do not pin their fill or vent, and which do not pin their delay.
    #[test]
    fn the_table_says_what_a_log_does_not_pin() {
        let fit = |resolved, delay_rise| RegulatorFit {
            tau_fill: 0.6,
            tau_vent: 0.4,
            delay: 0.02,
            rms_psi: 0.1,
            rise_psi: [0.2, 0.2, delay_rise],
            resolved,
        };
        let t = text_table(&[("a".into(), fit(true, 0.1)), ("b".into(), fit(false, 0.001))]);
        let rows: Vec<&str> = t.lines().skip(1).collect();
        assert!(!rows[0].contains('(') && rows[0].contains("0.020"), "{t}");
        assert!(rows[1].contains("unresolved") && rows[1].contains("delay not pinned"), "{t}");
    }

    /// A robot whose regulator is slower, or whose delay is longer, than the grid reaches (fill 2.4 s, vent 1.8 s,
    /// delay 70 ms, against the grid's 1.5 s and 40 ms) is fitted beyond it, its values found and resolved; before,
    /// the fit stopped at the grid's edge (1.5 s, 1.5 s, 40 ms) and called the log unresolved.
    #[test]
    fn a_regulator_beyond_the_grid_is_found_there() {
        let truth = Regulator { tau_fill: 2.4, tau_vent: 1.8, delay: 0.07, ..Regulator::default() };
        let step = |t: f64| if (1.0..9.0).contains(&t) { 0.1 } else { truth.p_min };
        let f = fit_record(&record_of(&truth, 20.0, step), &truth);
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // The delay to within the rows' 10 ms: every delay in (60, 70] ms takes the same command each row.
        assert!(near(f.tau_fill, 2.4) && near(f.tau_vent, 1.8) && (f.delay - 0.07).abs() < 0.01 + 1e-9, "{f:?}");
        assert!(f.resolved && f.rms_psi < 1e-9, "{f:?}");
    }

    /// A command that steps up and back down gives the regulator that made the record back (its time constants on
    /// the grid), resolved; the record's rising half alone cannot tell the vent (the chamber never vents), nor a
    /// held command either time constant.
    #[test]
    fn a_record_resolves_what_its_command_exercises() {
        let truth = Regulator { tau_fill: 0.6, tau_vent: 0.3, delay: 0.01, ..Regulator::default() };
        let step = |t: f64| if (1.0..4.0).contains(&t) { 0.1 } else { truth.p_min };
        let f = fit_record(&record_of(&truth, 8.0, step), &truth);
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // The delay to within the 10-ms sampling: 5 and 10 ms put each command in force at the same sample.
        assert!(near(f.tau_fill, 0.6) && near(f.tau_vent, 0.3) && f.rms_psi < 1e-9, "{f:?}");
        assert!((f.delay - 0.01).abs() <= 0.005 + 1e-12, "{f:?}");
        assert!(f.resolved && f.rise_psi[..2].iter().all(|r| *r > 10.0 * PRESSURE_NOISE_PSI), "{f:?}");
        let rising = fit_record(&record_of(&truth, 3.5, step), &truth);
        assert!(near(rising.tau_fill, 0.6) && rising.rise_psi[0] > PRESSURE_NOISE_PSI, "{rising:?}");
        assert!(!rising.resolved && rising.rise_psi[1].abs() < 1e-12, "{rising:?}");
        let held = fit_record(&record_of(&truth, 3.0, |_| 0.05), &truth);
        assert!(!held.resolved, "{held:?}");
    }
}
