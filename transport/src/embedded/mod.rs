//! The embedded simulator as a [`Link`]: the plant of `tether-plant` behind the same trait as a
//! real vehicle, either in lock-step (each `recv` advances one period: headless, deterministic)
//! or in real time on its own named thread (`tether-sim`) for the pilot console.
//!
//! Like ArduSub, the simulated vehicle has its own failsafe: armed, and no command for
//! [`SimConfig::command_timeout_s`], it disarms (thrusters neutral) and says so in telemetry.

use crate::LinkHealth;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError, bounded};
use nalgebra::Vector6;
use tether_autopilot::pilot::max_pure_wrench;
use tether_autopilot::{AllocationMethod, Allocator};
use tether_plant::sensors::{PerSensor, Sample, SensorBank, SensorSuite};
use tether_plant::{Actuation, Environment, Params, Simulator, State, Vector8};

use crate::link::{
    Capabilities, Command, Link, LinkClock, LinkError, Setpoint, SimControl, Telemetry,
};

/// The simulated vehicle's set-up.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The plant's parameters (the nominal vehicle; uncertainty is applied on top).
    pub plant: Params,
    /// Environment (current, the surface).
    pub env: Environment,
    /// Initial state.
    pub initial: State,
    /// RK4 step, s (default 1 ms).
    pub plant_dt_s: f64,
    /// Telemetry period, s (default 10 ms = 100 Hz); must be a whole number of plant steps.
    pub period_s: f64,
    /// Armed and no command for this long → the vehicle disarms itself, s (default 1 s).
    pub command_timeout_s: f64,
    /// The instruments fitted, whose samples the link delivers ([`Link::sensor_samples`]);
    /// None: none (the topside flies on the telemetry's η and ν, the simulator's truth).
    pub sensors: Option<SensorSetup>,
    /// The umbilical, laid from `initial` (None: no cable).
    pub tether: Option<tether_plant::cable::TetherSpec>,
    /// Scheduling of the real-time plant thread (`tether-sim`, and the served vehicles' plant
    /// loops); [`RtPriority::Off`](crate::realtime::RtPriority) by default. The caller probes
    /// the request first ([`crate::realtime::probe`]); a refusal here is reported once.
    pub rt_priority: crate::realtime::RtPriority,
    /// Sees the truth every [`OBSERVE_PERIOD_S`] of simulated time (a recording of a served
    /// vehicle, `tether sim --zenoh --rrd`); None: nothing watches.
    pub observer: Option<Observer>,
}

/// Simulated time between two observations of a served vehicle, s (100 Hz, the console's tick).
pub const OBSERVE_PERIOD_S: f64 = 0.01;

/// A watcher of the simulated vehicle's truth, called on the plant thread: it must not block
/// (hand the telemetry to a bounded channel with `try_send`).
#[derive(Clone)]
pub struct Observer(pub Arc<dyn Fn(&Telemetry) + Send + Sync>);

impl std::fmt::Debug for Observer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Observer")
    }
}

/// The simulated vehicle's instruments: a [`SensorBank`] sampled every telemetry period.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSetup {
    /// The suite (not `truth`: that is no sensors).
    pub suite: SensorSuite,
    /// Seed of the instruments' noise and biases.
    pub seed: u64,
    /// Depth of the seabed the DVL locks on when the environment sets none, m.
    pub seabed_depth_m: f64,
    /// Samples a real-time simulator holds for the topside before it drops the newest (and
    /// counts them, per instrument, in [`crate::LinkHealth::samples_dropped`]); default
    /// [`SAMPLE_QUEUE`].
    pub queue: usize,
}

/// Samples a real-time simulator holds for the topside by default: 4 s of every instrument at
/// its rate (the topside drains them every tick).
pub const SAMPLE_QUEUE: usize = 1024;

/// Sensor samples the real-time simulator dropped, per instrument: written by its thread,
/// read by the link's `health` (lock-free: the simulator's tick never waits on it).
type DropCounts = Arc<PerSensor<AtomicU64>>;

impl SimConfig {
    /// The umbilical laid from the initial state (None without one); an error names why it
    /// cannot be laid.
    pub fn lay_tether(&self) -> Result<Option<tether_plant::cable::Tether>, LinkError> {
        self.tether
            .as_ref()
            .map(|t| t.lay(&self.initial, &self.env))
            .transpose()
            .map_err(|e| LinkError::Invalid {
                what: "simulator tether",
                why: e.to_string(),
            })
    }

    /// The thesis vehicle at rest at `eta0`, in still water, 1 kHz plant, 100 Hz telemetry.
    pub fn new(plant: Params, initial: State) -> SimConfig {
        SimConfig {
            plant,
            env: Environment::still(),
            initial,
            plant_dt_s: tether_plant::simulator::DEFAULT_DT_S,
            period_s: 0.01,
            command_timeout_s: 1.0,
            sensors: None,
            tether: None,
            rt_priority: crate::realtime::RtPriority::Off,
            observer: None,
        }
    }
}

/// The simulated vehicle: pure stepping on the one plant runner, no clock of its own.
#[derive(Debug)]
pub(crate) struct Vehicle {
    nominal: Params,
    sim: Simulator,
    /// Wrench commands are allocated by the vehicle as the autopilot does (thesis 4.65).
    allocator: Allocator,
    /// Full stick per axis of a normalised wrench, N / N·m.
    wrench_max: Vector6<f64>,
    substeps: usize,
    started: bool,
    seq: u64,
    armed: bool,
    u: Vector8,
    last_command_t_s: f64,
    command_timeout_s: f64,
    timed_out: bool,
    outage_until_s: f64,
    /// The instruments, and what they delivered since the topside last took it.
    bank: Option<SensorBank>,
    samples: Vec<Sample>,
    observer: Option<Observer>,
    /// The observation period the last observation fell in (`t_s / OBSERVE_PERIOD_S`).
    observed: Option<i64>,
}

impl Vehicle {
    pub(crate) fn new(cfg: &SimConfig) -> Result<Vehicle, LinkError> {
        let mut sim = Simulator::new(cfg.plant.clone(), cfg.env, cfg.initial, cfg.plant_dt_s)
            .map_err(LinkError::Vehicle)?;
        sim.set_tether(cfg.lay_tether()?);
        let substeps = sim.substeps(cfg.period_s).map_err(LinkError::Vehicle)?;
        if !(cfg.command_timeout_s.is_finite() && cfg.command_timeout_s > 0.0) {
            return Err(LinkError::Invalid {
                what: "simulator config",
                why: format!("command_timeout_s = {} must be > 0", cfg.command_timeout_s),
            });
        }
        let bank = match &cfg.sensors {
            Some(setup) if !setup.suite.is_truth() => {
                setup
                    .suite
                    .validate("the simulator's sensors")
                    .map_err(|e| LinkError::Invalid {
                        what: "simulator sensors",
                        why: e.to_string(),
                    })?;
                let mut bank =
                    SensorBank::new(setup.suite.clone(), cfg.plant.gravity_m_s2(), setup.seed);
                bank.start_at(sim.t_s());
                bank.set_default_seabed_depth(setup.seabed_depth_m);
                Some(bank)
            }
            _ => None,
        };
        Ok(Vehicle {
            bank,
            samples: Vec::with_capacity(64),
            nominal: cfg.plant.clone(),
            allocator: Allocator::new(&cfg.plant, AllocationMethod::Pinv),
            wrench_max: max_pure_wrench(&cfg.plant),
            sim,
            substeps,
            started: false,
            seq: 0,
            armed: false,
            u: Vector8::zeros(),
            last_command_t_s: 0.0,
            command_timeout_s: cfg.command_timeout_s,
            timed_out: false,
            outage_until_s: f64::NEG_INFINITY,
            observer: cfg.observer.clone(),
            observed: None,
        })
    }

    pub(crate) fn t_s(&self) -> f64 {
        self.sim.t_s()
    }

    pub(crate) fn armed(&self) -> bool {
        self.armed
    }

    /// The instruments fitted (None: the simulator's truth only).
    pub(crate) fn sensors(&self) -> Option<&SensorBank> {
        self.bank.as_ref()
    }

    /// Moves what the instruments delivered since the last call to `out`.
    pub(crate) fn take_samples(&mut self, out: &mut Vec<Sample>) {
        out.append(&mut self.samples);
    }

    /// True once its own command-timeout failsafe disarmed it (until the next arm).
    pub(crate) fn timed_out(&self) -> bool {
        self.timed_out
    }

    /// Telemetry of the state now, without stepping (an echo after a command).
    pub(crate) fn snapshot(&self) -> Telemetry {
        let state = self.sim.state();
        let q = state.ned_from_body.coords;
        Telemetry {
            t_s: self.t_s(),
            seq: self.seq,
            eta: state.eta(),
            quaternion_xyzw: [q[0], q[1], q[2], q[3]],
            nu: state.nu,
            armed: self.armed,
            u: self.u,
            command_timeout: self.timed_out,
            current_ned_m_s: Some(self.sim.env().current_ned_m_s),
            tether: self.sim.tether().map(|t| t.snapshot(self.sim.env())),
            // The console sets the embedded simulator's camera (its buttons, `PilotCore`).
            camera_mount: None,
            // No firmware of its own: the console's failsafe watches the voltage.
            battery: crate::link::Battery::of_simulator(&self.sim, false),
        }
    }

    /// Disarms with the thrusters neutral ([`Command::NEUTRAL`], which cannot fail the
    /// validation of [`Vehicle::apply`]): what a vehicle does when its console is lost or it
    /// stops.
    pub(crate) fn neutral(&mut self) {
        self.armed = false;
        self.u = Vector8::zeros();
        self.last_command_t_s = self.t_s();
    }

    pub(crate) fn apply(&mut self, cmd: &Command) -> Result<(), LinkError> {
        cmd.validate()?;
        self.armed = cmd.armed;
        self.u = if !cmd.armed {
            Vector8::zeros()
        } else {
            match &cmd.setpoint {
                Setpoint::Thrusters(u) => u.map(|x| x.clamp(-1.0, 1.0)),
                Setpoint::Wrench(w) => {
                    let tau = w
                        .map(|x| x.clamp(-1.0, 1.0))
                        .component_mul(&self.wrench_max);
                    self.allocator.allocate(&tau).u
                }
            }
        };
        self.last_command_t_s = self.t_s();
        if cmd.armed {
            self.timed_out = false;
        }
        Ok(())
    }

    pub(crate) fn control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        let bad = |why: String| {
            Err(LinkError::Invalid {
                what: "simulator control",
                why,
            })
        };
        match *ctl {
            SimControl::SetCurrent(c) => {
                if self.sim.set_current(c).is_err() {
                    return bad(format!("current must be finite, got {c:?}"));
                }
            }
            SimControl::SetUncertainty { fraction, seed } => {
                if !(0.0..1.0).contains(&fraction) {
                    return bad(format!("uncertainty = {fraction} must be in 0..1"));
                }
                self.sim
                    .set_params(self.nominal.with_uncertainty(fraction, seed));
            }
            SimControl::Outage { duration_s } => {
                if !(duration_s.is_finite() && duration_s >= 0.0) {
                    return bad(format!("outage = {duration_s} s must be >= 0"));
                }
                self.outage_until_s = self.t_s() + duration_s;
            }
            SimControl::SensorOutage { sensor, duration_s } => {
                if !(duration_s.is_finite() && duration_s >= 0.0) {
                    return bad(format!("sensor outage = {duration_s} s must be >= 0"));
                }
                let t = self.t_s();
                match self.bank.as_mut() {
                    Some(bank) if bank.suite().has(sensor) => {
                        bank.set_outage(sensor, t, duration_s);
                    }
                    Some(bank) => {
                        return bad(format!(
                            "sensor outage of the {}: the suite `{}` has none",
                            sensor.name(),
                            bank.suite().name
                        ));
                    }
                    None => {
                        return bad(format!(
                            "sensor outage of the {}: the simulator has no sensors (give it a suite)",
                            sensor.name()
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The telemetry of the initial state on the first call; after that one period: the
    /// vehicle's failsafe, the plant steps, the telemetry (none during an outage).
    pub(crate) fn advance(&mut self) -> Result<Option<Telemetry>, LinkError> {
        if self.started {
            if self.armed && self.t_s() - self.last_command_t_s > self.command_timeout_s {
                self.armed = false;
                self.u = Vector8::zeros();
                self.timed_out = true;
            }
            self.sim
                .advance(&Actuation::Thrusters(self.u), self.substeps)
                .map_err(LinkError::Vehicle)?;
        }
        self.started = true;
        if let Some(obs) = &self.observer {
            // Rounded: a 1 ms plant lands on each 10 ms boundary up to rounding.
            let period = (self.t_s() / OBSERVE_PERIOD_S + 1e-6).floor() as i64;
            if self.observed != Some(period) {
                self.observed = Some(period);
                (obs.0)(&self.snapshot());
            }
        }
        let silent = self.t_s() < self.outage_until_s;
        if let Some(bank) = self.bank.as_mut() {
            let t_s = self.sim.t_s();
            let delivered = bank.sample(t_s, self.sim.state(), self.sim.env());
            // The samples travel on the telemetry's link: an outage loses them too.
            if !silent {
                self.samples.extend_from_slice(delivered.as_slice());
            }
        }
        if silent {
            return Ok(None);
        }
        self.seq += 1;
        Ok(Some(self.snapshot()))
    }
}

/// Passes an error of the simulator thread to the topside; only the first waits in the
/// one-slot channel (later ones while it is unread are consequences of it).
fn report(err_tx: &Sender<LinkError>, e: LinkError) {
    if let Err(TrySendError::Full(e) | TrySendError::Disconnected(e)) = err_tx.try_send(e) {
        eprintln!("tether-sim: {e} (an earlier error is still unread)");
    }
}

enum ToVehicle {
    Command(Command),
    Control(SimControl),
}

struct Realtime {
    to_vehicle: Sender<ToVehicle>,
    telemetry: Receiver<Telemetry>,
    errors: Receiver<LinkError>,
    samples: Receiver<Sample>,
    dropped: DropCounts,
    thread: Option<JoinHandle<()>>,
}

enum Inner {
    Lockstep(Box<Vehicle>),
    Realtime(Realtime),
}

/// The embedded simulator link (`sim`).
pub struct EmbeddedSim {
    inner: Inner,
    has_sensors: bool,
}

impl std::fmt::Debug for EmbeddedSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbeddedSim")
            .field("clock", &self.clock())
            .finish()
    }
}

impl EmbeddedSim {
    /// A lock-step simulator: every `recv` advances one period of simulated time.
    pub fn lockstep(cfg: &SimConfig) -> Result<EmbeddedSim, LinkError> {
        let v = Vehicle::new(cfg)?;
        Ok(EmbeddedSim {
            has_sensors: v.sensors().is_some(),
            inner: Inner::Lockstep(Box::new(v)),
        })
    }

    /// A real-time simulator on its own thread `tether-sim`, one period per wall-clock period.
    /// The thread ends when the link is dropped.
    pub fn realtime(cfg: &SimConfig) -> Result<EmbeddedSim, LinkError> {
        let mut vehicle = Vehicle::new(cfg)?;
        let has_sensors = vehicle.sensors().is_some();
        let period = Duration::from_secs_f64(cfg.period_s);
        let (to_vehicle, from_topside) = bounded::<ToVehicle>(256);
        let (tel_tx, telemetry) = bounded::<Telemetry>(8);
        let (err_tx, errors) = bounded::<LinkError>(1);
        let queue = cfg
            .sensors
            .as_ref()
            .map_or(SAMPLE_QUEUE, |s| s.queue.max(1));
        let (sample_tx, samples) = bounded::<Sample>(queue);
        let dropped: DropCounts = Arc::new(PerSensor::from_fn(|_| AtomicU64::new(0)));
        let drops = dropped.clone();
        let drain = telemetry.clone();
        let mut delivered = Vec::with_capacity(64);
        let rt = cfg.rt_priority;
        let thread = std::thread::Builder::new()
            .name("tether-sim".into())
            .spawn(move || {
                crate::realtime::promote_or_warn(rt, "tether-sim");
                let start = Instant::now();
                let mut k: u32 = 0;
                loop {
                    loop {
                        match from_topside.try_recv() {
                            Ok(ToVehicle::Command(c)) => {
                                if let Err(e) = vehicle.apply(&c) {
                                    report(&err_tx, e);
                                }
                            }
                            Ok(ToVehicle::Control(c)) => {
                                if let Err(e) = vehicle.control(&c) {
                                    report(&err_tx, e);
                                }
                            }
                            Err(TryRecvError::Empty) => break,
                            Err(TryRecvError::Disconnected) => return,
                        }
                    }
                    let advanced = vehicle.advance();
                    vehicle.take_samples(&mut delivered);
                    for s in delivered.drain(..) {
                        // A full queue: the topside stopped draining; the newest is dropped
                        // and counted (every sample is stamped, so the rest stay usable).
                        if sample_tx.try_send(s).is_err() {
                            drops[s.reading.kind()].fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    match advanced {
                        Ok(Some(t)) => {
                            // Drop-oldest: the topside wants the newest telemetry.
                            let mut t = t;
                            loop {
                                match tel_tx.try_send(t) {
                                    Ok(()) => break,
                                    Err(TrySendError::Full(back)) => {
                                        // Drop the oldest (if the topside took it meanwhile,
                                        // there is room now either way).
                                        drain.try_recv().ok();
                                        t = back;
                                    }
                                    Err(TrySendError::Disconnected(_)) => return,
                                }
                            }
                        }
                        Ok(None) => {}
                        Err(e) => {
                            report(&err_tx, e);
                            return;
                        }
                    }
                    k = k.saturating_add(1);
                    let next = start + period * k;
                    let now = Instant::now();
                    if next > now {
                        std::thread::sleep(next - now);
                    }
                }
            })
            .map_err(|source| LinkError::Spawn {
                thread: "tether-sim",
                source,
            })?;
        Ok(EmbeddedSim {
            has_sensors,
            inner: Inner::Realtime(Realtime {
                to_vehicle,
                telemetry,
                errors,
                samples,
                dropped,
                thread: Some(thread),
            }),
        })
    }

    fn realtime_error(rt: &Realtime) -> LinkError {
        rt.errors
            .try_recv()
            .unwrap_or(LinkError::Closed("the simulator thread ended"))
    }
}

impl Drop for EmbeddedSim {
    fn drop(&mut self) {
        if let Inner::Realtime(rt) = &mut self.inner {
            // Closing the command channel ends the thread at its next period.
            let (dead, _) = bounded(0);
            rt.to_vehicle = dead;
            if let Some(t) = rt.thread.take()
                && t.join().is_err()
            {
                // The panic message went to stderr through the panic hook; say which thread.
                eprintln!("tether-sim: the simulator thread panicked");
            }
        }
    }
}

impl Link for EmbeddedSim {
    fn describe(&self) -> String {
        "sim".into()
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            sensors: self.has_sensors,
            ..Capabilities::SIMULATOR
        }
    }

    /// The real-time simulator with sensors: the samples its queue dropped (nothing else: it
    /// has no wire). Lock-step and sensorless: None.
    fn health(&self) -> Option<LinkHealth> {
        match &self.inner {
            Inner::Realtime(rt) if self.has_sensors => Some(LinkHealth {
                samples_dropped: rt.dropped.map(|_, n| n.load(Ordering::Relaxed)),
                ..LinkHealth::default()
            }),
            _ => None,
        }
    }

    fn sensor_samples(&mut self, out: &mut Vec<Sample>) {
        match &mut self.inner {
            Inner::Lockstep(v) => v.take_samples(out),
            Inner::Realtime(rt) => out.extend(rt.samples.try_iter()),
        }
    }

    fn clock(&self) -> LinkClock {
        match self.inner {
            Inner::Lockstep(_) => LinkClock::Lockstep,
            Inner::Realtime(_) => LinkClock::Realtime,
        }
    }

    fn send(&mut self, cmd: &Command) -> Result<(), LinkError> {
        match &mut self.inner {
            Inner::Lockstep(v) => v.apply(cmd),
            Inner::Realtime(rt) => {
                if let Ok(e) = rt.errors.try_recv() {
                    return Err(e);
                }
                rt.to_vehicle
                    .try_send(ToVehicle::Command(*cmd))
                    .map_err(|e| match e {
                        TrySendError::Full(_) => LinkError::NotKeepingUp,
                        TrySendError::Disconnected(_) => Self::realtime_error(rt),
                    })
            }
        }
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError> {
        match &mut self.inner {
            Inner::Lockstep(v) => v.advance(),
            Inner::Realtime(rt) => {
                let mut newest = None;
                loop {
                    match rt.telemetry.try_recv() {
                        Ok(t) => newest = Some(t),
                        Err(TryRecvError::Empty) => break,
                        Err(TryRecvError::Disconnected) => return Err(Self::realtime_error(rt)),
                    }
                }
                if newest.is_none() && !timeout.is_zero() {
                    match rt.telemetry.recv_timeout(timeout) {
                        Ok(t) => newest = Some(t),
                        Err(crossbeam_channel::RecvTimeoutError::Timeout) => {}
                        Err(crossbeam_channel::RecvTimeoutError::Disconnected) => {
                            return Err(Self::realtime_error(rt));
                        }
                    }
                }
                Ok(newest)
            }
        }
    }

    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        match &mut self.inner {
            Inner::Lockstep(v) => v.control(ctl),
            Inner::Realtime(rt) => rt
                .to_vehicle
                .try_send(ToVehicle::Control(*ctl))
                .map_err(|_| Self::realtime_error(rt)),
        }
    }
}

#[cfg(test)]
mod tests;
