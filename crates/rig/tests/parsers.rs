//! Arbitrary bytes into every parser: no panic, and nothing accepted that does not re-encode identically.

use proptest::prelude::*;
use softsmart_rig::wire::{LEN_AUTH, Receiver, decode, encode};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(5000))]
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200), keyed: bool) {
        let key: Option<&[u8]> = if keyed { Some(b"0123456789abcdef") } else { None };
        if let Ok(p) = decode(&bytes, key) {
            let mut buf = [0u8; LEN_AUTH];
            let n = encode(&p, key, &mut buf);
            // Whatever decodes is a well-formed packet: its canonical encoding decodes to the same packet.
            prop_assert_eq!(decode(&buf[..n], key), Ok(p));
        }
        // The NatNet input: garbage gives an error or no pose, never a panic.
        let natnet = softsmart_nodes::natnet_input::NatNetPoses::new(4, 1, 1, 2).unwrap();
        let _ = natnet.pose(&bytes);
        let mut rx = Receiver::new(key.map(|k| k.to_vec()), softsmart_rig::wire::Kind::Pose);
        let _ = rx.accept(&bytes);
        prop_assert_eq!(rx.accepted + rx.drops.total(), 1);
    }

    #[test]
    fn single_bit_flips_are_always_caught(seq: u64, theta in -3.0f64..3.0, bit in 0usize..(60 * 8)) {
        let mut buf = [0u8; LEN_AUTH];
        let p = softsmart_rig::wire::Packet { seq, t_ns: 5, msg: softsmart_rig::wire::Message::Pose { theta, psi: 5.3, frame_time: 1.0 } };
        let n = encode(&p, None, &mut buf);
        buf[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(decode(&buf[..n], None).is_err());
    }
}
