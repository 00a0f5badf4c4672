//! H.264/H.265 over RTP (RFC 3550, RFC 6184, RFC 7798): the receiver behind `--video udp:PORT`
//! and the sender behind `tether sim --camera udp:HOST:PORT`.
//!
//! Receiving: datagrams are parsed and put back in sequence order by a small reorder window
//! (written here: RTP over UDP arrives out of order on Wi-Fi and tethers' switches, and
//! retina's client only counts reordering as loss), then depacketised by retina's depacketizer
//! (single NAL, STAP-A, FU-A; through `retina::testutil::DepacketizeBuf`, the entry retina keeps
//! for its fuzzers and benchmarks — the exact version pin keeps it stable),
//! which assembles Annex B access units with the parameter sets before each keyframe. A packet
//! given up on is loss: the frame it belonged to is dropped and counted, and so is every frame
//! after it until the next keyframe, so what reaches Rerun always decodes.
//!
//! Sending: [`Packetizer`] splits an access unit into single-NAL packets and FU-A fragments
//! (RFC 6184 5.6, 5.8) of at most [`MTU_PAYLOAD`] bytes, marker on the last, payload type 96,
//! 90 kHz clock — as GStreamer's `rtph264pay` and mavlink-camera-manager's BlueROV preset do.
//! retina has no packetizer, and the `rtp` crate pulls webrtc's stack: it is a few lines here.

use std::collections::BTreeMap;
use std::num::NonZeroU32;

use retina::codec::{CodecItem, Depacketizer, FrameFormat};
use retina::rtp::PacketMeta;
use retina::testutil::DepacketizeBuf;

use crate::annexb::{self, Codec};

/// RTP's video clock, Hz.
pub const CLOCK_HZ: u32 = 90_000;
/// The dynamic payload type BlueOS and GStreamer use for H.264.
pub const PAYLOAD_TYPE: u8 = 96;
/// Payload bytes per packet sent (1400: under a 1500-byte Ethernet MTU with IP/UDP/RTP headers).
pub const MTU_PAYLOAD: usize = 1400;
/// Packets held while waiting for a missing one before it is declared lost.
pub const REORDER_WINDOW: usize = 32;
/// How long a gap may stay open before the packets behind it are released, ns.
pub const REORDER_WAIT_NS: u64 = 40_000_000;
/// The largest access unit accepted, bytes (a 4K keyframe at high quality is ~1 MB).
pub const MAX_ACCESS_UNIT: usize = 8 << 20;

/// What the receiver counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct RtpStats {
    /// Datagrams received.
    pub packets: u64,
    /// Datagrams that were not RTP, or not the stream's payload type / source.
    pub ignored: u64,
    /// Packets never received (sequence gaps given up on).
    pub lost_packets: u64,
    /// Packets that arrived out of order and were put back in place.
    pub reordered: u64,
    /// Packets that arrived after their place was given up on (or twice).
    pub late: u64,
    /// Access units delivered.
    pub frames: u64,
    /// Pictures sent (distinct RTP timestamps seen) that were not delivered: a packet of
    /// theirs (or of a frame they depend on) was lost, the depacketizer refused them, or the
    /// reader fell behind.
    pub dropped_frames: u64,
    /// Times the depacketizer refused a packet (malformed payload).
    pub depacketize_errors: u64,
}

/// An access unit out of the receiver.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReceivedFrame {
    /// Annex B, with SPS/PPS before a keyframe.
    pub data: Vec<u8>,
    /// A random-access picture.
    pub keyframe: bool,
    /// The RTP timestamp, extended past its 32-bit wrap, in 90 kHz ticks.
    pub rtp_timestamp: i64,
}

struct Held {
    sequence_number: u16,
    ssrc: u32,
    mark: bool,
    timestamp: u32,
    payload: Vec<u8>,
    arrived_ns: u64,
}

/// The RTP receiver of one stream (pure: datagrams and their arrival times in, frames out).
pub struct RtpReceiver {
    codec: Codec,
    depacketizer: Depacketizer,
    /// retina's packet buffer the depacketizer reads from.
    buf: DepacketizeBuf,
    ssrc: Option<u32>,
    last_packet_ns: u64,
    /// The extended sequence number expected next.
    next: Option<i64>,
    held: BTreeMap<i64, Held>,
    /// Packets given up on since the last packet delivered (carried into that packet's `loss`).
    pending_loss: u16,
    last_ts: Option<(u32, i64)>,
    /// After a loss: frames are dropped until a keyframe.
    need_keyframe: bool,
    /// Distinct RTP timestamps among the packets delivered to the depacketizer.
    pictures: u64,
    /// The newest picture's timestamp that came out of the depacketizer (delivered or not).
    closed_ts: Option<i64>,
    out: std::collections::VecDeque<ReceivedFrame>,
    stats: RtpStats,
}

impl std::fmt::Debug for RtpReceiver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RtpReceiver")
            .field("codec", &self.codec)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// An RTP packet's fields (RFC 3550 5.1).
struct Parsed<'a> {
    payload_type: u8,
    mark: bool,
    seq: u16,
    timestamp: u32,
    ssrc: u32,
    payload: &'a [u8],
}

/// A datagram's RTP fields, or None when it is not RTP version 2.
fn parse(d: &[u8]) -> Option<Parsed<'_>> {
    if d.len() < 12 || d[0] >> 6 != 2 {
        return None;
    }
    let cc = usize::from(d[0] & 0x0f);
    let mut off = 12 + 4 * cc;
    if d[0] & 0x10 != 0 {
        let ext = d.get(off + 2..off + 4)?;
        off += 4 + 4 * usize::from(u16::from_be_bytes([ext[0], ext[1]]));
    }
    let mut end = d.len();
    if d[0] & 0x20 != 0 {
        end = end.checked_sub(usize::from(*d.last()?))?;
    }
    let payload = d.get(off..end)?;
    Some(Parsed {
        payload_type: d[1] & 0x7f,
        mark: d[1] & 0x80 != 0,
        seq: u16::from_be_bytes([d[2], d[3]]),
        timestamp: u32::from_be_bytes([d[4], d[5], d[6], d[7]]),
        ssrc: u32::from_be_bytes([d[8], d[9], d[10], d[11]]),
        payload,
    })
}

/// `seq` extended to 64 bits next to `reference` (the nearest value with those low 16 bits).
fn extend(seq: u16, reference: i64) -> i64 {
    let base = reference & !0xffff;
    let c = base | i64::from(seq);
    [c - 0x10000, c, c + 0x10000]
        .into_iter()
        .min_by_key(|v| (v - reference).abs())
        .unwrap_or(c)
}

impl RtpReceiver {
    /// A receiver for `codec` (payload type 96 or any dynamic type: the first packet's).
    pub fn new(codec: Codec) -> RtpReceiver {
        let name = match codec {
            Codec::H264 => "h264",
            Codec::H265 => "h265",
        };
        // retina knows both names; a failure here would be a retina change the pin prevents.
        let mut depacketizer = match Depacketizer::new("video", name, CLOCK_HZ, None, None) {
            Ok(d) => d,
            Err(e) => unreachable!("retina has an {name} depacketizer: {e}"),
        };
        depacketizer.set_frame_format(FrameFormat::SIMPLE);
        RtpReceiver {
            codec,
            depacketizer,
            buf: DepacketizeBuf::new(64 << 10),
            ssrc: None,
            last_packet_ns: 0,
            next: None,
            held: BTreeMap::new(),
            pending_loss: 0,
            last_ts: None,
            need_keyframe: true,
            pictures: 0,
            closed_ts: None,
            out: std::collections::VecDeque::new(),
            stats: RtpStats::default(),
        }
    }

    /// The codec received.
    pub fn codec(&self) -> Codec {
        self.codec
    }

    /// Counters so far.
    pub fn stats(&self) -> RtpStats {
        let open = u64::from(self.last_ts.is_some_and(|(_, t)| Some(t) != self.closed_ts));
        RtpStats {
            dropped_frames: self.pictures.saturating_sub(self.stats.frames + open),
            ..self.stats
        }
    }

    /// Takes one datagram that arrived at `now_ns` (any monotonic clock).
    pub fn push(&mut self, datagram: &[u8], now_ns: u64) {
        self.stats.packets += 1;
        let Some(Parsed {
            payload_type: pt,
            mark,
            seq,
            timestamp: ts,
            ssrc,
            payload,
        }) = parse(datagram)
        else {
            self.stats.ignored += 1;
            return;
        };
        if pt < 96 {
            // A static payload type is not our video.
            self.stats.ignored += 1;
            return;
        }
        if let Some(current) = self.ssrc
            && current != ssrc
        {
            // Another source: a sender that restarted picks a new SSRC. Follow it once the
            // old one has been silent for a second; until then it is another stream.
            if now_ns.saturating_sub(self.last_packet_ns) < 1_000_000_000 {
                self.stats.ignored += 1;
                return;
            }
            self.restart(ssrc);
        }
        self.last_packet_ns = now_ns;
        self.ssrc = Some(ssrc);
        let ext = extend(seq, self.next.unwrap_or(i64::from(seq)));
        let next = *self.next.get_or_insert(ext);
        if ext < next || self.held.contains_key(&ext) {
            self.stats.late += 1;
            return;
        }
        if self.held.keys().next_back().is_some_and(|&k| ext < k) {
            self.stats.reordered += 1;
        }
        self.held.insert(
            ext,
            Held {
                sequence_number: seq,
                ssrc,
                mark,
                timestamp: ts,
                payload: payload.to_vec(),
                arrived_ns: now_ns,
            },
        );
        self.release(now_ns);
    }

    /// Releases what the window may: in-order packets, and past a gap that is too old or too
    /// long.
    pub fn release(&mut self, now_ns: u64) {
        while let Some((&first, held)) = self.held.first_key_value() {
            let Some(next) = self.next else { return };
            if first != next {
                let stale = now_ns.saturating_sub(held.arrived_ns) > REORDER_WAIT_NS;
                if !stale && self.held.len() < REORDER_WINDOW {
                    return;
                }
                let gap = first - next;
                self.stats.lost_packets += gap as u64;
                self.pending_loss = self
                    .pending_loss
                    .saturating_add(u16::try_from(gap).unwrap_or(u16::MAX));
                self.next = Some(first);
                continue;
            }
            let Some(h) = self.held.remove(&first) else {
                return;
            };
            self.next = Some(first + 1);
            self.deliver(h);
        }
    }

    fn restart(&mut self, ssrc: u32) {
        let codec = self.codec;
        let stats = self.stats;
        *self = RtpReceiver::new(codec);
        self.stats = stats;
        self.ssrc = Some(ssrc);
    }

    fn extend_timestamp(&mut self, ts: u32) -> i64 {
        let ext = match self.last_ts {
            None => i64::from(ts),
            Some((last, last_ext)) => last_ext + i64::from(ts.wrapping_sub(last) as i32),
        };
        if self.last_ts.is_none_or(|(_, e)| e != ext) {
            self.pictures += 1;
        }
        self.last_ts = Some((ts, ext));
        ext
    }

    fn deliver(&mut self, h: Held) {
        let ext_ts = self.extend_timestamp(h.timestamp);
        let loss = std::mem::take(&mut self.pending_loss);
        if loss > 0 {
            self.need_keyframe = true;
        }
        let clock = NonZeroU32::new(CLOCK_HZ).unwrap_or(NonZeroU32::MIN);
        // Timestamps are kept non-negative for retina (start 0): an extended timestamp below
        // zero (a wrap right after the start) is shifted by 2³².
        let Some(timestamp) = retina::Timestamp::new(ext_ts.rem_euclid(1 << 40), clock, 0) else {
            return;
        };
        let meta = PacketMeta {
            ctx: retina::PacketContext::dummy(),
            stream_id: 0,
            timestamp,
            sequence_number: h.sequence_number,
            ssrc: h.ssrc,
            mark: h.mark,
            loss,
        };
        if self
            .buf
            .push(&mut self.depacketizer, meta, &h.payload)
            .is_err()
        {
            self.stats.depacketize_errors += 1;
            self.need_keyframe = true;
        }
        while let Some(item) = self.depacketizer.pull() {
            match item {
                Ok(CodecItem::VideoFrame(f)) => {
                    self.closed_ts = Some(f.timestamp().timestamp());
                    let keyframe =
                        f.is_random_access_point() || annexb::is_keyframe(self.codec, f.data());
                    // A frame retina saw loss before, or one it closed only because this
                    // packet (which follows a gap) began a new picture, may miss a part: it
                    // is dropped, and so is what follows until a keyframe.
                    if f.loss() > 0 || loss > 0 {
                        self.need_keyframe = true;
                        continue;
                    }
                    if self.need_keyframe && !keyframe {
                        continue;
                    }
                    if f.data().len() > MAX_ACCESS_UNIT {
                        self.need_keyframe = true;
                        continue;
                    }
                    self.need_keyframe = false;
                    self.stats.frames += 1;
                    self.out.push_back(ReceivedFrame {
                        rtp_timestamp: f.timestamp().timestamp(),
                        keyframe,
                        data: f.into_data(),
                    });
                    // Bounded: a consumer that stops pulling loses the oldest frames.
                    while self.out.len() > 64 {
                        self.out.pop_front();
                        self.stats.frames -= 1;
                        self.need_keyframe = true;
                    }
                }
                Ok(_) => {}
                Err(_) => {
                    self.stats.depacketize_errors += 1;
                    self.need_keyframe = true;
                }
            }
        }
    }

    /// Packets waiting in the reorder window (at most [`REORDER_WINDOW`]).
    pub fn held_packets(&self) -> usize {
        self.held.len()
    }

    /// The next complete access unit, if one is ready.
    pub fn pop(&mut self) -> Option<ReceivedFrame> {
        self.out.pop_front()
    }
}

/// Splits access units into RTP packets (RFC 6184 single NAL and FU-A; H.264 only).
#[derive(Debug, Clone)]
pub struct Packetizer {
    ssrc: u32,
    seq: u16,
    payload_type: u8,
    mtu_payload: usize,
}

impl Packetizer {
    /// A packetizer for one stream with this SSRC, payload type 96.
    pub fn new(ssrc: u32) -> Packetizer {
        Packetizer {
            ssrc,
            seq: (ssrc & 0xffff) as u16,
            payload_type: PAYLOAD_TYPE,
            mtu_payload: MTU_PAYLOAD,
        }
    }

    /// The same with at most `mtu_payload` payload bytes a packet (at least 16).
    pub fn with_mtu(mut self, mtu_payload: usize) -> Packetizer {
        self.mtu_payload = mtu_payload.max(16);
        self
    }

    fn header(&mut self, mark: bool, timestamp: u32, out: &mut Vec<u8>) {
        out.push(0x80);
        out.push(self.payload_type | if mark { 0x80 } else { 0 });
        out.extend_from_slice(&self.seq.to_be_bytes());
        out.extend_from_slice(&timestamp.to_be_bytes());
        out.extend_from_slice(&self.ssrc.to_be_bytes());
        self.seq = self.seq.wrapping_add(1);
    }

    /// The packets of one Annex B access unit at `timestamp` (90 kHz), marker on the last.
    pub fn packetize(&mut self, access_unit: &[u8], timestamp: u32) -> Vec<Vec<u8>> {
        let nals: Vec<&[u8]> = annexb::nal_units(access_unit).collect();
        let mut packets = Vec::new();
        for (i, nal) in nals.iter().enumerate() {
            let last_nal = i + 1 == nals.len();
            if nal.len() <= self.mtu_payload {
                let mut p = Vec::with_capacity(12 + nal.len());
                self.header(last_nal, timestamp, &mut p);
                p.extend_from_slice(nal);
                packets.push(p);
                continue;
            }
            // FU-A: indicator (F, NRI of the NAL, type 28), header (S, E, type), fragment.
            let indicator = (nal[0] & 0xe0) | 28;
            let body = &nal[1..];
            let chunks: Vec<&[u8]> = body.chunks(self.mtu_payload - 2).collect();
            for (k, chunk) in chunks.iter().enumerate() {
                let start = k == 0;
                let end = k + 1 == chunks.len();
                let fu_header =
                    (nal[0] & 0x1f) | if start { 0x80 } else { 0 } | if end { 0x40 } else { 0 };
                let mut p = Vec::with_capacity(14 + chunk.len());
                self.header(last_nal && end, timestamp, &mut p);
                p.push(indicator);
                p.push(fu_header);
                p.extend_from_slice(chunk);
                packets.push(p);
            }
        }
        packets
    }
}

#[cfg(test)]
mod tests;
