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

mod joystick;
mod mixer;
mod mount;
mod params;
mod sticks;
#[cfg(test)]
mod tests;

pub use joystick::*;
pub use mixer::*;
pub use mount::*;
pub use params::*;
pub use sticks::*;
