//! tether's video: H.264/H.265 access units ([`annexb`]), RTP in and out ([`rtp`]), BlueOS's
//! camera messages ([`compressed`]), the simulated camera ([`scene`], [`render`]) and its
//! encoder ([`encoder`], and the pure-Rust one it was measured against, [`pure_rust`]) and MP4
//! export ([`mp4_export`]).
//!
//! No sockets and no threads: the transport crate moves the bytes, the console runs the loops.

pub mod annexb;
pub mod compressed;
pub mod encoder;
pub mod mp4_export;
pub mod pure_rust;
pub mod render;
pub mod rtp;
pub mod scene;

pub use annexb::Codec;

/// Encoded test streams for the unit tests.
#[cfg(test)]
pub(crate) mod testing {
    use crate::encoder::{EncodedFrame, EncoderSettings, H264Encoder};

    /// `n` frames of a moving gradient, 320×240, a keyframe every 10.
    pub fn stream(n: u32) -> Vec<EncodedFrame> {
        let mut e = H264Encoder::new(EncoderSettings {
            width: 320,
            height: 240,
            fps: 30.0,
            bitrate_bps: 1_000_000,
            keyframe_every: 10,
        })
        .unwrap();
        (0..n)
            .map(|i| {
                let mut v = Vec::with_capacity(320 * 240 * 3);
                for y in 0..240u32 {
                    for x in 0..320u32 {
                        v.extend_from_slice(&[
                            ((x + 3 * i) % 256) as u8,
                            (y % 256) as u8,
                            ((x ^ y) % 256) as u8,
                        ]);
                    }
                }
                e.encode_rgb(&v).unwrap()
            })
            .collect()
    }
}
