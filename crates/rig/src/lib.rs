#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod clock;
pub mod hw;
pub mod link;
pub mod natnet_input;
pub mod nodes;
pub use softsmart_wire as wire;
