//! ArduSub's camera mount and lights as its joystick buttons drive them, and what it reports of
//! them (the `CamTilt` and `Lights1` NAMED_VALUE_FLOATs).
//!
//! Observed on real ArduSub SITL (`../shared/ardusub`, 4.7.0-dev, `sub-6dof.parm`, pymavlink as
//! the ground station, 2026-12-23): the mount tilt is on SERVO10 (`SERVO10_FUNCTION` 7), in RC
//! targeting (`MNT1_DEFLT_MODE` 3) with `MNT1_RC_RATE` 30 °/s over `MNT1_PITCH_MIN` −90° ..
//! `MNT1_PITCH_MAX` 20°. Holding `mount_tilt_up` drove SERVO10 from 1754 µs (0°) to 1900 µs
//! (+20°) within a second and `CamTilt` from 0.1825 to 0.0; holding `mount_tilt_down` for 3 s
//! moved it to 1268 µs (≈ 29 °/s), releasing stopped it, `mount_center` returned it to 1754 µs
//! at once. `CamTilt` = 1 − (n/2 + 0.5) with n the servo's normalised output (PWM − trim over
//! half its range), i.e. 1 − (PWM − 1100)/800: 0 looks fully up, 1 fully down. It is sent with
//! `CamPan`, `TetherTrn`, `Lights1`, `Lights2`, `PilotGain`, `InputHold`, `RollPitch` and
//! `RFTarget` in the EXTENDED_STATUS stream. `JS_LIGHTS_STEPS` is 8.

use super::ParamSet;

/// The RC/servo range the mount and the lights are driven over, µs.
const PWM_MIN_US: f64 = 1100.0;
/// Its top.
const PWM_MAX_US: f64 = 1900.0;

/// Which way a held tilt button drives the mount.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TiltDrive {
    /// No tilt button held (ArduSub's `cam_tilt` override back at 1500).
    #[default]
    Still,
    /// `mount_tilt_up` held.
    Up,
    /// `mount_tilt_down` held.
    Down,
}

/// The mount's tilt and the lights' output now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// Tilt, degrees, positive up (MAVLink mount pitch).
    pub tilt_deg: f64,
    /// The held tilt button.
    pub drive: TiltDrive,
    /// Lights 1 output, µs (1100 off .. 1900 full).
    pub lights1_us: f64,
}

impl Default for Mount {
    /// Level, still, lights at their RC trim (1500 µs: ArduSub starts `lights1` there).
    fn default() -> Self {
        Mount {
            tilt_deg: 0.0,
            drive: TiltDrive::Still,
            lights1_us: 1500.0,
        }
    }
}

impl Mount {
    /// After `dt_s` seconds: the tilt moves at `MNT1_RC_RATE` (°/s) while a tilt button is
    /// held, within [`MNT1_PITCH_MIN`, `MNT1_PITCH_MAX`].
    pub fn advance(&mut self, dt_s: f64, params: &ParamSet) {
        let rate = f64::from(params.get("MNT1_RC_RATE"));
        let sign = match self.drive {
            TiltDrive::Still => 0.0,
            TiltDrive::Up => 1.0,
            TiltDrive::Down => -1.0,
        };
        let (lo, hi) = pitch_range_deg(params);
        self.tilt_deg = (self.tilt_deg + sign * rate * dt_s).clamp(lo, hi);
    }

    /// `mount_center`: level at once.
    pub fn center(&mut self) {
        self.tilt_deg = 0.0;
    }

    /// `lights1_brighter` (`up`) or `lights1_dimmer`: one step of (max − min)/`JS_LIGHTS_STEPS`.
    pub fn step_lights(&mut self, up: bool, params: &ParamSet) {
        let step = (PWM_MAX_US - PWM_MIN_US) / f64::from(params.get("JS_LIGHTS_STEPS"));
        let by = if up { step } else { -step };
        self.lights1_us = (self.lights1_us + by).clamp(PWM_MIN_US, PWM_MAX_US);
    }

    /// The tilt servo's PWM: the pitch range mapped linearly onto 1100..1900 µs.
    pub fn tilt_pwm_us(&self, params: &ParamSet) -> u16 {
        let (lo, hi) = pitch_range_deg(params);
        (PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * (self.tilt_deg - lo) / (hi - lo)) as u16
    }

    /// `CamTilt` as ArduSub sends it: 1 − (PWM − 1100)/800 (0 up, 1 down).
    pub fn cam_tilt(&self, params: &ParamSet) -> f32 {
        let pwm = f64::from(self.tilt_pwm_us(params));
        (1.0 - (pwm - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US)) as f32
    }

    /// `Lights1`: the output's level, (PWM − 1100)/800.
    pub fn lights1(&self) -> f32 {
        ((self.lights1_us - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US)) as f32
    }
}

/// (`MNT1_PITCH_MIN`, `MNT1_PITCH_MAX`), degrees: their ranges keep min < 0 < max.
fn pitch_range_deg(params: &ParamSet) -> (f64, f64) {
    (
        f64::from(params.get("MNT1_PITCH_MIN")),
        f64::from(params.get("MNT1_PITCH_MAX")),
    )
}

/// The tilt (degrees, positive up) a mount servo's PWM gives over the pitch range
/// [`lo_deg`, `hi_deg`]: the inverse of [`Mount::tilt_pwm_us`], for a physics that sees only
/// the servo (ArduSub SITL's JSON packets). PWM 0 (an unassigned channel) is None.
pub fn tilt_deg_from_pwm(pwm_us: u16, lo_deg: f64, hi_deg: f64) -> Option<f64> {
    if pwm_us == 0 {
        return None;
    }
    let f = ((f64::from(pwm_us) - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US)).clamp(0.0, 1.0);
    Some(lo_deg + f * (hi_deg - lo_deg))
}

/// The lights' level (0..1) of a lights output's PWM; PWM 0 (unassigned) is None.
pub fn lights_from_pwm(pwm_us: u16) -> Option<f32> {
    if pwm_us == 0 {
        return None;
    }
    Some(((f64::from(pwm_us) - PWM_MIN_US) / (PWM_MAX_US - PWM_MIN_US)).clamp(0.0, 1.0) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sitl_params() -> ParamSet {
        let mut p = ParamSet::default();
        p.set("MNT1_PITCH_MIN", -90.0).unwrap();
        p.set("MNT1_PITCH_MAX", 20.0).unwrap();
        p
    }

    #[test]
    fn centre_reports_what_ardusub_sitl_reported_with_its_default_range() {
        // SITL: SERVO10 1754 µs and CamTilt 0.1825 at 0°; 1900 µs and 0.0 fully up.
        let p = sitl_params();
        let mut m = Mount::default();
        assert_eq!(m.tilt_pwm_us(&p), 1754);
        assert!((m.cam_tilt(&p) - 0.1825).abs() < 1e-6);
        m.drive = TiltDrive::Up;
        for _ in 0..100 {
            m.advance(0.01, &p);
        }
        assert_eq!(m.tilt_deg, 20.0);
        assert_eq!(m.tilt_pwm_us(&p), 1900);
        assert_eq!(m.cam_tilt(&p), 0.0);
    }

    #[test]
    fn a_held_tilt_button_moves_the_mount_at_its_rc_rate_and_stops_at_the_range() {
        let p = ParamSet::default();
        let mut m = Mount {
            drive: TiltDrive::Down,
            ..Mount::default()
        };
        for _ in 0..100 {
            m.advance(0.01, &p);
        }
        assert!((m.tilt_deg + 30.0).abs() < 1e-9, "{}", m.tilt_deg);
        // −30° of ±45°: PWM 1100 + 800·15/90 = 1233, CamTilt 1 − 133/800.
        assert_eq!(m.tilt_pwm_us(&p), 1233);
        assert!((m.cam_tilt(&p) - (1.0 - 133.0 / 800.0) as f32).abs() < 1e-6);
        for _ in 0..100 {
            m.advance(0.01, &p);
        }
        assert_eq!(m.tilt_deg, -45.0);
        m.drive = TiltDrive::Still;
        m.advance(1.0, &p);
        assert_eq!(m.tilt_deg, -45.0);
        m.center();
        assert_eq!(m.tilt_deg, 0.0);
        assert_eq!(m.cam_tilt(&p), 0.5);
    }

    #[test]
    fn lights_step_by_an_eighth_from_their_trim_and_stop_at_the_ends() {
        let p = ParamSet::default();
        let mut m = Mount::default();
        assert_eq!(m.lights1(), 0.5);
        m.step_lights(true, &p);
        assert_eq!(m.lights1_us, 1600.0);
        assert_eq!(m.lights1(), 0.625);
        for _ in 0..10 {
            m.step_lights(false, &p);
        }
        assert_eq!(m.lights1_us, 1100.0);
        assert_eq!(m.lights1(), 0.0);
    }

    #[test]
    fn a_servo_pwm_maps_back_to_the_tilt_it_was_made_from() {
        let p = sitl_params();
        for tilt in [-90.0, -45.0, -12.5, 0.0, 20.0] {
            let m = Mount {
                tilt_deg: tilt,
                ..Mount::default()
            };
            let back = tilt_deg_from_pwm(m.tilt_pwm_us(&p), -90.0, 20.0).unwrap();
            // The servo's whole microseconds: 110°/800 µs per step.
            assert!((back - tilt).abs() <= 110.0 / 800.0, "{tilt} → {back}");
        }
        assert_eq!(tilt_deg_from_pwm(0, -90.0, 20.0), None);
        assert_eq!(lights_from_pwm(1500), Some(0.5));
        assert_eq!(lights_from_pwm(0), None);
    }
}
