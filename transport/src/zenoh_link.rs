//! The Zenoh link, both sides, on the wire schema of [`crate::wire`] (documented in
//! `transport/ZENOH.md`): [`serve`] runs the simulated vehicle as a Zenoh vehicle server
//! (`tether sim --zenoh`), [`ZenohLink`] is the console's [`Link`] to a vehicle by id, and
//! [`list_vehicles`] finds the vehicles alive on the network. zenoh types never leave this
//! module.

use std::collections::{BTreeSet, VecDeque};
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

use crate::link::{
    CancelToken, Capabilities, Command, Link, LinkClock, LinkError, LinkHealth, SimControl,
    Telemetry,
};
use crate::sim::{SimConfig, Vehicle};
use crate::spec::validate_vehicle_id;
use crate::wire::{
    self, CommandMsg, FailsafeFlags, Rejected, SCHEMA_VERSION, SensorsMsg, SimMsg, StatusMsg,
    TelemetryMsg, WireError, unix_now_s,
};
use tether_plant::sensors::Sample;

/// Where and how to open the Zenoh session.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohOptions {
    /// A zenoh json5 configuration file (mode, TLS, user/password, access control); the
    /// options below are applied on top of it.
    pub config_file: Option<PathBuf>,
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// `peer` (default), `client` or `router`.
    pub mode: Option<String>,
    /// Multicast scouting (off unless asked for).
    pub scouting: bool,
}

/// Default vehicle endpoint.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

fn zerr(what: &'static str) -> impl Fn(zenoh::Error) -> LinkError {
    move |e| LinkError::Zenoh {
        what,
        why: e.to_string(),
    }
}

/// A wire message as JSON bytes (`what` names it in the error).
fn encode<T: serde::Serialize>(what: &'static str, msg: &T) -> Result<Vec<u8>, LinkError> {
    serde_json::to_vec(msg).map_err(|e| LinkError::Invalid {
        what,
        why: e.to_string(),
    })
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

/// Opens a session with `opts`. The lease is shortened to 2 s so a crashed peer's liveliness
/// token goes within seconds rather than the default 10 s.
pub fn open_session(opts: &ZenohOptions) -> Result<zenoh::Session, LinkError> {
    let mut cfg = match &opts.config_file {
        Some(p) => zenoh::Config::from_file(p).map_err(|e| LinkError::Zenoh {
            what: "reading the zenoh configuration",
            why: format!("{}: {e}", p.display()),
        })?,
        None => zenoh::Config::default(),
    };
    let set = |cfg: &mut zenoh::Config, key: &str, value: String| {
        cfg.insert_json5(key, &value).map_err(|e| LinkError::Zenoh {
            what: "configuring zenoh",
            why: format!("{key} = {value}: {e}"),
        })
    };
    if let Some(m) = &opts.mode {
        set(&mut cfg, "mode", format!("{m:?}"))?;
    }
    if !opts.listen.is_empty() {
        set(&mut cfg, "listen/endpoints", json_list(&opts.listen))?;
    }
    if !opts.connect.is_empty() {
        set(&mut cfg, "connect/endpoints", json_list(&opts.connect))?;
    }
    set(
        &mut cfg,
        "scouting/multicast/enabled",
        opts.scouting.to_string(),
    )?;
    if opts.config_file.is_none() {
        set(&mut cfg, "transport/link/tx/lease", "2000".into())?;
        set(&mut cfg, "transport/link/tx/keep_alive", "4".into())?;
    }
    zenoh::open(cfg)
        .wait()
        .map_err(zerr("opening the zenoh session"))
}

/// How `tether sim --zenoh` runs.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// The vehicle id (one key chunk).
    pub vehicle_id: String,
    /// The session.
    pub zenoh: ZenohOptions,
    /// The simulated vehicle (its `period_s` is the plant step: real time at 1 kHz).
    pub sim: SimConfig,
    /// Telemetry rate, Hz (default 50).
    pub telemetry_hz: f64,
}

/// What the vehicle server keeps between the command thread and the physics thread.
#[derive(Debug)]
struct Shared {
    id: String,
    vehicle: Vehicle,
    commander: Option<String>,
    consoles: BTreeSet<String>,
    needs_rearm: bool,
    console_lost: bool,
    failsafe_reason: Option<String>,
    command_seq: Option<u64>,
    accepted: u64,
    rejected: Rejected,
    telemetry_seq: u64,
    telemetry_hz: f64,
    command_timeout_s: f64,
    /// The vehicle has instruments (it publishes `tether/<id>/sensors`).
    sensors: bool,
}

const CAPS: Capabilities = Capabilities::SIMULATOR;

/// Samples the console holds for its filter before it drops the newest (4 s of every
/// instrument at its rate; the console drains them every tick).
const SAMPLE_INBOX: usize = 1024;

impl Shared {
    fn mode(&self) -> &'static str {
        if self.vehicle.armed() {
            "armed"
        } else if self.needs_rearm {
            "failsafe"
        } else {
            "disarmed"
        }
    }

    fn telemetry(&mut self, t: &Telemetry) -> TelemetryMsg {
        self.telemetry_seq += 1;
        TelemetryMsg {
            v: SCHEMA_VERSION,
            vehicle: self.id.clone(),
            seq: self.telemetry_seq,
            t_s: t.t_s,
            sent_unix_s: unix_now_s(),
            eta: t.eta.into(),
            quaternion_xyzw: t.quaternion_xyzw,
            nu: t.nu.into(),
            u: t.u.into(),
            depth_m: t.eta[2],
            armed: t.armed,
            mode: self.mode().into(),
            failsafe: FailsafeFlags {
                command_timeout: t.command_timeout,
                console_lost: self.console_lost,
            },
            capabilities: self.capabilities(),
            commander: self.commander.clone(),
            command_seq: self.command_seq,
            current_ned_m_s: t.current_ned_m_s.map(Into::into),
        }
    }

    fn status(&self) -> StatusMsg {
        StatusMsg {
            v: SCHEMA_VERSION,
            vehicle: self.id.clone(),
            kind: "simulator".into(),
            t_s: self.vehicle.t_s(),
            armed: self.vehicle.armed(),
            mode: self.mode().into(),
            commander: self.commander.clone(),
            consoles: self.consoles.iter().cloned().collect(),
            failsafe_reason: self.failsafe_reason.clone(),
            telemetry_hz: self.telemetry_hz,
            command_timeout_s: self.command_timeout_s,
            commands_accepted: self.accepted,
            rejected: self.rejected,
            telemetry_sent: self.telemetry_seq,
            capabilities: self.capabilities(),
        }
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            sensors: self.sensors,
            ..CAPS
        }
    }

    /// The vehicle's own failsafe disarmed it (timeout): re-arming needs a disarm first.
    fn note_timeout(&mut self) {
        if self.vehicle.timed_out() && !self.needs_rearm {
            self.needs_rearm = true;
            self.failsafe_reason = Some(format!(
                "no valid command for {} s while armed: disarmed",
                self.command_timeout_s
            ));
        }
    }

    /// A command payload: validated, then applied if its console holds (or may take) command.
    fn command(&mut self, bytes: &[u8]) -> Result<(), WireError> {
        let m = match CommandMsg::parse(bytes, &self.id) {
            Ok(m) => m,
            Err(e) => {
                e.count(&mut self.rejected);
                return Err(e);
            }
        };
        if !self.consoles.contains(&m.console) {
            self.rejected.not_commander += 1;
            return Err(WireError::OutOfRange(format!(
                "console {:?} has no liveliness token {}",
                m.console,
                wire::console_key(&self.id, &m.console)
            )));
        }
        match &self.commander {
            Some(c) if *c != m.console => {
                self.rejected.not_commander += 1;
                return Err(WireError::OutOfRange(format!("{c} holds command")));
            }
            _ => {}
        }
        if m.armed && self.needs_rearm {
            self.rejected.needs_rearm += 1;
            return Err(WireError::OutOfRange(
                "disarmed by a failsafe: send a disarm before arming again".into(),
            ));
        }
        let cmd = if m.release {
            Command::NEUTRAL
        } else {
            m.command()
        };
        if self.vehicle.apply(&cmd).is_err() {
            self.rejected.out_of_range += 1;
            return Err(WireError::OutOfRange("not finite".into()));
        }
        if !cmd.armed {
            self.needs_rearm = false;
            self.console_lost = false;
        } else {
            self.failsafe_reason = None;
        }
        self.commander = (!m.release).then(|| m.console.clone());
        self.command_seq = Some(m.seq);
        self.accepted += 1;
        Ok(())
    }

    fn console_gone(&mut self, console: &str) {
        self.consoles.remove(console);
        if self.commander.as_deref() == Some(console) {
            self.commander = None;
            if self.vehicle.armed() {
                // Thrusters neutral, disarm.
                self.vehicle.neutral();
                self.needs_rearm = true;
                self.console_lost = true;
                self.failsafe_reason = Some(format!(
                    "the commanding console {console} went away (liveliness token gone): disarmed"
                ));
            }
        }
    }
}

fn lock(s: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A poisoned lock means a thread panicked mid-update; the state is still the best we have.
    s.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Runs the simulated vehicle as Zenoh vehicle `cfg.vehicle_id` until `cancel`: the plant in
/// real time (each `cfg.sim.period_s`), telemetry at `cfg.telemetry_hz` and right after every
/// accepted command, status on change and at 1 Hz (and to queries), the vehicle-side failsafe
/// (no valid command for the command timeout, or the commanding console's token gone → neutral,
/// disarmed, re-arm needs a disarm first). `log` gets one line per notable event. Returns the
/// final status.
pub fn serve(
    cfg: &ServeConfig,
    cancel: &CancelToken,
    log: &mut dyn FnMut(&str),
) -> Result<StatusMsg, LinkError> {
    validate_vehicle_id(&cfg.vehicle_id).map_err(|e| LinkError::BadSpec {
        spec: cfg.vehicle_id.clone(),
        why: e.to_string(),
    })?;
    if !(cfg.telemetry_hz.is_finite() && cfg.telemetry_hz > 0.0) {
        return Err(LinkError::Invalid {
            what: "telemetry rate",
            why: format!("{} Hz must be > 0", cfg.telemetry_hz),
        });
    }
    let id = cfg.vehicle_id.as_str();
    let session = open_session(&cfg.zenoh)?;
    let vehicle = Vehicle::new(&cfg.sim)?;
    let sensors = vehicle.sensors().is_some();
    let period = Duration::from_secs_f64(cfg.sim.period_s);
    let every = ((1.0 / cfg.telemetry_hz) / cfg.sim.period_s)
        .round()
        .max(1.0) as u64;
    let shared = Arc::new(Mutex::new(Shared {
        id: id.to_owned(),
        vehicle,
        commander: None,
        consoles: BTreeSet::new(),
        needs_rearm: false,
        console_lost: false,
        failsafe_reason: None,
        command_seq: None,
        accepted: 0,
        rejected: Rejected::default(),
        telemetry_seq: 0,
        telemetry_hz: cfg.telemetry_hz,
        command_timeout_s: cfg.sim.command_timeout_s,
        sensors,
    }));
    let telemetry = session
        .declare_publisher(wire::telemetry_key(id))
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(zerr("declaring the telemetry publisher"))?;
    let sensors_pub = session
        .declare_publisher(wire::sensors_key(id))
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .wait()
        .map_err(zerr("declaring the sensors publisher"))?;
    let status_pub = session
        .declare_publisher(wire::status_key(id))
        .wait()
        .map_err(zerr("declaring the status publisher"))?;
    let _alive = session
        .liveliness()
        .declare_token(wire::alive_key(id))
        .wait()
        .map_err(zerr("declaring the vehicle's liveliness token"))?;
    let consoles = session
        .liveliness()
        .declare_subscriber(wire::console_key(id, "*"))
        .history(true)
        .wait()
        .map_err(zerr("watching the consoles' liveliness"))?;
    let commands = session
        .declare_subscriber(wire::command_key(id))
        .wait()
        .map_err(zerr("subscribing to commands"))?;
    let sims = session
        .declare_subscriber(wire::sim_key(id))
        .wait()
        .map_err(zerr("subscribing to simulator controls"))?;
    let status_q = {
        let shared = shared.clone();
        let key = wire::status_key(id);
        session
            .declare_queryable(wire::status_key(id))
            .callback(move |q| {
                let st = lock(&shared).status();
                if let Ok(bytes) = serde_json::to_vec(&st) {
                    // A failed reply means the querier went away: nothing to do.
                    q.reply(key.clone(), bytes).wait().ok();
                }
            })
            .wait()
            .map_err(zerr("declaring the status queryable"))?
    };
    log(&format!(
        "vehicle {id} on zenoh (session {}), plant at {:.0} Hz, telemetry {} Hz, command timeout {} s",
        session.zid(),
        1.0 / cfg.sim.period_s,
        cfg.telemetry_hz,
        cfg.sim.command_timeout_s
    ));
    let publish = |msg: &TelemetryMsg| {
        if let Ok(bytes) = serde_json::to_vec(msg) {
            // Congestion control Drop: a full link drops telemetry, never blocks the vehicle.
            telemetry.put(bytes).wait().ok();
        }
    };
    let publish_status = |st: &StatusMsg| {
        if let Ok(bytes) = serde_json::to_vec(st) {
            // Status is republished every second and on every change; a dropped one is
            // replaced by the next (queries are answered from the vehicle, not from this).
            status_pub.put(bytes).wait().ok();
        }
    };

    std::thread::scope(|scope| -> Result<StatusMsg, LinkError> {
        // Commands and simulator controls on their own thread: an accepted command is applied
        // and echoed in telemetry at once (the round trip does not wait for the next period).
        let cmd_thread = std::thread::Builder::new()
            .name("tether-zenoh-cmd".into())
            .spawn_scoped(scope, || {
                let mut last_mode = String::new();
                while !cancel.is_cancelled() {
                    while let Ok(Some(s)) = consoles.try_recv() {
                        let key = s.key_expr().as_str().to_owned();
                        let console = key.rsplit('/').next().unwrap_or_default().to_owned();
                        let mut g = lock(&shared);
                        match s.kind() {
                            SampleKind::Put => {
                                g.consoles.insert(console);
                            }
                            SampleKind::Delete => g.console_gone(&console),
                        }
                        let st = g.status();
                        drop(g);
                        publish_status(&st);
                    }
                    while let Ok(Some(s)) = sims.try_recv() {
                        let bytes = s.payload().to_bytes();
                        let mut g = lock(&shared);
                        match SimMsg::parse(&bytes, id) {
                            // From the commanding console, or from any console with a
                            // token while nobody commands (a mission sets the current before
                            // its first command).
                            Ok(m)
                                if g.commander.as_deref() == Some(m.console.as_str())
                                    || (g.commander.is_none()
                                        && g.consoles.contains(&m.console)) =>
                            {
                                if let Some(ctl) = m.control()
                                    && g.vehicle.control(&ctl).is_err()
                                {
                                    g.rejected.out_of_range += 1;
                                }
                            }
                            Ok(_) => g.rejected.not_commander += 1,
                            Err(e) => e.count(&mut g.rejected),
                        }
                    }
                    let s = match commands.recv_timeout(Duration::from_millis(20)) {
                        Ok(Some(s)) => s,
                        Ok(None) => continue,
                        Err(_) => break,
                    };
                    let bytes = s.payload().to_bytes();
                    let mut g = lock(&shared);
                    if g.command(&bytes).is_ok() {
                        let t = g.vehicle.snapshot();
                        let msg = g.telemetry(&t);
                        let mode = g.mode().to_owned();
                        let st = (mode != last_mode).then(|| g.status());
                        drop(g);
                        publish(&msg);
                        if let Some(st) = st {
                            publish_status(&st);
                        }
                        last_mode = mode;
                    }
                }
            })
            .map_err(|source| LinkError::Spawn {
                thread: "tether-zenoh-cmd",
                source,
            })?;
        // The plant in real time on this thread.
        let start = Instant::now();
        let mut k: u32 = 0;
        let mut last_status = Instant::now();
        let mut was_armed = false;
        let mut samples = Vec::with_capacity(64);
        let mut sensors_seq = 0;
        while !cancel.is_cancelled() && !cmd_thread.is_finished() {
            let mut g = lock(&shared);
            let t = g.vehicle.advance()?;
            g.vehicle.take_samples(&mut samples);
            g.note_timeout();
            let armed = g.vehicle.armed();
            let msg = match t {
                Some(t) if u64::from(k).is_multiple_of(every) => Some(g.telemetry(&t)),
                _ => None,
            };
            let st = (armed != was_armed || last_status.elapsed() >= Duration::from_secs(1))
                .then(|| g.status());
            drop(g);
            if let Some(m) = &msg {
                publish(m);
            }
            for chunk in samples.chunks(wire::MAX_SAMPLES_PER_MSG) {
                sensors_seq += 1;
                if let Ok(bytes) = serde_json::to_vec(&SensorsMsg::of(chunk, id, sensors_seq)) {
                    // Congestion control Drop: like telemetry, never blocks the vehicle.
                    sensors_pub.put(bytes).wait().ok();
                }
            }
            samples.clear();
            if let Some(st) = &st {
                last_status = Instant::now();
                publish_status(st);
                if armed != was_armed {
                    log(&format!(
                        "{} ({})",
                        st.mode,
                        st.failsafe_reason
                            .as_deref()
                            .or(st.commander.as_deref())
                            .unwrap_or("-")
                    ));
                }
            }
            was_armed = armed;
            k = k.saturating_add(1);
            let next = start + period * k;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
        // Leave the vehicle disarmed; the command thread ends on the token.
        cancel.cancel(crate::link::StopReason::Signal);
        if cmd_thread.join().is_err() {
            return Err(LinkError::Closed("the command thread panicked"));
        }
        let mut g = lock(&shared);
        g.vehicle.neutral();
        let st = g.status();
        drop(g);
        publish_status(&st);
        Ok(st)
    })
    .and_then(|st| {
        drop(status_q);
        session
            .close()
            .wait()
            .map_err(zerr("closing the session"))?;
        Ok(st)
    })
}

/// A vehicle seen on the network.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VehicleInfo {
    /// Its id.
    pub vehicle: String,
    /// Its status (None when it did not answer the status query in time).
    pub status: Option<StatusMsg>,
}

/// The vehicles whose liveliness token `tether/*/alive` is on the network, with their status.
pub fn list_vehicles(
    opts: &ZenohOptions,
    timeout: Duration,
) -> Result<Vec<VehicleInfo>, LinkError> {
    let session = open_session(opts)?;
    let replies = session
        .liveliness()
        .get("tether/*/alive")
        .timeout(timeout)
        .wait()
        .map_err(zerr("querying liveliness"))?;
    let mut ids = BTreeSet::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            let k = s.key_expr().as_str();
            if let Some(id) = k
                .strip_prefix("tether/")
                .and_then(|r| r.strip_suffix("/alive"))
            {
                ids.insert(id.to_owned());
            }
        }
    }
    let mut out = Vec::new();
    for id in ids {
        let replies = session
            .get(wire::status_key(&id))
            .timeout(timeout)
            .wait()
            .map_err(zerr("querying a status"))?;
        let mut status = None;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                // A reply that does not parse is a vehicle without a status (listed as such).
                status = StatusMsg::parse(&s.payload().to_bytes()).ok();
            }
        }
        out.push(VehicleInfo {
            vehicle: id,
            status,
        });
    }
    session
        .close()
        .wait()
        .map_err(zerr("closing the session"))?;
    Ok(out)
}

#[derive(Debug, Default)]
struct Inbox {
    newest: Option<TelemetryMsg>,
    status: Option<StatusMsg>,
    health: LinkHealth,
    last_seq: Option<u64>,
    /// Sent commands awaiting their echo: seq → send instant (bounded).
    in_flight: VecDeque<(u64, Instant)>,
    rtts_s: Vec<f64>,
    /// Sensor samples dropped because the console's queue was full.
    samples_dropped: u64,
}

/// The console's link to a Zenoh vehicle (`zenoh:<vehicle-id>`).
pub struct ZenohLink {
    id: String,
    console: String,
    session: zenoh::Session,
    command: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
    _telemetry: zenoh::pubsub::Subscriber<()>,
    _status: zenoh::pubsub::Subscriber<()>,
    _sensors: zenoh::pubsub::Subscriber<()>,
    samples: crossbeam_channel::Receiver<Sample>,
    inbox: Arc<(Mutex<Inbox>, std::sync::Condvar)>,
    seq: u64,
    simulator: bool,
    capabilities: Capabilities,
}

impl std::fmt::Debug for ZenohLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohLink")
            .field("vehicle", &self.id)
            .field("console", &self.console)
            .finish()
    }
}

fn inbox_lock(i: &Mutex<Inbox>) -> MutexGuard<'_, Inbox> {
    i.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl ZenohLink {
    /// Connects to vehicle `id` as console `console` and waits up to `timeout` for its first
    /// telemetry (an error naming the vehicle when it is not on the network).
    pub fn connect(
        id: &str,
        console: &str,
        opts: &ZenohOptions,
        timeout: Duration,
    ) -> Result<ZenohLink, LinkError> {
        validate_vehicle_id(id).map_err(|e| LinkError::BadSpec {
            spec: format!("zenoh:{id}"),
            why: e.to_string(),
        })?;
        let session = open_session(opts)?;
        let inbox: Arc<(Mutex<Inbox>, std::sync::Condvar)> = Arc::default();
        let telemetry = {
            let inbox = inbox.clone();
            session
                .declare_subscriber(wire::telemetry_key(id))
                .callback(move |s| {
                    let (m, cv) = &*inbox;
                    let mut g = inbox_lock(m);
                    match TelemetryMsg::parse(&s.payload().to_bytes()) {
                        Ok(t) => {
                            g.health.received += 1;
                            if let Some(prev) = g.last_seq
                                && t.seq > prev + 1
                            {
                                g.health.lost += t.seq - prev - 1;
                            }
                            g.last_seq = Some(t.seq);
                            if let Some(cs) = t.command_seq {
                                while let Some(&(seq, at)) = g.in_flight.front() {
                                    if seq > cs {
                                        break;
                                    }
                                    g.in_flight.pop_front();
                                    if seq == cs {
                                        let rtt = at.elapsed().as_secs_f64();
                                        g.health.last_rtt_s = Some(rtt);
                                        if g.rtts_s.len() < 1_000_000 {
                                            g.rtts_s.push(rtt);
                                        }
                                    }
                                }
                            }
                            g.newest = Some(t);
                            cv.notify_all();
                        }
                        Err(_) => g.health.malformed += 1,
                    }
                })
                .wait()
                .map_err(zerr("subscribing to telemetry"))?
        };
        let status = {
            let inbox = inbox.clone();
            session
                .declare_subscriber(wire::status_key(id))
                .callback(move |s| {
                    if let Ok(st) = StatusMsg::parse(&s.payload().to_bytes()) {
                        inbox_lock(&inbox.0).status = Some(st);
                    }
                })
                .wait()
                .map_err(zerr("subscribing to status"))?
        };
        let (sample_tx, samples) = crossbeam_channel::bounded::<Sample>(SAMPLE_INBOX);
        let sensors = {
            let inbox = inbox.clone();
            let id = id.to_owned();
            session
                .declare_subscriber(wire::sensors_key(&id))
                .callback(
                    move |s| match SensorsMsg::parse(&s.payload().to_bytes(), &id) {
                        Ok(m) => {
                            for x in &m.samples {
                                if sample_tx.try_send(x.sample()).is_err() {
                                    // The console stopped draining: counted as lost.
                                    inbox_lock(&inbox.0).samples_dropped += 1;
                                }
                            }
                        }
                        Err(_) => inbox_lock(&inbox.0).health.malformed += 1,
                    },
                )
                .wait()
                .map_err(zerr("subscribing to sensor samples"))?
        };
        let token = session
            .liveliness()
            .declare_token(wire::console_key(id, console))
            .wait()
            .map_err(zerr("declaring the console's liveliness token"))?;
        let command = session
            .declare_publisher(wire::command_key(id))
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr("declaring the command publisher"))?;
        // The vehicle's status says what it is (a simulator takes `sim` controls).
        let mut st = None;
        let deadline = Instant::now() + timeout;
        while st.is_none() && Instant::now() < deadline {
            let replies = session
                .get(wire::status_key(id))
                .timeout(Duration::from_millis(500))
                .wait()
                .map_err(zerr("querying the vehicle's status"))?;
            while let Ok(r) = replies.recv() {
                if let Ok(s) = r.result() {
                    // A reply that does not parse counts as none (the error below says so).
                    st = StatusMsg::parse(&s.payload().to_bytes()).ok();
                }
            }
            if st.is_none() {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        let Some(st) = st else {
            return Err(LinkError::NoVehicle {
                link: format!("zenoh:{id}"),
                waited_s: timeout.as_secs_f64(),
            });
        };
        Ok(ZenohLink {
            id: id.to_owned(),
            console: console.to_owned(),
            session,
            command,
            _token: token,
            _telemetry: telemetry,
            _status: status,
            _sensors: sensors,
            samples,
            inbox,
            seq: 0,
            simulator: st.kind == "simulator",
            capabilities: st.capabilities,
        })
    }

    /// Link health now.
    pub fn health(&self) -> LinkHealth {
        inbox_lock(&self.inbox.0).health
    }

    /// Every command → telemetry round trip measured so far, s.
    pub fn round_trips_s(&self) -> Vec<f64> {
        inbox_lock(&self.inbox.0).rtts_s.clone()
    }

    /// The vehicle's newest status.
    pub fn status(&self) -> Option<StatusMsg> {
        inbox_lock(&self.inbox.0).status.clone()
    }

    /// One command → telemetry round trip: sends a disarmed, neutral command and waits up to
    /// `timeout` for the telemetry that echoes it. Returns the round trip, s (None: no echo).
    pub fn exchange(&mut self, timeout: Duration) -> Result<Option<f64>, LinkError> {
        let before = inbox_lock(&self.inbox.0).rtts_s.len();
        self.send(&Command::NEUTRAL)?;
        let (m, cv) = &*self.inbox;
        let g = inbox_lock(m);
        let (g, _) = cv
            .wait_timeout_while(g, timeout, |i| i.rtts_s.len() == before)
            .unwrap_or_else(|e| e.into_inner());
        Ok((g.rtts_s.len() > before).then(|| g.rtts_s[g.rtts_s.len() - 1]))
    }

    /// Gives up command of the vehicle (another console may take it).
    pub fn release(&mut self) -> Result<(), LinkError> {
        self.seq += 1;
        let mut m = CommandMsg::of(
            &Command::NEUTRAL,
            &self.id,
            &self.console,
            self.seq,
            unix_now_s(),
        );
        m.release = true;
        let bytes = encode("command", &m)?;
        self.command
            .put(bytes)
            .wait()
            .map_err(zerr("publishing a command"))
    }
}

fn telemetry_of(m: &TelemetryMsg) -> Telemetry {
    Telemetry {
        t_s: m.t_s,
        seq: m.seq,
        eta: Vector6::from(m.eta),
        quaternion_xyzw: m.quaternion_xyzw,
        nu: Vector6::from(m.nu),
        armed: m.armed,
        u: m.u.into(),
        command_timeout: m.failsafe.command_timeout || m.failsafe.console_lost,
        current_ned_m_s: m.current_ned_m_s.map(Into::into),
    }
}

impl Link for ZenohLink {
    fn describe(&self) -> String {
        format!("zenoh:{}", self.id)
    }

    fn clock(&self) -> LinkClock {
        LinkClock::Realtime
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            sim_control: self.simulator && self.capabilities.sim_control,
            ..self.capabilities
        }
    }

    fn send(&mut self, cmd: &Command) -> Result<(), LinkError> {
        cmd.validate()?;
        self.seq += 1;
        let m = CommandMsg::of(cmd, &self.id, &self.console, self.seq, unix_now_s());
        let bytes = encode("command", &m)?;
        {
            let mut g = inbox_lock(&self.inbox.0);
            if g.in_flight.len() >= 256 {
                g.in_flight.pop_front();
            }
            g.in_flight.push_back((self.seq, Instant::now()));
        }
        self.command
            .put(bytes)
            .wait()
            .map_err(zerr("publishing a command"))
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError> {
        let (m, cv) = &*self.inbox;
        let mut g = inbox_lock(m);
        if g.newest.is_none() && !timeout.is_zero() {
            g = cv
                .wait_timeout_while(g, timeout, |i| i.newest.is_none())
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        Ok(g.newest.take().map(|t| telemetry_of(&t)))
    }

    fn health(&self) -> Option<LinkHealth> {
        Some(ZenohLink::health(self))
    }

    fn sensor_samples(&mut self, out: &mut Vec<Sample>) {
        out.extend(self.samples.try_iter());
    }

    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        if !self.simulator {
            return Err(LinkError::NotASimulator {
                what: ctl.describe(),
                link: self.describe(),
            });
        }
        let m = SimMsg::of(ctl, &self.id, &self.console);
        let bytes = encode("simulator control", &m)?;
        self.session
            .put(wire::sim_key(&self.id), bytes)
            .wait()
            .map_err(zerr("publishing a simulator control"))
    }
}
