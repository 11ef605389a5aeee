#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
pub mod fit;
pub mod plant_fit;
pub mod protocol;
pub mod segment_fit;
pub mod segment_protocol;
pub mod stats;
pub mod trial;
pub mod validate;

pub use error::IdentError;
pub use fit::{Fit, FitOptions, FitStatus, ModelClass, ModelKind, Params, fit_trials, fit_trials_from, simulate_theta};
pub use protocol::{Bounds, Identification, ProtocolOptions, identify};
pub use stats::{Summary, summarise};
pub use trial::Trial;
pub use validate::{Validation, validate_trial, validation_text};
