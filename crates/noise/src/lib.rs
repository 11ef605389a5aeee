//! Seeded, reproducible randomness for the simulator and the studies: every stream is a `ChaCha8Rng` from
//! an explicit seed, and every distribution comes from `rand_distr`.

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

/// Seeded Gaussian noise (`ChaCha8Rng` and `rand_distr::StandardNormal`).
#[derive(Debug)]
pub struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    /// From a seed.
    pub fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// A standard normal sample (`rand_distr`'s ziggurat).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        self.rng.sample(rand_distr::StandardNormal)
    }

    /// A uniform sample in [lo, hi) (lo when lo = hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        if hi > lo { self.rng.random_range(lo..hi) } else { lo }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_samples_have_unit_variance_and_repeat_by_seed() {
        let mut n = Noise::new(3);
        let v: Vec<f64> = (0..200_000).map(|_| n.normal()).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        // Standard errors: 1/√N ≈ 0.0022 for the mean, √(2/N) ≈ 0.0032 for the variance; 5σ bounds.
        assert!(mean.abs() < 0.011 && (var - 1.0).abs() < 0.016, "mean {mean} var {var}");
        let mut a = Noise::new(9);
        let mut b = Noise::new(9);
        assert!((0..10).all(|_| a.normal() == b.normal()));
        let u: Vec<f64> = (0..1000).map(|_| a.uniform(2.0, 3.0)).collect();
        assert!(u.iter().all(|x| (2.0..3.0).contains(x)));
        assert_eq!(a.uniform(1.0, 1.0), 1.0);
    }
}
