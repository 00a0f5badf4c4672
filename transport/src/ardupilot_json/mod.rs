//! `tether sim --ardupilot-json`: tether's plant as the physics of real ArduSub SITL firmware,
//! over ArduPilot's JSON SITL interface (libraries/SITL/SIM_JSON.cpp, as `../shared/ardusub/
//! README.md` documents it).
//!
//! SITL → physics: UDP datagrams `u16 magic (18458, or 29569 with 32 channels), u16 frame_rate,
//! u32 frame_count, u16 pwm[16 | 32]`, little-endian. Each one steps the plant by 1/frame_rate
//! with ArduSub's motor outputs (channels 1–8 = M1..M8) mapped onto the thesis's T1..T8 by
//! [`MotorMap`] (from the geometry) and turned into thrust by the vehicle file's curve
//! (u = (pwm − 1500)/400 through `ThrustCurve::force_n`: the T200's dead zone and asymmetry).
//! Physics → SITL: one JSON object between newlines, no space after the colons: `timestamp`
//! (s), `imu.gyro` (BODY rates, rad/s), `imu.accel_body` (specific force in BODY, m/s²: at rest
//! level [0, 0, −9.81]), `position` and `velocity` (NED, m, m/s), `quaternion` [w x y z]. SITL's
//! clock follows `timestamp`, so the pair runs in lock-step on the physics clock.
//!
//! Simulator controls during a run (current, model uncertainty) come as the Zenoh wire's sim
//! message (`transport/ZENOH.md`, vehicle id [`PHYSICS_ID`]) in UDP datagrams on
//! [`JsonSitlConfig::control`] (127.0.0.1:9003 + 10 per instance by default); each one is
//! answered with a [`SimAck`]. The console's MAVLink link sends them (`--sim-control`), so a
//! mission's `current` and `uncertainty` steps work through ArduSub as on the other simulators.
//! Outages are the link's: the console's MAVLink link drops the telemetry itself.

use std::net::SocketAddr;
use std::path::PathBuf;

use nalgebra::Vector3;
use tether_plant::{State, Vector8};

use crate::ardusub::{MotorMap, motor_out_of_pwm};
use crate::embedded::SimConfig;

/// The vehicle id the JSON physics answers to in sim messages (the address names the instance).
pub const PHYSICS_ID: &str = "ardupilot-json";

/// The answer to a sim message on the control port.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimAck {
    /// Schema version (1).
    pub v: u32,
    /// The control was applied.
    pub ok: bool,
    /// What was applied, or why not.
    pub text: String,
}

/// The JSON physics server's set-up.
#[derive(Debug, Clone)]
pub struct JsonSitlConfig {
    /// Where SITL sends its servo packets: 127.0.0.1:9002 (+10 per SITL instance).
    pub bind: SocketAddr,
    /// The plant (its parameters, environment and initial state; the step is 1/frame_rate).
    pub sim: SimConfig,
    /// Write one CSV line per `trace_every` packets: t, x, y, z, φ, θ, ψ, u, v, w, p, q, r and
    /// the eight PWMs (truth, for tests and plots).
    pub trace: Option<PathBuf>,
    /// Packets between trace lines (1 = every physics step).
    pub trace_every: u32,
    /// Where sim messages (current, uncertainty) are taken during the run; None: no control.
    pub control: Option<SocketAddr>,
    /// Packets between two [`PhysicsSample`]s handed to the observer (1 = every step).
    pub observe_every: u32,
}

/// The control port of SITL instance `n`: 127.0.0.1:9003 + 10·n.
pub fn control_address(instance: u16) -> Option<SocketAddr> {
    let port = 9003u16.checked_add(instance.checked_mul(10)?)?;
    Some(SocketAddr::from(([127, 0, 0, 1], port)))
}

/// One physics step as an observer (the recording) sees it: the truth and ArduSub's outputs.
#[derive(Debug, Clone, Copy)]
pub struct PhysicsSample<'a> {
    /// Physics time, s.
    pub t_s: f64,
    /// The plant's state after the step.
    pub state: &'a State,
    /// ArduSub's PWM of thrusters T1..T8 (the channel of each through the motor map), µs.
    pub pwm_by_thruster: [u16; 8],
    /// ArduSub's PWM of channels 9..16 (SERVO10 the camera mount's tilt), µs; 0: not driven.
    pub aux_pwm: [u16; 8],
    /// The thesis thruster commands T1..T8 they map to (−1..1).
    pub u: Vector8,
    /// Thruster forces T1..T8, N.
    pub thrust_n: Vector8,
    /// The achieved wrench T·F(u) (BODY, N, N·m).
    pub tau: [f64; 6],
    /// The NED current, m/s.
    pub current_ned_m_s: Vector3<f64>,
    /// The umbilical, when the plant has one.
    pub tether: Option<tether_plant::cable::CableSnapshot>,
}

/// What the physics server counted, returned when it stops.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct JsonSitlStats {
    /// Servo packets that stepped the plant.
    pub packets: u64,
    /// Datagrams that were not servo packets (wrong size or magic), dropped.
    pub bad_packets: u64,
    /// Repeated frames (SITL resending: the plant was not stepped again).
    pub repeated: u64,
    /// Physics time at the end, s.
    pub t_s: f64,
    /// Pose at the end.
    pub eta: [f64; 6],
    /// Frame rate SITL asked for, Hz.
    pub frame_rate_hz: u16,
    /// Sim messages applied.
    pub controls_applied: u64,
    /// Sim messages refused (malformed, out of range, an outage).
    pub controls_refused: u64,
    /// Datagrams (state replies, control acks) the socket would not send.
    pub send_failures: u64,
    /// Trace rows that could not be written (the trace stops at the first).
    pub trace_failures: u64,
}

const MAGIC_16: u16 = 18458;
const MAGIC_32: u16 = 29569;
const G: f64 = 9.80665;

/// A parsed servo packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoPacket {
    /// Physics steps per second SITL wants.
    pub frame_rate: u16,
    /// SITL's frame counter.
    pub frame_count: u32,
    /// PWM of channels 1..8, µs.
    pub pwm: [u16; 8],
    /// PWM of channels 9..16 (the camera mount's SERVO10, lights), µs; 0 where not driven.
    pub aux_pwm: [u16; 8],
}

/// Parses SITL's servo packet (16 or 32 channels); None for anything else.
pub fn parse_servo_packet(b: &[u8]) -> Option<ServoPacket> {
    let u16_at = |i: usize| b.get(i..i + 2).map(|s| u16::from_le_bytes([s[0], s[1]]));
    let magic = u16_at(0)?;
    // 16 channels (40 bytes) or, with SERVO_32_ENABLE, 32 (72 bytes); tether reads 1..16.
    if !matches!((magic, b.len()), (MAGIC_16, 40) | (MAGIC_32, 72)) {
        return None;
    }
    let frame_rate = u16_at(2)?;
    let frame_count = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
    let mut pwm = [0u16; 8];
    for (k, p) in pwm.iter_mut().enumerate() {
        *p = u16_at(8 + 2 * k)?;
    }
    let mut aux_pwm = [0u16; 8];
    for (k, p) in aux_pwm.iter_mut().enumerate() {
        *p = u16_at(24 + 2 * k)?;
    }
    (frame_rate > 0).then_some(ServoPacket {
        frame_rate,
        frame_count,
        pwm,
        aux_pwm,
    })
}

/// The thesis thruster commands of ArduSub's channels 1..8 (M1..M8): u = sign·(pwm − 1500)/400;
/// a channel at 0 (not driven) is neutral.
pub fn thruster_commands(map: &MotorMap, pwm: &[u16; 8]) -> Vector8 {
    let out = pwm.map(|p| if p == 0 { 0.0 } else { motor_out_of_pwm(p) });
    map.thruster_commands(&out)
}

/// The JSON state message SITL reads (no space after the colons).
pub fn state_json(
    t_s: f64,
    gyro: &Vector3<f64>,
    accel_body: &Vector3<f64>,
    position: &Vector3<f64>,
    velocity: &Vector3<f64>,
    quaternion_wxyz: [f64; 4],
) -> String {
    let v3 = |v: &Vector3<f64>| format!("[{:.9}, {:.9}, {:.9}]", v.x, v.y, v.z);
    let q = quaternion_wxyz;
    format!(
        "\n{{\"timestamp\":{t_s:.6},\"imu\":{{\"gyro\":{},\"accel_body\":{}}},\"position\":{},\"velocity\":{},\"quaternion\":[{:.9}, {:.9}, {:.9}, {:.9}]}}\n",
        v3(gyro),
        v3(accel_body),
        v3(position),
        v3(velocity),
        q[0],
        q[1],
        q[2],
        q[3]
    )
}

mod server;
pub use server::serve_ardupilot_json;

#[cfg(test)]
mod tests;
