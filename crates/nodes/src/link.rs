//! Links between nodes: a trait carrying packets at a time, an in-memory link with a latency for the simulator
//! and the tests, and a fault injector. A datagram link (the rig's UDP, `softsmart_rig::udp`) carries the wire
//! protocol's bytes: it encodes what it sends and decodes what it receives, with the CRC and the HMAC tag. A
//! memory link carries the packet itself, since nothing on the way can corrupt or forge it; bytes sent on it
//! (a test's garbage, a fault injector's corruption) arrive as bytes and are decoded and checked as on a wire.
//! Every buffer is allocated at most once: a link holds at most a fixed number of items in flight and counts what
//! it had to drop.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use softsmart_wire::{LEN_AUTH, Packet, Receiver, encode};

use crate::time::Nanos;

/// Largest datagram a memory link carries (bytes): an Ethernet MTU.
pub const MAX_DATAGRAM: usize = 1500;

/// A link to one peer.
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
    /// Sends a packet at `now`. A datagram link encodes it by the wire protocol, under `key`, in `buf`, and sends
    /// the bytes (this default); a memory link carries the packet as it is.
    fn send_packet(&mut self, now: Nanos, p: &Packet, key: Option<&[u8]>, buf: &mut [u8; LEN_AUTH]) {
        let n = encode(p, key, buf);
        self.send(now, &buf[..n]);
    }
    /// The next item delivered by `now`, through `rx`, which counts what it drops: `None` when there is none,
    /// `Some(None)` when `rx` dropped it.
    fn recv_packet(&mut self, now: Nanos, rx: &mut Receiver) -> Option<Option<Packet>> {
        let mut buf = [0u8; 256];
        let n = self.recv(now, &mut buf)?;
        Some(rx.accept(&buf[..n]))
    }
    /// [`Self::recv_packet`] with the time the item was delivered (ns): a memory link knows it; a datagram
    /// link does not, and gives `now` (this default), as if the item had arrived when it was read.
    fn recv_packet_at(&mut self, now: Nanos, rx: &mut Receiver) -> Option<(Nanos, Option<Packet>)> {
        self.recv_packet(now, rx).map(|p| (now, p))
    }
}

/// What a memory link holds in flight: a packet, or the bytes of a datagram.
#[derive(Debug)]
enum Item {
    Packet(Packet),
    Bytes(usize, Box<[u8; MAX_DATAGRAM]>),
}

/// A bounded FIFO of items with delivery times.
#[derive(Debug)]
struct Ring {
    slots: VecDeque<(Nanos, Item)>,
    capacity: usize,
    // Boxed: a buffer moves between the free list and the queue by pointer, not by a 1.5-KB copy. Allocated when
    // bytes are first sent, at most `capacity` of them: a link that carries only packets allocates none.
    #[allow(clippy::vec_box)]
    free: Vec<Box<[u8; MAX_DATAGRAM]>>,
    overflow: u64,
}

impl Ring {
    fn new(capacity: usize) -> Self {
        Self { slots: VecDeque::with_capacity(capacity), capacity, free: Vec::new(), overflow: 0 }
    }
    #[inline]
    fn push(&mut self, at: Nanos, item: Item) {
        if self.slots.len() == self.capacity {
            self.overflow += 1;
            if let Item::Bytes(_, b) = item {
                self.free.push(b);
            }
            return;
        }
        self.slots.push_back((at, item));
    }
    fn push_bytes(&mut self, at: Nanos, b: &[u8]) {
        let mut buf = self.free.pop().unwrap_or_else(|| Box::new([0u8; MAX_DATAGRAM]));
        let len = b.len().min(MAX_DATAGRAM);
        buf[..len].copy_from_slice(&b[..len]);
        self.push(at, Item::Bytes(len, buf));
    }
    fn pop_due(&mut self, now: Nanos) -> Option<Item> {
        self.pop_due_at(now).map(|s| s.1)
    }
    /// The next item due with its delivery time.
    #[inline(always)]
    fn pop_due_at(&mut self, now: Nanos) -> Option<(Nanos, Item)> {
        if self.slots.front()?.0 > now {
            return None;
        }
        self.slots.pop_front()
    }
    /// The next item due, as bytes: a packet is encoded without a key.
    fn pop_due_bytes(&mut self, now: Nanos, out: &mut [u8]) -> Option<usize> {
        match self.pop_due(now)? {
            Item::Bytes(len, b) => {
                let n = len.min(out.len());
                out[..n].copy_from_slice(&b[..n]);
                self.free.push(b);
                Some(n)
            }
            Item::Packet(p) => {
                let mut buf = [0u8; LEN_AUTH];
                let len = encode(&p, None, &mut buf);
                let n = len.min(out.len());
                out[..n].copy_from_slice(&buf[..n]);
                Some(n)
            }
        }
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

/// Items a memory link holds in flight per direction.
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
    /// Items dropped because the other end did not read and the queue was full.
    pub fn overflow(&self) -> u64 {
        self.tx.borrow_mut().overflow
    }
}

impl Link for MemLink {
    fn send(&mut self, now: Nanos, bytes: &[u8]) {
        self.tx.borrow_mut().push_bytes(now + self.latency, bytes);
    }
    fn recv(&mut self, now: Nanos, buf: &mut [u8]) -> Option<usize> {
        self.rx.borrow_mut().pop_due_bytes(now, buf)
    }
    fn next_delivery(&self) -> Option<Nanos> {
        self.rx.borrow_mut().slots.front().map(|s| s.0)
    }
    /// The packet itself, with no encoding: 30 % of a simulated trial went to encoding, the CRC and decoding.
    #[inline]
    fn send_packet(&mut self, now: Nanos, p: &Packet, _key: Option<&[u8]>, _buf: &mut [u8; LEN_AUTH]) {
        self.tx.borrow_mut().push(now + self.latency, Item::Packet(*p));
    }
    #[inline(always)]
    fn recv_packet(&mut self, now: Nanos, rx: &mut Receiver) -> Option<Option<Packet>> {
        self.recv_packet_at(now, rx).map(|p| p.1)
    }
    // Inlined into the nodes' drains: called, the prologue and the return of the packet by value were half its cost.
    #[inline(always)]
    fn recv_packet_at(&mut self, now: Nanos, rx: &mut Receiver) -> Option<(Nanos, Option<Packet>)> {
        let (at, item) = self.rx.borrow_mut().pop_due_at(now)?;
        Some((
            at,
            match item {
                Item::Packet(p) => rx.accept_packet(p),
                Item::Bytes(len, b) => {
                    let p = rx.accept(&b[..len]);
                    self.rx.borrow_mut().free.push(b);
                    p
                }
            },
        ))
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
        self.held.push_bytes(now, &b[..n]);
        if dup {
            self.held.push_bytes(now, &b[..n]);
        }
        while self.held.slots.len() > self.faults.delay {
            let m = self.held.pop_due_bytes(Nanos::MAX, &mut b[..]).expect("non-empty");
            self.inner.send(now, &b[..m]);
        }
    }
    fn recv(&mut self, now: Nanos, buf: &mut [u8]) -> Option<usize> {
        self.inner.recv(now, buf)
    }
    // Sends go through the bytes (the default `send_packet`), so that they can be corrupted; the faults are on the
    // sending side only, so receiving is the inner link's.
    fn recv_packet(&mut self, now: Nanos, rx: &mut Receiver) -> Option<Option<Packet>> {
        self.inner.recv_packet(now, rx)
    }
    fn recv_packet_at(&mut self, now: Nanos, rx: &mut Receiver) -> Option<(Nanos, Option<Packet>)> {
        self.inner.recv_packet_at(now, rx)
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

    #[test]
    fn memory_links_carry_packets_and_check_bytes_as_a_wire_would() {
        use softsmart_wire::{Kind, Message};
        let (mut a, mut b) = mem_pair_with(5, 0);
        let mut buf = [0u8; LEN_AUTH];
        let cmd = |seq| Packet { seq, t_ns: 1, msg: Message::Command { p: [0.1, 0.006, 0.006] } };
        // A packet arrives as it was sent, after the latency, whatever the key (nothing on the way can forge it).
        a.send_packet(10, &cmd(1), Some(b"key"), &mut buf);
        let mut rx = Receiver::new(Some(b"key".to_vec()), Kind::Command);
        assert_eq!(b.recv_packet(14, &mut rx), None);
        assert_eq!(b.recv_packet(15, &mut rx), Some(Some(cmd(1))));
        // Read late, a packet tells when it was delivered.
        a.send_packet(11, &cmd(2), None, &mut buf);
        assert_eq!(b.recv_packet_at(100, &mut rx), Some((16, Some(cmd(2)))));
        // Garbage bytes are decoded and dropped as malformed; a duplicate packet as stale.
        a.send(20, b"garbage");
        a.send_packet(20, &cmd(1), None, &mut buf);
        assert_eq!(b.recv_packet(30, &mut rx), Some(None));
        assert_eq!(b.recv_packet(30, &mut rx), Some(None));
        assert_eq!(b.recv_packet(30, &mut rx), None);
        assert_eq!((rx.drops.malformed, rx.drops.stale, rx.accepted), (1, 1, 2));
        // Encoded bytes sent as bytes are checked with the key: untagged ones are refused.
        let n = encode(&cmd(3), None, &mut buf);
        a.send(40, &buf[..n]);
        assert_eq!(b.recv_packet(50, &mut rx), Some(None));
        assert_eq!(rx.drops.unauthenticated, 1);
        // Through the byte interface a packet comes out encoded, without a key.
        a.send_packet(60, &cmd(4), None, &mut buf);
        let mut out = [0u8; 256];
        let n = b.recv(70, &mut out).unwrap();
        assert_eq!(softsmart_wire::decode(&out[..n], None), Ok(cmd(4)));
        // A link that carried only packets allocated no datagram buffer; one that carried bytes holds one.
        let (mut c, d) = mem_pair();
        c.send_packet(0, &cmd(1), None, &mut buf);
        assert!(d.rx.borrow().free.is_empty() && c.tx.borrow().free.is_empty());
        assert_eq!(b.rx.borrow().free.len(), 1);
    }
}
