//! The console as a MAVLink ground station of an ArduSub vehicle (a real BlueROV2 behind
//! BlueOS, ArduSub SITL, or `tether sim --mavlink`): [`MavlinkLink`].
//!
//! - HEARTBEAT at 1 Hz as a GCS (system id 255 by default); [`MavlinkLink::connect`] waits for
//!   the vehicle's heartbeat, asks for the streams the autopilot needs (ATTITUDE and
//!   LOCAL_POSITION_NED at 50 Hz, SERVO_OUTPUT_RAW at 10 Hz, by REQUEST_DATA_STREAM and
//!   MAV_CMD_SET_MESSAGE_INTERVAL), reads JS_GAIN_DEFAULT, and waits for the first ATTITUDE.
//! - Arming follows the console's command on change (MAV_CMD_COMPONENT_ARM_DISARM, retried
//!   each second until accepted; MANUAL first, by MAV_CMD_DO_SET_MODE, when the autopilot holds
//!   a DoF); the vehicle may arm or disarm on its own side and is not fought. A refusal's
//!   COMMAND_ACK and the vehicle's STATUSTEXT reason become notices.
//! - The pad's buttons go out as MANUAL_CONTROL bits; the vehicle's own layout applies them.
//! - Pilot sticks alone go out as a joystick would (the vehicle's gain applies). The autopilot
//!   holding a DoF flies the vehicle in MANUAL through MANUAL_CONTROL at 25 Hz: the
//!   normalised wrench → the wrench τ → ArduSub's six mixer inputs by the inverse of its mixer
//!   on this vehicle's geometry ([`crate::ardusub::WrenchMixer`]: forward also pitches the
//!   vehicle, the inverse compensates with the pitch input) → sticks. x, y, z and r are scaled
//!   by the vehicle's pilot gain, so the autopilot's authority in surge, sway, heave and yaw is
//!   that gain (0.5 by default) of full thrust; roll and pitch (s, t) are not; each input
//!   saturates alone.
//!   Sticks stay neutral until the vehicle is armed. When the console stops commanding (no
//!   `send` for 0.5 s) the link stops sending MANUAL_CONTROL, so the vehicle's own
//!   pilot-input failsafe acts.
//! - Other ground stations: a GCS heartbeat from another station (QGroundControl on UDP, a
//!   second console on BlueOS's Zenoh) is told once; while the vehicle is armed and this
//!   console does not command it armed (nor presses a button), it sends no MANUAL_CONTROL, so
//!   its neutral sticks never mix with the other pilot's.
//! - Carriers: the same station runs over a socket ([`MavlinkLink::connect`]) or over BlueOS's
//!   Zenoh topics (`crate::blueos::connect`), through [`Carrier`].
//! - Telemetry: one [`Telemetry`] per ATTITUDE (attitude and body rates), with the position of
//!   LOCAL_POSITION_NED when the vehicle has one (else the depth of GLOBAL_POSITION_INT), the
//!   thruster commands of SERVO_OUTPUT_RAW through the motor map, the arming state of
//!   HEARTBEAT. The link's health: frames lost (sequence gaps), dropped, TIMESYNC round trip.
//! - Simulator controls: with [`MavlinkOptions::sim_control`] (the control port of `tether sim
//!   --ardupilot-json` behind ArduSub SITL) the current and model uncertainty go there as the
//!   Zenoh wire's sim message, each answered within [`SIM_ACK_WAIT`]; an outage is the link's
//!   own (its telemetry is dropped for that long, the vehicle keeps running), with or without.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};
use nalgebra::{Vector3, Vector6};
use tether_plant::{Eta, Params, Vector8};

use super::carrier::{Carrier, SocketCarrier};
use super::frame::{Parser, SigningKey, Writer};
use super::json::JsonFault;
use super::sim_vehicle::{nu_from, param_name, quaternion_xyzw};
use super::socket::{Address, Endpoint};
use crate::ardusub::{
    MotorMap, StickQuantizer, Sticks, SubMode, WrenchMixer, motor_out_of_pwm, pilot_sticks,
};
use crate::link::{
    Capabilities, Command, Heard, HeardHeartbeat, Link, LinkClock, LinkError, LinkHealth,
    LinkNotice, Setpoint, SimControl, Telemetry, VehicleMode,
};
use station::Station;

mod receive;
mod station;

/// How long a simulator control waits for the physics' answer.
pub const SIM_ACK_WAIT: Duration = Duration::from_secs(1);

/// How the console speaks MAVLink.
#[derive(Debug, Clone)]
pub struct MavlinkOptions {
    /// This ground station's system id (ArduSub accepts piloting only from MAV_GCS_SYSID,
    /// 255 by default).
    pub system_id: u8,
    /// Component id (190: MAV_COMP_ID_MISSIONPLANNER, as QGroundControl).
    pub component_id: u8,
    /// MAVLink 2 signing key: frames sent are signed, only validly signed frames are read.
    pub key: Option<SigningKey>,
    /// Rate asked for ATTITUDE and LOCAL_POSITION_NED, Hz (ArduSub allows up to 50).
    pub telemetry_hz: f64,
    /// The simulator control port of the physics behind the vehicle (`tether sim
    /// --ardupilot-json`: 127.0.0.1:9003 + 10 per SITL instance); None: a real vehicle.
    pub sim_control: Option<std::net::SocketAddr>,
}

impl Default for MavlinkOptions {
    fn default() -> Self {
        MavlinkOptions {
            system_id: 255,
            component_id: 190,
            key: None,
            telemetry_hz: 50.0,
            sim_control: None,
        }
    }
}

const MANUAL_CONTROL_PERIOD: Duration = Duration::from_millis(40);
const STALE_COMMAND: Duration = Duration::from_millis(500);
const RETRY: Duration = Duration::from_secs(1);
const POSITION_WAIT: Duration = Duration::from_millis(1500);

#[derive(Debug, Clone, Copy)]
struct Seen {
    system_id: u8,
    component_id: u8,
    mode: u32,
    armed: bool,
}

#[derive(Debug, Default)]
struct Shared {
    vehicle: Option<Seen>,
    newest: Option<Telemetry>,
    seq: u64,
    received: u64,
    lost: u64,
    malformed: u64,
    rtt_s: Option<f64>,
    attitude: Option<apm::ATTITUDE_DATA>,
    local: Option<(Instant, apm::LOCAL_POSITION_NED_DATA)>,
    global: Option<apm::GLOBAL_POSITION_INT_DATA>,
    servo: Option<[u16; 8]>,
    /// The battery of the last SYS_STATUS / BATTERY_STATUS ([`receive::battery_of`]).
    battery: Option<crate::link::Battery>,
    gain: Option<f64>,
    notices: Vec<LinkNotice>,
    statustext: VecDeque<(Instant, String)>,
    /// The console's latest command and when it came.
    wish: Option<(Command, Instant)>,
    /// The vehicle disarmed itself while commanded armed: no re-arming until a disarm.
    self_disarmed: bool,
    /// When the vehicle disarmed on its side without a failsafe text (yet).
    unexplained_disarm: Option<Instant>,
    /// Warnings already shown, and when (the same text is shown once per 10 s).
    warned: VecDeque<(Instant, String)>,
    we_disarmed: bool,
    /// The mode number of the last DO_SET_MODE sent (what an accepted COMMAND_ACK set).
    mode_asked: Option<u32>,
    last_seq: Option<u8>,
    /// What was heard before (and besides) the vehicle: every sender's heartbeat.
    heard: Heard,
    /// Messages that did not read, by kind (BlueOS's JSON).
    faults: Vec<(JsonFault, u64)>,
    /// Another ground station's heartbeat was heard: the vehicle may be flown from there.
    other_station: bool,
    /// The vehicle armed while this console did not command it armed, with another station
    /// on it: that station flies it.
    armed_elsewhere: bool,
    /// Round-trip probes asked by [`MavlinkLink::command_round_trips`]: how many are left,
    /// the one in flight, the samples (s).
    probes_left: usize,
    probe_sent: Option<Instant>,
    probe_samples: Vec<f64>,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A MAVLink link to an ArduSub vehicle.
#[derive(Debug)]
pub struct MavlinkLink {
    describe: String,
    shared: Arc<(Mutex<Shared>, Condvar)>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    caps: Capabilities,
    /// The physics' control port and a socket to reach it.
    sim_control: Option<(std::net::UdpSocket, std::net::SocketAddr)>,
    /// Telemetry is dropped until then (a [`SimControl::Outage`]).
    outage_until: Option<Instant>,
}

impl MavlinkLink {
    /// Opens `address` (rust-mavlink's forms: `udpin:0.0.0.0:14550` as BlueOS sends to the
    /// topside, `udpout:HOST:PORT`, `tcpout:HOST:PORT`), waits up to `timeout` for a vehicle's
    /// heartbeat and its first ATTITUDE. `plant` gives the thruster geometry that maps
    /// SERVO_OUTPUT_RAW onto T1..T8.
    pub fn connect(
        addr: &Address,
        opts: &MavlinkOptions,
        plant: &Params,
        timeout: Duration,
    ) -> Result<MavlinkLink, LinkError> {
        // ~30 s of ArduSub's streams at the rates asked (≈ 250 datagrams/s over UDP): a
        // ground station that stalls (a frozen process) reads what the vehicle said meanwhile,
        // its failsafe's STATUSTEXT included, instead of dropping it.
        let ep = Endpoint::open(addr, 8192)?;
        let carrier = SocketCarrier::new(
            ep,
            Parser::new(opts.key.as_ref()),
            Writer::new(opts.system_id, opts.component_id, opts.key.as_ref()),
        );
        MavlinkLink::start(
            Box::new(carrier),
            format!("mavlink:{addr}"),
            opts,
            plant,
            timeout,
            |link, waited_s, _| LinkError::NoVehicle { link, waited_s },
        )
    }

    /// The ground station on `carrier` (named `describe`): starts its thread, waits up to
    /// `timeout` for a vehicle's heartbeat and its first ATTITUDE; `silence` makes the error
    /// when none came, from the link's name, the wait (s) and what was heard meanwhile.
    pub(crate) fn start(
        carrier: Box<dyn Carrier>,
        describe: String,
        opts: &MavlinkOptions,
        plant: &Params,
        timeout: Duration,
        silence: impl Fn(String, f64, Heard) -> LinkError,
    ) -> Result<MavlinkLink, LinkError> {
        let map = MotorMap::from_geometry(plant.t()).map_err(|e| LinkError::Invalid {
            what: "vehicle geometry",
            why: e.to_string(),
        })?;
        let mixer = WrenchMixer::new(plant, &map, tether_autopilot::pilot::max_pure_wrench(plant))
            .map_err(|e| LinkError::Invalid {
                what: "vehicle geometry",
                why: e.to_string(),
            })?;
        let sim_control = match opts.sim_control {
            Some(a) => {
                let sock = std::net::UdpSocket::bind(("127.0.0.1", 0))
                    .and_then(|s| s.set_read_timeout(Some(SIM_ACK_WAIT)).map(|()| s))
                    .map_err(|e| LinkError::Mavlink {
                        what: "open the simulator control socket",
                        why: e.to_string(),
                    })?;
                Some((sock, a))
            }
            None => None,
        };
        let shared: Arc<(Mutex<Shared>, Condvar)> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let mut station = Station::new(carrier, opts, shared.clone(), map, mixer);
        let st = stop.clone();
        let thread = std::thread::Builder::new()
            .name("tether-mav-gcs".into())
            .spawn(move || station.run(&st))
            .map_err(|source| LinkError::Spawn {
                thread: "tether-mav-gcs",
                source,
            })?;
        let mut link = MavlinkLink {
            describe,
            shared,
            stop,
            thread: Some(thread),
            caps: Capabilities {
                sim_control: sim_control.is_some(),
                position: false,
                thruster_commands: false,
                wrench_commands: true,
                vehicle_buttons: true,
                // Over MAVLink the vehicle's own estimate is what it flies on.
                sensors: false,
            },
            sim_control,
            outage_until: None,
        };
        let t0 = Instant::now();
        let no_vehicle = |link: &MavlinkLink| {
            let heard = lock(&link.shared.0).heard.clone();
            silence(link.describe.clone(), timeout.as_secs_f64(), heard)
        };
        if !link.wait(timeout, |s| s.vehicle.is_some()) {
            return Err(no_vehicle(&link));
        }
        let left = timeout.saturating_sub(t0.elapsed());
        if !link.wait(left.max(Duration::from_millis(500)), |s| {
            s.attitude.is_some()
        }) {
            return Err(no_vehicle(&link));
        }
        link.wait(POSITION_WAIT, |s| s.local.is_some() && s.gain.is_some());
        let mut g = lock(&link.shared.0);
        link.caps.position = g.local.is_some();
        if g.gain.is_none() {
            g.notices.push(LinkNotice::said(
                "the vehicle did not answer for JS_GAIN_DEFAULT: assuming pilot gain 0.5",
            ));
        }
        let v = g.vehicle;
        if let Some(v) = v {
            let mode = SubMode::from_number(v.mode).map_or("?", SubMode::name);
            let pos = if link.caps.position {
                "with a position"
            } else {
                "without a position (depth and attitude only)"
            };
            g.notices.push(LinkNotice::said(format!(
                "vehicle {} ({mode}, {}) {pos}",
                v.system_id,
                if v.armed { "armed" } else { "disarmed" },
            )));
        }
        drop(g);
        Ok(link)
    }

    fn wait(&self, timeout: Duration, done: impl Fn(&Shared) -> bool) -> bool {
        let (m, cv) = &*self.shared;
        let g = lock(m);
        let (g, _) = cv
            .wait_timeout_while(g, timeout, |s| !done(s))
            .unwrap_or_else(|e| e.into_inner());
        done(&g)
    }

    /// `n` command round trips: COMMAND_LONG (MAV_CMD_REQUEST_MESSAGE of SYSTEM_TIME) → its
    /// COMMAND_ACK, one after the other, timed on the link's thread from the send to the
    /// receipt (s). Fewer come back when the vehicle does not answer within `timeout` each.
    pub fn command_round_trips(&mut self, n: usize, timeout: Duration) -> Vec<f64> {
        {
            let mut g = lock(&self.shared.0);
            g.probe_samples.clear();
            g.probes_left = n;
            g.probe_sent = None;
        }
        let mut last = (0usize, Instant::now());
        loop {
            let (left, done) = {
                let g = lock(&self.shared.0);
                (g.probes_left, g.probe_samples.len())
            };
            if left == 0 {
                break;
            }
            if done != last.0 {
                last = (done, Instant::now());
            } else if last.1.elapsed() > timeout {
                // The one in flight is lost: go on with the next.
                let mut g = lock(&self.shared.0);
                g.probe_sent = None;
                g.probes_left = g.probes_left.saturating_sub(1);
                last = (done, Instant::now());
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        std::mem::take(&mut lock(&self.shared.0).probe_samples)
    }

    /// The messages from the vehicle's side that did not read, by kind (over BlueOS's JSON
    /// topics; empty over a socket, whose bad frames are counted in [`LinkHealth::malformed`]).
    pub fn unreadable(&self) -> Vec<(JsonFault, u64)> {
        lock(&self.shared.0).faults.clone()
    }

    /// The vehicle's mode and arming state from its newest HEARTBEAT.
    pub fn vehicle_mode(&self) -> Option<(Option<SubMode>, bool)> {
        lock(&self.shared.0)
            .vehicle
            .map(|v| (SubMode::from_number(v.mode), v.armed))
    }
}

impl Drop for MavlinkLink {
    fn drop(&mut self) {
        {
            let mut g = lock(&self.shared.0);
            g.wish = Some((Command::NEUTRAL, Instant::now()));
        }
        // The station sends the disarm on its next pass; give it a moment, then stop.
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(300) {
            if lock(&self.shared.0).vehicle.is_none_or(|v| !v.armed) {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            super::socket::report_panic(t);
        }
    }
}

impl Link for MavlinkLink {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn clock(&self) -> LinkClock {
        LinkClock::Realtime
    }

    fn capabilities(&self) -> Capabilities {
        self.caps
    }

    fn send(&mut self, cmd: &Command) -> Result<(), LinkError> {
        cmd.validate()?;
        if let Setpoint::Thrusters(u) = &cmd.setpoint
            && (cmd.armed || u.iter().any(|x| *x != 0.0))
        {
            return Err(LinkError::NotSupported {
                what: "thruster commands (ArduSub allocates: send a wrench)",
                link: self.describe.clone(),
            });
        }
        let mut g = lock(&self.shared.0);
        if self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
            return Err(LinkError::Closed("the MAVLink station thread ended"));
        }
        g.wish = Some((*cmd, Instant::now()));
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError> {
        if let Some(until) = self.outage_until {
            let now = Instant::now();
            if now < until {
                // An outage: what arrives is dropped; the caller waits as for silence.
                std::thread::sleep(timeout.min(until - now));
                lock(&self.shared.0).newest = None;
                return Ok(None);
            }
            self.outage_until = None;
        }
        let (m, cv) = &*self.shared;
        let mut g = lock(m);
        if g.newest.is_none() && !timeout.is_zero() {
            g = cv
                .wait_timeout_while(g, timeout, |s| s.newest.is_none())
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        Ok(g.newest.take())
    }

    fn health(&self) -> Option<LinkHealth> {
        let g = lock(&self.shared.0);
        Some(LinkHealth {
            received: g.received,
            lost: g.lost,
            malformed: g.malformed,
            last_rtt_s: g.rtt_s,
            // Its frames are counted as lost or malformed; no sensor queue of its own drops.
            ..LinkHealth::default()
        })
    }

    fn notices(&mut self) -> Vec<LinkNotice> {
        std::mem::take(&mut lock(&self.shared.0).notices)
    }

    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        if let SimControl::Outage { duration_s } = *ctl {
            if !(duration_s.is_finite() && (0.0..=3600.0).contains(&duration_s)) {
                return Err(LinkError::Invalid {
                    what: "simulator control",
                    why: format!("outage = {duration_s} s must be in 0..3600"),
                });
            }
            self.outage_until = Some(Instant::now() + Duration::from_secs_f64(duration_s));
            return Ok(());
        }
        let Some((sock, to)) = &self.sim_control else {
            return Err(LinkError::NoSimControl {
                what: ctl.describe(),
                link: self.describe.clone(),
            });
        };
        let msg = crate::wire::SimMsg::of(ctl, crate::ardupilot_json::PHYSICS_ID, "console");
        let bytes = serde_json::to_vec(&msg).map_err(|e| LinkError::Mavlink {
            what: "encode the simulator control",
            why: e.to_string(),
        })?;
        let failed = |why: String| LinkError::Mavlink {
            what: "simulator control",
            why: format!("{to}: {why}"),
        };
        sock.send_to(&bytes, to)
            .map_err(|e| failed(e.to_string()))?;
        let mut buf = [0u8; 1024];
        let n = match sock.recv_from(&mut buf) {
            Ok((n, from)) if from == *to => n,
            Ok((_, from)) => return Err(failed(format!("an answer from {from}"))),
            Err(e) => {
                return Err(failed(format!(
                    "no answer within {:.1} s ({e}): is `tether sim --ardupilot-json` there?",
                    SIM_ACK_WAIT.as_secs_f64()
                )));
            }
        };
        let ack: crate::ardupilot_json::SimAck = serde_json::from_slice(&buf[..n])
            .map_err(|e| failed(format!("unreadable answer: {e}")))?;
        if ack.ok {
            lock(&self.shared.0)
                .notices
                .push(LinkNotice::said(format!("physics: {}", ack.text)));
            Ok(())
        } else {
            Err(LinkError::Invalid {
                what: "simulator control",
                why: ack.text,
            })
        }
    }
}
