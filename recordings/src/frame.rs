//! What is logged: one [`Frame`] per controller tick and [`Event`]s. Plain data, no rerun types.

use crate::event::EventKind;
use nalgebra::Vector6;
use tether_plant::Eta;

/// Everything logged for one controller tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frame {
    /// Controller tick.
    pub tick: u64,
    /// Simulated (or vehicle) time, s.
    pub t_s: f64,
    /// Pose η = [x y z φ θ ψ] (NED, m, rad).
    pub eta: Eta,
    /// Body velocity ν = [u v w p q r] (BODY, m/s, rad/s).
    pub nu: Vector6<f64>,
    /// Attitude quaternion BODY → NED as [x, y, z, w].
    pub quaternion_xyzw: [f64; 4],
    /// Goal pose, if the autopilot has one.
    pub goal: Option<Eta>,
    /// Commanded wrench τ (BODY, N, N·m).
    pub tau_commanded: [f64; 6],
    /// Achieved wrench T·F(u).
    pub tau_achieved: [f64; 6],
    /// Thruster forces, N.
    pub thrust_n: [f64; 8],
    /// Thruster PWM, µs.
    pub pwm_us: [f64; 8],
    /// Saturated thrusters.
    pub saturated: u8,
    /// Which thrusters are saturated: bit k for T(k+1).
    pub saturated_mask: u8,
    /// Current in NED, m/s.
    pub current_ned_m_s: [f64; 3],
    /// A remote link's last command → telemetry round trip, s (None on the embedded link).
    pub link_rtt_s: Option<f64>,
    /// A remote link's telemetry lost so far (sequence gaps).
    pub link_lost: Option<u64>,
    /// Sensor samples the console's queue dropped so far, per instrument (None: no queue).
    pub samples_dropped: Option<tether_plant::sensors::PerSensor<u64>>,
    /// The controller's disturbance estimate d̂ (BODY, N, N·m), if it keeps one
    /// (model-based-dob).
    pub disturbance_body: Option<[f64; 6]>,
    /// The water current that estimate implies (NED, m/s).
    pub current_estimate_ned_m_s: Option<[f64; 3]>,
    /// The controller's integrator state ∫e_b (BODY), when a controller ran this tick.
    pub integral_body: Option<[f64; 6]>,
    /// Its feedforward (model) share of τ, N and N·m.
    pub tau_feedforward: Option<[f64; 6]>,
    /// Its feedback share of τ.
    pub tau_feedback: Option<[f64; 6]>,
    /// The navigation filter's estimate, when the autopilot flies on one.
    pub navigation: Option<NavFrame>,
    /// The umbilical (pull, length, shape), when the vehicle has one.
    pub tether: Option<tether_plant::cable::CableSnapshot>,
    /// What the pilot flies (mode, sticks, holds), when a console flies it: the camera's HUD.
    pub pilot: Option<PilotFrame>,
    /// The vehicle's battery, when it reports one.
    pub battery: Option<BatteryFrame>,
}

/// The battery at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryFrame {
    /// Terminal voltage, V.
    pub voltage_v: f64,
    /// Current drawn, A (NaN: not measured).
    pub current_a: f64,
    /// State of charge, % (NaN: unknown).
    pub charge_pct: f64,
}

impl BatteryFrame {
    /// A simulated vehicle's battery: its actuators' state under `spec`, when `spec` has a
    /// battery.
    pub fn of_actuators(
        a: &tether_plant::propulsion::ActuatorState,
        spec: &tether_plant::propulsion::Propulsion,
    ) -> Option<BatteryFrame> {
        spec.battery.as_ref()?;
        Some(BatteryFrame {
            voltage_v: a.voltage_v,
            current_a: a.current_a,
            charge_pct: 100.0 * a.charge(spec),
        })
    }
}

/// The pilot's side of a tick, drawn over the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotFrame {
    /// The console's mode (armed or not).
    pub mode: tether_autopilot::modes::Mode,
    /// The pilot's normalised wrench, −1..1 per DoF (surge, sway, heave, roll, pitch, yaw).
    pub stick: [f64; 6],
    /// What the holds hold (heading, depth, position), in stabilise, depth hold and station
    /// keeping.
    pub hold: Option<tether_autopilot::sticks::PilotStatus>,
}

/// One encoded camera picture, for the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoFrame {
    /// The camera's name (its entity is `camera/<name>`).
    pub camera: std::sync::Arc<str>,
    /// H.264 or H.265.
    pub codec: tether_video::Codec,
    /// One access unit, Annex B.
    pub data: Vec<u8>,
    /// A random-access picture.
    pub keyframe: bool,
    /// Its arrival on the session's clock (the `sim_time` of the telemetry it arrived with), s.
    pub t_s: f64,
    /// The sender's time of the picture, s (timeline `camera_time`).
    pub sender_time_s: f64,
}

/// What the navigation filter believed at a tick, beside the truth of the same [`Frame`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NavFrame {
    /// η̂ (NED, m, rad).
    pub eta_hat: [f64; 6],
    /// 1σ of position (NED, m) and attitude (BODY error angle, rad).
    pub sigma: [f64; 6],
    /// v̂_c (NED, m/s).
    pub current_ned_m_s: [f64; 3],
    /// NEES of position, attitude and linear velocity against the truth.
    pub nees: [f64; 3],
    /// Age of each instrument's newest sample (depth, IMU, compass, DVL, USBL), s; None: not
    /// fitted or nothing yet.
    pub age_s: tether_plant::sensors::PerSensor<Option<f64>>,
    /// The depth reading delivered at this tick, m.
    pub depth_m: Option<f64>,
    /// The compass heading delivered at this tick, rad.
    pub heading_rad: Option<f64>,
    /// The DVL velocity (BODY) delivered at this tick, m/s.
    pub dvl_body_m_s: Option<[f64; 3]>,
    /// The USBL fix (NED) delivered at this tick, m.
    pub usbl_ned_m: Option<[f64; 3]>,
    /// Mean NIS so far of depth, gyro, accelerometer, compass, DVL and USBL (0: none fused).
    pub nis: [f64; 6],
}

/// Severity of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Routine (mode change, arming).
    Info,
    /// Needs attention (saturation, stale input).
    Warn,
    /// A failsafe or failure.
    Error,
}

impl Level {
    /// Rerun's level name.
    pub const fn name(self) -> &'static str {
        match self {
            Level::Info => "INFO",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
        }
    }
}

/// A discrete event (mode changes, arming, failsafes, saturation): what it is as data, and the
/// words the console made of it for people.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Controller tick.
    pub tick: u64,
    /// Time, s.
    pub t_s: f64,
    /// Severity.
    pub level: Level,
    /// What happened, as data (review and the mission checks read this, never the text).
    pub kind: EventKind,
    /// Text.
    pub text: String,
}

impl Event {
    /// A [`EventKind::Note`]: the words say it all.
    pub fn note(tick: u64, t_s: f64, level: Level, text: String) -> Event {
        Event {
            tick,
            t_s,
            level,
            kind: EventKind::Note,
            text,
        }
    }
}
