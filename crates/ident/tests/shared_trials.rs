//! The identification figures of the README on the nine shared trials, pinned (skipped, saying so, without
//! the authors' logs; CI sets SOFTSMART_REQUIRE_DATA=1). Tolerances: parameters within 0.5 % of the value
//! printed to three decimals (the fit is deterministic; the tolerance absorbs the rounding of the printed
//! value and floating-point differences between machines), fit percentages within 0.1 point.

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::{ProtocolOptions, Trial, identify};

/// Per trial: k, d, α, fit %, leave-one-out fit % (README, identification table).
const PER_TRIAL: [(f64, f64, f64, f64, f64); 9] = [
    (1.114, 2.868, 3.948, 85.0, 82.4),
    (0.987, 2.179, 3.164, 89.2, 57.6),
    (0.704, 1.395, 1.817, 82.0, 12.1),
    (0.774, 1.519, 2.322, 83.2, 60.4),
    (0.719, 1.523, 2.212, 80.9, 69.2),
    (0.475, 0.870, 1.348, 73.0, 63.0),
    (0.474, 0.752, 1.385, 88.4, 64.0),
    (0.449, 0.855, 1.333, 81.9, 46.0),
    (0.475, 0.979, 1.503, 83.4, 53.6),
];
/// The pooled fit (the model file's nominal k, d, α).
const POOLED: (f64, f64, f64) = (0.580, 1.143, 1.719);
/// Mean and 95 % half-width of the per-trial values, and the authors' Δ over 18 half-trial fits.
const MEAN: (f64, f64, f64) = (0.686, 1.438, 2.115);
const HALF_WIDTH: (f64, f64, f64) = (0.187, 0.540, 0.704);
const AUTHORS_DELTA: (f64, f64, f64) = (0.485, 0.849, 1.317);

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
    let id = identify(&trials, &ProtocolOptions { leave_one_out: true, ..ProtocolOptions::default() }).unwrap();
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
    near(id.half_trial.k.authors_delta, AUTHORS_DELTA.0, "authors' Delta k");
    near(id.half_trial.d.authors_delta, AUTHORS_DELTA.1, "authors' Delta d");
    near(id.half_trial.alpha.authors_delta, AUTHORS_DELTA.2, "authors' Delta alpha");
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
