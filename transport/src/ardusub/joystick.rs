//! The simulated ArduSub's joystick state between MANUAL_CONTROL messages, on the one joystick
//! model of [`tether_autopilot::joystick`] (the button functions, the default layout, the gain
//! and trim steps, the input hold), in MANUAL_CONTROL's units and RC microseconds.

use tether_autopilot::joystick::{
    ButtonFunction, DEFAULT_BUTTONS, HoldChange, InputHold, PilotGain, TRIM_MAX_US, TRIM_STEP_US,
    trim_stepped,
};

use super::*;

/// ArduSub's joystick state between MANUAL_CONTROL messages (the file-scope variables of
/// joystick.cpp): trims, input hold, the roll/pitch flag, the buttons held.
#[derive(Debug, Clone, PartialEq)]
pub struct Joystick {
    /// Pitch trim, µs.
    pub pitch_trim: i16,
    /// Roll trim, µs.
    pub roll_trim: i16,
    /// Input hold of x, y and z − 500 (MANUAL_CONTROL units).
    pub hold: InputHold,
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
            hold: InputHold::MANUAL_CONTROL,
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
    /// `mount_center`: the camera level.
    MountCenter,
    /// `lights1_brighter` (true) or `lights1_dimmer`.
    Lights1(bool),
    /// A function the simulator has no hardware for (the mount's pan: the BlueROV2 has none).
    NoHardware(ButtonFunction),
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
        let [x_tot, y_tot, z_tot] =
            self.hold
                .advance([f64::from(x), f64::from(y), f64::from(z - 500)]);
        let z_tot = z_tot + 500.0;
        let ch = |v: f64| v.clamp(1100.0, 1900.0) as u16;
        let (fwd, lat) = if self.roll_pitch {
            (self.hold.held[0], self.hold.held[1])
        } else {
            (x_tot, y_tot)
        };
        self.last = (sticks.x, sticks.z, sticks.y);
        [
            ch(f64::from(sticks.s) + f64::from(self.pitch_trim) + 1500.0),
            ch(f64::from(sticks.t) + f64::from(self.roll_trim) + 1500.0),
            ch(z_tot * thr + base),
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
        gains: &PilotGain,
        armed: bool,
    ) -> Vec<(u8, ButtonFunction, JsEffect)> {
        let mut out = Vec::new();
        for (i, f) in functions(all) {
            let held = self.buttons_prev & (1 << i) != 0;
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
        f: ButtonFunction,
        held: bool,
        gain: &mut f64,
        gains: &PilotGain,
        armed: bool,
    ) -> JsEffect {
        use ButtonFunction as F;
        let trim = |t: i16, by: f64| trim_stepped(f64::from(t), by, TRIM_MAX_US) as i16;
        match f {
            F::None | F::Shift => JsEffect::None,
            F::Arm => JsEffect::Arm,
            F::Disarm => JsEffect::Disarm,
            F::ModeManual => JsEffect::Mode(SubMode::Manual),
            F::ModeStabilize => JsEffect::Mode(SubMode::Stabilize),
            F::ModeDepthHold => JsEffect::Mode(SubMode::AltHold),
            F::GainInc | F::GainDec if held => JsEffect::None,
            F::GainInc | F::GainDec => {
                *gain = gains.stepped(*gain, f == F::GainInc);
                JsEffect::Gain(*gain)
            }
            // Trims repeat while held (ArduSub does not check `held` for them).
            F::TrimPitchInc => {
                self.pitch_trim = trim(self.pitch_trim, TRIM_STEP_US);
                JsEffect::None
            }
            F::TrimPitchDec => {
                self.pitch_trim = trim(self.pitch_trim, -TRIM_STEP_US);
                JsEffect::None
            }
            F::TrimRollInc => {
                self.roll_trim = trim(self.roll_trim, TRIM_STEP_US);
                JsEffect::None
            }
            F::TrimRollDec => {
                self.roll_trim = trim(self.roll_trim, -TRIM_STEP_US);
                JsEffect::None
            }
            F::InputHoldSet if !armed || held => JsEffect::None,
            F::InputHoldSet => {
                let (x, z, y) = self.last;
                match self
                    .hold
                    .set([f64::from(x), f64::from(y), f64::from(z - 500)])
                {
                    HoldChange::Set => JsEffect::Say("#Input Hold Set"),
                    HoldChange::Released => JsEffect::Say("#Input Hold Disabled"),
                    HoldChange::Unchanged => JsEffect::None,
                }
            }
            F::RollPitchToggle if held => JsEffect::None,
            F::RollPitchToggle => {
                self.roll_pitch = !self.roll_pitch;
                JsEffect::Say(if self.roll_pitch {
                    "#Attitude Control"
                } else {
                    "#Movement Control"
                })
            }
            // tether's own functions are not in ArduSub's layout; a custom one would land here.
            F::RollPitchHold | F::StationKeep | F::NextController => JsEffect::None,
            F::MountCenter if held => JsEffect::None,
            F::MountCenter => JsEffect::MountCenter,
            // The tilt moves while held: see [`Joystick::tilt_drive`].
            F::MountTiltUp | F::MountTiltDown => JsEffect::None,
            F::Lights1Brighter | F::Lights1Dimmer if held => JsEffect::None,
            F::Lights1Brighter | F::Lights1Dimmer => JsEffect::Lights1(f == F::Lights1Brighter),
            other => JsEffect::NoHardware(other),
        }
    }

    /// Which way the buttons held now drive the camera mount (ArduSub's `cam_tilt` override:
    /// 1900 while `mount_tilt_up` is held, 1100 while `mount_tilt_down` is, else 1500).
    pub fn tilt_drive(&self) -> TiltDrive {
        let mut drive = TiltDrive::Still;
        for (_, f) in functions(self.buttons_prev) {
            match f {
                ButtonFunction::MountTiltUp => drive = TiltDrive::Up,
                ButtonFunction::MountTiltDown => drive = TiltDrive::Down,
                _ => {}
            }
        }
        drive
    }
}

/// The buttons down in `all` (`buttons | buttons2 << 16`) with the function each runs in
/// ArduSub's default layout (the shifted one while a shift button is down).
fn functions(all: u32) -> impl Iterator<Item = (u8, ButtonFunction)> {
    let layout = |i: usize| {
        DEFAULT_BUTTONS
            .get(i)
            .copied()
            .unwrap_or((ButtonFunction::None, ButtonFunction::None))
    };
    let shift = (0..32).any(|i| all & (1 << i) != 0 && layout(i).0 == ButtonFunction::Shift);
    (0..32u8)
        .filter(move |i| all & (1 << i) != 0)
        .map(move |i| {
            let (f, sf) = layout(usize::from(i));
            (i, if shift { sf } else { f })
        })
}
