//! MCP4725 12-bit DAC: fast-mode write of the DAC register (no EEPROM): two bytes, `0000 d11..d8`, `d7..d0`.

use embedded_hal::i2c::I2c;

/// Default 7-bit address (A0 low).
pub const ADDRESS: u8 = 0x60;

/// Writes a 12-bit code (clamped to 4095) in fast mode, power-down bits 00.
pub fn write_fast<B: I2c>(bus: &mut B, address: u8, code: u16) -> Result<(), B::Error> {
    let c = code.min(4095);
    bus.write(address, &[(c >> 8) as u8 & 0x0F, (c & 0xFF) as u8])
}
