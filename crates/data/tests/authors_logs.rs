//! The readers on the authors' real logs (`../shared/data`) and on broken copies of them.

use std::path::PathBuf;

use softsmart_data::{DataError, LogKind, MPA_PER_PSI, ReadOptions, authors::parse_authors_log, read_authors_log};

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

fn closed_loop_logs() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for set in ["smc_base", "smc_contact", "nssmc_contact", "ndob_base", "ndob_contact"] {
        for n in 1..=3 {
            v.push(data_dir().join(format!("0531/{set}/trial_{n}.txt")));
        }
    }
    v
}

#[test]
fn every_shared_log_reads_and_the_pose_angle_matches_the_logged_one() {
    // The authors' x1 column is θ from the same poses: ours agrees to 2 mrad on the median row (their
    // inverse used the base orientation too; we use the base position only, SPEC §1).
    for path in closed_loop_logs() {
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
        let log = read_authors_log(&data_dir().join(format!("sysid/trial_{n}.txt")), &ReadOptions::default()).unwrap();
        assert_eq!(log.kind, LogKind::OpenLoop);
        assert!(log.rows.iter().all(|r| r.closed.is_none()));
    }
}

fn sample_lines() -> Vec<String> {
    let text = std::fs::read_to_string(data_dir().join("0531/smc_contact/trial_1.txt")).unwrap();
    text.lines().take(50).map(str::to_owned).collect()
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
