//! Metrics of a run (SPEC §8), one definition for simulated and real traces.
//!
//! - **Contact interval** [t_c, t_r]. With contact forces (simulation): from the first tick with force > 0 to
//!   the end of that contact episode's last tick with force > 0 before a gap of at least 1 s (or the end of the run).
//!   Without them (real logs, which carry no contact flag): the **release** t_r is the start of the largest
//!   move of θ toward θ_d within `release_window` (0.1 s), if it is at least `release_jump` (0.1 rad) — the
//!   arm springing free; t_c is the last time before t_r when |θ − θ_d| < `contact_error` (1°), i.e. when
//!   the arm stopped following θ_d for good. Without such a jump: the longest stretch with |θ − θ_d| ≥
//!   `hold_error` (3°) lasting at least `min_contact` (1 s), open-ended (no release), starting where the arm
//!   last followed θ_d within `contact_error` before it: a slow, soft contact (a grape) pulls the arm off θ_d
//!   gradually, and the 3° mark comes seconds after the contact began.
//!   Or given explicitly (`contact`, `softsmart metrics --contact T0:T1`): it then overrides both rules, and
//!   false detections are the entries into compliance outside [T0 − grace, T1 + grace].
//! - **NCAP**: time average of p1 over [t_c, t_r] divided by `p_max` (40 psi = 0.2758 MPa unless told otherwise).
//! - **MPO**: the largest excursion of θ past θ_d, in the direction of the release motion, within
//!   `overshoot_window` (10 s) after t_r; `None` without a release.
//! - **RMSE**: √mean (θ − θ_d)² over the ticks outside the contact interval and the overshoot window.
//! - **Peak contact force** (N) and **crushed**: from the simulation; `None` for real logs.
//! - **Detection latency**: first entry into compliance at or after t_c, minus t_c.
//! - **False detections**: entries into compliance with no contact in the preceding `grace` (1 s) — from the
//!   forces in simulation; outside [t_c − grace, t_r + grace] for real logs.
//! - **Mode switches**: number of mode changes.
//! - **Pressure total variation** Σ|Δp1_cmd| (MPa): chattering of the command.
//! - **Control energy** ∫ p1_cmd² dt (MPa²·s).

use serde::{Deserialize, Serialize};

use crate::{MPA_PER_PSI, Trace, TraceRow};

/// Parameters of the metric definitions above.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSettings {
    /// Pressure NCAP is normalised by (MPa).
    pub p_max: f64,
    /// Tracking error that marks leaving θ_d (rad).
    pub contact_error: f64,
    /// Smallest move toward θ_d that counts as a release (rad).
    pub release_jump: f64,
    /// Window of that move (s).
    pub release_window: f64,
    /// Window after the release in which MPO is taken (s).
    pub overshoot_window: f64,
    /// Shortest contact without a release (s).
    pub min_contact: f64,
    /// Tracking error that marks a contact without a release (rad): larger than `contact_error`, so that
    /// ordinary tracking errors of a free run do not count.
    pub hold_error: f64,
    /// Grace period around contact for false detections (s).
    pub grace: f64,
    /// The contact interval [t_c, t_r] given explicitly (s), instead of the rules; t_r past the log's end leaves
    /// it open.
    pub contact: Option<(f64, f64)>,
}

impl MetricsSettings {
    /// Reads a contact interval "T0:T1" (s, T0 < T1), as `--contact` takes it.
    pub fn parse_contact(text: &str) -> Result<(f64, f64), crate::DataError> {
        let bad = || crate::DataError::Option {
            option: "--contact",
            value: text.into(),
            expected: "T0:T1, two times in seconds with T0 < T1 (e.g. 4.5:20)",
        };
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let (a, b): (f64, f64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if a.is_finite() && b.is_finite() && a < b { Ok((a, b)) } else { Err(bad()) }
    }
}

impl Default for MetricsSettings {
    fn default() -> Self {
        Self {
            p_max: 40.0 * MPA_PER_PSI,
            contact_error: 1f64.to_radians(),
            release_jump: 0.1,
            release_window: 0.1,
            overshoot_window: 10.0,
            min_contact: 1.0,
            hold_error: 3f64.to_radians(),
            grace: 1.0,
            contact: None,
        }
    }
}

/// The metrics of one run; `None` where a metric does not apply. Keys as in `metrics.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Normalised chamber-1 pressure during contact.
    pub ncap: Option<f64>,
    /// Maximum position overshoot after the release (rad).
    pub mpo_rad: Option<f64>,
    /// Tracking RMSE outside contact (rad).
    pub rmse_rad: Option<f64>,
    /// Peak contact force (N).
    pub peak_contact_force_n: Option<f64>,
    /// Whether a compliant obstacle was crushed.
    pub crushed: Option<bool>,
    /// Contact → compliance (s).
    pub detection_latency_s: Option<f64>,
    /// Compliance entries without contact.
    pub false_detections: u32,
    /// Mode changes.
    pub mode_switches: u32,
    /// Σ|Δp1_cmd| (MPa).
    pub pressure_total_variation_mpa: f64,
    /// ∫ p1_cmd² dt (MPa²·s).
    pub control_energy: f64,
}

/// The contact interval found by the rules above (indices into the rows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// First contact row.
    pub start: usize,
    /// Release row, if the contact ended.
    pub release: Option<usize>,
}

fn error(r: &TraceRow) -> f64 {
    r.theta - r.theta_d
}

/// Finds the contact interval (see the module docs).
pub fn find_contact(trace: &Trace, s: &MetricsSettings) -> Option<Contact> {
    let rows = &trace.rows;
    if rows.len() < 2 {
        return None;
    }
    if let Some((t0, t1)) = s.contact {
        let start = rows.iter().position(|r| r.t >= t0)?;
        let release = rows.iter().rposition(|r| r.t <= t1).filter(|&r| r >= start && r + 1 < rows.len());
        return Some(Contact { start, release });
    }
    if trace.knows_contact() {
        let touching = |r: &TraceRow| r.contact_force.unwrap_or(0.0) > 0.0;
        let start = rows.iter().position(touching)?;
        let mut last = start;
        for (i, r) in rows.iter().enumerate().skip(start) {
            if touching(r) {
                last = i;
            } else if r.t - rows[last].t >= s.grace {
                break;
            }
        }
        // The release row is the last one in contact: the motion after it starts from the held position.
        let release = (rows.last().unwrap().t - rows[last].t >= s.grace).then_some(last);
        return Some(Contact { start, release });
    }
    // Real logs: the release is the largest quick move toward θ_d.
    let mut best: Option<(f64, usize)> = None;
    let mut j = 0;
    for i in 0..rows.len() {
        while j < rows.len() && rows[j].t < rows[i].t + s.release_window {
            j += 1;
        }
        if j >= rows.len() {
            break;
        }
        let toward = (rows[i].theta_d - rows[i].theta).signum();
        let mv = rows[j].theta - rows[i].theta;
        if mv * toward > 0.0 && mv.abs() >= s.release_jump && best.is_none_or(|b| mv.abs() > b.0) {
            best = Some((mv.abs(), i));
        }
    }
    if let Some((_, r)) = best {
        let mut c = r;
        while c > 0 && error(&rows[c]).abs() >= s.contact_error {
            c -= 1;
        }
        return Some(Contact { start: c, release: Some(r) });
    }
    // No release: the longest stretch off θ_d.
    let mut longest: Option<(usize, usize)> = None;
    let mut open: Option<usize> = None;
    for (i, r) in rows.iter().enumerate() {
        let off = error(r).abs() >= s.hold_error;
        if off && open.is_none() {
            open = Some(i);
        }
        if open.is_some() && (!off || i + 1 == rows.len()) {
            let a = open.take().expect("open stretch");
            if longest.is_none_or(|(x, y)| rows[i].t - rows[a].t > rows[y].t - rows[x].t) {
                longest = Some((a, i));
            }
        }
    }
    let (a, b) = longest?;
    let mut start = a;
    while start > 0 && error(&rows[start]).abs() >= s.contact_error {
        start -= 1;
    }
    (rows[b].t - rows[a].t >= s.min_contact).then_some(Contact { start, release: None })
}

/// Computes every metric of a trace.
pub fn compute(trace: &Trace, s: &MetricsSettings) -> Metrics {
    let rows = &trace.rows;
    let contact = find_contact(trace, s);
    let dt = |i: usize| if i + 1 < rows.len() { rows[i + 1].t - rows[i].t } else { 0.0 };

    let ncap = contact.and_then(|c| {
        let end = c.release.unwrap_or(rows.len() - 1);
        let (mut num, mut den) = (0.0, 0.0);
        for (i, r) in rows.iter().enumerate().take(end).skip(c.start) {
            num += r.p1 * dt(i);
            den += dt(i);
        }
        (den > 0.0).then(|| num / den / s.p_max)
    });

    let mpo_rad = contact.and_then(|c| c.release).map(|r| {
        let dir = (rows[r].theta_d - rows[r].theta).signum();
        rows[r..]
            .iter()
            .take_while(|x| x.t <= rows[r].t + s.overshoot_window)
            .map(|x| (dir * (x.theta - x.theta_d)).max(0.0))
            .fold(0.0, f64::max)
    });

    let excluded = |i: usize| match contact {
        None => false,
        Some(c) => {
            let end_t = match c.release {
                Some(r) => rows[r].t + s.overshoot_window,
                None => f64::INFINITY,
            };
            i >= c.start && rows[i].t <= end_t
        }
    };
    let (mut se, mut n) = (0.0, 0usize);
    for (i, r) in rows.iter().enumerate() {
        if !excluded(i) {
            se += error(r).powi(2);
            n += 1;
        }
    }
    let rmse_rad = (n > 0).then(|| (se / n as f64).sqrt());

    let peak_contact_force_n =
        trace.knows_contact().then(|| rows.iter().map(|r| r.contact_force.unwrap_or(0.0)).fold(0.0, f64::max));
    let crushed = trace.crushable.then_some(trace.crushed_at.is_some());

    let entries: Vec<usize> = (1..rows.len()).filter(|&i| rows[i].mode == 1 && rows[i - 1].mode != 1).collect();
    let detection_latency_s =
        contact.and_then(|c| entries.iter().find(|&&i| i >= c.start).map(|&i| rows[i].t - rows[c.start].t));
    let false_detections = entries
        .iter()
        .filter(|&&i| {
            if trace.knows_contact() && s.contact.is_none() {
                !rows[..=i]
                    .iter()
                    .rev()
                    .take_while(|r| rows[i].t - r.t <= s.grace)
                    .any(|r| r.contact_force.unwrap_or(0.0) > 0.0)
            } else {
                match contact {
                    None => true,
                    Some(c) => {
                        let lo = rows[c.start].t - s.grace;
                        let hi = c.release.map_or(f64::INFINITY, |r| rows[r].t + s.grace);
                        !(lo..=hi).contains(&rows[i].t)
                    }
                }
            }
        })
        .count() as u32;
    let mode_switches = rows.windows(2).filter(|w| w[0].mode != w[1].mode).count() as u32;
    // Folded from +0: `Sum` for f64 starts at −0, which a one-row trace's report printed as "-0.0".
    let pressure_total_variation_mpa =
        rows.windows(2).map(|w| (w[1].p1_cmd - w[0].p1_cmd).abs()).fold(0.0, |a, x| a + x);
    let control_energy = (0..rows.len()).map(|i| rows[i].p1_cmd.powi(2) * dt(i)).fold(0.0, |a, x| a + x);

    Metrics {
        ncap,
        mpo_rad,
        rmse_rad,
        peak_contact_force_n,
        crushed,
        detection_latency_s,
        false_detections,
        mode_switches,
        pressure_total_variation_mpa,
        control_energy,
    }
}

/// The last `n` characters of `s` (file names in tables).
pub fn tail(s: &str, n: usize) -> String {
    let c: Vec<char> = s.chars().collect();
    c[c.len().saturating_sub(n)..].iter().collect()
}

/// The metrics of several logs as a text table, then their means by folder (an experiment's trials) beside
/// the paper's table where the paper reports the experiment; nothing for no logs.
pub fn text_table(logs: &[(String, Metrics)]) -> String {
    use std::fmt::Write;
    if logs.is_empty() {
        return String::new();
    }
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    let mut s = format!(
        "{:<46} {:>7} {:>8} {:>8} {:>9} {:>6} {:>6}\n",
        "log", "NCAP", "MPO rad", "RMSE", "detect s", "false", "modes"
    );
    for (file, m) in logs {
        let (n, o, r, d) = (f(m.ncap), f(m.mpo_rad), f(m.rmse_rad), f(m.detection_latency_s));
        let _ = writeln!(
            s,
            "{:<46} {n:>7} {o:>8} {r:>8} {d:>9} {:>6} {:>6}",
            tail(file, 46),
            m.false_detections,
            m.mode_switches
        );
    }
    let mut groups: std::collections::BTreeMap<String, Vec<&Metrics>> = Default::default();
    for (file, m) in logs {
        let dir =
            std::path::Path::new(file).parent().and_then(|p| p.file_name()).map(|s| s.to_string_lossy().into_owned());
        groups.entry(dir.unwrap_or_default()).or_default().push(m);
    }
    let _ = writeln!(s, "\n{:<16} {:>7} {:>10} {:>10} {:>12}", "set (mean)", "trials", "NCAP", "MPO rad", "paper");
    for (dir, ms) in &groups {
        let mean = |g: fn(&Metrics) -> Option<f64>| {
            let v: Vec<f64> = ms.iter().filter_map(|m| g(m)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        use softsmart_model::paper::{TABLE_SMART, TABLE_SMC};
        let paper = match dir.as_str() {
            "smc_contact" => format!("SMC: NCAP {}, MPO {}", TABLE_SMC.ncap, TABLE_SMC.mpo_rad),
            "nssmc_contact" => format!("SMART: NCAP {}, MPO {}", TABLE_SMART.ncap, TABLE_SMART.mpo_rad),
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "{dir:<16} {:>7} {:>10} {:>10}   {paper}",
            ms.len(),
            f(mean(|m| m.ncap)),
            f(mean(|m| m.mpo_rad))
        );
    }
    s
}
