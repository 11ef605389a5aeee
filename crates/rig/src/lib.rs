#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod hw;
pub mod runtime;
pub mod ticklog;
pub mod udp;

pub use softsmart_nodes as nodes;
pub use softsmart_wire as wire;
