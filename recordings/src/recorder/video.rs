//! Cameras in a recording: each is a `VideoStream` at `camera/<name>` (its codec logged once,
//! a sample per picture on `sim_time` and `camera_time`), and over it a HUD drawn with Rerun's
//! 2D primitives at `camera/<name>/hud/*` from the telemetry: depth, a heading tape, the mode,
//! armed, the pilot's stick and the hold's targets.

use rerun::{Boxes2D, Color, LineStrips2D, Points2D, VideoStream};

use super::{Recorder, RecordingError, sdk};
use crate::frame::{Frame, VideoFrame};
use crate::layout;

/// How often the HUD is redrawn, s (the telemetry's pace a pilot reads; QGroundControl's
/// saved video has 1 Hz subtitles).
pub const HUD_PERIOD_S: f64 = 0.1;

/// A camera seen in the recording.
#[derive(Debug, Clone)]
pub(super) struct CameraState {
    pub name: std::sync::Arc<str>,
    /// Picture size from its first keyframe's SPS (H.264), else 1280×720.
    pub size: (u32, u32),
}

const HUD_GREEN: [u8; 3] = [80, 255, 120];
const HUD_AMBER: [u8; 3] = [255, 190, 40];
const HUD_RED: [u8; 3] = [255, 70, 60];

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

impl Recorder {
    /// Logs one camera picture. The first picture of a camera logs its codec and sends the
    /// blueprint again with the pilot tab (the camera large, telemetry beside it).
    pub fn log_video(&mut self, v: &VideoFrame) -> Result<(), RecordingError> {
        let entity = layout::camera(&v.camera);
        if !self.cameras.iter().any(|c| c.name == v.camera) {
            let size = match v.codec {
                tether_video::Codec::H264 => tether_video::annexb::h264_dimensions(&v.data),
                tether_video::Codec::H265 => None,
            };
            self.cameras.push(CameraState {
                name: v.camera.clone(),
                size: size.unwrap_or((1280, 720)),
            });
            let codec = match v.codec {
                tether_video::Codec::H264 => rerun::components::VideoCodec::H264,
                tether_video::Codec::H265 => rerun::components::VideoCodec::H265,
            };
            self.rec
                .log_static(entity.as_str(), &VideoStream::new(codec))
                .map_err(sdk)?;
            let names: Vec<&str> = self.cameras.iter().map(|c| &*c.name).collect();
            super::blueprint::with_cameras(&names)
                .send(
                    &self.rec,
                    rerun::blueprint::BlueprintActivation {
                        make_active: true,
                        make_default: true,
                    },
                )
                .map_err(sdk)?;
        }
        self.video_frames += 1;
        self.rec.set_duration_secs(layout::TIMELINE_SIM, v.t_s);
        self.rec
            .set_duration_secs(layout::TIMELINE_CAMERA, v.sender_time_s);
        let r = self.rec.log(
            entity.as_str(),
            &VideoStream::update_fields()
                .with_sample(v.data.clone())
                .with_is_keyframe(v.keyframe),
        );
        // The sender's clock belongs to the picture only.
        self.rec.disable_timeline(layout::TIMELINE_CAMERA);
        r.map_err(sdk)
    }

    /// Redraws every camera's HUD from `f` (at most every [`HUD_PERIOD_S`]).
    pub(super) fn log_hud(&mut self, f: &Frame) -> Result<(), RecordingError> {
        if self.cameras.is_empty() || f.t_s - self.last_hud_t_s < HUD_PERIOD_S - 1e-9 {
            return Ok(());
        }
        self.last_hud_t_s = f.t_s;
        for c in &self.cameras {
            let hud = Hud::of(f, c.size);
            let base = format!("{}/hud", layout::camera(&c.name));
            let parts: [(&str, &dyn rerun::AsComponents); 5] = [
                ("text", &hud.text),
                ("tape", &hud.tape),
                ("tape_labels", &hud.tape_labels),
                ("stick", &hud.stick_box),
                ("stick_dot", &hud.stick_dots),
            ];
            for (name, part) in parts {
                self.rec.log(format!("{base}/{name}"), part).map_err(sdk)?;
            }
        }
        Ok(())
    }
}

/// The HUD's primitives for one frame, in the picture's pixels.
struct Hud {
    text: Points2D,
    tape: LineStrips2D,
    tape_labels: Points2D,
    stick_box: Boxes2D,
    stick_dots: Points2D,
}

/// Degrees of heading across the tape's width.
const TAPE_SPAN_DEG: f64 = 60.0;

fn wrap_deg(d: f64) -> f64 {
    d.rem_euclid(360.0)
}

impl Hud {
    fn of(f: &Frame, (w, h): (u32, u32)) -> Hud {
        let (w, h) = (w as f32, h as f32);
        let s = h / 720.0;
        let heading = wrap_deg(f.eta[5].to_degrees());
        let depth = f.eta[2];
        let (mode, armed, stick, hold) = match &f.pilot {
            Some(p) => (p.mode.name(), p.mode.armed(), p.stick, p.hold),
            None => (String::from("—"), false, [0.0; 6], None),
        };
        let mut lines = vec![
            (format!("DEPTH {depth:6.2} m"), HUD_GREEN),
            (format!("HDG {heading:5.1}°"), HUD_GREEN),
            (mode.to_uppercase(), HUD_GREEN),
            if armed {
                ("ARMED".to_owned(), HUD_RED)
            } else {
                ("DISARMED".to_owned(), HUD_AMBER)
            },
        ];
        if let Some(hd) = hold {
            if let Some(z) = hd.depth_m {
                lines.push((format!("HOLD DEPTH {z:.2} m"), HUD_AMBER));
            }
            lines.push((
                format!("HOLD HDG {:.1}°", wrap_deg(hd.heading_rad.to_degrees())),
                HUD_AMBER,
            ));
        }
        let text =
            Points2D::new((0..lines.len()).map(|i| [24.0 * s, (110.0 + 34.0 * i as f32) * s]))
                .with_labels(lines.iter().map(|(t, _)| t.clone()))
                .with_colors(lines.iter().map(|(_, c)| rgb(*c)))
                .with_radii([0.5 * s])
                .with_show_labels(true);
        // Heading tape: a tick every 5° (long every 10°), labelled every 10°, the vehicle's
        // heading at the centre, the held heading as a caret.
        let px_per_deg = w * 0.6 / TAPE_SPAN_DEG as f32;
        let (cx, y0) = (w / 2.0, 40.0 * s);
        let mut strips = vec![vec![[cx - w * 0.3, y0], [cx + w * 0.3, y0]]];
        let mut label_pos = Vec::new();
        let mut labels = Vec::new();
        let first = ((heading - TAPE_SPAN_DEG / 2.0) / 5.0).ceil() as i64 * 5;
        let mut d = first;
        while (d as f64) <= heading + TAPE_SPAN_DEG / 2.0 {
            let x = cx + ((d as f64 - heading) as f32) * px_per_deg;
            let long = d % 10 == 0;
            strips.push(vec![[x, y0], [x, y0 + if long { 16.0 } else { 8.0 } * s]]);
            if long {
                label_pos.push([x, y0 + 30.0 * s]);
                labels.push(format!("{:03}", wrap_deg(d as f64) as i64));
            }
            d += 5;
        }
        // The lubber line.
        strips.push(vec![[cx, y0 - 12.0 * s], [cx, y0 + 20.0 * s]]);
        let mut colors = vec![HUD_GREEN; strips.len()];
        if let Some(hd) = hold {
            let mut off = wrap_deg(hd.heading_rad.to_degrees()) - heading;
            if off > 180.0 {
                off -= 360.0;
            }
            if off < -180.0 {
                off += 360.0;
            }
            let x = cx + (off.clamp(-TAPE_SPAN_DEG / 2.0, TAPE_SPAN_DEG / 2.0) as f32) * px_per_deg;
            strips.push(vec![
                [x - 8.0 * s, y0 - 14.0 * s],
                [x, y0 - 2.0 * s],
                [x + 8.0 * s, y0 - 14.0 * s],
            ]);
            colors.push(HUD_AMBER);
        }
        let tape = LineStrips2D::new(strips)
            .with_colors(colors.into_iter().map(rgb))
            .with_radii([1.5 * s]);
        let tape_labels = Points2D::new(label_pos)
            .with_labels(labels)
            .with_colors([rgb(HUD_GREEN)])
            .with_radii([0.5 * s])
            .with_show_labels(true);
        // The pilot's sticks: a box at the bottom right, right stick (sway → x, surge → up)
        // and left stick (yaw → x, heave → up) as dots.
        let (bx, by, half) = (w - 150.0 * s, h - 150.0 * s, 90.0 * s);
        let stick_box = Boxes2D::from_centers_and_half_sizes(
            [[bx, by], [bx - 2.2 * half, by]],
            [[half, half], [half, half]],
        )
        .with_colors([rgb(HUD_GREEN)])
        .with_radii([1.0 * s]);
        let dot = |x: f64, y: f64, cx: f32| {
            [
                cx + x.clamp(-1.0, 1.0) as f32 * half,
                by - y.clamp(-1.0, 1.0) as f32 * half,
            ]
        };
        let stick_dots = Points2D::new([
            dot(stick[1], stick[0], bx),
            dot(stick[5], -stick[2], bx - 2.2 * half),
        ])
        .with_colors([rgb(HUD_AMBER)])
        .with_radii([7.0 * s]);
        Hud {
            text,
            tape,
            tape_labels,
            stick_box,
            stick_dots,
        }
    }
}
