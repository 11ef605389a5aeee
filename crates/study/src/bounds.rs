//! What a study's counts allow one to say: exact one-sided confidence bounds on its rates, so that "703/703 detected"
//! and "0 false detections in 297 free trials" are read with the number of trials behind them.
//!
//! - A probability from x successes in n trials (a contact detected, a trial with a false detection): the exact
//!   Clopper–Pearson bounds (Clopper & Pearson 1934), the lower bound B⁻¹(1 − c; x, n − x + 1) and the upper bound
//!   B⁻¹(c; x + 1, n − x), B the beta distribution; for x = n the lower bound is (1 − c)^{1/n}, for x = 0 the upper
//!   bound is 1 − (1 − c)^{1/n}.
//! - A rate from k events in an exposure T (false detections per hour watched): the exact Poisson upper bound
//!   Γ⁻¹(c; k + 1, 1)/T (Garwood 1936), for k = 0 −ln(1 − c)/T (≈ 3/T at c = 95 %, the "rule of three").
//!
//! - A quantile of a sample (the p50 and p90 latency): the distribution-free interval between two order statistics
//!   (Hahn & Meeker 1991, §5.2): of n values, the number below the true q-quantile is binomial (n, q), so
//!   [x₍ₗ₎, x₍ᵤ₎] covers it with probability P(l ≤ B < u); l and u are taken with at most (1 − c)/2 in each tail.
//!
//! All are conservative: they cover the true value with probability at least c, whatever it is
//! (`tests::the_bounds_cover_at_least_their_confidence`). The quantiles are statrs's.

use statrs::distribution::{Beta, Binomial, ContinuousCDF, DiscreteCDF, Gamma};

/// The confidence of the bounds the study reports.
pub const CONFIDENCE: f64 = 0.95;

/// The lower one-sided bound, at confidence `c`, on a probability of which `x` of `n` trials were successes; 0 when
/// nothing was tried or nothing succeeded.
pub fn proportion_lower(x: u32, n: u32, c: f64) -> f64 {
    if n == 0 || x == 0 {
        return 0.0;
    }
    if x >= n {
        return (1.0 - c).powf(1.0 / f64::from(n));
    }
    Beta::new(f64::from(x), f64::from(n - x + 1)).map_or(0.0, |b| b.inverse_cdf(1.0 - c))
}

/// The upper one-sided bound, at confidence `c`, on a probability of which `x` of `n` trials were successes; 1 when
/// nothing was tried or every trial succeeded.
pub fn proportion_upper(x: u32, n: u32, c: f64) -> f64 {
    if n == 0 || x >= n {
        return 1.0;
    }
    1.0 - proportion_lower(n - x, n, c)
}

/// The upper one-sided bound, at confidence `c`, on the rate of a Poisson process that gave `k` events in the
/// exposure `exposure` (per unit of `exposure`); +∞ with no exposure.
pub fn rate_upper(k: u32, exposure: f64, c: f64) -> f64 {
    if exposure <= 0.0 || exposure.is_nan() {
        return f64::INFINITY;
    }
    let mean = if k == 0 {
        -(1.0 - c).ln()
    } else {
        Gamma::new(f64::from(k) + 1.0, 1.0).map_or(f64::INFINITY, |g| g.inverse_cdf(c))
    };
    mean / exposure
}

/// The two-sided interval at confidence `c` on the `q`-quantile of the distribution `sorted` (ascending) was drawn
/// from: its lower and upper ends, each `None` where the sample is too small to give one at (1 − c)/2 (the end
/// would be beyond the smallest or the largest value).
pub fn quantile_interval(sorted: &[f64], q: f64, c: f64) -> (Option<f64>, Option<f64>) {
    let n = sorted.len() as u64;
    let Ok(b) = Binomial::new(q, n) else { return (None, None) };
    let tail = 0.5 * (1.0 - c);
    // The smallest k with P(B ≤ k) ≥ p, by bisection on the binomial's distribution function.
    let smallest = |p: f64| {
        let (mut lo, mut hi) = (0u64, n);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if b.cdf(mid) >= p { hi = mid } else { lo = mid + 1 }
        }
        lo
    };
    // Lower end x₍ₗ₎ (1-based) with P(B ≤ l − 1) ≤ tail; upper end x₍ᵤ₎ with P(B ≤ u − 1) ≥ 1 − tail.
    let k = smallest(tail);
    let l = if b.cdf(k) <= tail { k + 1 } else { k };
    let u = smallest(1.0 - tail) + 1;
    let at = |rank: u64| (1..=n).contains(&rank).then(|| sorted[rank as usize - 1]);
    (at(l), at(u))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    #[test]
    fn closed_forms_and_textbook_values() {
        // x = n: (1 − c)^{1/n}; 703 of 703 at 95 %: 0.99575 (1e-12: the closed form is the definition).
        assert!((proportion_lower(703, 703, 0.95) - 0.05f64.powf(1.0 / 703.0)).abs() < 1e-12);
        // x = 0: the rule of three's exact form, 1 − 0.05^{1/n}, and its Poisson twin −ln 0.05 = 2.9957.
        assert!((proportion_upper(0, 297, 0.95) - (1.0 - 0.05f64.powf(1.0 / 297.0))).abs() < 1e-12);
        assert!((rate_upper(0, 1.0, 0.95) - 20f64.ln()).abs() < 1e-12);
        // The Poisson upper 95 % bounds for k = 1, 2, 5 (Garwood's table: 4.744, 6.296, 10.513), to its 3 decimals.
        for (k, want) in [(1, 4.744), (2, 6.296), (5, 10.513)] {
            assert!((rate_upper(k, 1.0, 0.95) - want).abs() < 5e-4, "k = {k}: {}", rate_upper(k, 1.0, 0.95));
        }
        // Clopper–Pearson, 5 of 10, one-sided 95 %: [0.2224, 0.7776] (symmetric), to 4 decimals.
        assert!((proportion_lower(5, 10, 0.95) - 0.2224).abs() < 5e-5);
        assert!((proportion_upper(5, 10, 0.95) - 0.7776).abs() < 5e-5);
        // The rate scales with the exposure; no exposure, no bound.
        assert!((rate_upper(3, 2.0, 0.95) - rate_upper(3, 1.0, 0.95) / 2.0).abs() < 1e-12);
        assert_eq!(rate_upper(0, 0.0, 0.95), f64::INFINITY);
        assert_eq!((proportion_lower(0, 0, 0.95), proportion_upper(0, 0, 0.95)), (0.0, 1.0));
    }

    #[test]
    fn the_quantile_interval_brackets_the_sample_quantile_and_needs_enough_values() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        // Of 100 values the median's 95 % interval is the 40th to the 61st (the binomial (100, ½) tables).
        assert_eq!(quantile_interval(&v, 0.5, 0.95), (Some(40.0), Some(61.0)));
        let (lo, hi) = quantile_interval(&v, 0.9, 0.95);
        assert!(lo.unwrap() < 90.0 && hi.unwrap() > 90.0 && hi.unwrap() <= 100.0, "{lo:?} {hi:?}");
        // Ten values cannot bound their 90th percentile from above at 2.5 %: P(B ≤ 9) = 1 − 0.9¹⁰ = 0.65.
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile_interval(&ten, 0.9, 0.95).1, None);
        assert_eq!(quantile_interval(&[], 0.5, 0.95), (None, None));
    }

    #[test]
    fn the_bounds_bracket_the_estimate_and_move_with_the_count() {
        for n in [1u32, 7, 50, 297] {
            let mut last = (0.0, 0.0);
            for x in 0..=n {
                let (lo, hi) = (proportion_lower(x, n, 0.95), proportion_upper(x, n, 0.95));
                let p = f64::from(x) / f64::from(n);
                assert!(lo <= p + 1e-15 && p <= hi + 1e-15, "{x}/{n}: [{lo}, {hi}]");
                assert!(x == 0 || (lo > last.0 && hi > last.1), "{x}/{n}: not increasing");
                last = (lo, hi);
            }
        }
        let mut last = 0.0;
        for k in 0..40 {
            let u = rate_upper(k, 1.0, 0.95);
            assert!(u > f64::from(k) && u > last);
            last = u;
        }
    }

    /// Coverage by simulation, seeded: over 4000 draws each, the lower bound is under the true p, and the Poisson
    /// bound over the true rate, in at least 95 % of draws, less three standard errors of the simulation's own count
    /// (3·√(0.95·0.05/4000) = 0.010).
    #[test]
    fn the_bounds_cover_at_least_their_confidence() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let draws = 4000;
        let floor = 0.95 - 3.0 * (0.95f64 * 0.05 / f64::from(draws)).sqrt();
        for (p, n) in [(0.99, 300u32), (0.9, 40), (0.5, 25), (0.002, 297)] {
            let mut covered = (0, 0);
            for _ in 0..draws {
                let x = (0..n).filter(|_| rng.random::<f64>() < p).count() as u32;
                covered.0 += u32::from(proportion_lower(x, n, 0.95) <= p);
                covered.1 += u32::from(proportion_upper(x, n, 0.95) >= p);
            }
            for c in [covered.0, covered.1] {
                assert!(f64::from(c) / f64::from(draws) >= floor, "p {p}, n {n}: coverage {c}/{draws}");
            }
        }
        // The median and the 90th percentile of exponential latencies (mean 1 s), from 100 and from 700 of them.
        let exp = rand_distr::Exp::new(1.0).unwrap();
        for (q, n) in [(0.5, 100usize), (0.9, 100), (0.9, 700)] {
            let truth = -(1.0f64 - q).ln();
            let mut covered = 0;
            for _ in 0..draws {
                let mut v: Vec<f64> = (0..n).map(|_| rand_distr::Distribution::sample(&exp, &mut rng)).collect();
                v.sort_by(f64::total_cmp);
                let (lo, hi) = quantile_interval(&v, q, 0.95);
                covered += u32::from(lo.unwrap() <= truth && truth <= hi.unwrap());
            }
            assert!(f64::from(covered) / f64::from(draws) >= floor, "q {q}, n {n}: coverage {covered}/{draws}");
        }
        for (rate, exposure) in [(0.5, 2.0), (3.0, 1.0), (0.05, 10.0)] {
            let poisson = rand_distr::Poisson::new(rate * exposure).unwrap();
            let mut covered = 0;
            for _ in 0..draws {
                let k: f64 = rand_distr::Distribution::sample(&poisson, &mut rng);
                covered += u32::from(rate_upper(k as u32, exposure, 0.95) >= rate);
            }
            assert!(f64::from(covered) / f64::from(draws) >= floor, "rate {rate}: coverage {covered}/{draws}");
        }
    }
}
