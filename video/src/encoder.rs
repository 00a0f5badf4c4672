//! The simulated camera's H.264 encoder: Cisco's openh264 (the `openh264` crate, built from its
//! bundled source), Constrained Baseline, no B-frames (Rerun's `VideoStream` needs decode order
//! = presentation order), real-time camera mode, SPS/PPS before every IDR.
//!
//! Picked over the pure-Rust encoder measured beside it ([`crate::pure_rust`], `tether bench
//! video`, 150 pictures of the 720p site on this 2-core machine, 2026-12-23): openh264 coded a
//! picture in 6.6 ms p50 / 31.2 ms p99 (0.34 Mbit/s, luma PSNR 55.7 dB: the scene is smooth and
//! it stays far below the 4 Mbit/s asked), rusty_h264 0.17 (safe Rust, its real-time baseline
//! configuration) in 37.0 / 67.5 ms (2.51 Mbit/s, 63.9 dB): better pictures for 7× the bits,
//! but over the 33 ms a 30 fps camera has, before the 25 ms the renderer needs on the same two
//! cores. openh264 is also what WebRTC stacks and GStreamer's `openh264enc` ship.

use openh264::OpenH264API;
use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, RateControlMode,
    SpsPpsStrategy, UsageType,
};
use openh264::formats::{RgbSliceU8, YUVBuffer};

/// How the encoder runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderSettings {
    /// Picture width, px (even).
    pub width: u32,
    /// Picture height, px (even).
    pub height: u32,
    /// Frames per second.
    pub fps: f32,
    /// Target bitrate, bit/s.
    pub bitrate_bps: u32,
    /// A keyframe every this many frames (a receiver that lost a packet or joined late
    /// waits at most this long).
    pub keyframe_every: u32,
}

impl EncoderSettings {
    /// The size checked: even, 16…3840 × 16…2160.
    pub fn check_size(&self) -> Result<(), EncodeError> {
        let (w, h) = (self.width, self.height);
        if w % 2 != 0 || h % 2 != 0 || !(16..=3840).contains(&w) || !(16..=2160).contains(&h) {
            return Err(EncodeError::Size {
                width: w,
                height: h,
            });
        }
        Ok(())
    }

    /// `rgb` checked to be one picture of this size (row-major, 3 bytes a pixel).
    pub fn check_rgb(&self, rgb: &[u8]) -> Result<(), EncodeError> {
        let expected = self.width as usize * self.height as usize * 3;
        if rgb.len() != expected {
            return Err(EncodeError::Buffer {
                got: rgb.len(),
                expected,
                width: self.width,
                height: self.height,
            });
        }
        Ok(())
    }

    /// 1280×720 at 30 fps, 4 Mbit/s, a keyframe a second (mavlink-camera-manager's BlueROV
    /// preset sends 1080p30 H.264 at a few Mbit/s).
    pub const HD720: EncoderSettings = EncoderSettings {
        width: 1280,
        height: 720,
        fps: 30.0,
        bitrate_bps: 4_000_000,
        keyframe_every: 30,
    };
}

/// Why the encoder failed.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// A size openh264 cannot take.
    #[error("picture {width}×{height}: width and height must be even, 16…3840 × 16…2160")]
    Size {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// The picture handed in is not width × height × 3 bytes.
    #[error("picture of {got} bytes, expected {expected} (RGB, {width}×{height})")]
    Buffer {
        /// Bytes given.
        got: usize,
        /// Bytes expected.
        expected: usize,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// openh264 refused.
    #[error("openh264: {0}")]
    Codec(String),
}

/// One encoded picture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodedFrame {
    /// Annex B access unit.
    pub data: Vec<u8>,
    /// An IDR picture (with SPS/PPS before it).
    pub keyframe: bool,
}

/// An H.264 encoder of RGB pictures.
pub struct H264Encoder {
    encoder: Encoder,
    yuv: YUVBuffer,
    settings: EncoderSettings,
    frames: u64,
}

impl std::fmt::Debug for H264Encoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("H264Encoder")
            .field("settings", &self.settings)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl H264Encoder {
    /// An encoder for pictures of `settings`' size.
    pub fn new(settings: EncoderSettings) -> Result<H264Encoder, EncodeError> {
        settings.check_size()?;
        let (w, h) = (settings.width, settings.height);
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(settings.bitrate_bps))
            .max_frame_rate(FrameRate::from_hz(settings.fps))
            .usage_type(UsageType::CameraVideoRealTime)
            .rate_control_mode(RateControlMode::Bitrate)
            .sps_pps_strategy(SpsPpsStrategy::ConstantId)
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(settings.keyframe_every));
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| EncodeError::Codec(e.to_string()))?;
        Ok(H264Encoder {
            encoder,
            yuv: YUVBuffer::new(w as usize, h as usize),
            settings,
            frames: 0,
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> EncoderSettings {
        self.settings
    }

    /// Encodes one RGB picture (row-major, 3 bytes a pixel, width × height).
    pub fn encode_rgb(&mut self, rgb: &[u8]) -> Result<EncodedFrame, EncodeError> {
        self.settings.check_rgb(rgb)?;
        let (w, h) = (self.settings.width, self.settings.height);
        self.yuv
            .read_rgb8(RgbSliceU8::new(rgb, (w as usize, h as usize)));
        let ms = (self.frames as f64 * 1000.0 / f64::from(self.settings.fps)) as u64;
        let bits = self
            .encoder
            .encode_at(&self.yuv, openh264::Timestamp::from_millis(ms))
            .map_err(|e| EncodeError::Codec(e.to_string()))?;
        let keyframe = matches!(bits.frame_type(), FrameType::IDR);
        let data = bits.to_vec();
        self.frames += 1;
        Ok(EncodedFrame { data, keyframe })
    }

    /// Makes the next picture an IDR (a receiver asked, or a new one joined).
    pub fn force_keyframe(&mut self) {
        self.encoder.force_intra_frame();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::annexb::{self, Codec};

    pub(crate) fn test_encoder(w: u32, h: u32) -> H264Encoder {
        H264Encoder::new(EncoderSettings {
            width: w,
            height: h,
            fps: 30.0,
            bitrate_bps: 1_000_000,
            keyframe_every: 10,
        })
        .unwrap()
    }

    fn gradient(w: u32, h: u32, shift: u32) -> Vec<u8> {
        let mut v = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                v.extend_from_slice(&[((x + shift) % 256) as u8, (y % 256) as u8, 128]);
            }
        }
        v
    }

    #[test]
    fn the_first_frame_is_an_idr_with_parameter_sets_and_keyframes_recur() {
        let mut e = test_encoder(320, 240);
        let mut keys = Vec::new();
        for i in 0..21 {
            let f = e.encode_rgb(&gradient(320, 240, i * 3)).unwrap();
            assert_eq!(
                f.keyframe,
                annexb::is_keyframe(Codec::H264, &f.data),
                "frame {i}"
            );
            assert!(annexb::has_slice(Codec::H264, &f.data));
            if f.keyframe {
                keys.push(i);
                assert_eq!(annexb::h264_dimensions(&f.data), Some((320, 240)));
            }
        }
        assert_eq!(keys, vec![0, 10, 20]);
    }

    #[test]
    fn bad_sizes_and_buffers_are_named() {
        assert!(matches!(
            H264Encoder::new(EncoderSettings {
                width: 641,
                ..EncoderSettings::HD720
            }),
            Err(EncodeError::Size { width: 641, .. })
        ));
        let mut e = test_encoder(32, 32);
        let err = e.encode_rgb(&[0; 10]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "picture of 10 bytes, expected 3072 (RGB, 32×32)"
        );
    }
}
