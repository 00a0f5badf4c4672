//! Pilot input after gilrs: tether's own gamepad event types (so scripts, recordings and tests
//! use the exact path the gamepad uses), the button/axis mapping (TOML, overridable), stick
//! shaping (radial dead zone, expo), pilot gain, and the input safety checks (stale input,
//! non-finite values, disconnection).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tether_autopilot::joystick::{
    ButtonFunction, HoldChange, InputHold, TRIM_HALF_RANGE_US, TRIM_MAX_US, TRIM_STEP_US,
    trim_stepped,
};
use tether_plant::Dof;

pub use mapping::*;

mod mapping;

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
    /// The camera mount or the lights (ArduSub's `mount_tilt_*`, `lights1_*`): the console
    /// applies them to the embedded simulator's camera.
    Camera(CameraStep),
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

/// One press of a camera button.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraStep {
    /// Tilt the mount up one step.
    TiltUp,
    /// Tilt it down one step.
    TiltDown,
    /// Level it.
    TiltCenter,
    /// Lights one step brighter.
    Brighter,
    /// Lights one step dimmer.
    Dimmer,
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

/// ArduSub's trim step in normalised units: 10 µs of the 400 µs half range.
pub const TRIM_STEP: f64 = TRIM_STEP_US / TRIM_HALF_RANGE_US;
/// ArduSub's trim limit in normalised units: ±200 µs.
pub const TRIM_MAX: f64 = TRIM_MAX_US / TRIM_HALF_RANGE_US;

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
    ToVehicle(PadButton, ButtonFunction),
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
    /// Input hold of surge, sway, heave (pre-gain), normalised.
    hold: InputHold,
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
            hold: InputHold::NORMALISED,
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
        self.hold.engaged()
    }

    /// ArduSub's input hold ([`InputHold::set`]) of the surge, sway and heave sticks. Returns
    /// true if a hold is now engaged.
    pub fn set_input_hold(&mut self) -> bool {
        let sticks = self.held_sticks();
        self.hold.set(sticks) == HoldChange::Set
    }

    /// Surge, sway, heave of the pilot's sticks: what the input hold holds.
    fn held_sticks(&self) -> [f64; 3] {
        let p = self.pilot_sticks();
        [Dof::Surge, Dof::Sway, Dof::Heave].map(|d| p[d.index()])
    }

    fn update_controls_reset(&mut self) {
        let sticks = self.held_sticks();
        self.hold.update(sticks);
    }

    /// The right stick flies pitch and roll (toggled or held).
    pub fn roll_pitch(&self) -> bool {
        self.roll_pitch_toggled || self.roll_pitch_held
    }

    /// Names of the connected gamepads.
    pub fn pads(&self) -> Vec<String> {
        self.pads.values().cloned().collect()
    }

    /// [`Self::pads`] into `out`, copied only when they differ from what it holds.
    pub fn pads_into(&self, out: &mut Vec<String>) {
        if out.len() != self.pads.len() || out.iter().zip(self.pads.values()).any(|(a, b)| a != b) {
            out.clear();
            out.extend(self.pads.values().cloned());
        }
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
                    (false, Some(ButtonFunction::RollPitchHold)) => {
                        self.roll_pitch_held = false;
                        InputOutcome::Sticks
                    }
                    (true, Some(f)) if self.vehicle_buttons && f.ardusub_has() => {
                        InputOutcome::ToVehicle(*button, f)
                    }
                    (true, Some(ButtonFunction::RollPitchHold)) => {
                        self.roll_pitch_held = true;
                        InputOutcome::Sticks
                    }
                    (true, Some(f)) => match action_of(f) {
                        Some(a) => self.act(a),
                        // Camera mount and lights: nothing on the console (over MAVLink to
                        // ArduSub the press already went out as a button bit).
                        None => InputOutcome::Sticks,
                    },
                    _ => InputOutcome::Sticks,
                }
            }
            InputEvent::Action { action } => self.act(action.clone()),
        }
    }

    fn act(&mut self, a: Action) -> InputOutcome {
        match a {
            Action::GainUp | Action::GainDown => {
                let gains = self.mapping.shaping.pilot_gain();
                self.gain = gains.stepped(self.gain, a == Action::GainUp);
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
                self.trim[k] = trim_stepped(self.trim[k], step, TRIM_MAX);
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
        let totals = self.hold.totals(held.map(|d| p[d.index()]));
        std::array::from_fn(|i| {
            let v = held
                .iter()
                .position(|d| d.index() == i)
                .map_or(p[i], |k| totals[k]);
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
