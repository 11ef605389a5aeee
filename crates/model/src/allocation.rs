//! Pressure allocation: the chamber-1 pressure that realises a desired input u (SPEC §2).

use serde::{Deserialize, Serialize};

use crate::ModelError;
use crate::dynamics::pressure_map;
use crate::params::positive;

/// Pressure limits of the rig (SPEC §7) and the smallest usable chamber-1 lever.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PressureLimits {
    /// Lowest commanded pressure, the pre-inflation (MPa).
    pub p_min: f64,
    /// Highest commanded pressure, the authors' operating limit of 40 psi (MPa).
    pub p_max: f64,
    /// Smallest |R1(ψ)| at which chamber 1 is used (dimensionless). **Choice**: 0.1, i.e. the full
    /// pressure range moves u by less than 0.027 MPa below it.
    pub r1_min: f64,
}

impl Default for PressureLimits {
    fn default() -> Self {
        Self { p_min: 0.006, p_max: 0.275, r1_min: 0.1 }
    }
}

impl PressureLimits {
    /// Checks every field; returns the first wrong one.
    pub fn validate(&self) -> Result<(), ModelError> {
        positive("limits.p_min", self.p_min, "a finite pressure > 0 MPa")?;
        if !(self.p_max.is_finite() && self.p_max > self.p_min) {
            return Err(ModelError::InvalidParameter {
                field: "limits.p_max",
                value: self.p_max,
                expected: "a finite pressure above p_min (MPa)",
            });
        }
        if !(self.r1_min.is_finite() && self.r1_min > 0.0 && self.r1_min < 1.0) {
            return Err(ModelError::InvalidParameter {
                field: "limits.r1_min",
                value: self.r1_min,
                expected: "a lever in (0, 1)",
            });
        }
        Ok(())
    }
}

/// Whether the allocation had to clamp p1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clamp {
    /// p1 within [p_min, p_max]: u realised exactly.
    None,
    /// Clamped up to p_min.
    Low,
    /// Clamped down to p_max.
    High,
}

/// The outcome of [`allocate_chamber1`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Commanded chamber-1 pressure after the clamp (MPa).
    pub p1: f64,
    /// The pressure that would realise u exactly (MPa).
    pub p1_requested: f64,
    /// Whether and how p1 was clamped.
    pub clamp: Clamp,
    /// The input actually realised, R(ψ)·(p1, p2, p3) (MPa).
    pub u_applied: f64,
    /// The pressure map R(ψ) it used, for a caller that needs it too (one sin_cos per control step).
    pub map: [f64; 3],
}

/// Solves u = R1·p1 + R2·p2 + R3·p3 for p1 with p2, p3 at their measured values, then clamps to
/// [p_min, p_max]. Refuses (never divides) when |R1(ψ)| < r1_min, and refuses non-finite inputs.
pub fn allocate_chamber1(
    u: f64,
    psi: f64,
    p2: f64,
    p3: f64,
    limits: &PressureLimits,
) -> Result<Allocation, ModelError> {
    crate::error::check_finite("desired input u (MPa)", u)?;
    crate::error::check_finite("bending-plane angle psi (rad)", psi)?;
    crate::error::check_finite("measured p2 (MPa)", p2)?;
    crate::error::check_finite("measured p3 (MPa)", p3)?;
    let r = pressure_map(psi);
    // Inputs are finite, so |R1| is too: a plain comparison suffices.
    if r[0].abs() < limits.r1_min {
        return Err(ModelError::ChamberCannotAct { psi_rad: psi, r1: r[0], r1_min: limits.r1_min });
    }
    let p1_requested = (u - r[1] * p2 - r[2] * p3) / r[0];
    let (p1, clamp) = if p1_requested > limits.p_max {
        (limits.p_max, Clamp::High)
    } else if p1_requested < limits.p_min {
        (limits.p_min, Clamp::Low)
    } else {
        (p1_requested, Clamp::None)
    };
    let u_applied = r[0] * p1 + r[1] * p2 + r[2] * p3;
    Ok(Allocation { p1, p1_requested, clamp, u_applied, map: r })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_where_chamber_one_has_no_lever() {
        let e = allocate_chamber1(0.1, 60f64.to_radians(), 0.006, 0.006, &PressureLimits::default());
        assert!(matches!(e, Err(ModelError::ChamberCannotAct { .. })));
        let e = allocate_chamber1(f64::NAN, 1.0, 0.006, 0.006, &PressureLimits::default());
        assert!(matches!(e, Err(ModelError::NonFinite { .. })));
        PressureLimits::default().validate().unwrap();
        let bad = PressureLimits { p_max: 0.001, ..Default::default() };
        assert!(matches!(bad.validate(), Err(ModelError::InvalidParameter { field: "limits.p_max", .. })));
    }
}
