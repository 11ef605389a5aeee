//! Metrics on the authors' stiff-obstacle logs against the paper's table (issue 5, item 2; skipped without
//! the logs) and on synthetic traces and logs whose answers are known (everywhere).

use std::path::Path;

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::synthetic::{authors_log_text, contact_and_release};
use softsmart_data::{
    MetricsSettings, ReadOptions, Trace, TraceRow, authors::parse_authors_log, compute_metrics, read_authors_log,
};
use softsmart_model::{Geometry, OffsetModel};

fn log_trace(data: &Path, set: &str, n: u32) -> Trace {
    let p = data.join(format!("0531/{set}/trial_{n}.txt"));
    read_authors_log(&p, &ReadOptions::default()).unwrap().to_trace().unwrap()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn paper_table_from_the_logs() {
    let Some(data) = authors_data_or_skip("paper_table_from_the_logs") else { return };
    // Paper: NCAP 0.9293 (SMC) vs 0.7538 (SMART); MPO 0.1511 vs 0.0427 rad. Targets: MPO ±0.01, NCAP ±0.06.
    let s = MetricsSettings::default();
    let m = |set| (1..=3).map(|n| compute_metrics(&log_trace(&data, set, n), &s)).collect::<Vec<_>>();
    let (smc, smart) = (m("smc_contact"), m("nssmc_contact"));
    let ncap = |v: &[softsmart_data::Metrics]| mean(&v.iter().map(|x| x.ncap.unwrap()).collect::<Vec<_>>());
    let mpo = |v: &[softsmart_data::Metrics]| mean(&v.iter().map(|x| x.mpo_rad.unwrap()).collect::<Vec<_>>());
    eprintln!(
        "NCAP smc {:.4} smart {:.4}; MPO smc {:.4} smart {:.4}",
        ncap(&smc),
        ncap(&smart),
        mpo(&smc),
        mpo(&smart)
    );
    use softsmart_model::paper::{TABLE_SMART, TABLE_SMC};
    assert!((mpo(&smc) - TABLE_SMC.mpo_rad).abs() <= 0.01);
    assert!((mpo(&smart) - TABLE_SMART.mpo_rad).abs() <= 0.01);
    assert!((ncap(&smc) - TABLE_SMC.ncap).abs() <= 0.06);
    assert!((ncap(&smart) - TABLE_SMART.ncap).abs() <= 0.06);
    // SMART detects the contact; no false detections in these runs.
    for x in &smart {
        assert!(x.detection_latency_s.unwrap() > 0.0 && x.false_detections == 0, "{x:?}");
        assert!(x.peak_contact_force_n.is_none() && x.crushed.is_none());
    }
}

#[test]
fn free_runs_have_no_contact() {
    let Some(data) = authors_data_or_skip("free_runs_have_no_contact") else { return };
    let s = MetricsSettings::default();
    for n in 1..=3 {
        for set in ["smc_base", "ndob_base"] {
            let m = compute_metrics(&log_trace(&data, set, n), &s);
            assert!(m.ncap.is_none() && m.mpo_rad.is_none(), "{set} {n}: {m:?}");
            assert!(m.rmse_rad.unwrap() < 0.02, "{set} {n}: rmse {:?}", m.rmse_rad);
            assert_eq!(m.false_detections, 0);
        }
    }
}

fn row(t: f64, theta: f64, theta_d: f64, p1: f64, mode: u8, force: Option<f64>) -> TraceRow {
    TraceRow {
        t,
        theta,
        theta_measured: theta,
        theta_d,
        theta_a: theta_d,
        p1_cmd: p1,
        p1,
        tau_hat: 0.0,
        mode,
        contact_force: force,
    }
}

/// The rows of the synthetic contact below.
fn contact_rows() -> Vec<TraceRow> {
    let mut rows = Vec::new();
    for k in 0..1200 {
        let t = k as f64 * 0.01;
        let theta_d = -0.05 * t.min(10.0);
        let (theta, p1, force) = if (4.0..8.0).contains(&t) {
            (-0.2, 0.2, Some(1.0))
        } else if (8.0..8.1).contains(&t) {
            (theta_d - 0.1, 0.1, Some(0.0))
        } else {
            (theta_d, 0.1, Some(0.0))
        };
        let mode = if (4.5..8.0).contains(&t) { 1 } else { 0 };
        rows.push(row(t, theta, theta_d, p1, mode, force));
    }
    rows
}

/// The same contact written as an authors' closed-loop log and read back: the reader and the metrics together
/// give what the metrics give on the trace itself (contact inferred, as on any real log).
#[test]
fn a_synthetic_authors_log_gives_the_metrics_of_its_trace() {
    let text = authors_log_text(&contact_and_release(), &Geometry::default(), &OffsetModel::default());
    let trace = parse_authors_log("c.txt", &text, &ReadOptions::default()).unwrap().to_trace().unwrap();
    let s = MetricsSettings::default();
    let from_log = compute_metrics(&trace, &s);
    let mut direct = Trace { rows: contact_rows(), crushed_at: None, crushable: false };
    for k in direct.rows.iter_mut() {
        k.contact_force = None;
        k.t += 0.02;
    }
    let want = compute_metrics(&direct, &s);
    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() < 1e-9,
        (None, None) => true,
        _ => false,
    };
    assert!(close(from_log.ncap, want.ncap) && close(from_log.mpo_rad, want.mpo_rad), "{from_log:?} vs {want:?}");
    assert!(close(from_log.detection_latency_s, want.detection_latency_s), "{from_log:?} vs {want:?}");
    assert!((from_log.mpo_rad.unwrap() - 0.1).abs() < 1e-6, "{from_log:?}");
    assert_eq!((from_log.mode_switches, from_log.false_detections), (2, 0));
}

#[test]
fn synthetic_contact_and_release_give_the_known_answers() {
    // θ_d ramps from 0 to −0.5 over 10 s; the arm is held at −0.2 from 4 s to 8 s (p1 = 0.2 MPa), springs
    // past θ_d by 0.1 rad at 8.05 s, then follows. Compliance entered at 4.5 s.
    let rows = contact_rows();
    let s = MetricsSettings::default();
    for known in [true, false] {
        let mut tr = Trace { rows: rows.clone(), crushed_at: None, crushable: false };
        if !known {
            for r in &mut tr.rows {
                r.contact_force = None;
            }
        }
        let m = compute_metrics(&tr, &s);
        let ncap = m.ncap.unwrap();
        assert!((ncap - 0.2 / s.p_max).abs() < 0.02, "known {known}: ncap {ncap}");
        assert!((m.mpo_rad.unwrap() - 0.1).abs() < 1e-9, "known {known}: {m:?}");
        // With forces the contact starts at 4 s; inferred, when |e| first stays above 1°, 0.349 s later
        // (θ_d leaves the held arm at 0.05 rad/s), so the latency reads 0.151 s and the first ticks of the
        // contact count in the RMSE.
        let (latency, rmse) = if known { (0.5, 1e-12) } else { (0.5 - 1f64.to_radians() / 0.05, 0.005) };
        assert!((m.detection_latency_s.unwrap() - latency).abs() < 0.015, "known {known}: {m:?}");
        assert!(m.rmse_rad.unwrap() < rmse, "known {known}: {m:?}");
        assert_eq!(m.mode_switches, 2);
        assert_eq!(m.false_detections, 0);
    }
    // A compliance entry far from any contact is a false detection.
    let mut tr = Trace { rows: rows.clone(), crushed_at: None, crushable: true };
    for r in tr.rows.iter_mut().filter(|r| (10.5..11.0).contains(&r.t)) {
        r.mode = 1;
    }
    let m = compute_metrics(&tr, &s);
    assert_eq!(m.false_detections, 1);
    assert_eq!(m.crushed, Some(false));
}

/// A slow, soft contact (a grape) in a log without forces: from 5 s the arm falls behind θ_d by 1° a second
/// (θ_d moves on at 0.05 rad/s, the arm slows), SMART enters compliance at 6.5 s, and the grape is never
/// released in the log. The 3° mark of the no-release rule comes at 8 s; the contact starts where the arm last
/// followed θ_d within 1°, at 6 s, so the detection counts as one (0.5 s after) and not as a false one (it came
/// before 8 s − grace). Given explicitly (`contact`), the interval is the one given.
#[test]
fn a_slow_soft_contact_without_release_counts_its_detection() {
    let rows: Vec<TraceRow> = (0..2000)
        .map(|k| {
            let t = k as f64 * 0.01;
            let theta_d = -0.05 * t;
            let lag = ((t - 5.0).max(0.0)).to_radians();
            let mode = if t >= 6.5 { 1 } else { 0 };
            row(t, theta_d + lag, theta_d, 0.1, mode, None)
        })
        .collect();
    let tr = Trace { rows, crushed_at: None, crushable: false };
    let s = MetricsSettings::default();
    let c = softsmart_data::metrics::find_contact(&tr, &s).expect("a contact");
    assert!((tr.rows[c.start].t - 6.0).abs() <= 0.011 && c.release.is_none(), "contact from {}", tr.rows[c.start].t);
    let m = compute_metrics(&tr, &s);
    assert_eq!(m.false_detections, 0, "{m:?}");
    assert!((m.detection_latency_s.unwrap() - 0.5).abs() <= 0.011, "{m:?}");
    // Explicit: from 4.5 s to 12 s (released inside the log).
    let given = MetricsSettings { contact: Some((4.5, 12.0)), ..s };
    let c = softsmart_data::metrics::find_contact(&tr, &given).unwrap();
    assert_eq!((tr.rows[c.start].t, c.release.map(|r| tr.rows[r].t)), (4.5, Some(12.0)));
    let m = compute_metrics(&tr, &given);
    assert!((m.detection_latency_s.unwrap() - 2.0).abs() < 1e-9 && m.false_detections == 0, "{m:?}");
    // An interval that ends before the detection makes it a false one; past the log's end leaves it open.
    let early = MetricsSettings { contact: Some((1.0, 3.0)), ..s };
    assert_eq!(compute_metrics(&tr, &early).false_detections, 1);
    let open = MetricsSettings { contact: Some((4.5, 99.0)), ..s };
    assert_eq!(softsmart_data::metrics::find_contact(&tr, &open).unwrap().release, None);
    for bad in ["3", "5:4", "a:b", "1:inf"] {
        let e = MetricsSettings::parse_contact(bad).unwrap_err().to_string();
        assert!(e.contains("--contact") && e.contains(bad) && e.contains("T0 < T1"), "{e}");
    }
    assert_eq!(MetricsSettings::parse_contact("4.5:20").unwrap(), (4.5, 20.0));
}
