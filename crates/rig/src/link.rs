//! Datagram links: UDP on loopback, an in-memory pair for tests, and a fault injector.

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};

/// A datagram link to one peer.
pub trait Link {
    /// Sends one datagram (best effort).
    fn send(&mut self, bytes: &[u8]);
    /// Receives one datagram if any is waiting (never blocks). Datagrams from other peers are dropped and
    /// counted in `foreign`.
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize>;
    /// Datagrams from addresses other than the peer.
    fn foreign(&self) -> u64 {
        0
    }
}

/// UDP with a fixed peer.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    peer: SocketAddr,
    foreign: u64,
}

impl UdpLink {
    /// Binds `local` and talks to `peer` only.
    pub fn new(local: SocketAddr, peer: SocketAddr) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        socket.set_nonblocking(true)?;
        Ok(Self { socket, peer, foreign: 0 })
    }

    /// The bound local address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

impl Link for UdpLink {
    fn send(&mut self, bytes: &[u8]) {
        let _ = self.socket.send_to(bytes, self.peer);
    }
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        loop {
            match self.socket.recv_from(buf) {
                Ok((n, from)) if from == self.peer => return Some(n),
                Ok(_) => self.foreign += 1,
                Err(_) => return None,
            }
        }
    }
    fn foreign(&self) -> u64 {
        self.foreign
    }
}

type Queue = Arc<Mutex<VecDeque<Vec<u8>>>>;

/// One end of an in-memory link.
#[derive(Debug, Clone)]
pub struct MemLink {
    tx: Queue,
    rx: Queue,
}

/// Two connected in-memory ends.
pub fn mem_pair() -> (MemLink, MemLink) {
    let (a, b): (Queue, Queue) = (Arc::default(), Arc::default());
    (MemLink { tx: a.clone(), rx: b.clone() }, MemLink { tx: b, rx: a })
}

impl Link for MemLink {
    fn send(&mut self, bytes: &[u8]) {
        self.tx.lock().expect("queue").push_back(bytes.to_vec());
    }
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        let m = self.rx.lock().expect("queue").pop_front()?;
        let n = m.len().min(buf.len());
        buf[..n].copy_from_slice(&m[..n]);
        Some(n)
    }
}

/// Faults applied to what a link sends: loss, duplication, corruption, delay (in sends), with a seeded
/// xorshift generator so a test run repeats exactly.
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

/// A link with [`Faults`] on its sending side.
#[derive(Debug)]
pub struct FaultyLink<L: Link> {
    inner: L,
    faults: Faults,
    state: u64,
    held: VecDeque<Vec<u8>>,
}

impl<L: Link> FaultyLink<L> {
    /// Wraps `inner`.
    pub fn new(inner: L, faults: Faults, seed: u64) -> Self {
        Self { inner, faults, state: seed.max(1), held: VecDeque::new() }
    }
    fn uniform(&mut self) -> f64 {
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        (self.state >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl<L: Link> Link for FaultyLink<L> {
    fn send(&mut self, bytes: &[u8]) {
        if self.uniform() < self.faults.loss {
            return;
        }
        let mut b = bytes.to_vec();
        if self.uniform() < self.faults.corrupt && !b.is_empty() {
            let i = (self.uniform() * b.len() as f64) as usize % b.len();
            b[i] ^= 0x5a;
        }
        let dup = self.uniform() < self.faults.duplicate;
        self.held.push_back(b.clone());
        if dup {
            self.held.push_back(b);
        }
        while self.held.len() > self.faults.delay {
            let m = self.held.pop_front().expect("non-empty");
            self.inner.send(&m);
        }
    }
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        self.inner.recv(buf)
    }
    fn foreign(&self) -> u64 {
        self.inner.foreign()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nodes::{PressureNode, Safety, VirtualBackend};

    /// A datagram from a third address is dropped by the link and shows in the node's `foreign` count; the
    /// peer's datagram behind it still arrives.
    #[test]
    fn datagrams_from_other_addresses_are_dropped_and_counted() {
        let lo = |p| SocketAddr::from(([127, 0, 0, 1], p));
        let peer = UdpSocket::bind(lo(0)).unwrap();
        let stranger = UdpSocket::bind(lo(0)).unwrap();
        let mut link = UdpLink::new(lo(0), peer.local_addr().unwrap()).unwrap();
        let me = link.local_addr().unwrap();
        stranger.send_to(b"not from the peer", me).unwrap();
        peer.send_to(b"from the peer", me).unwrap();
        let mut buf = [0u8; 64];
        let mut got = None;
        for _ in 0..1000 {
            if let Some(n) = link.recv(&mut buf) {
                got = Some(buf[..n].to_vec());
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert_eq!(got.as_deref(), Some(&b"from the peer"[..]));
        assert_eq!(link.foreign(), 1);
        // Through a node: its receiver reports the link's count.
        stranger.send_to(b"again", me).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let (rig, _) = mem_pair();
        let mut node = PressureNode::new(VirtualBackend::new(rig, None), Safety::default(), None);
        node.tick(0.0, &mut link);
        assert_eq!(node.drops().foreign, 2);
        assert_eq!(node.drops().total(), 2);
    }
}
