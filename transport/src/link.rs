//! The link trait and tether's own message types.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::Duration;

use nalgebra::{Vector3, Vector6};
use tether_plant::sensors::{PerSensor, Sample, SensorKind};
use tether_plant::{Eta, SimError, Vector8};

/// What a command asks the thrusters for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Normalised thruster commands T1..T8, each in −1..1 (the topside allocated; the vehicle
    /// clamps).
    Thrusters(Vector8),
    /// A normalised BODY wrench [X Y Z K M N], each axis in −1..1 of the vehicle's full stick
    /// (the vehicle allocates): what ArduSub's MANUAL_CONTROL and RC override carry.
    Wrench(Vector6<f64>),
}

/// Topside → vehicle, sent every control tick (a stream: the vehicle's failsafe watches for it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Arm (thrusters follow the setpoint) or disarm (thrusters neutral).
    pub armed: bool,
    /// Thruster commands or a normalised wrench.
    pub setpoint: Setpoint,
    /// Gamepad buttons down, bit n = SDL button n (A 0, B 1, …): a vehicle that applies its
    /// own button functions (ArduSub over MAVLink) reads them; others ignore them.
    pub buttons: u32,
    /// The setpoint comes from the autopilot holding some DoF (a hold, station keeping, a
    /// goal), not from the pilot's sticks alone: an ArduSub vehicle must then pass it through
    /// exactly (MANUAL mode, the mixer inverted), not read it as pilot sticks.
    pub closed_loop: bool,
    /// The pilot's mode that the vehicle is to fly itself (ArduSub's MANUAL, STABILIZE,
    /// ALT_HOLD) with this command's wrench as the pilot's sticks; None: the vehicle's mode is
    /// left as it is. A link asks the vehicle when this changes, and does not fight a mode the
    /// vehicle took on its own side (its buttons, another ground station).
    pub vehicle_mode: Option<VehicleMode>,
}

/// A pilot's mode that a vehicle with modes of its own flies itself (ArduSub over MAVLink).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VehicleMode {
    /// Open loop (ArduSub MANUAL).
    Manual,
    /// Roll, pitch and heading held (ArduSub STABILIZE).
    Stabilise,
    /// Stabilise plus depth (ArduSub ALT_HOLD).
    DepthHold,
}

impl VehicleMode {
    /// ArduSub's name of the mode: `MANUAL`, `STABILIZE`, `ALT_HOLD`.
    pub const fn name(self) -> &'static str {
        match self {
            VehicleMode::Manual => "MANUAL",
            VehicleMode::Stabilise => "STABILIZE",
            VehicleMode::DepthHold => "ALT_HOLD",
        }
    }
}

impl Command {
    /// Disarmed, thrusters neutral.
    pub const NEUTRAL: Command = Command {
        armed: false,
        setpoint: Setpoint::Thrusters(Vector8::from_array_storage(nalgebra::ArrayStorage([
            [0.0; 8]
        ]))),
        buttons: 0,
        closed_loop: false,
        vehicle_mode: None,
    };

    /// Nothing asked of the vehicle beyond holding still: the setpoint all zeros, open loop,
    /// no button down (armed or not).
    pub fn is_idle(&self) -> bool {
        let zero = match &self.setpoint {
            Setpoint::Thrusters(u) => u.iter().all(|x| *x == 0.0),
            Setpoint::Wrench(w) => w.iter().all(|x| *x == 0.0),
        };
        zero && self.buttons == 0 && !self.closed_loop
    }

    /// Thruster commands u (T1..T8, −1..1).
    pub fn thrusters(armed: bool, u: Vector8) -> Command {
        Command {
            armed,
            setpoint: Setpoint::Thrusters(u),
            buttons: 0,
            closed_loop: false,
            vehicle_mode: None,
        }
    }

    /// A normalised BODY wrench (each axis −1..1).
    pub fn wrench(armed: bool, w: Vector6<f64>) -> Command {
        Command {
            armed,
            setpoint: Setpoint::Wrench(w),
            buttons: 0,
            closed_loop: false,
            vehicle_mode: None,
        }
    }

    /// The thruster commands, if this command carries them.
    pub fn thruster_commands(&self) -> Option<&Vector8> {
        match &self.setpoint {
            Setpoint::Thrusters(u) => Some(u),
            Setpoint::Wrench(_) => None,
        }
    }

    /// Rejects non-finite values (a vehicle never moves on them).
    pub fn validate(&self) -> Result<(), LinkError> {
        let (what, values): (&str, &[f64]) = match &self.setpoint {
            Setpoint::Thrusters(u) => ("thruster commands", u.as_slice()),
            Setpoint::Wrench(w) => ("wrench", w.as_slice()),
        };
        if values.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(LinkError::Invalid {
                what: "command",
                why: format!("{what} must be finite, got {values:?}"),
            })
        }
    }
}

/// Vehicle → topside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Vehicle time, s.
    pub t_s: f64,
    /// Sequence number (increments per message).
    pub seq: u64,
    /// Pose η = [x y z φ θ ψ] (NED, m, rad).
    pub eta: Eta,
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
    /// The umbilical's pull, length and shape: a simulator with a cable knows them (over
    /// Zenoh the pull and length only).
    pub tether: Option<tether_plant::cable::CableSnapshot>,
    /// The camera mount's tilt and the lights, where the vehicle drives them itself
    /// (`tether sim --mavlink`: ArduSub's camera buttons).
    pub camera_mount: Option<CameraMount>,
    /// The vehicle's battery, where it reports one (MAVLink SYS_STATUS / BATTERY_STATUS, a
    /// simulator whose vehicle models its battery).
    pub battery: Option<Battery>,
}

/// A vehicle's battery as it reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// Terminal voltage, V.
    pub voltage_v: f64,
    /// Current drawn, A (None: not measured).
    pub current_a: Option<f64>,
    /// Charge drawn since the start, Ah (None: not measured).
    pub consumed_ah: Option<f64>,
    /// State of charge, 0–1 (None: unknown).
    pub remaining: Option<f64>,
    /// The vehicle's own low-battery failsafe is on (ArduSub's BATT_LOW_VOLT crossed).
    pub low: bool,
}

impl Battery {
    /// What a simulated vehicle's battery reports: `None` unless the vehicle models one.
    pub fn of_simulator(sim: &tether_plant::Simulator, low: bool) -> Option<Battery> {
        let p = sim.params().propulsion()?;
        p.battery.as_ref()?;
        let a = sim.actuators()?;
        Some(Battery {
            voltage_v: a.voltage_v,
            current_a: Some(a.current_a),
            consumed_ah: Some(a.charge_drawn_ah),
            remaining: Some(a.charge(p)),
            low,
        })
    }
}

/// A vehicle's camera mount and lights as it sets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraMount {
    /// Tilt, rad, positive up.
    pub tilt_rad: f64,
    /// Lights' level, 0 (off) .. 1 (full).
    pub lights: f32,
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
    /// One instrument delivers nothing for this long (a DVL's bottom lock lost, a USBL
    /// shadowed): fault injection on a simulator with sensors.
    SensorOutage {
        /// The instrument.
        sensor: SensorKind,
        /// Seconds.
        duration_s: f64,
    },
}

impl SimControl {
    /// What the control does, for messages.
    pub fn describe(&self) -> &'static str {
        match self {
            SimControl::SetCurrent(_) => "setting the current",
            SimControl::SetUncertainty { .. } => "model uncertainty",
            SimControl::Outage { .. } => "a link outage",
            SimControl::SensorOutage { .. } => "a sensor outage",
        }
    }
}

/// How a link's clock runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkClock {
    /// Each `recv` advances the vehicle one period (simulated time, as fast as possible).
    Lockstep,
    /// The vehicle runs on its own in real time.
    Realtime,
}

/// What a vehicle behind a link can do, so the console refuses what it cannot support up front
/// (a station keep without a position, a current on a real vehicle) instead of failing later.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capabilities {
    /// Accepts [`SimControl`]s (current, uncertainty, outages): a simulator.
    pub sim_control: bool,
    /// Telemetry carries the position (x, y): station keeping and goals need it (depth and
    /// attitude are always there).
    pub position: bool,
    /// Accepts [`Setpoint::Thrusters`].
    pub thruster_commands: bool,
    /// Accepts [`Setpoint::Wrench`].
    pub wrench_commands: bool,
    /// Applies ArduSub's gamepad button functions itself from [`Command::buttons`] (mode,
    /// arming, gain, trims, input hold): the console then does not.
    #[serde(default)]
    pub vehicle_buttons: bool,
    /// Delivers its instruments' samples ([`Link::sensor_samples`]): the topside can run its
    /// own navigation filter on them.
    #[serde(default)]
    pub sensors: bool,
}

impl Capabilities {
    /// A simulator that takes everything (the embedded simulator).
    pub const SIMULATOR: Capabilities = Capabilities {
        sim_control: true,
        position: true,
        thruster_commands: true,
        wrench_commands: true,
        vehicle_buttons: false,
        sensors: false,
    };
}

/// What a link measures of itself: shown in the console and recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LinkHealth {
    /// Telemetry messages received (0 on the embedded simulator: no wire).
    pub received: u64,
    /// Telemetry messages lost (sequence gaps).
    pub lost: u64,
    /// Telemetry that could not be parsed.
    pub malformed: u64,
    /// The last command → its echo in telemetry, s.
    pub last_rtt_s: Option<f64>,
    /// Sensor samples dropped per instrument because the console's queue was full (the
    /// real-time simulator's queue, the Zenoh inbox): the console fell behind draining them.
    pub samples_dropped: PerSensor<u64>,
}

impl LinkHealth {
    /// Telemetry was received over a wire (a remote link, not the embedded simulator).
    pub fn has_wire(&self) -> bool {
        self.received > 0
    }
    /// Sensor samples dropped, all instruments.
    pub fn samples_dropped_total(&self) -> u64 {
        self.samples_dropped.iter().map(|(_, n)| n).sum()
    }
}

/// What a MAVLink ground station heard on its link while it waited for a vehicle: how many
/// messages, and whose heartbeats (an error that says "nothing" and one that says "only
/// mavlink-server itself" send the pilot to different places).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Heard {
    /// Messages read (checked frames or JSON messages).
    pub messages: u64,
    /// Every sender whose HEARTBEAT came, first heard first (at most 16).
    pub heartbeats: Vec<HeardHeartbeat>,
}

/// One sender's heartbeat.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeardHeartbeat {
    /// Its MAVLink system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// Its MAV_TYPE, by name (`MAV_TYPE_ONBOARD_CONTROLLER`).
    pub mav_type: String,
    /// Whether it says it is an autopilot (MAV_AUTOPILOT other than INVALID).
    pub autopilot: bool,
}

impl Heard {
    /// Notes a heartbeat from `system_id`/`component_id` (each sender once).
    pub fn note(&mut self, hb: HeardHeartbeat) {
        let known = self
            .heartbeats
            .iter()
            .any(|h| (h.system_id, h.component_id) == (hb.system_id, hb.component_id));
        if !known && self.heartbeats.len() < 16 {
            self.heartbeats.push(hb);
        }
    }
}

impl fmt::Display for Heard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.messages == 0 {
            return f.write_str("nothing at all arrived");
        }
        if self.heartbeats.is_empty() {
            return write!(
                f,
                "{} messages arrived, none of them a HEARTBEAT",
                self.messages
            );
        }
        write!(
            f,
            "{} messages arrived; heartbeats only from",
            self.messages
        )?;
        for (i, h) in self.heartbeats.iter().enumerate() {
            let sep = if i == 0 { " " } else { ", " };
            write!(f, "{sep}{}/{} {}", h.system_id, h.component_id, h.mav_type)?;
            if !h.autopilot {
                f.write_str(" (not an autopilot)")?;
            }
        }
        Ok(())
    }
}

/// Errors of a link. Source errors are kept (`#[source]`), never flattened into a string.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A link string that is not one of the accepted forms.
    #[error(
        "link {spec:?}: {why}; expected sim, zenoh:<vehicle-id>, mavlink:<address> or blueos[-raw]:<zenoh-endpoint>"
    )]
    BadSpec {
        /// The string given.
        spec: String,
        /// What is wrong with it.
        why: String,
    },
    /// A link kind this build cannot open yet.
    #[error("link {spec}: {why}")]
    Unsupported {
        /// The link.
        spec: String,
        /// Why.
        why: &'static str,
    },
    /// The link's thread could not be started.
    #[error("cannot start the {thread} thread")]
    Spawn {
        /// Thread name.
        thread: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The vehicle side is gone (thread ended, socket closed).
    #[error("link closed: {0}")]
    Closed(&'static str),
    /// The vehicle does not take commands as fast as they are sent.
    #[error("the vehicle is not keeping up with the commands")]
    NotKeepingUp,
    /// The request needs a simulator link.
    #[error("{what} needs a simulator link (sim), not {link}")]
    NotASimulator {
        /// What was asked.
        what: &'static str,
        /// The link.
        link: String,
    },
    /// A simulator control on a link to a simulator whose control port was not given (ArduSub
    /// SITL on tether's physics: the physics answers on its own port).
    #[error(
        "{what} goes to the simulator behind {link}, and no control port for it was given (tether's ArduSub SITL physics listens on 127.0.0.1:9003, +10 per instance)"
    )]
    NoSimControl {
        /// What was asked.
        what: &'static str,
        /// The link.
        link: String,
    },
    /// The vehicle cannot take this kind of command.
    #[error("{link} does not accept {what}")]
    NotSupported {
        /// What was sent.
        what: &'static str,
        /// The link.
        link: String,
    },
    /// A command or control with a non-finite or out-of-range value.
    #[error("invalid {what}: {why}")]
    Invalid {
        /// Which message.
        what: &'static str,
        /// Why.
        why: String,
    },
    /// The simulated vehicle failed (bad set-up or non-finite state).
    #[error("vehicle simulation failed")]
    Vehicle(#[source] SimError),
    /// The Zenoh session failed.
    #[error("zenoh: {what}: {why}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// zenoh's message.
        why: String,
    },
    /// A MAVLink socket failed.
    #[error("mavlink: {what}: {why}")]
    Mavlink {
        /// What was being done.
        what: &'static str,
        /// The OS's message.
        why: String,
    },
    /// No Zenoh router answered at a BlueOS link's endpoint.
    #[error(
        "{link}: no Zenoh router answered at {endpoint} (waited {waited_s} s: {why}); is the vehicle's BlueOS up and its Zenoh router listening there (port 7447 by default)?"
    )]
    NoRouter {
        /// The link.
        link: String,
        /// The endpoint tried.
        endpoint: String,
        /// How long it waited, s.
        waited_s: f64,
        /// zenoh's message.
        why: String,
    },
    /// A BlueOS link's router answered, but no autopilot's heartbeat came on mavlink-server's
    /// topic.
    #[error(
        "{link}: the Zenoh router answered, but no vehicle's HEARTBEAT came on {topic} within {waited_s} s: {heard}; {hint}"
    )]
    NoHeartbeat {
        /// The link.
        link: String,
        /// The topic listened to (`mavlink/out`).
        topic: &'static str,
        /// How long it waited, s.
        waited_s: f64,
        /// What came meanwhile.
        heard: Heard,
        /// Where to look, from what was heard.
        hint: &'static str,
    },
    /// No vehicle answered on the link.
    #[error(
        "{link}: no vehicle answered within {waited_s} s (is the vehicle, or `tether sim`, running on that address?)"
    )]
    NoVehicle {
        /// The link.
        link: String,
        /// How long it waited, s.
        waited_s: f64,
    },
}

/// One link to one vehicle. The console's autopilot tick and the mission runner talk to every
/// vehicle (embedded simulator, Zenoh, MAVLink) only through this trait.
pub trait Link: Send {
    /// What the link is, for displays and reports (`sim`, `zenoh:rov1`, ...).
    fn describe(&self) -> String;
    /// The link's clock.
    fn clock(&self) -> LinkClock;
    /// What the vehicle can do.
    fn capabilities(&self) -> Capabilities;
    /// Sends a command (the latest one wins on the vehicle).
    fn send(&mut self, cmd: &Command) -> Result<(), LinkError>;
    /// The newest telemetry, waiting up to `timeout` when none is new; `Ok(None)` when nothing
    /// came. A lock-step link gives the initial state on the first call and advances the vehicle
    /// one period on every later call, ignoring `timeout`.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError>;
    /// Loss and round trip of a remote link, and the sensor samples its queue dropped (None for
    /// the embedded simulator without sensors, or lock-step: it has no queue).
    fn health(&self) -> Option<LinkHealth> {
        None
    }
    /// What the vehicle said since the last call (refusals and their reasons, mode and arming
    /// changes, failsafes), for the console's event log. Empty for links that say nothing.
    fn notices(&mut self) -> Vec<LinkNotice> {
        Vec::new()
    }
    /// Moves the instruments' samples received since the last call to `out` (each stamped
    /// with the vehicle time it was taken); nothing for a link without
    /// [`Capabilities::sensors`].
    fn sensor_samples(&mut self, _out: &mut Vec<Sample>) {}
    /// A simulator-only change; other links return [`LinkError::NotASimulator`].
    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        Err(LinkError::NotASimulator {
            what: ctl.describe(),
            link: self.describe(),
        })
    }
}

/// Something a link tells the console about the vehicle, for its event log: the cases the
/// console answers with advice of its own as data, the rest in the vehicle's (or the link's)
/// words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkNotice {
    /// The vehicle signs its frames and ignores this console's unsigned commands.
    SigningRequired,
    /// The vehicle did not answer arming three times: its ground-station id or signing is not
    /// this console's.
    ArmUnanswered {
        /// This console's MAVLink system id.
        gcs_system_id: u8,
    },
    /// Anything else, in words (STATUSTEXT, refusals, mode and arming changes).
    Said(String),
}

impl LinkNotice {
    /// A notice in words.
    pub fn said(text: impl Into<String>) -> LinkNotice {
        LinkNotice::Said(text.into())
    }
}

/// A notice equals the words it says (tests and logs compare it with text): a typed notice's
/// words are made to compare them, so the allocation is the comparison.
impl PartialEq<str> for LinkNotice {
    fn eq(&self, other: &str) -> bool {
        match self {
            LinkNotice::Said(text) => text == other,
            _ => self.to_string().as_str().eq(other),
        }
    }
}

impl PartialEq<String> for LinkNotice {
    fn eq(&self, other: &String) -> bool {
        <LinkNotice as PartialEq<str>>::eq(self, other.as_str())
    }
}

impl PartialEq<&str> for LinkNotice {
    fn eq(&self, other: &&str) -> bool {
        <LinkNotice as PartialEq<str>>::eq(self, other)
    }
}

impl fmt::Display for LinkNotice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkNotice::SigningRequired => f.write_str(
                "the vehicle signs its frames and ignores unsigned commands: it needs its signing key",
            ),
            LinkNotice::ArmUnanswered { gcs_system_id } => write!(
                f,
                "the vehicle does not answer arming (3 tries): is its MAV_GCS_SYSID {gcs_system_id}, and its signing key this console's?"
            ),
            LinkNotice::Said(text) => f.write_str(text),
        }
    }
}

/// Why a run was asked to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// SIGINT (Ctrl-C) or SIGTERM, or the pilot quit.
    Signal,
    /// SIGHUP: the terminal hung up (tmux killed, SSH dropped).
    HangUp,
    /// The terminal could not be read or written any more, or the UI thread failed.
    TerminalLost,
}

impl StopReason {
    fn code(self) -> u8 {
        match self {
            StopReason::Signal => 1,
            StopReason::HangUp => 2,
            StopReason::TerminalLost => 3,
        }
    }
    fn from_code(c: u8) -> Option<StopReason> {
        match c {
            1 => Some(StopReason::Signal),
            2 => Some(StopReason::HangUp),
            3 => Some(StopReason::TerminalLost),
            _ => None,
        }
    }
    /// Human text.
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::Signal => "stopped by signal (SIGINT/SIGTERM)",
            StopReason::HangUp => "the terminal hung up (SIGHUP)",
            StopReason::TerminalLost => "the terminal went away (input/output failed)",
        }
    }
}

/// A cooperative stop request (Ctrl-C, SIGTERM, SIGHUP, a lost terminal): loops poll it and
/// finish cleanly (recordings closed, vehicle disarmed). Cloned handles share one flag; the
/// first reason given is kept.
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicU8>);

impl CancelToken {
    /// A token not cancelled.
    pub fn new() -> CancelToken {
        CancelToken::default()
    }
    /// Asks every holder to stop for `reason`; returns true if it had been cancelled before
    /// (the first reason stays).
    pub fn cancel(&self, reason: StopReason) -> bool {
        self.0
            .compare_exchange(0, reason.code(), Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
    }
    /// Withdraws the request (a console that took a hang-up as "keep station keeping" waits
    /// for the next signal to stop).
    pub fn clear(&self) {
        self.0.store(0, Ordering::SeqCst);
    }
    /// True once cancelled.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed) != 0
    }
    /// Why it was cancelled, if it was.
    pub fn reason(&self) -> Option<StopReason> {
        StopReason::from_code(self.0.load(Ordering::SeqCst))
    }
}
