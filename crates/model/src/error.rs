//! The model crate's one error type.

/// What can go wrong when building or using the model. Every variant carries the offending numbers
/// and their units.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is outside its physical range.
    #[error("parameter `{field}` = {value:?} is invalid: expected {expected}")]
    InvalidParameter {
        /// Dotted path of the field, e.g. `geometry.length`.
        field: &'static str,
        /// The value given (in the field's unit).
        value: f64,
        /// What a valid value looks like, with its unit.
        expected: &'static str,
    },
    /// A state or input is NaN or infinite.
    #[error("{quantity} is not finite ({value:?})")]
    NonFinite {
        /// Which quantity, with its unit.
        quantity: &'static str,
        /// The value given.
        value: f64,
    },
    /// Chamber 1 has (almost) no lever on the bending torque at this bending-plane angle
    /// (R1(ψ) vanishes at ψ = 60° and 240°, SPEC §2), so no p1 can realise the requested input.
    #[error("chamber 1 cannot act at psi = {psi_rad} rad: |R1(psi)| = {r1:.3e} is below the minimum {r1_min:.3e}")]
    ChamberCannotAct {
        /// Bending-plane angle ψ (rad).
        psi_rad: f64,
        /// R1(ψ) (dimensionless).
        r1: f64,
        /// The configured minimum |R1| (dimensionless).
        r1_min: f64,
    },
    /// Base and top positions coincide (or are not finite), so no bending state can be recovered.
    #[error("degenerate pose: top-plate centre is {distance_m} m from the base (expected > {min_m} m)")]
    DegeneratePose {
        /// Distance between the two positions (m).
        distance_m: f64,
        /// The smallest accepted distance (m).
        min_m: f64,
    },
}

pub(crate) fn check_finite(quantity: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() { Ok(value) } else { Err(ModelError::NonFinite { quantity, value }) }
}
