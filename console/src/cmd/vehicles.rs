//! `tether vehicles`: the vehicles alive on the Zenoh network and their status.

use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use tether_transport::zenoh;

use crate::link_args::ZenohArgs;

/// List the vehicles alive on the Zenoh network (liveliness `tether/*/alive`) with their
/// status: armed, mode, who commands them, consoles, rejected messages.
#[derive(Debug, Args)]
pub struct VehiclesCmd {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// How long to wait for answers, s.
    #[arg(long, default_value_t = 1.0)]
    timeout: f64,
    /// Print JSON: [{"vehicle", "status": {"armed", "mode", "commander", "consoles", ...}}].
    #[arg(long)]
    json: bool,
}

/// Runs `tether vehicles`.
pub fn run(cmd: &VehiclesCmd) -> anyhow::Result<ExitCode> {
    if !(cmd.timeout.is_finite() && cmd.timeout > 0.0 && cmd.timeout <= 60.0) {
        anyhow::bail!("--timeout {}: expected seconds in (0, 60]", cmd.timeout);
    }
    if crate::cli::stop_after_checks() {
        return Ok(ExitCode::SUCCESS);
    }
    let list = zenoh::list_vehicles(&cmd.zenoh.options(), Duration::from_secs_f64(cmd.timeout))?;
    if cmd.json {
        println!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(ExitCode::SUCCESS);
    }
    if list.is_empty() {
        println!("no vehicle alive on {}", cmd.zenoh.connect.join(", "));
    }
    for v in &list {
        match &v.status {
            Some(s) => println!(
                "{:<16} {:<9} {:<8} t {:>9.1} s  commander {:<16} consoles {}  rejected {}",
                v.vehicle,
                s.kind,
                s.mode,
                s.t_s,
                s.commander.as_deref().unwrap_or("-"),
                s.consoles.len(),
                s.rejected.total()
            ),
            None => println!("{:<16} (alive, no status answer)", v.vehicle),
        }
    }
    Ok(ExitCode::SUCCESS)
}
