//! The metrics of a 2-DOF run (issue 13), shared by the simulator's `metrics.json` and `softsmart metrics` on a
//! 2-DOF log, so the two cannot differ:
//! - `rmse_rad`, `max_error_rad`: |q − q_d| over the rows;
//! - `contact_start_s`: the first row in contact;
//! - `detection_latency_s`: the first entry into compliance at or after the contact's start, less that start;
//! - `false_detections`: entries into compliance with no contact at that row nor in the [`TOUCH_WINDOW`] before;
//! - `contact_direction_error_rad`: at that first detection, the angle between the estimated contact direction and
//!   the true contact's generalised force (the last one known, if the contact has just gone);
//! - `final_mode`, `switches`: the last row's mode code, and the mode changes between rows.
//!
//! The contact is the simulator's truth in its trace (`contact_force` > 0, the generalised force `contact_tau_x`,
//! `contact_tau_y`), or, for a log of a robot, an interval and a direction the user gives ([`SegmentContact`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::DataError;
use crate::segment_log::{Column, read_columns};

/// How far back from an entry into compliance a contact makes it a detection (s).
pub const TOUCH_WINDOW: f64 = 0.5;

/// The modes by code (0, 1, 2), as `metrics.json` names them.
pub const MODE_NAMES: [&str; 3] = ["tracking", "compliance", "recovery"];

/// One row of a 2-DOF run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSample {
    /// Time (s).
    pub t: f64,
    /// q (rad): the plant's truth in a simulated trace, the measurement in a robot's log.
    pub q: [f64; 2],
    /// q_d (rad).
    pub q_d: [f64; 2],
    /// Mode code: 0 tracking, 1 compliance, 2 recovery.
    pub mode: u8,
    /// The estimated contact direction (unit; 0 before any detection).
    pub direction: [f64; 2],
    /// Whether the arm is in contact at this row.
    pub touching: bool,
    /// The true contact's generalised force at this row (N·m), where known.
    pub contact_tau: Option<[f64; 2]>,
}

/// The metrics of a 2-DOF run (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRunMetrics {
    /// RMS of |q − q_d| (rad).
    pub rmse_rad: f64,
    /// Largest |q − q_d| (rad).
    pub max_error_rad: f64,
    /// First contact (s).
    pub contact_start_s: Option<f64>,
    /// Detection latency (s).
    pub detection_latency_s: Option<f64>,
    /// Detections without contact.
    pub false_detections: u32,
    /// Angle between estimated and true contact direction at detection (rad).
    pub contact_direction_error_rad: Option<f64>,
    /// Mode of the last row: tracking, compliance or recovery.
    pub final_mode: String,
    /// Mode changes between rows.
    pub switches: u64,
}

/// The angle between two vectors (rad); None if either is zero.
pub fn angle_between(a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let (na, nb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
    if na == 0.0 || nb == 0.0 {
        return None;
    }
    Some(((a[0] * b[0] + a[1] * b[1]) / (na * nb)).clamp(-1.0, 1.0).acos())
}

/// The metrics of `rows` (module docs).
pub fn segment_run_metrics(rows: &[SegmentSample]) -> SegmentRunMetrics {
    let n = rows.len().max(1) as f64;
    let err = |r: &SegmentSample| (r.q[0] - r.q_d[0]).hypot(r.q[1] - r.q_d[1]);
    let rmse_rad = (rows.iter().map(|r| err(r).powi(2)).sum::<f64>() / n).sqrt();
    let max_error_rad = rows.iter().map(err).fold(0.0, f64::max);
    let contact_start_s = rows.iter().find(|r| r.touching).map(|r| r.t);
    let (mut false_detections, mut detection) = (0u32, None);
    let mut last_tau = None;
    for (i, r) in rows.iter().enumerate() {
        if r.touching {
            last_tau = r.contact_tau.or(last_tau);
        }
        let entered = r.mode == 1 && (i == 0 || rows[i - 1].mode != 1);
        if !entered {
            continue;
        }
        let touched = rows[..=i].iter().rev().take_while(|p| r.t - p.t <= TOUCH_WINDOW).any(|p| p.touching);
        if !touched {
            false_detections += 1;
        } else if detection.is_none() {
            detection = Some((r.t, last_tau.and_then(|tau| angle_between(r.direction, tau))));
        }
    }
    SegmentRunMetrics {
        rmse_rad,
        max_error_rad,
        contact_start_s,
        detection_latency_s: detection.zip(contact_start_s).map(|((t, _), c)| (t - c).max(0.0)),
        false_detections,
        contact_direction_error_rad: detection.and_then(|d| d.1),
        final_mode: MODE_NAMES[usize::from(rows.last().map_or(0, |r| r.mode)).min(2)].to_string(),
        switches: rows.windows(2).filter(|w| w[0].mode != w[1].mode).count() as u64,
    }
}

/// A robot's contact, as the user knows it: the interval [start, end] (s) and, if known, the direction of the
/// generalised force it put on the arm (rad, in the (θx, θy) plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentContact {
    /// Start and end (s).
    pub interval: (f64, f64),
    /// Direction (rad).
    pub direction: Option<f64>,
}

/// What [`read_segment_run`] needs.
pub const SEGMENT_RUN_LAYOUT: &str = "a CSV header (or MCAP tick records) naming t, theta_x, theta_y, theta_x_d, \
     theta_y_d, mode, direction_x and direction_y (the rig controller's --log or --mcap of a 2-DOF scenario, or a \
     2-DOF trace.csv)";

/// Whether the file at `path` is a 2-DOF run: a CSV file whose header names `theta_x`, or an MCAP tick log with
/// messages on [`crate::SEGMENT_TICK_TOPIC`]; false for any other file.
pub fn is_segment_run(path: &Path) -> bool {
    if crate::log_format(path) == crate::LogFormat::Mcap {
        return crate::trace::mcap_has_topic(path, crate::SEGMENT_TICK_TOPIC);
    }
    csv::Reader::from_path(path)
        .ok()
        .and_then(|mut r| r.headers().ok().map(|h| h.iter().any(|c| c.trim() == "theta_x")))
        .unwrap_or(false)
}

/// Reads a 2-DOF run: the simulator's trace (its truth: q, and the contact from `contact_force`,
/// `contact_tau_x`, `contact_tau_y`) or the rig controller's tick log (measured q; rows the controller vented
/// (`status` ≠ 0) are left out). `contact` gives the contact instead of the trace's, and is needed for a log to
/// count detections. Errors name the file, the line, the field and the value.
pub fn read_segment_run(path: &Path, contact: Option<SegmentContact>) -> Result<Vec<SegmentSample>, DataError> {
    const FIELDS: [(&str, &[&str], bool); 12] = [
        ("t", &["t"], true),
        ("theta_x", &["theta_x"], true),
        ("theta_y", &["theta_y"], true),
        ("theta_x_d", &["theta_x_d"], true),
        ("theta_y_d", &["theta_y_d"], true),
        ("mode", &["mode"], true),
        ("direction_x", &["direction_x"], true),
        ("direction_y", &["direction_y"], true),
        ("contact_force", &["contact_force"], false),
        ("contact_tau_x", &["contact_tau_x"], false),
        ("contact_tau_y", &["contact_tau_y"], false),
        ("status", &["status"], false),
    ];
    let columns = FIELDS.map(|(field, names, required)| Column { field, names, required });
    let check = |k: usize, v: f64| match k {
        5 => (!matches!(v, 0.0 | 1.0 | 2.0)).then_some("a mode code 0, 1 or 2"),
        8 => (v < 0.0).then_some("a contact force of at least 0 N"),
        11 => (!matches!(v, 0.0 | 1.0 | 2.0)).then_some("a status code 0, 1 or 2"),
        _ => None,
    };
    let v = read_columns(path, &columns, SEGMENT_RUN_LAYOUT, &check)?;
    let col = |k: usize| v[k].as_deref();
    let req = |k: usize| col(k).expect("required");
    let truth = match (col(8), col(9), col(10)) {
        (Some(f), Some(x), Some(y)) if contact.is_none() => Some((f, x, y)),
        _ => None,
    };
    let rows = (0..req(0).len())
        .filter(|&i| col(11).is_none_or(|s| s[i] == 0.0))
        .map(|i| {
            let t = req(0)[i];
            let (touching, contact_tau) = match (truth, contact) {
                (Some((f, x, y)), _) => (f[i] > 0.0, (f[i] > 0.0).then_some([x[i], y[i]])),
                (None, Some(c)) => {
                    let on = (c.interval.0..=c.interval.1).contains(&t);
                    (on, c.direction.filter(|_| on).map(|a| [a.cos(), a.sin()]))
                }
                (None, None) => (false, None),
            };
            SegmentSample {
                t,
                q: [req(1)[i], req(2)[i]],
                q_d: [req(3)[i], req(4)[i]],
                mode: req(5)[i] as u8,
                direction: [req(6)[i], req(7)[i]],
                touching,
                contact_tau,
            }
        })
        .collect();
    Ok(rows)
}

/// Each 2-DOF run's file and its metrics.
pub type ScoredRuns = Vec<(String, SegmentRunMetrics)>;

/// The 2-DOF runs in `paths` sorted from the rest: the runs' metrics, the contact the `interval` [start, end] (s)
/// with its direction `direction_deg` (degrees in the (θx, θy) plane) if given, else the trace's; and the other
/// (planar) files, in their order. A direction that is not finite, given without an interval, or with a planar
/// file among `paths`, is refused.
pub fn segment_runs_metrics(
    paths: &[std::path::PathBuf],
    interval: Option<(f64, f64)>,
    direction_deg: Option<f64>,
) -> Result<(ScoredRuns, Vec<std::path::PathBuf>), DataError> {
    let (runs, planar): (Vec<_>, Vec<_>) = paths.iter().cloned().partition(|p| is_segment_run(p));
    if let Some(d) = direction_deg {
        let bad = |expected| DataError::Option { option: "--contact-direction", value: d.to_string(), expected };
        if !d.is_finite() {
            return Err(bad("a finite angle (degrees)"));
        }
        if interval.is_none() {
            return Err(bad("a contact interval beside it (--contact T0:T1)"));
        }
        if let Some(p) = planar.first() {
            let (option, value) = ("--contact-direction", format!("{d} with the planar log {}", p.display()));
            return Err(DataError::Option { option, value, expected: "2-DOF logs only" });
        }
    }
    let contact = interval.map(|interval| SegmentContact { interval, direction: direction_deg.map(f64::to_radians) });
    let metrics =
        runs.iter().map(|p| Ok((p.display().to_string(), segment_run_metrics(&read_segment_run(p, contact)?))));
    Ok((metrics.collect::<Result<_, DataError>>()?, planar))
}

/// The metrics of 2-DOF runs as a text table, one line per file (angles in degrees).
pub fn segment_text_table(runs: &[(String, SegmentRunMetrics)]) -> String {
    use std::fmt::Write;
    if runs.is_empty() {
        return String::new();
    }
    let f = |v: Option<f64>, scale: f64| v.map_or("-".to_string(), |x| format!("{:.2}", x * scale));
    let deg = 180.0 / core::f64::consts::PI;
    let mut s = format!(
        "{:<46} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>5}\n",
        "2-DOF log", "RMSE deg", "max deg", "contact s", "detect s", "dir deg", "false", "modes", "final"
    );
    for (file, m) in runs {
        let (r, x) = (f(Some(m.rmse_rad), deg), f(Some(m.max_error_rad), deg));
        let (c, d, a) =
            (f(m.contact_start_s, 1.0), f(m.detection_latency_s, 1.0), f(m.contact_direction_error_rad, deg));
        let _ = writeln!(
            s,
            "{:<46} {r:>8} {x:>8} {c:>9} {d:>9} {a:>9} {:>6} {:>6} {}",
            crate::metrics::tail(file, 46),
            m.false_detections,
            m.switches,
            m.final_mode
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, mode: u8, touching: bool) -> SegmentSample {
        SegmentSample {
            t,
            q: [0.1, 0.0],
            q_d: [0.1, 0.0],
            mode,
            direction: [1.0, 0.0],
            touching,
            contact_tau: touching.then_some([0.0, 1.0]),
        }
    }

    /// A detection 0.3 s into a contact counts with its latency and direction (90° off here); an entry into
    /// compliance more than 0.5 s after the contact ended is a false one; modes and switches are the rows'.
    #[test]
    fn detections_are_counted_against_the_contact() {
        let mut rows: Vec<SegmentSample> = (0..300).map(|k| row(0.01 * f64::from(k), 0, false)).collect();
        for r in &mut rows[100..200] {
            r.touching = true;
            r.contact_tau = Some([0.0, 1.0]);
        }
        for r in &mut rows[130..180] {
            r.mode = 1;
        }
        for r in &mut rows[260..270] {
            r.mode = 1;
        }
        let m = segment_run_metrics(&rows);
        assert_eq!(m.contact_start_s, Some(1.0));
        assert!((m.detection_latency_s.unwrap() - 0.3).abs() < 1e-12, "{m:?}");
        assert!((m.contact_direction_error_rad.unwrap() - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!((m.false_detections, m.switches, m.final_mode.as_str()), (1, 4, "tracking"));
        assert_eq!((m.rmse_rad, m.max_error_rad), (0.0, 0.0));
    }

    /// Each bad input names the file, the line, the field and the value; a planar file is no 2-DOF run.
    #[test]
    fn bad_runs_are_refused_with_the_place() {
        let dir = std::env::temp_dir().join(format!("softsmart-segment-run-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let head = "t,theta_x,theta_y,theta_x_d,theta_y_d,mode,direction_x,direction_y";
        let cases = [
            ("nomode.csv", "t,theta_x,theta_y,theta_x_d,theta_y_d\n0,0,0,0,0\n", ":1: field 0 (mode)"),
            ("mode.csv", "0,0,0,0,0,0,0,0\n0.01,0,0,0,0,3,0,0\n", ":3: field 5 (mode) = \"3\": expected a mode code"),
            ("inf.csv", "0,0,0,0,0,0,0,0\n0.01,0,inf,0,0,0,0,0\n", ":3: field 2 (theta_y) = \"inf\""),
        ];
        for (name, body, want) in cases {
            let p = dir.join(name);
            let text = if body.starts_with('t') { body.to_string() } else { format!("{head}\n{body}") };
            std::fs::write(&p, text).unwrap();
            assert!(is_segment_run(&p) || name == "nomode.csv");
            let e = read_segment_run(&p, None).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(want), "{name}: {e}");
        }
        let planar = dir.join("planar.csv");
        std::fs::write(&planar, "t,theta,theta_d\n0,0,0\n").unwrap();
        assert!(!is_segment_run(&planar));
        let e = segment_runs_metrics(&[planar], Some((1.0, 2.0)), Some(90.0)).unwrap_err().to_string();
        assert!(e.contains("planar.csv") && e.contains("2-DOF logs only"), "{e}");
    }
}
