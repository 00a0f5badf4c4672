//! A camera's pictures as an MP4 file a colleague can play (ISO/IEC 14496-12 and -15: an
//! `avc1` track, 90 kHz timescale, samples as 4-byte length-prefixed NAL units, sync samples
//! at the keyframes), written with the `mp4` crate's muxer.

use std::io::{Seek, Write};

use bytes::Bytes;
use mp4::{
    AvcConfig, FourCC, MediaConfig, Mp4Config, Mp4Sample, Mp4Writer, TrackConfig, TrackType,
};

use crate::annexb::{self, Codec};

/// The MP4 track's clock, Hz (RTP's video clock).
pub const TIMESCALE: u32 = 90_000;

/// One picture to write: its time (s, any origin), its access unit (Annex B) and whether it
/// is a keyframe.
#[derive(Debug, Clone, Copy)]
pub struct Picture<'a> {
    /// Time, s.
    pub t_s: f64,
    /// Annex B access unit.
    pub data: &'a [u8],
    /// A random-access picture.
    pub keyframe: bool,
}

/// What was written.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Mp4Summary {
    /// Pictures written.
    pub frames: usize,
    /// From the first picture to the end of the last, s.
    pub duration_s: f64,
    /// Picture size, px.
    pub width: u32,
    /// Picture size, px.
    pub height: u32,
    /// Pictures skipped before the first keyframe (a decoder cannot start on them).
    pub skipped_before_keyframe: usize,
}

/// Why an MP4 could not be written.
#[derive(Debug, thiserror::Error)]
pub enum Mp4Error {
    /// No keyframe with SPS and PPS among the pictures: nothing a player could start on.
    #[error("no keyframe with its SPS and PPS among {0} pictures: nothing to start the video on")]
    NoKeyframe(usize),
    /// The SPS gives no size.
    #[error("the stream's SPS does not give a picture size")]
    NoSize,
    /// The muxer or the file failed.
    #[error("writing the MP4: {0}")]
    Write(String),
}

/// Annex B → length-prefixed NAL units, without the parameter sets (they live in `avcC`).
fn to_avcc(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + 16);
    for nal in annexb::nal_units(data) {
        // SPS, PPS and access unit delimiters stay out of the samples.
        if matches!(Codec::H264.nal_type(nal), Some(7..=9)) {
            continue;
        }
        out.extend_from_slice(&(nal.len() as u32).to_be_bytes());
        out.extend_from_slice(nal);
    }
    out
}

/// Writes `pictures` (H.264, in order) as an MP4 to `w`, starting at the first keyframe.
pub fn write_mp4<W: Write + Seek>(pictures: &[Picture<'_>], w: W) -> Result<Mp4Summary, Mp4Error> {
    let wr = |e: mp4::Error| Mp4Error::Write(e.to_string());
    let start = pictures
        .iter()
        .position(|p| p.keyframe && has_parameter_sets(p.data))
        .ok_or(Mp4Error::NoKeyframe(pictures.len()))?;
    let first = &pictures[start];
    let nals: Vec<&[u8]> = annexb::nal_units(first.data).collect();
    let sps = nals
        .iter()
        .find(|n| Codec::H264.nal_type(n) == Some(7))
        .ok_or(Mp4Error::NoKeyframe(pictures.len()))?;
    let pps = nals
        .iter()
        .find(|n| Codec::H264.nal_type(n) == Some(8))
        .ok_or(Mp4Error::NoKeyframe(pictures.len()))?;
    let (width, height) = annexb::h264_dimensions(first.data).ok_or(Mp4Error::NoSize)?;
    let config = Mp4Config {
        major_brand: FourCC::from(u32::from_be_bytes(*b"isom")),
        minor_version: 512,
        compatible_brands: ["isom", "iso2", "avc1", "mp41"]
            .iter()
            .map(|b| {
                FourCC::from(u32::from_be_bytes(
                    b.as_bytes().try_into().unwrap_or(*b"isom"),
                ))
            })
            .collect(),
        timescale: 1000,
    };
    let mut mp4 = Mp4Writer::write_start(w, &config).map_err(wr)?;
    mp4.add_track(&TrackConfig {
        track_type: TrackType::Video,
        timescale: TIMESCALE,
        language: "und".into(),
        media_conf: MediaConfig::AvcConfig(AvcConfig {
            width: width as u16,
            height: height as u16,
            seq_param_set: sps.to_vec(),
            pic_param_set: pps.to_vec(),
        }),
    })
    .map_err(wr)?;
    let pics = &pictures[start..];
    let ticks = |t: f64| ((t - first.t_s) * f64::from(TIMESCALE)).round().max(0.0) as u64;
    // The last picture lasts as long as the mean interval.
    let mean = if pics.len() > 1 {
        ticks(pics[pics.len() - 1].t_s) / (pics.len() as u64 - 1)
    } else {
        u64::from(TIMESCALE / 30)
    };
    let mut end = 0;
    for (k, p) in pics.iter().enumerate() {
        let t = ticks(p.t_s).max(end);
        let next = pics
            .get(k + 1)
            .map_or(t + mean, |n| ticks(n.t_s).max(t + 1));
        mp4.write_sample(
            1,
            &Mp4Sample {
                start_time: t,
                duration: (next - t) as u32,
                rendering_offset: 0,
                is_sync: p.keyframe,
                bytes: Bytes::from(to_avcc(p.data)),
            },
        )
        .map_err(wr)?;
        end = next;
    }
    mp4.write_end().map_err(wr)?;
    Ok(Mp4Summary {
        frames: pics.len(),
        duration_s: end as f64 / f64::from(TIMESCALE),
        width,
        height,
        skipped_before_keyframe: start,
    })
}

fn has_parameter_sets(data: &[u8]) -> bool {
    let types: Vec<u8> = annexb::nal_units(data)
        .filter_map(|n| Codec::H264.nal_type(n))
        .collect();
    types.contains(&7) && types.contains(&8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::stream;

    #[test]
    fn a_stream_becomes_an_mp4_from_its_first_keyframe() {
        let frames = stream(25);
        let pics: Vec<Picture<'_>> = frames
            .iter()
            .enumerate()
            .skip(3) // start mid-GOP: the first keyframe is frame 10
            .map(|(i, f)| Picture {
                t_s: i as f64 / 30.0,
                data: &f.data,
                keyframe: f.keyframe,
            })
            .collect();
        let mut out = std::io::Cursor::new(Vec::new());
        let s = write_mp4(&pics, &mut out).unwrap();
        assert_eq!((s.frames, s.skipped_before_keyframe), (15, 7));
        assert!((s.duration_s - 15.0 / 30.0).abs() < 1e-3, "{s:?}");
        assert_eq!((s.width, s.height), (320, 240));
        // The mp4 crate reads it back: one avc1 track of 15 samples.
        let bytes = out.into_inner();
        let len = bytes.len() as u64;
        let r = mp4::Mp4Reader::read_header(std::io::Cursor::new(bytes), len).unwrap();
        let track = r.tracks().get(&1).unwrap();
        assert_eq!(track.sample_count(), 15);
        assert_eq!((track.width(), track.height()), (320, 240));
    }

    #[test]
    fn no_keyframe_is_named() {
        let frames = stream(5);
        let pics: Vec<Picture<'_>> = frames[1..]
            .iter()
            .map(|f| Picture {
                t_s: 0.0,
                data: &f.data,
                keyframe: false,
            })
            .collect();
        let err = write_mp4(&pics, std::io::Cursor::new(Vec::new())).unwrap_err();
        assert_eq!(
            err.to_string(),
            "no keyframe with its SPS and PPS among 4 pictures: nothing to start the video on"
        );
    }
}
