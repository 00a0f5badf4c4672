//! Cameras in a recording, read back: each picture's time, size and keyframe flag, and the
//! figures `tether review` reports of them (frames, rate, gaps, bit rate, keyframe interval,
//! and which stretch of video each segment covers).

use serde::Serialize;

/// A silence longer than this is a gap, s.
pub const GAP_S: f64 = 0.5;

/// One picture of a camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSample {
    /// Its `sim_time`, s.
    pub t_s: f64,
    /// Its size, bytes.
    pub bytes: usize,
    /// A keyframe.
    pub keyframe: bool,
}

/// A gap in a camera's pictures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VideoGap {
    /// When the picture before it was, s.
    pub t_s: f64,
    /// How long nothing came, s.
    pub gap_s: f64,
}

/// What `tether review` says of one camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraReview {
    /// Its name (`camera/<name>`).
    pub name: String,
    /// Pictures.
    pub frames: usize,
    /// The first picture, s.
    pub first_s: f64,
    /// The last picture, s.
    pub last_s: f64,
    /// Pictures per second between them.
    pub fps: f64,
    /// Mean bit rate, kbit/s.
    pub kbit_s: f64,
    /// Keyframes.
    pub keyframes: usize,
    /// Mean time between keyframes, s (None with fewer than two).
    pub keyframe_interval_s: Option<f64>,
    /// Silences longer than [`GAP_S`].
    pub gaps: Vec<VideoGap>,
}

/// The review of a camera's pictures (in time order).
pub fn camera_review(name: &str, samples: &[CameraSample]) -> CameraReview {
    let first_s = samples.first().map_or(0.0, |s| s.t_s);
    let last_s = samples.last().map_or(0.0, |s| s.t_s);
    let span = last_s - first_s;
    let bytes: usize = samples.iter().map(|s| s.bytes).sum();
    let keys: Vec<f64> = samples
        .iter()
        .filter(|s| s.keyframe)
        .map(|s| s.t_s)
        .collect();
    let gaps = samples
        .windows(2)
        .filter(|w| w[1].t_s - w[0].t_s > GAP_S)
        .map(|w| VideoGap {
            t_s: w[0].t_s,
            gap_s: w[1].t_s - w[0].t_s,
        })
        .collect();
    CameraReview {
        name: name.to_owned(),
        frames: samples.len(),
        first_s,
        last_s,
        fps: if span > 0.0 {
            (samples.len() - 1) as f64 / span
        } else {
            0.0
        },
        kbit_s: if span > 0.0 {
            bytes as f64 * 8e-3 / span
        } else {
            0.0
        },
        keyframes: keys.len(),
        keyframe_interval_s: (keys.len() >= 2)
            .then(|| (keys[keys.len() - 1] - keys[0]) / (keys.len() - 1) as f64),
        gaps,
    }
}

/// The stretch of one camera's video inside a segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentVideo {
    /// The camera.
    pub camera: String,
    /// Its pictures inside the segment.
    pub frames: usize,
    /// The first of them, s.
    pub from_s: f64,
    /// The last, s.
    pub to_s: f64,
}

/// Each camera's pictures in [t0, t1) (cameras with none are left out).
pub fn segment_video(
    cameras: &[(String, Vec<CameraSample>)],
    t0: f64,
    t1: f64,
) -> Vec<SegmentVideo> {
    cameras
        .iter()
        .filter_map(|(name, s)| {
            let inside: Vec<&CameraSample> =
                s.iter().filter(|p| p.t_s >= t0 && p.t_s < t1).collect();
            Some(SegmentVideo {
                camera: name.clone(),
                frames: inside.len(),
                from_s: inside.first()?.t_s,
                to_s: inside.last()?.t_s,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pictures() -> Vec<CameraSample> {
        // 30 fps for 2 s, a keyframe a second, 1 s of silence, then 1 s more.
        let mut v: Vec<CameraSample> = (0..60)
            .map(|i| CameraSample {
                t_s: i as f64 / 30.0,
                bytes: 1000,
                keyframe: i % 30 == 0,
            })
            .collect();
        v.extend((0..30).map(|i| CameraSample {
            t_s: 3.0 + i as f64 / 30.0,
            bytes: 1000,
            keyframe: i == 0,
        }));
        v
    }

    #[test]
    fn the_review_counts_the_rate_the_gap_the_bit_rate_and_the_keyframe_interval() {
        let r = camera_review("front", &pictures());
        assert_eq!(r.frames, 90);
        assert!((r.last_s - (3.0 + 29.0 / 30.0)).abs() < 1e-12);
        assert!((r.fps - 89.0 / r.last_s).abs() < 1e-12);
        assert!((r.kbit_s - 90.0 * 8.0 / r.last_s).abs() < 1e-9);
        assert_eq!(r.keyframes, 3);
        assert!((r.keyframe_interval_s.unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(r.gaps.len(), 1);
        assert!((r.gaps[0].gap_s - (3.0 - 59.0 / 30.0)).abs() < 1e-12);
    }

    #[test]
    fn a_segment_covers_the_pictures_inside_it() {
        let cams = vec![
            ("front".to_owned(), pictures()),
            ("none".to_owned(), Vec::new()),
        ];
        let v = segment_video(&cams, 1.0, 3.5);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].frames, 30 + 15);
        assert!(
            (v[0].from_s - 1.0).abs() < 1e-12 && (v[0].to_s - (3.0 + 14.0 / 30.0)).abs() < 1e-12
        );
    }
}
