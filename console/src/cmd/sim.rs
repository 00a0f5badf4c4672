//! `tether sim`: the simulated BlueROV2 Heavy as a vehicle in another process or on another
//! machine, on a Zenoh network (`--zenoh`, for a console or any peer speaking
//! `transport/ZENOH.md`) or as an ArduSub-like MAVLink vehicle (`--mavlink`, for pymavlink,
//! MAVProxy, QGroundControl or the console).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::{Vector3, Vector6};
use tether_plant::{Environment, State};
use tether_transport::zenoh::{self, DEFAULT_ENDPOINT};
use tether_transport::{CancelToken, ServeConfig, SimConfig, ZenohOptions};

use crate::args::{VehicleArgs, parse6};
use crate::record::RecordArgs;

/// Run the simulated vehicle as a Zenoh vehicle server or an ArduSub-like MAVLink vehicle
/// until SIGINT/SIGTERM/SIGHUP.
#[derive(Debug, Args)]
#[command(after_long_help = SIM_HELP)]
#[command(group(clap::ArgGroup::new("transport").required(true).args(["zenoh", "mavlink", "ardupilot_json"])))]
pub struct SimCmd {
    /// Serve the vehicle over Zenoh (needs --vehicle-id).
    #[arg(long, requires = "vehicle_id")]
    zenoh: bool,
    /// Be an ArduSub-like MAVLink vehicle at this address: `udpin:127.0.0.1:14551` (ground
    /// stations send to it; pymavlink `udpout:127.0.0.1:14551`), `udpout:127.0.0.1:14550`
    /// (send to a ground station listening there, as BlueOS does), `tcpin:127.0.0.1:5760`.
    #[arg(long, value_name = "ADDRESS")]
    mavlink: Option<String>,
    /// MAVLink 2 signing key file (32 bytes, or a passphrase hashed with SHA-256): unsigned and
    /// wrongly signed frames are then refused (RADIO_STATUS may come unsigned).
    #[arg(long = "mavlink-key", value_name = "FILE", requires = "mavlink")]
    mavlink_key: Option<PathBuf>,
    /// Set an ArduSub parameter at start (repeatable), e.g. --param FS_PILOT_TIMEOUT=1; the
    /// list is in `tether sim --help`.
    #[arg(long = "param", value_name = "NAME=VALUE", requires = "mavlink")]
    params: Vec<String>,
    /// The MAVLink vehicle has no position estimate (no DVL): no LOCAL_POSITION_NED, only depth
    /// and attitude, as a BlueROV2 without one.
    #[arg(long, requires = "mavlink")]
    no_position: bool,
    /// Be the physics of ArduSub SITL firmware (ArduPilot's JSON interface): take its servo
    /// packets on 127.0.0.1:9002 (+10 per --instance), answer with the plant's state; run
    /// `ardusub --model JSON` beside it (see docs/links.md, "Flying real ArduSub firmware").
    #[arg(long)]
    ardupilot_json: bool,
    /// With --ardupilot-json: the SITL instance (its -I): the port is 9002 + 10·N.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        requires = "ardupilot_json"
    )]
    instance: u16,
    /// With --ardupilot-json: write the plant's truth as CSV (t, η, ν, PWM 1..16), one line per
    /// --trace-every physics steps.
    #[arg(long, value_name = "FILE", requires = "ardupilot_json")]
    trace: Option<PathBuf>,
    /// Physics steps between trace lines.
    #[arg(long, value_name = "N", default_value_t = 12, requires = "trace")]
    trace_every: u32,
    /// With --ardupilot-json: no simulator controls during the run (by default they are taken
    /// on 127.0.0.1:9003 + 10·N, where `--sim-control` of the console sends them).
    #[arg(long, requires = "ardupilot_json")]
    no_sim_control: bool,
    /// --rrd/--rerun record the simulated vehicle's truth at 100 Hz (pose, velocities, thruster
    /// commands and forces, current, cable); with --ardupilot-json also ArduSub's PWM and the
    /// controls applied. `--rerun web` serves it to browsers while the vehicle runs.
    #[command(flatten)]
    record: RecordArgs,
    /// Send the vehicle's simulated forward camera here (repeatable): `udp:HOST:PORT`
    /// (RTP/H.264, payload type 96, as a BlueROV2's camera sends to QGroundControl's port 5600)
    /// or `zenoh:video/<name>/stream` (BlueOS's `foxglove.CompressedVideo`, over this
    /// simulator's Zenoh settings). Its mount looks 15° down with the lights at half; with
    /// --mavlink ArduSub's camera buttons move it (`mount_tilt_up/down` at MNT1_RC_RATE while
    /// held, `mount_center`, `lights1_brighter/dimmer`), with --ardupilot-json ArduSub's
    /// mount servo does (--camera-tilt-servo).
    #[arg(long = "camera", value_name = "SINK")]
    camera: Vec<tether_transport::video::VideoSinkSpec>,
    /// With --ardupilot-json --camera: the servo channel of ArduSub's camera tilt (its
    /// SERVOn_FUNCTION 7; SERVO10 on ArduSub SITL), 9…16.
    #[arg(long, value_name = "N", default_value_t = 10, requires = "ardupilot_json",
          value_parser = clap::value_parser!(u8).range(9..=16))]
    camera_tilt_servo: u8,
    /// With --ardupilot-json --camera: the tilt range that servo's 1100…1900 µs spans, degrees
    /// (ArduSub's MNT1_PITCH_MIN,MNT1_PITCH_MAX: −90,20 by default, as SITL reports).
    #[arg(long, value_name = "MIN,MAX", default_value = "-90,20", requires = "ardupilot_json",
          value_parser = parse_tilt_range, allow_hyphen_values = true)]
    camera_tilt_range: (f64, f64),
    /// With --ardupilot-json --camera: the servo channel of the lights (SERVOn_FUNCTION 59,
    /// RCIN9; none on ArduSub SITL's defaults: the lights stay at half), 9…16.
    #[arg(long, value_name = "N", requires = "ardupilot_json",
          value_parser = clap::value_parser!(u8).range(9..=16))]
    camera_lights_servo: Option<u8>,
    #[command(flatten)]
    camera_args: crate::camera::CameraArgs,
    #[command(flatten)]
    tether: crate::tether_args::TetherArgs,
    /// The plant loop's scheduling (and the Zenoh command thread's it waits on).
    #[command(flatten)]
    rt: crate::rt_args::RtArgs,
    /// The vehicle id: one key chunk (no / * $ ? # @), e.g. rov1 (Zenoh).
    #[arg(long, value_name = "ID")]
    vehicle_id: Option<String>,
    /// Endpoint to listen on (repeatable).
    #[arg(long, value_name = "ENDPOINT", default_value = DEFAULT_ENDPOINT)]
    listen: Vec<String>,
    /// Endpoint to connect to (repeatable), e.g. a router's.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// A zenoh json5 configuration file (mode peer/client/router, TLS, user/password, access
    /// control); --listen/--connect apply on top of it.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Zenoh session mode: peer (default), client or router.
    #[arg(long, value_name = "MODE", value_parser = ["peer", "client", "router"])]
    zenoh_mode: Option<String>,
    /// Multicast scouting (off by default: peers find each other by endpoint).
    #[arg(long)]
    scouting: bool,
    /// Telemetry rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    telemetry_hz: f64,
    /// Armed and no valid command for this long → thrusters neutral, disarm, s.
    #[arg(long, default_value_t = 0.5)]
    command_timeout: f64,
    /// Initial pose x,y,z,φ,θ,ψ (NED, m and rad). Within x, y ±10 km, z −10…6000 m (the DVL's seabed bound), angles ±2π.
    #[arg(long, value_parser = parse6, allow_hyphen_values = true, default_value = "0,0,10,0,0,0")]
    eta0: [f64; 6],
    /// Constant NED current, m/s (a console can change it over `tether/<id>/sim`).
    /// Each component within ±3 m/s (beyond any water a ROV meets; the vehicle holds ≈ 1.2 m/s).
    #[arg(long, value_parser = crate::args::parse_current, allow_hyphen_values = true, default_value = "0,0,0")]
    current: [f64; 3],
    /// With --zenoh: the vehicle's instruments (`full`, `no-position` or a sensors TOML file),
    /// whose samples it publishes on tether/<id>/sensors, so a console flies it with
    /// `--navigation ekf` on its own topside filter. Default: none (telemetry only).
    #[arg(long, value_name = "SUITE|FILE", requires = "zenoh")]
    sensors: Option<String>,
    /// Seed of the instruments' noise and biases.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "sensors")]
    sensor_seed: u64,
    /// Depth of the flat seabed the DVL locks on, m (NED z, in (0, 6000]).
    #[arg(long, value_name = "M", default_value_t = tether_plant::sensors::DEFAULT_SEABED_DEPTH_M, requires = "sensors")]
    seabed_depth: f64,
    #[command(flatten)]
    vehicle: VehicleArgs,
}

const SIM_HELP: &str = "\
Zenoh (--zenoh --vehicle-id ID): the plant runs in real time at 1 kHz. Telemetry on tether/<id>/telemetry, commands on
tether/<id>/command, status on tether/<id>/status (and as a queryable), simulator controls on
tether/<id>/sim, liveliness token tether/<id>/alive; consoles declare
tether/<id>/console/<console-id>. One console commands the vehicle at a time. The wire schema
(JSON, version 1) is in transport/ZENOH.md.

Vehicle-side failsafe, as ArduSub's: armed and no valid command for --command-timeout, or the
commanding console's liveliness token gone → thrusters neutral, disarmed, the status says why;
re-arming needs a disarm command first.

MAVLink (--mavlink ADDRESS): an ArduSub-like BlueROV2 Heavy (transport/MAVLINK.md). HEARTBEAT
MAV_TYPE_SUBMARINE / ARDUPILOTMEGA with ArduSub's mode numbers; arm and disarm by
MAV_CMD_COMPONENT_ARM_DISARM; MANUAL, STABILIZE and ALT_HOLD by SET_MODE or MAV_CMD_DO_SET_MODE
(other modes refused with a reason); MANUAL_CONTROL from MAV_GCS_SYSID through ArduSub's
vectored_6dof mixer to PWM and the thrusters; ArduSub's default stream rates, changed by
REQUEST_DATA_STREAM and MAV_CMD_SET_MESSAGE_INTERVAL; MAVLink 1 and 2. Parameters (--param, or
PARAM_SET from the ground station):
  FS_GCS_ENABLE     2     GCS failsafe: 0 off, 1 warn, 2 disarm, 3 depth hold
  FS_GCS_TIMEOUT    5     s without GCS heartbeat or MANUAL_CONTROL
  FS_PILOT_INPUT    2     pilot input failsafe: 0 off, 1 warn, 2 disarm
  FS_PILOT_TIMEOUT  3     s without MANUAL_CONTROL (sticks go neutral first)
  JS_GAIN_DEFAULT   0.5   pilot gain at start (0.1..1)
  JS_GAIN_MIN/MAX/STEPS 0.25/1.0/4
  MAV_GCS_SYSID     255   the ground station's system id
  SYSID_THISMAV     1     this vehicle's system id
On stop it prints what it counted as JSON (frames, dropped bytes and frames by reason,
commands ignored by reason).";

/// Runs `tether sim`.
pub fn plan(cmd: &SimCmd) -> anyhow::Result<crate::plan::Plan<'_>> {
    if !(cmd.command_timeout.is_finite() && (0.01..=3600.0).contains(&cmd.command_timeout)) {
        bail!(
            "--command-timeout {}: expected seconds in [0.01, 3600]",
            cmd.command_timeout
        );
    }
    if !(cmd.telemetry_hz.is_finite() && (0.1..=1000.0).contains(&cmd.telemetry_hz)) {
        bail!("--telemetry-hz {}: expected 0.1..1000", cmd.telemetry_hz);
    }
    crate::args::check_pose("--eta0", &cmd.eta0)?;
    if let Some(address) = &cmd.mavlink {
        return plan_mavlink(cmd, address);
    }
    if cmd.ardupilot_json {
        return plan_ardupilot_json(cmd);
    }
    let Some(vehicle_id) = cmd.vehicle_id.clone() else {
        bail!("tether sim --zenoh needs --vehicle-id ID");
    };
    let mut sim = sim_config(cmd)?;
    sim.period_s = sim.plant_dt_s;
    sim.command_timeout_s = cmd.command_timeout;
    if let Some(name) = &cmd.sensors {
        let suite = tether_plant::sensors::SensorSuite::load(name)
            .with_context(|| format!("--sensors {name}"))?;
        if !(cmd.seabed_depth.is_finite() && cmd.seabed_depth > 0.0 && cmd.seabed_depth <= 6000.0) {
            bail!(
                "--seabed-depth {}: expected a depth in (0, 6000] m",
                cmd.seabed_depth
            );
        }
        sim.sensors = (!suite.is_truth()).then_some(tether_transport::SensorSetup {
            suite,
            seed: cmd.sensor_seed,
            seabed_depth_m: cmd.seabed_depth,
            queue: tether_transport::SAMPLE_QUEUE,
        });
    }
    Ok(crate::plan::Plan::new(move |cancel: &CancelToken| {
        // Real-time scheduling is asked for (and a refusal warned of) when the vehicle runs.
        sim.rt_priority = cmd.rt.resolve().priority;
        let logger = observe(cmd, &mut sim, &format!("sim zenoh {vehicle_id}"))?;
        let camera = start_camera(cmd, &mut sim, &cmd.zenoh_options())?;
        let cfg = ServeConfig {
            vehicle_id: vehicle_id.clone(),
            zenoh: cmd.zenoh_options(),
            sim,
            telemetry_hz: cmd.telemetry_hz,
        };
        let served = zenoh::serve(&cfg, cancel, &mut |line| eprintln!("tether sim: {line}"));
        drop(cfg);
        stop_camera(camera);
        finish_observing(logger)?;
        let status = served.with_context(|| format!("serving vehicle {vehicle_id}"))?;
        eprintln!(
            "tether sim: stopped; {} commands accepted, {} rejected ({}), {} telemetry sent",
            status.commands_accepted,
            status.rejected.total(),
            status.rejected,
            status.telemetry_sent
        );
        Ok(ExitCode::SUCCESS)
    }))
}

/// The simulated vehicle at --eta0 in --current, with --tether laid from there.
impl SimCmd {
    /// The Zenoh session of `--zenoh` (and of `--camera zenoh:`).
    fn zenoh_options(&self) -> ZenohOptions {
        ZenohOptions {
            config_file: self.zenoh_config.clone(),
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            mode: self.zenoh_mode.clone(),
            scouting: self.scouting,
        }
    }
}

fn sim_config(cmd: &SimCmd) -> anyhow::Result<SimConfig> {
    // The camera's options are checked whether or not --camera is given.
    cmd.camera_args.spec(cmd.seabed_depth)?;
    let plant = cmd.vehicle.load()?;
    let initial = State::at_rest(&Vector6::from(cmd.eta0));
    let mut sim = SimConfig::new(plant, initial);
    sim.env = Environment::with_current(Vector3::from(cmd.current));
    sim.tether = cmd.tether.spec_from(&sim.plant, &initial)?;
    Ok(sim)
}

/// With --rrd/--rerun: a logger fed by an observer of the served vehicle's truth at 100 Hz
/// (pose, velocities, thruster commands and forces, current, cable); the plant thread only
/// hands each frame to the logger's bounded queue.
fn observe(
    cmd: &SimCmd,
    sim: &mut SimConfig,
    name: &str,
) -> anyhow::Result<Option<std::sync::Arc<tether_recordings::Logger>>> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let Some(rec) = cmd.record.start(name, &sim.plant)? else {
        return Ok(None);
    };
    let logger = Arc::new(
        tether_recordings::Logger::spawn(rec, 4096).context("starting the logger thread")?,
    );
    let plant = sim.plant.clone();
    let ticks = AtomicU64::new(0);
    let to = logger.clone();
    sim.observer = Some(tether_transport::Observer(Arc::new(move |t| {
        let tick = ticks.fetch_add(1, Ordering::Relaxed);
        to.frame(telemetry_frame(tick, t, &plant));
    })));
    Ok(Some(logger))
}

/// With --camera: the simulated camera (`tether-camera`) on the served vehicle's pose (the
/// observer publishes it beside whatever it already does, with the mount the vehicle drives:
/// ArduSub's buttons on the MAVLink vehicle), its pictures to every sink.
fn start_camera(
    cmd: &SimCmd,
    sim: &mut SimConfig,
    zenoh: &ZenohOptions,
) -> anyhow::Result<Option<crate::camera::SimCamera>> {
    use std::sync::Arc;
    let Some((camera, cell)) = open_camera(cmd, &sim.initial, zenoh)? else {
        return Ok(None);
    };
    let before = sim.observer.take();
    sim.observer = Some(tether_transport::Observer(Arc::new(move |t| {
        if let Some(o) = &before {
            (o.0)(t);
        }
        let mount = t.camera_mount.unwrap_or(tether_transport::CameraMount {
            tilt_rad: SIM_TILT_RAD,
            lights: SIM_LIGHTS,
        });
        cell.publish(crate::camera::CameraPose {
            eta: t.eta.into(),
            t_s: t.t_s,
            tilt_rad: mount.tilt_rad,
            lights: mount.lights,
        });
    })));
    Ok(Some(camera))
}

/// The camera and the cell its pose is published to (None without --camera). Until the plant
/// steps (a MAVLink vehicle waits for its ground station, SITL for its first packet), the
/// camera looks from the initial pose.
fn open_camera(
    cmd: &SimCmd,
    initial: &State,
    zenoh: &ZenohOptions,
) -> anyhow::Result<
    Option<(
        crate::camera::SimCamera,
        std::sync::Arc<crate::camera::PoseCell>,
    )>,
> {
    use std::sync::Arc;
    if cmd.camera.is_empty() {
        return Ok(None);
    }
    let spec = cmd.camera_args.spec(cmd.seabed_depth)?;
    let mut sinks = Vec::new();
    for c in &cmd.camera {
        let sink = tether_transport::video::open_sink(c, zenoh)
            .with_context(|| format!("--camera {c}"))?;
        eprintln!(
            "tether sim: camera {}×{} at {} fps → {}",
            spec.width,
            spec.height,
            spec.fps,
            sink.describe()
        );
        sinks.push(sink);
    }
    let pose = Arc::new(crate::camera::PoseCell::default());
    pose.publish(crate::camera::CameraPose {
        eta: initial.eta().into(),
        t_s: 0.0,
        tilt_rad: SIM_TILT_RAD,
        lights: SIM_LIGHTS,
    });
    let camera = crate::camera::SimCamera::start(spec, pose.clone(), move |shot| {
        for s in &mut sinks {
            // A sink that fails (a Zenoh session closing) costs this picture only.
            let _ = s.send(&shot.frame.data, shot.frame.keyframe, shot.capture_s);
        }
    })?;
    Ok(Some((camera, pose)))
}

/// The served vehicle's camera mount looks 15° down, its lights at half.
const SIM_TILT_RAD: f64 = -15.0 * std::f64::consts::PI / 180.0;
/// Its lights' level.
const SIM_LIGHTS: f32 = 0.5;

fn stop_camera(camera: Option<crate::camera::SimCamera>) {
    if let Some(c) = camera {
        c.shutdown();
    }
}

/// Closes the recording once the server (and with it the observer) is gone.
fn finish_observing(
    logger: Option<std::sync::Arc<tether_recordings::Logger>>,
) -> anyhow::Result<()> {
    let Some(l) = logger else { return Ok(()) };
    let l = std::sync::Arc::try_unwrap(l).map_err(|_| {
        anyhow::anyhow!("the recording is still observed after the vehicle stopped")
    })?;
    let st = l.shutdown().context("finishing the recording")?;
    eprintln!(
        "tether sim: recorded {} frames, {} events ({} frames dropped)",
        st.frames, st.events, st.dropped_frames
    );
    Ok(())
}

/// The recording's frame of a served vehicle's truth.
fn telemetry_frame(
    tick: u64,
    t: &tether_transport::Telemetry,
    plant: &tether_plant::Params,
) -> tether_recordings::Frame {
    let curve = plant.thrust_curve();
    let thrust_n = curve.forces_n(&t.u);
    let tau: [f64; 6] = (plant.t() * thrust_n).into();
    let saturated_mask =
        t.u.iter()
            .enumerate()
            .filter(|(_, u)| u.abs() >= 1.0)
            .fold(0u8, |m, (k, _)| m | (1 << k));
    let c = t.current_ned_m_s.unwrap_or_default();
    tether_recordings::Frame {
        tick,
        t_s: t.t_s,
        eta: t.eta,
        nu: t.nu,
        quaternion_xyzw: t.quaternion_xyzw,
        // The served vehicle applies the thrusters' commands as given: commanded = achieved.
        tau_commanded: tau,
        tau_achieved: tau,
        thrust_n: thrust_n.into(),
        pwm_us: std::array::from_fn(|k| curve.pwm_us(t.u[k])),
        saturated: saturated_mask.count_ones() as u8,
        saturated_mask,
        current_ned_m_s: [c.x, c.y, c.z],
        tether: t.tether,
        // No link, estimate or controller on the vehicle's side.
        ..tether_recordings::Frame::default()
    }
}

/// `MIN,MAX` degrees with −90 ≤ MIN < MAX ≤ 90.
fn parse_tilt_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: expected MIN,MAX in degrees"))?;
    let num = |v: &str| {
        v.trim()
            .parse::<f64>()
            .map_err(|_| format!("{v:?} is not a number of degrees"))
    };
    let (lo, hi) = (num(a)?, num(b)?);
    if !(-90.0..=90.0).contains(&lo) || !(-90.0..=90.0).contains(&hi) || lo >= hi {
        return Err(format!("{s:?}: expected -90 <= MIN < MAX <= 90 degrees"));
    }
    Ok((lo, hi))
}

fn parse_param(s: &str) -> anyhow::Result<(String, f32)> {
    let (name, value) = s
        .split_once('=')
        .with_context(|| format!("--param {s:?}: expected NAME=VALUE"))?;
    let v: f32 = value
        .trim()
        .parse()
        .with_context(|| format!("--param {s:?}: {value:?} is not a number"))?;
    Ok((name.trim().to_owned(), v))
}

fn plan_mavlink<'a>(cmd: &'a SimCmd, address: &'a str) -> anyhow::Result<crate::plan::Plan<'a>> {
    use tether_transport::mavlink::{MavSimConfig, serve_mavlink};
    let mut sim = sim_config(cmd)?;
    let params = cmd
        .params
        .iter()
        .map(|p| parse_param(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // The key file is read with the options (a bad one is refused under --check-args too).
    let key = cmd
        .mavlink_key
        .as_deref()
        .map(crate::link_args::load_key)
        .transpose()?;
    Ok(crate::plan::Plan::new(move |cancel: &CancelToken| {
        sim.rt_priority = cmd.rt.resolve().priority;
        let logger = observe(cmd, &mut sim, &format!("sim mavlink {address}"))?;
        let camera = start_camera(cmd, &mut sim, &cmd.zenoh_options())?;
        let cfg = MavSimConfig {
            address: address.to_owned(),
            sim,
            key,
            params,
            position: !cmd.no_position,
        };
        let served = serve_mavlink(&cfg, cancel, &mut |line| eprintln!("tether sim: {line}"));
        drop(cfg);
        stop_camera(camera);
        finish_observing(logger)?;
        let stats = served.with_context(|| format!("MAVLink vehicle on {address}"))?;
        eprintln!(
            "tether sim: stopped; {}",
            serde_json::to_string(&stats).context("encoding the counters")?
        );
        Ok(ExitCode::SUCCESS)
    }))
}

/// A recorded frame of a physics step served to ArduSub SITL: the truth, the thrusters as the
/// firmware's mixer drove them.
fn physics_frame(
    s: &tether_transport::ardupilot_json::PhysicsSample<'_>,
    tick: u64,
) -> tether_recordings::Frame {
    let q = s.state.ned_from_body.coords;
    let c = s.current_ned_m_s;
    let pwm_us = s.pwm_by_thruster.map(f64::from);
    let saturated_mask =
        s.u.iter()
            .enumerate()
            .filter(|(_, u)| u.abs() >= 1.0)
            .fold(0u8, |m, (k, _)| m | (1 << k));
    let saturated = saturated_mask.count_ones() as u8;
    tether_recordings::Frame {
        tick,
        t_s: s.t_s,
        eta: s.state.eta(),
        nu: s.state.nu,
        quaternion_xyzw: [q[0], q[1], q[2], q[3]],
        goal: None,
        // ArduSub's mixer is the allocation: commanded = achieved from the physics' side.
        tau_commanded: s.tau,
        tau_achieved: s.tau,
        thrust_n: s.thrust_n.into(),
        pwm_us,
        saturated,
        saturated_mask,
        current_ned_m_s: [c.x, c.y, c.z],
        tether: s.tether,
        // No link, estimate or controller on the physics side.
        ..tether_recordings::Frame::default()
    }
}

fn plan_ardupilot_json(cmd: &SimCmd) -> anyhow::Result<crate::plan::Plan<'_>> {
    use tether_recordings::{Event, Level, Logger};
    use tether_transport::ardupilot_json::{
        JsonSitlConfig, PhysicsSample, control_address, serve_ardupilot_json,
    };
    let mut sim = sim_config(cmd)?;
    let port = 10u16
        .checked_mul(cmd.instance)
        .and_then(|o| 9002u16.checked_add(o))
        .with_context(|| format!("--instance {}: port out of range", cmd.instance))?;
    let control = if cmd.no_sim_control {
        None
    } else {
        Some(
            control_address(cmd.instance)
                .with_context(|| format!("--instance {}: port out of range", cmd.instance))?,
        )
    };
    if !(1..=1_000_000).contains(&cmd.trace_every) {
        bail!(
            "--trace-every {}: expected 1..=1000000 physics steps",
            cmd.trace_every
        );
    }
    Ok(crate::plan::Plan::new(move |cancel: &CancelToken| {
        sim.rt_priority = cmd.rt.resolve().priority;
        let logger = match cmd
            .record
            .start(&format!("ardupilot-json-{}", cmd.instance), &sim.plant)?
        {
            Some(r) => Some(Logger::spawn(r, 4096).context("starting the logger thread")?),
            None => None,
        };
        let camera = open_camera(cmd, &sim.initial, &cmd.zenoh_options())?;
        let (tilt_lo, tilt_hi) = cmd.camera_tilt_range;
        let tilt_at = usize::from(cmd.camera_tilt_servo - 9);
        let lights_at = cmd.camera_lights_servo.map(|n| usize::from(n - 9));
        let cfg = JsonSitlConfig {
            bind: std::net::SocketAddr::from(([127, 0, 0, 1], port)),
            sim,
            trace: cmd.trace.clone(),
            trace_every: cmd.trace_every,
            control,
            // 100 Hz at SITL's default 1200 Hz physics.
            observe_every: 12,
        };
        let last = std::cell::Cell::new((0u64, 0.0f64));
        let mut log = |line: &str| {
            eprintln!("tether sim: {line}");
            if let Some(l) = &logger {
                let (tick, t_s) = last.get();
                let level = if line.contains("refused") {
                    Level::Warn
                } else {
                    Level::Info
                };
                l.event(Event::note(tick, t_s, level, line.to_owned()));
            }
        };
        let mut observe = |s: &PhysicsSample<'_>| {
            if let Some((_, cell)) = &camera {
                use tether_transport::ardusub::{lights_from_pwm, tilt_deg_from_pwm};
                // A servo SITL does not drive (PWM 0) leaves the mount as it is served.
                let tilt = tilt_deg_from_pwm(s.aux_pwm[tilt_at], tilt_lo, tilt_hi)
                    .map_or(SIM_TILT_RAD, f64::to_radians);
                let lights = lights_at
                    .and_then(|k| lights_from_pwm(s.aux_pwm[k]))
                    .unwrap_or(SIM_LIGHTS);
                cell.publish(crate::camera::CameraPose {
                    eta: s.state.eta().into(),
                    t_s: s.t_s,
                    tilt_rad: tilt,
                    lights,
                });
            }
            let Some(l) = &logger else { return };
            let tick = last.get().0 + 1;
            last.set((tick, s.t_s));
            l.frame(physics_frame(s, tick));
        };
        let res = serve_ardupilot_json(&cfg, cancel, &mut log, &mut observe);
        stop_camera(camera.map(|(c, _)| c));
        if let Some(l) = logger {
            let st = l.shutdown().context("finishing the recording")?;
            eprintln!(
                "tether sim: recorded {} frames, {} events ({} frames dropped)",
                st.frames, st.events, st.dropped_frames
            );
        }
        let stats = res.with_context(|| format!("JSON physics on 127.0.0.1:{port}"))?;
        eprintln!(
            "tether sim: stopped; {}",
            serde_json::to_string(&stats).context("encoding the counters")?
        );
        Ok(ExitCode::SUCCESS)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_ranges_parse_and_bad_ones_are_named() {
        assert_eq!(parse_tilt_range("-90,20"), Ok((-90.0, 20.0)));
        assert_eq!(parse_tilt_range(" -45 , 45 "), Ok((-45.0, 45.0)));
        assert!(
            parse_tilt_range("20,-90")
                .unwrap_err()
                .contains("MIN < MAX")
        );
        assert!(
            parse_tilt_range("-91,0")
                .unwrap_err()
                .contains("-90 <= MIN")
        );
        assert!(parse_tilt_range("-45").unwrap_err().contains("MIN,MAX"));
        assert!(parse_tilt_range("a,1").unwrap_err().contains("\"a\""));
        assert!(parse_tilt_range("NaN,1").is_err());
    }
}
