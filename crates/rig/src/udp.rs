//! UDP links with a fixed peer: what the rig's processes talk over.

use std::net::{SocketAddr, UdpSocket};

use softsmart_nodes::{Link, Nanos};

/// UDP with a fixed peer; datagrams from any other address are dropped and counted.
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
    fn send(&mut self, _now: Nanos, bytes: &[u8]) {
        let _ = self.socket.send_to(bytes, self.peer);
    }
    fn recv(&mut self, _now: Nanos, buf: &mut [u8]) -> Option<usize> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use softsmart_nodes::{Node, PressureBackend, PressureNode, Safety};

    struct Still;
    impl PressureBackend for Still {
        fn set(&mut self, _: Nanos, _: [f64; 3]) {}
        fn read(&mut self, _: Nanos) -> [f64; 3] {
            [0.006; 3]
        }
    }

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
            if let Some(n) = link.recv(0, &mut buf) {
                got = Some(buf[..n].to_vec());
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert_eq!(got.as_deref(), Some(&b"from the peer"[..]));
        assert_eq!(link.foreign(), 1);
        stranger.send_to(b"again", me).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let mut node = PressureNode::new(Still, link, Safety::default(), 0, 10_000_000, None);
        node.tick(0);
        assert_eq!(node.drops().foreign, 2);
        assert_eq!(node.drops().total(), 2);
    }
}
