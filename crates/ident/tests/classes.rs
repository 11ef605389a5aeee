//! The model classes (issue 12): a class recovers its own truth from data it made, extends the constant class
//! (never fits worse), and the identification's integration step is accurate enough on the shared trials.

use crate::common;

use softsmart_data::shared::authors_data_or_skip;
use softsmart_data::{ReadOptions, read_authors_log};
use softsmart_ident::fit::neutral;
use softsmart_ident::{FitOptions, ModelClass, Params, Trial, fit_trials, fit_trials_from, simulate_theta};
use softsmart_model::Terms;

/// The shared excitation (`common::excitation`), θ simulated by `p` under `class` from a rest at −0.09 rad.
fn trial(seed: u64, p: &Params, class: ModelClass) -> Trial {
    let mut tr = common::excitation(seed);
    tr.theta = simulate_theta(&tr, p, &FitOptions { class, ..FitOptions::default() });
    tr
}

/// Noise-free data of the hysteresis class, pooled over three trials, give back its parameters (the start is the
/// class's own, far from the truth): the ratios d/k, α/k, k_h/k and the play within 1 %, the common scale of
/// k, d, α, k_h within 3 % (it is seen only through gravity: their correlations are 0.999, and LM stops at a
/// relative change of 1e-7 in the cost).
#[test]
fn the_hysteresis_class_recovers_its_truth() {
    let truth =
        Params { terms: Terms { k_h: 0.08, play: 0.12, ..Terms::default() }, ..Params::constant(0.3, 0.4, 0.8) };
    let trials: Vec<Trial> = (1..=3).map(|s| trial(s, &truth, ModelClass::Hysteresis)).collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let f = fit_trials(&refs, &FitOptions { class: ModelClass::Hysteresis, ..FitOptions::default() });
    let p = f.params;
    let ratios = |p: &Params| [p.d / p.k, p.alpha / p.k, p.terms.k_h / p.k, p.terms.play];
    for ((got, want), name) in ratios(&p).into_iter().zip(ratios(&truth)).zip(["d/k", "alpha/k", "k_h/k", "play"]) {
        assert!((got - want).abs() <= 0.01 * want, "{name}: {got} against {want} ({f:?})");
    }
    assert!((p.k - truth.k).abs() <= 0.03 * truth.k, "k: {} against {}", p.k, truth.k);
    assert!(f.fit_percent.iter().all(|&x| x > 99.0), "{:?}", f.fit_percent);
    // A constant model cannot: it leaves a tenth of the output unexplained or more.
    let c = fit_trials(&refs, &FitOptions::default());
    assert!(c.rss > 10.0 * f.rss, "constant {} against hysteresis {}", c.rss, f.rss);
}

/// Data of the regulator-lag class (the input through a 0.3-s lag from the command) give back the lag within 1 %
/// and k/α, d/α within 1 %, from a start at 0.5 s; the constant class, which takes the command as the input,
/// fits them worse.
#[test]
fn the_regulator_lag_class_recovers_its_lag() {
    let truth = Params { terms: Terms { input_lag: 0.3, ..Terms::default() }, ..Params::constant(0.49, 0.86, 1.26) };
    let trials: Vec<Trial> = (1..=2).map(|s| trial(s, &truth, ModelClass::RegulatorLag)).collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let f = fit_trials(&refs, &FitOptions { class: ModelClass::RegulatorLag, ..FitOptions::default() });
    let p = f.params;
    assert!((p.terms.input_lag - 0.3).abs() <= 0.003, "{f:?}");
    for (got, want, name) in
        [(p.k / p.alpha, truth.k / truth.alpha, "k/alpha"), (p.d / p.alpha, truth.d / truth.alpha, "d/alpha")]
    {
        assert!((got - want).abs() <= 0.01 * want, "{name}: {got} against {want}");
    }
    let c = fit_trials(&refs, &FitOptions::default());
    assert!(c.rss > 10.0 * f.rss, "constant {} against regulator-lag {}", c.rss, f.rss);
}

/// On data of the constant class every class that contains it (all but the hysteresis class, whose set makes θ(0) a
/// rest at zero input, which these trials' θ(0) is not), started from the constant fit with its terms neutral, fits as well
/// (within 1e-6 of the cost, LM's tolerance, or 1e-8 rad² over the 6624 rows, an RMS of 1.2·10⁻⁶ rad: the noise-free
/// fits are at round-off), and its extra terms stay near neutral.
#[test]
fn every_class_extends_the_constant_one() {
    let truth = Params::constant(0.49, 0.86, 1.26);
    let trials: Vec<Trial> = (1..=2).map(|s| trial(s, &truth, ModelClass::Constant)).collect();
    let refs: Vec<&Trial> = trials.iter().collect();
    let c = fit_trials(&refs, &FitOptions::default());
    for class in &[ModelClass::CubicStiffness, ModelClass::AngleGain, ModelClass::SpeedDamping] {
        let o = FitOptions { class: *class, ..FitOptions::default() };
        let f = fit_trials_from(&refs, &o, Some(neutral(*class, c.params)));
        assert!(f.rss <= c.rss * (1.0 + 1e-6) + 1e-8, "{class}: {} against {}", f.rss, c.rss);
        let t = f.params.terms;
        assert!(t.k3.abs() < 0.05 && t.alpha_theta.abs() < 0.01, "{class}: {t:?}");
        assert_eq!(f.correlations.len(), class.parameter_count());
    }
}

/// The identification's step (at most 50 ms, spanning whole rows) against a 1-ms integration on the nine shared
/// trials: within 2.5·10⁻³ rad for the constant and the hysteresis class at their pooled fits (README).
#[test]
fn the_fit_step_is_within_its_stated_accuracy_on_the_shared_trials() {
    let Some(data) = authors_data_or_skip("the_fit_step_is_within_its_stated_accuracy_on_the_shared_trials") else {
        return;
    };
    let trials: Vec<Trial> = (1..=9)
        .map(|n| {
            let log = read_authors_log(&data.join(format!("sysid/trial_{n}.txt")), &ReadOptions::default()).unwrap();
            Trial::from_log(&log).unwrap()
        })
        .collect();
    let hysteresis = Params {
        terms: Terms { k_h: 0.0474, play: 0.137, ..Terms::default() },
        ..Params::constant(0.148, 0.156, 0.310)
    };
    for (class, p) in [(ModelClass::Constant, Params::constant(0.58, 1.14, 1.72)), (ModelClass::Hysteresis, hysteresis)]
    {
        let mut worst: f64 = 0.0;
        for tr in &trials {
            let fine = simulate_theta(tr, &p, &FitOptions { max_step: 0.001, class, ..FitOptions::default() });
            let used = simulate_theta(tr, &p, &FitOptions { class, ..FitOptions::default() });
            worst = worst.max(fine.iter().zip(&used).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
        }
        assert!(worst <= 2.5e-3, "{class}: {worst} rad");
    }
}

/// The protocol's per-trial fits (the model file's bounds) free k, d, α and hold the class's terms at the pooled
/// fit's. Three noise-free trials of one robot of the hysteresis class, each its own excitation: every trial's k_h
/// and play are the pooled ones to the bit, and k, d, α the truth's within 3 % (the common scale is seen only
/// through gravity, as in `the_hysteresis_class_recovers_its_truth`), so the bounds are under a tenth of the
/// nominal values. Freed per trial, the set trades against that common scale (on the shared trials k ran from 0.15
/// to 7.6 around a pooled 0.15, wider than any band around it).
#[test]
fn the_per_trial_fits_hold_the_class_terms_at_the_pooled_fit() {
    let truth =
        Params { terms: Terms { k_h: 0.08, play: 0.12, ..Terms::default() }, ..Params::constant(0.3, 0.4, 0.8) };
    let trials: Vec<Trial> = (1..=3).map(|s| trial(s, &truth, ModelClass::Hysteresis)).collect();
    let options = softsmart_ident::ProtocolOptions { class: ModelClass::Hysteresis, ..Default::default() };
    let id = softsmart_ident::identify(&trials, &options).unwrap();
    let r = id.report();
    for f in &r.per_trial {
        assert_eq!(f.params.terms, r.pooled.params.terms, "a trial's terms are the pooled fit's");
        for (got, want, name) in
            [(f.params.k, truth.k, "k"), (f.params.d, truth.d, "d"), (f.params.alpha, truth.alpha, "alpha")]
        {
            assert!((got - want).abs() <= 0.03 * want, "{name}: {got} against {want}");
        }
    }
    let b = id.model.identified;
    for (bound, nominal, name) in [(b.k_bound, b.k, "k"), (b.d_bound, b.d, "d"), (b.alpha_bound, b.alpha, "alpha")] {
        assert!(bound > 0.0 && bound < 0.1 * nominal, "{name}: bound {bound} against nominal {nominal}");
    }
    // The model file's trial spread is that of these per-trial fits, and it round-trips through the file.
    let fits: Vec<[f64; 3]> = r.per_trial.iter().map(|f| [f.params.k, f.params.d, f.params.alpha]).collect();
    assert_eq!(b.trial_spread, softsmart_model::TrialSpread::of(&fits));
    let t = b.trial_spread.expect("three trials of positive k, d, alpha");
    assert!((t.log_mean[0] - truth.k.ln()).abs() < 0.03 && t.trials == 3, "{t:?}");
    let back: softsmart_model::Model = toml::from_str(&toml::to_string(&id.model).unwrap()).unwrap();
    assert_eq!(back.identified.trial_spread, b.trial_spread);
    // The text report gives the spread's standard deviations, and what the other two parameters leave of them.
    let text = id.text_report(&["a", "b", "c"]);
    let sd = |i: usize| t.log_cov[i][i].sqrt();
    let line = format!("trials' spread (sd of log k, log d, log alpha): {:.3} {:.3} {:.3}", sd(0), sd(1), sd(2));
    assert!(text.contains(&line), "{text}");
    let given = |i: usize| t.conditional_log_sd(i).unwrap();
    assert!(text.contains(&format!("; given the other two {:.3} {:.3} {:.3}\n", given(0), given(1), given(2))));
}
