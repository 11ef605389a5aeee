//! TCA9548A 8-channel I²C multiplexer: one control byte, bit n enables channel n.

use embedded_hal::i2c::I2c;

/// Default 7-bit address (A0–A2 low).
pub const ADDRESS: u8 = 0x70;

/// Enables channel `ch` (0–7) alone; other values select no channel.
pub fn select<B: I2c>(bus: &mut B, address: u8, ch: u8) -> Result<(), B::Error> {
    let mask = if ch < 8 { 1u8 << ch } else { 0 };
    bus.write(address, &[mask])
}
