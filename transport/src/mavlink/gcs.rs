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
//!   on this vehicle's geometry ([`super::ardusub::WrenchMixer`]: forward also pitches the
//!   vehicle, the inverse compensates with the pitch input) → sticks. x, y, z and r are scaled
//!   by the vehicle's pilot gain, so the autopilot's authority in surge, sway, heave and yaw is
//!   that gain (0.5 by default) of full thrust; roll and pitch (s, t) are not; each input
//!   saturates alone.
//!   Sticks stay neutral until the vehicle is armed. When the console stops commanding (no
//!   `send` for 0.5 s) the link stops sending MANUAL_CONTROL, so the vehicle's own
//!   pilot-input failsafe acts.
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

use super::ardusub::{
    MotorMap, StickQuantizer, Sticks, SubMode, WrenchMixer, motor_out_of_pwm, pilot_sticks,
};
use super::frame::{Parser, SigningKey, Writer};
use super::socket::{Address, Endpoint};
use super::vehicle::{nu_from, param_name, quaternion_xyzw};
use crate::link::{
    Capabilities, Command, Link, LinkClock, LinkError, LinkHealth, Setpoint, SimControl, Telemetry,
    VehicleMode,
};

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
    gain: Option<f64>,
    notices: Vec<String>,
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
        let describe = format!("mavlink:{addr}");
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
        // ~30 s of ArduSub's streams at the rates asked (≈ 250 datagrams/s over UDP): a
        // ground station that stalls (a frozen process) reads what the vehicle said meanwhile,
        // its failsafe's STATUSTEXT included, instead of dropping it.
        let ep = Endpoint::open(addr, 8192)?;
        let shared: Arc<(Mutex<Shared>, Condvar)> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let mut station = Station {
            ep,
            parser: Parser::new(opts.key.as_ref()),
            writer: Writer::new(opts.system_id, opts.component_id, opts.key.as_ref()),
            shared: shared.clone(),
            map,
            mixer,
            quantizer: StickQuantizer::default(),
            telemetry_hz: opts.telemetry_hz.clamp(1.0, 100.0),
            started: Instant::now(),
            next_heartbeat: Instant::now(),
            next_manual: Instant::now(),
            next_timesync: Instant::now(),
            last_arm_try: None,
            last_mode_try: None,
            last_disarm_try: None,
            streams_asked: None,
            last_attitude: None,
            last_refusal: None,
            signing: opts.key.is_some(),
            told_signed: false,
            arm_unanswered: 0,
            last_wish_armed: None,
            arm_goal: None,
            last_mode_wish: None,
            mode_goal: None,
            mode_tries: 0,
        };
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
        let no_vehicle = |link: &MavlinkLink| LinkError::NoVehicle {
            link: link.describe.clone(),
            waited_s: timeout.as_secs_f64(),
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
            g.notices.push(
                "the vehicle did not answer for JS_GAIN_DEFAULT: assuming pilot gain 0.5".into(),
            );
        }
        let v = g.vehicle;
        if let Some(v) = v {
            let mode = SubMode::from_number(v.mode).map_or("?", SubMode::name);
            let pos = if link.caps.position {
                "with a position"
            } else {
                "without a position (depth and attitude only)"
            };
            g.notices.push(format!(
                "vehicle {} ({mode}, {}) {pos}",
                v.system_id,
                if v.armed { "armed" } else { "disarmed" },
            ));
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
        })
    }

    fn notices(&mut self) -> Vec<String> {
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
            return Err(LinkError::NotASimulator {
                what: ctl.describe(),
                link: format!(
                    "{} (give --sim-control ADDRESS for the physics behind ArduSub SITL)",
                    self.describe
                ),
            });
        };
        let msg = crate::wire::SimMsg::of(ctl, super::sitl::PHYSICS_ID, "console");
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
        let ack: super::sitl::SimAck = serde_json::from_slice(&buf[..n])
            .map_err(|e| failed(format!("unreadable answer: {e}")))?;
        if ack.ok {
            lock(&self.shared.0)
                .notices
                .push(format!("physics: {}", ack.text));
            Ok(())
        } else {
            Err(LinkError::Invalid {
                what: "simulator control",
                why: ack.text,
            })
        }
    }
}

/// The ground station's thread state.
struct Station {
    ep: Endpoint,
    parser: Parser,
    writer: Writer,
    shared: Arc<(Mutex<Shared>, Condvar)>,
    map: MotorMap,
    mixer: WrenchMixer,
    quantizer: StickQuantizer,
    telemetry_hz: f64,
    started: Instant,
    next_heartbeat: Instant,
    next_manual: Instant,
    next_timesync: Instant,
    last_arm_try: Option<Instant>,
    last_mode_try: Option<Instant>,
    last_disarm_try: Option<Instant>,
    streams_asked: Option<Instant>,
    last_attitude: Option<Instant>,
    last_refusal: Option<(String, Instant)>,
    signing: bool,
    told_signed: bool,
    arm_unanswered: u32,
    last_wish_armed: Option<bool>,
    arm_goal: Option<bool>,
    /// The console's last [`VehicleMode`] wish, and the mode number still to be set for it.
    last_mode_wish: Option<VehicleMode>,
    mode_goal: Option<u32>,
    mode_tries: u32,
}

impl Station {
    fn run(&mut self, stop: &AtomicBool) {
        let mut frames = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            self.periodic(now);
            let probing = lock(&self.shared.0).probes_left > 0;
            let due = self
                .next_heartbeat
                .min(self.next_manual)
                .min(self.next_timesync)
                .min(now + Duration::from_millis(if probing { 1 } else { 20 }));
            let wait = due.saturating_duration_since(Instant::now());
            if let Some(first) = self.ep.recv(wait) {
                let mut reads = vec![first];
                while let Some(r) = self.ep.try_recv() {
                    reads.push(r);
                }
                for r in reads {
                    frames.clear();
                    self.parser.push(r.peer, &r.bytes, r.stream, &mut frames);
                    for f in frames.drain(..) {
                        if f.signed && !self.signing && !self.told_signed {
                            self.told_signed = true;
                            lock(&self.shared.0).notices.push(
                                "the vehicle signs its frames and ignores unsigned commands: give --mavlink-key".into(),
                            );
                        }
                        self.handle(&f.header, f.msg);
                    }
                }
                let mut g = lock(&self.shared.0);
                let c = self.parser.counters();
                g.malformed = c.dropped();
            }
        }
        // Leaving: disarm if the console's last word was disarmed and the vehicle is armed.
        let armed = lock(&self.shared.0).vehicle.is_some_and(|v| v.armed);
        if armed {
            self.command_long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
        }
    }

    fn send(&mut self, msg: &MavMessage) {
        let b = self.writer.encode(msg);
        self.ep.send_all(&b);
    }

    fn target(&self) -> Option<Seen> {
        lock(&self.shared.0).vehicle
    }

    fn command_long(&mut self, command: apm::MavCmd, p: [f32; 7]) {
        let Some(v) = self.target() else { return };
        self.send(&MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: v.system_id,
            target_component: v.component_id,
            confirmation: 0,
        }));
    }

    fn periodic(&mut self, now: Instant) {
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + Duration::from_secs(1);
            self.send(&MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: apm::MavType::MAV_TYPE_GCS,
                autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: apm::MavModeFlag::empty(),
                system_status: apm::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        let Some(v) = self.target() else { return };
        let probe = {
            let g = lock(&self.shared.0);
            g.probes_left > 0 && g.probe_sent.is_none()
        };
        if probe {
            lock(&self.shared.0).probe_sent = Some(Instant::now());
            self.command_long(
                apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        // Ask for the streams once the vehicle is heard, and again while ATTITUDE stays away
        // (a vehicle that rebooted, or a lost request).
        let stale =
            |t: Option<Instant>| t.is_none_or(|t| now.duration_since(t) > Duration::from_secs(2));
        if self.streams_asked.is_none() || (stale(self.streams_asked) && stale(self.last_attitude))
        {
            self.streams_asked = Some(now);
            self.ask_streams(v);
        }
        if now >= self.next_timesync {
            self.next_timesync = now + Duration::from_secs(1);
            let ts1 = self.started.elapsed().as_nanos() as i64;
            self.send(&MavMessage::TIMESYNC(apm::TIMESYNC_DATA {
                tc1: 0,
                ts1,
                target_system: v.system_id,
                target_component: v.component_id,
            }));
        }
        let (wish, self_disarmed) = {
            let g = lock(&self.shared.0);
            (g.wish, g.self_disarmed)
        };
        let fresh = wish.filter(|(_, at)| now.duration_since(*at) <= STALE_COMMAND);
        // Arming follows the console's wish on change only: the vehicle may be armed or
        // disarmed on its own side (its buttons, its failsafes, another ground station) and is
        // not fought; the console follows it (it reports the vehicle's arming).
        let wish_armed = wish.map(|(c, _)| c.armed);
        if wish_armed != self.last_wish_armed {
            if wish_armed.is_some() {
                self.arm_goal = wish_armed;
            }
            self.last_wish_armed = wish_armed;
        }
        if self.arm_goal == Some(v.armed) {
            self.arm_goal = None;
        }
        let retry =
            |t: Option<Instant>, after: Duration| t.is_none_or(|t| now.duration_since(t) > after);
        let in_manual = v.mode == SubMode::Manual.number();
        // The autopilot holding DoFs needs MANUAL (its wrench through the inverted mixer);
        // pilot sticks fly whatever mode the pilot chose on the vehicle.
        let closed_loop = wish.is_some_and(|(c, _)| c.armed && c.closed_loop);
        // The console's stabilise and depth hold are the vehicle's own STABILIZE and ALT_HOLD:
        // asked for when the console's wish changes, then left to the vehicle (its buttons may
        // change it again, as they may change the arming).
        let mode_wish = wish.and_then(|(c, _)| c.vehicle_mode);
        if mode_wish != self.last_mode_wish {
            self.mode_goal = mode_wish.map(|m| sub_mode_of(m).number());
            self.mode_tries = 0;
            self.last_mode_wish = mode_wish;
        }
        if self.mode_goal == Some(v.mode) {
            self.mode_goal = None;
        }
        if closed_loop && !in_manual {
            if retry(self.last_mode_try, RETRY) {
                self.last_mode_try = Some(now);
                self.set_mode(SubMode::Manual.number());
            }
        } else {
            if let Some(goal) = self.mode_goal
                && !closed_loop
                && retry(self.last_mode_try, RETRY)
            {
                if self.mode_tries == 3 {
                    let name = SubMode::from_number(goal).map_or("?", SubMode::name);
                    lock(&self.shared.0)
                        .notices
                        .push(format!("the vehicle does not take {name} (3 tries)"));
                    self.mode_goal = None;
                } else {
                    self.mode_tries += 1;
                    self.last_mode_try = Some(now);
                    self.set_mode(goal);
                }
            }
            match self.arm_goal {
                Some(true) if !v.armed && !self_disarmed && retry(self.last_arm_try, RETRY) => {
                    self.last_arm_try = Some(now);
                    self.arm_unanswered += 1;
                    if self.arm_unanswered == 4 {
                        let me = self.writer.system_id();
                        lock(&self.shared.0).notices.push(format!(
                            "the vehicle does not answer arming (3 tries): is its MAV_GCS_SYSID {me} (--mavlink-sysid), and signing (--mavlink-key) the same?"
                        ));
                    }
                    self.command_long(
                        apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    );
                }
                Some(false)
                    if v.armed && retry(self.last_disarm_try, Duration::from_millis(300)) =>
                {
                    self.last_disarm_try = Some(now);
                    lock(&self.shared.0).we_disarmed = true;
                    self.command_long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
                }
                _ => {}
            }
        }
        if now >= self.next_manual {
            self.next_manual = now + MANUAL_CONTROL_PERIOD;
            if let Some((c, _)) = fresh {
                let gain = lock(&self.shared.0).gain.unwrap_or(0.5);
                let mut sticks = match c.setpoint {
                    Setpoint::Wrench(w) if c.armed && v.armed && c.closed_loop => {
                        let (inputs, _) = self.mixer.inputs(&w, gain);
                        self.quantizer.sticks(&inputs, gain)
                    }
                    Setpoint::Wrench(w) if c.armed && v.armed => {
                        self.quantizer.reset();
                        pilot_sticks(&w)
                    }
                    _ => {
                        self.quantizer.reset();
                        Sticks::NEUTRAL
                    }
                };
                sticks.buttons = (c.buttons & 0xFFFF) as u16;
                let buttons2 = (c.buttons >> 16) as u16;
                self.send(&MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
                    x: sticks.x,
                    y: sticks.y,
                    z: sticks.z,
                    r: sticks.r,
                    buttons: sticks.buttons,
                    buttons2,
                    target: v.system_id,
                    enabled_extensions: 0b11,
                    s: sticks.s,
                    t: sticks.t,
                    ..Default::default()
                }));
            }
        }
    }

    /// Asks the vehicle for mode number `mode` (DO_SET_MODE, custom mode), remembered for the
    /// COMMAND_ACK that accepts it.
    fn set_mode(&mut self, mode: u32) {
        lock(&self.shared.0).mode_asked = Some(mode);
        self.command_long(
            apm::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    fn ask_streams(&mut self, v: Seen) {
        use apm::MavDataStream as S;
        let hz = self.telemetry_hz.round() as u16;
        for (stream, rate) in [
            (S::MAV_DATA_STREAM_EXTRA1, hz),
            (S::MAV_DATA_STREAM_POSITION, hz),
            (S::MAV_DATA_STREAM_RC_CHANNELS, 10),
            (S::MAV_DATA_STREAM_EXTENDED_STATUS, 2),
            (S::MAV_DATA_STREAM_RAW_SENSORS, 5),
            (S::MAV_DATA_STREAM_EXTRA2, 4),
        ] {
            self.send(&MavMessage::REQUEST_DATA_STREAM(
                apm::REQUEST_DATA_STREAM_DATA {
                    req_message_rate: rate,
                    target_system: v.system_id,
                    target_component: v.component_id,
                    req_stream_id: stream,
                    start_stop: 1,
                },
            ));
        }
        let us = (1e6 / self.telemetry_hz) as f32;
        for id in [30.0, 32.0] {
            self.command_long(
                apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [id, us, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        let mut id = [0u8; 16];
        id[..15].copy_from_slice(b"JS_GAIN_DEFAULT");
        self.send(&MavMessage::PARAM_REQUEST_READ(
            apm::PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: v.system_id,
                target_component: v.component_id,
                param_id: mavlink::types::CharArray::from(id),
            },
        ));
    }

    fn handle(&mut self, h: &mavlink::MavHeader, msg: MavMessage) {
        let now = Instant::now();
        let shared = self.shared.clone();
        let (m, cv) = &*shared;
        let mut g = lock(m);
        // Frames lost: gaps in the vehicle's sequence numbers (its autopilot component).
        if let Some(v) = g.vehicle
            && h.system_id == u32::from(v.system_id)
            && h.component_id == v.component_id
        {
            if let Some(last) = g.last_seq {
                let gap = h.sequence.wrapping_sub(last).wrapping_sub(1);
                if gap < 128 {
                    g.lost += u64::from(gap);
                }
            }
            g.last_seq = Some(h.sequence);
        }
        // Only the vehicle we talk to (the first autopilot heard) counts.
        if let MavMessage::HEARTBEAT(hb) = &msg {
            if hb.autopilot == apm::MavAutopilot::MAV_AUTOPILOT_INVALID
                || hb.mavtype == apm::MavType::MAV_TYPE_GCS
            {
                return;
            }
            if g.vehicle
                .is_some_and(|v| u32::from(v.system_id) != h.system_id)
            {
                return;
            }
            let armed = hb
                .base_mode
                .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            let old = g.vehicle;
            if let Some(o) = old {
                if o.armed && !armed {
                    let commanded_armed = g.wish.is_some_and(|(c, _)| c.armed);
                    if commanded_armed && !g.we_disarmed {
                        // Its failsafe (it says so in a STATUSTEXT) is the console's failsafe
                        // too; anything else (its buttons, another ground station) is followed.
                        let why = g
                            .statustext
                            .iter()
                            .rev()
                            .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(2))
                            .find(|(_, s)| is_failsafe_text(s))
                            .map(|(_, s)| s.clone());
                        match why {
                            Some(why) => {
                                g.self_disarmed = true;
                                g.notices
                                    .push(format!("the vehicle disarmed itself: {why}"));
                            }
                            None => {
                                // ArduSub may say why just after (its GCS failsafe disarms,
                                // then warns): a failsafe text soon after names it.
                                g.unexplained_disarm = Some(now);
                                g.notices
                                    .push("the vehicle was disarmed on its side".into());
                            }
                        }
                    }
                }
                if o.mode != hb.custom_mode || o.armed != armed {
                    g.notices.push(describe_vehicle(hb.custom_mode, armed));
                }
            }
            if armed {
                g.we_disarmed = false;
            }
            if g.wish.is_none_or(|(c, _)| !c.armed) {
                g.self_disarmed = false;
            }
            g.vehicle = Some(Seen {
                system_id: h.system_id as u8,
                component_id: h.component_id,
                mode: hb.custom_mode,
                armed,
            });
            cv.notify_all();
            return;
        }
        let Some(v) = g.vehicle else { return };
        if h.system_id != u32::from(v.system_id) {
            return;
        }
        match msg {
            MavMessage::ATTITUDE(a) => {
                self.last_attitude = Some(now);
                g.attitude = Some(a.clone());
                g.seq += 1;
                g.received += 1;
                let t = telemetry(&g, &a, &self.map, now);
                g.newest = Some(t);
                cv.notify_all();
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                g.local = Some((now, p));
                cv.notify_all();
            }
            MavMessage::GLOBAL_POSITION_INT(p) => g.global = Some(p),
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                g.servo = Some([
                    s.servo1_raw,
                    s.servo2_raw,
                    s.servo3_raw,
                    s.servo4_raw,
                    s.servo5_raw,
                    s.servo6_raw,
                    s.servo7_raw,
                    s.servo8_raw,
                ]);
            }
            MavMessage::PARAM_VALUE(p)
                if param_name(&p.param_id) == "JS_GAIN_DEFAULT"
                    && p.param_value.is_finite()
                    && (0.1..=1.0).contains(&p.param_value) =>
            {
                g.gain = Some(f64::from(p.param_value));
                cv.notify_all();
            }
            MavMessage::STATUSTEXT(s) => {
                let b: &[u8] = &s.text[..];
                let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
                let text = String::from_utf8_lossy(&b[..end]).into_owned();
                if let Some(gain) = gain_of_statustext(&text) {
                    g.gain = Some(gain);
                }
                if g.statustext.len() >= 16 {
                    g.statustext.pop_front();
                }
                g.statustext.push_back((now, text.clone()));
                if let Some(t) = g.unexplained_disarm
                    && is_failsafe_text(&text)
                {
                    g.unexplained_disarm = None;
                    if now.duration_since(t) < Duration::from_secs(3) {
                        g.notices
                            .push(format!("the vehicle disarmed itself: {text}"));
                        if g.wish.is_some_and(|(c, _)| c.armed) {
                            g.self_disarmed = true;
                        }
                    }
                }
                // Warnings and worse are the pilot's to see, as a ground station shows them
                // (MAV_SEVERITY 0..4); the same text at most once per 10 s.
                if (s.severity as u8) <= apm::MavSeverity::MAV_SEVERITY_WARNING as u8 {
                    g.warned
                        .retain(|(t, _)| now.duration_since(*t) < Duration::from_secs(10));
                    if !g.warned.iter().any(|(_, w)| *w == text) {
                        g.warned.push_back((now, text.clone()));
                        g.notices.push(format!("vehicle says: {text}"));
                    }
                }
            }
            MavMessage::COMMAND_ACK(a) => {
                if a.command == apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM {
                    self.arm_unanswered = 0;
                }
                if a.command == apm::MavCmd::MAV_CMD_REQUEST_MESSAGE
                    && let Some(t0) = g.probe_sent.take()
                {
                    g.probe_samples.push(now.duration_since(t0).as_secs_f64());
                    g.probes_left = g.probes_left.saturating_sub(1);
                }
                // An accepted arm/disarm or mode change holds at once (the next HEARTBEAT,
                // up to a second later, confirms it).
                if a.result == apm::MavResult::MAV_RESULT_ACCEPTED {
                    let wish_armed = g.wish.is_some_and(|(c, _)| c.armed);
                    let asked = g.mode_asked.unwrap_or(SubMode::Manual.number());
                    if let Some(v) = g.vehicle.as_mut() {
                        let before = (v.mode, v.armed);
                        match a.command {
                            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => v.armed = wish_armed,
                            apm::MavCmd::MAV_CMD_DO_SET_MODE => v.mode = asked,
                            _ => {}
                        }
                        if before != (v.mode, v.armed) {
                            let text = describe_vehicle(v.mode, v.armed);
                            g.notices.push(text);
                        }
                    }
                }
                if a.result != apm::MavResult::MAV_RESULT_ACCEPTED
                    && matches!(
                        a.command,
                        apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                            | apm::MavCmd::MAV_CMD_DO_SET_MODE
                    )
                {
                    let what = if a.command == apm::MavCmd::MAV_CMD_DO_SET_MODE {
                        "setting MANUAL"
                    } else {
                        "arming"
                    };
                    let why = g
                        .statustext
                        .back()
                        .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(1))
                        .map_or_else(|| format!("{:?}", a.result), |(_, s)| s.clone());
                    let text = format!("the vehicle refused {what}: {why}");
                    let repeat = self.last_refusal.as_ref().is_some_and(|(s, t)| {
                        *s == text && now.duration_since(*t) < Duration::from_secs(10)
                    });
                    if !repeat {
                        g.notices.push(text.clone());
                        self.last_refusal = Some((text, now));
                    }
                }
            }
            MavMessage::TIMESYNC(ts)
                if ts.tc1 != 0 && ts.target_system == self.writer.system_id() =>
            {
                let now_ns = self.started.elapsed().as_nanos() as i64;
                let rtt = (now_ns - ts.ts1) as f64 * 1e-9;
                if (0.0..10.0).contains(&rtt) {
                    g.rtt_s = Some(rtt);
                }
            }
            _ => {}
        }
    }
}

/// The pilot gain of ArduSub's "#Gain is 75%" (gain buttons) or "#Gain: 50%" (gain toggle).
/// ArduSub's failsafe texts ("GCS Failsafe", "MYGCS: 255, heartbeat lost" — ArduSub's GCS
/// failsafe, failsafe.cpp, at most every 30 s and not in the first 30 s after boot — "Lost
/// manual control").
/// Not "… Failsafe Cleared", which ends one.
fn is_failsafe_text(s: &str) -> bool {
    (s.contains("ailsafe") || s.contains("Lost manual control") || s.contains("heartbeat lost"))
        && !s.contains("Cleared")
}

fn gain_of_statustext(text: &str) -> Option<f64> {
    let rest = text
        .strip_prefix("#Gain is ")
        .or_else(|| text.strip_prefix("#Gain: "))?;
    let pct: f64 = rest.trim().trim_end_matches('%').trim().parse().ok()?;
    (10.0..=100.0).contains(&pct).then_some(pct / 100.0)
}

/// ArduSub's mode for the console's pilot mode.
fn sub_mode_of(m: VehicleMode) -> SubMode {
    match m {
        VehicleMode::Manual => SubMode::Manual,
        VehicleMode::Stabilise => SubMode::Stabilize,
        VehicleMode::DepthHold => SubMode::AltHold,
    }
}

/// "vehicle MANUAL, armed".
fn describe_vehicle(mode: u32, armed: bool) -> String {
    let mode = SubMode::from_number(mode).map_or("?", SubMode::name);
    format!(
        "vehicle {mode}, {}",
        if armed { "armed" } else { "disarmed" }
    )
}

/// The telemetry of the newest ATTITUDE with what else is known.
fn telemetry(g: &Shared, a: &apm::ATTITUDE_DATA, map: &MotorMap, now: Instant) -> Telemetry {
    let (roll, pitch, yaw) = (f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw));
    let local = g
        .local
        .as_ref()
        .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(1))
        .map(|(_, p)| p);
    let (xyz, v_ned) = match (local, &g.global) {
        (Some(p), _) => (
            Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)),
            Vector3::new(f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)),
        ),
        (None, Some(gp)) => (
            Vector3::new(0.0, 0.0, -f64::from(gp.relative_alt) / 1000.0),
            Vector3::new(
                f64::from(gp.vx) / 100.0,
                f64::from(gp.vy) / 100.0,
                f64::from(gp.vz) / 100.0,
            ),
        ),
        (None, None) => (Vector3::zeros(), Vector3::zeros()),
    };
    let eta: Eta = Vector6::new(xyz.x, xyz.y, xyz.z, roll, pitch, yaw);
    let pqr = Vector3::new(
        f64::from(a.rollspeed),
        f64::from(a.pitchspeed),
        f64::from(a.yawspeed),
    );
    let u = g.servo.map_or_else(Vector8::zeros, |pwm| {
        map.thruster_commands(&pwm.map(motor_out_of_pwm))
    });
    Telemetry {
        t_s: f64::from(a.time_boot_ms) / 1000.0,
        seq: g.seq,
        eta,
        quaternion_xyzw: quaternion_xyzw(roll, pitch, yaw),
        nu: nu_from(roll, pitch, yaw, v_ned, pqr),
        armed: g.vehicle.is_some_and(|v| v.armed),
        u,
        command_timeout: g.self_disarmed,
        current_ned_m_s: None,
    }
}
