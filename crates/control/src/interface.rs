//! The one interface all controllers share: `step(measurement, reference) -> (command, telemetry)`.

use serde::{Deserialize, Serialize};
use softsmart_model::Clamp;

use crate::{ControlError, Settings, Smart, Smc, SmcNdob};

/// What the controller is given each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time of the measurement (s).
    pub t: f64,
    /// Bending angle θ (rad).
    pub theta: f64,
    /// Bending-plane angle ψ (rad).
    pub psi: f64,
    /// Measured chamber pressures p1, p2, p3 (MPa).
    pub pressures: [f64; 3],
}

/// The desired trajectory at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    /// θ_d (rad).
    pub theta: f64,
    /// θ̇_d (rad/s).
    pub theta_dot: f64,
    /// θ̈_d (rad/s²).
    pub theta_ddot: f64,
}

/// SMART's modes (SPEC §6); SMC and SMC+NDOB stay in `Tracking`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Track θ_d.
    #[default]
    Tracking = 0,
    /// Hold the latched angle.
    Compliance = 1,
    /// Return to θ_d.
    Recovery = 2,
}

impl Mode {
    /// The authors' log code: 0 tracking, 1 compliance, 2 recovery.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// Pressures to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded p1, p2, p3 (MPa); p2 and p3 stay at the pre-inflation pressure.
    pub pressures: [f64; 3],
    /// Whether p1 was clamped.
    pub clamp: Clamp,
    /// p1 before the clamp (MPa).
    pub p1_unclamped: f64,
}

/// Everything a controller computed this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Telemetry {
    /// Estimated θ̇ (rad/s).
    pub theta_dot: f64,
    /// Tracking error against the original θ_d (rad).
    pub error: f64,
    /// Sliding surface σ = ė + λe against the tracked θ_a (rad/s).
    pub sliding_surface: f64,
    /// Δ̂ used by this tick's law (rad/s²); 0 for SMC.
    pub disturbance_estimate: f64,
    /// τ̂ = M·Δ̂ used by this tick's law (N·m).
    pub tau_hat: f64,
    /// τ̂ after this tick's observer update(s) (N·m).
    pub tau_hat_post: f64,
    /// Equivalent control u_eq (MPa).
    pub u_eq: f64,
    /// Switching control u_s (MPa).
    pub u_s: f64,
    /// Disturbance compensation u_n (MPa).
    pub u_n: f64,
    /// Total input u (MPa).
    pub u: f64,
    /// The input realised after the pressure clamp (MPa).
    pub u_applied: f64,
    /// Switching gain η in use (rad/s²).
    pub eta: f64,
    /// Mode after this tick's transitions.
    pub mode: Mode,
    /// Tracked reference θ_a (rad).
    pub theta_a: f64,
    /// Signed offset used (m).
    pub r_s: f64,
    /// Inertia M (kg·m²).
    pub inertia: f64,
    /// SMART's detector statistic this tick (`crate::detector`; 0 outside tracking and for SMC, SMC+NDOB).
    #[serde(default)]
    pub detector_statistic: f64,
    /// The torque the nominal model credits the observer's input with, M·b·u_in (N·m; SMC+NDOB and SMART).
    #[serde(default)]
    pub input_torque: f64,
}

/// A command and its telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// What to send.
    pub command: Command,
    /// What was computed.
    pub telemetry: Telemetry,
}

/// A controller: a state machine stepped by a runner that owns time and I/O.
pub trait Controller {
    /// One control tick. No allocation, no I/O, no clock.
    fn step(&mut self, measurement: &Measurement, reference: &RefSample) -> Result<Output, ControlError>;
    /// Back to the initial state (observer and estimator cleared, tracking mode).
    fn reset(&mut self);
}

/// Which controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Baseline SMC (eq. 7).
    Smc,
    /// SMC with the NDOB, no switching (eq. 8–14).
    SmcNdob,
    /// SMART: SMC+NDOB with the three-mode switch (SPEC §6).
    Smart,
}

impl ControllerKind {
    /// From its command-line and file name (`smc`, `smc-ndob`, `smart`).
    pub fn from_name(name: &str) -> Result<Self, String> {
        match name {
            "smc" => Ok(ControllerKind::Smc),
            "smc-ndob" => Ok(ControllerKind::SmcNdob),
            "smart" => Ok(ControllerKind::Smart),
            other => Err(format!("{other:?}: expected smc, smc-ndob or smart")),
        }
    }

    /// The command-line and file name.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Smc => "smc",
            ControllerKind::SmcNdob => "smc-ndob",
            ControllerKind::Smart => "smart",
        }
    }
}

/// Any of the three, chosen at run time.
// SMART carries its stall detector's 0.25-s window; the controller is built once and stepped in place, so
// boxing the variant would only add an allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyController {
    /// Baseline SMC.
    Smc(Smc),
    /// SMC + NDOB.
    SmcNdob(SmcNdob),
    /// SMART.
    Smart(Smart),
}

impl AnyController {
    /// Builds the controller of `kind` from validated settings.
    pub fn new(kind: ControllerKind, settings: &Settings) -> Result<Self, ControlError> {
        settings.validate()?;
        Ok(match kind {
            ControllerKind::Smc => AnyController::Smc(Smc::new(settings)?),
            ControllerKind::SmcNdob => AnyController::SmcNdob(SmcNdob::new(settings)?),
            ControllerKind::Smart => AnyController::Smart(Smart::new(settings)?),
        })
    }
}

impl Controller for AnyController {
    fn step(&mut self, m: &Measurement, r: &RefSample) -> Result<Output, ControlError> {
        match self {
            AnyController::Smc(c) => c.step(m, r),
            AnyController::SmcNdob(c) => c.step(m, r),
            AnyController::Smart(c) => c.step(m, r),
        }
    }
    fn reset(&mut self) {
        match self {
            AnyController::Smc(c) => c.reset(),
            AnyController::SmcNdob(c) => c.reset(),
            AnyController::Smart(c) => c.reset(),
        }
    }
}

pub(crate) fn check_measurement(m: &Measurement) -> Result<(), ControlError> {
    check_finite([
        ("t (s)", m.t),
        ("theta (rad)", m.theta),
        ("psi (rad)", m.psi),
        ("p1 (MPa)", m.pressures[0]),
        ("p2 (MPa)", m.pressures[1]),
        ("p3 (MPa)", m.pressures[2]),
    ])
}

/// The first non-finite (field, value) as a [`ControlError::NonFiniteMeasurement`].
pub(crate) fn check_finite<const N: usize>(fields: [(&'static str, f64); N]) -> Result<(), ControlError> {
    for (field, value) in fields {
        if !value.is_finite() {
            return Err(ControlError::NonFiniteMeasurement { field, value });
        }
    }
    Ok(())
}
