use super::*;
use crate::annexb::{self, Codec};
use crate::testing::stream;
use proptest::prelude::*;

fn slices(au: &[u8]) -> Vec<Vec<u8>> {
    annexb::nal_units(au)
        .filter(|n| {
            Codec::H264
                .nal_type(n)
                .is_some_and(|t| Codec::H264.is_slice(t))
        })
        .map(<[u8]>::to_vec)
        .collect()
}

/// Every frame's packets, 3000 ticks (30 fps) apart.
fn packets(frames: &[crate::encoder::EncodedFrame], mtu: usize, ssrc: u32) -> Vec<Vec<Vec<u8>>> {
    let mut p = Packetizer::new(ssrc).with_mtu(mtu);
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| p.packetize(&f.data, 1000 + 3000 * i as u32))
        .collect()
}

fn receive(
    rx: &mut RtpReceiver,
    datagrams: impl IntoIterator<Item = Vec<u8>>,
) -> Vec<ReceivedFrame> {
    let mut out = Vec::new();
    let mut t = 0;
    for d in datagrams {
        t += 1_000_000;
        rx.push(&d, t);
        while let Some(f) = rx.pop() {
            out.push(f);
        }
    }
    // The stream's end: whatever waits behind a gap is released.
    rx.release(u64::MAX);
    while let Some(f) = rx.pop() {
        out.push(f);
    }
    out
}

#[test]
fn fu_a_fragments_and_single_nals_come_back_as_the_frames_sent() {
    let frames = stream(25);
    let pk = packets(&frames, 300, 0x1234_5678);
    assert!(
        pk[0].len() > 5,
        "the keyframe is fragmented: {} packets",
        pk[0].len()
    );
    let mut rx = RtpReceiver::new(Codec::H264);
    let got = receive(&mut rx, pk.into_iter().flatten());
    // The last frame waits for the next one's timestamp or its marker: all 25 arrive.
    assert_eq!(got.len(), 25, "{:?}", rx.stats());
    for (i, (g, f)) in got.iter().zip(&frames).enumerate() {
        assert_eq!(slices(&g.data), slices(&f.data), "frame {i}");
        assert_eq!(g.keyframe, f.keyframe, "frame {i}");
        assert_eq!(g.rtp_timestamp, 1000 + 3000 * i as i64);
    }
    // Keyframes carry their SPS (the size is readable from the sample alone).
    assert_eq!(annexb::h264_dimensions(&got[10].data), Some((320, 240)));
    let s = rx.stats();
    assert_eq!(
        (s.lost_packets, s.dropped_frames, s.depacketize_errors),
        (0, 0, 0)
    );
}

#[test]
fn packets_swapped_in_flight_are_put_back_in_order() {
    let frames = stream(12);
    let mut flat: Vec<Vec<u8>> = packets(&frames, 300, 7).into_iter().flatten().collect();
    let n = flat.len();
    for k in (1..n - 1).step_by(7) {
        flat.swap(k, k + 1);
    }
    let mut rx = RtpReceiver::new(Codec::H264);
    let got = receive(&mut rx, flat);
    assert_eq!(got.len(), 12);
    for (g, f) in got.iter().zip(&frames) {
        assert_eq!(slices(&g.data), slices(&f.data));
    }
    let s = rx.stats();
    assert_eq!(s.reordered as usize, (1..n - 1).step_by(7).count());
    assert_eq!(s.lost_packets, 0);
}

#[test]
fn every_50th_packet_lost_drops_the_broken_frames_and_resumes_at_the_next_keyframe() {
    let frames = stream(60);
    let pk = packets(&frames, 1200, 9);
    // Which frame each packet belongs to, and which packets are dropped.
    let mut flat = Vec::new();
    for (i, f) in pk.iter().enumerate() {
        for p in f {
            flat.push((i, p.clone()));
        }
    }
    let lost_frames: std::collections::BTreeSet<usize> = flat
        .iter()
        .enumerate()
        .filter(|(k, _)| k % 50 == 49)
        .map(|(_, (i, _))| *i)
        .collect();
    let sent = flat.len();
    let kept: Vec<Vec<u8>> = flat
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 50 != 49)
        .map(|(_, (_, p))| p)
        .collect();
    let mut rx = RtpReceiver::new(Codec::H264);
    let got = receive(&mut rx, kept);
    let s = rx.stats();
    assert_eq!(s.lost_packets as usize, sent / 50, "{s:?}");
    // What is delivered decodes: after each loss the next frame delivered is a keyframe, and
    // no frame with a lost packet is delivered.
    let by_ts: Vec<usize> = got
        .iter()
        .map(|g| ((g.rtp_timestamp - 1000) / 3000) as usize)
        .collect();
    for l in &lost_frames {
        assert!(
            !by_ts.contains(l),
            "frame {l} lost a packet but was delivered"
        );
        let next = by_ts.iter().find(|&&i| i > *l);
        if let Some(&i) = next {
            assert!(
                frames[i].keyframe,
                "after the loss in frame {l} the next delivered is {i}"
            );
        }
    }
    // Everything that was not broken (or behind a break until the keyframe) arrives.
    assert_eq!(got.len() as u64 + s.dropped_frames, 60, "{s:?}");
    assert!(s.dropped_frames as usize >= lost_frames.len());
    for g in &got {
        let i = ((g.rtp_timestamp - 1000) / 3000) as usize;
        assert_eq!(slices(&g.data), slices(&frames[i].data), "frame {i}");
    }
}

#[test]
fn sequence_numbers_and_timestamps_wrap() {
    let frames = stream(12);
    // An SSRC whose low 16 bits start the sequence 3 below the wrap.
    let mut p = Packetizer::new(0xabcd_fffc).with_mtu(300);
    let flat: Vec<Vec<u8>> = frames
        .iter()
        .enumerate()
        .flat_map(|(i, f)| p.packetize(&f.data, (u32::MAX - 6000).wrapping_add(3000 * i as u32)))
        .collect();
    let mut rx = RtpReceiver::new(Codec::H264);
    let got = receive(&mut rx, flat);
    assert_eq!(got.len(), 12, "{:?}", rx.stats());
    let ts: Vec<i64> = got.iter().map(|g| g.rtp_timestamp).collect();
    assert!(ts.windows(2).all(|w| w[1] - w[0] == 3000), "{ts:?}");
}

#[test]
fn other_payload_types_and_non_rtp_are_ignored() {
    let mut rx = RtpReceiver::new(Codec::H264);
    rx.push(b"hello", 1);
    rx.push(&[0x80, 0x00, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0x65], 2); // PT 0 (PCMU)
    assert_eq!(rx.stats().ignored, 2);
    assert!(rx.pop().is_none());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
    #[test]
    fn any_datagrams_never_panic_and_memory_stays_bounded(
        ds in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..200), 0..200)
    ) {
        let mut rx = RtpReceiver::new(Codec::H264);
        for (k, mut d) in ds.into_iter().enumerate() {
            if d.len() >= 2 { d[0] = 0x80 | (d[0] & 0x3f); d[1] = 96 | (d[1] & 0x80); }
            rx.push(&d, k as u64 * 1000);
            prop_assert!(rx.held.len() <= REORDER_WINDOW);
            while rx.pop().is_some() {}
        }
    }
}
