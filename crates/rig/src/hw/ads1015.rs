//! ADS1015 12-bit ADC: single-shot, single-ended conversion at ±4.096 V full scale, 1600 SPS.

use embedded_hal::i2c::I2c;

/// Default 7-bit address (ADDR to GND).
pub const ADDRESS: u8 = 0x48;
const REG_CONVERSION: u8 = 0x00;
const REG_CONFIG: u8 = 0x01;

/// The config word: OS = 1 (start), MUX = 100 + channel (AINx vs GND), PGA = 001 (±4.096 V), MODE = 1
/// (single shot), DR = 100 (1600 SPS), comparator disabled (11).
pub fn config_word(channel: u8) -> u16 {
    (1 << 15) | ((0b100 | (channel as u16 & 0b11)) << 12) | (0b001 << 9) | (1 << 8) | (0b100 << 5) | 0b11
}

/// Starts a conversion on `channel` (0–3) and reads the result back (V). The conversion takes 625 µs at
/// 1600 SPS; the caller reads at the next tick of its 100 Hz loop, so the previous tick's conversion is read and
/// a new one started.
pub fn read_single<B: I2c>(bus: &mut B, address: u8, channel: u8) -> Result<f64, B::Error> {
    let cfg = config_word(channel);
    bus.write(address, &[REG_CONFIG, (cfg >> 8) as u8, (cfg & 0xFF) as u8])?;
    let mut b = [0u8; 2];
    bus.write_read(address, &[REG_CONVERSION], &mut b)?;
    let raw = (i16::from_be_bytes(b) >> 4) as f64; // 12-bit two's complement, left-justified
    Ok(raw * 4.096 / 2048.0)
}
