//! The I²C drivers against `embedded-hal-mock`: exactly the bytes of the datasheets.

use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
use softsmart_rig::hw::{ChamberCalibration, HardwareBackend, ads1015, mcp4725, tca9548a};
use softsmart_rig::nodes::PressureBackend;

#[test]
fn mcp4725_fast_write() {
    let mut bus = Mock::new(&[Transaction::write(0x60, vec![0x0A, 0xBC]), Transaction::write(0x60, vec![0x0F, 0xFF])]);
    mcp4725::write_fast(&mut bus, 0x60, 0xABC).unwrap();
    mcp4725::write_fast(&mut bus, 0x60, 9999).unwrap(); // clamped to 4095
    bus.done();
}

#[test]
fn tca9548a_selects_one_channel() {
    let mut bus = Mock::new(&[Transaction::write(0x70, vec![0b0000_0100]), Transaction::write(0x70, vec![0])]);
    tca9548a::select(&mut bus, 0x70, 2).unwrap();
    tca9548a::select(&mut bus, 0x70, 9).unwrap();
    bus.done();
}

#[test]
fn ads1015_single_shot() {
    // Channel 1: config 0xD383 (OS, AIN1, ±4.096 V, single shot, 1600 SPS, comparator off).
    assert_eq!(ads1015::config_word(1), 0xD383);
    // 0x7FF0 is the largest positive code: 2047 × 2 mV = 4.094 V.
    let mut bus = Mock::new(&[
        Transaction::write(0x48, vec![0x01, 0xD3, 0x83]),
        Transaction::write_read(0x48, vec![0x00], vec![0x7F, 0xF0]),
    ]);
    let v = ads1015::read_single(&mut bus, 0x48, 1).unwrap();
    assert!((v - 4.094).abs() < 1e-9, "{v}");
    bus.done();
}

#[test]
fn backend_drives_three_regulators_and_reads_three_monitors() {
    let chambers =
        [0u8, 1, 2].map(|i| ChamberCalibration { mux_channel: i, adc_channel: i, ..ChamberCalibration::default() });
    // 0.275 MPa → code round(4095·0.270/0.895) = 1235 = 0x4D3; 0.006 MPa → 5 = 0x005.
    let mut tx = Vec::new();
    for (ch, code) in [(0u8, 0x4D3u16), (1, 0x005), (2, 0x005)] {
        tx.push(Transaction::write(0x70, vec![1 << ch]));
        tx.push(Transaction::write(0x60, vec![(code >> 8) as u8, (code & 0xFF) as u8]));
    }
    // Monitors: 1.0 V on every channel (raw 500 = 0x1F4 → 0x1F40 left-justified) → 0.005 + 0.179 = 0.184 MPa.
    for ch in 0u8..3 {
        let cfg = ads1015::config_word(ch);
        tx.push(Transaction::write(0x48, vec![0x01, (cfg >> 8) as u8, (cfg & 0xFF) as u8]));
        tx.push(Transaction::write_read(0x48, vec![0x00], vec![0x1F, 0x40]));
    }
    let mut b = HardwareBackend::new(Mock::new(&tx), chambers);
    b.set([0.275, 0.006, 0.006]);
    let p = b.read();
    for x in p {
        assert!((x - (0.005 + 0.895 / 5.0)).abs() < 1e-9, "{p:?}");
    }
    assert!(b.last_error.is_none());
    b.release().done();
}
