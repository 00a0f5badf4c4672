//! `tether sim --zenoh`: the simulated BlueROV2 Heavy as a vehicle on a Zenoh network, for a
//! console (or any peer speaking `transport/ZENOH.md`) in another process or on another machine.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use nalgebra::{Vector3, Vector6};
use tether_plant::{Environment, State};
use tether_transport::zenoh_link::{self, DEFAULT_ENDPOINT};
use tether_transport::{CancelToken, ServeConfig, SimConfig, ZenohOptions};

use crate::args::{VehicleArgs, parse3, parse6};

/// Run the simulated vehicle as a Zenoh vehicle server until SIGINT/SIGTERM/SIGHUP.
#[derive(Debug, Args)]
#[command(after_long_help = SIM_HELP)]
pub struct SimCmd {
    /// Serve the vehicle over Zenoh (the only transport of `tether sim` so far).
    #[arg(long, required = true)]
    zenoh: bool,
    /// The vehicle id: one key chunk (no / * $ ? # @), e.g. rov1.
    #[arg(long, value_name = "ID")]
    vehicle_id: String,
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
    /// Initial pose x,y,z,φ,θ,ψ (NED, m and rad).
    #[arg(long, value_parser = parse6, allow_hyphen_values = true, default_value = "0,0,10,0,0,0")]
    eta0: [f64; 6],
    /// Constant NED current, m/s (a console can change it over `tether/<id>/sim`).
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    current: [f64; 3],
    #[command(flatten)]
    vehicle: VehicleArgs,
}

const SIM_HELP: &str = "\
The plant runs in real time at 1 kHz. Telemetry on tether/<id>/telemetry, commands on
tether/<id>/command, status on tether/<id>/status (and as a queryable), simulator controls on
tether/<id>/sim, liveliness token tether/<id>/alive; consoles declare
tether/<id>/console/<console-id>. One console commands the vehicle at a time. The wire schema
(JSON, version 1) is in transport/ZENOH.md.

Vehicle-side failsafe, as ArduSub's: armed and no valid command for --command-timeout, or the
commanding console's liveliness token gone → thrusters neutral, disarmed, the status says why;
re-arming needs a disarm command first.";

/// Runs `tether sim`.
pub fn run(cmd: &SimCmd, cancel: &CancelToken) -> anyhow::Result<ExitCode> {
    if !cmd.zenoh {
        bail!("tether sim needs --zenoh (the only transport so far)");
    }
    if !(cmd.command_timeout.is_finite() && cmd.command_timeout > 0.0) {
        bail!(
            "--command-timeout {}: expected seconds > 0",
            cmd.command_timeout
        );
    }
    if !(cmd.telemetry_hz.is_finite() && (0.1..=1000.0).contains(&cmd.telemetry_hz)) {
        bail!("--telemetry-hz {}: expected 0.1..1000", cmd.telemetry_hz);
    }
    let plant = cmd.vehicle.load()?;
    let mut sim = SimConfig::new(plant, State::at_rest(&Vector6::from(cmd.eta0)));
    sim.env = Environment::with_current(Vector3::from(cmd.current));
    sim.period_s = sim.plant_dt_s;
    sim.command_timeout_s = cmd.command_timeout;
    let cfg = ServeConfig {
        vehicle_id: cmd.vehicle_id.clone(),
        zenoh: ZenohOptions {
            config_file: cmd.zenoh_config.clone(),
            listen: cmd.listen.clone(),
            connect: cmd.connect.clone(),
            mode: cmd.zenoh_mode.clone(),
            scouting: cmd.scouting,
        },
        sim,
        telemetry_hz: cmd.telemetry_hz,
    };
    let status = zenoh_link::serve(&cfg, cancel, &mut |line| eprintln!("tether sim: {line}"))
        .with_context(|| format!("serving vehicle {}", cmd.vehicle_id))?;
    eprintln!(
        "tether sim: stopped; {} commands accepted, {} rejected ({:?}), {} telemetry sent",
        status.commands_accepted,
        status.rejected.total(),
        status.rejected,
        status.telemetry_sent
    );
    Ok(ExitCode::SUCCESS)
}
