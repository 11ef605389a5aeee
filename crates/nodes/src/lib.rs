#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod controller;
pub mod executor;
pub mod link;
pub mod natnet_input;
pub mod pressure;
pub mod segment_controller;
pub mod time;

pub use controller::{ControllerNode, PoseInput, TickRecord};
pub use executor::{Both, Executor, Graph, Node, NodeTiming, Observer, One, TimingReport};
pub use link::{Faults, FaultyLink, Link, MemLink, mem_pair, mem_pair_with};
pub use pressure::{PressureBackend, PressureNode, Safety};
pub use segment_controller::{SegmentControllerNode, SegmentTickRecord};
pub use time::{Clock, Durations, MonotonicClock, Nanos, Quantiles, Schedule, SimClock, nanos, secs};

use softsmart_wire::{LEN_AUTH, Message, Packet, Receiver};

/// What a node sends: sequence numbers and the key.
pub struct Sender {
    seq: u64,
    key: Option<Vec<u8>>,
    buf: [u8; LEN_AUTH],
}

impl Sender {
    /// With an optional shared key.
    pub fn new(key: Option<Vec<u8>>) -> Self {
        Self { seq: 0, key, buf: [0; LEN_AUTH] }
    }
    /// Sends `msg` stamped with `now` (ns) on `link`.
    #[inline]
    pub fn send<L: Link + ?Sized>(&mut self, link: &mut L, now: Nanos, msg: Message) {
        self.seq += 1;
        let p = Packet { seq: self.seq, t_ns: now, msg };
        link.send_packet(now, &p, self.key.as_deref(), &mut self.buf);
    }
}

/// Every datagram delivered by `now` through `rx` (which counts what it drops), the link's foreign count with it.
pub fn drain<L: Link + ?Sized>(link: &mut L, now: Nanos, rx: &mut Receiver, mut f: impl FnMut(Packet)) {
    while let Some(p) = link.recv_packet(now, rx) {
        if let Some(p) = p {
            f(p);
        }
    }
    rx.set_foreign(link.foreign());
}

/// [`drain`] with each packet's delivery time (ns; [`Link::recv_packet_at`]).
pub fn drain_at<L: Link + ?Sized>(link: &mut L, now: Nanos, rx: &mut Receiver, mut f: impl FnMut(Nanos, Packet)) {
    while let Some((at, p)) = link.recv_packet_at(now, rx) {
        if let Some(p) = p {
            f(at, p);
        }
    }
    rx.set_foreign(link.foreign());
}
