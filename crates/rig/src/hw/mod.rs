//! The pressure node's hardware (SPEC §7): three MCP4725 12-bit DACs (one per regulator, all at the same
//! address, hence behind a TCA9548A I²C multiplexer) driving the regulators' analog command, and an ADS1015
//! 12-bit ADC (on the upstream bus) reading their pressure monitors.
//!
//! Drivers: `xca9548a` for the multiplexer and `ads1x1x` for the ADC (both on embedded-hal 1.0); the MCP4725
//! fast write is ours ([`mcp4725`]): the `mcp4725` crate (0.4) is built on embedded-hal 0.2 and cannot take
//! this embedded-hal 1.0 bus. The ADC is read in single-shot mode, one channel at a time, and a channel's value
//! is taken only once its conversion is done (the config register's OS bit, polled by `ads1x1x` with a bounded
//! wait): a conversion that does not finish in time is an invalid reading, which vents. Tested against a model
//! of the chips (`tests/drivers.rs`: one conversion register, a conversion takes 1/SPS, channels behind the
//! multiplexer answer only when selected). The Linux I²C bus is behind the `hardware` feature.

pub mod mcp4725;

use std::cell::RefCell;
use std::rc::Rc;

use ads1x1x::{Ads1x1x, DataRate12Bit, FullScaleRange, TargetAddr, channel, ic, mode};
use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use embedded_hal_bus::i2c::RcDevice;
use serde::{Deserialize, Serialize};
use xca9548a::{SlaveAddr, Xca9548a};

use softsmart_nodes::PressureBackend;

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
    /// Multiplexer channel of its DAC (0–7).
    pub mux_channel: u8,
    /// ADC input of its pressure monitor (0–3, single-ended).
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
    /// A conversion did not finish within the bounded wait.
    #[error("ADS1015 channel {channel}: no conversion done after {waited_us} us (expected {expected_us} us)")]
    ConversionTimeout {
        /// ADC input.
        channel: u8,
        /// Time waited (µs).
        waited_us: u32,
        /// One conversion at the configured rate (µs).
        expected_us: u32,
    },
    /// A calibration names a channel the device does not have.
    #[error("chamber {chamber}: {field} = {value}: expected 0..={max}")]
    Channel {
        /// Chamber index (0–2).
        chamber: usize,
        /// `mux_channel` or `adc_channel`.
        field: &'static str,
        /// The value given.
        value: u8,
        /// The largest valid channel.
        max: u8,
    },
}

/// One conversion at 1600 SPS (µs).
pub const CONVERSION_US: u32 = 625;
/// Poll interval of the OS bit after the first conversion time (µs).
pub const POLL_US: u32 = 250;
/// Longest wait for one conversion (µs): the conversion time, then five polls (the datasheet's oscillator
/// tolerance is ±10 %). Each poll also costs a config read on the bus (≈ 0.1 ms at 400 kHz, 0.45 ms at
/// 100 kHz). After one time-out the other channels are not read (the reading is invalid and vents anyway),
/// so a stuck chip costs at most ≈ 2 ms + 7 bus reads of the 10-ms tick.
pub const TIMEOUT_US: u32 = CONVERSION_US + 5 * POLL_US;

type Mux<B> = Xca9548a<B>;
type Adc<B> = Ads1x1x<RcDevice<Mux<B>>, ic::Ads1015, ic::Resolution12Bit, mode::OneShot>;

/// The three regulators and monitors on one I²C bus.
pub struct HardwareBackend<B: I2c, D: DelayNs> {
    mux: Rc<RefCell<Mux<B>>>,
    adc: Adc<B>,
    delay: D,
    chambers: [ChamberCalibration; 3],
    /// The last error (the node then reports an invalid reading and vents).
    pub last_error: Option<HwError>,
}

fn bus_err<E: core::fmt::Debug>(device: &'static str) -> impl Fn(E) -> HwError {
    move |e| HwError::Bus { device, message: format!("{e:?}") }
}

impl<B: I2c, D: DelayNs> HardwareBackend<B, D> {
    /// With the chambers' calibrations: the multiplexer at 0x70, the ADC at 0x48 (ADDR to GND), ±4.096 V full
    /// scale, 1600 SPS, single shot. Refuses channels the devices do not have; a bus error configuring the ADC
    /// is returned.
    pub fn new(bus: B, delay: D, chambers: [ChamberCalibration; 3]) -> Result<Self, HwError> {
        for (i, c) in chambers.iter().enumerate() {
            if c.mux_channel > 7 {
                return Err(HwError::Channel { chamber: i, field: "mux_channel", value: c.mux_channel, max: 7 });
            }
            if c.adc_channel > 3 {
                return Err(HwError::Channel { chamber: i, field: "adc_channel", value: c.adc_channel, max: 3 });
            }
        }
        let mux = Rc::new(RefCell::new(Xca9548a::new(bus, SlaveAddr::default())));
        let mut adc = Ads1x1x::new_ads1015(RcDevice::new(Rc::clone(&mux)), TargetAddr::Gnd);
        adc.set_full_scale_range(FullScaleRange::Within4_096V).map_err(bus_err("ADS1015"))?;
        adc.set_data_rate(DataRate12Bit::Sps1600).map_err(bus_err("ADS1015"))?;
        Ok(Self { mux, adc, delay, chambers, last_error: None })
    }

    /// One single-shot conversion of `channel` (V), waiting for it at most [`TIMEOUT_US`].
    fn convert(&mut self, ch: u8) -> Result<f64, HwError> {
        let mut waited = 0;
        loop {
            let r = match ch {
                0 => self.adc.read(channel::SingleA0),
                1 => self.adc.read(channel::SingleA1),
                2 => self.adc.read(channel::SingleA2),
                _ => self.adc.read(channel::SingleA3),
            };
            match r {
                Ok(raw) => return Ok(f64::from(raw) * 4.096 / 2048.0),
                Err(nb::Error::Other(e)) => return Err(bus_err("ADS1015")(e)),
                Err(nb::Error::WouldBlock) if waited >= TIMEOUT_US => {
                    return Err(HwError::ConversionTimeout {
                        channel: ch,
                        waited_us: waited,
                        expected_us: CONVERSION_US,
                    });
                }
                Err(nb::Error::WouldBlock) => {
                    // No conversion can be done before one conversion time: wait that long first, then poll.
                    let d = if waited == 0 { CONVERSION_US } else { POLL_US };
                    self.delay.delay_us(d);
                    waited += d;
                }
            }
        }
    }
}

impl<B: I2c, D: DelayNs> PressureBackend for HardwareBackend<B, D> {
    fn set(&mut self, _now: softsmart_nodes::Nanos, p: [f64; 3]) {
        for (c, x) in self.chambers.into_iter().zip(p) {
            let code = (c.command.gain * x + c.command.offset).round().clamp(0.0, 4095.0) as u16;
            let mut mux = self.mux.borrow_mut();
            let r = mux
                .select_channels(1 << c.mux_channel)
                .map_err(bus_err("TCA9548A"))
                .and_then(|_| mcp4725::write_fast(&mut *mux, mcp4725::ADDRESS, code).map_err(bus_err("MCP4725")));
            if let Err(e) = r {
                self.last_error = Some(e);
            }
        }
    }

    /// Reads the monitors one after another, each once its own conversion is done; a failed transfer or a
    /// conversion that times out reads as NaN (and the channels after it are not read), which the node treats
    /// as invalid and vents.
    fn read(&mut self, _now: softsmart_nodes::Nanos) -> [f64; 3] {
        let mut out = [f64::NAN; 3];
        for (o, c) in out.iter_mut().zip(self.chambers) {
            match self.convert(c.adc_channel) {
                Ok(v) => *o = c.monitor.gain * v + c.monitor.offset,
                Err(e) => {
                    self.last_error = Some(e);
                    break;
                }
            }
        }
        out
    }
}

/// The Linux delay (`std::thread::sleep`), for [`HardwareBackend::new`].
#[cfg(feature = "hardware")]
pub type LinuxDelay = linux_embedded_hal::Delay;

/// Opens a Linux I²C bus (`/dev/i2c-1` on a Raspberry Pi), saying what is missing when it cannot.
#[cfg(feature = "hardware")]
pub fn open_linux_bus(path: &str) -> Result<linux_embedded_hal::I2cdev, String> {
    linux_embedded_hal::I2cdev::new(path).map_err(|e| {
        format!("{path}: cannot open the I2C bus ({e}); is i2c enabled (raspi-config) and are you in the i2c group?")
    })
}
