//! The fitter on data made by an independent forward model: the simulator's plant (its own ROS2 stepper,
//! regulators and sampling), written in the authors' open-loop format and read back by the log reader, so
//! the whole path log → trial → fit is checked against a known truth.

use softsmart_data::synthetic::authors_log_text;
use softsmart_data::{ReadOptions, authors::parse_authors_log};
use softsmart_ident::{FitOptions, Trial, fit_trials, summarise};
use softsmart_model::{Identified, Model};
use softsmart_sim::PlantParams;
use softsmart_sim::excitation::{Excitation, open_loop_rows};

/// The truth: the paper's identified values, with the plant's damping constant (no speed dependence: the
/// model class the fitter assumes).
fn plant() -> PlantParams {
    let model =
        Model { identified: Identified { k: 0.49, d: 0.86, alpha: 1.26, ..Identified::default() }, ..Model::default() };
    PlantParams { model, fast_damping: 0.86, ..PlantParams::default() }
}

fn trial(seed: u64, theta_noise: f64) -> Trial {
    let p = plant();
    let rows = open_loop_rows(&p, &Excitation::eq20(2.5, seed), 69.0, 48.0, theta_noise, 0.0, seed);
    let text = authors_log_text(&rows, &p.model.geometry, &p.model.offset);
    let log = parse_authors_log(&format!("plant-{seed}.txt"), &text, &ReadOptions::default()).unwrap();
    Trial::from_log(&log).unwrap()
}

/// Without noise the truth comes back within 0.2 % (measured: 0.03 %; the fitter integrates the 48-Hz samples
/// of the pressures, the plant the continuous ones: that difference, not the optimiser, sets the tolerance) and
/// the output fit exceeds 99.9 %.
#[test]
fn the_plants_truth_comes_back_from_its_logs() {
    let tr = trial(20, 0.0);
    let f = fit_trials(&[&tr], &FitOptions::default());
    let want = plant().model.identified;
    eprintln!("noise-free fit: {:?}, fit {:?} %", f.params, f.fit_percent);
    for (got, want, name) in
        [(f.params.k, want.k, "k"), (f.params.d, want.d, "d"), (f.params.alpha, want.alpha, "alpha")]
    {
        assert!((got - want).abs() <= 0.002 * want, "{name}: {got} vs {want} ({:?})", f.status);
    }
    assert!(f.fit_percent[0] > 99.9, "{:?}", f.fit_percent);
}

/// With 1-mrad capture noise (five times the logged hold noise), four trials of different phases: each fit is
/// within 1 % of the truth (measured: ≤ 0.5 %).
#[test]
fn with_capture_noise_each_trial_lands_near_the_truth() {
    let want = plant().model.identified;
    for seed in [1, 2, 3, 4] {
        let f = fit_trials(&[&trial(seed, 1e-3)], &FitOptions::default());
        eprintln!("seed {seed}: {:?}", f.params);
        for (got, want, name) in
            [(f.params.k, want.k, "k"), (f.params.d, want.d, "d"), (f.params.alpha, want.alpha, "alpha")]
        {
            assert!((got - want).abs() <= 0.01 * want, "seed {seed} {name}: {got} vs {want}");
        }
    }
}

/// The reported 95 % interval (Student t over per-trial fits) is an interval that covers: over 20 independent
/// studies of 4 noisy trials each (1 mrad), it covers the truth of every parameter in at least 16 (80 %; the
/// nominal rate is 95 %, and P(≤ 15 of 20) at 95 % is 1.6 %), and it is narrow enough to mean something.
#[test]
fn the_reported_interval_covers_the_truth() {
    let want = plant().model.identified;
    let mut covered = [0usize; 3];
    for study in 0..20u64 {
        let fits: Vec<_> =
            (0..4).map(|i| fit_trials(&[&trial(1000 + 10 * study + i, 1e-3)], &FitOptions::default()).params).collect();
        for (c, (get, truth)) in covered.iter_mut().zip([
            ((|p: &softsmart_ident::Params| p.k) as fn(&softsmart_ident::Params) -> f64, want.k),
            (|p| p.d, want.d),
            (|p| p.alpha, want.alpha),
        ]) {
            let s = summarise(&fits.iter().map(get).collect::<Vec<_>>());
            assert!(s.half_width_95 < 0.05 * truth, "interval too wide to mean anything: {s:?}");
            if (s.mean - truth).abs() <= s.half_width_95 {
                *c += 1;
            }
        }
    }
    eprintln!("95 % intervals covered the truth in {covered:?} of 20 studies (k, d, alpha)");
    assert!(covered.iter().all(|&c| c >= 16), "covered in {covered:?} of 20 studies (k, d, alpha)");
}

/// Another robot: a 0.25-m segment of 0.5 kg with a 0.09-m triangle. Identified with its own geometry
/// (`ProtocolOptions::geometry`, `identify --geometry`), two noise-free trials give its k, d, α back within 0.05 %
/// (measured: at most 0.02 %) and the model file keeps the geometry; identified as the authors' robot, the same logs
/// give a k 43 % low (README's figures), since G and M differ.
#[test]
fn another_robot_is_identified_with_its_own_geometry() {
    use softsmart_ident::{ModelClass, ProtocolOptions, identify};
    let geometry = softsmart_model::Geometry { mass: 0.5, length: 0.25, l_tri: 0.09, ..Default::default() };
    let p = PlantParams { model: Model { geometry, ..plant().model }, ..plant() };
    let trial = |seed: u64| {
        let rows = open_loop_rows(&p, &Excitation::eq20(2.5, seed), 69.0, 48.0, 0.0, 0.0, seed);
        let text = authors_log_text(&rows, &p.model.geometry, &p.model.offset);
        Trial::from_log(&parse_authors_log(&format!("robot-{seed}.txt"), &text, &ReadOptions::default()).unwrap())
            .unwrap()
    };
    let trials = [trial(31), trial(32)];
    let want = p.model.identified;
    let options = ProtocolOptions { class: ModelClass::Constant, geometry, ..ProtocolOptions::default() };
    let own = identify(&trials, &options).unwrap().model;
    eprintln!("own geometry: {:?}", own.identified);
    assert_eq!(own.geometry, geometry);
    for (got, want, name) in
        [(own.identified.k, want.k, "k"), (own.identified.d, want.d, "d"), (own.identified.alpha, want.alpha, "alpha")]
    {
        assert!((got - want).abs() <= 0.0005 * want, "{name}: {got} vs {want}");
    }
    let authors = identify(&trials, &ProtocolOptions { geometry: Default::default(), ..options }).unwrap().model;
    eprintln!("the authors' geometry: {:?}", authors.identified);
    let low = 1.0 - authors.identified.k / want.k;
    assert!((0.425..0.435).contains(&low), "k {} vs {}: {:.1} % low", authors.identified.k, want.k, 100.0 * low);
}
