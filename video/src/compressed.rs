//! BlueOS's camera topics: `foxglove.CompressedVideo` in CDR, little-endian, as
//! mavlink-camera-manager publishes each camera on Zenoh (`video/<name>/stream`).
//!
//! The message is the ROS 2 form of Foxglove's schema (`foxglove_msgs/CompressedVideo`):
//!
//! ```text
//! builtin_interfaces/Time timestamp   # int32 sec, uint32 nanosec
//! string frame_id
//! uint8[] data                         # one access unit, Annex B, SPS/PPS before each keyframe
//! string format                        # "h264" | "h265"
//! ```
//!
//! preceded by the 4-byte CDR encapsulation header `00 01 00 00` (CDR, little-endian; OMG
//! DDS-XTypes 7.6.3.1.2). The body is (de)serialised by `cdr-encoding` (the CDR of RustDDS and
//! ros2-client); alignment counts from the end of the header.

use byteorder::LittleEndian;
use serde::{Deserialize, Serialize};

use crate::annexb::Codec;

/// The encapsulation header of plain CDR, little-endian.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The same, big-endian (read too: a publisher may choose it).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds (since the Unix epoch on BlueOS).
    pub sec: i32,
    /// Nanoseconds, 0..10⁹.
    pub nanosec: u32,
}

impl Time {
    /// The time in nanoseconds.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// A time from nanoseconds (seconds saturate at i32's range).
    pub fn from_nanos(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        Time {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Wire {
    timestamp: Time,
    frame_id: String,
    #[serde(with = "serde_bytes")]
    data: Vec<u8>,
    format: String,
}

/// One `foxglove.CompressedVideo` message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompressedVideo {
    /// The sender's time of the frame.
    pub timestamp: Time,
    /// The camera's frame of reference.
    pub frame_id: String,
    /// The codec `format` names.
    pub codec: Codec,
    /// One access unit, Annex B.
    pub data: Vec<u8>,
}

/// Why a camera sample did not read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CompressedVideoError {
    /// Shorter than the encapsulation header.
    #[error("{0} bytes: shorter than CDR's 4-byte encapsulation header")]
    Short(usize),
    /// An encapsulation other than plain CDR (e.g. XCDR2, parameter lists).
    #[error("encapsulation {0:02x?} is not plain CDR (00 00 or 00 01)")]
    Encapsulation([u8; 2]),
    /// The body is not the schema's.
    #[error("not a foxglove.CompressedVideo: {0}")]
    Body(String),
    /// `format` names a codec tether cannot log.
    #[error("format {0:?}: tether logs h264 and h265")]
    Format(String),
}

impl CompressedVideo {
    /// Reads a sample (encapsulation header, then the body).
    pub fn decode(bytes: &[u8]) -> Result<CompressedVideo, CompressedVideoError> {
        if bytes.len() < 4 {
            return Err(CompressedVideoError::Short(bytes.len()));
        }
        let body = &bytes[4..];
        let wire: Wire = match [bytes[0], bytes[1]] {
            [0x00, 0x01] => cdr_encoding::from_bytes::<Wire, LittleEndian>(body),
            [0x00, 0x00] => cdr_encoding::from_bytes::<Wire, byteorder::BigEndian>(body),
            other => return Err(CompressedVideoError::Encapsulation(other)),
        }
        .map_err(|e| CompressedVideoError::Body(e.to_string()))?
        .0;
        let codec =
            Codec::from_name(&wire.format).ok_or(CompressedVideoError::Format(wire.format))?;
        Ok(CompressedVideo {
            timestamp: wire.timestamp,
            frame_id: wire.frame_id,
            codec,
            data: wire.data,
        })
    }

    /// Writes the sample as BlueOS publishes it (CDR, little-endian).
    pub fn encode(&self) -> Vec<u8> {
        let wire = Wire {
            timestamp: self.timestamp,
            frame_id: self.frame_id.clone(),
            data: self.data.clone(),
            format: self.codec.name().to_owned(),
        };
        let mut out = CDR_LE_HEADER.to_vec();
        // Serialising into a Vec cannot fail: the only errors are the writer's and unsupported
        // serde types, and Wire has none.
        if let Ok(body) =
            cdr_encoding::to_vec_with_size_hint::<Wire, LittleEndian>(&wire, self.data.len() + 64)
        {
            out.extend_from_slice(&body);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_layout_is_cdr_little_endian_with_alignment_after_the_header() {
        let m = CompressedVideo {
            timestamp: Time { sec: 2, nanosec: 5 },
            frame_id: "cam".into(),
            codec: Codec::H264,
            data: vec![0, 0, 0, 1, 0x65],
        };
        let b = m.encode();
        let expected: Vec<u8> = [
            &CDR_LE_HEADER[..],
            &[2, 0, 0, 0, 5, 0, 0, 0],          // sec, nanosec
            &[4, 0, 0, 0, b'c', b'a', b'm', 0], // "cam" + NUL, length 4
            &[5, 0, 0, 0, 0, 0, 0, 1, 0x65],    // data
            &[0, 0, 0],                         // pad to 4
            &[5, 0, 0, 0, b'h', b'2', b'6', b'4', 0],
        ]
        .concat();
        assert_eq!(b, expected);
        assert_eq!(CompressedVideo::decode(&b).unwrap(), m);
    }

    #[test]
    fn bad_samples_are_named() {
        assert_eq!(
            CompressedVideo::decode(&[0, 1]),
            Err(CompressedVideoError::Short(2))
        );
        assert_eq!(
            CompressedVideo::decode(&[0, 0x0b, 0, 0, 1, 2, 3, 4]),
            Err(CompressedVideoError::Encapsulation([0, 0x0b]))
        );
        assert!(matches!(
            CompressedVideo::decode(&[0, 1, 0, 0, 1, 2]),
            Err(CompressedVideoError::Body(_))
        ));
        let mut vp8 = CompressedVideo {
            timestamp: Time::default(),
            frame_id: String::new(),
            codec: Codec::H265,
            data: vec![1],
        }
        .encode();
        let n = vp8.len();
        vp8[n - 5..n - 1].copy_from_slice(b"vp8\0");
        vp8.truncate(n - 1);
        let l = vp8.len();
        vp8[l - 8] = 4;
        assert_eq!(
            CompressedVideo::decode(&vp8),
            Err(CompressedVideoError::Format("vp8".into()))
        );
    }

    proptest! {
        #[test]
        fn any_message_round_trips(sec in any::<i32>(), ns in 0u32..1_000_000_000,
                                   id in "[a-z_/]{0,12}", data in proptest::collection::vec(any::<u8>(), 0..300),
                                   h265 in any::<bool>()) {
            let m = CompressedVideo {
                timestamp: Time { sec, nanosec: ns },
                frame_id: id,
                codec: if h265 { Codec::H265 } else { Codec::H264 },
                data,
            };
            prop_assert_eq!(CompressedVideo::decode(&m.encode()).unwrap(), m);
        }

        #[test]
        fn garbage_never_panics(b in proptest::collection::vec(any::<u8>(), 0..64)) {
            let _ = CompressedVideo::decode(&b);
        }
    }
}
