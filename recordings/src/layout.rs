//! The entity layout of a tether recording: every path and timeline in one place.
//!
//! `world` carries NED view coordinates (x north, y east, z down = "FRD"); the vehicle, its hull,
//! its eight thrust arrows, the goal, a decimated trail and the current live under it. Time series
//! are one scalar entity each so the viewer plots and names them individually.

use tether_plant::sensors::SensorKind;

/// Rerun application id of every tether recording.
pub const APP_ID: &str = "tether";

/// Simulated (or vehicle) time, a duration in seconds.
pub const TIMELINE_SIM: &str = "sim_time";
/// Controller tick counter.
pub const TIMELINE_TICK: &str = "tick";

/// The sender's time of a camera picture (RTP or BlueOS timestamp), a duration in seconds.
pub const TIMELINE_CAMERA: &str = "camera_time";

/// Cameras: `camera/<name>` is a `VideoStream`, its HUD under `camera/<name>/hud`.
pub const CAMERAS: &str = "camera";

/// `camera/<name>`.
pub fn camera(name: &str) -> String {
    format!("{CAMERAS}/{name}")
}

/// NED world frame.
pub const WORLD: &str = "world";
/// Vehicle pose (Transform3D, BODY → NED).
pub const VEHICLE: &str = "world/vehicle";
/// Hull box, BlueROV2 Heavy ≈ 0.457 × 0.575 × 0.254 m.
pub const HULL: &str = "world/vehicle/hull";
/// Eight thrust arrows at the thruster positions (BODY), length ∝ force.
pub const THRUSTERS: &str = "world/vehicle/thrusters";
/// Goal pose (Transform3D) with a ghost hull.
pub const GOAL: &str = "world/goal";
/// Decimated trail of positions.
pub const TRAIL: &str = "world/trail";
/// A 6 m grid 1.5 m below the vehicle's first position: scale and floor of the 3D view.
pub const SEABED: &str = "world/seabed";
/// Current arrow at the vehicle.
pub const CURRENT: &str = "world/current";
/// The umbilical's shape, a line strip through its nodes (10 Hz).
pub const TETHER_SHAPE: &str = "world/tether";
/// The umbilical's tension at the vehicle, N (a series group).
pub const TETHER_TENSION: &str = "tether/tension";
/// The tension of each span of the umbilical from the vehicle end, N (one series per span,
/// 10 Hz; `span 1` at the vehicle).
pub const TETHER_SPANS: &str = "tether/spans";
/// Text log of mode changes, arming, failsafes, saturation.
pub const EVENTS: &str = "events";
/// Number of saturated thrusters per tick.
pub const SATURATION: &str = "saturation/thrusters";

/// A remote link's command → telemetry round trip, ms.
pub const LINK_RTT: &str = "link/rtt_ms";
/// A remote link's telemetry lost so far (sequence gaps).
pub const LINK_LOST: &str = "link/lost";
/// Sensor samples the console's queue dropped, per instrument (`…/depth` … `…/usbl`).
pub const LINK_SAMPLES_DROPPED: &str = "link/samples_dropped";
/// The instruments' names in [`SensorKind::ALL`] order (the series under
/// [`LINK_SAMPLES_DROPPED`]).
pub const SENSOR_NAMES: [&str; SensorKind::ALL.len()] = {
    let mut n = [""; SensorKind::ALL.len()];
    let mut i = 0;
    while i < SensorKind::ALL.len() {
        n[i] = SensorKind::ALL[i].name();
        i += 1;
    }
    n
};

/// Hull size (length, beam, height), m.
pub const HULL_SIZE_M: [f32; 3] = [0.457, 0.575, 0.254];
/// Thrust arrow length per newton, m/N.
pub const ARROW_M_PER_N: f32 = 0.01;

/// Names of the six pose coordinates (NED, m and rad) used under `pose/`, `goal/`, `error/`.
pub const ETA_NAMES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
/// Names of the six body-velocity components used under `nu/` (SNAME, BODY, m/s and rad/s).
pub const NU_NAMES: [&str; 6] = ["u", "v", "w", "p", "q", "r"];
/// Names of the six wrench components used under `tau/commanded/` and `tau/achieved/`.
pub const TAU_NAMES: [&str; 6] = ["X", "Y", "Z", "K", "M", "N"];
/// Thruster names used under `thrust/` and `pwm/`.
pub const THRUSTER_NAMES: [&str; 8] = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8"];

/// Where an instrument's sample age is logged, s (a kind added to `SensorKind` is a compile
/// error here).
pub const fn nav_age(kind: SensorKind) -> &'static str {
    match kind {
        SensorKind::Depth => "navigation/age/depth",
        SensorKind::Imu => "navigation/age/imu",
        SensorKind::Compass => "navigation/age/compass",
        SensorKind::Dvl => "navigation/age/dvl",
        SensorKind::Usbl => "navigation/age/usbl",
    }
}
/// The depth readings, m.
pub const NAV_SAMPLE_DEPTH: &str = "navigation/sample/depth";
/// The compass readings, rad.
pub const NAV_SAMPLE_HEADING: &str = "navigation/sample/compass";
/// The filter's innovation streams (mean NIS, logged at 10 Hz).
pub const NIS_NAMES: [&str; 6] = ["depth", "gyro", "accel", "compass", "dvl", "usbl"];

/// Which thrusters are saturated, a bit mask (bit k: T(k+1)), per tick.
pub const SATURATION_MASK: &str = "saturation/mask";
/// Every how many ticks the controller's internals are logged (10 Hz at 100 Hz): they explain a
/// response, which takes seconds, and at the full rate they would add 30 % to a file.
pub const INTERNALS_EVERY_TICKS: u64 = 10;
/// Names of the six DoFs under `controller/integral/` (BODY, like e_b).
pub const DOF_NAMES: [&str; 6] = ["surge", "sway", "heave", "roll", "pitch", "yaw"];

/// `pose/<name>` for η component `i`.
pub fn pose(i: usize) -> String {
    format!("pose/{}", ETA_NAMES[i])
}
/// `nu/<name>` for ν component `i`.
pub fn nu(i: usize) -> String {
    format!("nu/{}", NU_NAMES[i])
}
/// `goal/<name>`.
pub fn goal(i: usize) -> String {
    format!("goal/{}", ETA_NAMES[i])
}
/// `error/<name>` (goal − pose, angles wrapped).
pub fn error(i: usize) -> String {
    format!("error/{}", ETA_NAMES[i])
}
/// `tau/commanded/<name>`.
pub fn tau_commanded(i: usize) -> String {
    format!("tau/commanded/{}", TAU_NAMES[i])
}
/// `tau/achieved/<name>`.
pub fn tau_achieved(i: usize) -> String {
    format!("tau/achieved/{}", TAU_NAMES[i])
}
/// `thrust/T<k>` (N).
pub fn thrust(k: usize) -> String {
    format!("thrust/{}", THRUSTER_NAMES[k])
}
/// `estimate/disturbance/<name>`: a disturbance observer's d̂ (BODY, N, N·m).
pub fn disturbance(i: usize) -> String {
    format!("estimate/disturbance/{}", TAU_NAMES[i])
}
/// `estimate/current/<x|y|z>`: the current the observer's d̂ implies (NED, m/s).
pub fn current_estimate(i: usize) -> String {
    format!("estimate/current/{}", ETA_NAMES[i])
}
/// `pwm/T<k>` (µs).
pub fn pwm(k: usize) -> String {
    format!("pwm/{}", THRUSTER_NAMES[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_follow_the_design() {
        assert_eq!(pose(2), "pose/z");
        assert_eq!(error(5), "error/yaw");
        assert_eq!(tau_achieved(3), "tau/achieved/K");
        assert_eq!(thrust(7), "thrust/T8");
        assert_eq!(pwm(0), "pwm/T1");
        assert_eq!(nu(4), "nu/q");
        assert!(HULL.starts_with(VEHICLE) && VEHICLE.starts_with(WORLD));
    }
}
