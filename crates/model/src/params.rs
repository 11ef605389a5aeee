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
}
