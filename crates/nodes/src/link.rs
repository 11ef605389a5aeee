//! Links between nodes: a trait carrying datagrams (the wire protocol's bytes) at a time, an in-memory link
//! with a latency for the simulator and the tests, and a fault injector. The UDP link is the rig's
//! (`softsmart_rig::udp`). Every buffer is allocated once: a link holds at most a fixed number of datagrams in
//! flight and counts what it had to drop.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use crate::time::Nanos;

/// Largest datagram a memory link carries (bytes): an Ethernet MTU.
pub const MAX_DATAGRAM: usize = 1500;

/// A datagram link to one peer.
pub trait Link {
    /// Sends one datagram at `now` (best effort).
    fn send(&mut self, now: Nanos, bytes: &[u8]);
    /// Receives one datagram delivered by `now`, if any (never blocks); returns its length.
    fn recv(&mut self, now: Nanos, buf: &mut [u8]) -> Option<usize>;
    /// Datagrams from addresses other than the peer, dropped by the link.
    fn foreign(&self) -> u64 {
        0
    }
    /// When the next datagram in flight will be delivered, if the link can know (in memory: yes; UDP: no).
    fn next_delivery(&self) -> Option<Nanos> {
        None
    }
}

#[derive(Debug)]
struct Slot {
    at: Nanos,
    len: usize,
    bytes: Box<[u8; MAX_DATAGRAM]>,
}

/// A bounded FIFO of datagrams with delivery times.
#[derive(Debug)]
struct Ring {
    slots: VecDeque<Slot>,
    // Boxed: a buffer moves between the free list and the queue by pointer, not by a 1.5-KB copy.
    #[allow(clippy::vec_box)]
    free: Vec<Box<[u8; MAX_DATAGRAM]>>,
    overflow: u64,
}

impl Ring {
    fn new(capacity: usize) -> Self {
        Self {
            slots: VecDeque::with_capacity(capacity),
            free: (0..capacity).map(|_| Box::new([0u8; MAX_DATAGRAM])).collect(),
            overflow: 0,
        }
    }
    fn push(&mut self, at: Nanos, b: &[u8]) {
        let Some(mut buf) = self.free.pop() else {
            self.overflow += 1;
            return;
        };
        let len = b.len().min(MAX_DATAGRAM);
        buf[..len].copy_from_slice(&b[..len]);
        self.slots.push_back(Slot { at, len, bytes: buf });
    }
    fn pop_due(&mut self, now: Nanos, out: &mut [u8]) -> Option<usize> {
        if self.slots.front()?.at > now {
            return None;
        }
        let s = self.slots.pop_front()?;
        let n = s.len.min(out.len());
        out[..n].copy_from_slice(&s.bytes[..n]);
        self.free.push(s.bytes);
        Some(n)
    }
}

/// A queue shared by the two ends of a memory link; the executor runs a graph on one thread.
type Queue = Rc<RefCell<Ring>>;

/// One end of an in-memory link: what it sends arrives at the other end `latency` later, in order.
#[derive(Debug, Clone)]
pub struct MemLink {
    tx: Queue,
    rx: Queue,
    latency: Nanos,
}

/// Datagrams a memory link holds in flight per direction.
pub const MEM_CAPACITY: usize = 64;

/// Two connected in-memory ends with no latency.
pub fn mem_pair() -> (MemLink, MemLink) {
    mem_pair_with(0, 0)
}

/// Two connected ends: a → b takes `ab` ns, b → a takes `ba` ns.
pub fn mem_pair_with(ab: Nanos, ba: Nanos) -> (MemLink, MemLink) {
    let (x, y): (Queue, Queue) =
        (Rc::new(RefCell::new(Ring::new(MEM_CAPACITY))), Rc::new(RefCell::new(Ring::new(MEM_CAPACITY))));
    (MemLink { tx: x.clone(), rx: y.clone(), latency: ab }, MemLink { tx: y, rx: x, latency: ba })
}

impl MemLink {
    /// Datagrams dropped because the other end did not read and the queue was full.
    pub fn overflow(&self) -> u64 {
        self.tx.borrow_mut().overflow
    }
}

impl Link for MemLink {
    fn send(&mut self, now: Nanos, bytes: &[u8]) {
        self.tx.borrow_mut().push(now + self.latency, bytes);
    }
    fn recv(&mut self, now: Nanos, buf: &mut [u8]) -> Option<usize> {
        self.rx.borrow_mut().pop_due(now, buf)
    }
    fn next_delivery(&self) -> Option<Nanos> {
        self.rx.borrow_mut().slots.front().map(|s| s.at)
    }
}

/// Faults applied to what a link sends: loss, duplication, corruption, delay (in sends).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability a datagram is lost.
    pub loss: f64,
    /// Probability it is sent twice.
    pub duplicate: f64,
    /// Probability one byte is flipped.
    pub corrupt: f64,
    /// Datagrams held back this many sends (reordering/delay).
    pub delay: usize,
}

/// A link with [`Faults`] on its sending side. Its generator is a seeded xorshift64 (Marsaglia 2003): a fault
/// injector needs repeatable draws, not statistical quality, and the Pi build of the rig carries no `rand`.
#[derive(Debug)]
pub struct FaultyLink<L: Link> {
    inner: L,
    faults: Faults,
    state: u64,
    held: Ring,
}

impl<L: Link> FaultyLink<L> {
    /// Wraps `inner`.
    pub fn new(inner: L, faults: Faults, seed: u64) -> Self {
        Self { inner, faults, state: seed.max(1), held: Ring::new(faults.delay + 2) }
    }
    fn uniform(&mut self) -> f64 {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl<L: Link> Link for FaultyLink<L> {
    fn send(&mut self, now: Nanos, bytes: &[u8]) {
        if self.uniform() < self.faults.loss {
            return;
        }
        let n = bytes.len().min(MAX_DATAGRAM);
        let mut b = [0u8; MAX_DATAGRAM];
        b[..n].copy_from_slice(&bytes[..n]);
        if self.uniform() < self.faults.corrupt && n > 0 {
            let i = (self.uniform() * n as f64) as usize % n;
            b[i] ^= 0x5a;
        }
        let dup = self.uniform() < self.faults.duplicate;
        self.held.push(now, &b[..n]);
        if dup {
            self.held.push(now, &b[..n]);
        }
        while self.held.slots.len() > self.faults.delay {
            let m = self.held.pop_due(Nanos::MAX, &mut b[..]).expect("non-empty");
            self.inner.send(now, &b[..m]);
        }
    }
    fn recv(&mut self, now: Nanos, buf: &mut [u8]) -> Option<usize> {
        self.inner.recv(now, buf)
    }
    fn foreign(&self) -> u64 {
        self.inner.foreign()
    }
    fn next_delivery(&self) -> Option<Nanos> {
        self.inner.next_delivery()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_links_deliver_after_their_latency_in_order() {
        let (mut a, mut b) = mem_pair_with(8, 0);
        a.send(100, b"one");
        a.send(101, b"two");
        let mut buf = [0u8; 16];
        assert_eq!(b.next_delivery(), Some(108));
        assert_eq!(b.recv(107, &mut buf), None);
        assert_eq!(b.recv(108, &mut buf), Some(3));
        assert_eq!(&buf[..3], b"one");
        assert_eq!(b.recv(200, &mut buf), Some(3));
        assert_eq!(&buf[..3], b"two");
        assert_eq!(b.recv(200, &mut buf), None);
        // Bounded: a reader that never reads costs the writer nothing but counted drops.
        for i in 0..(MEM_CAPACITY as u64 + 10) {
            b.send(i, b"x");
        }
        assert_eq!(b.overflow(), 10);
    }
}
