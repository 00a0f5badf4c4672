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

/// Which button does what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ButtonMap {
    /// Held: the right stick flies pitch and roll instead of surge and sway.
    pub shift: PadButton,
    /// Arm.
    pub arm: PadButton,
    /// Disarm.
    pub disarm: PadButton,
    /// Manual mode.
    pub manual: PadButton,
    /// Station keep.
    pub station_keep: PadButton,
    /// Depth hold.
    pub depth_hold: PadButton,
    /// Stabilise.
    pub stabilise: PadButton,
    /// Pilot gain up.
    pub gain_up: PadButton,
    /// Pilot gain down.
    pub gain_down: PadButton,
    /// Next controller variant.
    pub next_controller: PadButton,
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
    /// Gain step of gain up / down.
    pub gain_step: f64,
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
    /// ArduSub/QGroundControl habits: left stick = heave (Y) and yaw (X), right stick = surge
    /// (Y) and sway (X), right shoulder held = right stick flies pitch and roll; Start arms,
    /// Select (Back) disarms; A manual, B stabilise, X depth hold, Y station keep; D-pad up/down
    /// gain; left shoulder switches the controller.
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
            buttons: ButtonMap {
                shift: PadButton::RightTrigger,
                arm: PadButton::Start,
                disarm: PadButton::Select,
                manual: PadButton::South,
                station_keep: PadButton::North,
                depth_hold: PadButton::West,
                stabilise: PadButton::East,
                gain_up: PadButton::DPadUp,
                gain_down: PadButton::DPadDown,
                next_controller: PadButton::LeftTrigger,
            },
            shaping: Shaping {
                dead_zone: 0.1,
                expo: 0.3,
                gain_default: 0.5,
                gain_min: 0.25,
                gain_max: 1.0,
                gain_step: 0.25,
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
        check("gain_step", s.gain_step, 0.01, 1.0)?;
        check("stale_after_s", s.stale_after_s, 0.1, 60.0)?;
        let b = &self.buttons;
        let all = [
            ("shift", b.shift),
            ("arm", b.arm),
            ("disarm", b.disarm),
            ("manual", b.manual),
            ("station_keep", b.station_keep),
            ("depth_hold", b.depth_hold),
            ("stabilise", b.stabilise),
            ("gain_up", b.gain_up),
            ("gain_down", b.gain_down),
            ("next_controller", b.next_controller),
        ];
        for (i, (n1, b1)) in all.iter().enumerate() {
            if let Some((n2, _)) = all[i + 1..].iter().find(|(_, b2)| b2 == b1) {
                return Err(format!("buttons.{n1} and buttons.{n2} are both {b1:?}"));
            }
        }
        Ok(())
    }

    /// The mapping as TOML (what `--print-mapping` shows).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print mapping: {e}\n"))
    }

    fn action_of(&self, b: PadButton) -> Option<Action> {
        let m = &self.buttons;
        Some(match b {
            _ if b == m.arm => Action::Arm,
            _ if b == m.disarm => Action::Disarm,
            _ if b == m.manual => Action::Manual,
            _ if b == m.station_keep => Action::StationKeep,
            _ if b == m.depth_hold => Action::DepthHold,
            _ if b == m.stabilise => Action::Stabilise,
            _ if b == m.gain_up => Action::GainUp,
            _ if b == m.gain_down => Action::GainDown,
            _ if b == m.next_controller => Action::NextController,
            _ => return None,
        })
    }
}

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
}

/// Stick, button and gain state; pure (time is passed in).
#[derive(Debug, Clone)]
pub struct InputState {
    mapping: Mapping,
    raw: [f32; PadAxis::COUNT],
    shift: bool,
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

    /// Pilot gain (fraction).
    pub fn gain(&self) -> f64 {
        self.gain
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
                InputOutcome::Sticks
            }
            InputEvent::Button {
                pad,
                button,
                pressed,
            } => {
                self.heard_from(*pad);
                if *button == self.mapping.buttons.shift {
                    self.shift = *pressed;
                    return InputOutcome::Sticks;
                }
                match (pressed, self.mapping.action_of(*button)) {
                    (true, Some(a)) => self.act(a),
                    _ => InputOutcome::Sticks,
                }
            }
            InputEvent::Action { action } => self.act(action.clone()),
        }
    }

    fn act(&mut self, a: Action) -> InputOutcome {
        let s = &self.mapping.shaping;
        match a {
            Action::GainUp => {
                self.gain = (self.gain + s.gain_step).min(s.gain_max);
            }
            Action::GainDown => {
                self.gain = (self.gain - s.gain_step).max(s.gain_min);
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
        if self.shift {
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

    /// The pilot's normalised wrench surge..yaw: (gamepad + keyboard) × gain, each in −1..1.
    pub fn wrench(&self) -> [f64; 6] {
        let p = self.pad_wrench();
        std::array::from_fn(|i| ((p[i] + self.keys[i]) * self.gain).clamp(-1.0, 1.0))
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
mod tests {
    use super::*;

    fn axis(axis: PadAxis, value: f32) -> InputEvent {
        InputEvent::Axis {
            pad: 0,
            axis,
            value,
        }
    }

    fn state() -> InputState {
        let mut s = InputState::new(Mapping::default());
        s.apply(
            &InputEvent::Connected {
                pad: 0,
                name: "pad".into(),
            },
            0.0,
        );
        s
    }

    #[test]
    fn ardusub_layout_signs() {
        let mut s = state();
        s.act(Action::GainUp);
        s.act(Action::GainUp); // 100 %
        s.apply(&axis(PadAxis::RightStickY, 1.0), 0.1);
        assert_eq!(s.wrench()[0], 1.0, "right stick up = forward");
        s.apply(&axis(PadAxis::RightStickY, 0.0), 0.1);
        s.apply(&axis(PadAxis::LeftStickY, 1.0), 0.1);
        assert_eq!(s.wrench()[2], -1.0, "left stick up = ascend (−Z)");
        s.apply(&axis(PadAxis::LeftStickY, 0.0), 0.1);
        s.apply(&axis(PadAxis::LeftStickX, 1.0), 0.1);
        assert_eq!(s.wrench()[5], 1.0, "left stick right = yaw right");
        // Shift: right stick flies pitch (up = nose down) and roll.
        s.apply(
            &InputEvent::Button {
                pad: 0,
                button: PadButton::RightTrigger,
                pressed: true,
            },
            0.2,
        );
        s.apply(&axis(PadAxis::RightStickY, 1.0), 0.2);
        let w = s.wrench();
        assert_eq!((w[0], w[4]), (0.0, -1.0));
    }

    #[test]
    fn radial_dead_zone_and_expo() {
        let mut s = state();
        // Diagonal inside the radial dead zone (r = 0.099): zero in both axes.
        s.apply(&axis(PadAxis::RightStickX, 0.07), 0.0);
        s.apply(&axis(PadAxis::RightStickY, 0.07), 0.0);
        assert_eq!(s.wrench(), [0.0; 6]);
        // Half stick straight up: r' = (0.5 − 0.1)/0.9 = 0.4444, expo 0.3: 0.7·0.4444 +
        // 0.3·0.4444³ = 0.33744, gain 0.5.
        s.apply(&axis(PadAxis::RightStickX, 0.0), 0.0);
        s.apply(&axis(PadAxis::RightStickY, 0.5), 0.0);
        let v: f64 = 4.0 / 9.0;
        let want = 0.5 * (0.7 * v + 0.3 * v.powi(3));
        assert!((s.wrench()[0] - want).abs() < 1e-6, "{}", s.wrench()[0]);
    }

    #[test]
    fn stale_sticks_go_neutral_but_fresh_ones_do_not() {
        let mut s = state();
        s.apply(&axis(PadAxis::RightStickY, 0.8), 1.0);
        assert_eq!(s.check_stale(2.9), None);
        assert!(s.check_stale(3.0).is_some());
        assert_eq!(s.wrench(), [0.0; 6]);
        assert_eq!(s.stale_trips, 1);
        // Neutral sticks are never stale.
        assert_eq!(s.check_stale(100.0), None);
    }

    #[test]
    fn non_finite_values_are_rejected_and_counted() {
        let mut s = state();
        s.apply(&axis(PadAxis::RightStickY, 0.5), 0.0);
        let before = s.wrench();
        assert!(matches!(
            s.apply(&axis(PadAxis::RightStickY, f32::NAN), 0.1),
            InputOutcome::Rejected(_)
        ));
        assert_eq!(s.wrench(), before);
        s.apply(
            &InputEvent::Action {
                action: Action::Nudge {
                    dof: Dof::Yaw,
                    step: f64::INFINITY,
                },
            },
            0.2,
        );
        assert_eq!(s.rejected, 2);
    }

    #[test]
    fn losing_the_last_pad_zeroes_the_sticks() {
        let mut s = state();
        s.apply(&axis(PadAxis::LeftStickX, -1.0), 0.0);
        assert_eq!(
            s.apply(&InputEvent::Disconnected { pad: 0 }, 0.1),
            InputOutcome::GamepadLost
        );
        assert_eq!(s.wrench(), [0.0; 6]);
    }

    #[test]
    fn gain_steps_between_limits_and_keys_latch() {
        let mut s = state();
        for _ in 0..5 {
            s.act(Action::GainDown);
        }
        assert_eq!(s.gain(), 0.25);
        for _ in 0..5 {
            s.act(Action::GainUp);
        }
        assert_eq!(s.gain(), 1.0);
        s.act(Action::Nudge {
            dof: Dof::Surge,
            step: 0.25,
        });
        s.act(Action::Nudge {
            dof: Dof::Surge,
            step: 0.25,
        });
        assert_eq!(s.wrench()[0], 0.5);
        s.act(Action::Neutral);
        assert_eq!(s.wrench(), [0.0; 6]);
    }

    #[test]
    fn mapping_round_trips_and_rejects_bad_files() {
        let m = Mapping::default();
        let text = m.to_toml();
        assert_eq!(Mapping::from_toml(&text, "m.toml").unwrap(), m);
        let bad = text.replace("dead_zone = 0.1", "dead_zone = 0.9");
        let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
        assert!(
            e.contains("m.toml") && e.contains("shaping.dead_zone = 0.9"),
            "{e}"
        );
        let bad = text.replace("expo = 0.3", "expo = 0.3\nexpoo = 1");
        let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
        assert!(e.contains("expoo"), "{e}");
        let bad = text.replace("manual = \"south\"", "manual = \"start\"");
        let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
        assert!(e.contains("buttons.arm and buttons.manual"), "{e}");
        let bad = text.replace("surge = \"right-stick-y\"", "surge = \"right-stick-q\"");
        let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
        assert!(e.contains("axes.surge"), "{e}");
    }

    #[test]
    fn events_serialise_as_flat_json_lines() {
        let e = InputEvent::Button {
            pad: 0,
            button: PadButton::Start,
            pressed: true,
        };
        let j = serde_json::to_string(&e).unwrap();
        assert_eq!(
            j,
            r#"{"kind":"button","pad":0,"button":"start","pressed":true}"#
        );
        let a: InputEvent = serde_json::from_str(
            r#"{"kind":"action","action":{"nudge":{"dof":"surge","step":0.25}}}"#,
        )
        .unwrap();
        assert_eq!(
            a,
            InputEvent::Action {
                action: Action::Nudge {
                    dof: Dof::Surge,
                    step: 0.25
                }
            }
        );
    }
}
