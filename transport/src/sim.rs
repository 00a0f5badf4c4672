//! The embedded simulator as a [`Link`]: the plant of `tether-plant` behind the same trait as a
//! real vehicle, either in lock-step (each `recv` advances one period: headless, deterministic)
//! or in real time on its own named thread (`tether-sim`) for the pilot console.
//!
//! Like ArduSub, the simulated vehicle has its own failsafe: armed, and no command for
//! [`SimConfig::command_timeout_s`], it disarms (thrusters neutral) and says so in telemetry.

use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError, bounded};
use nalgebra::Vector6;
use tether_autopilot::pilot::max_pure_wrench;
use tether_autopilot::{AllocationMethod, Allocator};
use tether_plant::sensors::{Sample, SensorBank, SensorSuite};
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
}

/// Samples a real-time simulator holds for the topside before it drops the newest: 4 s of
/// every instrument at its rate (the topside drains them every tick).
const SAMPLE_QUEUE: usize = 1024;

impl SimConfig {
    /// The thesis vehicle at rest at `eta0`, in still water, 1 kHz plant, 100 Hz telemetry.
    pub fn new(plant: Params, initial: State) -> SimConfig {
        SimConfig {
            plant,
            env: Environment::still(),
            initial,
            plant_dt_s: tether_plant::sim::DEFAULT_DT_S,
            period_s: 0.01,
            command_timeout_s: 1.0,
            sensors: None,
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
    /// Samples dropped because the topside did not take them (a real-time queue full).
    samples_dropped: u64,
}

impl Vehicle {
    pub(crate) fn new(cfg: &SimConfig) -> Result<Vehicle, LinkError> {
        let sim = Simulator::new(cfg.plant.clone(), cfg.env, cfg.initial, cfg.plant_dt_s)
            .map_err(LinkError::Vehicle)?;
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
            samples_dropped: 0,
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
        }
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
        let (sample_tx, samples) = bounded::<Sample>(SAMPLE_QUEUE);
        let drain = telemetry.clone();
        let mut delivered = Vec::with_capacity(64);
        let thread = std::thread::Builder::new()
            .name("tether-sim".into())
            .spawn(move || {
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
                            vehicle.samples_dropped += 1;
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
mod tests {
    use super::*;
    use nalgebra::{Vector3, Vector6};

    fn cfg() -> SimConfig {
        SimConfig::new(
            Params::bluerov2_heavy(),
            State::at_rest(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)),
        )
    }

    fn vertical_down() -> Command {
        // T5..T8 are the vertical thrusters; the sign that pushes down is the one whose
        // column of T has Z > 0.
        let t = *Params::bluerov2_heavy().t();
        let mut u = Vector8::zeros();
        for j in 4..8 {
            u[j] = 0.5 * t[(2, j)].signum();
        }
        Command::thrusters(true, u)
    }

    #[test]
    fn lockstep_advances_one_period_per_recv_and_follows_commands() {
        let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
        assert_eq!(link.clock(), LinkClock::Lockstep);
        let first = link.recv(Duration::ZERO).unwrap().unwrap();
        assert_eq!((first.t_s, first.seq), (0.0, 1), "the initial state first");
        assert_eq!(first.eta[2], 10.0);
        link.send(&vertical_down()).unwrap();
        let mut last = None;
        for _ in 0..100 {
            last = link.recv(Duration::ZERO).unwrap();
        }
        let t = last.unwrap();
        assert!((t.t_s - 1.0).abs() < 1e-9 && t.seq == 101);
        assert!(t.armed && t.nu[2] > 0.05, "diving: w = {}", t.nu[2]);
        assert!(t.eta[2] > 10.0);
    }

    #[test]
    fn the_vehicle_disarms_itself_when_commands_stop() {
        let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
        link.recv(Duration::ZERO).unwrap().unwrap();
        link.send(&vertical_down()).unwrap();
        // 1 s timeout: still armed after 100 periods (1.00 s), disarmed on the 101st.
        let mut armed_until = 0.0;
        for _ in 0..150 {
            let t = link.recv(Duration::ZERO).unwrap().unwrap();
            if t.armed {
                armed_until = t.t_s;
            } else {
                assert!(t.command_timeout && t.u.iter().all(|x| *x == 0.0));
            }
        }
        assert!((armed_until - 1.0).abs() < 0.011, "{armed_until}");
        // A new armed command re-arms and clears the flag.
        link.send(&vertical_down()).unwrap();
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        assert!(t.armed && !t.command_timeout);
    }

    #[test]
    fn a_disarmed_vehicle_floats_up_to_the_surface_and_stays_there() {
        let mut c = cfg();
        c.initial = State::at_rest(&Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0));
        let mut link = EmbeddedSim::lockstep(&c).unwrap();
        // Rising at 0.17 m/s: at the surface after ≈6 s; 20 s in all.
        let mut first_at_surface = None;
        for _ in 0..2000 {
            let t = link.recv(Duration::ZERO).unwrap().unwrap();
            assert!(
                t.eta[2] >= 0.0,
                "above the water at {} s: z = {}",
                t.t_s,
                t.eta[2]
            );
            if t.eta[2] == 0.0 && first_at_surface.is_none() {
                first_at_surface = Some(t.t_s);
            }
        }
        let t = first_at_surface.unwrap();
        assert!((5.0..8.0).contains(&t), "surfaced at {t} s");
        let last = link.recv(Duration::ZERO).unwrap().unwrap();
        assert_eq!(last.eta[2], 0.0);
        assert!(
            last.nu[2].abs() < 1e-9,
            "no vertical speed left: {}",
            last.nu[2]
        );
    }

    #[test]
    fn outage_drops_telemetry_for_its_duration_only() {
        let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
        link.sim_control(&SimControl::Outage { duration_s: 0.5 })
            .unwrap();
        let silent = (0..100)
            .filter(|_| link.recv(Duration::ZERO).unwrap().is_none())
            .count();
        assert_eq!(silent, 50, "0.00..0.49 s silent, telemetry again at 0.50 s");
    }

    #[test]
    fn invalid_commands_and_controls_are_errors() {
        let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
        let mut u = Vector8::zeros();
        u[3] = f64::NAN;
        let c = Command::thrusters(true, u);
        assert!(matches!(link.send(&c), Err(LinkError::Invalid { .. })));
        let w = Command::wrench(true, Vector6::new(0.1, f64::INFINITY, 0.0, 0.0, 0.0, 0.0));
        assert!(matches!(link.send(&w), Err(LinkError::Invalid { .. })));
        assert!(
            link.sim_control(&SimControl::SetCurrent(Vector3::new(
                f64::INFINITY,
                0.0,
                0.0
            )))
            .is_err()
        );
        assert!(
            link.sim_control(&SimControl::SetUncertainty {
                fraction: 1.5,
                seed: 1
            })
            .is_err()
        );
        let mut bad = cfg();
        bad.period_s = 0.0105;
        assert!(matches!(
            EmbeddedSim::lockstep(&bad),
            Err(LinkError::Vehicle(tether_plant::SimError::BadPeriod { .. }))
        ));
    }

    #[test]
    fn a_wrench_command_is_allocated_by_the_vehicle_like_the_autopilot_does() {
        let plant = Params::bluerov2_heavy();
        let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
        link.recv(Duration::ZERO).unwrap().unwrap();
        // Half stick surge: τ = 0.5 · full stick in X through the pseudo-inverse.
        let w = Vector6::new(0.5, 0.0, 0.0, 0.0, 0.0, 0.0);
        link.send(&Command::wrench(true, w)).unwrap();
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        let full = max_pure_wrench(&plant);
        let expected = Allocator::new(&plant, AllocationMethod::Pinv)
            .allocate(&w.component_mul(&full))
            .u;
        assert_eq!(t.u, expected);
        let tau = plant.t() * plant.thrust_curve().forces_n(&t.u);
        assert!((tau[0] - 0.5 * full[0]).abs() < 1e-9, "X = {}", tau[0]);
        for k in 1..6 {
            assert!(tau[k].abs() < 1e-9, "pure surge: τ[{k}] = {}", tau[k]);
        }
        // Disarmed: neutral whatever the wrench.
        link.send(&Command::wrench(false, w)).unwrap();
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        assert!(!t.armed && t.u.iter().all(|x| *x == 0.0));
    }

    #[test]
    fn realtime_thread_streams_the_newest_telemetry_and_stops_on_drop() {
        let mut link = EmbeddedSim::realtime(&cfg()).unwrap();
        link.send(&vertical_down()).unwrap();
        let first = link.recv(Duration::from_secs(1)).unwrap().unwrap();
        let mut newest = first;
        // Ten telemetry periods of wall time.
        let until = Instant::now() + Duration::from_millis(100);
        while Instant::now() < until {
            link.send(&vertical_down()).unwrap();
            if let Some(t) = link.recv(Duration::from_millis(20)).unwrap() {
                assert!(t.seq > newest.seq, "sequence grows");
                newest = t;
            }
        }
        assert!(
            newest.seq >= first.seq + 5,
            "{} → {}",
            first.seq,
            newest.seq
        );
        assert!(newest.armed);
        // Dropping joins the simulator thread (the test would hang if it did not end).
        drop(link);
    }

    fn with_sensors(suite: SensorSuite) -> SimConfig {
        SimConfig {
            sensors: Some(SensorSetup {
                suite,
                seed: 4,
                seabed_depth_m: 30.0,
            }),
            ..cfg()
        }
    }

    #[test]
    fn a_simulator_with_sensors_delivers_stamped_samples_and_takes_sensor_outages() {
        use tether_plant::sensors::{Reading, SensorKind};
        let mut link = EmbeddedSim::lockstep(&with_sensors(SensorSuite::full())).unwrap();
        assert!(link.capabilities().sensors);
        assert!(
            !EmbeddedSim::lockstep(&cfg())
                .unwrap()
                .capabilities()
                .sensors
        );
        let mut samples = Vec::new();
        let mut per = [0usize; 5];
        let mut newest_t = 0.0;
        for _ in 0..300 {
            let t = link.recv(Duration::ZERO).unwrap().unwrap();
            newest_t = t.t_s;
            link.sensor_samples(&mut samples);
            for s in samples.drain(..) {
                // Taken at or before the telemetry's time; the USBL's 0.5 s late.
                assert!(s.taken_s <= t.t_s + 1e-9, "{s:?} at {}", t.t_s);
                per[s.reading.kind().index()] += 1;
                // The disarmed vehicle rises slowly: the reading follows the true depth.
                if let Reading::Depth { depth_m } = s.reading {
                    assert!(
                        (depth_m - t.eta[2]).abs() < 0.02,
                        "{depth_m} vs {}",
                        t.eta[2]
                    );
                }
            }
        }
        // 3 s: the IMU at 100 Hz, the USBL at 1 Hz (its first fix arrives at 0.5 s).
        assert!(
            (295..=301).contains(&per[SensorKind::Imu.index()]),
            "{per:?}"
        );
        assert!((2..=4).contains(&per[SensorKind::Usbl.index()]), "{per:?}");
        assert!(per.iter().all(|n| *n > 0), "{per:?}");
        // A 1 s DVL outage: nothing from it, the others go on.
        link.sim_control(&SimControl::SensorOutage {
            sensor: SensorKind::Dvl,
            duration_s: 1.0,
        })
        .unwrap();
        let mut dvl = 0;
        for _ in 0..90 {
            link.recv(Duration::ZERO).unwrap();
            link.sensor_samples(&mut samples);
            dvl += samples
                .drain(..)
                .filter(|s| s.reading.kind() == SensorKind::Dvl && s.taken_s > newest_t)
                .count();
        }
        assert_eq!(dvl, 0);
        // An outage of a sensor the suite lacks, or on a simulator without sensors: refused.
        let mut np = EmbeddedSim::lockstep(&with_sensors(SensorSuite::no_position())).unwrap();
        let e = np
            .sim_control(&SimControl::SensorOutage {
                sensor: SensorKind::Usbl,
                duration_s: 1.0,
            })
            .unwrap_err();
        assert!(e.to_string().contains("`no-position` has none"), "{e}");
        let e = EmbeddedSim::lockstep(&cfg())
            .unwrap()
            .sim_control(&SimControl::SensorOutage {
                sensor: SensorKind::Depth,
                duration_s: 1.0,
            })
            .unwrap_err();
        assert!(e.to_string().contains("no sensors"), "{e}");
    }

    #[test]
    fn a_realtime_simulator_queues_every_sample_for_the_topside() {
        use tether_plant::sensors::SensorKind;
        let mut link = EmbeddedSim::realtime(&with_sensors(SensorSuite::full())).unwrap();
        let mut samples = Vec::new();
        let until = Instant::now() + Duration::from_millis(300);
        while Instant::now() < until {
            // Telemetry is newest-only; samples are all kept.
            let _newest = link.recv(Duration::from_millis(20)).unwrap();
            link.sensor_samples(&mut samples);
        }
        let imu: Vec<f64> = samples
            .iter()
            .filter(|s| s.reading.kind() == SensorKind::Imu)
            .map(|s| s.taken_s)
            .collect();
        assert!(imu.len() >= 20, "{} IMU samples in 0.3 s", imu.len());
        // None lost between two drains: consecutive 10 ms apart.
        for w in imu.windows(2) {
            assert!((w[1] - w[0] - 0.01).abs() < 1e-6, "{w:?}");
        }
    }
}
