#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod capture;
mod error;
pub mod excitation;
pub mod obstacle;
pub mod plant;
pub mod regulator_fit;
pub mod rig_node;
pub mod runner;
pub mod scenario;
pub mod segment_plant;
pub mod segment_rig;
pub mod segment_run;
mod stepping;
pub mod validation;
pub mod virtual_rig;

pub use error::SimError;
pub use plant::{PlantParams, Regulator, State};
pub use runner::{GraphRun, Links, RunOptions, SimGraph, TrialResult, run_graph, run_graph_streaming, run_trial};
pub use scenario::{Drive, LoadedScenario, Scenario};
