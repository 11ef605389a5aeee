//! Replaying the authors' SMART controller (settings/authors-0531.toml) over their stiff-obstacle logs.
//! Targets (issue 3): contact agreement ≥ 0.99, first detection on the same log row, mode agreement ≥ 0.9.

use std::path::PathBuf;

use softsmart_control::{ControllerKind, Settings};
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_replay::{ReplayError, ReplayOptions, TicksPerRow, replay};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn authors_settings() -> Settings {
    let text = std::fs::read_to_string(root().join("settings/authors-0531.toml")).unwrap();
    let s: Settings = toml::from_str(&text).unwrap();
    s.validate().unwrap();
    s
}

/// The authors' log, or `None` (the test says it was skipped) when their logs are absent.
fn data(test: &str) -> Option<PathBuf> {
    softsmart_data::shared::authors_data_or_skip(test)
}

fn log(data: &std::path::Path, set: &str, n: u32) -> softsmart_data::AuthorsLog {
    let p = data.join(format!("0531/{set}/trial_{n}.txt"));
    read_authors_log(&p, &ReadOptions::default()).unwrap()
}

#[test]
fn smart_replay_follows_the_logged_detection_and_modes() {
    let Some(data) = data("smart_replay_follows_the_logged_detection_and_modes") else { return };
    let s = authors_settings();
    for n in 1..=3 {
        let r = replay(&log(&data, "nssmc_contact", n), ControllerKind::Smart, &s, &ReplayOptions::default()).unwrap();
        let m = &r.summary;
        eprintln!("{m:?}");
        assert!(m.contact_agreement >= 0.99, "trial {n}: contact agreement {}", m.contact_agreement);
        assert_eq!(m.first_detection_row_offset, Some(0), "trial {n}: first detection not on the logged row");
        assert!(m.mode_agreement >= 0.9, "trial {n}: mode agreement {}", m.mode_agreement);
        // τ̂ follows the logged one closely up to the release (the release transient is under-sampled).
        let before: Vec<f64> = r
            .rows
            .iter()
            .filter(|x| x.t < m.first_detection_log_s.unwrap() + 15.0)
            .map(|x| (x.replay_tau_hat - x.log_tau_hat).abs())
            .collect();
        let rms = (before.iter().map(|d| d * d).sum::<f64>() / before.len() as f64).sqrt();
        assert!(rms < 0.005, "trial {n}: tau_hat rms difference {rms} N·m before the release");
    }
}

#[test]
fn our_defaults_do_not_reproduce_the_authors_run() {
    let Some(data) = data("our_defaults_do_not_reproduce_the_authors_run") else { return };
    // The quirks matter: with our controller's defaults the replay's τ̂ is a different quantity (no sign
    // bias, no windup) and never reaches the logged 0.5 N·m thresholds at the logged row.
    let r =
        replay(&log(&data, "nssmc_contact", 1), ControllerKind::Smart, &Settings::default(), &ReplayOptions::default())
            .unwrap();
    assert_ne!(r.summary.first_detection_row_offset, Some(0));
    assert!(r.summary.tau_hat_rms_diff_nm > 0.05, "{:?}", r.summary);
}

/// Centred moving average over `w` + 1 rows.
fn smooth(v: &[f64], w: usize) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let a = &v[i.saturating_sub(w / 2)..(i + w / 2 + 1).min(v.len())];
            a.iter().sum::<f64>() / a.len() as f64
        })
        .collect()
}

fn relative_rms(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

#[test]
fn smc_ndob_replay_reproduces_the_logged_control_terms() {
    let Some(data) = data("smc_ndob_replay_reproduces_the_logged_control_terms") else { return };
    // The SMC+NDOB runs log u_eq, u_s, u_n and τ̂; that code stepped its observer once per tick. The logged
    // velocity is a raw difference per 100 Hz tick of which the log holds every second, so tick-level
    // velocity noise cannot be replayed: terms with θ̇ in them (u_eq ∋ d0·θ̇/α0) are compared as 0.2-s
    // moving averages. Tolerances: u_n (∝ τ̂) 1 %, u_s 5 %, u_eq 25 % relative rms (measured 11–23 %; the
    // largest differences are at the release, where θ̇ reaches several rad/s between two logged rows).
    let mut s = authors_settings();
    s.observer.updates_in_tracking = 1;
    s.observer.recompute_law = false;
    for n in 1..=3 {
        let r = replay(&log(&data, "ndob_contact", n), ControllerKind::SmcNdob, &s, &ReplayOptions::default()).unwrap();
        let col = |f: fn(&softsmart_replay::ReplayRow) -> f64| smooth(&r.rows.iter().map(f).collect::<Vec<_>>(), 10);
        let tau = relative_rms(&col(|x| x.replay_tau_hat), &col(|x| x.log_tau_hat));
        let u_n = relative_rms(&col(|x| x.u_n), &col(|x| x.log_u_n));
        let u_s = relative_rms(&col(|x| x.u_s), &col(|x| x.log_u_s));
        let u_eq = relative_rms(&col(|x| x.u_eq), &col(|x| x.log_u_eq));
        eprintln!("trial {n}: relative rms difference tau {tau:.4}, u_n {u_n:.4}, u_s {u_s:.4}, u_eq {u_eq:.4}");
        assert!(tau < 0.01 && u_n < 0.01, "trial {n}: τ̂ {tau}, u_n {u_n}");
        assert!(u_s < 0.05, "trial {n}: u_s {u_s}");
        assert!(u_eq < 0.25, "trial {n}: u_eq {u_eq}");
    }
}

#[test]
fn open_loop_logs_are_refused() {
    use softsmart_data::synthetic::{SyntheticRow, authors_log_text, contact_and_release};
    let rows: Vec<SyntheticRow> =
        contact_and_release().into_iter().map(|r| SyntheticRow { closed: None, ..r }).collect();
    let text = authors_log_text(&rows, &Default::default(), &Default::default());
    let l = softsmart_data::authors::parse_authors_log("open.txt", &text, &ReadOptions::default()).unwrap();
    let e = replay(&l, ControllerKind::Smart, &Settings::default(), &ReplayOptions::default()).unwrap_err();
    assert!(e.to_string().contains("open-loop"));
}

/// On a synthetic closed-loop log (everywhere): the replay runs every row, carries the logged mode through,
/// and finds the log's first detection where it was written (4.5 s of the log's time, t₀ = 0.02 s).
#[test]
fn replay_runs_on_a_synthetic_log() {
    use softsmart_data::synthetic::{authors_log_text, contact_and_release};
    let text = authors_log_text(&contact_and_release(), &Default::default(), &Default::default());
    let l = softsmart_data::authors::parse_authors_log("c.txt", &text, &ReadOptions::default()).unwrap();
    let r = replay(&l, ControllerKind::Smart, &Settings::default(), &ReplayOptions::default()).unwrap();
    assert_eq!((r.rows.len(), r.summary.rows), (l.rows.len(), l.rows.len()));
    let d = r.summary.first_detection_log_s.unwrap();
    assert!((d - 4.52).abs() < 0.011, "first logged detection at {d} s");
    assert!((0.0..=1.0).contains(&r.summary.mode_agreement) && r.summary.tau_hat_rms_diff_nm.is_finite());
}

/// A clock gap (here 10⁶ s after row 200, as a logger's clock jump would make) is refused at the row after it, with
/// the file, line and times, instead of 10⁸ interpolated ticks; a gap under the limit is filled, and one tick per
/// row runs across any gap (the controller bounds a stalled clock's dt itself).
#[test]
fn a_clock_gap_is_refused_with_its_line_and_filled_below_the_limit() {
    use softsmart_data::synthetic::{authors_log_text, contact_and_release};
    let with_gap = |gap: f64| {
        let mut rows = contact_and_release();
        for r in rows.iter_mut().skip(200) {
            r.t += gap;
        }
        let text = authors_log_text(&rows, &Default::default(), &Default::default());
        softsmart_data::authors::parse_authors_log("gap.txt", &text, &ReadOptions::default()).unwrap()
    };
    let l = with_gap(1e6);
    let (t_before, t_after, line) = (l.rows[199].t, l.rows[200].t, l.rows[200].line);
    let e = replay(&l, ControllerKind::Smart, &Settings::default(), &ReplayOptions::default()).unwrap_err();
    match &e {
        ReplayError::Gap { file, line: at, t, previous_t, max_gap_s, .. } => {
            assert_eq!((file.as_str(), *at, *t, *previous_t, *max_gap_s), ("gap.txt", line, t_after, t_before, 1.0));
        }
        other => panic!("expected a gap, got {other}"),
    }
    assert!(e.to_string().starts_with(&format!("gap.txt:{line}: ")), "{e}");
    let one = ReplayOptions { ticks_per_row: TicksPerRow::One, ..ReplayOptions::default() };
    let r = replay(&l, ControllerKind::Smart, &Settings::default(), &one).unwrap();
    assert_eq!(r.summary.ticks, l.rows.len());
    // 0.9 s is filled with its 90 ticks (the rows are 20 ms apart: one or two ticks each).
    let l = with_gap(0.9);
    let plain = replay(&with_gap(0.0), ControllerKind::Smart, &Settings::default(), &ReplayOptions::default()).unwrap();
    let r = replay(&l, ControllerKind::Smart, &Settings::default(), &ReplayOptions::default()).unwrap();
    assert_eq!(r.summary.ticks, plain.summary.ticks + 90);
    let bad = ReplayOptions { max_gap_s: 0.0, ..ReplayOptions::default() };
    let e = replay(&l, ControllerKind::Smart, &Settings::default(), &bad).unwrap_err();
    assert!(matches!(e, ReplayError::InvalidOption { field: "max_gap_s", .. }), "{e}");
}
