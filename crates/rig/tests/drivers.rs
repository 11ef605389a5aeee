//! The I²C hardware backend against a model of the chips, not canned bytes: a TCA9548A multiplexer (one control
//! register; the three MCP4725 DACs, all at 0x60, answer only on their selected channel), MCP4725 DAC registers
//! set by fast writes, and an ADS1015 with one conversion register whose single-shot conversion takes 1/SPS of
//! simulated time (the OS bit of the config register reads 0 until it is done). Time advances with bus traffic
//! (9 bit times per byte at 400 kHz) and with the driver's delays.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use softsmart_nodes::PressureBackend;
use softsmart_rig::hw::{CONVERSION_US, ChamberCalibration, HardwareBackend, HwError, TIMEOUT_US};

/// Simulated time (ns), shared by the bus and the delay.
#[derive(Clone, Default)]
struct Clock(Rc<Cell<u64>>);

impl Clock {
    fn now(&self) -> u64 {
        self.0.get()
    }
    fn advance(&self, ns: u64) {
        self.0.set(self.0.get() + ns);
    }
}

struct Delay(Clock);

impl DelayNs for Delay {
    fn delay_ns(&mut self, ns: u32) {
        self.0.advance(u64::from(ns));
    }
}

/// An ADS1015 (datasheet SBAS473): pointer register, config (power-on 0x8583), conversion register.
struct Ads1015 {
    pointer: u8,
    config: u16,
    conversion: u16,
    /// A conversion in progress: (done at ns, its result).
    pending: Option<(u64, u16)>,
    /// Volts on AIN0–AIN3.
    inputs: [f64; 4],
    /// A chip whose conversions never finish.
    stuck: bool,
    conversions_started: u32,
}

impl Ads1015 {
    fn new(inputs: [f64; 4]) -> Self {
        Self { pointer: 0, config: 0x8583, conversion: 0, pending: None, inputs, stuck: false, conversions_started: 0 }
    }

    fn settle(&mut self, now: u64) {
        if let Some((done, v)) = self.pending
            && now >= done
            && !self.stuck
        {
            self.conversion = v;
            self.pending = None;
        }
    }

    /// The 12-bit code, left-justified, of the configured input at the configured full scale.
    fn sample(&self, cfg: u16) -> u16 {
        let x = self.inputs;
        let v = match (cfg >> 12) & 0b111 {
            0 => x[0] - x[1],
            1 => x[0] - x[3],
            2 => x[1] - x[3],
            3 => x[2] - x[3],
            m => x[(m - 4) as usize],
        };
        let fsr = [6.144, 4.096, 2.048, 1.024, 0.512, 0.256, 0.256, 0.256][((cfg >> 9) & 0b111) as usize];
        let code = (v / (fsr / 2048.0)).round().clamp(-2048.0, 2047.0) as i16;
        (code << 4) as u16
    }

    fn conversion_ns(cfg: u16) -> u64 {
        let sps = [128, 250, 490, 920, 1600, 2400, 3300, 3300][((cfg >> 5) & 0b111) as usize];
        1_000_000_000 / sps
    }

    fn write(&mut self, now: u64, b: &[u8]) {
        self.settle(now);
        if let Some(&p) = b.first() {
            self.pointer = p & 0b11;
        }
        if b.len() == 3 && self.pointer == 1 {
            let v = u16::from_be_bytes([b[1], b[2]]);
            self.config = v & 0x7FFF;
            let single_shot = v & (1 << 8) != 0;
            if v & 0x8000 != 0 && single_shot && self.pending.is_none() {
                self.pending = Some((now + Self::conversion_ns(v), self.sample(v)));
                self.conversions_started += 1;
            }
        }
    }

    fn read(&mut self, now: u64, out: &mut [u8]) {
        self.settle(now);
        let v = match self.pointer {
            0 => self.conversion,
            1 => self.config | if self.pending.is_none() { 0x8000 } else { 0 },
            _ => 0,
        };
        for (o, b) in out.iter_mut().zip(v.to_be_bytes()) {
            *o = b;
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum BusError {
    Nack,
    Collision,
}

impl embedded_hal::i2c::Error for BusError {
    fn kind(&self) -> ErrorKind {
        match self {
            BusError::Nack => ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address),
            BusError::Collision => ErrorKind::ArbitrationLoss,
        }
    }
}

/// The bus with the three chips on it.
struct Bus {
    clock: Clock,
    mux: u8,
    /// DAC registers (12-bit code) and power-down bits of the DACs on mux channels 0–7 (None: no DAC there).
    dacs: [Option<(u16, u8)>; 8],
    adc: Option<Ads1015>,
}

type Shared = Rc<RefCell<Bus>>;

struct Handle(Shared);

impl ErrorType for Handle {
    type Error = BusError;
}

impl I2c for Handle {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), BusError> {
        let mut bus = self.0.borrow_mut();
        for op in ops.iter_mut() {
            let bytes = match op {
                Operation::Write(b) => b.len(),
                Operation::Read(b) => b.len(),
            };
            // Address byte plus data, 9 bit times each at 400 kHz.
            bus.clock.advance((1 + bytes as u64) * 9 * 2_500);
            let now = bus.clock.now();
            match (address, op) {
                (0x70, Operation::Write(b)) => bus.mux = *b.last().unwrap_or(&bus.mux),
                (0x70, Operation::Read(b)) => b.fill(bus.mux),
                (0x48, Operation::Write(b)) => bus.adc.as_mut().ok_or(BusError::Nack)?.write(now, b),
                (0x48, Operation::Read(b)) => bus.adc.as_mut().ok_or(BusError::Nack)?.read(now, b),
                (0x60, Operation::Write(b)) => {
                    let mask = bus.mux;
                    let live: Vec<usize> = (0..8).filter(|&c| mask & (1 << c) != 0 && bus.dacs[c].is_some()).collect();
                    match live.as_slice() {
                        [] => return Err(BusError::Nack),
                        [c] if b.len() >= 2 && b[0] >> 6 == 0 => {
                            // Fast mode: 00 PD1 PD0 D11..D8, D7..D0.
                            bus.dacs[*c] = Some(((u16::from(b[0] & 0x0F) << 8) | u16::from(b[1]), (b[0] >> 4) & 0b11));
                        }
                        [_] => {}
                        _ => return Err(BusError::Collision),
                    }
                }
                _ => return Err(BusError::Nack),
            }
        }
        Ok(())
    }
}

fn rig(inputs: [f64; 4]) -> (Shared, Clock) {
    let clock = Clock::default();
    let mut dacs = [None; 8];
    for d in dacs.iter_mut().take(3) {
        *d = Some((0, 0));
    }
    let bus = Bus { clock: clock.clone(), mux: 0, dacs, adc: Some(Ads1015::new(inputs)) };
    (Rc::new(RefCell::new(bus)), clock)
}

fn chambers() -> [ChamberCalibration; 3] {
    [0u8, 1, 2].map(|i| ChamberCalibration { mux_channel: i, adc_channel: i, ..ChamberCalibration::default() })
}

fn pressure(v: f64) -> f64 {
    let c = ChamberCalibration::default().monitor;
    c.gain * v + c.offset
}

/// Each chamber reads its own channel's conversion, read back to back. Reading the conversion register at once
/// after starting a conversion (the old driver) gets the previous conversion: another channel's.
#[test]
fn three_monitors_each_read_their_own_conversion() {
    let inputs = [1.0, 2.0, 3.0, 0.5];
    let (bus, clock) = rig(inputs);
    let mut b = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock.clone()), chambers()).unwrap();
    for round in 0..3 {
        let t0 = clock.now();
        let p = b.read(0);
        // One LSB at ±4.096 V is 2 mV, 0.36 kPa after the monitor's gain.
        let lsb = 0.002 * ChamberCalibration::default().monitor.gain;
        for i in 0..3 {
            assert!((p[i] - pressure(inputs[i])).abs() <= lsb, "round {round} chamber {i}: {p:?}");
        }
        // Three conversions were waited for, each at least 1/SPS.
        let elapsed_us = (clock.now() - t0) / 1000;
        assert!(elapsed_us >= 3 * u64::from(CONVERSION_US), "three reads in {elapsed_us} us");
        assert!(b.last_error.is_none(), "{:?}", b.last_error);
    }
    // Vary the inputs between rounds: the values follow.
    bus.borrow_mut().adc.as_mut().unwrap().inputs = [0.25, 4.0, 1.5, 0.0];
    let p = b.read(0);
    for (i, v) in [0.25f64, 4.0, 1.5].into_iter().enumerate() {
        assert!((p[i] - pressure(v.min(4.094))).abs() < 0.001, "chamber {i}: {p:?}");
    }
}

/// A conversion that never finishes is an invalid reading (NaN, which vents), after a bounded wait.
#[test]
fn a_stuck_conversion_times_out_and_reads_invalid() {
    let (bus, clock) = rig([1.0; 4]);
    let mut b = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock.clone()), chambers()).unwrap();
    bus.borrow_mut().adc.as_mut().unwrap().stuck = true;
    let t0 = clock.now();
    let p = b.read(0);
    assert!(p.iter().all(|x| x.is_nan()), "{p:?}");
    assert!(matches!(b.last_error, Some(HwError::ConversionTimeout { .. })), "{:?}", b.last_error);
    assert!(
        matches!(b.last_error, Some(HwError::ConversionTimeout { channel: 0, .. })),
        "the first channel times out and the others are not read: {:?}",
        b.last_error
    );
    // Bounded: one wait of TIMEOUT_US plus the bus traffic of its seven config accesses (≈ 0.11 ms each here).
    let waited_us = (clock.now() - t0) / 1000;
    assert!(waited_us <= u64::from(TIMEOUT_US) + 7 * 115, "waited {waited_us} us");
}

/// Each DAC behind the multiplexer holds its chamber's code; codes are clamped; power-down bits are 00.
#[test]
fn each_dac_gets_its_chambers_code() {
    let (bus, clock) = rig([1.0; 4]);
    let mut b = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock), chambers()).unwrap();
    b.set(0, [0.275, 0.1, 2.0]);
    let code = |p: f64| {
        let c = ChamberCalibration::default().command;
        (c.gain * p + c.offset).round().clamp(0.0, 4095.0) as u16
    };
    let dacs = bus.borrow().dacs;
    assert_eq!(dacs[0], Some((code(0.275), 0)));
    assert_eq!(dacs[1], Some((code(0.1), 0)));
    assert_eq!(dacs[2], Some((4095, 0)), "2 MPa is above the DAC's range: clamped");
    assert_eq!(code(0.275), 1235);
    assert!(b.last_error.is_none());
    // With two chambers on one multiplexer channel, the other DACs keep their codes.
    let mut one = chambers();
    one[1].mux_channel = 0;
    let (bus, clock) = rig([1.0; 4]);
    let mut b = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock), one).unwrap();
    b.set(0, [0.1, 0.2, 0.05]);
    assert_eq!(bus.borrow().dacs[0], Some((code(0.2), 0)));
    assert_eq!(bus.borrow().dacs[1], Some((0, 0)));
}

/// A missing ADC fails construction with the device named; bad channels are refused.
#[test]
fn missing_devices_and_bad_channels_are_errors() {
    let (bus, clock) = rig([1.0; 4]);
    bus.borrow_mut().adc = None;
    let e = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock.clone()), chambers()).err().unwrap();
    assert!(matches!(e, HwError::Bus { device: "ADS1015", .. }), "{e}");
    let mut c = chambers();
    c[2].adc_channel = 4;
    let e = HardwareBackend::new(Handle(Rc::clone(&bus)), Delay(clock), c).err().unwrap();
    assert_eq!(e, HwError::Channel { chamber: 2, field: "adc_channel", value: 4, max: 3 });
}
