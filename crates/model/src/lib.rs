#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod allocation;
pub mod dynamics;
mod error;
pub mod evaluation;
pub mod kinematics;
pub mod offset;
pub mod paper;
mod params;
pub mod segment;
pub mod segment_allocation;
pub mod segment_dynamics;
pub mod series;
pub mod terms;

pub use allocation::{Allocation, Clamp, PressureLimits, allocate_chamber1};
pub use dynamics::{
    ArmTerms, Dynamics, Model, coriolis_torque, gravity_torque, inertia, inertia_derivative, potential_energy,
    pressure_map,
};
pub use error::ModelError;
pub use evaluation::Evaluation;
pub use kinematics::{Arm, BendState, Frame, bend_from_positions, tip_force_torque, tip_jacobian, top_position};
pub use offset::{BendSide, OffsetModel, OffsetSign, Triangle};
pub use params::{BoundKind, Geometry, Identified, TrialSpread};
pub use segment::{Polar, SegmentKinematics};
pub use segment_allocation::{AllocationStatus, NullCriterion, SegmentAllocation, allocate_segment, pressure_force};
pub use segment_dynamics::{SegmentDynamics, SegmentEvaluation, SegmentPose, SegmentTerms};
pub use terms::Terms;
