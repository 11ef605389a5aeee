//! The identification figures of the README on the nine shared trials, pinned (skipped, saying so, without
//! the authors' logs; CI sets SOFTSMART_REQUIRE_DATA=1). Tolerances: parameters within 0.5 % of the value
//! printed to three decimals (the fit is deterministic; the tolerance absorbs the rounding of the printed
//! value and floating-point differences between machines), fit percentages within 0.1 point.

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::{ModelClass, ProtocolOptions, Trial, identify};

/// Per trial, the constant class: k, d, α, fit %, leave-one-out fit % (README, identification table).
const PER_TRIAL: [(f64, f64, f64, f64, f64); 9] = [
    (1.116, 2.877, 3.958, 85.0, 82.4),
    (0.983, 2.165, 3.147, 89.2, 57.6),
    (0.704, 1.396, 1.816, 82.0, 12.1),
    (0.774, 1.518, 2.321, 83.2, 60.4),
    (0.717, 1.516, 2.205, 80.9, 69.2),
    (0.475, 0.867, 1.346, 73.0, 63.0),
    (0.474, 0.753, 1.387, 88.4, 64.1),
    (0.448, 0.853, 1.332, 81.9, 45.9),
    (0.475, 0.978, 1.504, 83.4, 53.6),
];
/// The pooled fit (the model file's nominal k, d, α).
const POOLED: (f64, f64, f64) = (0.580, 1.141, 1.718);
/// Mean and 95 % half-width of the per-trial values, and the authors' Δ over 18 half-trial fits.
const MEAN: (f64, f64, f64) = (0.685, 1.436, 2.113);
const HALF_WIDTH: (f64, f64, f64) = (0.187, 0.541, 0.704);
const AUTHORS_DELTA: (f64, f64, f64) = (0.486, 0.849, 1.317);

fn near(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() <= 0.005 * want.abs() + 5e-4, "{what}: {got:.4} against {want}");
}

#[test]
fn the_nine_trials_give_the_readme_figures() {
    let Some(data) = authors_data_or_skip("the_nine_trials_give_the_readme_figures") else { return };
    let trials: Vec<Trial> = (1..=9)
        .map(|n| {
            let log = read_authors_log(&data.join(format!("sysid/trial_{n}.txt")), &ReadOptions::default()).unwrap();
            Trial::from_log(&log).unwrap()
        })
        .collect();
    let options = ProtocolOptions { leave_one_out: true, class: ModelClass::Constant, ..ProtocolOptions::default() };
    let id = identify(&trials, &options).unwrap();
    assert_eq!(id.sign, softsmart_model::OffsetSign::Signed, "the data prefer r_s = sign(θ)·r");
    let r = id.report();
    let loo = id.leave_one_out_fit_percent.as_ref().unwrap();
    for (i, (k, d, a, fit, l)) in PER_TRIAL.into_iter().enumerate() {
        let f = &r.per_trial[i];
        near(f.params.k, k, &format!("trial {} k", i + 1));
        near(f.params.d, d, &format!("trial {} d", i + 1));
        near(f.params.alpha, a, &format!("trial {} alpha", i + 1));
        assert!((f.fit_percent[0] - fit).abs() <= 0.1, "trial {} fit {}", i + 1, f.fit_percent[0]);
        assert!((loo[i] - l).abs() <= 0.1, "trial {} leave-one-out fit {}", i + 1, loo[i]);
    }
    let p = r.pooled.params;
    near(p.k, POOLED.0, "pooled k");
    near(p.d, POOLED.1, "pooled d");
    near(p.alpha, POOLED.2, "pooled alpha");
    for (s, (m, h), name) in [
        (r.k, (MEAN.0, HALF_WIDTH.0), "k"),
        (r.d, (MEAN.1, HALF_WIDTH.1), "d"),
        (r.alpha, (MEAN.2, HALF_WIDTH.2), "alpha"),
    ] {
        near(s.mean, m, &format!("mean {name}"));
        near(s.half_width_95, h, &format!("95 % half-width {name}"));
    }
    let half = id.half_trial.as_ref().expect("fitted with the leave-one-out report");
    near(half.k.authors_delta, AUTHORS_DELTA.0, "authors' Delta k");
    near(half.d.authors_delta, AUTHORS_DELTA.1, "authors' Delta d");
    near(half.alpha.authors_delta, AUTHORS_DELTA.2, "authors' Delta alpha");
    // Issue 12: the classes side by side. The default class generalises best, and reaches the target of a mean
    // leave-one-out fit of 70 % where the constant class has 56.5 %.
    let classes = id.classes.as_ref().expect("every class with --leave-one-out");
    assert_eq!(classes.len(), ModelClass::ALL.len());
    let best = classes.iter().max_by(|a, b| a.leave_one_out_mean_percent.total_cmp(&b.leave_one_out_mean_percent));
    let best = best.unwrap();
    assert_eq!(best.model_class, softsmart_ident::protocol::DEFAULT_CLASS.name());
    assert!(best.leave_one_out_mean_percent >= 70.0, "{}: {}", best.model_class, best.leave_one_out_mean_percent);
    assert_eq!(classes[0].leave_one_out_fit_percent, *loo, "the constant class's row is the run's own");
    // AIC and BIC follow the pooled residuals: the hysteresis class has the lowest of both.
    for c in classes {
        assert!(best.aic <= c.aic && best.bic <= c.bic, "{} against {}", best.model_class, c.model_class);
    }
    // README's explanation of trial 3: its leave-one-out fit is 12.1 % with the constant class and 69.2 % with the
    // hysteresis class, and its own static gain α/k is 13 % below the pooled one.
    assert!((best.leave_one_out_fit_percent[2] - 69.2).abs() <= 0.1, "{:?}", best.leave_one_out_fit_percent);
    let own = r.per_trial[2].params;
    let below = 1.0 - (own.alpha / own.k) / (r.pooled.params.alpha / r.pooled.params.k);
    assert!((below - 0.13).abs() <= 0.005, "trial 3's static gain {below} below the pooled one");
    let mean_loo = loo.iter().sum::<f64>() / 9.0;
    assert!((mean_loo - 56.5).abs() <= 0.1, "mean leave-one-out fit {mean_loo}");
    // The model file holds the pooled values and the half-widths.
    near(id.model.identified.k_bound, HALF_WIDTH.0, "model k bound");
    // settings/identified-sysid.toml (the detection study's default spread of plants) is this model.
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../settings/identified-sysid.toml")).unwrap();
    let committed: softsmart_model::Model = toml::from_str(&text).unwrap();
    let (a, b) = (committed.identified, id.model.identified);
    for (x, y, what) in [
        (a.k, b.k, "k"),
        (a.d, b.d, "d"),
        (a.alpha, b.alpha, "alpha"),
        (a.k_bound, b.k_bound, "k_bound"),
        (a.d_bound, b.d_bound, "d_bound"),
        (a.alpha_bound, b.alpha_bound, "alpha_bound"),
    ] {
        assert!(
            (x - y).abs() <= 1e-9 * y.abs(),
            "settings/identified-sysid.toml {what} = {x}, identify gives {y}: regenerate it"
        );
    }
}
