//! The simulator's plant parameters from closed-loop logs (issue 12, item 3): logs made by a known plant give back
//! a plant that reproduces them, where the base plant does not; and the k-fold split refuses what it cannot make.

use softsmart_data::authors::parse_authors_log;
use softsmart_data::synthetic::{SyntheticRow, authors_log_text, contact_and_release};
use softsmart_data::{AuthorsLog, ClosedLoopColumns, ReadOptions, Trace};
use softsmart_ident::IdentError;
use softsmart_ident::plant_fit::{FitLog, cost, fit_and_grade, fit_plant, k_fold};
use softsmart_sim::PlantParams;
use softsmart_sim::validation::{AuthorsControllers, compare};

fn log_of(name: &str, rows: &[SyntheticRow]) -> AuthorsLog {
    let text = authors_log_text(rows, &Default::default(), &Default::default());
    parse_authors_log(name, &text, &ReadOptions::default()).unwrap()
}

/// A trace as the SMC's log of it (no τ̂, no modes: the log reads as the SMC's).
fn as_smc_log(name: &str, tr: &Trace) -> AuthorsLog {
    let rows: Vec<SyntheticRow> = tr
        .rows
        .iter()
        .map(|r| SyntheticRow {
            t: r.t,
            p_cmd: [r.p1_cmd, 0.0069, 0.0069],
            p_meas: [r.p1, 0.0069, 0.0069],
            theta: r.theta,
            psi: 5.3,
            closed: Some(ClosedLoopColumns {
                theta_d: r.theta_d,
                theta: r.theta,
                p1_unclamped: r.p1_cmd,
                u: [0.0; 4],
                tau_hat_outer: 0.0,
                theta_a: r.theta_d,
                mode: 0,
                tau_hat: 0.0,
            }),
        })
        .collect();
    log_of(name, &rows)
}

/// Two SMC runs against a plate, released at 8 s, made by a plant whose damping falls to 0.04 N·m·s/rad above
/// 0.5 rad/s: fitted from the default plant (0.08 above 0.2 rad/s), the plant reproduces their release overshoot
/// within 0.01 rad and lowers the cost below half the default's.
#[test]
fn logs_of_a_known_plant_give_a_plant_that_reproduces_them() {
    let authors = AuthorsControllers::compiled();
    let truth = PlantParams { fast_damping: 0.04, damping_knee: 0.5, ..PlantParams::default() };
    let mut template: Vec<SyntheticRow> = contact_and_release();
    for r in &mut template {
        if let Some(c) = r.closed.as_mut() {
            c.mode = 0;
            c.tau_hat = 0.0;
        }
    }
    let logs: Vec<AuthorsLog> = (0..2)
        .map(|i| {
            let mut rows = template.clone();
            // The second run presses a little deeper.
            rows.iter_mut().for_each(|r| r.theta -= 0.02 * i as f64);
            let made = compare(&log_of(&format!("template-{i}"), &rows), &|k| authors.for_kind(k), &truth).unwrap().1;
            as_smc_log(&format!("smc_contact/trial_{i}.txt"), &made)
        })
        .collect();
    let refs: Vec<FitLog> = logs.iter().map(|l| FitLog::Authors(l, &authors)).collect();
    let base = PlantParams::default();
    let fitted = fit_plant(&refs, &base).unwrap();
    let (c_fit, c_base) = (fitted.cost_rad, cost(&refs, &base).unwrap());
    assert!(c_fit < 0.5 * c_base, "cost {c_fit} against the default plant's {c_base}");
    for l in &logs {
        let c = compare(l, &|k| authors.for_kind(k), &fitted.plant).unwrap().0;
        let (sim, log) = (c.mpo_sim_rad.unwrap(), c.mpo_log_rad.unwrap());
        assert!((sim - log).abs() <= 0.01, "{}: MPO {sim} against {log} ({fitted:?})", c.file);
    }
}

#[test]
fn a_k_fold_split_that_cannot_be_made_is_refused() {
    let authors = AuthorsControllers::compiled();
    let log = log_of("smc_contact/trial_1.txt", &contact_and_release());
    for k in [0, 1, 2] {
        let e = k_fold(&[FitLog::Authors(&log, &authors)], k, &PlantParams::default()).unwrap_err();
        assert_eq!(e, IdentError::Folds { folds: k, logs: 1 });
        assert!(e.to_string().contains(&format!("--k-fold {k}")), "{e}");
    }
    assert_eq!(fit_plant(&[], &PlantParams::default()).unwrap_err(), IdentError::NoTrials);
}

/// Excitation trials (open loop) fit the regulator beside the closed-loop logs, but cannot fit the damping alone.
#[test]
fn open_loop_trials_fit_the_regulator_and_not_the_damping() {
    let authors = AuthorsControllers::compiled();
    let open_rows: Vec<SyntheticRow> =
        contact_and_release().into_iter().map(|r| SyntheticRow { closed: None, ..r }).collect();
    let open = log_of("sysid/trial_1.txt", &open_rows);
    let closed = log_of("smc_contact/trial_1.txt", &contact_and_release());
    let base = PlantParams::default();
    let (open, closed) = (FitLog::Authors(&open, &authors), FitLog::Authors(&closed, &authors));
    let e = fit_plant(&[open], &base).unwrap_err();
    assert_eq!(e, IdentError::NoClosedLoop { logs: 1 });
    assert!(e.to_string().contains("closed-loop"), "{e}");
    let f = fit_plant(&[open, closed], &base).unwrap();
    assert_eq!(f.regulators.len(), 2, "the regulator from both");
    // k-fold counts the closed-loop logs only.
    let e = k_fold(&[open, closed], 2, &base).unwrap_err();
    assert_eq!(e, IdentError::Folds { folds: 2, logs: 1 });
}

/// A log that does not pin the regulator (its command held, so neither time constant acts) is left out of the
/// regulator's medians: the plant's is the other log's, as fitted alone, and the table says so; that log does not
/// pin its delay, so the delay stays the base's, and the table says that too.
#[test]
fn a_log_that_does_not_resolve_the_regulator_is_left_out_of_it() {
    let authors = AuthorsControllers::compiled();
    let held_rows: Vec<SyntheticRow> = contact_and_release()
        .into_iter()
        .map(|r| SyntheticRow { closed: None, p_cmd: [0.05, 0.0069, 0.0069], p_meas: [0.05, 0.0069, 0.0069], ..r })
        .collect();
    let held = log_of("sysid/trial_1.txt", &held_rows);
    // A closed-loop log the simulator's plant made, its pressures those of a lag (the synthetic template's are not).
    let mut template = contact_and_release();
    template.iter_mut().filter_map(|r| r.closed.as_mut()).for_each(|c| (c.mode, c.tau_hat) = (0, 0.0));
    let base = PlantParams::default();
    let made = compare(&log_of("template", &template), &|k| authors.for_kind(k), &base).unwrap().1;
    let closed = as_smc_log("smc_contact/trial_1.txt", &made);
    let both =
        fit_and_grade(&[FitLog::Authors(&held, &authors), FitLog::Authors(&closed, &authors)], None, &base).unwrap();
    let alone = fit_plant(&[FitLog::Authors(&closed, &authors)], &base).unwrap();
    let r = &both.all.regulators;
    assert!(!r[0].resolved && r[1].resolved, "{r:?}");
    assert_eq!(both.all.regulator, alone.regulator);
    // This log's pressures do not pin the delay (10 ms either way within the sensing noise): the base's is kept.
    assert!(!r[1].delay_pinned() && !both.all.delay_pinned, "{r:?}");
    assert_eq!(both.all.regulator, [r[1].tau_fill, r[1].tau_vent, base.regulator.delay]);
    let text = both.text_table();
    assert!(text.contains("the regulator from 1 of the 2 logs"), "{text}");
    assert!(text.contains("the delay is the base plant's: no log that resolves the regulator pins it"), "{text}");
}

/// The plant's regulator from the logs' own fits: fill and vent the medians of the logs that resolve them; the
/// delay their median only if one of them pins it (an excitation trial's flat valley gave 165 ms), the base's
/// otherwise; and the base's wholly when no log resolves the regulator.
#[test]
fn the_delay_comes_only_from_logs_that_pin_it() {
    use softsmart_ident::plant_fit::regulator_of;
    use softsmart_sim::regulator_fit::{PRESSURE_NOISE_PSI, RegulatorFit};
    let base = PlantParams::default().regulator;
    let fit = |tau: f64, delay: f64, resolved: bool, delay_rise: f64| RegulatorFit {
        tau_fill: tau,
        tau_vent: tau + 0.1,
        delay,
        rms_psi: 0.1,
        rise_psi: [0.5, 0.5, delay_rise * PRESSURE_NOISE_PSI],
        resolved,
    };
    let unpinned = [fit(0.5, 0.165, true, 0.5), fit(0.7, 0.02, true, 0.5), fit(0.6, 0.4, true, 0.9)];
    let r = regulator_of(&unpinned, &base);
    assert_eq!((r.tau_fill, r.tau_vent, r.delay), (0.6, 0.7, base.delay), "no log pins the delay: {r:?}");
    let mut one_pins = unpinned;
    one_pins[1].rise_psi[2] = 2.0 * PRESSURE_NOISE_PSI;
    assert!(one_pins[1].delay_pinned() && !one_pins[0].delay_pinned());
    assert_eq!(regulator_of(&one_pins, &base).delay, 0.165, "the median of the three");
    // A log that pins its delay but not its fill and vent is not one of them.
    let unresolved = [fit(0.5, 0.165, true, 0.5), fit(0.9, 0.01, false, 5.0)];
    assert_eq!(regulator_of(&unresolved, &base).delay, base.delay);
    assert_eq!(regulator_of(&[fit(0.9, 0.01, false, 5.0)], &base), base);
    assert_ne!(base.delay, 0.165);
}
