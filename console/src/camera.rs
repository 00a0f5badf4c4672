//! The simulated forward camera on its own thread (`tether-camera`): at a fixed rate it takes
//! the newest pose a producer published ([`PoseCell`]), renders the picture
//! (`tether_video::render`, a pure function), encodes it (openh264) and hands the access unit
//! to `out` — the console's camera feed, or `tether sim --camera`'s sink. It runs at normal
//! priority below the tick; a frame that is late by more than a period is skipped and counted.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use tether_video::encoder::{EncodedFrame, EncoderSettings, H264Encoder};
use tether_video::render::{Image, render_into};
use tether_video::scene::{Camera, Scene, TILT_LIMIT_RAD};

/// What the camera sees from: the vehicle's pose, its time, the mount and the lights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// η = [x y z φ θ ψ] (NED, m, rad).
    pub eta: [f64; 6],
    /// The vehicle's time, s.
    pub t_s: f64,
    /// Mount tilt, rad (positive up), within ±45°.
    pub tilt_rad: f64,
    /// Lights, 0..1.
    pub lights: f32,
}

/// The newest pose, written by the producer with `try_lock` (never waiting: a busy cell
/// keeps the previous pose for one frame) and read by the camera.
#[derive(Debug, Default)]
pub struct PoseCell(Mutex<Option<CameraPose>>);

impl PoseCell {
    /// Publishes `p` unless the camera is reading right now.
    pub fn publish(&self, p: CameraPose) {
        if let Ok(mut g) = self.0.try_lock() {
            *g = Some(p);
        }
    }

    fn latest(&self) -> Option<CameraPose> {
        self.0.lock().ok().and_then(|g| *g)
    }
}

/// The simulated camera's settings (`--camera-size`, `--camera-fps`, `--seabed-depth`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Picture width, px.
    pub width: u32,
    /// Picture height, px.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Horizontal field of view in water, degrees (the BlueROV2's low-light camera: ~80°).
    pub hfov_deg: f64,
    /// Depth of the seabed, m.
    pub seabed_depth_m: f64,
}

impl CameraSpec {
    /// Its encoder's settings: ~0.15 bit a pixel a picture (4 Mbit/s at 720p30), a keyframe a
    /// second.
    pub fn encoder_settings(&self) -> EncoderSettings {
        EncoderSettings {
            width: self.width,
            height: self.height,
            fps: self.fps as f32,
            bitrate_bps: (0.145 * f64::from(self.width * self.height) * self.fps) as u32,
            keyframe_every: self.fps.round().max(1.0) as u32,
        }
    }

    /// 1280×720 at 30 fps, 80° across, the seabed where the instruments have it by default.
    pub const DEFAULT: CameraSpec = CameraSpec {
        width: 1280,
        height: 720,
        fps: 30.0,
        hfov_deg: 80.0,
        seabed_depth_m: tether_plant::sensors::DEFAULT_SEABED_DEPTH_M,
    };
}

/// A `--camera-size` value: `WxH`, even, 16…3840 × 16…2160.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let num = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|e| format!("{s:?}: {v:?} is not a whole number of pixels ({e})"))
    };
    let (w, h) = (num(w)?, num(h)?);
    if w % 2 != 0 || h % 2 != 0 || !(16..=3840).contains(&w) || !(16..=2160).contains(&h) {
        return Err(format!(
            "{s:?}: width and height must be even, 16…3840 × 16…2160"
        ));
    }
    Ok((w, h))
}

/// What the camera thread did.
#[derive(Debug, Default)]
pub struct CameraCounters {
    /// Pictures sent.
    pub frames: AtomicU64,
    /// Deadlines skipped because a picture took longer than a period.
    pub skipped: AtomicU64,
    /// Render time of the last picture, ns.
    pub render_ns: AtomicU64,
    /// Encode time of the last picture, ns.
    pub encode_ns: AtomicU64,
}

/// A picture out of the camera.
#[derive(Debug)]
pub struct Shot {
    /// The encoded picture.
    pub frame: EncodedFrame,
    /// When it was rendered (the glass of glass-to-glass).
    pub rendered: Instant,
    /// The vehicle time of the pose it shows, s.
    pub t_s: f64,
    /// When it was rendered on the camera's own clock (from its start), s: what RTP stamps
    /// (the vehicle's time stands still while a MAVLink vehicle waits for its ground station).
    pub capture_s: f64,
}

/// The running camera.
#[derive(Debug)]
pub struct SimCamera {
    stop: Arc<AtomicBool>,
    counters: Arc<CameraCounters>,
    handle: Option<JoinHandle<()>>,
}

impl SimCamera {
    /// Starts `tether-camera` with `spec`, reading `pose`, giving each picture to `out`.
    pub fn start(
        spec: CameraSpec,
        pose: Arc<PoseCell>,
        mut out: impl FnMut(Shot) + Send + 'static,
    ) -> anyhow::Result<SimCamera> {
        let mut encoder =
            H264Encoder::new(spec.encoder_settings()).context("the simulated camera's encoder")?;
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(CameraCounters::default());
        let (st, c) = (stop.clone(), counters.clone());
        let handle = std::thread::Builder::new()
            .name("tether-camera".into())
            .spawn(move || {
                let scene = Scene::site(spec.seabed_depth_m);
                let mut cam = Camera::bluerov2(spec.width, spec.height, spec.hfov_deg);
                let mut img = Image::new(spec.width, spec.height);
                let period = Duration::from_secs_f64(1.0 / spec.fps);
                let started = Instant::now();
                let mut next = started;
                while !st.load(Ordering::Relaxed) {
                    let now = Instant::now();
                    if now < next {
                        std::thread::sleep((next - now).min(Duration::from_millis(50)));
                        continue;
                    }
                    let behind = ((now - next).as_secs_f64() / period.as_secs_f64()) as u64;
                    c.skipped.fetch_add(behind, Ordering::Relaxed);
                    next += period * (1 + behind as u32);
                    let Some(p) = pose.latest() else { continue };
                    cam.tilt_rad = p.tilt_rad.clamp(-TILT_LIMIT_RAD, TILT_LIMIT_RAD);
                    cam.lights = p.lights;
                    let rendered = Instant::now();
                    render_into(&p.eta, &scene, &cam, &mut img);
                    let encode_start = Instant::now();
                    // An encoder failure (none is known for a valid size) costs this picture.
                    let Ok(frame) = encoder.encode_rgb(&img.rgb) else {
                        continue;
                    };
                    c.render_ns.store(
                        (encode_start - rendered).as_nanos() as u64,
                        Ordering::Relaxed,
                    );
                    c.encode_ns
                        .store(encode_start.elapsed().as_nanos() as u64, Ordering::Relaxed);
                    c.frames.fetch_add(1, Ordering::Relaxed);
                    out(Shot {
                        frame,
                        rendered,
                        t_s: p.t_s,
                        capture_s: (rendered - started).as_secs_f64(),
                    });
                }
            })
            .context("starting the camera thread")?;
        Ok(SimCamera {
            stop,
            counters,
            handle: Some(handle),
        })
    }

    /// Starts the camera feeding a local video input named `name` (its pictures arrive like a
    /// received stream's, in a bounded queue): the camera and that input.
    pub fn start_local(
        spec: CameraSpec,
        pose: Arc<PoseCell>,
        name: &str,
    ) -> anyhow::Result<(SimCamera, tether_transport::video::VideoInput)> {
        use tether_transport::video::{VideoInput, VideoSample};
        let (input, feed) = VideoInput::local(name);
        let cam = SimCamera::start(spec, pose, move |shot| {
            feed.put(VideoSample {
                codec: tether_video::Codec::H264,
                keyframe: shot.frame.keyframe,
                data: shot.frame.data,
                arrival: Instant::now(),
                sender_time_s: shot.t_s,
            });
        })?;
        Ok((cam, input))
    }

    /// Its counters.
    pub fn counters(&self) -> &CameraCounters {
        &self.counters
    }

    /// Stops and joins the thread.
    pub fn shutdown(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            // A panic in the camera ends its pictures only; the session goes on.
            let _ = h.join();
        }
    }
}

impl Drop for SimCamera {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_are_named() {
        assert_eq!(parse_size("1280x720"), Ok((1280, 720)));
        assert_eq!(parse_size("640×360"), Ok((640, 360)));
        assert!(parse_size("641x360").unwrap_err().contains("even"));
        assert!(parse_size("1280").unwrap_err().contains("WIDTHxHEIGHT"));
        assert!(parse_size("ax2").unwrap_err().contains("\"a\""));
        assert!(parse_size("8000x2").is_err());
    }
}

/// The simulated camera's options (`tether pilot`, `tether sim`, `tether bench pilot`).
#[derive(Debug, Clone, clap::Args)]
pub struct CameraArgs {
    /// The simulated camera's picture size, WIDTHxHEIGHT (even; 16…3840 × 16…2160).
    #[arg(long, value_name = "WxH", default_value = "1280x720", value_parser = parse_size)]
    pub camera_size: (u32, u32),
    /// Its frame rate, 1…60 fps.
    #[arg(long, value_name = "FPS", default_value_t = 30.0)]
    pub camera_fps: f64,
}

impl CameraArgs {
    /// The spec with the seabed at `seabed_depth_m` (the instruments' seabed, `--seabed-depth`:
    /// the camera and the DVL see one world), or an error naming the option.
    pub fn spec(&self, seabed_depth_m: f64) -> anyhow::Result<CameraSpec> {
        if !(self.camera_fps.is_finite() && (1.0..=60.0).contains(&self.camera_fps)) {
            anyhow::bail!(
                "--camera-fps {}: expected 1…60 frames a second",
                self.camera_fps
            );
        }
        Ok(CameraSpec {
            width: self.camera_size.0,
            height: self.camera_size.1,
            fps: self.camera_fps,
            seabed_depth_m,
            ..CameraSpec::DEFAULT
        })
    }
}
