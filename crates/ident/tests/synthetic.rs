//! Parameters recovered from simulated excitation data (issue 5, item 6).

use crate::common;

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use softsmart_ident::{FitOptions, Params, Trial, fit_trials, simulate_theta};
use softsmart_model::{OffsetModel, top_position};

const TRUTH: Params = Params::constant(0.49, 0.86, 1.26);

/// An eq. 20 excitation (10 sines, 0.001–0.1 Hz, amplitude 2.5 psi each, clipped to [1, 25] psi) through an ideal
/// regulator, sampled at 48 Hz for 69 s; θ simulated with the truth (plus noise σ), θ(0) at rest.
fn synthetic_trial(seed: u64, noise: f64) -> Trial {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tr = common::excitation_from(&mut rng, seed);
    let psi = tr.psi[0];
    let sim = simulate_theta(&tr, &TRUTH, &FitOptions::default());
    let g = softsmart_model::Geometry::default();
    let o = OffsetModel::default();
    for (i, th) in sim.into_iter().enumerate() {
        let z: f64 = rng.sample(rand_distr::StandardNormal);
        tr.theta[i] = th + noise * z;
        tr.top[i] = top_position(g.length, psi, th, o.signed_offset(&g, psi, th));
    }
    tr
}

#[test]
fn noise_free_data_give_back_the_truth_within_one_percent() {
    let tr = synthetic_trial(7, 0.0);
    let f = fit_trials(&[&tr], &FitOptions::default());
    for (got, want, name) in
        [(f.params.k, TRUTH.k, "k"), (f.params.d, TRUTH.d, "d"), (f.params.alpha, TRUTH.alpha, "alpha")]
    {
        assert!((got - want).abs() <= 0.01 * want, "{name}: {got} vs {want} ({:?})", f.status);
    }
    assert!(f.fit_percent[0] > 99.0, "{:?}", f.fit_percent);
}

#[test]
fn the_wrong_offset_sign_fits_worse() {
    let tr = synthetic_trial(9, 2e-4);
    let right = fit_trials(&[&tr], &FitOptions::default());
    let wrong =
        fit_trials(&[&tr], &FitOptions { sign: softsmart_model::OffsetSign::Opposite, ..FitOptions::default() });
    assert!(wrong.rms_rad > right.rms_rad, "{} vs {}", wrong.rms_rad, right.rms_rad);
}

#[test]
fn copies_of_one_trial_give_zero_bounds_and_a_warning_naming_each() {
    use softsmart_ident::{ModelClass, ProtocolOptions, identify};
    let options = ProtocolOptions { class: ModelClass::Constant, ..ProtocolOptions::default() };
    let tr = synthetic_trial(11, 2e-4);
    let copies = identify(&[tr.clone(), tr.clone()], &options).unwrap();
    let id = &copies.model.identified;
    assert_eq!((id.k_bound, id.d_bound, id.alpha_bound), (0.0, 0.0, 0.0));
    assert_eq!(copies.warnings.len(), 3, "{:?}", copies.warnings);
    for (w, name) in copies.warnings.iter().zip(["k", "d", "alpha"]) {
        assert!(w.starts_with(&format!("the bound of {name} is 0: the 2 trials gave the same {name}")), "{w}");
        assert!(w.ends_with("identify from distinct trials") && !w.contains("  "), "one line of words: {w:?}");
    }
    let text = copies.model_file_text(&["a.txt", "a-copy.txt"], &options, 0.0);
    assert_eq!(text.matches("# Warning: the bound of").count(), 3, "{text}");
    // Two distinct trials spread, and nothing is said.
    let distinct = identify(&[tr, synthetic_trial(12, 2e-4)], &options).unwrap();
    let id = &distinct.model.identified;
    assert!(id.k_bound > 0.0 && id.d_bound > 0.0 && id.alpha_bound > 0.0, "{id:?}");
    assert!(distinct.warnings.is_empty(), "{:?}", distinct.warnings);
    assert!(!distinct.model_file_text(&["a.txt", "b.txt"], &options, 0.0).contains("Warning"));
}
