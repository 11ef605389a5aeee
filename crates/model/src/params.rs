//! Geometry and identified parameters (SPEC §1–2), with defaults and validation.

use serde::{Deserialize, Serialize};

use crate::ModelError;

/// Geometry of one actuator segment (SPEC §1). Defaults are the authors' code.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// Segment mass, lumped at the chord midpoint (kg).
    pub mass: f64,
    /// Segment length L (m).
    pub length: f64,
    /// Edge of the inextensible triangle l_tri (m).
    pub l_tri: f64,
    /// Actuator (pillow) width w (m).
    pub width: f64,
    /// Gravitational acceleration g (m/s²).
    pub gravity: f64,
}

impl Default for Geometry {
    fn default() -> Self {
        Self { mass: 0.35, length: 0.185, l_tri: 0.07, width: 0.015, gravity: 9.8 }
    }
}

impl Geometry {
    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ModelError> {
        positive("geometry.mass", self.mass, "a finite mass > 0 kg")?;
        positive("geometry.length", self.length, "a finite length > 0 m")?;
        positive("geometry.l_tri", self.l_tri, "a finite edge > 0 m")?;
        non_negative("geometry.width", self.width, "a finite width >= 0 m")?;
        non_negative("geometry.gravity", self.gravity, "a finite g >= 0 m/s^2")?;
        Ok(())
    }

    /// Largest |r_s| for which the half chord stays positive over |θ| ≤ π: L/π (m).
    pub fn max_offset(&self) -> f64 {
        self.length / core::f64::consts::PI
    }
}

/// How the uncertainty bounds Δk, Δd, Δα were computed (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BoundKind {
    /// The authors' script: Δ = mean − 1.96·σ/√n over half-trial fits (not a half-width). The paper's values.
    #[default]
    AuthorsMeanMinusCi,
    /// The 95 % confidence half-width t·σ/√n across trials (Student t).
    HalfWidth95,
}

/// Identified stiffness, damping and pressure gain with their uncertainty bounds (SPEC §2, §4).
/// Defaults are the paper's nine-trial identification (section 5.1.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Identified {
    /// Stiffness k (N·m/rad).
    pub k: f64,
    /// Damping d (N·m·s/rad).
    pub d: f64,
    /// Pressure-to-torque gain α (N·m/MPa).
    pub alpha: f64,
    /// Stiffness bound Δk = K_m (N·m/rad).
    pub k_bound: f64,
    /// Damping bound Δd = D_m (N·m·s/rad).
    pub d_bound: f64,
    /// Gain bound Δα (N·m/MPa); the relative bound α_m of eq. 7 is Δα/α.
    pub alpha_bound: f64,
    /// How the bounds were computed.
    pub bound_kind: BoundKind,
    /// The per-trial fits the bounds came from, as a log-normal spread (`identify` writes it): what a detection
    /// study draws plants like the trials from (`study --plants trials`). Absent from a hand-written model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trial_spread: Option<TrialSpread>,
}

/// The spread of the per-trial fits of k, d and α as a log-normal: the mean and covariance of (ln k, ln d, ln α)
/// over the trials. It keeps what bounds alone lose: k, d and α vary together from trial to trial (a stiffer trial
/// is also a stronger one), so plants drawn each within its own bound are often unlike any trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialSpread {
    /// Trials fitted (≥ 2).
    pub trials: u32,
    /// Mean of (ln k, ln d, ln α) over them (k in N·m/rad, d in N·m·s/rad, α in N·m/MPa).
    pub log_mean: [f64; 3],
    /// Their sample covariance (n − 1), row by row.
    pub log_cov: [[f64; 3]; 3],
}

impl TrialSpread {
    /// Of per-trial (k, d, α): `None` for fewer than two trials or a value that is not finite and > 0.
    pub fn of(fits: &[[f64; 3]]) -> Option<Self> {
        let n = fits.len();
        if n < 2 || fits.iter().flatten().any(|v| !(v.is_finite() && *v > 0.0)) {
            return None;
        }
        let mut log_mean = [0.0; 3];
        for f in fits {
            for i in 0..3 {
                log_mean[i] += f[i].ln() / n as f64;
            }
        }
        let mut log_cov = [[0.0; 3]; 3];
        for f in fits {
            for i in 0..3 {
                for j in 0..3 {
                    log_cov[i][j] += (f[i].ln() - log_mean[i]) * (f[j].ln() - log_mean[j]) / (n - 1) as f64;
                }
            }
        }
        Some(Self { trials: n as u32, log_mean, log_cov })
    }

    /// The lower-triangular L with L·Lᵀ = the covariance (Cholesky), or the field and value that stop it: a
    /// covariance that is not symmetric positive semi-definite. A zero pivot (a parameter that did not vary, or
    /// one that is a combination of the others) gives a zero column: those draws then follow the others.
    pub fn cholesky(&self) -> Result<[[f64; 3]; 3], ModelError> {
        let c = &self.log_cov;
        let mut l = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..=i {
                let symmetric = (c[i][j] - c[j][i]).abs() <= 1e-12 * (c[i][i].abs() + c[j][j].abs()).max(1e-300);
                if !c[i][j].is_finite() || !symmetric {
                    return Err(ModelError::InvalidParameter {
                        field: "identified.trial_spread.log_cov",
                        value: c[i][j],
                        expected: "a finite symmetric covariance",
                    });
                }
                let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let pivot = c[i][i] - sum;
                    if pivot < -1e-12 * c[i][i].abs().max(1e-300) {
                        return Err(ModelError::InvalidParameter {
                            field: "identified.trial_spread.log_cov",
                            value: pivot,
                            expected: "a positive semi-definite covariance (a pivot >= 0)",
                        });
                    }
                    l[i][i] = pivot.max(0.0).sqrt();
                } else {
                    l[i][j] = if l[j][j] > 0.0 { (c[i][j] - sum) / l[j][j] } else { 0.0 };
                }
            }
        }
        Ok(l)
    }

    /// The standard deviation of ln k (`i` = 0), ln d (1) or ln α (2) given the other two: how far a trial's
    /// parameter moves off what the others' values predict, √(Σ_ii − Σ_i,o·Σ_oo⁻¹·Σ_o,i) (the Schur complement;
    /// the last pivot of the Cholesky factor with `i` ordered last). 0 for a parameter the others determine.
    pub fn conditional_log_sd(&self, i: usize) -> Result<f64, ModelError> {
        let order = match i {
            0 => [1, 2, 0],
            1 => [0, 2, 1],
            2 => [0, 1, 2],
            _ => {
                return Err(ModelError::InvalidParameter {
                    field: "identified.trial_spread (parameter index)",
                    value: i as f64,
                    expected: "0 (k), 1 (d) or 2 (alpha)",
                });
            }
        };
        let c = &self.log_cov;
        let permuted = Self { log_cov: order.map(|r| order.map(|col| c[r][col])), ..*self };
        Ok(permuted.cholesky()?[2][2])
    }

    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ModelError> {
        if self.trials < 2 {
            return Err(ModelError::InvalidParameter {
                field: "identified.trial_spread.trials",
                value: self.trials as f64,
                expected: "at least 2 trials",
            });
        }
        for v in self.log_mean {
            if !v.is_finite() {
                return Err(ModelError::InvalidParameter {
                    field: "identified.trial_spread.log_mean",
                    value: v,
                    expected: "finite logarithms of k, d and alpha",
                });
            }
        }
        self.cholesky().map(|_| ())
    }
}

impl Default for Identified {
    /// The paper's identified values ([`crate::paper::IDENTIFIED`]).
    fn default() -> Self {
        crate::paper::IDENTIFIED
    }
}

impl Identified {
    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ModelError> {
        non_negative("identified.k", self.k, "a finite stiffness >= 0 N*m/rad")?;
        non_negative("identified.d", self.d, "a finite damping >= 0 N*m*s/rad")?;
        positive("identified.alpha", self.alpha, "a finite gain > 0 N*m/MPa")?;
        non_negative("identified.k_bound", self.k_bound, "a finite bound >= 0 N*m/rad")?;
        non_negative("identified.d_bound", self.d_bound, "a finite bound >= 0 N*m*s/rad")?;
        non_negative("identified.alpha_bound", self.alpha_bound, "a finite bound >= 0 N*m/MPa")?;
        if let Some(s) = &self.trial_spread {
            s.validate()?;
        }
        Ok(())
    }

    /// Relative gain bound α_m = Δα/α (dimensionless), as used in eq. 7.
    pub fn alpha_relative_bound(&self) -> f64 {
        self.alpha_bound / self.alpha
    }
}

pub(crate) fn positive(field: &'static str, value: f64, expected: &'static str) -> Result<(), ModelError> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(ModelError::InvalidParameter { field, value, expected }) }
}

pub(crate) fn non_negative(field: &'static str, value: f64, expected: &'static str) -> Result<(), ModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ModelError::InvalidParameter { field, value, expected })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_their_field() {
        Geometry::default().validate().unwrap();
        Identified::default().validate().unwrap();
        let g = Geometry { length: f64::NAN, ..Geometry::default() };
        match g.validate() {
            Err(ModelError::InvalidParameter { field, .. }) => assert_eq!(field, "geometry.length"),
            other => panic!("expected invalid length, got {other:?}"),
        }
        let p = Identified { alpha: 0.0, ..Identified::default() };
        assert!(matches!(p.validate(), Err(ModelError::InvalidParameter { field: "identified.alpha", .. })));
        assert!((Identified::default().alpha_relative_bound() - 0.806).abs() < 1e-3);
    }

    /// The spread of three trials: the logarithms' mean and covariance by hand, L·Lᵀ the covariance to 10⁻¹⁵, and
    /// a matrix that is not a covariance refused with its field.
    #[test]
    fn a_trial_spread_is_the_logarithms_mean_and_covariance() {
        let fits = [[0.5, 1.0, 1.5], [0.6, 1.4, 2.0], [0.7, 1.1, 2.6]];
        let s = TrialSpread::of(&fits).unwrap();
        let ln = |i: usize, j: usize| f64::ln(fits[i][j]);
        let mean_k = (ln(0, 0) + ln(1, 0) + ln(2, 0)) / 3.0;
        assert!((s.log_mean[0] - mean_k).abs() < 1e-15);
        let cov_ka: f64 = (0..3).map(|i| (ln(i, 0) - mean_k) * (ln(i, 2) - s.log_mean[2])).sum::<f64>() / 2.0;
        assert!((s.log_cov[0][2] - cov_ka).abs() < 1e-15 && s.log_cov[2][0] == s.log_cov[0][2]);
        let l = s.cholesky().unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let llt: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                assert!((llt - s.log_cov[i][j]).abs() < 1e-15, "({i}, {j})");
            }
        }
        s.validate().unwrap();
        assert!(
            TrialSpread::of(&fits[..1]).is_none() && TrialSpread::of(&[[0.0, 1.0, 1.0], [1.0, 1.0, 1.0]]).is_none()
        );
        let bad = TrialSpread { log_cov: [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..s };
        let err = bad.validate().unwrap_err();
        assert!(matches!(err, ModelError::InvalidParameter { field: "identified.trial_spread.log_cov", .. }), "{err}");
        let id = Identified { trial_spread: Some(bad), ..Identified::default() };
        assert!(id.validate().is_err());
    }

    /// The conditional spread is the Schur complement Σ_ii − Σ_io·Σ_oo⁻¹·Σ_oi, by hand for each parameter (to
    /// 10⁻¹⁵); independent parameters keep their own spread; one the others determine has none.
    #[test]
    fn a_conditional_spread_is_what_the_other_two_leave() {
        let s = TrialSpread::of(&[[0.5, 1.0, 1.5], [0.6, 1.4, 2.0], [0.7, 1.1, 2.6], [0.55, 1.3, 1.9]]).unwrap();
        let c = s.log_cov;
        for i in 0..3 {
            let [a, b] = match i {
                0 => [1, 2],
                1 => [0, 2],
                _ => [0, 1],
            };
            let det = c[a][a] * c[b][b] - c[a][b] * c[b][a];
            // Σ_oo⁻¹·Σ_oi by Cramer's rule.
            let x = [(c[a][i] * c[b][b] - c[a][b] * c[b][i]) / det, (c[a][a] * c[b][i] - c[b][a] * c[a][i]) / det];
            let schur = c[i][i] - c[i][a] * x[0] - c[i][b] * x[1];
            let sd = s.conditional_log_sd(i).unwrap();
            assert!((sd * sd - schur).abs() < 1e-15 && sd < c[i][i].sqrt(), "{i}: {sd} against {schur}");
        }
        let independent = TrialSpread { log_cov: [[0.04, 0.0, 0.0], [0.0, 0.09, 0.0], [0.0, 0.0, 0.16]], ..s };
        for (i, sd) in [0.2, 0.3, 0.4].into_iter().enumerate() {
            assert!((independent.conditional_log_sd(i).unwrap() - sd).abs() < 1e-15);
        }
        // ln α = ln k + ln d exactly: α is determined by k and d (and each of them by the other two).
        let fits = [[0.5, 1.0, 0.5], [0.6, 1.4, 0.84], [0.7, 1.1, 0.77], [0.55, 1.3, 0.715]];
        let determined = TrialSpread::of(&fits).unwrap();
        assert!((0..3).all(|i| determined.conditional_log_sd(i).unwrap() < 1e-7));
        assert!(determined.conditional_log_sd(3).is_err());
    }
}
