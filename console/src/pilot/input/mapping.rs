//! The gamepad's axes and buttons (gilrs's names), what each button does (ArduSub's
//! `BTNn_FUNCTION` layout), and the mapping file (TOML) that binds them, with stick shaping.

use super::*;
use tether_autopilot::joystick::{DEFAULT_BUTTONS, PilotGain};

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
    pub(super) const COUNT: usize = 8;
    pub(super) fn index(self) -> usize {
        self as usize
    }
    /// The other axis of the same stick (for the radial dead zone).
    pub(super) fn partner(self) -> Option<PadAxis> {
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

    /// The button with SDL number `i` ([`Self::sdl_index`]'s inverse).
    pub fn from_sdl_index(i: usize) -> Option<PadButton> {
        use PadButton as B;
        [
            B::South,
            B::East,
            B::West,
            B::North,
            B::Select,
            B::Mode,
            B::Start,
            B::LeftThumb,
            B::RightThumb,
            B::LeftTrigger,
            B::RightTrigger,
            B::DPadUp,
            B::DPadDown,
            B::DPadLeft,
            B::DPadRight,
            B::LeftTrigger2,
            B::RightTrigger2,
            B::C,
            B::Z,
        ]
        .get(i)
        .copied()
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
    pub press: BTreeMap<PadButton, ButtonFunction>,
    /// Function of each button while `shift` is held.
    #[serde(default)]
    pub shifted: BTreeMap<PadButton, ButtonFunction>,
}

impl ButtonMap {
    /// ArduSub's default layout ([`DEFAULT_BUTTONS`]) without the functions the console has
    /// nothing to do for (the mount's pan), plus tether's on buttons ArduSub leaves free:
    /// A station keep, shift + A next controller, shift + left-stick click roll/pitch toggle.
    pub fn ardusub_default() -> ButtonMap {
        use ButtonFunction as F;
        let mut m = ButtonMap {
            shift: None,
            press: BTreeMap::new(),
            shifted: BTreeMap::new(),
        };
        for (i, &(f, shifted)) in DEFAULT_BUTTONS.iter().enumerate() {
            let Some(b) = PadButton::from_sdl_index(i) else {
                continue;
            };
            if f == F::Shift {
                m.shift = Some(b);
            }
            for (table, f) in [(&mut m.press, f), (&mut m.shifted, shifted)] {
                if !f.console_ignores() {
                    table.insert(b, f);
                }
            }
        }
        m.press.insert(PadButton::South, F::StationKeep);
        m.shifted.insert(PadButton::South, F::NextController);
        m.shifted.insert(PadButton::LeftThumb, F::RollPitchToggle);
        m
    }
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

impl Shaping {
    /// The pilot-gain settings, as ArduSub's `JS_GAIN_*`.
    pub fn pilot_gain(&self) -> PilotGain {
        PilotGain {
            default: self.gain_default,
            min: self.gain_min,
            max: self.gain_max,
            steps: self.gain_steps,
        }
    }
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
    /// click roll/pitch toggle. ArduSub's camera tilt on LB/RB (left-stick click: centre) and
    /// lights on D-pad left/right act on the embedded simulator's camera; over MAVLink they
    /// reach the vehicle as button bits.
    fn default() -> Self {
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
            buttons: ButtonMap::ardusub_default(),
            shaping: Shaping {
                dead_zone: 0.1,
                expo: 0.3,
                gain_default: PilotGain::ARDUSUB.default,
                gain_min: PilotGain::ARDUSUB.min,
                gain_max: PilotGain::ARDUSUB.max,
                gain_steps: PilotGain::ARDUSUB.steps,
                stale_after_s: 2.0,
            },
        }
    }
}

/// A mapping whose values are out of range or whose buttons conflict (the key and why).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct MappingError(pub String);

impl Mapping {
    /// Reads and validates a mapping file (unknown keys are errors; the file and key named).
    pub fn load(path: &Path) -> anyhow::Result<Mapping> {
        use tether_plant::input_file::{cap, read_text};
        let text = read_text(path, "mapping file", cap::CONFIG)?;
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

    pub(super) fn validate(&self) -> Result<(), MappingError> {
        let s = &self.shaping;
        let check = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(MappingError(format!(
                    "shaping.{name} = {v}: expected {lo}..{hi}"
                )))
            }
        };
        check("dead_zone", s.dead_zone, 0.0, 0.5)?;
        check("expo", s.expo, 0.0, 1.0)?;
        check("gain_min", s.gain_min, 0.01, 1.0)?;
        check("gain_max", s.gain_max, s.gain_min, 1.0)?;
        check("gain_default", s.gain_default, s.gain_min, s.gain_max)?;
        if !(1..=10).contains(&s.gain_steps) {
            return Err(MappingError(format!(
                "shaping.gain_steps = {}: expected 1..10",
                s.gain_steps
            )));
        }
        check("stale_after_s", s.stale_after_s, 0.1, 60.0)?;
        let b = &self.buttons;
        if let Some(sh) = b.shift {
            for (table, m) in [("press", &b.press), ("shifted", &b.shifted)] {
                if let Some(f) = m.get(&sh) {
                    return Err(MappingError(format!(
                        "buttons.{table}: {} is the shift button, it cannot also be {}",
                        file_word(&sh),
                        file_word(f)
                    )));
                }
            }
        } else if !b.shifted.is_empty() {
            return Err(MappingError(
                "buttons.shifted needs buttons.shift (the button that shifts)".into(),
            ));
        }
        Ok(())
    }

    /// The mapping as TOML (what `--print-mapping` shows).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print mapping: {e}\n"))
    }

    /// The function of `b` (shifted or not).
    pub fn function(&self, b: PadButton, shifted: bool) -> Option<ButtonFunction> {
        let m = &self.buttons;
        if shifted {
            m.shifted.get(&b).copied()
        } else {
            m.press.get(&b).copied()
        }
    }

    /// The pilot-gain step ([`PilotGain::step`]).
    pub fn gain_step(&self) -> f64 {
        self.shaping.pilot_gain().step()
    }
}

/// A button or a function as the mapping file spells it (`south`, `mode_manual`).
pub fn file_word<T: Serialize + std::fmt::Debug>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{v:?}"),
    }
}

/// The console action of a button function, or None for one the console has nothing to do for
/// ([`ButtonFunction::console_ignores`]: the mount's pan, which the simulated camera lacks).
pub(super) fn action_of(f: ButtonFunction) -> Option<Action> {
    use ButtonFunction as F;
    let trim = |dof, step| Action::Trim { dof, step };
    Some(match f {
        F::Arm => Action::Arm,
        F::Disarm => Action::Disarm,
        F::ModeManual => Action::Manual,
        F::ModeDepthHold => Action::DepthHold,
        F::ModeStabilize => Action::Stabilise,
        F::GainInc => Action::GainUp,
        F::GainDec => Action::GainDown,
        F::InputHoldSet => Action::InputHold,
        F::RollPitchToggle | F::RollPitchHold => Action::RollPitchToggle,
        F::TrimPitchInc => trim(Dof::Pitch, TRIM_STEP),
        F::TrimPitchDec => trim(Dof::Pitch, -TRIM_STEP),
        F::TrimRollInc => trim(Dof::Roll, TRIM_STEP),
        F::TrimRollDec => trim(Dof::Roll, -TRIM_STEP),
        F::StationKeep => Action::StationKeep,
        F::NextController => Action::NextController,
        F::MountTiltUp => Action::Camera(CameraStep::TiltUp),
        F::MountTiltDown => Action::Camera(CameraStep::TiltDown),
        F::MountCenter => Action::Camera(CameraStep::TiltCenter),
        F::Lights1Brighter => Action::Camera(CameraStep::Brighter),
        F::Lights1Dimmer => Action::Camera(CameraStep::Dimmer),
        _ => return None,
    })
}
