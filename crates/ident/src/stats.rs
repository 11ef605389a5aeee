//! Statistics across trials: mean, standard deviation, the 95 % confidence half-width (Student t) and the
//! authors' bound Δ = mean − 1.96·σ/√n (SPEC §2: not a half-width).

use serde::Serialize;

/// Two-sided 97.5 % quantiles of Student's t for 1…30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// t_{0.975, df}; the normal 1.96 beyond 30.
pub fn t975(df: usize) -> f64 {
    if df == 0 {
        f64::INFINITY
    } else if df <= 30 {
        T975[df - 1]
    } else {
        1.96
    }
}

/// Mean, spread and intervals of one parameter over n fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Number of fits.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub sd: f64,
    /// 95 % confidence half-width of the mean, t_{0.975, n−1}·sd/√n.
    pub half_width_95: f64,
    /// The authors' Δ = mean − 1.96·sd/√n.
    pub authors_delta: f64,
}

/// Summary of values.
pub fn summarise(v: &[f64]) -> Summary {
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n.max(1) as f64;
    let sd = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
    let se = sd / (n.max(1) as f64).sqrt();
    Summary { n, mean, sd, half_width_95: t975(n.saturating_sub(1)) * se, authors_delta: mean - 1.96 * se }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        let s = summarise(&[1.0, 2.0, 3.0, 4.0]);
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.sd - 1.290_994_448_735_805_6).abs() < 1e-12);
        assert!((s.half_width_95 - 3.182 * s.sd / 2.0).abs() < 1e-12);
        assert!((s.authors_delta - (2.5 - 1.96 * s.sd / 2.0)).abs() < 1e-12);
        assert_eq!(t975(40), 1.96);
    }
}
