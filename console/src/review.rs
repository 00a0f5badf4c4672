//! `tether review FILE.rrd`: what a recording holds, with step metrics recomputed from it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use tether_recordings::review_file;

/// Read a tether recording back (Rerun's own .rrd decoder): duration, entities, the event
/// timeline, and for each goal step the settling time, overshoot and steady-state error
/// recomputed from the logged pose; saturation time and failsafes.
#[derive(Debug, Args)]
pub struct ReviewCmd {
    /// The .rrd file.
    file: PathBuf,
    /// Review a file that ends early (writer killed) up to its last complete message.
    #[arg(long)]
    partial: bool,
    /// Also open the file in the Rerun viewer (`rerun FILE`, from PATH).
    #[arg(long)]
    open: bool,
    /// Print JSON: {"duration_s", "entities", "events", "steps": [{"t_s","dof","from","to",
    /// "settling_time_s","overshoot_pct","steady_state_error"}], "saturated_s", "failsafes", ...}.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: &ReviewCmd) -> anyhow::Result<ExitCode> {
    let r = review_file(&cmd.file, cmd.partial)?;
    if cmd.open {
        std::process::Command::new("rerun")
            .arg(&cmd.file)
            .spawn()
            .context("starting `rerun` (install: pip install rerun-sdk==0.36.3)")?;
    }
    if cmd.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: {} recording, {:.2} s of sim_time, {} messages{}",
        r.file,
        r.application_id,
        r.duration_s,
        r.messages,
        if r.complete {
            ""
        } else {
            " (INCOMPLETE: the writer did not finish)"
        }
    );
    println!(
        "  {} entities; saturated {:.2} s; {} failsafes",
        r.entities.len(),
        r.saturated_s,
        r.failsafes.len()
    );
    if let Some(e) = r.final_eta {
        println!(
            "  final pose: x {:.4} y {:.4} z {:.4} m, roll {:.2} pitch {:.2} yaw {:.2} deg",
            e[0],
            e[1],
            e[2],
            e[3].to_degrees(),
            e[4].to_degrees(),
            e[5].to_degrees()
        );
    }
    if !r.steps.is_empty() {
        println!(
            "  {:>9}  {:<6} {:>9} {:>9} {:>13} {:>11} {:>12}",
            "t (s)", "DoF", "from", "to", "settling", "overshoot", "ss error"
        );
        for s in &r.steps {
            println!(
                "  {:>9.2}  {:<6} {:>9.3} {:>9.3} {:>13} {:>10.2}% {:>12.1e}",
                s.t_s,
                s.dof.name(),
                s.from,
                s.to,
                s.metrics
                    .settling_time_s
                    .map_or("not settled".to_owned(), |t| format!("{t:.1} s")),
                s.metrics.overshoot_pct,
                s.metrics.steady_state_error
            );
        }
    }
    if !r.events.is_empty() {
        println!("  events:");
        for e in &r.events {
            println!("  {:>9.2}  {:<5} {}", e.t_s, e.level, e.text);
        }
    }
    Ok(ExitCode::SUCCESS)
}
