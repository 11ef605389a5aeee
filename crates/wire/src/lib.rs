//! The wire protocol between the controller, the pressure node and the virtual rig.
//!
//! Little-endian, fixed layout, version 1:
//!
//! | bytes | field |
//! |---|---|
//! | 0–3 | magic `SSRG` |
//! | 4 | version (1) |
//! | 5 | kind: 1 pose, 2 command, 3 pressure report |
//! | 6 | flags: bit 0 = an HMAC-SHA256 tag follows the CRC |
//! | 7 | reserved (0) |
//! | 8–15 | sequence number (u64, strictly increasing per sender) |
//! | 16–23 | sender time stamp (u64, ns of the sender's monotonic clock) |
//! | 24–55 | payload: four f64 (pose: θ rad, ψ rad, frame time s, 0; command: p1, p2, p3 MPa, 0; report: p1, p2, p3 MPa, status) |
//! | 56–59 | CRC-32 (IEEE) of bytes 0–55 |
//! | 60–91 | HMAC-SHA256 of bytes 0–59 under the shared key, when flag bit 0 is set |
//!
//! A receiver drops — and counts — anything malformed (length, magic, version, kind, CRC, non-finite payload),
//! unauthenticated (missing or wrong tag when a key is configured), duplicate or stale (sequence number not above
//! the last accepted), or from a peer other than the configured one. Nothing dropped is acted on.

use hmac::{KeyInit, Mac};

/// HMAC-SHA256 (RFC 2104) from the `hmac` and `sha2` crates.
type HmacSha256 = hmac::Hmac<sha2::Sha256>;

/// The HMAC-SHA256 tag of `data` under `key` (any key length is valid for HMAC).
pub fn tag(key: &[u8], data: &[u8]) -> [u8; 32] {
    let mut m = HmacSha256::new_from_slice(key).expect("HMAC takes a key of any length");
    m.update(data);
    m.finalize().into_bytes().into()
}

/// Whether `tag` is the HMAC-SHA256 of `data` under `key`, compared in constant time (`Mac::verify_slice`).
pub fn verify(key: &[u8], data: &[u8], tag: &[u8]) -> bool {
    let mut m = HmacSha256::new_from_slice(key).expect("HMAC takes a key of any length");
    m.update(data);
    m.verify_slice(tag).is_ok()
}

/// Protocol version.
pub const VERSION: u8 = 1;
/// Bytes without and with the tag.
pub const LEN: usize = 60;
/// Bytes with the HMAC tag.
pub const LEN_AUTH: usize = 92;
const MAGIC: &[u8; 4] = b"SSRG";

/// A message's content.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// A motion-capture pose: θ (rad), ψ (rad), frame time (s).
    Pose {
        /// θ (rad).
        theta: f64,
        /// ψ (rad).
        psi: f64,
        /// Exposure time of the frame on the sender's clock (s).
        frame_time: f64,
    },
    /// Pressure set points (MPa).
    Command {
        /// p1, p2, p3 (MPa).
        p: [f64; 3],
    },
    /// Measured pressures (MPa) and the node's status bits.
    Report {
        /// p1, p2, p3 (MPa).
        p: [f64; 3],
        /// Status bits ([`status`]).
        status: u32,
    },
}

/// The kind byte of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Kind {
    /// A motion-capture pose.
    Pose = 1,
    /// Pressure set points.
    Command = 2,
    /// Measured pressures.
    Report = 3,
}

impl Message {
    /// Its kind.
    #[inline]
    pub fn kind(&self) -> Kind {
        match self {
            Message::Pose { .. } => Kind::Pose,
            Message::Command { .. } => Kind::Command,
            Message::Report { .. } => Kind::Report,
        }
    }
}

/// Status bits of a pressure report.
pub mod status {
    /// The node is venting because no valid command arrived for the timeout.
    pub const VENT_TIMEOUT: u32 = 1;
    /// The node is venting because a pressure reading was invalid.
    pub const VENT_BAD_READING: u32 = 2;
    /// A command above p_max was clamped.
    pub const CLAMPED: u32 = 4;
}

/// A decoded packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// Sequence number.
    pub seq: u64,
    /// Sender time stamp (ns).
    pub t_ns: u64,
    /// Content.
    pub msg: Message,
}

/// Why a packet was dropped.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Wrong length.
    #[error("packet of {0} bytes: expected 60 or 92")]
    Length(usize),
    /// Not our magic number.
    #[error("bad magic")]
    Magic,
    /// Another protocol version.
    #[error("protocol version {0}: expected 1")]
    Version(u8),
    /// Unknown kind.
    #[error("unknown kind {0}")]
    Kind(u8),
    /// CRC mismatch.
    #[error("CRC mismatch")]
    Crc,
    /// A payload value is NaN or infinite.
    #[error("non-finite payload")]
    NonFinite,
    /// A key is configured and the packet carries no tag, or a wrong one.
    #[error("not authenticated")]
    Unauthenticated,
}

/// Why a shared key was refused.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeyError {
    /// Too short or odd.
    #[error("{digits} hex digits: expected an even number of them, at least 16 (8 bytes)")]
    Length {
        /// Digits given.
        digits: usize,
    },
    /// A character that is not a hex digit (the `hex` crate's message; not a `source`, which an error chain would
    /// print again).
    #[error("{0}")]
    NotHex(hex::FromHexError),
}

/// A shared HMAC key from hex digits (`hex` crate): an even number, at least 16.
pub fn key_from_hex(h: &str) -> Result<Vec<u8>, KeyError> {
    if !h.len().is_multiple_of(2) || h.len() < 16 {
        return Err(KeyError::Length { digits: h.chars().count() });
    }
    hex::decode(h).map_err(KeyError::NotHex)
}

/// CRC-32 (IEEE 802.3) from `crc32fast`.
pub fn crc32(data: &[u8]) -> u32 {
    crc32fast::hash(data)
}

/// Encodes a packet into `buf`, returning the length used (60, or 92 with a key).
pub fn encode(p: &Packet, key: Option<&[u8]>, buf: &mut [u8; LEN_AUTH]) -> usize {
    buf.fill(0);
    buf[0..4].copy_from_slice(MAGIC);
    buf[4] = VERSION;
    let (kind, vals): (u8, [f64; 4]) = match p.msg {
        Message::Pose { theta, psi, frame_time } => (1, [theta, psi, frame_time, 0.0]),
        Message::Command { p } => (2, [p[0], p[1], p[2], 0.0]),
        Message::Report { p, status } => (3, [p[0], p[1], p[2], status as f64]),
    };
    buf[5] = kind;
    buf[6] = u8::from(key.is_some());
    buf[8..16].copy_from_slice(&p.seq.to_le_bytes());
    buf[16..24].copy_from_slice(&p.t_ns.to_le_bytes());
    for (i, v) in vals.iter().enumerate() {
        buf[24 + 8 * i..32 + 8 * i].copy_from_slice(&v.to_le_bytes());
    }
    let crc = crc32(&buf[..56]);
    buf[56..60].copy_from_slice(&crc.to_le_bytes());
    match key {
        Some(k) => {
            let t = tag(k, &buf[..60]);
            buf[60..92].copy_from_slice(&t);
            LEN_AUTH
        }
        None => LEN,
    }
}

/// Decodes and checks a packet. With `key`, an untagged or wrongly tagged packet is refused.
pub fn decode(b: &[u8], key: Option<&[u8]>) -> Result<Packet, WireError> {
    if b.len() != LEN && b.len() != LEN_AUTH {
        return Err(WireError::Length(b.len()));
    }
    if &b[0..4] != MAGIC {
        return Err(WireError::Magic);
    }
    if b[4] != VERSION {
        return Err(WireError::Version(b[4]));
    }
    let crc = u32::from_le_bytes([b[56], b[57], b[58], b[59]]);
    if crc != crc32(&b[..56]) {
        return Err(WireError::Crc);
    }
    let tagged = b[6] & 1 == 1 && b.len() == LEN_AUTH;
    if let Some(k) = key
        && (!tagged || !verify(k, &b[..60], &b[60..92]))
    {
        return Err(WireError::Unauthenticated);
    }
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    let f = |i: usize| f64::from_le_bytes(b[24 + 8 * i..32 + 8 * i].try_into().expect("8 bytes"));
    let vals = [f(0), f(1), f(2), f(3)];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(WireError::NonFinite);
    }
    let msg = match b[5] {
        1 => Message::Pose { theta: vals[0], psi: vals[1], frame_time: vals[2] },
        2 => Message::Command { p: [vals[0], vals[1], vals[2]] },
        3 => Message::Report { p: [vals[0], vals[1], vals[2]], status: vals[3] as u32 },
        k => return Err(WireError::Kind(k)),
    };
    Ok(Packet { seq: u64_at(8), t_ns: u64_at(16), msg })
}

/// Counters of what a receiver dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct DropCounts {
    /// Malformed (length, magic, version, kind, CRC, non-finite).
    pub malformed: u64,
    /// Missing or wrong HMAC tag.
    pub unauthenticated: u64,
    /// Sequence number not above the last accepted (duplicates, reordered, stale).
    pub stale: u64,
    /// From an address other than the configured peer (counted by the link, [`Receiver::set_foreign`]).
    pub foreign: u64,
    /// Well-formed and authentic, but of a kind this receiver does not take.
    pub unexpected: u64,
}

impl std::ops::Add for DropCounts {
    type Output = DropCounts;
    /// Counts of two receivers together.
    fn add(self, o: DropCounts) -> DropCounts {
        DropCounts {
            malformed: self.malformed + o.malformed,
            unauthenticated: self.unauthenticated + o.unauthenticated,
            stale: self.stale + o.stale,
            foreign: self.foreign + o.foreign,
            unexpected: self.unexpected + o.unexpected,
        }
    }
}

impl DropCounts {
    /// All drops.
    pub fn total(&self) -> u64 {
        self.malformed + self.unauthenticated + self.stale + self.foreign + self.unexpected
    }
}

/// Per-peer acceptance: decode, authenticate, take only the expected kind, and keep only increasing sequence
/// numbers.
#[derive(Debug, Clone)]
pub struct Receiver {
    key: Option<Vec<u8>>,
    kind: Kind,
    last_seq: Option<u64>,
    /// What was dropped.
    pub drops: DropCounts,
    /// What was accepted.
    pub accepted: u64,
}

impl Receiver {
    /// Taking messages of `kind`, with an optional shared key.
    pub fn new(key: Option<Vec<u8>>, kind: Kind) -> Self {
        Self { key, kind, last_seq: None, drops: DropCounts::default(), accepted: 0 }
    }

    /// Records the link's count of datagrams from other addresses (the link drops them before decoding).
    pub fn set_foreign(&mut self, n: u64) {
        self.drops.foreign = n;
    }

    /// Accepts a datagram, or counts why not. A message of another kind does not advance the sequence number.
    pub fn accept(&mut self, bytes: &[u8]) -> Option<Packet> {
        match decode(bytes, self.key.as_deref()) {
            Err(WireError::Unauthenticated) => {
                self.drops.unauthenticated += 1;
                None
            }
            Err(_) => {
                self.drops.malformed += 1;
                None
            }
            Ok(p) => self.admit(p),
        }
    }

    /// Accepts a packet that never left the process (a link in memory carries packets, not bytes): there is no
    /// CRC or tag to check, since nothing can corrupt or forge it on the way, but everything else is as in
    /// [`Self::accept`]: a non-finite payload is malformed, another kind unexpected, an old sequence number stale.
    #[inline]
    pub fn accept_packet(&mut self, p: Packet) -> Option<Packet> {
        let finite = match p.msg {
            Message::Pose { theta, psi, frame_time } => [theta, psi, frame_time].iter().all(|v| v.is_finite()),
            Message::Command { p } | Message::Report { p, .. } => p.iter().all(|v| v.is_finite()),
        };
        if !finite {
            self.drops.malformed += 1;
            return None;
        }
        self.admit(p)
    }

    #[inline]
    fn admit(&mut self, p: Packet) -> Option<Packet> {
        if p.msg.kind() != self.kind {
            self.drops.unexpected += 1;
            None
        } else if self.last_seq.is_some_and(|l| p.seq <= l) {
            self.drops.stale += 1;
            None
        } else {
            self.last_seq = Some(p.seq);
            self.accepted += 1;
            Some(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_and_without_key() {
        let mut buf = [0u8; LEN_AUTH];
        for key in [None, Some(&b"secret"[..])] {
            for msg in [
                Message::Pose { theta: -0.3, psi: 5.3, frame_time: 1.25 },
                Message::Command { p: [0.1, 0.006, 0.006] },
                Message::Report { p: [0.09, 0.006, 0.007], status: status::CLAMPED },
            ] {
                let p = Packet { seq: 42, t_ns: 123_456_789, msg };
                let n = encode(&p, key, &mut buf);
                assert_eq!(decode(&buf[..n], key), Ok(p));
            }
        }
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926, "the IEEE check value");
    }

    /// RFC 4231 test cases 1 and 2 (HMAC-SHA256), through `tag` and the constant-time `verify`.
    #[test]
    fn hmac_matches_rfc_4231() {
        let cases: [(&[u8], &[u8], &str); 2] = [
            (&[0x0b; 20], b"Hi There", "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7"),
            (
                b"Jefe",
                b"what do ya want for nothing?",
                "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843",
            ),
        ];
        for (key, data, want) in cases {
            let want = hex::decode(want).unwrap();
            assert_eq!(tag(key, data).to_vec(), want);
            assert!(verify(key, data, &want));
            let mut bad = want.clone();
            bad[31] ^= 1;
            assert!(!verify(key, data, &bad));
            assert!(!verify(key, data, &want[..31]), "a truncated tag is refused");
        }
    }

    #[test]
    fn corrupted_unauthenticated_and_stale_packets_are_dropped() {
        let mut buf = [0u8; LEN_AUTH];
        let key = b"k".to_vec();
        let p = Packet { seq: 7, t_ns: 1, msg: Message::Command { p: [0.2, 0.006, 0.006] } };
        let n = encode(&p, Some(&key), &mut buf);
        let mut rx = Receiver::new(Some(key.clone()), Kind::Command);
        assert!(rx.accept(&buf[..n]).is_some());
        assert!(rx.accept(&buf[..n]).is_none(), "duplicate");
        assert_eq!(rx.drops.stale, 1);
        let mut bad = buf;
        bad[30] ^= 1;
        assert!(rx.accept(&bad[..n]).is_none());
        assert_eq!(rx.drops.malformed, 1);
        // A forged packet with a valid CRC but no key: unauthenticated.
        let m = encode(&Packet { seq: 99, ..p }, None, &mut buf);
        assert!(rx.accept(&buf[..m]).is_none());
        assert_eq!(rx.drops.unauthenticated, 1);
        let m = encode(&Packet { seq: 100, ..p }, Some(b"wrong"), &mut buf);
        assert!(rx.accept(&buf[..m]).is_none());
        assert_eq!(rx.drops.unauthenticated, 2);
        assert_eq!(decode(&buf[..10], None), Err(WireError::Length(10)));
        // A report sent to a command receiver: authentic, but not what it takes.
        let r = Packet { seq: 200, t_ns: 1, msg: Message::Report { p: [0.1; 3], status: 0 } };
        let m = encode(&r, Some(&key), &mut buf);
        assert!(rx.accept(&buf[..m]).is_none());
        assert_eq!(rx.drops.unexpected, 1);
        // ... and it did not advance the sequence number: command 101 is still taken.
        let m = encode(&Packet { seq: 101, ..p }, Some(&key), &mut buf);
        assert!(rx.accept(&buf[..m]).is_some());
        assert_eq!(rx.drops.total(), 5);
        // A packet handed over in memory passes the same checks, but for the CRC and the tag.
        assert!(rx.accept_packet(Packet { seq: 102, ..p }).is_some());
        assert!(rx.accept_packet(Packet { seq: 102, ..p }).is_none(), "duplicate");
        assert!(rx.accept_packet(r).is_none(), "another kind");
        let nan = Packet { seq: 103, t_ns: 1, msg: Message::Command { p: [f64::NAN, 0.006, 0.006] } };
        assert!(rx.accept_packet(nan).is_none(), "non-finite");
        assert_eq!((rx.drops.stale, rx.drops.unexpected, rx.drops.malformed), (2, 2, 2));
        assert!(rx.accept_packet(Packet { seq: 104, ..p }).is_some(), "the bad ones did not advance the sequence");
    }
}
