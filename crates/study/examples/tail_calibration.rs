//! The calibration behind `softsmart_study::tail`'s tests: over many seeded samples, the quantiles of
//! ln(estimate / truth) of `expected_false` and the coverage of `expected_false_upper`, for exponential peaks
//! (n = 300, at n·P = 1, 0.1, 0.01) and for maxima of 200 Gaussian samples (n = 300, at the levels one peak in 300,
//! 3000 and 30 000 reaches). `cargo run --release -p softsmart-study --example tail_calibration`.
use rand::{SeedableRng, rngs::ChaCha8Rng};
use rand_distr::{Distribution, Exp, Normal};
use softsmart_study::tail::{expected_false, expected_false_upper};

/// The 1, 5, 10, 50, 90, 95 and 99 % quantiles, to two decimals.
fn quantiles(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    [0.01, 0.05, 0.1, 0.5, 0.9, 0.95, 0.99]
        .iter()
        .map(|p| (v[((p * v.len() as f64) as usize).min(v.len() - 1)] * 100.0).round() / 100.0)
        .collect()
}

/// ln(estimate / truth) and the upper bound's coverage over `samples` draws of n = 300 peaks at level `x`.
fn run(samples: usize, x: f64, truth: f64, mut draw: impl FnMut() -> Vec<f64>) -> (Vec<f64>, f64) {
    let (mut ln, mut covered) = (Vec::new(), 0);
    for _ in 0..samples {
        let peaks = draw();
        ln.push((expected_false(&peaks, x) / truth).ln());
        covered += usize::from(expected_false_upper(&peaks, x, 0.95) >= truth);
    }
    (quantiles(ln), covered as f64 / samples as f64)
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (n, sigma) = (300usize, 0.004);
    let e = Exp::new(1.0 / sigma).unwrap();
    for np in [1.0, 0.1, 0.01] {
        let x = 1.0 + sigma * (n as f64 / np).ln();
        let (q, cover) = run(4000, x, np, || (0..n).map(|_| 1.0 + e.sample(&mut rng)).collect());
        println!("exponential peaks, n*P = {np}: ln(estimate/truth) quantiles {q:?}; upper bound's coverage {cover}");
    }
    let g = Normal::new(0.0, 1.0).unwrap();
    let mut rng2 = ChaCha8Rng::seed_from_u64(2);
    let mut peak = move || (0..200).map(|_| g.sample(&mut rng2)).fold(f64::MIN, f64::max);
    let mut reference: Vec<f64> = (0..300_000).map(|_| peak()).collect();
    reference.sort_by(|a, b| b.total_cmp(a));
    for one_in in [300, 3000, 30_000] {
        let rank = 300_000 / one_in;
        let (x, truth) = (reference[rank], n as f64 * rank as f64 / 300_000.0);
        let (q, cover) = run(1000, x, truth, || (0..n).map(|_| peak()).collect());
        println!("Gaussian maxima, 1 in {one_in}: ln(estimate/truth) quantiles {q:?}; upper bound's coverage {cover}");
    }
}
