//! The control crate's one error type.

use softsmart_model::ModelError;

/// What can go wrong in a controller step or when building one.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A measurement field is NaN or infinite.
    #[error("measurement {field} is not finite ({value:?})")]
    NonFiniteMeasurement {
        /// Which field, with its unit.
        field: &'static str,
        /// The value received.
        value: f64,
    },
    /// Time did not advance between two steps.
    #[error("measurement time {t} s is not after the previous step's {previous} s")]
    TimeNotIncreasing {
        /// This step's time (s).
        t: f64,
        /// The previous step's time (s).
        previous: f64,
    },
    /// A settings file cannot be read as settings (its syntax, an unknown field, a wrong type); the message names
    /// its line and column.
    #[error("{message}")]
    SettingsFile {
        /// The TOML reader's message.
        message: String,
    },
    /// A setting is outside its valid range.
    #[error("setting `{field}` = {value:?} is invalid: expected {expected}")]
    InvalidSetting {
        /// Dotted path of the field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What a valid value looks like, with its unit.
        expected: &'static str,
    },
    /// A reference definition is invalid.
    #[error("reference: {message}")]
    InvalidReference {
        /// What is wrong, with the offending value.
        message: String,
    },
    /// The model refused (for example chamber 1 has no lever at this ψ).
    #[error(transparent)]
    Model(#[from] ModelError),
}

impl ControlError {
    /// The dotted path of the setting it names, if it names one (`law.k_sf`; a model's `geometry.length`, `limits.p_max`).
    pub fn field(&self) -> Option<&'static str> {
        match self {
            ControlError::InvalidSetting { field, .. } => Some(field),
            ControlError::Model(ModelError::InvalidParameter { field, .. }) => Some(field),
            _ => None,
        }
    }
}
