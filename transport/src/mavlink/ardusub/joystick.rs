//! ArduSub's joystick buttons (`JSButton::button_function_t`, `BTNn_FUNCTION`): the default
//! layout, gain steps, trims, input hold and the roll/pitch toggle.

use super::*;

/// A button function of ArduSub's (`JSButton::button_function_t`) that its default layout uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum JsFn {
    None,
    Shift,
    Arm,
    Disarm,
    ModeManual,
    ModeStabilize,
    ModeDepthHold,
    MountCenter,
    MountTiltUp,
    MountTiltDown,
    MountPanLeft,
    MountPanRight,
    Lights1Brighter,
    Lights1Dimmer,
    GainInc,
    GainDec,
    TrimPitchInc,
    TrimPitchDec,
    TrimRollInc,
    TrimRollDec,
    InputHoldSet,
    RollPitchToggle,
}

impl JsFn {
    /// ArduSub's name (`k_…` without the prefix).
    pub fn name(self) -> &'static str {
        match self {
            JsFn::None => "none",
            JsFn::Shift => "shift",
            JsFn::Arm => "arm",
            JsFn::Disarm => "disarm",
            JsFn::ModeManual => "mode_manual",
            JsFn::ModeStabilize => "mode_stabilize",
            JsFn::ModeDepthHold => "mode_depth_hold",
            JsFn::MountCenter => "mount_center",
            JsFn::MountTiltUp => "mount_tilt_up",
            JsFn::MountTiltDown => "mount_tilt_down",
            JsFn::MountPanLeft => "mount_pan_left",
            JsFn::MountPanRight => "mount_pan_right",
            JsFn::Lights1Brighter => "lights1_brighter",
            JsFn::Lights1Dimmer => "lights1_dimmer",
            JsFn::GainInc => "gain_inc",
            JsFn::GainDec => "gain_dec",
            JsFn::TrimPitchInc => "trim_pitch_inc",
            JsFn::TrimPitchDec => "trim_pitch_dec",
            JsFn::TrimRollInc => "trim_roll_inc",
            JsFn::TrimRollDec => "trim_roll_dec",
            JsFn::InputHoldSet => "input_hold_set",
            JsFn::RollPitchToggle => "roll_pitch_toggle",
        }
    }
}

/// ArduSub's default button functions, (function, shifted function) for buttons 0..15
/// (`Sub::default_js_buttons`, ArduSub/joystick.cpp).
pub const DEFAULT_JS_BUTTONS: [(JsFn, JsFn); 16] = [
    (JsFn::None, JsFn::None),
    (JsFn::ModeManual, JsFn::None),
    (JsFn::ModeDepthHold, JsFn::None),
    (JsFn::ModeStabilize, JsFn::None),
    (JsFn::Disarm, JsFn::None),
    (JsFn::Shift, JsFn::None),
    (JsFn::Arm, JsFn::None),
    (JsFn::MountCenter, JsFn::None),
    (JsFn::InputHoldSet, JsFn::None),
    (JsFn::MountTiltDown, JsFn::MountPanLeft),
    (JsFn::MountTiltUp, JsFn::MountPanRight),
    (JsFn::GainInc, JsFn::TrimPitchDec),
    (JsFn::GainDec, JsFn::TrimPitchInc),
    (JsFn::Lights1Dimmer, JsFn::TrimRollDec),
    (JsFn::Lights1Brighter, JsFn::TrimRollInc),
    (JsFn::None, JsFn::None),
];

/// ArduSub's joystick state between MANUAL_CONTROL messages (the file-scope variables of
/// joystick.cpp): trims, input hold, the roll/pitch flag, the buttons held.
#[derive(Debug, Clone, PartialEq)]
pub struct Joystick {
    /// Pitch and roll trim, µs.
    pub pitch_trim: i16,
    /// Roll trim, µs.
    pub roll_trim: i16,
    /// Input hold of x, y, z (stick units, z about 500).
    pub x_trim: i16,
    /// See `x_trim`.
    pub y_trim: i16,
    /// See `x_trim`.
    pub z_trim: i16,
    /// The sticks went back to neutral since the input hold was set.
    pub controls_reset: bool,
    /// The right stick flies pitch and roll (k_roll_pitch_toggle).
    pub roll_pitch: bool,
    /// Buttons held in the previous message.
    pub buttons_prev: u32,
    last: (i16, i16, i16),
}

impl Default for Joystick {
    fn default() -> Self {
        Joystick {
            pitch_trim: 0,
            roll_trim: 0,
            x_trim: 0,
            y_trim: 0,
            z_trim: 0,
            controls_reset: true,
            roll_pitch: false,
            buttons_prev: 0,
            last: (0, 500, 0),
        }
    }
}

/// What a button press asks of the vehicle beyond the joystick state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JsEffect {
    /// Nothing more.
    None,
    /// Arm.
    Arm,
    /// Disarm.
    Disarm,
    /// Enter this mode.
    Mode(SubMode),
    /// The pilot gain is now this (say "#Gain is NN%").
    Gain(f64),
    /// Say this (ArduSub's STATUSTEXT for the function).
    Say(&'static str),
    /// A function the simulator has no hardware for (camera mount, lights).
    NoHardware(JsFn),
}

impl Joystick {
    /// ArduSub's transform_manual_control_to_rc_override after its button handling: RC
    /// channels 1..6 (pitch, roll, throttle, yaw, forward, lateral) from the sticks at pilot
    /// gain `gain`, with the trims, the input hold and the roll/pitch flag.
    pub fn rc_channels(&mut self, sticks: &Sticks, gain: f64) -> [u16; 6] {
        let (x, y, z, r) = (
            i32::from(sticks.x),
            i32::from(sticks.y),
            i32::from(sticks.z),
            i32::from(sticks.r),
        );
        let rpy = 0.4 * gain;
        let thr = 0.8 * gain;
        let base = 1500.0 - 500.0 * thr;
        if self.roll_pitch {
            self.pitch_trim = (-f64::from(x) * rpy) as i16;
            self.roll_trim = (f64::from(y) * rpy) as i16;
        }
        let (x_tot, y_tot, z_tot) = if !self.controls_reset {
            self.controls_reset = (z - 500).abs() < 50 && y.abs() < 50 && x.abs() < 50;
            (
                i32::from(self.x_trim),
                i32::from(self.y_trim),
                i32::from(self.z_trim) + 500,
            )
        } else {
            (
                x + i32::from(self.x_trim),
                y + i32::from(self.y_trim),
                z + i32::from(self.z_trim),
            )
        };
        let ch = |v: f64| v.clamp(1100.0, 1900.0) as u16;
        let (fwd, lat) = if self.roll_pitch {
            (f64::from(self.x_trim), f64::from(self.y_trim))
        } else {
            (f64::from(x_tot), f64::from(y_tot))
        };
        self.last = (sticks.x, sticks.z, sticks.y);
        [
            ch(f64::from(sticks.s) + f64::from(self.pitch_trim) + 1500.0),
            ch(f64::from(sticks.t) + f64::from(self.roll_trim) + 1500.0),
            ch(f64::from(z_tot) * thr + base),
            ch(f64::from(r) * rpy + 1500.0),
            ch(fwd * rpy + 1500.0),
            ch(lat * rpy + 1500.0),
        ]
    }

    /// The buttons of a MANUAL_CONTROL (`buttons | buttons2 << 16`), before its sticks: each
    /// button down runs its function (shifted while a shift button is down) with `held` set
    /// when it was down in the previous message too, as ArduSub's handle_jsbutton_press.
    /// Returns what the vehicle must do, per function run.
    pub fn buttons(
        &mut self,
        all: u32,
        gain: &mut f64,
        gains: (f64, f64, u32),
        armed: bool,
    ) -> Vec<(u8, JsFn, JsEffect)> {
        let layout = |i: usize| {
            DEFAULT_JS_BUTTONS
                .get(i)
                .copied()
                .unwrap_or((JsFn::None, JsFn::None))
        };
        let shift = (0..32).any(|i| all & (1 << i) != 0 && layout(i).0 == JsFn::Shift);
        let mut out = Vec::new();
        for i in 0..32u8 {
            if all & (1 << i) == 0 {
                continue;
            }
            let held = self.buttons_prev & (1 << i) != 0;
            let (f, sf) = layout(usize::from(i));
            let f = if shift { sf } else { f };
            let e = self.press(f, held, gain, gains, armed);
            if !held {
                out.push((i, f, e));
            }
        }
        self.buttons_prev = all;
        out
    }

    fn press(
        &mut self,
        f: JsFn,
        held: bool,
        gain: &mut f64,
        (min, max, steps): (f64, f64, u32),
        armed: bool,
    ) -> JsEffect {
        let step = |g: f64, dir: f64| {
            if steps <= 1 {
                g
            } else {
                (g + dir * (max - min) / f64::from(steps - 1)).clamp(min, max)
            }
        };
        match f {
            JsFn::None | JsFn::Shift => JsEffect::None,
            JsFn::Arm => JsEffect::Arm,
            JsFn::Disarm => JsEffect::Disarm,
            JsFn::ModeManual => JsEffect::Mode(SubMode::Manual),
            JsFn::ModeStabilize => JsEffect::Mode(SubMode::Stabilize),
            JsFn::ModeDepthHold => JsEffect::Mode(SubMode::AltHold),
            JsFn::GainInc | JsFn::GainDec if held => JsEffect::None,
            JsFn::GainInc => {
                *gain = step(*gain, 1.0);
                JsEffect::Gain(*gain)
            }
            JsFn::GainDec => {
                *gain = step(*gain, -1.0);
                JsEffect::Gain(*gain)
            }
            // Trims repeat while held (ArduSub does not check `held` for them).
            JsFn::TrimPitchInc => {
                self.pitch_trim = (self.pitch_trim + 10).clamp(-200, 200);
                JsEffect::None
            }
            JsFn::TrimPitchDec => {
                self.pitch_trim = (self.pitch_trim - 10).clamp(-200, 200);
                JsEffect::None
            }
            JsFn::TrimRollInc => {
                self.roll_trim = (self.roll_trim + 10).clamp(-200, 200);
                JsEffect::None
            }
            JsFn::TrimRollDec => {
                self.roll_trim = (self.roll_trim - 10).clamp(-200, 200);
                JsEffect::None
            }
            JsFn::InputHoldSet if !armed || held => JsEffect::None,
            JsFn::InputHoldSet => {
                let (x, z, y) = self.last;
                let was = self.x_trim != 0 || self.y_trim != 0 || self.z_trim != 0;
                self.z_trim = if (z - 500).abs() > 50 { z - 500 } else { 0 };
                self.x_trim = if x.abs() > 50 { x } else { 0 };
                self.y_trim = if y.abs() > 50 { y } else { 0 };
                let engaged = self.x_trim != 0 || self.y_trim != 0 || self.z_trim != 0;
                self.controls_reset = !engaged;
                if engaged {
                    JsEffect::Say("#Input Hold Set")
                } else if was {
                    JsEffect::Say("#Input Hold Disabled")
                } else {
                    JsEffect::None
                }
            }
            JsFn::RollPitchToggle if held => JsEffect::None,
            JsFn::RollPitchToggle => {
                self.roll_pitch = !self.roll_pitch;
                JsEffect::Say(if self.roll_pitch {
                    "#Attitude Control"
                } else {
                    "#Movement Control"
                })
            }
            other => JsEffect::NoHardware(other),
        }
    }
}
