//! 2-DOF logs (issue 13): the measured q = (θx, θy) and the three chamber pressures of a segment bending in any
//! direction, from any CSV file with a header that names them. Our 2-DOF files qualify: the rig controller's tick
//! log (`softsmart rig controller --log`: `theta_x`, `theta_y` measured), the same log in MCAP (`--mcap`: its JSON
//! messages on [`crate::SEGMENT_TICK_TOPIC`] are the CSV's rows under the same names, told by the file's first
//! bytes) and the simulator's trace (`softsmart simulate`: `theta_x_measured`, `theta_y_measured`, where `theta_x`
//! is the plant's truth). Other columns are ignored.

use std::path::Path;

use crate::DataError;
use crate::trace::{LogFormat, SEGMENT_TICK_TOPIC, bad_message, log_format, mcap_messages};

/// A 2-DOF log: times, measured q and measured pressures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SegmentLog {
    /// Sample times (s), increasing.
    pub t: Vec<f64>,
    /// Measured q = (θx, θy) (rad).
    pub q: Vec<[f64; 2]>,
    /// Measured p1, p2, p3 (MPa).
    pub p: Vec<[f64; 3]>,
}

/// The columns read, each by the first of its names the header holds.
const COLUMNS: [(&str, &[&str]); 6] = [
    ("t", &["t"]),
    ("theta_x", &["theta_x_measured", "theta_x"]),
    ("theta_y", &["theta_y_measured", "theta_y"]),
    ("p1", &["p1"]),
    ("p2", &["p2"]),
    ("p3", &["p3"]),
];

/// What [`read_segment_log`] needs.
pub const SEGMENT_LOG_LAYOUT: &str = "a CSV header (or MCAP tick records) naming t, theta_x (or theta_x_measured), \
     theta_y (or theta_y_measured), p1, p2 and p3";

/// A column of a CSV file with a header: its field name, the names it may have (the first the header holds is
/// read), and whether a file must have it.
pub(crate) struct Column {
    pub field: &'static str,
    pub names: &'static [&'static str],
    pub required: bool,
}

/// A row of a 2-DOF log's table: its line, and its fields (or what was wrong with the row).
type Row = (usize, Result<Vec<String>, String>);

/// The header and the rows of the 2-DOF log at `path`: a CSV file's, or an MCAP tick log's ([`LogFormat::Mcap`]),
/// whose messages on [`SEGMENT_TICK_TOPIC`] are JSON objects named as the CSV tick log's header (the header is the
/// first message's names, a row each message's values under them; its line is the message's number).
fn table(path: &Path) -> Result<(Vec<String>, Vec<Row>), DataError> {
    let file = path.display().to_string();
    if log_format(path) == LogFormat::Mcap {
        const EXPECTED: &str = "an MCAP file of JSON 2-DOF tick records on /softsmart/segment_tick";
        let mut header: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        for (line, data) in mcap_messages(path, SEGMENT_TICK_TOPIC, EXPECTED)? {
            let object: serde_json::Map<String, serde_json::Value> =
                serde_json::from_slice(&data).map_err(|e| bad_message(&file, line, e.to_string(), EXPECTED))?;
            let names = header.get_or_insert_with(|| object.keys().cloned().collect());
            // A field missing from a later message reads as empty, which the column's parse refuses, naming it.
            let values = names.iter().map(|n| object.get(n).map_or(String::new(), |v| v.to_string())).collect();
            rows.push((line, Ok(values)));
        }
        let Some(header) = header else {
            return Err(DataError::Empty { file, expected: "2-DOF tick records on /softsmart/segment_tick" });
        };
        return Ok((header, rows));
    }
    let io = |e: &dyn std::fmt::Display| DataError::Io { file: file.clone(), message: e.to_string() };
    let mut rdr = csv::Reader::from_path(path).map_err(|e| io(&e))?;
    let header = rdr.headers().map_err(|e| io(&e))?.iter().map(str::to_string).collect();
    let rows = rdr
        .records()
        .enumerate()
        .map(|(i, r)| (i + 2, r.map(|r| r.iter().map(str::to_string).collect()).map_err(|e| e.to_string())))
        .collect();
    Ok((header, rows))
}

/// Reads `columns` of the 2-DOF log at `path` ([`table`]: a CSV file with a header, or an MCAP tick log): per column
/// its values (None for an optional column the header lacks), each a finite number, the first column (time)
/// increasing, and `check(k, v)` passed for column k (it returns what was expected of a value it refuses). Errors
/// name the file, the line, the column and the value; `layout` says what the header must name; fewer than two rows
/// are refused.
pub(crate) fn read_columns(
    path: &Path,
    columns: &[Column],
    layout: &'static str,
    check: &dyn Fn(usize, f64) -> Option<&'static str>,
) -> Result<Vec<Option<Vec<f64>>>, DataError> {
    let file = path.display().to_string();
    let (header, rows) = table(path)?;
    let mut at = Vec::with_capacity(columns.len());
    for c in columns {
        let found = c.names.iter().find_map(|n| header.iter().position(|h| h.trim() == *n));
        if found.is_none() && c.required {
            return Err(DataError::Malformed {
                file,
                line: 1,
                column: 0,
                field: c.field,
                value: header.join(","),
                expected: layout,
            });
        }
        at.push(found);
    }
    let mut out: Vec<Option<Vec<f64>>> = at.iter().map(|a| a.map(|_| Vec::new())).collect();
    for (line, rec) in rows {
        let rec = rec.map_err(|value| DataError::Malformed {
            file: file.clone(),
            line,
            column: 0,
            field: "row",
            value,
            expected: "as many fields as the header",
        })?;
        for (k, (a, c)) in at.iter().zip(columns).enumerate() {
            let Some(col) = *a else { continue };
            let text = rec.get(col).map_or("", String::as_str);
            let bad = |expected| DataError::Malformed {
                file: file.clone(),
                line,
                column: col,
                field: c.field,
                value: text.to_string(),
                expected,
            };
            let v = text.trim().parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| bad("a finite number"))?;
            let values = out[k].as_mut().expect("a column found");
            if k == 0 && values.last().is_some_and(|&p| v <= p) {
                return Err(bad("a time after the previous row's (s)"));
            }
            if let Some(expected) = check(k, v) {
                return Err(bad(expected));
            }
            values.push(v);
        }
    }
    if out[0].as_ref().is_none_or(|t| t.len() < 2) {
        return Err(DataError::Empty { file, expected: "at least two rows after the header" });
    }
    Ok(out)
}

/// Reads a 2-DOF log. Errors name the file, the line, the column and the value: a missing column, a value that
/// is not a finite number, time that does not increase, a pressure below zero, or fewer than two rows.
pub fn read_segment_log(path: &Path) -> Result<SegmentLog, DataError> {
    let columns = COLUMNS.map(|(field, names)| Column { field, names, required: true });
    let check = |k: usize, v: f64| (k >= 3 && v < 0.0).then_some("a pressure of at least 0 MPa");
    let v = read_columns(path, &columns, SEGMENT_LOG_LAYOUT, &check)?;
    let col = |k: usize| v[k].as_deref().expect("required");
    let (t, x, y, p1, p2, p3) = (col(0), col(1), col(2), col(3), col(4), col(5));
    Ok(SegmentLog {
        t: t.to_vec(),
        q: x.iter().zip(y).map(|(&a, &b)| [a, b]).collect(),
        p: (0..t.len()).map(|i| [p1[i], p2[i], p3[i]]).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("softsmart-segment-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// The simulator's trace reads its measured columns, not the truth; the tick log reads `theta_x`.
    #[test]
    fn reads_the_measured_columns_of_either_file() {
        let sim = write(
            "sim.csv",
            "t,theta_x,theta_y,theta_x_measured,theta_y_measured,p1,p2,p3\n0,1,2,1.5,2.5,0.1,0.2,0.3\n0.01,1,2,1.6,2.6,0.1,0.2,0.3\n",
        );
        let l = read_segment_log(&sim).unwrap();
        assert_eq!((l.q[0], l.q[1], l.p[1]), ([1.5, 2.5], [1.6, 2.6], [0.1, 0.2, 0.3]));
        let tick = write(
            "tick.csv",
            "t,theta_x,theta_y,p1_cmd,p1,p2,p3,mode\n0,1,2,9,0.1,0.2,0.3,0\n0.01,1.1,2.1,9,0.1,0.2,0.4,0\n",
        );
        let l = read_segment_log(&tick).unwrap();
        assert_eq!((l.t, l.q[1], l.p[1]), (vec![0.0, 0.01], [1.1, 2.1], [0.1, 0.2, 0.4]));
    }

    /// Each bad input names the file, the line, the field and the value.
    #[test]
    fn bad_logs_are_refused_with_the_place() {
        let cases = [
            ("nocol.csv", "t,theta_x,p1,p2,p3\n0,1,0,0,0\n", ":1: field 0 (theta_y)"),
            (
                "nan.csv",
                "t,theta_x,theta_y,p1,p2,p3\n0,1,2,0,0,0\n0.1,NaN,2,0,0,0\n",
                ":3: field 1 (theta_x) = \"NaN\"",
            ),
            ("time.csv", "t,theta_x,theta_y,p1,p2,p3\n0,1,2,0,0,0\n0,1,2,0,0,0\n", ":3: field 0 (t) = \"0\""),
            ("neg.csv", "t,theta_x,theta_y,p1,p2,p3\n0,1,2,0,-0.1,0\n", ":2: field 4 (p2) = \"-0.1\""),
            ("short.csv", "t,theta_x,theta_y,p1,p2,p3\n0,1,2,0,0,0\n", "at least two rows"),
        ];
        for (name, text, want) in cases {
            let e = read_segment_log(&write(name, text)).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(want), "{name}: {e}");
        }
    }
}
