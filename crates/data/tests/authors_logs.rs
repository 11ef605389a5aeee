//! The readers on the authors' real logs (`$SOFTSMART_DATA`, skipped when absent), and on synthetic logs in
//! their formats and broken copies of them (everywhere).

use std::path::{Path, PathBuf};

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::synthetic::{SyntheticRow, authors_log_text};
use softsmart_data::{
    ClosedLoopColumns, DataError, LogKind, MPA_PER_PSI, ReadOptions, authors::parse_authors_log, read_authors_log,
};
use softsmart_model::{Geometry, OffsetModel};

fn closed_loop_logs(data: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for set in ["smc_base", "smc_contact", "nssmc_contact", "ndob_base", "ndob_contact"] {
        for n in 1..=3 {
            v.push(data.join(format!("0531/{set}/trial_{n}.txt")));
        }
    }
    v
}

/// A closed-loop log of 50 rows at 48 Hz: θ_d ramps down, θ follows 0.01 rad behind, SMART's columns filled.
fn synthetic_rows() -> Vec<SyntheticRow> {
    (0..50)
        .map(|k| {
            let t = 0.02 + k as f64 / 48.0;
            let theta_d = -0.1 - 0.02 * t;
            let p1 = 0.05 + 0.01 * t;
            SyntheticRow {
                t,
                p_cmd: [p1, 0.0069, 0.0069],
                p_meas: [p1 - 0.001, 0.007, 0.0068],
                theta: theta_d + 0.01,
                psi: 5.3,
                closed: Some(ClosedLoopColumns {
                    theta_d,
                    theta: theta_d + 0.01,
                    p1_unclamped: p1,
                    u: [0.0; 4],
                    tau_hat_outer: 0.01 * t,
                    theta_a: theta_d,
                    mode: u8::from(k >= 30),
                    tau_hat: 0.01 * t,
                }),
            }
        })
        .collect()
}

fn sample_lines() -> Vec<String> {
    authors_log_text(&synthetic_rows(), &Geometry::default(), &OffsetModel::default())
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn synthetic_logs_read_back_to_their_truth() {
    let rows = synthetic_rows();
    let log = parse_authors_log("s.txt", &sample_lines().join("\n"), &ReadOptions::default()).unwrap();
    assert_eq!(log.kind, LogKind::ClosedLoop);
    assert_eq!(log.rows.len(), rows.len());
    for (a, b) in log.rows.iter().zip(&rows) {
        // θ and ψ from the written poses (forward kinematics, camera frame) back through the inverse: 1e-9 rad.
        assert!((a.theta_pose - b.theta).abs() < 1e-9 && (a.psi - b.psi).abs() < 1e-9, "{a:?}");
        assert!((a.p_cmd[0] - b.p_cmd[0]).abs() < 1e-12 && (a.p_meas[1] - b.p_meas[1]).abs() < 1e-12);
        assert_eq!(a.closed.unwrap().mode, b.closed.unwrap().mode);
    }
    // The open-loop layout: the same rows without the controller's columns.
    let open: Vec<SyntheticRow> = rows.iter().map(|r| SyntheticRow { closed: None, ..*r }).collect();
    let text = authors_log_text(&open, &Geometry::default(), &OffsetModel::default());
    let log = parse_authors_log("o.txt", &text, &ReadOptions::default()).unwrap();
    assert_eq!(log.kind, LogKind::OpenLoop);
    assert!(log.rows.iter().all(|r| r.closed.is_none()));
    assert!(log.to_trace().is_none());
}

#[test]
fn every_shared_log_reads_and_the_pose_angle_matches_the_logged_one() {
    let Some(data) = authors_data_or_skip("every_shared_log_reads_and_the_pose_angle_matches_the_logged_one") else {
        return;
    };
    // The authors' x1 column is θ from the same poses: ours agrees to 2 mrad on the median row (their
    // inverse used the base orientation too; we use the base position only, SPEC §1).
    for path in closed_loop_logs(&data) {
        let log = read_authors_log(&path, &ReadOptions::default()).unwrap();
        assert_eq!(log.kind, LogKind::ClosedLoop);
        assert!(log.rows.len() > 3000, "{}", path.display());
        let mut diffs: Vec<f64> = log.rows.iter().map(|r| (r.theta_pose - r.closed.unwrap().theta).abs()).collect();
        diffs.sort_by(f64::total_cmp);
        assert!(
            diffs[diffs.len() / 2] < 2e-3,
            "{}: median |theta_pose - x1| {}",
            path.display(),
            diffs[diffs.len() / 2]
        );
        assert!(log.rows.windows(2).all(|w| w[1].t > w[0].t));
        assert!(log.rows.iter().all(|r| r.theta_pose <= 0.0 && r.psi > 4.0 && r.psi < 6.0));
    }
    for n in 1..=9 {
        let log = read_authors_log(&data.join(format!("sysid/trial_{n}.txt")), &ReadOptions::default()).unwrap();
        assert_eq!(log.kind, LogKind::OpenLoop);
        assert!(log.rows.iter().all(|r| r.closed.is_none()));
    }
}

#[test]
fn a_garbage_row_is_reported_with_file_line_and_field() {
    let mut lines = sample_lines();
    lines.insert(10, "hello|world|".into());
    let text = lines.join("\n");
    let e = parse_authors_log("x.txt", &text, &ReadOptions::default()).unwrap_err();
    assert_eq!(e.to_string().split(':').take(2).collect::<Vec<_>>(), ["x.txt", "11"]);
    let opts = ReadOptions { skip_malformed: true, ..ReadOptions::default() };
    let log = parse_authors_log("x.txt", &text, &opts).unwrap();
    assert_eq!(log.rows.len(), 50);
    assert_eq!(log.skipped.len(), 1);
    assert_eq!(log.skipped[0].line, 11);
}

#[test]
fn malformed_values_name_their_field() {
    let mut lines = sample_lines();
    let mut f: Vec<&str> = lines[5].split('|').collect();
    f[4] = "nan";
    lines[5] = f.join("|");
    match parse_authors_log("y.txt", &lines.join("\n"), &ReadOptions::default()) {
        Err(DataError::Malformed { line: 6, field: "pm1", .. }) => {}
        other => panic!("{other:?}"),
    }
    // A row cut short.
    let mut lines = sample_lines();
    lines[7] = lines[7].split('|').take(12).collect::<Vec<_>>().join("|");
    assert!(matches!(
        parse_authors_log("z.txt", &lines.join("\n"), &ReadOptions::default()),
        Err(DataError::WrongWidth { line: 8, found: 12, expected: 32, .. })
    ));
    // Time going backwards.
    let mut lines = sample_lines();
    lines.swap(20, 21);
    assert!(matches!(
        parse_authors_log("w.txt", &lines.join("\n"), &ReadOptions::default()),
        Err(DataError::Malformed { line: 22, field: "t", .. })
    ));
    // An impossible mode.
    let mut lines = sample_lines();
    let mut f: Vec<String> = lines[3].split('|').map(str::to_owned).collect();
    f[30] = "7".into();
    lines[3] = f.join("|");
    assert!(matches!(
        parse_authors_log("v.txt", &lines.join("\n"), &ReadOptions::default()),
        Err(DataError::Malformed { line: 4, field: "mode", .. })
    ));
    // An angle of more than a turn (θ_d, column 21) is no pose.
    let mut lines = sample_lines();
    let mut f: Vec<String> = lines[4].split('|').map(str::to_owned).collect();
    f[21] = "1e300".into();
    lines[4] = f.join("|");
    let e = parse_authors_log("a.txt", &lines.join("\n"), &ReadOptions::default()).unwrap_err();
    assert!(matches!(&e, DataError::Malformed { line: 5, column: 21, .. }), "{e}");
    // A pressure out of range is quoted as written (1e300, not its 301 digits).
    let mut lines = sample_lines();
    let mut f: Vec<String> = lines[2].split('|').map(str::to_owned).collect();
    f[4] = " 1e300".into();
    lines[2] = f.join("|");
    let e = parse_authors_log("u.txt", &lines.join("\n"), &ReadOptions::default()).unwrap_err();
    assert!(matches!(&e, DataError::Malformed { line: 3, field: "pm1", value, .. } if value == "1e300"), "{e}");
}

#[test]
fn empty_and_wrong_width_files_are_refused() {
    assert!(matches!(parse_authors_log("e.txt", "", &ReadOptions::default()), Err(DataError::Empty { .. })));
    assert!(matches!(parse_authors_log("e.txt", "\n\n", &ReadOptions::default()), Err(DataError::Empty { .. })));
    let narrow: Vec<String> =
        sample_lines().iter().map(|l| l.split('|').take(5).collect::<Vec<_>>().join("|")).collect();
    assert!(matches!(
        parse_authors_log("n.txt", &narrow.join("\n"), &ReadOptions::default()),
        Err(DataError::WrongWidth { line: 1, found: 5, .. })
    ));
    let e = read_authors_log(std::path::Path::new("/nonexistent/log.txt"), &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, DataError::Io { .. }));
}

#[test]
fn units_are_converted_at_the_edge() {
    let lines = sample_lines();
    let log = parse_authors_log("u.txt", &lines.join("\n"), &ReadOptions::default()).unwrap();
    let f: Vec<f64> = lines[0].trim_end_matches('|').split('|').map(|x| x.trim().parse().unwrap()).collect();
    let r = &log.rows[0];
    assert_eq!(f.len(), 32);
    assert_eq!(r.p_cmd[0], f[1] * MPA_PER_PSI);
    assert_eq!(r.p_meas[2], f[6] * MPA_PER_PSI);
    assert_eq!(r.base, [f[7], -f[9], f[8]]);
    assert_eq!(r.top, [f[14], -f[16], f[15]]);
    assert!((MPA_PER_PSI * 40.0 - 0.2758).abs() < 1e-4);
}

proptest::proptest! {
    #[test]
    fn arbitrary_text_never_panics(s in "\\PC{0,400}") {
        let _ = parse_authors_log("p.txt", &s, &ReadOptions::default());
        let _ = parse_authors_log("p.txt", &s, &ReadOptions { skip_malformed: true, ..ReadOptions::default() });
    }
}
