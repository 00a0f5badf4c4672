//! A mission's cameras (`tether run --camera`, `--video`): the embedded simulator's camera and
//! received streams, recorded into the run's recording on its `sim_time`.
//!
//! In lock-step the simulated camera is stepped with the plant: a picture every 1/fps of
//! simulated time, rendered from the truth's pose and encoded on the runner's thread before
//! the mission goes on (nothing is lost and the pictures are the same every run; a 720p
//! picture costs ≈ 30 ms of wall time). In real time it is the pilot's camera thread,
//! `tether-camera`, and its pictures arrive like a received stream's: taken from their bounded
//! queue every tick, stamped with the tick's time.

use std::sync::Arc;

use anyhow::Context;
use tether_recordings::{Recorder, VideoFrame};
use tether_transport::ZenohOptions;
use tether_transport::video::{VideoCounts, VideoInput, VideoSource};
use tether_video::encoder::H264Encoder;
use tether_video::render::{Image, render_into};
use tether_video::scene::{Camera, Scene, TILT_LIMIT_RAD};

use crate::camera::{CameraPose, CameraSpec, PoseCell, SimCamera};
use crate::pilot::core::CameraSetting;

/// What one camera of a run recorded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CameraRecord {
    /// Its name (`camera/<name>` in the recording).
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// Pictures recorded.
    pub frames: u64,
    /// A received stream's counters (packets lost, broken pictures, queue drops).
    pub counts: Option<VideoCounts>,
}

/// The simulated camera stepped on simulated time.
struct Stepped {
    spec: CameraSpec,
    scene: Scene,
    camera: Camera,
    image: Image,
    encoder: H264Encoder,
    next_t_s: Option<f64>,
    frames: u64,
}

/// A stream taken from a queue every tick.
struct Queued {
    name: Arc<str>,
    input: VideoInput,
    frames: u64,
}

/// The run's cameras.
#[derive(Default)]
pub struct MissionCameras {
    stepped: Option<Stepped>,
    queued: Vec<Queued>,
    /// The real-time simulated camera and the pose it reads.
    thread: Option<(SimCamera, Arc<PoseCell>)>,
}

impl std::fmt::Debug for MissionCameras {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionCameras")
            .field("stepped", &self.stepped.is_some())
            .field("queued", &self.queued.len())
            .finish_non_exhaustive()
    }
}

/// The simulated camera's picture name.
const SIM_CAMERA: &str = "front";

impl MissionCameras {
    /// The simulated camera (`camera`: stepped when `lockstep`, else its thread) and the
    /// received `sources`.
    pub fn start(
        camera: Option<CameraSpec>,
        lockstep: bool,
        sources: &[VideoSource],
        zenoh: &ZenohOptions,
    ) -> anyhow::Result<MissionCameras> {
        let mut cams = MissionCameras::default();
        match camera {
            Some(spec) if lockstep => {
                cams.stepped = Some(Stepped {
                    spec,
                    scene: Scene::site(spec.seabed_depth_m),
                    camera: Camera::bluerov2(spec.width, spec.height, spec.hfov_deg),
                    image: Image::new(spec.width, spec.height),
                    encoder: H264Encoder::new(spec.encoder_settings())
                        .context("the simulated camera's encoder")?,
                    next_t_s: None,
                    frames: 0,
                });
            }
            Some(spec) => {
                let pose = Arc::new(PoseCell::default());
                let (cam, input) = SimCamera::start_local(spec, pose.clone(), SIM_CAMERA)?;
                cams.thread = Some((cam, pose));
                cams.queued.push(Queued {
                    name: SIM_CAMERA.into(),
                    input,
                    frames: 0,
                });
            }
            None => {}
        }
        for s in sources {
            let input = VideoInput::open(s, zenoh).with_context(|| format!("--video {s}"))?;
            cams.queued.push(Queued {
                name: s.camera_name().into(),
                input,
                frames: 0,
            });
        }
        Ok(cams)
    }

    /// At tick time `t_s` with the vehicle at `eta` and the mount at `setting`: the stepped
    /// camera's due pictures and every queued picture into `recorder`.
    pub fn tick(
        &mut self,
        t_s: f64,
        eta: Option<[f64; 6]>,
        setting: CameraSetting,
        recorder: &mut Recorder,
    ) -> anyhow::Result<()> {
        if let (Some((_, pose)), Some(eta)) = (&self.thread, eta) {
            pose.publish(CameraPose {
                eta,
                t_s,
                tilt_rad: setting.tilt_rad,
                lights: setting.lights,
            });
        }
        if let (Some(s), Some(eta)) = (self.stepped.as_mut(), eta) {
            s.shoot(t_s, &eta, setting, recorder)?;
        }
        for q in &mut self.queued {
            while let Ok(sample) = q.input.samples().try_recv() {
                recorder
                    .log_video(&VideoFrame {
                        camera: q.name.clone(),
                        codec: sample.codec,
                        data: sample.data,
                        keyframe: sample.keyframe,
                        t_s,
                        sender_time_s: sample.sender_time_s,
                    })
                    .context("recording a camera picture")?;
                q.frames += 1;
            }
        }
        Ok(())
    }

    /// Stops the cameras; what each recorded.
    pub fn finish(self) -> Vec<CameraRecord> {
        if let Some((c, _)) = self.thread {
            c.shutdown();
        }
        let mut out = Vec::new();
        if let Some(s) = &self.stepped {
            out.push(CameraRecord {
                name: SIM_CAMERA.into(),
                source: format!(
                    "simulated camera {SIM_CAMERA} ({}×{} at {} fps, stepped with the plant)",
                    s.spec.width, s.spec.height, s.spec.fps
                ),
                frames: s.frames,
                counts: None,
            });
        }
        for q in self.queued {
            let source = q.input.source().to_string();
            let counts = q.input.shutdown();
            out.push(CameraRecord {
                name: q.name.to_string(),
                source,
                frames: q.frames,
                counts: Some(counts),
            });
        }
        out
    }
}

impl Stepped {
    /// Every picture due by `t_s` (the first at the first tick, then each 1/fps of simulated
    /// time), from `eta`.
    fn shoot(
        &mut self,
        t_s: f64,
        eta: &[f64; 6],
        setting: CameraSetting,
        recorder: &mut Recorder,
    ) -> anyhow::Result<()> {
        let period = 1.0 / self.spec.fps;
        let due = *self.next_t_s.get_or_insert(t_s);
        if t_s + 1e-9 < due {
            return Ok(());
        }
        self.camera.tilt_rad = setting.tilt_rad.clamp(-TILT_LIMIT_RAD, TILT_LIMIT_RAD);
        self.camera.lights = setting.lights;
        render_into(eta, &self.scene, &self.camera, &mut self.image);
        let f = self
            .encoder
            .encode_rgb(&self.image.rgb)
            .context("encoding the simulated camera's picture")?;
        recorder
            .log_video(&VideoFrame {
                camera: SIM_CAMERA.into(),
                codec: tether_video::Codec::H264,
                data: f.data,
                keyframe: f.keyframe,
                t_s,
                sender_time_s: t_s,
            })
            .context("recording a camera picture")?;
        self.frames += 1;
        // One picture a tick at most: a tick longer than a picture period skips ahead.
        let mut next = due + period;
        while next <= t_s + 1e-9 {
            next += period;
        }
        self.next_t_s = Some(next);
        Ok(())
    }
}
