//! Statistics across trials: mean, standard deviation, the 95 % confidence half-width (Student t) and the
//! authors' bound Δ = mean − 1.96·σ/√n (SPEC §2: not a half-width).

use serde::Serialize;

/// t_{0.975, df}, the 97.5 % quantile of Student's t (`statrs`); infinite for df = 0.
pub fn t975(df: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if df == 0 {
        return f64::INFINITY;
    }
    StudentsT::new(0.0, 1.0, df as f64).expect("df > 0 is a valid Student t").inverse_cdf(0.975)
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
        assert!((s.half_width_95 - 3.182_446_305 * s.sd / 2.0).abs() < 1e-8);
        assert!((s.authors_delta - (2.5 - 1.96 * s.sd / 2.0)).abs() < 1e-12);
    }

    /// Against printed tables (NIST/SEMATECH e-Handbook 1.3.6.7.2, to 3 decimals) beyond the old table's df 30:
    /// the old code returned 1.96 there.
    #[test]
    fn student_t_quantiles_match_the_tables() {
        for (df, want) in [(1, 12.706), (8, 2.306), (30, 2.042), (40, 2.021), (60, 2.000), (100, 1.984)] {
            assert!((t975(df) - want).abs() < 5e-4, "df {df}: {} vs {want}", t975(df));
        }
        assert_eq!(t975(0), f64::INFINITY);
    }
}
