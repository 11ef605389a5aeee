//! Motion capture (120 Hz, latency, seeded Gaussian noise) and the pressure monitors.

use serde::{Deserialize, Serialize};

use crate::error::{SimError, check};

/// Motion-capture and pressure-sensor model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureParams {
    /// Frame rate (Hz).
    pub rate: f64,
    /// Latency from exposure to availability (s).
    pub latency: f64,
    /// Standard deviation of the θ noise (rad); the logs show 1–2·10⁻⁴ on holds (SPEC §7).
    pub theta_noise: f64,
    /// Standard deviation of the ψ noise (rad).
    pub psi_noise: f64,
    /// Standard deviation of the pressure-monitor noise (MPa).
    pub pressure_noise: f64,
}

impl Default for CaptureParams {
    fn default() -> Self {
        Self { rate: 120.0, latency: 0.008, theta_noise: 1.5e-4, psi_noise: 1e-3, pressure_noise: 3e-4 }
    }
}

impl CaptureParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SimError> {
        check("capture.rate", self.rate, self.rate > 0.0 && self.rate <= 10_000.0, "a rate in (0, 10000] Hz")?;
        check("capture.latency", self.latency, (0.0..0.5).contains(&self.latency), "a latency in [0, 0.5) s")?;
        check("capture.theta_noise", self.theta_noise, self.theta_noise >= 0.0, "a noise >= 0 rad")?;
        check("capture.psi_noise", self.psi_noise, self.psi_noise >= 0.0, "a noise >= 0 rad")?;
        check("capture.pressure_noise", self.pressure_noise, self.pressure_noise >= 0.0, "a noise >= 0 MPa")?;
        Ok(())
    }
}

pub use softsmart_noise::Noise;
