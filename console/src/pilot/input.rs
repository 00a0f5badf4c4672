//! Pilot input after gilrs: tether's own gamepad event types (so scripts, recordings and tests
//! use the exact path the gamepad uses), the button/axis mapping (TOML, overridable), stick
//! shaping (radial dead zone, expo), pilot gain, and the input safety checks (stale input,
//! non-finite values, disconnection).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use tether_plant::Dof;

/// A gamepad axis (gilrs's names, kebab-case in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PadAxis {
    /// Left stick, right = +1.
    LeftStickX,
    /// Left stick, up = +1.
    LeftStickY,
    /// Left analog trigger axis.
    LeftZ,
    /// Right stick, right = +1.
    RightStickX,
    /// Right stick, up = +1.
    RightStickY,
    /// Right analog trigger axis.
    RightZ,
    /// D-pad as an axis.
    DPadX,
    /// D-pad as an axis.
    DPadY,
}

impl PadAxis {
    const COUNT: usize = 8;
    fn index(self) -> usize {
        self as usize
    }
    /// The other axis of the same stick (for the radial dead zone).
    fn partner(self) -> Option<PadAxis> {
        match self {
            PadAxis::LeftStickX => Some(PadAxis::LeftStickY),
            PadAxis::LeftStickY => Some(PadAxis::LeftStickX),
            PadAxis::RightStickX => Some(PadAxis::RightStickY),
            PadAxis::RightStickY => Some(PadAxis::RightStickX),
            _ => None,
        }
    }
}

/// A gamepad button (gilrs's names, kebab-case in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum PadButton {
    South,
    East,
    North,
    West,
    C,
    Z,
    LeftTrigger,
    LeftTrigger2,
    RightTrigger,
    RightTrigger2,
    Select,
    Start,
    Mode,
    LeftThumb,
    RightThumb,
    DPadUp,
    DPadDown,
    DPadLeft,
    DPadRight,
}

impl PadButton {
    /// The button's number in SDL's / QGroundControl's order, which is the bit ArduSub reads in
    /// MANUAL_CONTROL.buttons (A 0, B 1, X 2, Y 3, Back 4, Guide 5, Start 6, left-stick click 7,
    /// right-stick click 8, LB 9, RB 10, D-pad up 11, down 12, left 13, right 14); buttons SDL's
    /// game-controller layout does not have take 15..18 (sent in `buttons2` when ≥ 16).
    pub fn sdl_index(self) -> u8 {
        match self {
            PadButton::South => 0,
            PadButton::East => 1,
            PadButton::West => 2,
            PadButton::North => 3,
            PadButton::Select => 4,
            PadButton::Mode => 5,
            PadButton::Start => 6,
            PadButton::LeftThumb => 7,
            PadButton::RightThumb => 8,
            PadButton::LeftTrigger => 9,
            PadButton::RightTrigger => 10,
            PadButton::DPadUp => 11,
            PadButton::DPadDown => 12,
            PadButton::DPadLeft => 13,
            PadButton::DPadRight => 14,
            PadButton::LeftTrigger2 => 15,
            PadButton::RightTrigger2 => 16,
            PadButton::C => 17,
            PadButton::Z => 18,
        }
    }
}

/// What a gamepad button does (ArduSub's `BTNn_FUNCTION` names where ArduSub has the function).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ButtonFn {
    /// Arm (enters manual).
    Arm,
    /// Disarm.
    Disarm,
    /// Manual (ArduSub `mode_manual`).
    Manual,
    /// Depth hold (ArduSub `mode_depth_hold`).
    DepthHold,
    /// Stabilise (ArduSub `mode_stabilize`).
    Stabilise,
    /// Pilot gain one step up (ArduSub `gain_inc`).
    GainUp,
    /// Pilot gain one step down (ArduSub `gain_dec`).
    GainDown,
    /// Hold the surge, sway and heave sticks (ArduSub `input_hold_set`).
    InputHold,
    /// The right stick flies pitch and roll instead of surge and sway until pressed again
    /// (ArduSub `roll_pitch_toggle`).
    RollPitchToggle,
    /// The right stick flies pitch and roll while held (tether 0.1's right shoulder).
    RollPitchHold,
    /// Pitch trim up / down by 10 µs of 400 (ArduSub `trim_pitch_inc` / `trim_pitch_dec`).
    TrimPitchUp,
    /// Pitch trim down.
    TrimPitchDown,
    /// Roll trim up / down by 10 µs of 400 (ArduSub `trim_roll_inc` / `trim_roll_dec`).
    TrimRollUp,
    /// Roll trim down.
    TrimRollDown,
    /// Station keep (tether).
    StationKeep,
    /// Next controller variant (tether).
    NextController,
}

impl ButtonFn {
    /// True for functions ArduSub's firmware has: over a MAVLink link to ArduSub the vehicle
    /// applies them from MANUAL_CONTROL's button bits, so the console does not.
    pub fn ardusub_has(self) -> bool {
        !matches!(
            self,
            ButtonFn::StationKeep | ButtonFn::NextController | ButtonFn::RollPitchHold
        )
    }
}

/// A console action: what a button, a key or a script line asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Action {
    /// Arm (enters manual).
    Arm,
    /// Disarm.
    Disarm,
    /// Manual (open loop).
    Manual,
    /// Station keep (hold the pose on entry).
    StationKeep,
    /// Depth hold: hold depth, roll and pitch; the pilot flies surge, sway and yaw.
    DepthHold,
    /// Stabilise: hold roll and pitch.
    Stabilise,
    /// Pilot gain one step up.
    GainUp,
    /// Pilot gain one step down.
    GainDown,
    /// Next controller variant (bumpless).
    NextController,
    /// Input hold: hold the surge, sway and heave sticks (ArduSub's input hold).
    InputHold,
    /// Toggle the right stick between surge/sway and pitch/roll.
    RollPitchToggle,
    /// Trim pitch or roll by `step` (normalised, ±0.5 at most).
    Trim {
        /// Pitch or roll.
        dof: Dof,
        /// Step, normalised (ArduSub: 10 µs of 400 = 0.025).
        step: f64,
    },
    /// All keyboard axes back to neutral.
    Neutral,
    /// Keyboard flying: add `step` (normalised) to one DoF's latched command.
    Nudge {
        /// The DoF.
        dof: Dof,
        /// Step, −1..1.
        step: f64,
    },
    /// Go to this pose (NED, m and rad).
    Goal {
        /// η = [x y z φ θ ψ].
        eta: [f64; 6],
    },
    /// Move relative to the current pose: [forward, right, down] in m in the frame of the
    /// current heading, and [roll, pitch, yaw] increments in rad.
    Move {
        /// Increments.
        delta: [f64; 6],
    },
}

/// An input event after gilrs (or from the keyboard / a script).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum InputEvent {
    /// A gamepad appeared.
    Connected {
        /// gilrs's gamepad id.
        pad: usize,
        /// Its name.
        name: String,
    },
    /// A gamepad went away.
    Disconnected {
        /// gilrs's gamepad id.
        pad: usize,
    },
    /// An axis moved (value −1..1).
    Axis {
        /// gilrs's gamepad id.
        pad: usize,
        /// Which axis.
        axis: PadAxis,
        /// Raw value.
        value: f32,
    },
    /// A button went down or up.
    Button {
        /// gilrs's gamepad id.
        pad: usize,
        /// Which button.
        button: PadButton,
        /// Down (true) or up.
        pressed: bool,
    },
    /// A console action (keyboard, script).
    Action {
        /// The action.
        action: Action,
    },
}

impl InputEvent {
    /// True for events that come from a gamepad.
    pub fn is_gamepad(&self) -> bool {
        !matches!(self, InputEvent::Action { .. })
    }
}

/// Which axis drives which DoF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMap {
    /// Forward (+) / back.
    pub surge: PadAxis,
    /// Starboard (+) / port.
    pub sway: PadAxis,
    /// The heave axis; with `heave` in `invert`, stick up = ascend (−Z in NED).
    pub heave: PadAxis,
    /// Yaw right (+).
    pub yaw: PadAxis,
    /// Pitch while `shift` is held; with `pitch` in `invert`, stick up = nose down.
    pub pitch: PadAxis,
    /// Roll right (+) while `shift` is held.
    pub roll: PadAxis,
    /// DoFs whose axis is negated.
    pub invert: Vec<Dof>,
}

/// Which button does what, as ArduSub's `BTNn_FUNCTION` / `BTNn_SFUNCTION`: a function per
/// button, and one per button while `shift` is held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ButtonMap {
    /// Held: buttons do their `shifted` function (ArduSub's `shift`, Guide by default).
    pub shift: Option<PadButton>,
    /// Function of each button.
    pub press: BTreeMap<PadButton, ButtonFn>,
    /// Function of each button while `shift` is held.
    #[serde(default)]
    pub shifted: BTreeMap<PadButton, ButtonFn>,
}

/// Stick shaping and pilot gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shaping {
    /// Radial dead zone of each stick (0..0.5 of full deflection).
    pub dead_zone: f64,
    /// Expo: out = (1 − e)·x + e·x³ (0 = linear, 1 = cubic).
    pub expo: f64,
    /// Pilot gain at start (fraction of full wrench).
    pub gain_default: f64,
    /// Smallest gain.
    pub gain_min: f64,
    /// Largest gain.
    pub gain_max: f64,
    /// Gain settings from `gain_min` to `gain_max` (ArduSub's JS_GAIN_STEPS): gain up / down
    /// moves by (max − min)/(steps − 1); 1 = the gain stays at `gain_default`.
    pub gain_steps: u32,
    /// Axes held off neutral with no gamepad event for this long are stale (s).
    pub stale_after_s: f64,
}

/// The whole mapping (`tether pilot --mapping FILE`, `--print-mapping`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    /// Axes.
    pub axes: AxisMap,
    /// Buttons.
    pub buttons: ButtonMap,
    /// Shaping.
    pub shaping: Shaping,
}

impl Default for Mapping {
    /// ArduSub's defaults (`Sub::default_js_buttons`, ArduSub/joystick.cpp; QGroundControl sends
    /// the raw button numbers): left stick = heave (Y) and yaw (X), right stick = surge (Y) and
    /// sway (X); B manual, X depth hold, Y stabilise, Back disarm, Guide shift, Start arm,
    /// right-stick click input hold, D-pad up / down gain (shifted: pitch trim − / +), shifted
    /// D-pad left / right roll trim − / +; gain 0.25–1.0 in 4 steps from 0.5. tether's extras on
    /// what ArduSub leaves free: A station keep, shift + A next controller, shift + left-stick
    /// click roll/pitch toggle. (ArduSub's camera tilt on LB/RB and lights on D-pad left/right
    /// have no function in tether; over MAVLink they reach the vehicle as button bits.)
    fn default() -> Self {
        use ButtonFn as F;
        use PadButton as B;
        Mapping {
            axes: AxisMap {
                surge: PadAxis::RightStickY,
                sway: PadAxis::RightStickX,
                heave: PadAxis::LeftStickY,
                yaw: PadAxis::LeftStickX,
                pitch: PadAxis::RightStickY,
                roll: PadAxis::RightStickX,
                invert: vec![Dof::Heave, Dof::Pitch],
            },
            buttons: ButtonMap {
                shift: Some(B::Mode),
                press: BTreeMap::from([
                    (B::South, F::StationKeep),
                    (B::East, F::Manual),
                    (B::West, F::DepthHold),
                    (B::North, F::Stabilise),
                    (B::Select, F::Disarm),
                    (B::Start, F::Arm),
                    (B::RightThumb, F::InputHold),
                    (B::DPadUp, F::GainUp),
                    (B::DPadDown, F::GainDown),
                ]),
                shifted: BTreeMap::from([
                    (B::South, F::NextController),
                    (B::LeftThumb, F::RollPitchToggle),
                    (B::DPadUp, F::TrimPitchDown),
                    (B::DPadDown, F::TrimPitchUp),
                    (B::DPadLeft, F::TrimRollDown),
                    (B::DPadRight, F::TrimRollUp),
                ]),
            },
            shaping: Shaping {
                dead_zone: 0.1,
                expo: 0.3,
                gain_default: 0.5,
                gain_min: 0.25,
                gain_max: 1.0,
                gain_steps: 4,
                stale_after_s: 2.0,
            },
        }
    }
}

impl Mapping {
    /// Reads and validates a mapping file (unknown keys are errors; the file and key named).
    pub fn load(path: &Path) -> anyhow::Result<Mapping> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the mapping file {}", path.display()))?;
        Mapping::from_toml(&text, &path.display().to_string())
    }

    /// Parses and validates a mapping.
    pub fn from_toml(text: &str, file: &str) -> anyhow::Result<Mapping> {
        let de = toml::Deserializer::parse(text).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        let m: Mapping = serde_path_to_error::deserialize(de)
            .map_err(|e| anyhow::anyhow!("{file}: {}: {}", e.path(), e.inner().message()))?;
        m.validate().map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
        Ok(m)
    }

    fn validate(&self) -> Result<(), String> {
        let s = &self.shaping;
        let check = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("shaping.{name} = {v}: expected {lo}..{hi}"))
            }
        };
        check("dead_zone", s.dead_zone, 0.0, 0.5)?;
        check("expo", s.expo, 0.0, 1.0)?;
        check("gain_min", s.gain_min, 0.01, 1.0)?;
        check("gain_max", s.gain_max, s.gain_min, 1.0)?;
        check("gain_default", s.gain_default, s.gain_min, s.gain_max)?;
        if !(1..=10).contains(&s.gain_steps) {
            return Err(format!(
                "shaping.gain_steps = {}: expected 1..10",
                s.gain_steps
            ));
        }
        check("stale_after_s", s.stale_after_s, 0.1, 60.0)?;
        let b = &self.buttons;
        if let Some(sh) = b.shift {
            for (table, m) in [("press", &b.press), ("shifted", &b.shifted)] {
                if let Some(f) = m.get(&sh) {
                    return Err(format!(
                        "buttons.{table}: {sh:?} is the shift button, it cannot also be {f:?}"
                    ));
                }
            }
        } else if !b.shifted.is_empty() {
            return Err("buttons.shifted needs buttons.shift (the button that shifts)".into());
        }
        Ok(())
    }

    /// The mapping as TOML (what `--print-mapping` shows).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print mapping: {e}\n"))
    }

    /// The function of `b` (shifted or not).
    pub fn function(&self, b: PadButton, shifted: bool) -> Option<ButtonFn> {
        let m = &self.buttons;
        if shifted {
            m.shifted.get(&b).copied()
        } else {
            m.press.get(&b).copied()
        }
    }

    /// The pilot-gain step (ArduSub: (max − min)/(steps − 1)).
    pub fn gain_step(&self) -> f64 {
        let s = &self.shaping;
        if s.gain_steps <= 1 {
            0.0
        } else {
            (s.gain_max - s.gain_min) / f64::from(s.gain_steps - 1)
        }
    }
}

/// The action of a button function.
fn action_of(f: ButtonFn) -> Action {
    match f {
        ButtonFn::Arm => Action::Arm,
        ButtonFn::Disarm => Action::Disarm,
        ButtonFn::Manual => Action::Manual,
        ButtonFn::DepthHold => Action::DepthHold,
        ButtonFn::Stabilise => Action::Stabilise,
        ButtonFn::GainUp => Action::GainUp,
        ButtonFn::GainDown => Action::GainDown,
        ButtonFn::InputHold => Action::InputHold,
        ButtonFn::RollPitchToggle | ButtonFn::RollPitchHold => Action::RollPitchToggle,
        ButtonFn::TrimPitchUp => Action::Trim {
            dof: Dof::Pitch,
            step: TRIM_STEP,
        },
        ButtonFn::TrimPitchDown => Action::Trim {
            dof: Dof::Pitch,
            step: -TRIM_STEP,
        },
        ButtonFn::TrimRollUp => Action::Trim {
            dof: Dof::Roll,
            step: TRIM_STEP,
        },
        ButtonFn::TrimRollDown => Action::Trim {
            dof: Dof::Roll,
            step: -TRIM_STEP,
        },
        ButtonFn::StationKeep => Action::StationKeep,
        ButtonFn::NextController => Action::NextController,
    }
}

/// ArduSub's trim step: 10 µs of the 400 µs half range.
pub const TRIM_STEP: f64 = 10.0 / 400.0;
/// ArduSub's trim limit: ±200 µs.
pub const TRIM_MAX: f64 = 200.0 / 400.0;

/// What the input layer reports to the console core.
#[derive(Debug, Clone, PartialEq)]
pub enum InputOutcome {
    /// Nothing beyond the stick state changed.
    Sticks,
    /// An action to carry out.
    Action(Action),
    /// The last gamepad is gone (sticks already neutral).
    GamepadLost,
    /// A gamepad connected (name).
    GamepadConnected(String),
    /// The event was rejected (non-finite value); counted.
    Rejected(String),
    /// A button whose function the vehicle applies itself (ArduSub over MAVLink: the press
    /// reaches it as a MANUAL_CONTROL button bit).
    ToVehicle(PadButton, ButtonFn),
}

/// Stick, button and gain state; pure (time is passed in).
#[derive(Debug, Clone)]
pub struct InputState {
    mapping: Mapping,
    raw: [f32; PadAxis::COUNT],
    /// The shift button is held.
    shift: bool,
    roll_pitch_toggled: bool,
    roll_pitch_held: bool,
    /// Buttons down, by SDL number (MANUAL_CONTROL's bits).
    pressed: u32,
    /// Pitch and roll trim, normalised.
    trim: [f64; 2],
    /// Input hold: surge, sway, heave held (pre-gain), and whether the sticks went back to
    /// neutral since it was set (ArduSub's `controls_reset_since_input_hold`).
    hold: [f64; 3],
    controls_reset: bool,
    /// The vehicle applies ArduSub's button functions itself (MAVLink to ArduSub).
    vehicle_buttons: bool,
    /// Connected gamepads by gilrs id, with their names (a pad heard from without a
    /// `Connected` event is named `pad <id>`).
    pads: BTreeMap<usize, String>,
    last_pad_event_s: f64,
    keys: [f64; 6],
    gain: f64,
    /// Non-finite values ignored.
    pub rejected: u64,
    /// Stale-input trips.
    pub stale_trips: u64,
}

impl InputState {
    /// Neutral sticks, no gamepad, default gain.
    pub fn new(mapping: Mapping) -> InputState {
        let gain = mapping.shaping.gain_default;
        InputState {
            mapping,
            raw: [0.0; PadAxis::COUNT],
            shift: false,
            roll_pitch_toggled: false,
            roll_pitch_held: false,
            pressed: 0,
            trim: [0.0; 2],
            hold: [0.0; 3],
            controls_reset: true,
            vehicle_buttons: false,
            pads: BTreeMap::new(),
            last_pad_event_s: 0.0,
            keys: [0.0; 6],
            gain,
            rejected: 0,
            stale_trips: 0,
        }
    }

    /// The mapping in force.
    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Pilot gain (fraction; 1 when the vehicle applies its own).
    pub fn gain(&self) -> f64 {
        if self.vehicle_buttons { 1.0 } else { self.gain }
    }

    /// The vehicle applies ArduSub's button functions itself (MAVLink to ArduSub): the console
    /// forwards the buttons and applies only what ArduSub lacks (station keep, next
    /// controller); the pilot gain, trims and input hold are the vehicle's.
    pub fn set_vehicle_buttons(&mut self, on: bool) {
        self.vehicle_buttons = on;
    }

    /// Buttons down, as MANUAL_CONTROL's bits (bit n = SDL button n).
    pub fn buttons(&self) -> u32 {
        self.pressed
    }

    /// Pitch and roll trim, normalised.
    pub fn trim(&self) -> [f64; 2] {
        self.trim
    }

    /// Input hold (surge, sway, heave, pre-gain) if engaged.
    pub fn input_hold(&self) -> Option<[f64; 3]> {
        self.hold.iter().any(|x| *x != 0.0).then_some(self.hold)
    }

    /// ArduSub's input hold: the surge and sway sticks beyond 5 % and heave beyond 10 % (of
    /// its half range) are held; the sticks are ignored until all three are back at neutral,
    /// then add to the hold. Pressed again with the sticks neutral, it releases. Returns true
    /// if a hold is now engaged.
    pub fn set_input_hold(&mut self) -> bool {
        let p = self.pilot_sticks();
        let keep = |v: f64, t: f64| if v.abs() > t { v } else { 0.0 };
        self.hold = [
            keep(p[Dof::Surge.index()], 0.05),
            keep(p[Dof::Sway.index()], 0.05),
            keep(p[Dof::Heave.index()], 0.1),
        ];
        let engaged = self.input_hold().is_some();
        self.controls_reset = !engaged;
        engaged
    }

    fn update_controls_reset(&mut self) {
        if !self.controls_reset {
            let p = self.pilot_sticks();
            self.controls_reset = p[Dof::Surge.index()].abs() < 0.05
                && p[Dof::Sway.index()].abs() < 0.05
                && p[Dof::Heave.index()].abs() < 0.1;
        }
    }

    /// The right stick flies pitch and roll (toggled or held).
    pub fn roll_pitch(&self) -> bool {
        self.roll_pitch_toggled || self.roll_pitch_held
    }

    /// Names of the connected gamepads.
    pub fn pads(&self) -> Vec<String> {
        self.pads.values().cloned().collect()
    }

    fn heard_from(&mut self, pad: usize) {
        self.pads.entry(pad).or_insert_with(|| format!("pad {pad}"));
    }

    /// Applies one event at time `now_s`.
    pub fn apply(&mut self, ev: &InputEvent, now_s: f64) -> InputOutcome {
        if ev.is_gamepad() {
            self.last_pad_event_s = now_s;
        }
        match ev {
            InputEvent::Connected { pad, name } => {
                self.pads.insert(*pad, name.clone());
                InputOutcome::GamepadConnected(name.clone())
            }
            InputEvent::Disconnected { pad } => {
                self.pads.remove(pad);
                if self.pads.is_empty() {
                    self.raw = [0.0; PadAxis::COUNT];
                    self.shift = false;
                    self.roll_pitch_held = false;
                    self.pressed = 0;
                    InputOutcome::GamepadLost
                } else {
                    InputOutcome::Sticks
                }
            }
            InputEvent::Axis { pad, axis, value } => {
                self.heard_from(*pad);
                if !value.is_finite() {
                    self.rejected += 1;
                    return InputOutcome::Rejected(format!("{axis:?} = {value}"));
                }
                self.raw[axis.index()] = value.clamp(-1.0, 1.0);
                self.update_controls_reset();
                InputOutcome::Sticks
            }
            InputEvent::Button {
                pad,
                button,
                pressed,
            } => {
                self.heard_from(*pad);
                let bit = 1u32 << button.sdl_index();
                if *pressed {
                    self.pressed |= bit;
                } else {
                    self.pressed &= !bit;
                }
                if Some(*button) == self.mapping.buttons.shift {
                    self.shift = *pressed;
                    return InputOutcome::Sticks;
                }
                let f = self.mapping.function(*button, self.shift);
                match (pressed, f) {
                    (false, Some(ButtonFn::RollPitchHold)) => {
                        self.roll_pitch_held = false;
                        InputOutcome::Sticks
                    }
                    (true, Some(f)) if self.vehicle_buttons && f.ardusub_has() => {
                        InputOutcome::ToVehicle(*button, f)
                    }
                    (true, Some(ButtonFn::RollPitchHold)) => {
                        self.roll_pitch_held = true;
                        InputOutcome::Sticks
                    }
                    (true, Some(f)) => self.act(action_of(f)),
                    _ => InputOutcome::Sticks,
                }
            }
            InputEvent::Action { action } => self.act(action.clone()),
        }
    }

    fn act(&mut self, a: Action) -> InputOutcome {
        let s = &self.mapping.shaping;
        let step = self.mapping.gain_step();
        match a {
            // ArduSub: gain ± (max − min)/(steps − 1), clamped; one step = the default.
            Action::GainUp if s.gain_steps <= 1 => self.gain = s.gain_default,
            Action::GainDown if s.gain_steps <= 1 => self.gain = s.gain_default,
            Action::GainUp => {
                self.gain = (self.gain + step).clamp(s.gain_min, s.gain_max);
            }
            Action::GainDown => {
                self.gain = (self.gain - step).clamp(s.gain_min, s.gain_max);
            }
            Action::RollPitchToggle => self.roll_pitch_toggled = !self.roll_pitch_toggled,
            Action::Trim { dof, step } => {
                let k = match dof {
                    Dof::Pitch => 0,
                    Dof::Roll => 1,
                    other => {
                        self.rejected += 1;
                        return InputOutcome::Rejected(format!(
                            "trim of {other}: only pitch and roll"
                        ));
                    }
                };
                if !step.is_finite() {
                    self.rejected += 1;
                    return InputOutcome::Rejected(format!("trim {dof} by {step}"));
                }
                self.trim[k] = (self.trim[k] + step).clamp(-TRIM_MAX, TRIM_MAX);
            }
            Action::Neutral => self.keys = [0.0; 6],
            Action::Nudge { dof, step } => {
                if !step.is_finite() {
                    self.rejected += 1;
                    return InputOutcome::Rejected(format!("nudge {dof} by {step}"));
                }
                let k = &mut self.keys[dof.index()];
                *k = (*k + step).clamp(-1.0, 1.0);
                if k.abs() < 1e-9 {
                    *k = 0.0;
                }
                self.update_controls_reset();
            }
            Action::Goal { eta } if eta.iter().any(|x| !x.is_finite()) => {
                self.rejected += 1;
                return InputOutcome::Rejected(format!("goal {eta:?}"));
            }
            Action::Move { delta } if delta.iter().any(|x| !x.is_finite()) => {
                self.rejected += 1;
                return InputOutcome::Rejected(format!("move {delta:?}"));
            }
            _ => {}
        }
        InputOutcome::Action(a)
    }

    /// Radial dead zone then expo, for one axis.
    fn shaped(&self, axis: PadAxis) -> f64 {
        let s = &self.mapping.shaping;
        let x = f64::from(self.raw[axis.index()]);
        let (x, r) = match axis.partner() {
            Some(p) => {
                let y = f64::from(self.raw[p.index()]);
                (x, x.hypot(y))
            }
            None => (x, x.abs()),
        };
        if r <= s.dead_zone || r == 0.0 {
            return 0.0;
        }
        let scaled_r = ((r - s.dead_zone) / (1.0 - s.dead_zone)).min(1.0);
        let v = x / r * scaled_r;
        (1.0 - s.expo) * v + s.expo * v * v * v
    }

    /// The gamepad's normalised wrench (before gain), surge..yaw.
    fn pad_wrench(&self) -> [f64; 6] {
        let a = &self.mapping.axes;
        let mut w = [0.0; 6];
        w[Dof::Heave.index()] = self.shaped(a.heave);
        w[Dof::Yaw.index()] = self.shaped(a.yaw);
        if self.roll_pitch() {
            w[Dof::Pitch.index()] = self.shaped(a.pitch);
            w[Dof::Roll.index()] = self.shaped(a.roll);
        } else {
            w[Dof::Surge.index()] = self.shaped(a.surge);
            w[Dof::Sway.index()] = self.shaped(a.sway);
        }
        for d in &a.invert {
            w[d.index()] = -w[d.index()];
        }
        w
    }

    /// Gamepad + keyboard, before gain, surge..yaw.
    fn pilot_sticks(&self) -> [f64; 6] {
        let p = self.pad_wrench();
        std::array::from_fn(|i| p[i] + self.keys[i])
    }

    /// The pilot's normalised wrench surge..yaw, each in −1..1: (gamepad + keyboard, with the
    /// input hold in surge, sway and heave) × gain, plus the pitch and roll trims (not scaled
    /// by the gain, as ArduSub adds them). With the vehicle applying its own buttons: the
    /// sticks alone (the vehicle has the gain, trims and hold).
    pub fn wrench(&self) -> [f64; 6] {
        let p = self.pilot_sticks();
        if self.vehicle_buttons {
            return p.map(|x| x.clamp(-1.0, 1.0));
        }
        let held = [Dof::Surge, Dof::Sway, Dof::Heave];
        std::array::from_fn(|i| {
            let mut v = p[i];
            if let Some(k) = held.iter().position(|d| d.index() == i) {
                v = if self.controls_reset {
                    v + self.hold[k]
                } else {
                    self.hold[k]
                };
            }
            let mut w = v * self.gain;
            if i == Dof::Pitch.index() {
                w += self.trim[0];
            } else if i == Dof::Roll.index() {
                w += self.trim[1];
            }
            w.clamp(-1.0, 1.0)
        })
    }

    /// Stale-input check at `now_s`: gamepad axes off neutral with no gamepad event for
    /// `stale_after_s` (a reconnected pad streaming old values, Cockpit's bug) → the axes go
    /// neutral and the reason is returned.
    pub fn check_stale(&mut self, now_s: f64) -> Option<String> {
        let off = self.pad_wrench().iter().any(|x| *x != 0.0);
        let quiet = now_s - self.last_pad_event_s;
        if off && quiet >= self.mapping.shaping.stale_after_s {
            self.raw = [0.0; PadAxis::COUNT];
            self.stale_trips += 1;
            Some(format!(
                "stale gamepad input: sticks off neutral with no event for {quiet:.1} s; neutral"
            ))
        } else {
            None
        }
    }

    /// Keyboard axes (latched), surge..yaw.
    pub fn keys(&self) -> [f64; 6] {
        self.keys
    }
}

#[cfg(test)]
mod tests;
