//! The pressure node: at its period, commands in, regulators driven, pressures read and reported back. It does
//! not trust the controller (SPEC §7): a hard clamp to p_max, no valid command for `command_timeout` → the vent
//! pressure, an invalid reading (non-finite or out of range) → vent, and the report says so.

use softsmart_wire::{DropCounts, Kind, Message, Receiver, status};

use crate::executor::Node;
use crate::link::Link;
use crate::time::{Nanos, Schedule, nanos, secs};
use crate::{Sender, drain};

/// Safety limits the pressure node enforces whatever the controller says (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Safety {
    /// Hard upper clamp (MPa).
    pub p_max: f64,
    /// Pre-inflation pressure vented to (MPa).
    pub p_vent: f64,
    /// No valid command for this long → vent (s).
    pub command_timeout: f64,
    /// Readings outside [min, max] are invalid (MPa).
    pub reading_range: (f64, f64),
}

impl Default for Safety {
    fn default() -> Self {
        Self { p_max: 0.275, p_vent: 0.006, command_timeout: 0.1, reading_range: (-0.01, 0.9) }
    }
}

/// The pressure backend: regulators out, monitors in (at the node's time `now`).
pub trait PressureBackend {
    /// Drives the regulators to `p` (MPa).
    fn set(&mut self, now: Nanos, p: [f64; 3]);
    /// Reads the pressure monitors (MPa); NaN for a reading that failed.
    fn read(&mut self, now: Nanos) -> [f64; 3];
}

/// The pressure node.
pub struct PressureNode<B: PressureBackend, L: Link> {
    /// Hardware or virtual regulators.
    pub backend: B,
    /// The controller's link.
    pub link: L,
    safety: Safety,
    /// `safety.command_timeout` in ns, converted once.
    timeout_ns: Nanos,
    schedule: Schedule,
    rx: Receiver,
    tx: Sender,
    last_cmd: Option<(Nanos, [f64; 3])>,
    /// The set point last applied (MPa).
    pub applied: [f64; 3],
    /// Status bits of the last tick.
    pub status: u32,
    /// Ticks spent venting for lack of commands.
    pub vent_ticks: u64,
    /// When the node first vented after a command stream stopped (s).
    pub vented_at: Option<f64>,
}

impl<B: PressureBackend, L: Link> PressureNode<B, L> {
    /// A node every `period` from `start`.
    pub fn new(backend: B, link: L, safety: Safety, start: Nanos, period: Nanos, key: Option<Vec<u8>>) -> Self {
        Self {
            backend,
            link,
            safety,
            timeout_ns: nanos(safety.command_timeout),
            schedule: Schedule::new(start, period),
            rx: Receiver::new(key.clone(), Kind::Command),
            tx: Sender::new(key),
            last_cmd: None,
            applied: [safety.p_vent; 3],
            status: 0,
            vent_ticks: 0,
            vented_at: None,
        }
    }

    /// Drop counters.
    pub fn drops(&self) -> DropCounts {
        self.rx.drops
    }

    /// Deadlines missed.
    pub fn missed(&self) -> u64 {
        self.schedule.missed
    }
}

impl<B: PressureBackend, L: Link> crate::Graph for PressureNode<B, L> {
    fn len(&self) -> usize {
        1
    }
    fn node(&mut self, _: usize) -> &mut dyn Node {
        self
    }
    fn node_ref(&self, _: usize) -> &dyn Node {
        self
    }
}

impl<B: PressureBackend, L: Link> Node for PressureNode<B, L> {
    fn next_wake(&self) -> Nanos {
        self.schedule.due()
    }

    fn period(&self) -> Option<Nanos> {
        Some(self.schedule.period)
    }

    fn tick(&mut self, now: Nanos) {
        let mut latest = None;
        drain(&mut self.link, now, &mut self.rx, |p| {
            if let Message::Command { p } = p.msg {
                latest = Some(p);
            }
        });
        if let Some(p) = latest {
            self.last_cmd = Some((now, p));
        }
        let s = self.safety;
        let mut st = 0;
        let set = match self.last_cmd {
            Some((t, p)) if now - t <= self.timeout_ns => {
                if p.iter().any(|&x| x > s.p_max) {
                    st |= status::CLAMPED;
                }
                self.vented_at = None;
                p.map(|x| x.clamp(s.p_vent, s.p_max))
            }
            _ => {
                st |= status::VENT_TIMEOUT;
                self.vent_ticks += 1;
                if self.last_cmd.is_some() && self.vented_at.is_none() {
                    self.vented_at = Some(secs(now));
                }
                [s.p_vent; 3]
            }
        };
        let reading = self.backend.read(now);
        let bad = reading.iter().any(|r| !r.is_finite() || *r < s.reading_range.0 || *r > s.reading_range.1);
        let set = if bad {
            st |= status::VENT_BAD_READING;
            [s.p_vent; 3]
        } else {
            set
        };
        self.backend.set(now, set);
        self.applied = set;
        self.status = st;
        // A bad reading is reported as −1 MPa with the status bit, never forwarded as a pressure.
        let report = if bad { [-1.0; 3] } else { reading };
        self.tx.send(&mut self.link, now, Message::Report { p: report, status: st });
        self.schedule.advance(now);
    }
}
