//! ArduSub's joystick, once, for the pilot console and the simulated ArduSub vehicle: the button
//! functions (`JSButton::button_function_t`, the values of `BTNn_FUNCTION` / `BTNn_SFUNCTION`),
//! the default layout (`Sub::default_js_buttons`), the pilot-gain step, the trim step and the
//! input-hold rule of ArduSub/joystick.cpp (ArduPilot master, read for this module).
//!
//! The console works in normalised stick units (−1..1, heave about 0), the vehicle in
//! MANUAL_CONTROL's (x, y ±1000, z 0..1000 about 500) and RC microseconds; each passes its units
//! in ([`InputHold::NORMALISED`], [`InputHold::MANUAL_CONTROL`], [`TRIM_STEP_US`] /
//! [`TRIM_HALF_RANGE_US`]) and the rule is the same code.

use serde::{Deserialize, Serialize};

/// A button function: ArduSub's (`k_…` of `JSButton::button_function_t`) that tether models,
/// and tether's own three, which ArduSub does not have (a console applies them itself). The
/// names in mapping files are the serde names (kebab-case, e.g. `gain-up`); [`Self::ardusub_name`]
/// gives ArduSub's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ButtonFunction {
    /// `k_none`.
    #[serde(skip)]
    None,
    /// `k_shift`: while held, buttons do their shifted function (a mapping names its shift
    /// button apart, not as a function).
    #[serde(skip)]
    Shift,
    /// `k_arm` (enters manual).
    Arm,
    /// `k_disarm`.
    Disarm,
    /// `k_mode_manual`.
    #[serde(rename = "manual")]
    ModeManual,
    /// `k_mode_stabilize`.
    #[serde(rename = "stabilise")]
    ModeStabilize,
    /// `k_mode_depth_hold`.
    #[serde(rename = "depth-hold")]
    ModeDepthHold,
    /// `k_mount_center`: the camera mount (the embedded simulator's camera; ArduSub's own on a
    /// vehicle).
    MountCenter,
    /// `k_mount_tilt_up`.
    MountTiltUp,
    /// `k_mount_tilt_down`.
    MountTiltDown,
    /// `k_mount_pan_left`.
    MountPanLeft,
    /// `k_mount_pan_right`.
    MountPanRight,
    /// `k_lights1_brighter` (the simulated camera's lights).
    Lights1Brighter,
    /// `k_lights1_dimmer`.
    Lights1Dimmer,
    /// `k_gain_inc`: pilot gain one step up ([`PilotGain::stepped`]).
    #[serde(rename = "gain-up")]
    GainInc,
    /// `k_gain_dec`: one step down.
    #[serde(rename = "gain-down")]
    GainDec,
    /// `k_trim_pitch_inc`: pitch trim +[`TRIM_STEP_US`], repeating while held.
    #[serde(rename = "trim-pitch-up")]
    TrimPitchInc,
    /// `k_trim_pitch_dec`.
    #[serde(rename = "trim-pitch-down")]
    TrimPitchDec,
    /// `k_trim_roll_inc`.
    #[serde(rename = "trim-roll-up")]
    TrimRollInc,
    /// `k_trim_roll_dec`.
    #[serde(rename = "trim-roll-down")]
    TrimRollDec,
    /// `k_input_hold_set`: hold the surge, sway and heave sticks ([`InputHold::set`]).
    #[serde(rename = "input-hold")]
    InputHoldSet,
    /// `k_roll_pitch_toggle`: the right stick flies pitch and roll until pressed again.
    RollPitchToggle,
    /// tether: the right stick flies pitch and roll while held (tether 0.1's right shoulder).
    RollPitchHold,
    /// tether: station keeping.
    StationKeep,
    /// tether: the next controller variant.
    NextController,
}

impl ButtonFunction {
    /// ArduSub's name (`k_…` without the prefix), or tether's for its own.
    pub fn ardusub_name(self) -> &'static str {
        use ButtonFunction as F;
        match self {
            F::None => "none",
            F::Shift => "shift",
            F::Arm => "arm",
            F::Disarm => "disarm",
            F::ModeManual => "mode_manual",
            F::ModeStabilize => "mode_stabilize",
            F::ModeDepthHold => "mode_depth_hold",
            F::MountCenter => "mount_center",
            F::MountTiltUp => "mount_tilt_up",
            F::MountTiltDown => "mount_tilt_down",
            F::MountPanLeft => "mount_pan_left",
            F::MountPanRight => "mount_pan_right",
            F::Lights1Brighter => "lights1_brighter",
            F::Lights1Dimmer => "lights1_dimmer",
            F::GainInc => "gain_inc",
            F::GainDec => "gain_dec",
            F::TrimPitchInc => "trim_pitch_inc",
            F::TrimPitchDec => "trim_pitch_dec",
            F::TrimRollInc => "trim_roll_inc",
            F::TrimRollDec => "trim_roll_dec",
            F::InputHoldSet => "input_hold_set",
            F::RollPitchToggle => "roll_pitch_toggle",
            F::RollPitchHold => "tether_roll_pitch_hold",
            F::StationKeep => "tether_station_keep",
            F::NextController => "tether_next_controller",
        }
    }

    /// True for functions ArduSub's firmware has: over MAVLink to ArduSub the vehicle applies
    /// them from MANUAL_CONTROL's button bits, so a console does not.
    pub fn ardusub_has(self) -> bool {
        !matches!(
            self,
            ButtonFunction::StationKeep
                | ButtonFunction::NextController
                | ButtonFunction::RollPitchHold
        )
    }

    /// True for functions of hardware tether does not model (the mount's pan: the simulated
    /// camera tilts only) and for `none` / `shift`: a console has nothing to do for them.
    pub fn console_ignores(self) -> bool {
        use ButtonFunction as F;
        matches!(
            self,
            F::None | F::Shift | F::MountPanLeft | F::MountPanRight
        )
    }
}

/// ArduSub's default button functions, (function, shifted function) for buttons 0..15 in SDL's
/// / QGroundControl's numbering (A 0, B 1, X 2, Y 3, Back 4, Guide 5, Start 6, stick clicks 7
/// and 8, LB 9, RB 10, D-pad up, down, left, right 11..14): `Sub::default_js_buttons`,
/// ArduSub/joystick.cpp. The console's default mapping and the simulated vehicle both read this.
pub const DEFAULT_BUTTONS: [(ButtonFunction, ButtonFunction); 16] = {
    use ButtonFunction as F;
    [
        (F::None, F::None),
        (F::ModeManual, F::None),
        (F::ModeDepthHold, F::None),
        (F::ModeStabilize, F::None),
        (F::Disarm, F::None),
        (F::Shift, F::None),
        (F::Arm, F::None),
        (F::MountCenter, F::None),
        (F::InputHoldSet, F::None),
        (F::MountTiltDown, F::MountPanLeft),
        (F::MountTiltUp, F::MountPanRight),
        (F::GainInc, F::TrimPitchDec),
        (F::GainDec, F::TrimPitchInc),
        (F::Lights1Dimmer, F::TrimRollDec),
        (F::Lights1Brighter, F::TrimRollInc),
        (F::None, F::None),
    ]
};

/// ArduSub's pilot gain settings (`JS_GAIN_DEFAULT`, `JS_GAIN_MIN`, `JS_GAIN_MAX`,
/// `JS_GAIN_STEPS`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotGain {
    /// Gain at start, and the gain while `steps` is 1.
    pub default: f64,
    /// Smallest gain.
    pub min: f64,
    /// Largest gain.
    pub max: f64,
    /// Settings from `min` to `max`.
    pub steps: u32,
}

impl PilotGain {
    /// ArduSub's defaults: 0.5 in 0.25..1.0, 4 steps.
    pub const ARDUSUB: PilotGain = PilotGain {
        default: 0.5,
        min: 0.25,
        max: 1.0,
        steps: 4,
    };

    /// One step: (max − min)/(steps − 1), or 0 with a single setting.
    pub fn step(&self) -> f64 {
        if self.steps <= 1 {
            0.0
        } else {
            (self.max - self.min) / f64::from(self.steps - 1)
        }
    }

    /// The gain after `gain_inc` (`up`) or `gain_dec` from `gain`: ArduSub's
    /// gain = constrain(gain ± (max − min)/(steps − 1), min, max), and with one setting
    /// gain = constrain(default, min, max).
    pub fn stepped(&self, gain: f64, up: bool) -> f64 {
        if self.steps <= 1 {
            self.default.clamp(self.min, self.max)
        } else {
            let dir = if up { 1.0 } else { -1.0 };
            (gain + dir * self.step()).clamp(self.min, self.max)
        }
    }
}

/// ArduSub's trim step, µs of RC (`trim_pitch_inc` … add or take 10).
pub const TRIM_STEP_US: f64 = 10.0;
/// ArduSub's trim limit, ±µs of RC.
pub const TRIM_MAX_US: f64 = 200.0;
/// The RC half range the trims are added to (1500 ± 400 µs at full stick, gain 1): dividing by
/// it gives a trim in normalised stick units.
pub const TRIM_HALF_RANGE_US: f64 = 400.0;

/// A trim after one press: constrain(`trim` + `by`, ±`max`), in the caller's units (µs with
/// [`TRIM_MAX_US`], normalised with [`TRIM_MAX_US`] / [`TRIM_HALF_RANGE_US`]).
pub fn trim_stepped(trim: f64, by: f64, max: f64) -> f64 {
    (trim + by).clamp(-max, max)
}

/// What [`InputHold::set`] did (ArduSub says it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldChange {
    /// A hold is engaged ("#Input Hold Set").
    Set,
    /// A hold was engaged and no longer is ("#Input Hold Disabled").
    Released,
    /// No hold before or after.
    Unchanged,
}

/// ArduSub's input hold of the x (surge), y (sway) and z (heave) sticks: `input_hold_set` keeps
/// each stick beyond its threshold; until all three are back inside their thresholds
/// (`controls_reset_since_input_hold`) the sticks are ignored and the held values flown, after
/// that the sticks add to them. Pressed again with the sticks neutral, it releases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputHold {
    /// Held x, y, z (z about neutral), the caller's units.
    pub held: [f64; 3],
    /// The sticks went back inside their thresholds since the hold was set.
    pub controls_reset: bool,
    /// A stick beyond this is held; inside it, it is neutral.
    pub threshold: [f64; 3],
}

impl InputHold {
    /// In MANUAL_CONTROL units: 50 of x, y's ±1000 and of z's ±500 about 500 (ArduSub's).
    pub const MANUAL_CONTROL: InputHold = InputHold::released([50.0, 50.0, 50.0]);
    /// In normalised stick units (the same fractions: 5 % of x, y, 10 % of z's half range).
    pub const NORMALISED: InputHold = InputHold::released([0.05, 0.05, 0.1]);

    /// No hold, with these thresholds.
    pub const fn released(threshold: [f64; 3]) -> InputHold {
        InputHold {
            held: [0.0; 3],
            controls_reset: true,
            threshold,
        }
    }

    /// The held sticks if a hold is engaged.
    pub fn engaged(&self) -> Option<[f64; 3]> {
        self.held.iter().any(|v| *v != 0.0).then_some(self.held)
    }

    /// `input_hold_set` with the sticks at `sticks` (x, y, z about neutral).
    pub fn set(&mut self, sticks: [f64; 3]) -> HoldChange {
        let was = self.engaged().is_some();
        self.held = std::array::from_fn(|i| {
            if sticks[i].abs() > self.threshold[i] {
                sticks[i]
            } else {
                0.0
            }
        });
        let engaged = self.engaged().is_some();
        self.controls_reset = !engaged;
        match (was, engaged) {
            (_, true) => HoldChange::Set,
            (true, false) => HoldChange::Released,
            (false, false) => HoldChange::Unchanged,
        }
    }

    /// Notes the sticks at `sticks`: once all three are inside their thresholds, the sticks
    /// count again.
    pub fn update(&mut self, sticks: [f64; 3]) {
        if !self.controls_reset {
            self.controls_reset = (0..3).all(|i| sticks[i].abs() < self.threshold[i]);
        }
    }

    /// What is flown with the sticks at `sticks`: the held values alone until the sticks were
    /// back at neutral, then sticks + held.
    pub fn totals(&self, sticks: [f64; 3]) -> [f64; 3] {
        if self.controls_reset {
            std::array::from_fn(|i| sticks[i] + self.held[i])
        } else {
            self.held
        }
    }

    /// ArduSub's order within one MANUAL_CONTROL: the totals on the flag as it was, then the
    /// flag updated from these sticks.
    pub fn advance(&mut self, sticks: [f64; 3]) -> [f64; 3] {
        let t = self.totals(sticks);
        self.update(sticks);
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_steps_as_joystick_cpp_constrains_them() {
        let g = PilotGain::ARDUSUB;
        assert_eq!(g.step(), 0.25);
        assert_eq!(g.stepped(0.5, true), 0.75);
        assert_eq!(g.stepped(1.0, true), 1.0);
        assert_eq!(g.stepped(0.25, false), 0.25);
        let one = PilotGain { steps: 1, ..g };
        assert_eq!(
            one.stepped(0.9, true),
            0.5,
            "one setting: back to the default"
        );
        assert_eq!(one.step(), 0.0);
    }

    #[test]
    fn trims_step_by_ten_microseconds_up_to_two_hundred() {
        let mut t = 0.0;
        for _ in 0..25 {
            t = trim_stepped(t, TRIM_STEP_US, TRIM_MAX_US);
        }
        assert_eq!(t, 200.0);
        assert_eq!(trim_stepped(-195.0, -TRIM_STEP_US, TRIM_MAX_US), -200.0);
        let n = TRIM_STEP_US / TRIM_HALF_RANGE_US;
        assert_eq!(n, 0.025);
        assert_eq!(trim_stepped(0.49, n, TRIM_MAX_US / TRIM_HALF_RANGE_US), 0.5);
    }

    #[test]
    fn input_hold_ignores_the_sticks_until_neutral_then_adds_them() {
        let mut h = InputHold::MANUAL_CONTROL;
        assert_eq!(h.set([600.0, 30.0, 300.0]), HoldChange::Set);
        assert_eq!(h.held, [600.0, 0.0, 300.0], "y inside 50 is not held");
        assert_eq!(h.advance([900.0, 0.0, 300.0]), [600.0, 0.0, 300.0]);
        assert_eq!(
            h.advance([0.0, 0.0, 0.0]),
            [600.0, 0.0, 300.0],
            "the tick the sticks come back still flies the hold"
        );
        assert!(h.controls_reset);
        assert_eq!(h.advance([100.0, 0.0, 0.0]), [700.0, 0.0, 300.0]);
        assert_eq!(h.set([0.0, 0.0, 0.0]), HoldChange::Released);
        assert_eq!(h.engaged(), None);
        assert_eq!(h.set([10.0, 0.0, 0.0]), HoldChange::Unchanged);
        let mut n = InputHold::NORMALISED;
        assert_eq!(
            n.set([0.0, 0.0, 0.08]),
            HoldChange::Unchanged,
            "heave's 10 %"
        );
        assert_eq!(n.set([0.0, 0.0, 0.2]), HoldChange::Set);
    }

    #[test]
    fn the_default_layout_is_joystick_cpps() {
        use ButtonFunction as F;
        assert_eq!(DEFAULT_BUTTONS[5].0, F::Shift);
        assert_eq!(DEFAULT_BUTTONS[8].0, F::InputHoldSet);
        assert_eq!(DEFAULT_BUTTONS[11], (F::GainInc, F::TrimPitchDec));
        assert_eq!(DEFAULT_BUTTONS[14], (F::Lights1Brighter, F::TrimRollInc));
        assert!(
            DEFAULT_BUTTONS
                .iter()
                .all(|(f, s)| f.ardusub_has() && s.ardusub_has())
        );
        assert_eq!(F::ModeDepthHold.ardusub_name(), "mode_depth_hold");
    }
}
