//! How many false detections a threshold above every free-motion peak of a detector's statistic should still expect:
//! the peaks-over-threshold estimate with an exponential excess (the generalised Pareto tail with shape 0, the
//! domain of the maxima of light-tailed noise; Pickands 1975, Davison & Smith 1990).
//!
//! Of n watched windows (trials, before their contact), each with the peak s of the statistic while the detector
//! was armed, a detector at threshold x fires falsely in those with s ≥ x. Over the k largest peaks s₍₁₎ ≥ … ≥ s₍ₖ₎
//! above u = s₍ₖ₊₁₎, the excesses s₍ⱼ₎ − u are exponential with mean σ̂ = (1/k)·Σ(s₍ⱼ₎ − u), so that
//!
//! E[false detections at x] = k·exp(−(x − u)/σ̂) for x > u,
//!
//! the count itself for x ≤ u. Where the count is 0, above the largest peak, this is what the count cannot show: a
//! threshold just above the largest of a few hundred peaks still expects about half a false detection on trials
//! like them, and one 2σ̂ higher a tenth as many. The estimate from k = 10 excesses is uncertain by a factor of e^{(x −
//! u)/(σ̂√k)}; [`expected_false_upper`] takes σ at its upper confidence bound instead.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The largest peaks the tail is fitted to.
pub const TAIL_PEAKS: usize = 10;

/// The exponential tail fitted to the largest peaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpTail {
    /// k, the peaks above `u`.
    pub k: usize,
    /// u = s₍ₖ₊₁₎, where the tail starts.
    pub u: f64,
    /// σ̂, the mean excess over u.
    pub sigma: f64,
}

impl ExpTail {
    /// The tail of `peaks` (non-finite ones left out), over its [`TAIL_PEAKS`] largest; `None` with fewer than two
    /// peaks or the largest all equal (no spread to fit).
    pub fn fit(peaks: &[f64]) -> Option<Self> {
        let mut s: Vec<f64> = peaks.iter().copied().filter(|v| v.is_finite()).collect();
        if s.len() < 2 {
            return None;
        }
        s.sort_by(|a, b| b.total_cmp(a));
        let k = TAIL_PEAKS.min(s.len() - 1);
        let u = s[k];
        let sigma = s[..k].iter().map(|v| v - u).sum::<f64>() / k as f64;
        (sigma > 0.0).then_some(Self { k, u, sigma })
    }

    /// The upper one-sided bound on σ at confidence `c`: the k excesses are exponential, so 2k·σ̂/σ is χ² with 2k
    /// degrees of freedom, and σ ≤ 2k·σ̂/χ²₁₋꜀(2k).
    pub fn sigma_upper(&self, c: f64) -> f64 {
        let dof = 2.0 * self.k as f64;
        ChiSquared::new(dof).map_or(f64::INFINITY, |d| dof * self.sigma / d.inverse_cdf(1.0 - c))
    }

    /// k·exp(−(x − u)/σ) for x > u with the scale `sigma`; `None` for x ≤ u (inside the fitted peaks).
    fn beyond(&self, x: f64, sigma: f64) -> Option<f64> {
        (x > self.u).then(|| self.k as f64 * (-(x - self.u) / sigma).exp())
    }
}

/// A detector's free-motion peaks over a set of trials, with their tail fitted once, for the false detections
/// expected at any number of thresholds (a study's sweep).
#[derive(Debug, Clone, PartialEq)]
pub struct FreePeaks {
    /// The peaks, largest first.
    sorted: Vec<f64>,
    tail: Option<ExpTail>,
}

impl FreePeaks {
    /// Of `peaks` (windows in which the detector was never armed are left out: they never fire).
    pub fn new(peaks: &[f64]) -> Self {
        let mut sorted = peaks.to_vec();
        sorted.sort_by(|a, b| b.total_cmp(a));
        Self { tail: ExpTail::fit(&sorted), sorted }
    }

    /// The largest peak: the exact zero-false floor of these trials.
    pub fn max(&self) -> Option<f64> {
        self.sorted.first().copied()
    }

    /// The count of peaks at or above `x`: the false detections at threshold x.
    fn count(&self, x: f64) -> f64 {
        self.sorted.partition_point(|&s| s >= x) as f64
    }

    /// The false detections expected at threshold `x`, with the tail's scale at its estimate σ̂; the count where the
    /// tail cannot be fitted or x is inside the fitted peaks, and never less than the count.
    pub fn expected(&self, x: f64) -> f64 {
        let c = self.count(x);
        self.tail.and_then(|t| t.beyond(x, t.sigma)).map_or(c, |e| e.max(c))
    }

    /// [`Self::expected`] with the tail's scale at its upper one-sided bound at confidence `c`
    /// ([`ExpTail::sigma_upper`]): what the peaks cannot exclude, rather than what they suggest.
    pub fn expected_upper(&self, x: f64, c: f64) -> f64 {
        let n = self.count(x);
        self.tail.and_then(|t| t.beyond(x, t.sigma_upper(c))).map_or(n, |e| e.max(n))
    }
}

/// [`FreePeaks::expected`] of `peaks` at threshold `x`.
pub fn expected_false(peaks: &[f64], x: f64) -> f64 {
    FreePeaks::new(peaks).expected(x)
}

/// [`FreePeaks::expected_upper`] of `peaks` at threshold `x` and confidence `c`.
pub fn expected_false_upper(peaks: &[f64], x: f64, c: f64) -> f64 {
    FreePeaks::new(peaks).expected_upper(x, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{SeedableRng, rngs::ChaCha8Rng};
    use rand_distr::{Distribution, Exp, Normal};

    /// Over `samples` draws of peaks, the median of ln(estimate/truth) at `x` and the share of draws whose upper
    /// bound reaches the truth.
    fn median_and_coverage(samples: usize, x: f64, truth: f64, mut draw: impl FnMut() -> Vec<f64>) -> (f64, f64) {
        let (mut ratios, mut covered) = (Vec::new(), 0);
        for _ in 0..samples {
            let peaks = draw();
            ratios.push((expected_false(&peaks, x) / truth).ln());
            covered += usize::from(expected_false_upper(&peaks, x, 0.95) >= truth);
        }
        ratios.sort_by(f64::total_cmp);
        (ratios[samples / 2], covered as f64 / samples as f64)
    }

    /// Peaks with a known tail, exponential (P(s ≥ x) = exp(−(x − 1)/σ)), n = 300 of them, at the x where n·P = 0.1
    /// (a tenth of a false detection, beyond the largest peak most of the time), over 1000 seeded samples. The
    /// estimate is uncertain by sd(ln) ≈ ln(k/(nP))/√k = 1.5, so the median of 1000 by about 1.25·1.5/√1000 = 0.06:
    /// asked within 0.5 of 0 (its bias measured −0.17 by `examples/tail_calibration.rs`). The upper bound's coverage,
    /// 95 % but for u's own chance (measured 0.944), asked at least 0.90, six standard errors (0.007) below.
    #[test]
    fn the_tail_estimate_finds_what_a_known_tail_predicts_beyond_the_largest_peak() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (n, sigma, np) = (300usize, 0.004, 0.1);
        let e = Exp::new(1.0 / sigma).unwrap();
        let x = 1.0 + sigma * (n as f64 / np).ln();
        let (median, cover) = median_and_coverage(1000, x, np, || (0..n).map(|_| 1.0 + e.sample(&mut rng)).collect());
        assert!(median.abs() < 0.5 && cover >= 0.90, "median ln ratio {median}, coverage {cover}");
    }

    /// Maxima of Gaussian noise (each peak the largest of 200 samples): in the Gumbel domain, where the exponential
    /// excess is the limit, not the law (their tail is lighter: the estimate errs high, on the safe side). The level
    /// one peak in 3000 reaches (from 60 000 further peaks; a tenth of a false detection over n = 300), over 400
    /// samples: the median within 0.8 of 0 (measured 0.29 over 1000 samples by `examples/tail_calibration.rs`; the
    /// median of 400 has a standard error of about 1.25·2/√400 = 0.13), the upper bound's coverage at least 0.90
    /// (measured 0.974; standard error 0.01).
    #[test]
    fn gaussian_maxima_are_in_its_domain() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let g = Normal::new(0.0, 1.0).unwrap();
        let mut peak = || (0..200).map(|_| g.sample(&mut rng)).fold(f64::MIN, f64::max);
        let mut reference: Vec<f64> = (0..60_000).map(|_| peak()).collect();
        reference.sort_by(|a, b| b.total_cmp(a));
        let rank = 60_000 / 3000;
        let (x, truth) = (reference[rank], 300.0 * rank as f64 / 60_000.0);
        let (median, cover) = median_and_coverage(400, x, truth, || (0..300).map(|_| peak()).collect());
        assert!(median.abs() < 0.8 && cover >= 0.90, "median ln ratio {median}, coverage {cover}");
    }

    #[test]
    fn the_count_stands_where_the_tail_cannot_be_fitted_or_is_inside_the_peaks() {
        assert_eq!(expected_false(&[], 1.0), 0.0);
        assert_eq!(expected_false(&[2.0], 1.0), 1.0);
        assert_eq!(expected_false(&[2.0], 3.0), 0.0);
        // All the largest equal: no spread to fit, the count.
        assert_eq!(expected_false(&[0.5; 30], 0.6), 0.0);
        // Inside the peaks the estimate is never below the count; above them it falls as x rises.
        let peaks: Vec<f64> = (1..=40).map(|i| f64::from(i) / 40.0).collect();
        assert!(expected_false(&peaks, 0.5) >= 21.0);
        let (a, b) = (expected_false(&peaks, 1.01), expected_false(&peaks, 1.1));
        assert!(a > b && b > 0.0 && a < 10.0, "{a} {b}");
        // What the peaks cannot exclude is more than what they suggest, and both fall as x rises.
        let (ua, ub) = (expected_false_upper(&peaks, 1.01, 0.95), expected_false_upper(&peaks, 1.1, 0.95));
        assert!(ua > a && ub > b && ua > ub, "{ua} {ub}");
        let t = ExpTail::fit(&peaks).unwrap();
        assert!((t.u - 30.0 / 40.0).abs() < 1e-15 && t.k == TAIL_PEAKS && t.sigma_upper(0.95) > t.sigma);
    }
}
