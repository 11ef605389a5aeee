#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod detector;
mod error;
pub mod excitation;
pub mod interface;
pub mod knee;
pub mod law;
pub mod ndob;
pub mod reference;
pub mod segment;
pub mod settings;
pub mod settings_file;
pub mod smart;
pub mod smc;
pub mod task;
pub mod velocity;

pub use error::ControlError;
pub use interface::{
    AnyController, Command, Controller, ControllerKind, Measurement, Mode, Output, RefSample, Telemetry,
};
pub use ndob::{Observer, SmcNdob};
pub use reference::{Reference, ReferenceSpec};
pub use segment::{SegmentController, SegmentReferenceSpec, SegmentTask};
pub use settings::Settings;
pub use smart::Smart;
pub use smc::Smc;
pub use task::{ControlTask, Pose, ReferenceOrigin, TaskOutput, TaskSettings, TaskStatus};
pub use velocity::VelocityEstimator;
