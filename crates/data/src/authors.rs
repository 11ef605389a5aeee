//! Readers of the authors' logs (SPEC §9): closed-loop (32 columns) and open-loop (21 columns).
//!
//! Rows are separated by newlines and fields by `|` (with a trailing `|`); column 0 is seconds since the
//! start. Sampling is irregular (about 48 Hz with stalls): every row keeps its own time stamp. Units are
//! converted here and nowhere else: pressures psi → MPa; positions camera frame (y up) → base frame
//! (x, −z, y); the bending state from the top position relative to the base ([`softsmart_model::bend_from_positions`]).

use std::path::Path;

use softsmart_model::{Frame, Geometry, OffsetModel, bend_from_positions};

use crate::{DataError, MPA_PER_PSI};

/// Which kind of log a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogKind {
    /// 32 columns: poses, commands and the controller's telemetry.
    ClosedLoop,
    /// 21 columns: commands, measured pressures and poses (identification trials).
    OpenLoop,
}

impl LogKind {
    /// Number of fields in a row.
    pub fn width(self) -> usize {
        match self {
            LogKind::ClosedLoop => 32,
            LogKind::OpenLoop => 21,
        }
    }

    fn name(self) -> &'static str {
        match self {
            LogKind::ClosedLoop => "the authors' closed-loop layout",
            LogKind::OpenLoop => "the authors' open-loop layout",
        }
    }
}

/// Column names of the closed-loop layout (the open-loop layout is its first 21).
pub const COLUMNS: [&str; 32] = [
    "t",
    "pd1",
    "pd2",
    "pd3",
    "pm1",
    "pm2",
    "pm3",
    "base_x",
    "base_y",
    "base_z",
    "base_qw",
    "base_qx",
    "base_qy",
    "base_qz",
    "top_x",
    "top_y",
    "top_z",
    "top_qw",
    "top_qx",
    "top_qy",
    "top_qz",
    "xd",
    "x1",
    "p1",
    "u_total",
    "u_eq",
    "u_s",
    "u_n",
    "tau_hat_outer",
    "xd_new",
    "mode",
    "tau_hat",
];

/// The controller columns of a closed-loop row (21–31), as logged (angles rad, torques N·m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopColumns {
    /// Desired angle θ_d (rad), column 21.
    pub theta_d: f64,
    /// The authors' measured θ (rad), column 22.
    pub theta: f64,
    /// Chamber-1 command before the clamp (MPa; logged in psi), column 23.
    pub p1_unclamped: f64,
    /// u_total, u_eq, u_s, u_n as logged (columns 24–27; zero in the `0531` SMART logs).
    pub u: [f64; 4],
    /// Outer-loop τ̂ = Δ̂·M (N·m), column 28.
    pub tau_hat_outer: f64,
    /// Adjusted reference θ_a (rad), column 29.
    pub theta_a: f64,
    /// Mode: 0 tracking, 1 compliance, 2 recovery (column 30).
    pub mode: u8,
    /// τ̂ = Δ̂·M (N·m), column 31.
    pub tau_hat: f64,
}

/// One row of an authors' log, in SI units (pressures MPa) and the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuthorsRow {
    /// 1-based line number in the file.
    pub line: usize,
    /// Time since the start (s).
    pub t: f64,
    /// Commanded pressures pd1..pd3 (MPa).
    pub p_cmd: [f64; 3],
    /// Measured pressures pm1..pm3 (MPa).
    pub p_meas: [f64; 3],
    /// Base-plate position in the base frame (m).
    pub base: [f64; 3],
    /// Top-plate position in the base frame (m).
    pub top: [f64; 3],
    /// Bending-plane angle ψ from the poses (rad).
    pub psi: f64,
    /// Bending angle θ from the poses (rad, ≤ 0 on the authors' rig).
    pub theta_pose: f64,
    /// Unsigned offset r(ψ) of the reader's triangle (m).
    pub r: f64,
    /// The controller's columns, for closed-loop logs.
    pub closed: Option<ClosedLoopColumns>,
}

/// How to read a log.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReadOptions {
    /// Skip malformed rows (reporting each in [`AuthorsLog::skipped`]) instead of failing on the first.
    pub skip_malformed: bool,
    /// Geometry used to recover θ, ψ, r from the poses.
    pub geometry: Geometry,
    /// Offset model used for r(ψ).
    pub offset: OffsetModel,
}

/// A row left out because it was malformed (only with [`ReadOptions::skip_malformed`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedLine {
    /// 1-based line number.
    pub line: usize,
    /// Why it was skipped.
    pub error: DataError,
}

/// A parsed log.
#[derive(Debug, Clone, PartialEq)]
pub struct AuthorsLog {
    /// Path or label of the source.
    pub file: String,
    /// Layout of the file, from its first data row.
    pub kind: LogKind,
    /// The rows, in time order.
    pub rows: Vec<AuthorsRow>,
    /// Rows skipped as malformed.
    pub skipped: Vec<SkippedLine>,
}

/// Reads and parses an authors' log file.
pub fn read_authors_log(path: &Path, opts: &ReadOptions) -> Result<AuthorsLog, DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| DataError::Io { file: file.clone(), message: e.to_string() })?;
    parse_authors_bytes(&file, &bytes, opts)
}

/// Parses the text of an authors' log; `file` labels errors.
pub fn parse_authors_log(file: &str, text: &str, opts: &ReadOptions) -> Result<AuthorsLog, DataError> {
    parse_authors_bytes(file, text.as_bytes(), opts)
}

/// Parses an authors' log with the `csv` crate (delimiter `|`, no header, no quoting, fields trimmed, the
/// empty field after the trailing `|` dropped). Line numbers are the reader's (1-based, blank lines counted).
pub fn parse_authors_bytes(file: &str, bytes: &[u8], opts: &ReadOptions) -> Result<AuthorsLog, DataError> {
    let mut rdr = csv::ReaderBuilder::new()
        .delimiter(b'|')
        .has_headers(false)
        .quoting(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut kind = None;
    let mut rows: Vec<AuthorsRow> = Vec::new();
    let mut skipped = Vec::new();
    let mut fields = Vec::with_capacity(32);
    let mut rec = csv::ByteRecord::new();
    loop {
        match rdr.read_byte_record(&mut rec) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line() as usize);
                return Err(DataError::Io { file: file.into(), message: format!("line {line}: {e}") });
            }
        }
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let cells = cells(&rec);
        if cells.iter().all(|c| c.is_empty()) {
            continue;
        }
        let k = match kind {
            Some(k) => k,
            None => {
                let n = cells.len();
                let k = match n {
                    32 => LogKind::ClosedLoop,
                    21 => LogKind::OpenLoop,
                    _ => {
                        let e = DataError::WrongWidth {
                            file: file.into(),
                            line,
                            found: n,
                            expected: 32,
                            layout: "the authors' closed-loop (32) or open-loop (21) layout",
                        };
                        if opts.skip_malformed {
                            skipped.push(SkippedLine { line, error: e });
                            continue;
                        }
                        return Err(e);
                    }
                };
                kind = Some(k);
                k
            }
        };
        let prev_t = rows.last().map(|r| r.t);
        match parse_row(file, line, &cells, k, prev_t, opts, &mut fields) {
            Ok(row) => rows.push(row),
            Err(e) if opts.skip_malformed => skipped.push(SkippedLine { line, error: e }),
            Err(e) => return Err(e),
        }
    }
    let Some(kind) = kind.filter(|_| !rows.is_empty()) else {
        return Err(DataError::Empty { file: file.into(), expected: "rows of 32 or 21 '|'-separated numbers" });
    };
    Ok(AuthorsLog { file: file.into(), kind, rows, skipped })
}

/// The fields of a record without the empty one after a trailing `|`.
fn cells(rec: &csv::ByteRecord) -> Vec<&[u8]> {
    let mut v: Vec<&[u8]> = rec.iter().collect();
    if v.len() > 1 && v.last().is_some_and(|c| c.is_empty()) {
        v.pop();
    }
    v
}

fn parse_row(
    file: &str,
    line: usize,
    cells: &[&[u8]],
    kind: LogKind,
    prev_t: Option<f64>,
    opts: &ReadOptions,
    v: &mut Vec<f64>,
) -> Result<AuthorsRow, DataError> {
    v.clear();
    if cells.len() != kind.width() {
        return Err(DataError::WrongWidth {
            file: file.into(),
            line,
            found: cells.len(),
            expected: kind.width(),
            layout: kind.name(),
        });
    }
    for (column, text) in cells.iter().enumerate() {
        let x = std::str::from_utf8(text).ok().and_then(|t| t.parse::<f64>().ok()).filter(|x| x.is_finite());
        let x = x.ok_or_else(|| DataError::Malformed {
            file: file.into(),
            line,
            column,
            field: COLUMNS[column],
            value: String::from_utf8_lossy(text).chars().take(40).collect(),
            expected: "a finite number",
        })?;
        v.push(x);
    }
    if v.len() != kind.width() {
        return Err(DataError::WrongWidth {
            file: file.into(),
            line,
            found: v.len(),
            expected: kind.width(),
            layout: kind.name(),
        });
    }
    let bad = |column: usize, expected: &'static str| DataError::Malformed {
        file: file.into(),
        line,
        column,
        field: COLUMNS[column],
        // The text as written (`1e300`, not its 301 digits).
        value: String::from_utf8_lossy(cells[column]).trim().chars().take(40).collect(),
        expected,
    };
    let t = v[0];
    if let Some(p) = prev_t
        && t <= p
    {
        return Err(bad(0, "a time stamp later than the previous row's"));
    }
    for (c, p) in v.iter().enumerate().take(7).skip(1) {
        if !(-1.0..=150.0).contains(p) {
            return Err(bad(c, "a pressure between -1 and 150 psi"));
        }
    }
    let to_base = |i: usize| Frame::CameraYUp.to_base([v[i], v[i + 1], v[i + 2]]);
    let (base, top) = (to_base(7), to_base(14));
    let bend = bend_from_positions(&opts.geometry, &opts.offset, base, top, Frame::Base)
        .map_err(|_| bad(14, "a top-plate position distinct from the base position"))?;
    let closed = match kind {
        LogKind::OpenLoop => None,
        LogKind::ClosedLoop => {
            // θ_d, θ and θ_a (`xd`, `x1`, `xd_new`): a bend of more than a turn is no pose.
            if let Some(c) = [21, 22, 29].into_iter().find(|&c| v[c].abs() > core::f64::consts::TAU) {
                return Err(bad(c, "an angle within ±2π rad"));
            }
            let mode = match v[30] {
                0.0 => 0,
                1.0 => 1,
                2.0 => 2,
                _ => return Err(bad(30, "a mode of 0 (tracking), 1 (compliance) or 2 (recovery)")),
            };
            Some(ClosedLoopColumns {
                theta_d: v[21],
                theta: v[22],
                p1_unclamped: v[23] * MPA_PER_PSI,
                u: [v[24], v[25], v[26], v[27]],
                tau_hat_outer: v[28],
                theta_a: v[29],
                mode,
                tau_hat: v[31],
            })
        }
    };
    let mpa = |i: usize| v[i] * MPA_PER_PSI;
    Ok(AuthorsRow {
        line,
        t,
        p_cmd: [mpa(1), mpa(2), mpa(3)],
        p_meas: [mpa(4), mpa(5), mpa(6)],
        base,
        top,
        psi: bend.psi,
        theta_pose: bend.theta,
        r: opts.offset.triangle.offset(&opts.geometry, bend.psi),
        closed,
    })
}

impl AuthorsLog {
    /// The closed-loop log as a [`crate::Trace`]: θ from `x1`, θ_d from `xd`, θ_a from `xd_new` (θ_d where the
    /// log left it zero), p1 commanded and measured (MPa), τ̂ from column 31 (column 28 where 31 is all zero, as
    /// in the SMC+NDOB logs), the logged mode. Contact forces are unknown. `None` for open-loop logs.
    pub fn to_trace(&self) -> Option<crate::Trace> {
        if self.kind != LogKind::ClosedLoop {
            return None;
        }
        let c = |r: &AuthorsRow| r.closed.expect("closed-loop rows carry the controller columns");
        let tau_in_outer = self.rows.iter().all(|r| c(r).tau_hat == 0.0);
        let rows = self
            .rows
            .iter()
            .map(|r| {
                let k = c(r);
                crate::TraceRow {
                    t: r.t,
                    theta: k.theta,
                    theta_measured: k.theta,
                    theta_d: k.theta_d,
                    theta_a: if k.theta_a == 0.0 { k.theta_d } else { k.theta_a },
                    p1_cmd: r.p_cmd[0],
                    p1: r.p_meas[0],
                    tau_hat: if tau_in_outer { k.tau_hat_outer } else { k.tau_hat },
                    mode: k.mode,
                    contact_force: None,
                }
            })
            .collect();
        Some(crate::Trace { rows, crushed_at: None, crushable: false })
    }
}
