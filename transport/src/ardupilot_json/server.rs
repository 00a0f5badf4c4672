//! The JSON physics server: its sockets, the plant and what it counted; one servo packet in,
//! one state message out.

use std::io::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use nalgebra::Vector3;
use tether_plant::{Actuation, Params, Simulator};

use super::*;
use crate::ardusub::MotorMap;
use crate::link::{CancelToken, LinkError, SimControl};
use crate::wire::SimMsg;

/// Why the physics refused a simulator control (the text of its refusal ack).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(super) enum ControlRefusal {
    /// Not a well-formed sim message for this vehicle.
    #[error(transparent)]
    Wire(#[from] crate::wire::WireError),
    /// A message that carries no control.
    #[error("no control in the message")]
    NoControl,
    /// A current with a non-finite component.
    #[error("current {0:?} is not finite")]
    CurrentNotFinite([f64; 3]),
    /// A model uncertainty outside 0..1.
    #[error("uncertainty = {0} must be in 0..1")]
    Uncertainty(f64),
    /// Link outages are the console's MAVLink link's, not the physics'.
    #[error(
        "an outage is the link's: the console's MAVLink link drops the telemetry itself \
         (ArduSub cannot run without its physics)"
    )]
    LinkOutage,
    /// Sensor outages: ArduSub's own sensors are the firmware's.
    #[error(
        "a sensor outage: ArduSub's JSON physics carries no DVL or USBL here, and its own \
         sensors are the firmware's"
    )]
    SensorOutage,
    /// The plant refused the new current.
    #[error(transparent)]
    Plant(#[from] tether_plant::SimError),
}

/// The water and the vehicle the plant runs with now (controls change them during a run).
#[derive(Debug, Clone)]
pub(super) struct Plant {
    pub(super) nominal: Params,
    pub(super) params: Params,
    pub(super) env: tether_plant::Environment,
}

impl Plant {
    /// Applies one sim message: what was done, or why not.
    pub(super) fn apply(
        &mut self,
        bytes: &[u8],
        sim: Option<&mut Simulator>,
    ) -> Result<String, ControlRefusal> {
        let msg = SimMsg::parse(bytes, PHYSICS_ID)?;
        let ctl = msg.control().ok_or(ControlRefusal::NoControl)?;
        let text = match ctl {
            SimControl::SetCurrent(c) => {
                if !c.iter().all(|x| x.is_finite()) {
                    return Err(ControlRefusal::CurrentNotFinite([c.x, c.y, c.z]));
                }
                self.env.current_ned_m_s = c;
                format!(
                    "current set to [{:.3}, {:.3}, {:.3}] m/s NED",
                    c.x, c.y, c.z
                )
            }
            SimControl::SetUncertainty { fraction, seed } => {
                if !(0.0..1.0).contains(&fraction) {
                    return Err(ControlRefusal::Uncertainty(fraction));
                }
                self.params = self.nominal.with_uncertainty(fraction, seed);
                format!("model uncertainty ±{:.0} % (seed {seed})", fraction * 100.0)
            }
            SimControl::Outage { .. } => return Err(ControlRefusal::LinkOutage),
            SimControl::SensorOutage { .. } => return Err(ControlRefusal::SensorOutage),
        };
        if let Some(s) = sim {
            s.set_params(self.params.clone());
            s.set_current(self.env.current_ned_m_s)?;
        }
        Ok(text)
    }
}

/// Runs the physics on the calling thread until `cancel`. `log` gets what happens (controls
/// applied, SITL restarting); `observe` every `observe_every`-th step.
pub fn serve_ardupilot_json(
    cfg: &JsonSitlConfig,
    cancel: &CancelToken,
    log: &mut dyn FnMut(&str),
    observe: &mut dyn FnMut(&PhysicsSample<'_>),
) -> Result<JsonSitlStats, LinkError> {
    let mut server = Server::open(cfg)?;
    log(&format!(
        "JSON physics for ArduSub SITL on {} (vehicle: {}), waiting for servo packets{}",
        cfg.bind,
        cfg.sim.plant.name(),
        cfg.control
            .map(|a| format!("; simulator controls on {a}"))
            .unwrap_or_default()
    ));
    let mut buf = [0u8; 512];
    // SITL's lock-step physics answers each servo packet on this thread.
    crate::realtime::promote_or_warn(cfg.sim.rt_priority, "the JSON physics loop");
    while !cancel.is_cancelled() {
        // Controls first (a non-blocking read: nothing waiting costs one syscall).
        server.take_controls(log);
        let (n, from) = match server.sock.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => {
                return Err(LinkError::Mavlink {
                    what: "receive servo packets",
                    why: e.to_string(),
                });
            }
        };
        let Some(pkt) = parse_servo_packet(&buf[..n]) else {
            server.stats.bad_packets += 1;
            continue;
        };
        server.packet(cfg, &pkt, from, log, observe)?;
    }
    Ok(server.finish(log))
}

/// The server between packets.
struct Server {
    map: MotorMap,
    sock: UdpSocket,
    control: Option<UdpSocket>,
    trace: Option<std::io::BufWriter<std::fs::File>>,
    plant: Plant,
    stats: JsonSitlStats,
    sim: Option<Simulator>,
    last_frame: Option<u32>,
    last_reply: Option<(SocketAddr, String)>,
    /// Physics time (kept here: the plant is rebuilt when SITL changes its frame rate).
    t_s: f64,
}

impl Server {
    /// Binds the physics and control ports and opens the trace.
    fn open(cfg: &JsonSitlConfig) -> Result<Server, LinkError> {
        let map = MotorMap::from_geometry(cfg.sim.plant.t()).map_err(|e| LinkError::Invalid {
            what: "vehicle geometry",
            why: e.to_string(),
        })?;
        let sock = UdpSocket::bind(cfg.bind).map_err(|e| LinkError::Mavlink {
            what: "bind the JSON physics port",
            why: format!("{}: {e}", cfg.bind),
        })?;
        sock.set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(|e| LinkError::Mavlink {
                what: "socket timeout",
                why: e.to_string(),
            })?;
        let trace = match &cfg.trace {
            Some(p) => Some(open_trace(p)?),
            None => None,
        };
        let control = match cfg.control {
            Some(a) => {
                let c = UdpSocket::bind(a).map_err(|e| LinkError::Mavlink {
                    what: "bind the simulator control port",
                    why: format!("{a}: {e}"),
                })?;
                c.set_nonblocking(true).map_err(|e| LinkError::Mavlink {
                    what: "control socket",
                    why: e.to_string(),
                })?;
                Some(c)
            }
            None => None,
        };
        Ok(Server {
            map,
            sock,
            control,
            trace,
            plant: Plant {
                nominal: cfg.sim.plant.clone(),
                params: cfg.sim.plant.clone(),
                env: cfg.sim.env,
            },
            stats: JsonSitlStats::default(),
            sim: None,
            last_frame: None,
            last_reply: None,
            t_s: 0.0,
        })
    }

    /// Applies the sim messages waiting on the control port, answering each with a [`SimAck`].
    fn take_controls(&mut self, log: &mut dyn FnMut(&str)) {
        let mut ctl_buf = [0u8; 2048];
        while let Some(c) = self.control.as_ref()
            && let Ok((n, from)) = c.recv_from(&mut ctl_buf)
        {
            let t_s = self.t_s;
            let (ok, text) = match self.plant.apply(&ctl_buf[..n], self.sim.as_mut()) {
                Ok(text) => {
                    self.stats.controls_applied += 1;
                    log(&format!("t = {t_s:.2} s: {text}"));
                    (true, text)
                }
                Err(why) => {
                    let text = why.to_string();
                    self.stats.controls_refused += 1;
                    log(&format!(
                        "t = {t_s:.2} s: simulator control refused: {text}"
                    ));
                    (false, text)
                }
            };
            let ack = SimAck { v: 1, ok, text };
            if let Ok(b) = serde_json::to_vec(&ack)
                && c.send_to(&b, from).is_err()
            {
                // The sender is gone; it resends a control it wants acknowledged.
                self.stats.send_failures += 1;
            }
        }
    }

    /// One servo packet: a repeat is answered again, a new frame steps the plant (rebuilt when
    /// SITL restarts or changes its rate) and is answered with the state.
    fn packet(
        &mut self,
        cfg: &JsonSitlConfig,
        pkt: &ServoPacket,
        from: SocketAddr,
        log: &mut dyn FnMut(&str),
        observe: &mut dyn FnMut(&PhysicsSample<'_>),
    ) -> Result<(), LinkError> {
        if self.last_frame == Some(pkt.frame_count) {
            // SITL resends when it missed our answer: answer again, do not step again.
            self.stats.repeated += 1;
            if let Some((to, msg)) = &self.last_reply
                && self.sock.send_to(msg.as_bytes(), to).is_err()
            {
                // SITL resends again if it still wants the answer.
                self.stats.send_failures += 1;
            }
            return Ok(());
        }
        if self.last_frame.is_some_and(|f| pkt.frame_count < f) {
            log("SITL restarted (frame count went back): the plant starts again");
            self.sim = None;
        }
        self.last_frame = Some(pkt.frame_count);
        let dt = 1.0 / f64::from(pkt.frame_rate);
        self.ensure_plant(cfg, dt, pkt.frame_rate)?;
        let Some(s) = self.sim.as_mut() else {
            return Ok(());
        };
        let u = thruster_commands(&self.map, &pkt.pwm);
        let nu0 = s.state().nu;
        s.step(&Actuation::Thrusters(u))
            .map_err(LinkError::Vehicle)?;
        self.t_s += dt;
        let msg = state_message(self.t_s, s, &nu0, dt);
        if self.sock.send_to(msg.as_bytes(), from).is_err() {
            // SITL resends the frame when no answer comes; the repeat is answered from
            // `last_reply` without stepping again.
            self.stats.send_failures += 1;
        }
        self.last_reply = Some((from, msg));
        self.stats.packets += 1;
        if self
            .stats
            .packets
            .is_multiple_of(u64::from(cfg.observe_every.max(1)))
        {
            observe(&sample(&self.map, s, self.t_s, pkt, &u));
        }
        if self
            .stats
            .packets
            .is_multiple_of(u64::from(cfg.trace_every.max(1)))
        {
            self.trace_row(pkt, log);
        }
        Ok(())
    }

    /// A simulator at step `dt`: the running one, or a new one (from rest at the start or after
    /// a restart, from the running state after a rate change).
    fn ensure_plant(&mut self, cfg: &JsonSitlConfig, dt: f64, rate: u16) -> Result<(), LinkError> {
        if self
            .sim
            .as_ref()
            .is_some_and(|s| (s.dt_s() - dt).abs() <= 1e-12)
        {
            return Ok(());
        }
        // The cable goes on with the running state; from rest it is laid again.
        let (state, tether) = match &self.sim {
            Some(s) => (*s.state(), s.tether().cloned()),
            None => {
                self.t_s = 0.0;
                (cfg.sim.initial, cfg.sim.lay_tether()?)
            }
        };
        let mut sim = Simulator::new(self.plant.params.clone(), self.plant.env, state, dt)
            .map_err(LinkError::Vehicle)?;
        sim.set_tether(tether);
        self.sim = Some(sim);
        self.stats.frame_rate_hz = rate;
        Ok(())
    }

    /// One trace row (flushed: readable while it runs, tests poll it); a failure stops the
    /// trace, counted and logged.
    fn trace_row(&mut self, pkt: &ServoPacket, log: &mut dyn FnMut(&str)) {
        let (Some(t), Some(s)) = (self.trace.as_mut(), self.sim.as_ref()) else {
            return;
        };
        let (eta, nu) = (s.state().eta(), s.state().nu);
        // Written straight into the buffered file (no row String on the physics path), flushed
        // so the trace is readable while it runs (tests poll it).
        let row = (|| {
            write!(t, "{:.6}", self.t_s)?;
            for x in eta.iter().chain(nu.iter()) {
                write!(t, ",{x:.6}")?;
            }
            for p in pkt.pwm.iter().chain(pkt.aux_pwm.iter()) {
                write!(t, ",{p}")?;
            }
            writeln!(t)?;
            t.flush()
        })();
        if let Err(e) = row {
            self.stats.trace_failures += 1;
            log(&format!(
                "t = {:.2} s: trace file: {e}; the trace stops here",
                self.t_s
            ));
            self.trace = None;
        }
    }

    /// Flushes the trace and returns the counts with the final time and pose.
    fn finish(mut self, log: &mut dyn FnMut(&str)) -> JsonSitlStats {
        if let Some(t) = self.trace.as_mut()
            && let Err(e) = t.flush()
        {
            self.stats.trace_failures += 1;
            log(&format!("trace file: {e}; its last rows are lost"));
        }
        if let Some(s) = &self.sim {
            self.stats.t_s = self.t_s;
            self.stats.eta = s.state().eta().into();
        }
        self.stats
    }
}

/// Creates the trace file with its header line.
fn open_trace(p: &std::path::Path) -> Result<std::io::BufWriter<std::fs::File>, LinkError> {
    let f = std::fs::File::create(p).map_err(|e| LinkError::Mavlink {
        what: "create the trace file",
        why: format!("{}: {e}", p.display()),
    })?;
    let mut w = std::io::BufWriter::new(f);
    writeln!(
        w,
        "t_s,x,y,z,roll,pitch,yaw,u,v,w,p,q,r,pwm1,pwm2,pwm3,pwm4,pwm5,pwm6,pwm7,pwm8,\
         pwm9,pwm10,pwm11,pwm12,pwm13,pwm14,pwm15,pwm16"
    )
    .and_then(|()| w.flush())
    .map_err(|e| LinkError::Mavlink {
        what: "write the trace file",
        why: format!("{}: {e}", p.display()),
    })?;
    Ok(w)
}

/// The state message after a step of `dt` from body velocity `nu0`: the gyro, the specific
/// force in BODY f = (ν̇₁ + ω × ν₁) − Rᵀ g_ned (Fossen 2.34 kinematics), position, NED velocity
/// and attitude.
fn state_message(t_s: f64, s: &Simulator, nu0: &nalgebra::Vector6<f64>, dt: f64) -> String {
    let st = s.state();
    let nu = st.nu;
    let v = nu.fixed_rows::<3>(0).into_owned();
    let w = nu.fixed_rows::<3>(3).into_owned();
    let dv = (v - nu0.fixed_rows::<3>(0).into_owned()) / dt;
    let g_body = st.ned_from_body.inverse() * Vector3::new(0.0, 0.0, G);
    let accel_body = dv + w.cross(&v) - g_body;
    let eta = st.eta();
    let q = st.ned_from_body;
    state_json(
        t_s,
        &w,
        &accel_body,
        &Vector3::new(eta[0], eta[1], eta[2]),
        &(st.ned_from_body * v),
        [q.w, q.i, q.j, q.k],
    )
}

/// What the observer sees of a step: the truth, ArduSub's PWM per thruster, thrust and wrench.
fn sample<'a>(
    map: &MotorMap,
    s: &'a Simulator,
    t_s: f64,
    pkt: &ServoPacket,
    u: &Vector8,
) -> PhysicsSample<'a> {
    let p = s.params();
    let thrust_n = p.thrust_curve().forces_n(u);
    let tau = p.t() * thrust_n;
    let mut pwm_by_thruster = [0u16; 8];
    for (i, &k) in map.thruster.iter().enumerate() {
        pwm_by_thruster[k] = pkt.pwm[i];
    }
    PhysicsSample {
        t_s,
        state: s.state(),
        pwm_by_thruster,
        aux_pwm: pkt.aux_pwm,
        u: *u,
        thrust_n,
        tau: tau.into(),
        current_ned_m_s: s.env().current_ned_m_s,
        tether: s.tether().map(|t| t.snapshot(s.env())),
    }
}
