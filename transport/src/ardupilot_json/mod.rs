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

use std::io::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::Duration;

use nalgebra::Vector3;
use tether_plant::{Actuation, Params, Simulator, State, Vector8};

use crate::ardusub::{MotorMap, motor_out_of_pwm};
use crate::embedded::SimConfig;
use crate::link::{CancelToken, LinkError, SimControl};
use crate::wire::SimMsg;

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
    /// The thesis thruster commands T1..T8 they map to (−1..1).
    pub u: Vector8,
    /// Thruster forces T1..T8, N.
    pub thrust_n: Vector8,
    /// The achieved wrench T·F(u) (BODY, N, N·m).
    pub tau: [f64; 6],
    /// The NED current, m/s.
    pub current_ned_m_s: Vector3<f64>,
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
}

/// Parses SITL's servo packet (16 or 32 channels); None for anything else.
pub fn parse_servo_packet(b: &[u8]) -> Option<ServoPacket> {
    let u16_at = |i: usize| b.get(i..i + 2).map(|s| u16::from_le_bytes([s[0], s[1]]));
    let magic = u16_at(0)?;
    // 16 channels (40 bytes) or, with SERVO_32_ENABLE, 32 (72 bytes); tether reads 1..8.
    if !matches!((magic, b.len()), (MAGIC_16, 40) | (MAGIC_32, 72)) {
        return None;
    }
    let frame_rate = u16_at(2)?;
    let frame_count = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
    let mut pwm = [0u16; 8];
    for (k, p) in pwm.iter_mut().enumerate() {
        *p = u16_at(8 + 2 * k)?;
    }
    (frame_rate > 0).then_some(ServoPacket {
        frame_rate,
        frame_count,
        pwm,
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

/// Why the physics refused a simulator control (the text of its refusal ack).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum ControlRefusal {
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
struct Plant {
    nominal: Params,
    params: Params,
    env: tether_plant::Environment,
}

impl Plant {
    /// Applies one sim message: what was done, or why not.
    fn apply(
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
    let mut trace = match &cfg.trace {
        Some(p) => {
            let f = std::fs::File::create(p).map_err(|e| LinkError::Mavlink {
                what: "create the trace file",
                why: format!("{}: {e}", p.display()),
            })?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(
                w,
                "t_s,x,y,z,roll,pitch,yaw,u,v,w,p,q,r,pwm1,pwm2,pwm3,pwm4,pwm5,pwm6,pwm7,pwm8"
            )
            .and_then(|()| w.flush())
            .map_err(|e| LinkError::Mavlink {
                what: "write the trace file",
                why: format!("{}: {e}", p.display()),
            })?;
            Some(w)
        }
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
    let mut plant = Plant {
        nominal: cfg.sim.plant.clone(),
        params: cfg.sim.plant.clone(),
        env: cfg.sim.env,
    };
    log(&format!(
        "JSON physics for ArduSub SITL on {} (vehicle: {}), waiting for servo packets{}",
        cfg.bind,
        cfg.sim.plant.name(),
        cfg.control
            .map(|a| format!("; simulator controls on {a}"))
            .unwrap_or_default()
    ));
    let mut stats = JsonSitlStats::default();
    let mut sim: Option<Simulator> = None;
    let mut last_frame: Option<u32> = None;
    let mut buf = [0u8; 512];
    let mut last_reply: Option<(SocketAddr, String)> = None;
    // Physics time (kept here: the plant is rebuilt when SITL changes its frame rate).
    let mut t_s = 0.0_f64;
    let mut ctl_buf = [0u8; 2048];
    while !cancel.is_cancelled() {
        // Controls first (a non-blocking read: nothing waiting costs one syscall).
        while let Some(c) = control.as_ref()
            && let Ok((n, from)) = c.recv_from(&mut ctl_buf)
        {
            let ack = match plant.apply(&ctl_buf[..n], sim.as_mut()) {
                Ok(text) => {
                    stats.controls_applied += 1;
                    log(&format!("t = {t_s:.2} s: {text}"));
                    SimAck {
                        v: 1,
                        ok: true,
                        text,
                    }
                }
                Err(why) => {
                    let text = why.to_string();
                    stats.controls_refused += 1;
                    log(&format!(
                        "t = {t_s:.2} s: simulator control refused: {text}"
                    ));
                    SimAck {
                        v: 1,
                        ok: false,
                        text,
                    }
                }
            };
            if let Ok(b) = serde_json::to_vec(&ack)
                && c.send_to(&b, from).is_err()
            {
                // The sender is gone; it resends a control it wants acknowledged.
                stats.send_failures += 1;
            }
        }
        let (n, from) = match sock.recv_from(&mut buf) {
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
            stats.bad_packets += 1;
            continue;
        };
        if last_frame == Some(pkt.frame_count) {
            // SITL resends when it missed our answer: answer again, do not step again.
            stats.repeated += 1;
            if let Some((to, msg)) = &last_reply
                && sock.send_to(msg.as_bytes(), to).is_err()
            {
                // SITL resends again if it still wants the answer.
                stats.send_failures += 1;
            }
            continue;
        }
        if last_frame.is_some_and(|f| pkt.frame_count < f) {
            log("SITL restarted (frame count went back): the plant starts again");
            sim = None;
        }
        last_frame = Some(pkt.frame_count);
        let dt = 1.0 / f64::from(pkt.frame_rate);
        let rebuild = sim.as_ref().is_none_or(|s| (s.dt_s() - dt).abs() > 1e-12);
        if rebuild {
            let state = match &sim {
                Some(s) => *s.state(),
                None => {
                    t_s = 0.0;
                    cfg.sim.initial
                }
            };
            sim = Some(
                Simulator::new(plant.params.clone(), plant.env, state, dt)
                    .map_err(LinkError::Vehicle)?,
            );
            stats.frame_rate_hz = pkt.frame_rate;
        }
        let Some(s) = sim.as_mut() else { continue };
        let u = thruster_commands(&map, &pkt.pwm);
        let nu0 = s.state().nu;
        s.step(&Actuation::Thrusters(u))
            .map_err(LinkError::Vehicle)?;
        t_s += dt;
        let st = s.state();
        let nu = st.nu;
        // Specific force in BODY: f = (ν̇₁ + ω × ν₁) − Rᵀ g_ned (Fossen 2.34 kinematics).
        let v = nu.fixed_rows::<3>(0).into_owned();
        let w = nu.fixed_rows::<3>(3).into_owned();
        let dv = (v - nu0.fixed_rows::<3>(0).into_owned()) / dt;
        let g_body = st.ned_from_body.inverse() * Vector3::new(0.0, 0.0, G);
        let accel_body = dv + w.cross(&v) - g_body;
        let eta = st.eta();
        let q = st.ned_from_body;
        let msg = state_json(
            t_s,
            &w,
            &accel_body,
            &Vector3::new(eta[0], eta[1], eta[2]),
            &(st.ned_from_body * v),
            [q.w, q.i, q.j, q.k],
        );
        if sock.send_to(msg.as_bytes(), from).is_err() {
            // SITL resends the frame when no answer comes; the repeat is answered from
            // `last_reply` without stepping again.
            stats.send_failures += 1;
        }
        last_reply = Some((from, msg));
        stats.packets += 1;
        if stats.packets % u64::from(cfg.observe_every.max(1)) == 0 {
            let p = s.params();
            let thrust_n = p.thrust_curve().forces_n(&u);
            let tau = p.t() * thrust_n;
            let mut pwm_by_thruster = [0u16; 8];
            for (i, &k) in map.thruster.iter().enumerate() {
                pwm_by_thruster[k] = pkt.pwm[i];
            }
            observe(&PhysicsSample {
                t_s,
                state: st,
                pwm_by_thruster,
                u,
                thrust_n,
                tau: tau.into(),
                current_ned_m_s: s.env().current_ned_m_s,
            });
        }
        let traced = match trace.as_mut() {
            Some(t) if stats.packets % u64::from(cfg.trace_every.max(1)) == 0 => {
                let p = pkt.pwm;
                writeln!(
                t,
                "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{},{},{},{}",
                t_s,
                eta[0],
                eta[1],
                eta[2],
                eta[3],
                eta[4],
                eta[5],
                nu[0],
                nu[1],
                nu[2],
                nu[3],
                nu[4],
                nu[5],
                p[0],
                p[1],
                p[2],
                p[3],
                p[4],
                p[5],
                p[6],
                p[7]
            )
                // Readable while it runs (tests poll it).
                .and_then(|()| t.flush())
            }
            _ => Ok(()),
        };
        if let Err(e) = traced {
            stats.trace_failures += 1;
            log(&format!(
                "t = {t_s:.2} s: trace file: {e}; the trace stops here"
            ));
            trace = None;
        }
    }
    if let Some(t) = trace.as_mut()
        && let Err(e) = t.flush()
    {
        stats.trace_failures += 1;
        log(&format!("trace file: {e}; its last rows are lost"));
    }
    if let Some(s) = &sim {
        stats.t_s = t_s;
        stats.eta = s.state().eta().into();
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tether_plant::Params;

    fn packet(magic: u16, rate: u16, frame: u32, pwm: &[u16]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend(magic.to_le_bytes());
        b.extend(rate.to_le_bytes());
        b.extend(frame.to_le_bytes());
        for p in pwm {
            b.extend(p.to_le_bytes());
        }
        b
    }

    #[test]
    fn servo_packets_parse_and_anything_else_is_refused() {
        let mut pwm = [1500u16; 16];
        pwm[0] = 1400;
        let p = parse_servo_packet(&packet(MAGIC_16, 1200, 7, &pwm)).unwrap();
        assert_eq!(
            (p.frame_rate, p.frame_count, p.pwm[0], p.pwm[7]),
            (1200, 7, 1400, 1500)
        );
        let p32 = parse_servo_packet(&packet(MAGIC_32, 400, 1, &[1600u16; 32])).unwrap();
        assert_eq!(p32.pwm, [1600; 8]);
        assert!(parse_servo_packet(&packet(MAGIC_16, 1200, 7, &[1500u16; 15])).is_none());
        assert!(parse_servo_packet(&packet(1234, 1200, 7, &pwm)).is_none());
        assert!(parse_servo_packet(&packet(MAGIC_16, 0, 7, &pwm)).is_none());
        assert!(parse_servo_packet(&[]).is_none());
    }

    #[test]
    fn ardusubs_forward_pwm_drives_the_thesis_thrusters_forward() {
        let p = Params::bluerov2_heavy();
        let map = MotorMap::from_geometry(p.t()).unwrap();
        // x = 500 at gain 0.5: channels 1..4 = 1400, 1400, 1600, 1600 (README, observed).
        let u = thruster_commands(&map, &[1400, 1400, 1600, 1600, 1500, 1500, 1500, 1500]);
        let tau = p.t() * p.thrust_curve().forces_n(&u);
        assert!(
            tau[0] > 20.0 && tau[1].abs() < 1e-9 && tau[5].abs() < 1e-9,
            "{tau:?}"
        );
        // z = 250: channels 5..8 at 1600 push down (+Z).
        let u = thruster_commands(&map, &[1500, 1500, 1500, 1500, 1600, 1600, 1600, 1600]);
        let tau = p.t() * p.thrust_curve().forces_n(&u);
        assert!(
            tau[2] > 10.0 && tau[3].abs() < 1e-9 && tau[4].abs() < 1e-9,
            "{tau:?}"
        );
        assert_eq!(thruster_commands(&map, &[0; 8]), Vector8::zeros());
    }

    #[test]
    fn sim_messages_change_the_running_plant_and_outages_are_refused() {
        let p = Params::bluerov2_heavy();
        let mut plant = Plant {
            nominal: p.clone(),
            params: p.clone(),
            env: tether_plant::Environment::still(),
        };
        let mut sim = Simulator::new(
            p.clone(),
            plant.env,
            State::at_rest(&Default::default()),
            1e-3,
        )
        .unwrap();
        let msg = |c: &SimControl| serde_json::to_vec(&SimMsg::of(c, PHYSICS_ID, "t")).unwrap();
        let current = SimControl::SetCurrent(Vector3::new(0.3, -0.1, 0.05));
        let text = plant.apply(&msg(&current), Some(&mut sim)).unwrap();
        assert_eq!(text, "current set to [0.300, -0.100, 0.050] m/s NED");
        assert_eq!(sim.env().current_ned_m_s, Vector3::new(0.3, -0.1, 0.05));
        let unc = SimControl::SetUncertainty {
            fraction: 0.1,
            seed: 7,
        };
        plant.apply(&msg(&unc), Some(&mut sim)).unwrap();
        assert_eq!(sim.params(), &p.with_uncertainty(0.1, 7));
        assert_ne!(sim.params(), &p);
        // An outage would stop ArduSub's clock: refused, saying whose it is.
        let why = plant
            .apply(
                &msg(&SimControl::Outage { duration_s: 1.0 }),
                Some(&mut sim),
            )
            .unwrap_err();
        assert_eq!(why, ControlRefusal::LinkOutage);
        assert!(why.to_string().contains("the link's"), "{why}");
        // Another vehicle's message, and garbage: refused, the plant unchanged.
        let other = serde_json::to_vec(&SimMsg::of(&current, "rov1", "t")).unwrap();
        assert!(plant.apply(&other, Some(&mut sim)).is_err());
        assert!(plant.apply(b"{", Some(&mut sim)).is_err());
        let bad = SimControl::SetUncertainty {
            fraction: 1.5,
            seed: 1,
        };
        assert!(plant.apply(&msg(&bad), Some(&mut sim)).is_err());
        assert_eq!(sim.params(), &p.with_uncertainty(0.1, 7));
        // Before SITL's first packet the plant does not exist yet: kept for when it does.
        let mut later = plant.clone();
        later
            .apply(&msg(&SimControl::SetCurrent(Vector3::x())), None)
            .unwrap();
        assert_eq!(later.env.current_ned_m_s, Vector3::x());
    }

    #[test]
    fn control_ports_follow_the_sitl_instance() {
        assert_eq!(control_address(0).unwrap().port(), 9003);
        assert_eq!(control_address(2).unwrap().port(), 9023);
        assert!(control_address(7000).is_none());
    }

    #[test]
    fn the_state_message_has_no_space_after_the_colons() {
        let m = state_json(
            1.5,
            &Vector3::zeros(),
            &Vector3::new(0.0, 0.0, -9.80665),
            &Vector3::new(1.0, 2.0, 3.0),
            &Vector3::zeros(),
            [1.0, 0.0, 0.0, 0.0],
        );
        assert!(m.starts_with('\n') && m.ends_with('\n'));
        assert!(!m.contains(": "), "{m}");
        assert!(
            m.contains("\"accel_body\":[0.000000000, 0.000000000, -9.806650000]"),
            "{m}"
        );
        assert!(
            m.contains("\"position\":[1.000000000, 2.000000000, 3.000000000]"),
            "{m}"
        );
    }
}
