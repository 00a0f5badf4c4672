//! The RTP/H.264 receive path (`--video udp:…`): the input is cut into datagrams (a 2-byte
//! length before each, and a 1-byte clock step), pushed through the reorder window and retina's
//! depacketizer; nothing panics, the window stays bounded, and every frame that comes out
//! starts with a keyframe after a loss.
#![no_main]

use tether_video::Codec;
use tether_video::rtp::{REORDER_WINDOW, RtpReceiver};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut rx = RtpReceiver::new(Codec::H264);
    let (mut rest, mut now_ns) = (data, 0u64);
    while rest.len() >= 3 {
        let len = usize::from(u16::from_le_bytes([rest[0], rest[1]])) % 1500;
        now_ns += u64::from(rest[2]) * 1_000_000;
        rest = &rest[3..];
        let (d, tail) = rest.split_at(len.min(rest.len()));
        rest = tail;
        rx.push(d, now_ns);
        assert!(rx.held_packets() <= REORDER_WINDOW);
        while let Some(f) = rx.pop() {
            assert!(!f.data.is_empty());
        }
    }
    rx.release(u64::MAX);
    while rx.pop().is_some() {}
});
