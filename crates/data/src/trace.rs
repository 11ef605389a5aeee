//! The trace: one row per control tick, shared by simulation, replay, identification and rig logs.

use serde::{Deserialize, Serialize};

/// One control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// True bending angle θ (rad) — the plant's in simulation, the measured one for real logs.
    pub theta: f64,
    /// θ as the controller measured it (rad).
    pub theta_measured: f64,
    /// Desired angle θ_d (rad).
    pub theta_d: f64,
    /// Tracked reference θ_a (rad).
    pub theta_a: f64,
    /// Commanded chamber-1 pressure (MPa).
    pub p1_cmd: f64,
    /// Chamber-1 pressure (MPa): the plant's in simulation, the measured one for real logs.
    pub p1: f64,
    /// τ̂ = M·Δ̂ (N·m); 0 for controllers without an observer.
    pub tau_hat: f64,
    /// Mode: 0 tracking, 1 compliance, 2 recovery.
    pub mode: u8,
    /// Contact force magnitude at the tip (N); `None` where unknown (real logs).
    pub contact_force: Option<f64>,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Rows in time order.
    pub rows: Vec<TraceRow>,
    /// When a compliant obstacle was crushed (s); `None` if not crushed or unknown.
    pub crushed_at: Option<f64>,
    /// Whether the run had a crushable obstacle (so `crushed` is meaningful).
    pub crushable: bool,
}

impl Trace {
    /// Whether contact forces are known (simulation) or must be inferred (real logs).
    pub fn knows_contact(&self) -> bool {
        self.rows.first().is_some_and(|r| r.contact_force.is_some())
    }
}
