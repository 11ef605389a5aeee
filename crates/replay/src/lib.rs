#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

use serde::Serialize;
use softsmart_control::{
    Command, ControlError, ControlTask, ControllerKind, Mode, Pose, RefSample, ReferenceOrigin, Settings, TaskSettings,
    TaskStatus, Telemetry,
};
use softsmart_data::{AuthorsLog, LogKind, MPA_PER_PSI};

/// The replay crate's one error type.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// Only closed-loop logs hold θ_d.
    #[error(
        "{file}: an open-loop log has no desired angle to replay against (expected the 32-column closed-loop layout)"
    )]
    NotClosedLoop {
        /// The log.
        file: String,
    },
    /// The controller refused a step.
    #[error("{file}:{line}: controller step failed: {error}")]
    Step {
        /// The log.
        file: String,
        /// 1-based line of the row being replayed.
        line: usize,
        /// Why (not `source`: the message holds it, and an error chain would print it twice).
        error: ControlError,
    },
    /// The settings are invalid.
    #[error("settings: {0}")]
    Settings(ControlError),
    /// Two rows further apart than [`ReplayOptions::max_gap_s`], with ticks interpolated between them.
    #[error(
        "{file}:{line}: t = {t} s comes {gap_s} s after the previous row's {previous_t} s: expected rows at most \
         {max_gap_s} s apart, since the replay would run {ticks} controller ticks on measurements interpolated across \
         the gap (a log with gaps: raise the limit, or replay one tick per row)"
    )]
    Gap {
        /// The log.
        file: String,
        /// 1-based line of the row after the gap.
        line: usize,
        /// Its time (s).
        t: f64,
        /// The previous row's time (s).
        previous_t: f64,
        /// t − previous_t (s).
        gap_s: f64,
        /// The limit (s).
        max_gap_s: f64,
        /// The ticks the gap would have taken.
        ticks: f64,
    },
    /// An option is out of range.
    #[error("replay option {field} = {value:?}: expected {expected}")]
    InvalidOption {
        /// Which.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
}

/// How many controller ticks to run per log row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TicksPerRow {
    /// round(Δt / period), at least 1, on interpolated measurements (default).
    #[default]
    Auto,
    /// One tick per row, with the row's Δt.
    One,
}

/// Replay options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Ticks per row.
    pub ticks_per_row: TicksPerRow,
    /// Longest time between two rows that [`TicksPerRow::Auto`] fills with interpolated ticks (s). **Choice**: 1 s,
    /// 100 ticks at 100 Hz. Across a longer gap the logger lost the run, and filling it would feed the controller
    /// measurements no sensor saw, for as long as the gap lasts: a 10⁶-s clock jump took 10⁸ ticks and 20 s.
    pub max_gap_s: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self { ticks_per_row: TicksPerRow::Auto, max_gap_s: 1.0 }
    }
}

impl ReplayOptions {
    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ReplayError> {
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(ReplayError::InvalidOption {
                field: "max_gap_s",
                value: self.max_gap_s,
                expected: "a finite time > 0 s",
            });
        }
        Ok(())
    }
}

/// One replayed row: what was logged beside what the replay computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplayRow {
    /// Log time (s).
    pub t: f64,
    /// 1-based line in the log.
    pub line: usize,
    /// Logged θ (rad).
    pub theta: f64,
    /// Logged θ_d (rad).
    pub theta_d: f64,
    /// Logged mode code.
    pub log_mode: u8,
    /// Replay mode code.
    pub replay_mode: u8,
    /// Logged τ̂ (N·m).
    pub log_tau_hat: f64,
    /// Replay τ̂ after the tick's updates (N·m).
    pub replay_tau_hat: f64,
    /// Logged θ_a (rad).
    pub log_theta_a: f64,
    /// Replay θ_a (rad).
    pub replay_theta_a: f64,
    /// Logged u_eq, u_s, u_n (columns 25–27; zero where the log left them out).
    pub log_u_eq: f64,
    /// Logged u_s.
    pub log_u_s: f64,
    /// Logged u_n.
    pub log_u_n: f64,
    /// Logged commanded p1 (psi).
    pub log_p1_psi: f64,
    /// Replay commanded p1 after the clamp (psi).
    pub replay_p1_psi: f64,
    /// Logged p1 before the clamp (psi).
    pub log_p1_unclamped_psi: f64,
    /// Replay p1 before the clamp (psi).
    pub replay_p1_unclamped_psi: f64,
    /// Replay σ (rad/s).
    pub sigma: f64,
    /// Replay θ̇ estimate (rad/s).
    pub theta_dot: f64,
    /// Replay u_eq, u_s, u_n, u (MPa).
    pub u_eq: f64,
    /// Replay u_s.
    pub u_s: f64,
    /// Replay u_n.
    pub u_n: f64,
    /// Replay u.
    pub u: f64,
}

/// The agreement between replay and log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// The log.
    pub file: String,
    /// Which controller was replayed.
    pub controller: &'static str,
    /// For the SMC: which bound factor of eq. 7 the run used and whether η was recomputed each step.
    pub eta_bound: Option<String>,
    /// Rows replayed.
    pub rows: usize,
    /// Controller ticks run.
    pub ticks: usize,
    /// Fraction of rows in the logged mode.
    pub mode_agreement: f64,
    /// Fraction of rows where "not tracking" agrees.
    pub contact_agreement: f64,
    /// First tracking → compliance in the log (s), if any.
    pub first_detection_log_s: Option<f64>,
    /// First tracking → compliance in the replay (s), if any.
    pub first_detection_replay_s: Option<f64>,
    /// Log rows between the two first detections (replay − log), if both exist.
    pub first_detection_row_offset: Option<i64>,
    /// RMS of replay τ̂ − logged τ̂ (N·m).
    pub tau_hat_rms_diff_nm: f64,
    /// Standard deviation of the replay's τ̂ over the rows it spent in tracking (N·m): the observer's spread in free
    /// motion, which a contact threshold must clear (issue 12, item 4).
    pub tau_hat_tracking_sd_nm: f64,
    /// The 99th percentile of |τ̂| over those rows (N·m).
    pub tau_hat_tracking_p99_nm: f64,
    /// RMS of replay − logged commanded p1 after the clamp (psi).
    pub p1_rms_diff_psi: f64,
    /// RMS of replay − logged p1 before the clamp (psi).
    pub p1_unclamped_rms_diff_psi: f64,
}

/// A finished replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Row by row.
    pub rows: Vec<ReplayRow>,
    /// The agreement.
    pub summary: ReplaySummary,
}

fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + (b - a) * w
}

/// Replays `kind` with `settings` over a closed-loop log.
pub fn replay(
    log: &AuthorsLog,
    kind: ControllerKind,
    settings: &Settings,
    opts: &ReplayOptions,
) -> Result<Replay, ReplayError> {
    opts.validate()?;
    if log.kind != LogKind::ClosedLoop {
        return Err(ReplayError::NotClosedLoop { file: log.file.clone() });
    }
    // The one control task every runner uses; replay gives it the logged θ_d, and every row's pose is fresh.
    let mut ctl = ControlTask::new(
        kind,
        settings,
        None,
        TaskSettings { origin: ReferenceOrigin::Absolute, ..TaskSettings::default() },
    )
    .map_err(ReplayError::Settings)?;
    // τ̂ is in column 31 in the SMART logs and in column 28 (the "outer" one) in the SMC+NDOB logs.
    let closed = |r: &softsmart_data::AuthorsRow| r.closed.expect("closed-loop rows carry the controller columns");
    let tau_in_outer = log.rows.iter().all(|r| closed(r).tau_hat == 0.0);
    let mut out_rows = Vec::with_capacity(log.rows.len());
    let mut ticks = 0usize;
    let mut prev: Option<(f64, f64, f64, f64, [f64; 3])> = None; // t, θ, θ_d, ψ, p
    for row in &log.rows {
        let c = closed(row);
        let now = (row.t, c.theta, c.theta_d, row.psi, row.p_meas);
        let theta_dot_d = match prev {
            Some(p) => (now.2 - p.2) / (now.0 - p.0),
            None => 0.0,
        };
        let n = match (prev, opts.ticks_per_row) {
            (Some(p), TicksPerRow::Auto) => {
                let gap_s = now.0 - p.0;
                if gap_s > opts.max_gap_s {
                    return Err(ReplayError::Gap {
                        file: log.file.clone(),
                        line: row.line,
                        t: now.0,
                        previous_t: p.0,
                        gap_s,
                        max_gap_s: opts.max_gap_s,
                        ticks: (gap_s / settings.period).round(),
                    });
                }
                ((gap_s / settings.period).round() as usize).max(1)
            }
            _ => 1,
        };
        let mut last: Option<(Telemetry, Command)> = None;
        for j in 1..=n {
            let (t, theta, theta_d, psi, p) = match prev {
                Some(p) if n > 1 => {
                    let w = j as f64 / n as f64;
                    let pr = [lerp(p.4[0], now.4[0], w), lerp(p.4[1], now.4[1], w), lerp(p.4[2], now.4[2], w)];
                    (lerp(p.0, now.0, w), lerp(p.1, now.1, w), lerp(p.2, now.2, w), lerp(p.3, now.3, w), pr)
                }
                _ => now,
            };
            let pose = Pose { received: t, theta, psi };
            let r = RefSample { theta: theta_d, theta_dot: theta_dot_d, theta_ddot: 0.0 };
            let o = ctl.step(t, Some(pose), p, Some(r));
            let step = |error| ReplayError::Step { file: log.file.clone(), line: row.line, error };
            match (o.status, o.telemetry, o.controller_command) {
                (TaskStatus::Ok, Some(tm), Some(c)) => last = Some((tm, c)),
                (TaskStatus::StepFailed(e), _, _) => return Err(step(e)),
                (s, _, _) => {
                    return Err(step(softsmart_control::ControlError::InvalidReference {
                        message: format!("the control task did not step: {s:?}"),
                    }));
                }
            }
            ticks += 1;
        }
        let (tm, command) = last.expect("at least one tick per row");
        let tm = &tm;
        out_rows.push(ReplayRow {
            t: row.t,
            line: row.line,
            theta: c.theta,
            theta_d: c.theta_d,
            log_mode: c.mode,
            replay_mode: tm.mode.code(),
            log_tau_hat: if tau_in_outer { c.tau_hat_outer } else { c.tau_hat },
            replay_tau_hat: tm.tau_hat_post,
            log_theta_a: c.theta_a,
            replay_theta_a: tm.theta_a,
            log_u_eq: c.u[1],
            log_u_s: c.u[2],
            log_u_n: c.u[3],
            log_p1_psi: row.p_cmd[0] / MPA_PER_PSI,
            replay_p1_psi: command.pressures[0] / MPA_PER_PSI,
            log_p1_unclamped_psi: c.p1_unclamped / MPA_PER_PSI,
            replay_p1_unclamped_psi: command.p1_unclamped / MPA_PER_PSI,
            sigma: tm.sliding_surface,
            theta_dot: tm.theta_dot,
            u_eq: tm.u_eq,
            u_s: tm.u_s,
            u_n: tm.u_n,
            u: tm.u,
        });
        prev = Some(now);
    }
    let mut summary = summarise(&log.file, kind, &out_rows, ticks);
    if kind == ControllerKind::Smc {
        summary.eta_bound = Some(eta_bound_description(settings));
    }
    Ok(Replay { rows: out_rows, summary })
}

fn first_detection(rows: &[ReplayRow], mode: impl Fn(&ReplayRow) -> u8) -> Option<usize> {
    rows.windows(2)
        .position(|w| mode(&w[0]) == Mode::Tracking.code() && mode(&w[1]) == Mode::Compliance.code())
        .map(|i| i + 1)
}

/// Standard deviation and 99th percentile of the magnitude of a sample (`statrs`); zeros when empty.
struct Spread {
    sd: f64,
    p99: f64,
}

impl Spread {
    fn of(v: Vec<f64>) -> Self {
        use statrs::statistics::{Data, OrderStatistics, Statistics};
        if v.len() < 2 {
            return Self { sd: 0.0, p99: 0.0 };
        }
        let sd = v.iter().std_dev();
        let mut abs = Data::new(v.iter().map(|x| x.abs()).collect::<Vec<_>>());
        Self { sd, p99: abs.quantile(0.99) }
    }
}

fn rms(rows: &[ReplayRow], d: impl Fn(&ReplayRow) -> f64) -> f64 {
    if rows.is_empty() {
        return 0.0;
    }
    (rows.iter().map(|r| d(r).powi(2)).sum::<f64>() / rows.len() as f64).sqrt()
}

/// "c = 1/(1 + α_m) (paper), recomputed every step" and the like, for the SMC.
pub fn eta_bound_description(s: &Settings) -> String {
    use softsmart_control::settings::BoundFactor;
    let e = &s.eta_bound;
    if !e.adaptive {
        return format!("fixed eta = {} rad/s^2 (law.eta)", s.law.eta);
    }
    let factor = match e.factor {
        BoundFactor::Paper => "c = 1/(1 + alpha_m) (paper)",
        BoundFactor::Robust => "c = 1/(1 - alpha_m) (robust)",
    };
    format!("eq. 7 recomputed every step, {factor}, tau_m = {} N*m, epsilon = {}", e.tau_m, e.epsilon)
}

/// The agreement figures of a replay.
pub fn summarise(file: &str, kind: ControllerKind, rows: &[ReplayRow], ticks: usize) -> ReplaySummary {
    let n = rows.len().max(1) as f64;
    let mode_agreement = rows.iter().filter(|r| r.log_mode == r.replay_mode).count() as f64 / n;
    let contact_agreement = rows.iter().filter(|r| (r.log_mode != 0) == (r.replay_mode != 0)).count() as f64 / n;
    let dl = first_detection(rows, |r| r.log_mode);
    let dr = first_detection(rows, |r| r.replay_mode);
    let tracking = Spread::of(rows.iter().filter(|r| r.replay_mode == 0).map(|r| r.replay_tau_hat).collect());
    ReplaySummary {
        file: file.into(),
        controller: kind.name(),
        eta_bound: None,
        rows: rows.len(),
        ticks,
        mode_agreement,
        contact_agreement,
        first_detection_log_s: dl.map(|i| rows[i].t),
        first_detection_replay_s: dr.map(|i| rows[i].t),
        first_detection_row_offset: dl.zip(dr).map(|(a, b)| b as i64 - a as i64),
        tau_hat_rms_diff_nm: rms(rows, |r| r.replay_tau_hat - r.log_tau_hat),
        tau_hat_tracking_sd_nm: tracking.sd,
        tau_hat_tracking_p99_nm: tracking.p99,
        p1_rms_diff_psi: rms(rows, |r| r.replay_p1_psi - r.log_p1_psi),
        p1_unclamped_rms_diff_psi: rms(rows, |r| r.replay_p1_unclamped_psi - r.log_p1_unclamped_psi),
    }
}

/// Writes the replay's rows as CSV (one row per log row, logged beside replayed).
pub fn write_rows_csv(path: &std::path::Path, rows: &[ReplayRow]) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_path(path)?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}
