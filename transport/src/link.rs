//! The link trait and tether's own message types.

use std::time::Duration;

use nalgebra::{Vector3, Vector6};
use tether_plant::Vector8;

/// Topside → vehicle, sent every control tick (a stream: the vehicle's failsafe watches for it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Arm (thrusters follow `u`) or disarm (thrusters neutral).
    pub armed: bool,
    /// Normalised thruster commands T1..T8, each in −1..1 (the vehicle clamps).
    pub u: Vector8,
}

impl Command {
    /// Disarmed, thrusters neutral.
    pub const NEUTRAL: Command = Command {
        armed: false,
        u: Vector8::from_array_storage(nalgebra::ArrayStorage([[0.0; 8]])),
    };
}

/// Vehicle → topside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Vehicle time, s.
    pub t_s: f64,
    /// Sequence number (increments per message).
    pub seq: u64,
    /// Pose η = [x y z φ θ ψ] (NED, m, rad).
    pub eta: Vector6<f64>,
    /// Attitude quaternion BODY → NED as [x, y, z, w].
    pub quaternion_xyzw: [f64; 4],
    /// Body velocity ν (m/s, rad/s).
    pub nu: Vector6<f64>,
    /// The vehicle's arming state (it disarms itself when commands stop, see [`SimConfig`]).
    ///
    /// [`SimConfig`]: crate::SimConfig
    pub armed: bool,
    /// Thruster commands the vehicle applies now.
    pub u: Vector8,
    /// The vehicle disarmed itself because commands stopped (its failsafe).
    pub command_timeout: bool,
    /// True water current in NED (m/s): only simulators know it.
    pub current_ned_m_s: Option<Vector3<f64>>,
}

/// Changes only a simulator can make (mission steps `current`, `uncertainty`, link outages).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimControl {
    /// Constant NED current, m/s.
    SetCurrent(Vector3<f64>),
    /// Scale the plant's 18 hydrodynamic parameters by U(1 − f, 1 + f), seeded.
    SetUncertainty {
        /// Fraction f (0 ≤ f < 1).
        fraction: f64,
        /// Seed of the draw.
        seed: u64,
    },
    /// Drop all telemetry for this long (the vehicle keeps running): fault injection.
    Outage {
        /// Seconds.
        duration_s: f64,
    },
}

/// How a link's clock runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkClock {
    /// Each `recv` advances the vehicle one period (simulated time, as fast as possible).
    Lockstep,
    /// The vehicle runs on its own in real time.
    Realtime,
}

/// Errors of a link.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The vehicle side is gone (thread ended, socket closed).
    #[error("link closed: {0}")]
    Closed(String),
    /// The request needs a simulator link.
    #[error("{0} needs a simulator link (sim), not {1}")]
    NotASimulator(&'static str, String),
    /// A command or control with a non-finite or out-of-range value.
    #[error("invalid {what}: {why}")]
    Invalid {
        /// Which message.
        what: &'static str,
        /// Why.
        why: String,
    },
    /// The simulated vehicle failed (non-finite state).
    #[error("vehicle simulation failed: {0}")]
    Vehicle(String),
}

/// One link to one vehicle. The console's autopilot tick and the mission runner talk to every
/// vehicle (embedded simulator, Zenoh, MAVLink) only through this trait.
pub trait Link: Send {
    /// What the link is, for displays and reports (`sim`, `zenoh:rov1`, ...).
    fn describe(&self) -> String;
    /// The link's clock.
    fn clock(&self) -> LinkClock;
    /// Sends a command (the latest one wins on the vehicle).
    fn send(&mut self, cmd: &Command) -> Result<(), LinkError>;
    /// The newest telemetry, waiting up to `timeout` when none is new; `Ok(None)` when nothing
    /// came. A lock-step link advances the vehicle one period per call and ignores `timeout`.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError>;
    /// A simulator-only change; other links return [`LinkError::NotASimulator`].
    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        let what = match ctl {
            SimControl::SetCurrent(_) => "setting the current",
            SimControl::SetUncertainty { .. } => "model uncertainty",
            SimControl::Outage { .. } => "a link outage",
        };
        Err(LinkError::NotASimulator(what, self.describe()))
    }
}
