//! `tether bench`: performance measurements on this machine.

use std::hint::black_box;
use std::time::Instant;

use clap::{Args, Subcommand};
use nalgebra::{Vector3, Vector6};
use serde_json::json;
use tether_plant::{Actuation, Environment, State, Vector8, step};

use crate::args::VehicleArgs;

/// Measure performance on one core of this machine.
#[derive(Debug, Args)]
pub struct BenchCmd {
    #[command(subcommand)]
    target: BenchTarget,
}

#[derive(Debug, Subcommand)]
enum BenchTarget {
    /// RK4 plant steps per second on one core (median of several runs), tumbling in a current.
    Plant(PlantBench),
}

#[derive(Debug, Args)]
struct PlantBench {
    #[command(flatten)]
    vehicle: VehicleArgs,
    /// Steps per run.
    #[arg(long, default_value_t = 1_000_000)]
    steps: u64,
    /// Number of runs; the median is reported.
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Print JSON: {"plant_steps_per_s", "ns_per_step", "runs_steps_per_s": [..], ...}.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: &BenchCmd) -> anyhow::Result<()> {
    match &cmd.target {
        BenchTarget::Plant(b) => plant(b),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn plant(b: &PlantBench) -> anyhow::Result<()> {
    anyhow::ensure!(b.steps > 0 && b.runs > 0, "--steps and --runs must be > 0");
    let params = b.vehicle.load()?;
    let env = Environment::with_current(Vector3::new(0.2, -0.1, 0.05));
    // Thrusters at mixed commands: the vehicle accelerates, rotates about all axes and keeps
    // every term of the model busy (no zero fast paths).
    let u = Vector8::from([0.6, -0.3, 0.2, -0.5, 0.4, 0.1, -0.2, 0.3]);
    let actuation = Actuation::Thrusters(u);
    let start = State::from_eta(
        &Vector6::new(0.0, 0.0, 10.0, 0.1, -0.2, 0.3),
        &Vector6::new(0.3, 0.1, -0.05, 0.2, -0.1, 0.3),
    );
    let dt_s = 0.001;
    let mut rates = Vec::with_capacity(b.runs);
    for _ in 0..b.runs {
        let mut s = start;
        let t0 = Instant::now();
        for _ in 0..b.steps {
            s = step(black_box(&s), black_box(&actuation), &params, &env, dt_s)?;
        }
        let elapsed = t0.elapsed().as_secs_f64();
        black_box(s);
        rates.push(b.steps as f64 / elapsed);
    }
    let runs = rates.clone();
    let med = median(&mut rates);
    if b.json {
        let doc = json!({
            "plant_steps_per_s": med,
            "ns_per_step": 1e9 / med,
            "steps_per_run": b.steps,
            "runs_steps_per_s": runs,
            "dt_s": dt_s,
            "realtime_factor_at_1khz": med * dt_s,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "plant: {:.3} M RK4 steps/s on one core ({:.0} ns/step; median of {} runs of {} steps)",
            med / 1e6,
            1e9 / med,
            b.runs,
            b.steps
        );
        println!(
            "       = {:.0}x real time at the 1 kHz plant rate",
            med * dt_s
        );
    }
    Ok(())
}
