//! ArduSub's conventions as pure functions (no I/O, no clock): flight modes, MANUAL_CONTROL →
//! RC channels (ArduSub/joystick.cpp), the `vectored_6dof` mixer of the BlueROV2 Heavy
//! (libraries/AP_Motors/AP_Motors6DOF.cpp), the map from ArduSub's motors M1..M8 to the thesis's
//! thrusters T1..T8, and the parameters tether's simulated ArduSub honours.
//!
//! Both sides use this module: `tether sim --mavlink` turns MANUAL_CONTROL into PWM exactly as
//! ArduSub does, and the console turns the autopilot's normalised wrench into the MANUAL_CONTROL
//! that makes ArduSub's mixer produce it.

use nalgebra::{Matrix6, Vector6};
use tether_plant::{Matrix6x8, Params, Vector8};

/// What ArduSub's side of the link refuses: a MANUAL_CONTROL out of range, a vehicle geometry
/// its motor layout cannot drive, a parameter it does not have or cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArduSubError {
    /// A MANUAL_CONTROL axis outside its range (the message must not move the vehicle).
    #[error("{axis} = {value} outside {lo}..1000")]
    StickOutOfRange {
        /// The axis (`x`, `y`, `z`, `r`, `s`, `t`).
        axis: &'static str,
        /// The value sent.
        value: i16,
        /// The axis's lower bound (−1000, or 0 for the throttle z).
        lo: i16,
    },
    /// No thruster of the geometry points like one of ArduSub's motors.
    #[error("no thruster matches ArduSub motor M{motor} (factors {factors:?})")]
    NoMotorMatch {
        /// The motor, 1-based.
        motor: usize,
        /// Its mixer factors (roll, pitch, yaw, throttle, forward, lateral).
        factors: [f64; 6],
    },
    /// Two of ArduSub's motors match the same thruster.
    #[error("ArduSub motors M{first} and M{second} both match thruster T{thruster}")]
    MotorsShareThruster {
        /// The first motor, 1-based.
        first: usize,
        /// The second motor, 1-based.
        second: usize,
        /// The thruster, 1-based.
        thruster: usize,
    },
    /// The mixer's wrench matrix is singular on this geometry.
    #[error("ArduSub's mixer cannot give every wrench on this vehicle")]
    MixerSingular,
    /// A parameter this vehicle does not have.
    #[error("unknown parameter {0:?}")]
    UnknownParameter(String),
    /// A parameter value outside its range (or not finite).
    #[error("{name} = {value}: expected {min}..{max}")]
    ParameterOutOfRange {
        /// The parameter.
        name: String,
        /// The value sent.
        value: f32,
        /// Its range.
        min: f32,
        /// Its range.
        max: f32,
    },
    /// A fractional value for an integer parameter.
    #[error("{name} = {value}: expected a whole number")]
    ParameterNotWhole {
        /// The parameter.
        name: String,
        /// The value sent.
        value: f32,
    },
}

/// ArduSub's flight modes (ArduSub/mode.h), `custom_mode` of HEARTBEAT and SET_MODE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SubMode {
    /// Attitude held, pilot translates (0).
    Stabilize,
    /// Rate control (1).
    Acro,
    /// Depth and attitude held (2).
    AltHold,
    /// Mission (3).
    Auto,
    /// Position targets from the GCS (4).
    Guided,
    /// Circle (7).
    Circle,
    /// Go to the surface (9).
    Surface,
    /// Position hold (16).
    PosHold,
    /// Pass-through: sticks straight to the mixer (19).
    Manual,
}

impl SubMode {
    /// Every mode.
    pub const ALL: [SubMode; 9] = [
        SubMode::Stabilize,
        SubMode::Acro,
        SubMode::AltHold,
        SubMode::Auto,
        SubMode::Guided,
        SubMode::Circle,
        SubMode::Surface,
        SubMode::PosHold,
        SubMode::Manual,
    ];

    /// The `custom_mode` number.
    pub fn number(self) -> u32 {
        match self {
            SubMode::Stabilize => 0,
            SubMode::Acro => 1,
            SubMode::AltHold => 2,
            SubMode::Auto => 3,
            SubMode::Guided => 4,
            SubMode::Circle => 7,
            SubMode::Surface => 9,
            SubMode::PosHold => 16,
            SubMode::Manual => 19,
        }
    }

    /// The mode of a `custom_mode` number.
    pub fn from_number(n: u32) -> Option<SubMode> {
        SubMode::ALL.into_iter().find(|m| m.number() == n)
    }

    /// The name ground stations show (MAVProxy's and QGroundControl's spelling).
    pub fn name(self) -> &'static str {
        match self {
            SubMode::Stabilize => "STABILIZE",
            SubMode::Acro => "ACRO",
            SubMode::AltHold => "ALT_HOLD",
            SubMode::Auto => "AUTO",
            SubMode::Guided => "GUIDED",
            SubMode::Circle => "CIRCLE",
            SubMode::Surface => "SURFACE",
            SubMode::PosHold => "POSHOLD",
            SubMode::Manual => "MANUAL",
        }
    }

    /// A mode by name (case-insensitive).
    pub fn from_name(s: &str) -> Option<SubMode> {
        SubMode::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
    }

    /// Needs a position estimate (a DVL) to be entered.
    pub fn needs_position(self) -> bool {
        matches!(
            self,
            SubMode::Auto | SubMode::Guided | SubMode::Circle | SubMode::PosHold
        )
    }
}

/// The six motor inputs of ArduSub's mixer, each −1..1.
pub mod axis {
    /// Roll (+: starboard down).
    pub const ROLL: usize = 0;
    /// Pitch (+: nose up).
    pub const PITCH: usize = 1;
    /// Yaw (+: clockwise seen from above).
    pub const YAW: usize = 2;
    /// Throttle (+: up).
    pub const THROTTLE: usize = 3;
    /// Forward (+: ahead).
    pub const FORWARD: usize = 4;
    /// Lateral (+: to starboard).
    pub const LATERAL: usize = 5;
}

/// `vectored_6dof` motor factors (roll, pitch, yaw, throttle, forward, lateral) of ArduSub's
/// motors M1..M8 (AP_Motors6DOF::setup_motors, SUB_FRAME_VECTORED_6DOF, FRAME_CONFIG 2).
pub const VECTORED_6DOF: [[f64; 6]; 8] = [
    [0.0, 0.0, 1.0, 0.0, -1.0, 1.0],
    [0.0, 0.0, -1.0, 0.0, -1.0, -1.0],
    [0.0, 0.0, -1.0, 0.0, 1.0, 1.0],
    [0.0, 0.0, 1.0, 0.0, 1.0, -1.0],
    [1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
];

/// ArduSub's mixer (AP_Motors6DOF::output_armed_stabilizing_vectored_6dof): per motor the
/// vertical group rpt = roll·R + pitch·P + throttle·T and the horizontal group
/// yfl = yaw·Y + forward·F + lateral·L, each group divided by its largest magnitude when that
/// exceeds 1; out = clamp(rpt/rpt_max + yfl/yfl_max, −1, 1). `inputs` in [`axis`] order, each
/// clamped to −1..1 first. Returns the thrust of M1..M8, −1..1.
pub fn mix(inputs: &[f64; 6]) -> [f64; 8] {
    let a = inputs.map(|x| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    });
    let rpt: [f64; 8] = std::array::from_fn(|i| {
        let f = &VECTORED_6DOF[i];
        a[axis::ROLL] * f[0] + a[axis::PITCH] * f[1] + a[axis::THROTTLE] * f[3]
    });
    let yfl: [f64; 8] = std::array::from_fn(|i| {
        let f = &VECTORED_6DOF[i];
        a[axis::YAW] * f[2] + a[axis::FORWARD] * f[4] + a[axis::LATERAL] * f[5]
    });
    let rpt_max = rpt.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let yfl_max = yfl.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    std::array::from_fn(|i| (rpt[i] / rpt_max + yfl[i] / yfl_max).clamp(-1.0, 1.0))
}

/// PWM of a motor thrust (AP_Motors6DOF::calc_thrust_to_pwm): 1500 + 400·out, µs, 1100..1900.
pub fn motor_pwm_us(out: f64) -> u16 {
    (1500.0 + 400.0 * out.clamp(-1.0, 1.0)).round() as u16
}

/// Motor thrust of a PWM, the inverse of [`motor_pwm_us`] (−1..1).
pub fn motor_out_of_pwm(pwm_us: u16) -> f64 {
    ((f64::from(pwm_us) - 1500.0) / 400.0).clamp(-1.0, 1.0)
}

/// MANUAL_CONTROL as ArduSub reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sticks {
    /// Forward, −1000..1000.
    pub x: i16,
    /// Lateral, −1000..1000.
    pub y: i16,
    /// Throttle, 0..1000, 500 neutral.
    pub z: i16,
    /// Yaw, −1000..1000.
    pub r: i16,
    /// Pitch (extension field `s`), −1000..1000, 0 when absent.
    pub s: i16,
    /// Roll (extension field `t`), −1000..1000, 0 when absent.
    pub t: i16,
    /// Button bits.
    pub buttons: u16,
}

impl Sticks {
    /// Sticks centred (z = 500).
    pub const NEUTRAL: Sticks = Sticks {
        x: 0,
        y: 0,
        z: 500,
        r: 0,
        s: 0,
        t: 0,
        buttons: 0,
    };

    /// A MAVLink MANUAL_CONTROL's axes: INT16_MAX marks an axis invalid (taken as neutral),
    /// anything else outside the ranges is refused (the message must not move the vehicle).
    pub fn from_message(
        x: i16,
        y: i16,
        z: i16,
        r: i16,
        s: Option<i16>,
        t: Option<i16>,
        buttons: u16,
    ) -> Result<Sticks, ArduSubError> {
        let axis = |axis: &'static str, v: i16, lo: i16, neutral: i16| {
            if v == i16::MAX {
                Ok(neutral)
            } else if (lo..=1000).contains(&v) {
                Ok(v)
            } else {
                Err(ArduSubError::StickOutOfRange { axis, value: v, lo })
            }
        };
        Ok(Sticks {
            x: axis("x", x, -1000, 0)?,
            y: axis("y", y, -1000, 0)?,
            z: axis("z", z, 0, 500)?,
            r: axis("r", r, -1000, 0)?,
            s: s.map_or(Ok(0), |v| axis("s", v, -1000, 0))?,
            t: t.map_or(Ok(0), |v| axis("t", v, -1000, 0))?,
            buttons,
        })
    }
}

/// RC channels 1..6 (pitch, roll, throttle, yaw, forward, lateral), µs, from MANUAL_CONTROL at
/// pilot gain `gain` (ArduSub's transform_manual_control_to_rc_override): x, y, r scale by
/// 0.4·gain around 1500; throttle = z·0.8·gain + 1500 − 500·0.8·gain; the pitch (s) and roll
/// (t) extensions are added to 1500 unscaled; each clamped to 1100..1900.
pub fn rc_channels(sticks: &Sticks, gain: f64) -> [u16; 6] {
    let rpy = 0.4 * gain;
    let thr = 0.8 * gain;
    let ch = |v: f64| v.round().clamp(1100.0, 1900.0) as u16;
    [
        ch(1500.0 + f64::from(sticks.s)),
        ch(1500.0 + f64::from(sticks.t)),
        ch(1500.0 - 500.0 * thr + f64::from(sticks.z) * thr),
        ch(1500.0 + f64::from(sticks.r) * rpy),
        ch(1500.0 + f64::from(sticks.x) * rpy),
        ch(1500.0 + f64::from(sticks.y) * rpy),
    ]
}

/// The mixer's inputs ([`axis`] order) in MANUAL mode from RC channels 1..6: each
/// channel's norm_input, (pwm − 1500)/400.
pub fn axis_inputs(rc: &[u16; 6]) -> [f64; 6] {
    let n = |pwm: u16| ((f64::from(pwm) - 1500.0) / 400.0).clamp(-1.0, 1.0);
    let mut a = [0.0; 6];
    a[axis::PITCH] = n(rc[0]);
    a[axis::ROLL] = n(rc[1]);
    a[axis::THROTTLE] = n(rc[2]);
    a[axis::YAW] = n(rc[3]);
    a[axis::FORWARD] = n(rc[4]);
    a[axis::LATERAL] = n(rc[5]);
    a
}

/// The mixer inputs ([`axis`] order) of a normalised BODY wrench [X Y Z K M N] (each −1..1):
/// forward = X, lateral = Y, throttle = −Z (Z is down), roll = K, pitch = M, yaw = N.
pub fn axis_inputs_of_wrench(w: &Vector6<f64>) -> [f64; 6] {
    let mut a = [0.0; 6];
    a[axis::FORWARD] = w[0];
    a[axis::LATERAL] = w[1];
    a[axis::THROTTLE] = -w[2];
    a[axis::ROLL] = w[3];
    a[axis::PITCH] = w[4];
    a[axis::YAW] = w[5];
    a.map(|x| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

/// The normalised BODY wrench of mixer inputs, the inverse of [`axis_inputs_of_wrench`].
pub fn wrench_of_axis_inputs(a: &[f64; 6]) -> Vector6<f64> {
    Vector6::new(
        a[axis::FORWARD],
        a[axis::LATERAL],
        -a[axis::THROTTLE],
        a[axis::ROLL],
        a[axis::PITCH],
        a[axis::YAW],
    )
}

/// The MANUAL_CONTROL that makes ArduSub (MANUAL mode, pilot gain `gain`) feed its mixer the
/// inputs of the normalised wrench `w`: x, y, r = axis·1000/gain and z = 500 + throttle·500/gain,
/// which saturate at |axis| = gain (full stick); s, t = axis·400, not scaled by the gain. The
/// inverse of [`rc_channels`] ∘ [`axis_inputs`] up to rounding and saturation.
pub fn sticks_for_wrench(w: &Vector6<f64>, gain: f64) -> Sticks {
    let a = axis_inputs_of_wrench(w);
    let g = if gain.is_finite() && gain > 0.0 {
        gain
    } else {
        0.5
    };
    let q = |v: f64, lo: f64| v.round().clamp(lo, 1000.0) as i16;
    Sticks {
        x: q(a[axis::FORWARD] * 1000.0 / g, -1000.0),
        y: q(a[axis::LATERAL] * 1000.0 / g, -1000.0),
        z: q(500.0 + a[axis::THROTTLE] * 500.0 / g, 0.0),
        r: q(a[axis::YAW] * 1000.0 / g, -1000.0),
        s: q(a[axis::PITCH] * 400.0, -400.0),
        t: q(a[axis::ROLL] * 400.0, -400.0),
        buttons: 0,
    }
}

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

/// The MANUAL_CONTROL of pilot sticks `w` (normalised BODY wrench, each −1..1), as
/// QGroundControl sends a joystick: x, y, r = w·1000, z = 500 − w_Z·500 (up = −Z), s, t =
/// w·400; the vehicle applies its own gain, trims and input hold.
pub fn pilot_sticks(w: &Vector6<f64>) -> Sticks {
    let c = |x: f64| {
        if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    };
    Sticks {
        x: (c(w[0]) * 1000.0).round() as i16,
        y: (c(w[1]) * 1000.0).round() as i16,
        z: (500.0 - c(w[2]) * 500.0).round() as i16,
        r: (c(w[5]) * 1000.0).round() as i16,
        s: (c(w[4]) * 400.0).round() as i16,
        t: (c(w[3]) * 400.0).round() as i16,
        buttons: 0,
    }
}

/// Which thesis thruster each ArduSub motor drives, and with which sign, found from the
/// geometry: motor Mi's factor row asks for a wrench direction d = [forward, lateral,
/// −throttle, roll, pitch, yaw]; the thruster column ±tⱼ of T (4.58) whose nonzero entries
/// agree in sign with d (and best in direction) is that motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorMap {
    /// Thesis thruster index (0 = T1) of M1..M8.
    pub thruster: [usize; 8],
    /// +1 or −1: the thruster's u for a motor thrust of +1.
    pub sign: [i8; 8],
}

impl MotorMap {
    /// The map for a vehicle with thrust configuration `t` (columns T1..T8); an error when
    /// the geometry does not have one thruster for each of ArduSub's motors.
    pub fn from_geometry(t: &Matrix6x8) -> Result<MotorMap, ArduSubError> {
        let mut thruster = [usize::MAX; 8];
        let mut sign = [0i8; 8];
        for (i, f) in VECTORED_6DOF.iter().enumerate() {
            let d = Vector6::new(f[4], f[5], -f[3], f[0], f[1], f[2]);
            let mut best: Option<(f64, usize, i8)> = None;
            for j in 0..8 {
                let col = t.column(j).into_owned();
                for s in [1i8, -1] {
                    let c = col * f64::from(s);
                    let agrees = (0..6).all(|k| d[k] == 0.0 || (c[k] * d[k] > 1e-6));
                    if !agrees {
                        continue;
                    }
                    let score = c.normalize().dot(&d.normalize());
                    if best.is_none_or(|(b, _, _)| score > b) {
                        best = Some((score, j, s));
                    }
                }
            }
            let Some((_, j, s)) = best else {
                return Err(ArduSubError::NoMotorMatch {
                    motor: i + 1,
                    factors: *f,
                });
            };
            if let Some(k) = thruster.iter().position(|&x| x == j) {
                return Err(ArduSubError::MotorsShareThruster {
                    first: k + 1,
                    second: i + 1,
                    thruster: j + 1,
                });
            }
            thruster[i] = j;
            sign[i] = s;
        }
        Ok(MotorMap { thruster, sign })
    }

    /// Thesis thruster commands u (T1..T8) of motor thrusts M1..M8.
    pub fn thruster_commands(&self, motor_out: &[f64; 8]) -> Vector8 {
        let mut u = Vector8::zeros();
        for i in 0..8 {
            u[self.thruster[i]] = f64::from(self.sign[i]) * motor_out[i];
        }
        u
    }

    /// Motor thrusts M1..M8 of thesis thruster commands u (T1..T8).
    pub fn motor_outputs(&self, u: &Vector8) -> [f64; 8] {
        std::array::from_fn(|i| f64::from(self.sign[i]) * u[self.thruster[i]])
    }
}

/// ArduSub's mixer on a vehicle, linearised: column k is the BODY wrench τ (N, N·m) of a unit
/// mixer input along wrench axis k ([X Y Z K M N] order, mapped by
/// [`axis_inputs_of_wrench`]), τ = T F(u), u = the motor map of `mix`. Exact while no motor
/// saturates and the thrust curve is linear (for T200 the mean of its forward and reverse
/// slopes is used). Not diagonal: ArduSub's forward and lateral inputs drive the horizontal
/// thrusters only, whose offset below the BODY origin (z = 0.085 m on the thesis vehicle) adds
/// roll and pitch moments.
pub fn mixer_wrench_matrix(plant: &Params, map: &MotorMap) -> Matrix6<f64> {
    let curve = plant.thrust_curve();
    let k_n = 0.5 * (curve.max_positive_n() + curve.max_negative_n());
    Matrix6::from_fn(|row, col| {
        let mut e = Vector6::zeros();
        e[col] = 1.0;
        let u = map.thruster_commands(&mix(&axis_inputs_of_wrench(&e)));
        (plant.t() * (u * k_n))[row]
    })
}

/// Turns the console's normalised wrench into the MANUAL_CONTROL that makes ArduSub's mixer
/// produce it on this vehicle: τ = w ∘ `full` (the wrench of full stick, N / N·m), mixer
/// inputs v = B⁻¹ τ ([`mixer_wrench_matrix`]), then [`sticks_for_wrench`]. Each input that asks
/// more than its stick can give (|x|, |y|, |r|, |throttle| ≤ gain, |s|, |t| ≤ 1 of full scale)
/// saturates alone, as a pilot's stick does: a saturated heave leaves yaw its authority.
#[derive(Debug, Clone, PartialEq)]
pub struct WrenchMixer {
    b_inv: Matrix6<f64>,
    full: Vector6<f64>,
}

impl WrenchMixer {
    /// For a vehicle `plant` whose full-stick wrench is `full`; an error when ArduSub's
    /// mixer cannot produce every wrench on this geometry.
    pub fn new(
        plant: &Params,
        map: &MotorMap,
        full: Vector6<f64>,
    ) -> Result<WrenchMixer, ArduSubError> {
        let b = mixer_wrench_matrix(plant, map);
        let b_inv = b.try_inverse().ok_or(ArduSubError::MixerSingular)?;
        Ok(WrenchMixer { b_inv, full })
    }

    /// The mixer inputs (wrench-axis order, each −1..1) for the normalised wrench `w`, each
    /// clamped to what the sticks can give at pilot gain `gain`; and how many were clamped.
    pub fn inputs(&self, w: &Vector6<f64>, gain: f64) -> (Vector6<f64>, usize) {
        let tau = w
            .map(|x| {
                if x.is_finite() {
                    x.clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            })
            .component_mul(&self.full);
        let v = self.b_inv * tau;
        let limit = |i: usize| if i == 3 || i == 4 { 1.0 } else { gain };
        let clamped = (0..6).filter(|&i| v[i].abs() > limit(i)).count();
        (
            Vector6::from_fn(|i, _| v[i].clamp(-limit(i), limit(i))),
            clamped,
        )
    }
}

/// Sticks whose RC channels are whole microseconds on the vehicle, with the fraction carried
/// to the next message (first-order sigma-delta per axis).
///
/// ArduSub turns MANUAL_CONTROL into RC channels of whole µs and those into mixer inputs of
/// 1/400: on the thesis vehicle one step of yaw is 0.076 N·m, more than the model-based PID asks
/// to hold a heading, so a quantised yaw command would sit at zero and let the vehicle coast.
/// Carrying the rounding residual makes the mean over successive messages exact (to 1/400 of a
/// step per message), at a ripple of one step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StickQuantizer {
    /// Residual per RC channel offset (pitch, roll, throttle, yaw, forward, lateral), µs.
    residual: [f64; 6],
}

impl StickQuantizer {
    /// Forgets the residuals (the vehicle was disarmed).
    pub fn reset(&mut self) {
        self.residual = [0.0; 6];
    }

    /// The sticks for mixer inputs `v` (wrench-axis order, see [`axis_inputs_of_wrench`]) at
    /// pilot gain `gain`, each chosen so that [`rc_channels`] gives exactly the whole µs the
    /// residual asks for.
    pub fn sticks(&mut self, v: &Vector6<f64>, gain: f64) -> Sticks {
        let a = axis_inputs_of_wrench(v);
        let g = if gain.is_finite() && gain > 0.0 {
            gain
        } else {
            0.5
        };
        // Desired RC offsets from 1500, µs, in RC channel order (pitch, roll, throttle, yaw,
        // forward, lateral), each within what its stick can reach.
        let reach = [400.0, 400.0, 400.0 * g, 400.0 * g, 400.0 * g, 400.0 * g];
        let want = [
            a[axis::PITCH],
            a[axis::ROLL],
            a[axis::THROTTLE],
            a[axis::YAW],
            a[axis::FORWARD],
            a[axis::LATERAL],
        ];
        let mut q = [0i32; 6];
        for k in 0..6 {
            let d = (want[k] * 400.0).clamp(-reach[k], reach[k]);
            let acc = d + self.residual[k];
            let whole = acc.round().clamp(-reach[k].floor(), reach[k].floor());
            self.residual[k] = (acc - whole).clamp(-1.0, 1.0);
            q[k] = whole as i32;
        }
        // The stick value whose channel rounds to the chosen offset: the nearest, else a
        // neighbour (the scale is 0.4·gain or 0.8·gain µs per count).
        let pick = |offset: i32, per_count: f64, centre: f64, lo: f64| -> i16 {
            let want = f64::from(offset);
            let guess = (want / per_count).round();
            let hits = |c: f64| (c * per_count).round() == want;
            let c = [guess, guess - 1.0, guess + 1.0, guess - 2.0, guess + 2.0]
                .into_iter()
                .find(|&c| hits(c) && (lo..=1000.0).contains(&(c + centre)))
                .unwrap_or(guess);
            (c + centre).clamp(lo, 1000.0) as i16
        };
        let rpy = 0.4 * g;
        let thr = 0.8 * g;
        Sticks {
            s: q[0].clamp(-400, 400) as i16,
            t: q[1].clamp(-400, 400) as i16,
            z: pick(q[2], thr, 500.0, 0.0),
            r: pick(q[3], rpy, 0.0, -1000.0),
            x: pick(q[4], rpy, 0.0, -1000.0),
            y: pick(q[5], rpy, 0.0, -1000.0),
            buttons: 0,
        }
    }
}

/// How a parameter's value is typed on the wire (PARAM_VALUE.param_type).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// MAV_PARAM_TYPE_INT8 (ArduPilot's AP_Int8).
    Int8,
    /// MAV_PARAM_TYPE_INT16.
    Int16,
    /// MAV_PARAM_TYPE_REAL32.
    Real32,
}

/// One parameter tether's simulated ArduSub honours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamDef {
    /// Name (≤ 16 characters).
    pub name: &'static str,
    /// Default (ArduSub's).
    pub default: f32,
    /// Smallest accepted value.
    pub min: f32,
    /// Largest accepted value.
    pub max: f32,
    /// Wire type.
    pub kind: ParamKind,
    /// What it does.
    pub doc: &'static str,
}

/// The parameters of `tether sim --mavlink`, with ArduSub's defaults (ArduSub/Parameters.cpp).
pub const PARAMS: [ParamDef; 11] = [
    ParamDef {
        name: "FS_GCS_ENABLE",
        default: 2.0,
        min: 0.0,
        max: 3.0,
        kind: ParamKind::Int8,
        doc: "GCS failsafe: 0 off, 1 warn only, 2 disarm, 3 depth hold (ALT_HOLD)",
    },
    ParamDef {
        name: "FS_GCS_TIMEOUT",
        default: 5.0,
        min: 0.1,
        max: 120.0,
        kind: ParamKind::Real32,
        doc: "seconds without GCS contact (heartbeat, MANUAL_CONTROL) before the GCS failsafe",
    },
    ParamDef {
        name: "FS_PILOT_INPUT",
        default: 2.0,
        min: 0.0,
        max: 2.0,
        kind: ParamKind::Int8,
        doc: "pilot input failsafe: 0 off, 1 warn only, 2 disarm (sticks go neutral first)",
    },
    ParamDef {
        name: "FS_PILOT_TIMEOUT",
        default: 3.0,
        min: 0.1,
        max: 3.0,
        kind: ParamKind::Real32,
        doc: "seconds without MANUAL_CONTROL before the pilot input failsafe",
    },
    ParamDef {
        name: "JS_GAIN_DEFAULT",
        default: 0.5,
        min: 0.1,
        max: 1.0,
        kind: ParamKind::Real32,
        doc: "pilot gain at start (scales x, y, z, r of MANUAL_CONTROL)",
    },
    ParamDef {
        name: "JS_GAIN_MIN",
        default: 0.25,
        min: 0.1,
        max: 0.8,
        kind: ParamKind::Real32,
        doc: "smallest pilot gain",
    },
    ParamDef {
        name: "JS_GAIN_MAX",
        default: 1.0,
        min: 0.2,
        max: 1.0,
        kind: ParamKind::Real32,
        doc: "largest pilot gain",
    },
    ParamDef {
        name: "JS_GAIN_STEPS",
        default: 4.0,
        min: 1.0,
        max: 10.0,
        kind: ParamKind::Int8,
        doc: "steps from the smallest to the largest pilot gain",
    },
    ParamDef {
        name: "MAV_GCS_SYSID",
        default: 255.0,
        min: 1.0,
        max: 255.0,
        kind: ParamKind::Int16,
        doc: "the ground station's system id: only it may arm, change modes and pilot",
    },
    ParamDef {
        name: "SYSID_THISMAV",
        default: 1.0,
        min: 1.0,
        max: 255.0,
        kind: ParamKind::Int16,
        doc: "this vehicle's system id",
    },
    ParamDef {
        name: "FRAME_CONFIG",
        default: 2.0,
        min: 2.0,
        max: 2.0,
        kind: ParamKind::Int8,
        doc: "frame: 2 = vectored_6dof (BlueROV2 Heavy), the only one simulated",
    },
];

/// The definition of a parameter by name.
pub fn param(name: &str) -> Option<(usize, &'static ParamDef)> {
    PARAMS.iter().enumerate().find(|(_, p)| p.name == name)
}

/// Parameter values, indexed as [`PARAMS`].
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    values: [f32; PARAMS.len()],
}

impl Default for ParamSet {
    fn default() -> Self {
        ParamSet {
            values: PARAMS.map(|p| p.default),
        }
    }
}

impl ParamSet {
    /// The value of `name` (a name from [`PARAMS`]); NaN for an unknown name (a bug).
    pub fn get(&self, name: &str) -> f32 {
        param(name).map_or(f32::NAN, |(i, _)| self.values[i])
    }

    /// The value at `index`.
    pub fn at(&self, index: usize) -> Option<f32> {
        self.values.get(index).copied()
    }

    /// Sets `name` to `value`: an error naming the parameter, the value and the range when it
    /// is unknown, not finite, out of range or not a whole number for an integer parameter.
    pub fn set(&mut self, name: &str, value: f32) -> Result<usize, ArduSubError> {
        let (i, def) =
            param(name).ok_or_else(|| ArduSubError::UnknownParameter(name.to_owned()))?;
        if !value.is_finite() || value < def.min || value > def.max {
            return Err(ArduSubError::ParameterOutOfRange {
                name: name.to_owned(),
                value,
                min: def.min,
                max: def.max,
            });
        }
        if def.kind != ParamKind::Real32 && value.fract() != 0.0 {
            return Err(ArduSubError::ParameterNotWhole {
                name: name.to_owned(),
                value,
            });
        }
        self.values[i] = value;
        Ok(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tether_plant::Params;

    #[test]
    fn modes_round_trip_through_numbers_and_names() {
        for m in SubMode::ALL {
            assert_eq!(SubMode::from_number(m.number()), Some(m));
            assert_eq!(SubMode::from_name(&m.name().to_lowercase()), Some(m));
        }
        assert_eq!(SubMode::Manual.number(), 19);
        assert_eq!(SubMode::PosHold.number(), 16);
        assert_eq!(SubMode::from_number(5), None);
    }

    #[test]
    fn the_mixer_normalises_each_group_separately() {
        // Forward alone: the horizontal motors at ±1 (M1, M2 −, M3, M4 +), verticals idle.
        let f = mix(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(f, [-1.0, -1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        // Forward + lateral + yaw at 1: yfl of M1 = 1 − 1 + 1 = 1, M3 = −1 + 1 + 1 = 1,
        // M4 = 1 + 1 − 1 = 1, M2 = −1 − 1 − 1 = −3 → the group is divided by 3.
        let m = mix(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0]);
        let want = [1.0 / 3.0, -1.0, 1.0 / 3.0, 1.0 / 3.0];
        for (a, b) in m.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{m:?}");
        }
        // Throttle up 0.5 and roll 0.5: M5 = 0.5 − 0.5 = 0, M6 = −0.5 − 0.5 = −1.
        let v = mix(&[0.5, 0.0, 0.0, 0.5, 0.0, 0.0]);
        assert_eq!(&v[4..], &[0.0, -1.0, 0.0, -1.0]);
        assert_eq!(motor_pwm_us(v[5]), 1100);
        assert_eq!(motor_pwm_us(0.25), 1600);
        assert!((motor_out_of_pwm(1600) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn manual_control_maps_to_rc_channels_as_ardusub_does() {
        let s = Sticks {
            x: 500,
            y: -1000,
            z: 1000,
            r: 250,
            s: 100,
            t: -50,
            buttons: 0,
        };
        // gain 0.5: x·0.2, z·0.4 + 1500 − 200.
        assert_eq!(rc_channels(&s, 0.5), [1600, 1450, 1700, 1550, 1600, 1300]);
        assert_eq!(rc_channels(&Sticks::NEUTRAL, 0.5), [1500; 6]);
        // gain 1: full stick clamps at 1900 / 1100.
        let full = Sticks {
            x: 1000,
            z: 0,
            ..Sticks::NEUTRAL
        };
        assert_eq!(rc_channels(&full, 1.0)[4], 1900);
        assert_eq!(rc_channels(&full, 1.0)[2], 1100);
        let a = axis_inputs(&rc_channels(&s, 0.5));
        assert!((a[axis::FORWARD] - 0.25).abs() < 1e-12);
        assert!((a[axis::THROTTLE] - 0.5).abs() < 1e-12);
        assert!((a[axis::LATERAL] + 0.5).abs() < 1e-12);
    }

    #[test]
    fn out_of_range_sticks_are_refused_and_int16_max_is_neutral() {
        assert!(Sticks::from_message(1001, 0, 500, 0, None, None, 0).is_err());
        assert!(Sticks::from_message(0, 0, -1, 0, None, None, 0).is_err());
        assert!(Sticks::from_message(0, 0, 500, 0, Some(-2000), None, 0).is_err());
        let s = Sticks::from_message(i16::MAX, 0, i16::MAX, 0, None, None, 0).unwrap();
        assert_eq!(s, Sticks::NEUTRAL);
    }

    #[test]
    fn sticks_for_a_wrench_give_back_the_wrench_through_ardusub() {
        let w = Vector6::new(0.3, -0.2, 0.1, 0.05, -0.4, 0.25);
        for gain in [0.5, 1.0] {
            let a = axis_inputs(&rc_channels(&sticks_for_wrench(&w, gain), gain));
            let back = wrench_of_axis_inputs(&a);
            // One stick count is 1/1000 of full stick: ≤ 2.5e-3 after PWM rounding.
            assert!((back - w).amax() < 2.6e-3, "gain {gain}: {back:?}");
        }
        // Above the gain, the sticks saturate.
        let s = sticks_for_wrench(&Vector6::new(0.8, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5);
        assert_eq!(s.x, 1000);
    }

    #[test]
    fn ardusub_motors_map_onto_the_thesis_thrusters_by_geometry() {
        let p = Params::bluerov2_heavy();
        let map = MotorMap::from_geometry(p.t()).unwrap();
        let mut seen = map.thruster;
        seen.sort_unstable();
        assert_eq!(seen, [0, 1, 2, 3, 4, 5, 6, 7], "a permutation: {map:?}");
        // Horizontal motors onto horizontal thrusters, vertical onto vertical.
        for i in 0..8 {
            let col = p.t().column(map.thruster[i]);
            let horizontal = col[2].abs() < 1e-9;
            assert_eq!(horizontal, i < 4, "M{} → T{}", i + 1, map.thruster[i] + 1);
        }
        // Each single mixer axis pushes the thesis vehicle the way ArduSub means it.
        let curve = p.thrust_curve();
        for (k, dof) in [
            (axis::FORWARD, 0),
            (axis::LATERAL, 1),
            (axis::ROLL, 3),
            (axis::PITCH, 4),
            (axis::YAW, 5),
        ] {
            let mut a = [0.0; 6];
            a[k] = 1.0;
            let u = map.thruster_commands(&mix(&a));
            let tau = p.t() * curve.forces_n(&u);
            assert!(tau[dof] > 1.0, "axis {k}: τ = {tau:?}");
        }
        let mut up = [0.0; 6];
        up[axis::THROTTLE] = 1.0;
        let tau = p.t() * curve.forces_n(&map.thruster_commands(&mix(&up)));
        assert!(tau[2] < -100.0, "throttle up is −Z: {tau:?}");
        let u = Vector8::from_fn(|i, _| 0.1 * i as f64 - 0.3);
        assert_eq!(map.thruster_commands(&map.motor_outputs(&u)), u);
    }

    #[test]
    fn ardusubs_motor_numbers_are_the_thesis_thrusters_with_these_directions() {
        // The thesis numbers the thrusters as the BlueROV2 Heavy's ArduSub motors; its
        // direction vectors are the opposite of ArduSub's positive thrust except on T6, T7.
        let p = Params::bluerov2_heavy();
        let map = MotorMap::from_geometry(p.t()).unwrap();
        assert_eq!(map.thruster, [0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(map.sign, [-1, -1, -1, -1, -1, 1, 1, -1]);
        // Forward and lateral also pitch and roll the thesis vehicle: 9.6 N·m per 113 N.
        let b = mixer_wrench_matrix(&p, &map);
        assert!((b[(4, 0)] - 9.62).abs() < 0.01, "{b}");
        assert!((b[(3, 1)] + 9.62).abs() < 0.01, "{b}");
        assert!((b[(0, 0)] - 113.14).abs() < 0.01 && (b[(2, 2)] - 160.0).abs() < 1e-9);
    }

    #[test]
    fn a_single_mixer_axis_gives_the_autopilots_full_stick_wrench() {
        // The console maps the wrench normalised by max_pure_wrench onto the mixer's axes:
        // full forward, lateral, heave and yaw through ArduSub's mixer give that wrench.
        let p = Params::bluerov2_heavy();
        let map = MotorMap::from_geometry(p.t()).unwrap();
        let full = tether_autopilot::pilot::max_pure_wrench(&p);
        for dof in [0, 1, 2, 5] {
            let mut w = Vector6::zeros();
            w[dof] = 1.0;
            let u = map.thruster_commands(&mix(&axis_inputs_of_wrench(&w)));
            let tau = p.t() * p.thrust_curve().forces_n(&u);
            let ratio = tau[dof] / full[dof];
            assert!((ratio - 1.0).abs() < 0.02, "DoF {dof}: {ratio}");
        }
    }

    #[test]
    fn the_wrench_mixer_gives_the_asked_wrench_through_ardusubs_mixer() {
        let p = Params::bluerov2_heavy();
        let map = MotorMap::from_geometry(p.t()).unwrap();
        let full = tether_autopilot::pilot::max_pure_wrench(&p);
        let wm = WrenchMixer::new(&p, &map, full).unwrap();
        let b = mixer_wrench_matrix(&p, &map);
        // Forward alone also pitches the thesis vehicle: the horizontal thrusters sit off the
        // centre of gravity.
        assert!(b[(0, 0)] > 100.0 && b[(4, 0)].abs() > 1.0, "{b}");
        for w in [
            Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
            Vector6::new(0.1, -0.15, 0.2, 0.05, -0.05, 0.1),
            Vector6::new(0.0, 0.0, -0.3, 0.0, 0.1, 0.0),
        ] {
            let (v, clamped) = wm.inputs(&w, 1.0);
            assert_eq!(clamped, 0);
            let a = axis_inputs(&rc_channels(&sticks_for_wrench(&v, 1.0), 1.0));
            let u = map.thruster_commands(&mix(&a));
            let tau = p.t() * p.thrust_curve().forces_n(&u);
            let want = w.component_mul(&full);
            // PWM is whole microseconds: 1/400 of full thrust per step.
            assert!((tau - want).amax() < 1.5, "asked {want:?}, got {tau:?}");
        }
        // Too much surge for gain 0.5: surge saturates at the gain, its pitch compensation
        // (within the pitch stick's range) and yaw stay as asked.
        let (v, clamped) = wm.inputs(&Vector6::new(0.9, 0.0, 0.0, 0.0, 0.0, 0.2), 0.5);
        assert_eq!(clamped, 1);
        assert!(
            (v[0] - 0.5).abs() < 1e-12 && (v[5] - 0.2).abs() < 1e-9,
            "{v:?}"
        );
        assert!(
            (v[4] + 0.9 * 113.14 * 9.62 / 113.14 / 19.2).abs() < 0.01,
            "{v:?}"
        );
    }

    #[test]
    fn quantised_sticks_carry_the_fraction_so_the_mean_yaw_is_exact() {
        for gain in [0.5, 1.0, 0.35] {
            let mut q = StickQuantizer::default();
            // 0.3 of one µs step of yaw: plain rounding would send nothing.
            let v = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.3 / 400.0);
            let plain = rc_channels(&sticks_for_wrench(&v, gain), gain)[3];
            assert_eq!(plain, 1500, "gain {gain}: rounding alone loses it");
            let n = 1000;
            let mean = (0..n)
                .map(|_| f64::from(rc_channels(&q.sticks(&v, gain), gain)[3]) - 1500.0)
                .sum::<f64>()
                / f64::from(n);
            assert!((mean - 0.3).abs() < 2e-3, "gain {gain}: mean {mean} µs");
        }
        // Whole offsets come out exact on every channel, on the vehicle's own rounding.
        let mut q = StickQuantizer::default();
        let v = Vector6::new(0.1, -0.05, 0.2, 0.0025, -0.01, 0.0);
        let rc = rc_channels(&q.sticks(&v, 1.0), 1.0);
        assert_eq!(rc, [1496, 1501, 1420, 1500, 1540, 1480]);
    }

    #[test]
    fn ardusubs_default_buttons_do_what_its_joystick_cpp_says() {
        let mut js = Joystick::default();
        let mut gain = 0.5;
        let gains = (0.25, 1.0, 4);
        let press = |js: &mut Joystick, gain: &mut f64, bits: u32| {
            let out = js.buttons(bits, gain, gains, true);
            js.buttons(0, gain, gains, true);
            out
        };
        assert_eq!(
            press(&mut js, &mut gain, 1 << 1),
            vec![(1, JsFn::ModeManual, JsEffect::Mode(SubMode::Manual))]
        );
        assert_eq!(
            press(&mut js, &mut gain, 1 << 2)[0].2,
            JsEffect::Mode(SubMode::AltHold)
        );
        assert_eq!(
            press(&mut js, &mut gain, 1 << 3)[0].2,
            JsEffect::Mode(SubMode::Stabilize)
        );
        assert_eq!(press(&mut js, &mut gain, 1 << 6)[0].2, JsEffect::Arm);
        assert_eq!(press(&mut js, &mut gain, 1 << 4)[0].2, JsEffect::Disarm);
        // Gain steps 0.25..1 in 4: 0.5 → 0.75 → 1 → 1; held does not repeat.
        assert_eq!(
            press(&mut js, &mut gain, 1 << 11)[0].2,
            JsEffect::Gain(0.75)
        );
        js.buttons(1 << 11, &mut gain, gains, true);
        js.buttons(1 << 11, &mut gain, gains, true);
        js.buttons(0, &mut gain, gains, true);
        assert_eq!(gain, 1.0);
        press(&mut js, &mut gain, 1 << 12);
        assert_eq!(gain, 0.75);
        // Shift (5) + D-pad up: pitch trim −10 µs, repeating while held.
        js.buttons((1 << 5) | (1 << 11), &mut gain, gains, true);
        js.buttons((1 << 5) | (1 << 11), &mut gain, gains, true);
        js.buttons(0, &mut gain, gains, true);
        assert_eq!((js.pitch_trim, gain), (-20, 0.75));
        let rc = js.rc_channels(&Sticks::NEUTRAL, 0.5);
        assert_eq!(rc[0], 1480, "trim on the pitch channel: {rc:?}");
        // Input hold: x = 600, z = 800 held; the sticks are ignored until neutral.
        js.pitch_trim = 0;
        let fwd = Sticks {
            x: 600,
            z: 800,
            ..Sticks::NEUTRAL
        };
        js.rc_channels(&fwd, 0.5);
        assert_eq!(
            press(&mut js, &mut gain, 1 << 8)[0].2,
            JsEffect::Say("#Input Hold Set")
        );
        let rc = js.rc_channels(&Sticks { x: 900, ..fwd }, 0.5);
        assert_eq!((rc[4], rc[2]), (1620, 1620), "held, stick ignored: {rc:?}");
        let rc = js.rc_channels(&Sticks::NEUTRAL, 0.5);
        assert_eq!(rc[4], 1620, "neutral: the hold stays");
        let rc = js.rc_channels(
            &Sticks {
                x: 100,
                ..Sticks::NEUTRAL
            },
            0.5,
        );
        assert_eq!(rc[4], 1640, "then the stick adds to it");
        js.rc_channels(&Sticks::NEUTRAL, 0.5);
        assert_eq!(
            press(&mut js, &mut gain, 1 << 8)[0].2,
            JsEffect::Say("#Input Hold Disabled")
        );
        assert_eq!(js.rc_channels(&Sticks::NEUTRAL, 0.5), [1500; 6]);
        // Camera tilt on LB: no hardware here.
        assert_eq!(
            press(&mut js, &mut gain, 1 << 9)[0].2,
            JsEffect::NoHardware(JsFn::MountTiltDown)
        );
    }

    #[test]
    fn parameters_refuse_bad_values_by_name() {
        let mut p = ParamSet::default();
        assert_eq!(p.get("FS_PILOT_TIMEOUT"), 3.0);
        assert!(p.set("FS_PILOT_TIMEOUT", 1.5).is_ok());
        assert_eq!(p.get("FS_PILOT_TIMEOUT"), 1.5);
        let e = p.set("FS_PILOT_TIMEOUT", 9.0).unwrap_err().to_string();
        assert!(
            e.contains("FS_PILOT_TIMEOUT = 9") && e.contains("0.1..3"),
            "{e}"
        );
        assert!(
            p.set("FS_GCS_ENABLE", 1.5)
                .unwrap_err()
                .to_string()
                .contains("whole")
        );
        assert_eq!(
            p.set("NOPE", 1.0),
            Err(ArduSubError::UnknownParameter("NOPE".into()))
        );
        assert!(p.set("JS_GAIN_DEFAULT", f32::NAN).is_err());
    }
}
