//! The pressure node's hardware (SPEC §7): three MCP4725 12-bit DACs (one per regulator, all at the same
//! address, hence behind a TCA9548A I²C multiplexer) driving the regulators' analog command, and an ADS1015
//! 12-bit ADC reading their pressure monitors. Drivers are generic over `embedded_hal::i2c::I2c` and tested
//! with `embedded-hal-mock`; the Linux I²C bus is behind the `hardware` feature.

pub mod ads1015;
pub mod mcp4725;
pub mod tca9548a;

use embedded_hal::i2c::I2c;
use serde::{Deserialize, Serialize};

use crate::nodes::PressureBackend;

/// A linear calibration: value = gain·x + offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Linear {
    /// Gain.
    pub gain: f64,
    /// Offset.
    pub offset: f64,
}

/// Calibration maps of one chamber.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChamberCalibration {
    /// Multiplexer channel of its DAC.
    pub mux_channel: u8,
    /// ADC input of its pressure monitor.
    pub adc_channel: u8,
    /// DAC code per MPa (code = gain·p + offset), clamped to 0…4095.
    pub command: Linear,
    /// MPa per ADC volt (p = gain·V + offset).
    pub monitor: Linear,
}

impl Default for ChamberCalibration {
    /// The ITV1050 takes 0–5 V for 0.005–0.9 MPa and reports the same range on its monitor output; with a
    /// 5-V DAC reference: code = 4095·(p − 0.005)/0.895, p = 0.005 + 0.895·V/5.
    fn default() -> Self {
        Self {
            mux_channel: 0,
            adc_channel: 0,
            command: Linear { gain: 4095.0 / 0.895, offset: -4095.0 * 0.005 / 0.895 },
            monitor: Linear { gain: 0.895 / 5.0, offset: 0.005 },
        }
    }
}

/// Errors of the hardware backend.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HwError {
    /// An I²C transfer failed.
    #[error("I2C {device}: {message}")]
    Bus {
        /// Which device.
        device: &'static str,
        /// The bus's message.
        message: String,
    },
}

/// The three regulators and monitors on one I²C bus.
pub struct HardwareBackend<B: I2c> {
    bus: B,
    chambers: [ChamberCalibration; 3],
    /// The last error (the node then reports an invalid reading and vents).
    pub last_error: Option<HwError>,
}

impl<B: I2c> HardwareBackend<B> {
    /// With the chambers' calibrations.
    pub fn new(bus: B, chambers: [ChamberCalibration; 3]) -> Self {
        Self { bus, chambers, last_error: None }
    }

    /// The bus back (tests).
    pub fn release(self) -> B {
        self.bus
    }
}

fn bus_err<E: core::fmt::Debug>(device: &'static str) -> impl Fn(E) -> HwError {
    move |e| HwError::Bus { device, message: format!("{e:?}") }
}

impl<B: I2c> PressureBackend for HardwareBackend<B> {
    fn set(&mut self, p: [f64; 3]) {
        for (c, &x) in self.chambers.iter().zip(&p) {
            let code = (c.command.gain * x + c.command.offset).round().clamp(0.0, 4095.0) as u16;
            let r = tca9548a::select(&mut self.bus, tca9548a::ADDRESS, c.mux_channel)
                .map_err(bus_err("TCA9548A"))
                .and_then(|_| mcp4725::write_fast(&mut self.bus, mcp4725::ADDRESS, code).map_err(bus_err("MCP4725")));
            if let Err(e) = r {
                self.last_error = Some(e);
            }
        }
    }

    /// Reads the monitors; a failed transfer reads as NaN, which the node treats as invalid and vents.
    fn read(&mut self) -> [f64; 3] {
        let mut out = [f64::NAN; 3];
        for (o, c) in out.iter_mut().zip(&self.chambers) {
            match ads1015::read_single(&mut self.bus, ads1015::ADDRESS, c.adc_channel) {
                Ok(v) => *o = c.monitor.gain * v + c.monitor.offset,
                Err(e) => self.last_error = Some(bus_err("ADS1015")(e)),
            }
        }
        out
    }
}

/// Opens a Linux I²C bus (`/dev/i2c-1` on a Raspberry Pi), saying what is missing when it cannot.
#[cfg(feature = "hardware")]
pub fn open_linux_bus(path: &str) -> Result<linux_embedded_hal::I2cdev, String> {
    linux_embedded_hal::I2cdev::new(path).map_err(|e| {
        format!("{path}: cannot open the I2C bus ({e}); is i2c enabled (raspi-config) and are you in the i2c group?")
    })
}
