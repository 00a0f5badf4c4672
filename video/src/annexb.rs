//! H.264/H.265 access units in Annex B form (ITU-T H.264 Annex B, H.265 Annex B): NAL units
//! behind `00 00 01` / `00 00 00 01` start codes, which is what Rerun's `VideoStream`, GStreamer's
//! `h264parse` and BlueOS's `foxglove.CompressedVideo` carry.

use h264_reader::nal::sps::SeqParameterSet;
use h264_reader::rbsp::{BitReader, decode_nal};

/// A video codec tether carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Codec {
    /// H.264 / AVC.
    H264,
    /// H.265 / HEVC.
    H265,
}

impl Codec {
    /// The name BlueOS's `format` field and the command line use: `h264`, `h265`.
    pub const fn name(self) -> &'static str {
        match self {
            Codec::H264 => "h264",
            Codec::H265 => "h265",
        }
    }

    /// The codec a `format` string names (`h264`, `h265`, also `avc`/`hevc`, any case).
    pub fn from_name(s: &str) -> Option<Codec> {
        match s.to_ascii_lowercase().as_str() {
            "h264" | "avc" | "h.264" => Some(Codec::H264),
            "h265" | "hevc" | "h.265" => Some(Codec::H265),
            _ => None,
        }
    }

    /// The NAL unit type of `nal` (its header's first byte or two).
    pub fn nal_type(self, nal: &[u8]) -> Option<u8> {
        let b = *nal.first()?;
        Some(match self {
            Codec::H264 => b & 0x1f,
            Codec::H265 => (b >> 1) & 0x3f,
        })
    }

    /// Whether a NAL unit of `nal_type` starts a picture a decoder can begin with: an IDR slice
    /// (H.264 type 5) or an IRAP picture (H.265 types 16–21: BLA, IDR, CRA).
    pub const fn is_random_access(self, nal_type: u8) -> bool {
        match self {
            Codec::H264 => nal_type == 5,
            Codec::H265 => nal_type >= 16 && nal_type <= 21,
        }
    }

    /// Whether `nal_type` is a coded slice (a picture's data, not a parameter set or SEI):
    /// H.264 types 1–5, H.265 types 0–31.
    pub const fn is_slice(self, nal_type: u8) -> bool {
        match self {
            Codec::H264 => nal_type >= 1 && nal_type <= 5,
            Codec::H265 => nal_type <= 31,
        }
    }
}

impl std::fmt::Display for Codec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Codec::H264 => "H.264",
            Codec::H265 => "H.265",
        })
    }
}

/// The NAL units of an Annex B byte stream, without their start codes (trailing zero bytes of
/// a NAL, which belong to the next start code, are dropped as Annex B B.2 says).
pub fn nal_units(data: &[u8]) -> impl Iterator<Item = &[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= data.len() {
        if data[i] == 0 && data[i + 1] == 0 && data[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    let ends: Vec<usize> = starts
        .iter()
        .skip(1)
        .map(|&s| s - 3)
        .chain(std::iter::once(data.len()))
        .collect();
    starts.into_iter().zip(ends).filter_map(move |(s, e)| {
        let mut e = e;
        while e > s && data[e - 1] == 0 {
            e -= 1;
        }
        (e > s).then(|| &data[s..e])
    })
}

/// Whether the access unit `data` holds a random-access picture (a keyframe).
pub fn is_keyframe(codec: Codec, data: &[u8]) -> bool {
    nal_units(data)
        .filter_map(|n| codec.nal_type(n))
        .any(|t| codec.is_random_access(t))
}

/// Whether the access unit holds any coded slice (an SPS/PPS-only sample is not a frame).
pub fn has_slice(codec: Codec, data: &[u8]) -> bool {
    nal_units(data)
        .filter_map(|n| codec.nal_type(n))
        .any(|t| codec.is_slice(t))
}

/// The picture size (width, height in pixels, after cropping) that the first H.264 sequence
/// parameter set (NAL type 7) in `data` gives, if there is one and it parses.
pub fn h264_dimensions(data: &[u8]) -> Option<(u32, u32)> {
    let sps = nal_units(data).find(|n| Codec::H264.nal_type(n) == Some(7))?;
    let rbsp = decode_nal(sps).ok()?;
    let sps = SeqParameterSet::from_bits(BitReader::new(&rbsp[..])).ok()?;
    sps.pixel_dimensions().ok()
}

/// Prepends the 4-byte start code to each NAL of `nals` into one Annex B access unit.
pub fn join(nals: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(nals.iter().map(|n| n.len() + 4).sum());
    for n in nals {
        out.extend_from_slice(&[0, 0, 0, 1]);
        out.extend_from_slice(n);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nal_units_split_on_three_and_four_byte_start_codes() {
        let au = [
            0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 4, 5, 6,
        ];
        let nals: Vec<&[u8]> = nal_units(&au).collect();
        assert_eq!(
            nals,
            vec![&[0x67, 1, 2][..], &[0x68, 3][..], &[0x65, 4, 5, 6][..]]
        );
        assert!(is_keyframe(Codec::H264, &au));
        assert!(has_slice(Codec::H264, &au));
        let p = [0, 0, 0, 1, 0x41, 9, 9];
        assert!(!is_keyframe(Codec::H264, &p));
        assert!(has_slice(Codec::H264, &p));
        assert!(!has_slice(Codec::H264, &[0, 0, 1, 0x67, 1]));
        assert_eq!(nal_units(&[1, 2, 3]).count(), 0);
    }

    #[test]
    fn h265_irap_types_are_keyframes() {
        // IDR_W_RADL (19): header 0x26 0x01.
        assert!(is_keyframe(Codec::H265, &[0, 0, 1, 0x26, 0x01, 7]));
        // TRAIL_R (1): 0x02 0x01.
        assert!(!is_keyframe(Codec::H265, &[0, 0, 1, 0x02, 0x01, 7]));
    }

    #[test]
    fn codec_names_round_trip() {
        for c in [Codec::H264, Codec::H265] {
            assert_eq!(Codec::from_name(c.name()), Some(c));
        }
        assert_eq!(Codec::from_name("HEVC"), Some(Codec::H265));
        assert_eq!(Codec::from_name("vp8"), None);
    }
}
