//! MAVLink framing on both sides: bytes → checked messages (every bad byte, frame and
//! signature counted, never a panic), messages → bytes (MAVLink 2, signed when a key is set).

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{
    MAVLinkV1MessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message as _,
    SigningConfig, SigningData,
};

use super::socket::PeerId;

/// Why received bytes or frames were dropped, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RxCounters {
    /// Frames accepted.
    pub frames: u64,
    /// Bytes outside any frame (noise before a start marker).
    pub garbage_bytes: u64,
    /// Frames whose checksum is wrong.
    pub bad_crc: u64,
    /// Frames of message ids the ardupilotmega dialect does not have.
    pub unknown_id: u64,
    /// Frames cut short (the datagram ended inside one).
    pub truncated: u64,
    /// Frames with a valid checksum whose payload does not decode (bad enum values).
    pub malformed: u64,
    /// Unsigned frames refused because signing is on.
    pub unsigned: u64,
    /// Signed frames whose signature is wrong or whose timestamp is old (a replay).
    pub bad_signature: u64,
}

impl RxCounters {
    /// Everything dropped.
    pub fn dropped(&self) -> u64 {
        self.bad_crc
            + self.unknown_id
            + self.truncated
            + self.malformed
            + self.unsigned
            + self.bad_signature
    }
}

/// One checked message.
#[derive(Debug, Clone)]
pub(crate) struct Received {
    pub(crate) peer: PeerId,
    pub(crate) header: MavHeader,
    pub(crate) version: MavlinkVersion,
    /// The frame carried a signature (checked only when this side has a key).
    pub(crate) signed: bool,
    pub(crate) msg: MavMessage,
}

const RADIO_STATUS_ID: u32 = 109;
const MAX_PARTIAL: usize = 1024;

/// A MAVLink 2 signing key: 32 bytes.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey(pub [u8; 32]);

/// Why a key file holds no signing key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyFileError {
    /// Not 32 bytes, and not UTF-8 text either.
    #[error("{len} bytes: neither a 32-byte key nor a text passphrase")]
    NotAKey {
        /// The file's length.
        len: usize,
        /// Where the text is not UTF-8.
        #[source]
        source: std::str::Utf8Error,
    },
    /// Only whitespace.
    #[error("the key file is empty")]
    Empty,
}

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

impl SigningKey {
    /// A key from a file: exactly 32 bytes are the key; anything else is a passphrase (its
    /// surrounding whitespace trimmed) hashed with SHA-256, as MAVProxy's `signing setup`.
    pub fn from_file_bytes(bytes: &[u8]) -> Result<SigningKey, KeyFileError> {
        if bytes.len() == 32 {
            let mut k = [0u8; 32];
            k.copy_from_slice(bytes);
            return Ok(SigningKey(k));
        }
        let text = std::str::from_utf8(bytes)
            .map_err(|source| KeyFileError::NotAKey {
                len: bytes.len(),
                source,
            })?
            .trim();
        if text.is_empty() {
            return Err(KeyFileError::Empty);
        }
        Ok(SigningKey::from_passphrase(text))
    }

    /// SHA-256 of a passphrase (MAVProxy: `signing setup <passphrase>`).
    pub fn from_passphrase(p: &str) -> SigningKey {
        use sha2::Digest;
        let mut k = [0u8; 32];
        k.copy_from_slice(&sha2::Sha256::digest(p.as_bytes()));
        SigningKey(k)
    }
}

/// Frame parser with its counters; keeps partial frames of stream peers (TCP).
pub(crate) struct Parser {
    signing: Option<SigningData>,
    counters: RxCounters,
    partial: HashMap<PeerId, Vec<u8>>,
}

impl std::fmt::Debug for Parser {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Parser")
            .field("signing", &self.signing.is_some())
            .field("counters", &self.counters)
            .finish()
    }
}

enum Step {
    /// A frame of this many bytes, checked (message or counted drop).
    Frame(
        usize,
        Option<Box<(MavHeader, MavlinkVersion, bool, MavMessage)>>,
    ),
    /// Not enough bytes for the frame starting here.
    Incomplete,
    /// Skip one byte (not a start marker, or a start marker of a bad frame).
    Skip,
}

impl Parser {
    /// A parser; with `key`, only validly signed MAVLink 2 frames are accepted (RADIO_STATUS
    /// may come unsigned, as in ArduPilot).
    pub(crate) fn new(key: Option<&SigningKey>) -> Parser {
        Parser {
            signing: key.map(|k| SigningData::from_config(SigningConfig::new(k.0, 0, true, false))),
            counters: RxCounters::default(),
            partial: HashMap::new(),
        }
    }

    pub(crate) fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Parses `bytes` from `peer`: a datagram (`stream` false: a frame cut short is counted
    /// as truncated) or a chunk of a byte stream (kept until the rest arrives).
    pub(crate) fn push(
        &mut self,
        peer: PeerId,
        bytes: &[u8],
        stream: bool,
        out: &mut Vec<Received>,
    ) {
        if !stream {
            // A datagram is parsed where it lies; one cut short is counted.
            if self.scan(peer, bytes, out).is_some() {
                self.counters.truncated += 1;
            }
            return;
        }
        let mut buf = self.partial.remove(&peer).unwrap_or_default();
        buf.extend_from_slice(bytes);
        if let Some(i) = self.scan(peer, &buf, out) {
            let rest = buf.split_off(i);
            if rest.len() <= MAX_PARTIAL {
                self.partial.insert(peer, rest);
            } else {
                self.counters.garbage_bytes += rest.len() as u64;
            }
        }
    }

    /// Reads every whole frame of `buf` into `out`; the offset of a frame cut short at the end,
    /// if there is one.
    fn scan(&mut self, peer: PeerId, buf: &[u8], out: &mut Vec<Received>) -> Option<usize> {
        let mut i = 0;
        while i < buf.len() {
            match self.step(&buf[i..]) {
                Step::Frame(n, m) => {
                    if let Some(b) = m {
                        let (header, version, signed, msg) = *b;
                        self.counters.frames += 1;
                        out.push(Received {
                            peer,
                            header,
                            version,
                            signed,
                            msg,
                        });
                    }
                    i += n;
                }
                Step::Skip => {
                    self.counters.garbage_bytes += 1;
                    i += 1;
                }
                Step::Incomplete => return Some(i),
            }
        }
        None
    }

    fn step(&mut self, b: &[u8]) -> Step {
        match b[0] {
            mavlink::MAV_STX_V2 => self.v2(b),
            mavlink::MAV_STX => self.v1(b),
            _ => Step::Skip,
        }
    }

    fn v2(&mut self, b: &[u8]) -> Step {
        if b.len() < 10 {
            return Step::Incomplete;
        }
        let len = usize::from(b[1]);
        let incompat = b[2];
        if incompat & !mavlink::consts::v2::IFLAG_SIGNED != 0 {
            // Unknown incompatibility flags: not a frame we may read (MAVLink 2 spec).
            return Step::Skip;
        }
        let signed = incompat & mavlink::consts::v2::IFLAG_SIGNED != 0;
        let total = 12 + len + if signed { 13 } else { 0 };
        if b.len() < total {
            return Step::Incomplete;
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..total].copy_from_slice(&b[..total]);
        let id = raw.message_id();
        if MavMessage::default_message_from_id(id).is_none() {
            self.counters.unknown_id += 1;
            return Step::Frame(total, None);
        }
        if !raw.has_valid_crc::<MavMessage>() {
            self.counters.bad_crc += 1;
            return Step::Skip;
        }
        if let Some(s) = &self.signing {
            if !signed {
                if id != RADIO_STATUS_ID {
                    self.counters.unsigned += 1;
                    return Step::Frame(total, None);
                }
            } else if !s.verify_signature(&raw) {
                self.counters.bad_signature += 1;
                return Step::Frame(total, None);
            }
        }
        let header = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        self.decode(total, header, MavlinkVersion::V2, signed, id, raw.payload())
    }

    fn v1(&mut self, b: &[u8]) -> Step {
        if b.len() < 6 {
            return Step::Incomplete;
        }
        let len = usize::from(b[1]);
        let total = 8 + len;
        if b.len() < total {
            return Step::Incomplete;
        }
        let mut raw = MAVLinkV1MessageRaw::new();
        raw.as_mut_slice()[..total].copy_from_slice(&b[..total]);
        let id = u32::from(raw.message_id());
        if MavMessage::default_message_from_id(id).is_none() {
            self.counters.unknown_id += 1;
            return Step::Frame(total, None);
        }
        if !raw.has_valid_crc::<MavMessage>() {
            self.counters.bad_crc += 1;
            return Step::Skip;
        }
        if self.signing.is_some() && id != RADIO_STATUS_ID {
            self.counters.unsigned += 1;
            return Step::Frame(total, None);
        }
        let header = MavHeader {
            system_id: u32::from(raw.system_id()),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        self.decode(total, header, MavlinkVersion::V1, false, id, raw.payload())
    }

    /// The message of a checked frame of `total` bytes (counted malformed when its payload
    /// does not decode).
    fn decode(
        &mut self,
        total: usize,
        header: MavHeader,
        version: MavlinkVersion,
        signed: bool,
        id: u32,
        payload: &[u8],
    ) -> Step {
        match MavMessage::parse(version, id, payload) {
            Ok(msg) => Step::Frame(total, Some(Box::new((header, version, signed, msg)))),
            Err(_) => {
                self.counters.malformed += 1;
                Step::Frame(total, None)
            }
        }
    }
}

/// Serialises messages from one system/component, with a running sequence number; MAVLink 2,
/// signed with the key when there is one.
pub(crate) struct Writer {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    version: MavlinkVersion,
    signing: Option<SigningData>,
}

impl std::fmt::Debug for Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Writer")
            .field("system_id", &self.system_id)
            .field("signed", &self.signing.is_some())
            .finish()
    }
}

impl Writer {
    pub(crate) fn new(system_id: u8, component_id: u8, key: Option<&SigningKey>) -> Writer {
        Writer {
            system_id,
            component_id,
            sequence: 0,
            version: MavlinkVersion::V2,
            signing: key.map(|k| SigningData::from_config(SigningConfig::new(k.0, 0, true, false))),
        }
    }

    /// Speaks MAVLink 1 to a peer that does (never when signing: MAVLink 1 cannot be signed).
    pub(crate) fn set_version(&mut self, v: MavlinkVersion) {
        if self.signing.is_none() {
            self.version = v;
        }
    }

    pub(crate) fn system_id(&self) -> u8 {
        self.system_id
    }

    pub(crate) fn set_system_id(&mut self, id: u8) {
        self.system_id = id;
    }

    /// The header of the next message sent (its sequence number taken).
    pub(crate) fn next_header(&mut self) -> MavHeader {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        header
    }

    /// The frame of `msg`.
    pub(crate) fn encode(&mut self, msg: &MavMessage) -> Vec<u8> {
        let header = self.next_header();
        let mut buf = Vec::with_capacity(300);
        // Writing into a Vec cannot fail; a failure would be a bug in the message's encoding.
        if mavlink::write_versioned_msg_signed(
            &mut buf,
            self.version,
            header,
            msg,
            self.signing.as_ref(),
        )
        .is_err()
        {
            buf.clear();
        }
        buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: 19,
            mavtype: apm::MavType::MAV_TYPE_SUBMARINE,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            ..Default::default()
        })
    }

    fn parse(p: &mut Parser, bytes: &[u8], stream: bool) -> Vec<Received> {
        let mut out = Vec::new();
        p.push(PeerId(0), bytes, stream, &mut out);
        out
    }

    #[test]
    fn frames_round_trip_and_noise_is_counted() {
        let mut w = Writer::new(1, 1, None);
        let mut p = Parser::new(None);
        let mut bytes = vec![0x00, 0x55, 0xAA];
        bytes.extend(w.encode(&heartbeat()));
        bytes.extend(w.encode(&heartbeat()));
        let got = parse(&mut p, &bytes, false);
        assert_eq!(got.len(), 2);
        assert_eq!(got[1].header.sequence, 1);
        assert!(matches!(&got[0].msg, MavMessage::HEARTBEAT(h) if h.custom_mode == 19));
        assert_eq!(p.counters().garbage_bytes, 3);
        assert_eq!(p.counters().frames, 2);
    }

    #[test]
    fn a_wrong_crc_a_cut_frame_and_an_unknown_id_are_counted_not_parsed() {
        let mut w = Writer::new(1, 1, None);
        let mut p = Parser::new(None);
        let mut f = w.encode(&heartbeat());
        let n = f.len();
        f[n - 1] ^= 0xFF;
        assert!(parse(&mut p, &f, false).is_empty());
        assert_eq!(p.counters().bad_crc, 1);
        let f = w.encode(&heartbeat());
        assert!(parse(&mut p, &f[..f.len() - 3], false).is_empty());
        assert_eq!(p.counters().truncated, 1);
        let mut f = w.encode(&heartbeat());
        f[7..10].copy_from_slice(&[0xEE, 0xEE, 0x00]);
        assert!(parse(&mut p, &f, false).is_empty());
        assert_eq!(p.counters().unknown_id, 1);
    }

    #[test]
    fn mavlink_1_frames_are_read_and_written_unless_signing() {
        let mut w = Writer::new(255, 190, None);
        w.set_version(MavlinkVersion::V1);
        let f = w.encode(&heartbeat());
        assert_eq!(f[0], mavlink::MAV_STX);
        let mut p = Parser::new(None);
        let got = parse(&mut p, &f, false);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].version, MavlinkVersion::V1);
        assert!(!got[0].signed);
        // With a key, MAVLink 1 cannot be signed: refused, and the writer stays on MAVLink 2.
        let key = SigningKey::from_passphrase("k");
        let mut p = Parser::new(Some(&key));
        assert!(parse(&mut p, &f, false).is_empty());
        assert_eq!(p.counters().unsigned, 1);
        let mut w = Writer::new(1, 1, Some(&key));
        w.set_version(MavlinkVersion::V1);
        assert_eq!(w.encode(&heartbeat())[0], mavlink::MAV_STX_V2);
    }

    #[test]
    fn a_stream_frame_split_in_two_chunks_is_reassembled() {
        let mut w = Writer::new(1, 1, None);
        let mut p = Parser::new(None);
        let f = w.encode(&heartbeat());
        assert!(parse(&mut p, &f[..5], true).is_empty());
        assert_eq!(parse(&mut p, &f[5..], true).len(), 1);
        assert_eq!(p.counters().truncated, 0);
    }

    #[test]
    fn signing_refuses_unsigned_wrongly_signed_and_replayed_frames() {
        let key = SigningKey::from_passphrase("tether");
        let mut p = Parser::new(Some(&key));
        let mut signed = Writer::new(255, 190, Some(&key));
        let f = signed.encode(&heartbeat());
        assert_eq!(parse(&mut p, &f, false).len(), 1);
        // The same frame again: its timestamp is not newer.
        assert!(parse(&mut p, &f, false).is_empty());
        assert_eq!(p.counters().bad_signature, 1);
        let mut plain = Writer::new(255, 190, None);
        assert!(parse(&mut p, &plain.encode(&heartbeat()), false).is_empty());
        assert_eq!(p.counters().unsigned, 1);
        let mut other = Writer::new(255, 190, Some(&SigningKey::from_passphrase("other")));
        assert!(parse(&mut p, &other.encode(&heartbeat()), false).is_empty());
        assert_eq!(p.counters().bad_signature, 2);
        assert_eq!(parse(&mut p, &signed.encode(&heartbeat()), false).len(), 1);
    }

    #[test]
    fn keys_are_32_bytes_or_a_hashed_passphrase() {
        let raw = [7u8; 32];
        assert_eq!(SigningKey::from_file_bytes(&raw).unwrap().0, raw);
        let k = SigningKey::from_file_bytes(b"  secret words\n").unwrap();
        assert_eq!(k, SigningKey::from_passphrase("secret words"));
        // SHA-256("abc"), FIPS 180-2 appendix B.1.
        assert_eq!(
            SigningKey::from_passphrase("abc").0[..4],
            [0xba, 0x78, 0x16, 0xbf]
        );
        assert!(SigningKey::from_file_bytes(b"\n").is_err());
    }
}
