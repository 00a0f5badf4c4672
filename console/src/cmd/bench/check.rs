//! `tether bench`'s options, checked before any run.

use tether_transport::CancelToken;

use super::BenchTarget;

/// The most `--runs` of a bench (the median of a hundred is steady).
const MAX_RUNS: usize = 100;

/// The most `--steps` / `--iterations` per run (≈ 5 min of plant steps on one core).
const MAX_ITERATIONS: u64 = 1_000_000_000;

/// `flag`'s count in `1..=max`.
fn check_count<T: PartialOrd + From<u8> + std::fmt::Display + Copy>(
    flag: &str,
    v: T,
    max: T,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        v >= T::from(1u8) && v <= max,
        "{flag} {v}: expected 1..={max}"
    );
    Ok(())
}

/// Every bench's options, before any runs.
pub(super) fn check(target: &BenchTarget, cancel: &CancelToken) -> anyhow::Result<()> {
    use crate::cmd::experiment::{check_seconds, check_trials};
    match target {
        BenchTarget::Plant(b) => {
            check_count("--steps", b.steps, MAX_ITERATIONS)?;
            check_count("--runs", b.runs, MAX_RUNS)?;
            let params = b.vehicle.load()?;
            b.tether.spec_from(&params, &super::plant_start())?;
        }
        BenchTarget::Controller(b) => {
            check_count("--iterations", b.iterations, MAX_ITERATIONS)?;
            check_count("--runs", b.runs, MAX_RUNS)?;
        }
        BenchTarget::Recording(b) => {
            check_seconds("--seconds", b.seconds)?;
            check_count("--events", b.events, 10_000_000)?;
        }
        BenchTarget::Link(b) => check_count("--exchanges", b.exchanges, 1_000_000)?,
        BenchTarget::Montecarlo(b) => {
            check_trials(b.trials)?;
            check_count("--runs", b.runs, MAX_RUNS)?;
            check_seconds("--seconds", b.seconds)?;
            b.control.setup(cancel)?;
        }
        BenchTarget::Video(b) => {
            anyhow::ensure!(
                (1..=10_000).contains(&b.frames),
                "--frames {}: expected 1..=10000 pictures",
                b.frames
            );
        }
        BenchTarget::Pilot(b) => {
            if !(b.seconds.is_finite() && (2.0..=3600.0).contains(&b.seconds)) {
                anyhow::bail!("--seconds {}: expected 2..3600", b.seconds);
            }
            let max = super::pilot::MAX_LOAD;
            anyhow::ensure!(
                b.load <= max,
                "--load {}: expected 0..={max} CPU hogs",
                b.load
            );
            b.camera_spec()?;
            anyhow::ensure!(
                !b.camera || b.rrd.is_some() || b.rerun.is_some(),
                "--camera: the simulated camera is recorded; give --rrd FILE or --rerun"
            );
        }
    }
    Ok(())
}
