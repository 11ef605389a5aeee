//! Parameters recovered from simulated excitation data (issue 5, item 6).

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use softsmart_ident::{FitOptions, Params, Trial, fit_trials, simulate_theta};
use softsmart_model::{OffsetModel, pressure_map, top_position};

const TRUTH: Params = Params::constant(0.49, 0.86, 1.26);

/// An eq. 20 excitation (10 sines, 0.001–0.1 Hz, amplitude 2.5 psi each, clipped to [1, 25] psi) through an ideal
/// regulator, sampled at 48 Hz for 69 s; θ simulated with the truth (plus noise σ), θ(0) at rest.
fn synthetic_trial(seed: u64, noise: f64) -> Trial {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phases: Vec<f64> = (0..10).map(|_| rng.random_range(0.0..std::f64::consts::TAU)).collect();
    let psi = 5.3;
    let map = pressure_map(psi);
    let n = (69.0 * 48.0) as usize;
    let mut tr = Trial {
        file: format!("synthetic-{seed}"),
        t: vec![],
        theta: vec![],
        psi: vec![],
        u: vec![],
        u_cmd: vec![],
        top: vec![],
    };
    for i in 0..n {
        let t = i as f64 / 48.0;
        let p_psi = if t < 60.0 {
            (0..10)
                .map(|j| 2.5 * (std::f64::consts::TAU * (0.001 + 0.011 * j as f64) * t + phases[j]).sin() + 1.25)
                .sum::<f64>()
                .clamp(1.0, 25.0)
        } else {
            1.0
        };
        let p1 = p_psi * 0.006_894_757;
        tr.t.push(t);
        tr.psi.push(psi);
        tr.u.push(map[0] * p1 + (map[1] + map[2]) * 0.006_894_757);
        tr.theta.push(-0.09);
        tr.top.push([0.0, 0.0, 0.185]);
    }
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
