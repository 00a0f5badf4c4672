//! The simulated camera's mount and lights as the pilot sets them (ArduSub's camera buttons on
//! the embedded simulator; a MAVLink vehicle handles its own).

use tether_recordings::Level;

use super::PilotCore;
use crate::pilot::input::CameraStep;

/// One tilt step, rad (5°); the BlueROV2's mount turns ±45°.
pub const TILT_STEP_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// The mount's limit, rad.
pub const TILT_LIMIT_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// One lights step (ArduSub's default `LIGHTS_STEPS` = 8).
pub const LIGHTS_STEP: f32 = 1.0 / 8.0;

/// The mount's tilt (rad, positive up) and the lights' level (0..1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraSetting {
    /// Tilt, rad, within ±45°.
    pub tilt_rad: f64,
    /// Lights, 0..1.
    pub lights: f32,
}

impl CameraSetting {
    /// The setting after one press.
    pub fn step(self, s: CameraStep) -> CameraSetting {
        let tilt = |d: f64| (self.tilt_rad + d).clamp(-TILT_LIMIT_RAD, TILT_LIMIT_RAD);
        let lights = |d: f32| ((self.lights + d) * 8.0).round().clamp(0.0, 8.0) / 8.0;
        match s {
            CameraStep::TiltUp => CameraSetting {
                tilt_rad: tilt(TILT_STEP_RAD),
                ..self
            },
            CameraStep::TiltDown => CameraSetting {
                tilt_rad: tilt(-TILT_STEP_RAD),
                ..self
            },
            CameraStep::TiltCenter => CameraSetting {
                tilt_rad: 0.0,
                ..self
            },
            CameraStep::Brighter => CameraSetting {
                lights: lights(LIGHTS_STEP),
                ..self
            },
            CameraStep::Dimmer => CameraSetting {
                lights: lights(-LIGHTS_STEP),
                ..self
            },
        }
    }
}

impl PilotCore {
    /// The camera's mount and lights now.
    pub fn camera(&self) -> CameraSetting {
        self.camera
    }

    pub(super) fn camera_step(&mut self, s: CameraStep) {
        let before = self.camera;
        self.camera = before.step(s);
        if self.camera != before {
            let c = self.camera;
            self.event(
                Level::Info,
                format!(
                    "camera tilt {:+.0}°, lights {:.0} %",
                    c.tilt_rad.to_degrees(),
                    c.lights * 100.0
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_steps_stop_at_the_mounts_45_degrees_and_lights_at_full() {
        let mut c = CameraSetting::default();
        for _ in 0..20 {
            c = c.step(CameraStep::TiltDown);
        }
        assert!((c.tilt_rad + TILT_LIMIT_RAD).abs() < 1e-12);
        c = c.step(CameraStep::TiltCenter);
        assert_eq!(c.tilt_rad, 0.0);
        c = c.step(CameraStep::TiltUp);
        assert!((c.tilt_rad.to_degrees() - 5.0).abs() < 1e-9);
        for _ in 0..12 {
            c = c.step(CameraStep::Brighter);
        }
        assert_eq!(c.lights, 1.0);
        c = c.step(CameraStep::Dimmer);
        assert_eq!(c.lights, 0.875);
    }
}
