//! `tether experiment`: the thesis experiments headless (chapter 6), with tables, JSON and
//! progress bars. The experiments themselves are pure functions of `tether_autopilot`; this
//! module parses options, spreads independent runs over threads and prints results.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
pub use indicatif::ProgressBar as Bar;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector3;
use serde::Serialize;
use serde_json::json;
use tether_autopilot::experiments::{
    self, CurrentEstimate, McScenario, PathRun, Scenario, StepGoal, StepRun, THESIS_TABLE_6_3,
    ThesisEntry, mc_trial_scenario, six_steps, step_response,
};
use tether_autopilot::metrics::MeanStd;
use tether_autopilot::{AllocationMethod, ControllerKind, ControllerSpec, Derivative, LoopConfig};
use tether_plant::{Dof, Params};

use crate::args::{VehicleArgs, parse3};
use crate::parallel::{default_threads, map_indexed};
use crate::record::{RecordArgs, log_or_stop, stop_requested};
use tether_recordings::{Event, Level, Recorder};

/// Reproduce the thesis experiments (chapter 6) on the embedded simulator, deterministic and
/// fast: the plant at 1 kHz (RK4), the controller at 100 Hz, in lock-step on simulated time.
#[derive(Debug, Args)]
pub struct ExperimentCmd {
    #[command(subcommand)]
    what: Experiment,
}

#[derive(Debug, Subcommand)]
enum Experiment {
    /// Step responses (1 m or 0.5 rad from η0 = [0 0 10 0 0 0], one DoF at a time) with settling
    /// time, overshoot and steady-state error beside the thesis's Table 6.3.
    Step(StepArgs),
    /// Follow the thesis path (6.13) (0,0,10) → (5,0,10) → (5,5,10) → (0,5,10); cross-track error.
    Path(PathArgs),
    /// Monte Carlo robustness (§6.3): mean and standard deviation of the step metrics per DoF.
    Montecarlo(McArgs),
    /// Current sweep (§6.3.2): raise the current [c c c] until some DoF no longer settles.
    Sweep(SweepArgs),
    /// Both controllers side by side: a Markdown report with tables and SVG plots.
    Compare(crate::report::CompareArgs),
}

/// Derivative forms on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DerivativeArg {
    /// K_D acting on ė_b from the measured velocity (no kick).
    Velocity,
    /// K_D acting on the filtered difference of e_b (Simulink-style, derivative kick).
    Filtered,
}

/// How the controller is built and the loop is run.
#[derive(Debug, Clone, Args)]
pub struct ControlArgs {
    /// Controller: `linear` (thesis 6.1–6.3, Table 6.1 gains) or `model-based` (6.4–6.11,
    /// Table 6.2 gains).
    #[arg(long, default_value = "model-based")]
    pub controller: ControllerKind,
    /// Bandwidth λ of the model-based PID, 1/s.
    #[arg(long, default_value_t = tether_autopilot::controller::DEFAULT_LAMBDA)]
    pub lambda: f64,
    /// How K_D·de_b/dt is formed.
    #[arg(long, value_enum, default_value_t = DerivativeArg::Velocity)]
    pub derivative: DerivativeArg,
    /// Filter coefficient N (1/s) of `--derivative filtered`.
    #[arg(long, default_value_t = 100.0)]
    pub derivative_n: f64,
    /// Controller rate, Hz (divides the plant rate).
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,
    /// Control allocation: `pinv` (thesis 4.65, clip each thruster), `scaled`
    /// (direction-preserving) or `redistributed` (null-space redistribution).
    #[arg(long, default_value = "pinv")]
    pub allocation: AllocationMethod,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
    /// Vehicle file of the controller's own model (model-based PID). Default: the plant's.
    #[arg(long, value_name = "FILE")]
    pub model_vehicle: Option<PathBuf>,
    /// Worker threads for independent runs (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// What [`ControlArgs`] resolves to.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The plant's vehicle.
    pub plant: Params,
    /// The controller.
    pub spec: ControllerSpec,
    /// Rates and allocation.
    pub cfg: LoopConfig,
    /// Worker threads.
    pub threads: usize,
}

impl ControlArgs {
    /// Loads vehicles and validates the options.
    pub fn setup(&self) -> anyhow::Result<Setup> {
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            bail!("--lambda {}: expected a number > 0 (1/s)", self.lambda);
        }
        if !(self.derivative_n.is_finite() && self.derivative_n > 0.0) {
            bail!(
                "--derivative-n {}: expected a number > 0 (1/s)",
                self.derivative_n
            );
        }
        let plant = self.vehicle.load()?;
        let model = match &self.model_vehicle {
            Some(p) => {
                tether_plant::vehicle::load_vehicle_file(p).context("loading --model-vehicle")?
            }
            None => plant.clone(),
        };
        let mut spec = ControllerSpec::thesis(self.controller);
        spec.model = model;
        spec.lambda = self.lambda;
        spec.derivative = match self.derivative {
            DerivativeArg::Velocity => Derivative::Velocity,
            DerivativeArg::Filtered => Derivative::FilteredError {
                n: self.derivative_n,
            },
        };
        let cfg = LoopConfig {
            controller_rate_hz: self.rate_hz,
            allocation: self.allocation,
            ..LoopConfig::default()
        };
        cfg.substeps().context("--rate-hz")?;
        let threads = match self.threads {
            Some(0) => bail!("--threads 0: expected at least 1"),
            Some(n) => n,
            None => default_threads(),
        };
        Ok(Setup {
            plant,
            spec,
            cfg,
            threads,
        })
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal or for `--json`).
pub fn progress(len: u64, what: &str, json: bool) -> ProgressBar {
    if json {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} {bar:36} {pos}/{len} ({elapsed}, ETA {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(what.to_owned());
    bar
}

#[derive(Debug, Args)]
struct StepArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// DoF to step, or `all`.
    #[arg(long, default_value = "all")]
    dof: String,
    /// Simulated seconds per step response.
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// Step size override (m or rad). Default: 1 m for translations, 0.5 rad for rotations.
    #[arg(long, allow_negative_numbers = true)]
    size: Option<f64>,
    /// Constant NED current, m/s (the model-based PID is told it).
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    current: [f64; 3],
    /// Include the sampled responses (`times_s`, `values`) in the JSON.
    #[arg(long)]
    trace: bool,
    #[command(flatten)]
    record: RecordArgs,
    /// Print JSON: {"controller":..,"dofs":{"surge":{"settling_time_s":..,"overshoot_pct":..,
    /// "steady_state_error":..},...}}.
    #[arg(long)]
    json: bool,
}

/// Gap between consecutive step runs in one recording, s (so each goal step has its own window).
pub const RUN_GAP_S: f64 = 1.0;

/// Runs the step responses one after the other into `recorder`: run k is shifted to start at
/// k·(seconds + 1 s) on `sim_time`, so `tether review` finds one goal step per run. Stops early on
/// Ctrl-C (the metrics then cover the samples so far). Returns the runs and whether it stopped.
pub fn run_steps_recorded(
    s: &Setup,
    scenario: &Scenario,
    dofs: &[Dof],
    size: Option<f64>,
    seconds: f64,
    recorder: &mut Recorder,
    bar: &ProgressBar,
) -> anyhow::Result<(Vec<StepRun>, bool)> {
    let curve = *s.plant.thrust_curve();
    let ticks_per_run = (seconds * s.cfg.controller_rate_hz).round() as u64 + 1;
    let mut runs = Vec::new();
    let mut stopped = false;
    let mut failure: Option<tether_recordings::RecordingError> = None;
    for (k, d) in dofs.iter().enumerate() {
        let mut goal = StepGoal::thesis(*d, seconds);
        if let Some(sz) = size {
            goal.size = sz;
        }
        let t_off = k as f64 * (seconds + RUN_GAP_S);
        let tick_off = k as u64 * (ticks_per_run + (RUN_GAP_S * s.cfg.controller_rate_hz) as u64);
        let unit = if d.is_rotation() { "rad" } else { "m" };
        recorder.log_event(&Event {
            tick: tick_off,
            t_s: t_off,
            level: Level::Info,
            text: format!(
                "run {}/{}: {} PID steps {} by {} {unit}",
                k + 1,
                dofs.len(),
                s.spec.kind,
                d.name(),
                goal.size
            ),
        })?;
        let mut saturated_before = 0u8;
        let run = experiments::step_response_observed(
            &s.spec,
            &s.cfg,
            scenario,
            &goal,
            true,
            &mut |v| {
                let f = crate::record::frame_of(v, &curve, t_off, tick_off);
                let mut res = recorder.log_frame(&f);
                if res.is_ok() && (f.saturated > 0) != (saturated_before > 0) {
                    let (level, text) = if f.saturated > 0 {
                        (
                            Level::Warn,
                            format!("saturation: {} thrusters at their limit", f.saturated),
                        )
                    } else {
                        (Level::Info, "saturation cleared".to_owned())
                    };
                    res = recorder.log_event(&Event {
                        tick: f.tick,
                        t_s: f.t_s,
                        level,
                        text,
                    });
                }
                saturated_before = f.saturated;
                log_or_stop(res, &mut failure)
            },
        )?;
        if let Some(e) = failure.take() {
            return Err(e.into());
        }
        let end_t = t_off + run.times_s.last().copied().unwrap_or(seconds).min(seconds);
        let (level, text) = match run.metrics.settling_time_s {
            Some(ts) => (
                Level::Info,
                format!(
                    "{} settled after {ts:.2} s, overshoot {:.2} %",
                    d.name(),
                    run.metrics.overshoot_pct
                ),
            ),
            None => (
                Level::Warn,
                format!("{} did not settle within ±2 %", d.name()),
            ),
        };
        recorder.log_event(&Event {
            tick: tick_off,
            t_s: end_t,
            level,
            text,
        })?;
        bar.inc(1);
        runs.push(run);
        if stop_requested() {
            stopped = true;
            recorder.log_event(&Event {
                tick: tick_off,
                t_s: end_t,
                level: Level::Warn,
                text: "stopped by signal (SIGINT/SIGTERM): recording closed cleanly".to_owned(),
            })?;
            break;
        }
    }
    Ok((runs, stopped))
}

/// `all` or a comma-separated list of DoF names (`--dof`).
pub fn parse_dofs(text: &str) -> anyhow::Result<Vec<Dof>> {
    if text == "all" {
        return Ok(Dof::ALL.to_vec());
    }
    text.split(',')
        .map(|s| {
            s.trim()
                .parse::<Dof>()
                .map_err(|e| anyhow::anyhow!("--dof: {e}"))
        })
        .collect()
}

fn check_seconds(flag: &str, v: f64) -> anyhow::Result<()> {
    if v.is_finite() && v > 0.0 && v <= 24.0 * 3600.0 {
        Ok(())
    } else {
        bail!("{flag} {v}: expected a number of seconds in (0, 86400]")
    }
}

/// JSON of one step run's metrics.
pub fn metrics_json(r: &StepRun) -> serde_json::Value {
    json!({
        "settling_time_s": r.metrics.settling_time_s,
        "overshoot_pct": r.metrics.overshoot_pct,
        "steady_state_error": r.metrics.steady_state_error,
        "settled": r.metrics.settled(),
        "step_size": r.size,
        "saturated_s": r.saturated_s,
        "final_eta": r.final_eta,
    })
}

/// Table 6.3 entry of a controller and DoF.
pub fn thesis_entry(kind: ControllerKind, dof: Dof) -> ThesisEntry {
    THESIS_TABLE_6_3
        .iter()
        .find(|r| r.0 == dof)
        .map_or((f64::NAN, None), |r| match kind {
            ControllerKind::Linear => r.1,
            ControllerKind::ModelBased => r.2,
        })
}

/// `12.3 s`, or `not settled`.
pub fn fmt_opt_s(v: Option<f64>) -> String {
    v.map_or("not settled".to_owned(), |s| format!("{s:.1} s"))
}

/// Runs the given DoFs' step responses in parallel.
pub fn run_steps(
    s: &Setup,
    scenario: &Scenario,
    dofs: &[Dof],
    size: Option<f64>,
    seconds: f64,
    trace: bool,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<StepRun>> {
    Ok(map_indexed(
        dofs.len(),
        s.threads,
        |i| {
            let mut goal = StepGoal::thesis(dofs[i], seconds);
            if let Some(sz) = size {
                goal.size = sz;
            }
            step_response(&s.spec, &s.cfg, scenario, &goal, trace)
        },
        || bar.inc(1),
    )?)
}

fn step(a: &StepArgs) -> anyhow::Result<ExitCode> {
    check_seconds("--seconds", a.seconds)?;
    if let Some(sz) = a.size
        && !(sz.is_finite() && sz != 0.0)
    {
        bail!("--size {sz}: expected a non-zero number (m or rad)");
    }
    let s = a.control.setup()?;
    let dofs = parse_dofs(&a.dof)?;
    let scenario = Scenario::in_current(s.plant.clone(), Vector3::from(a.current));
    let bar = progress(dofs.len() as u64, "steps", a.json);
    let t0 = Instant::now();
    let vehicle_name = a
        .control
        .vehicle
        .vehicle
        .as_ref()
        .map_or_else(|| "BlueROV2 Heavy".to_owned(), |p| p.display().to_string());
    let mut stopped = false;
    let runs = match a
        .record
        .start(&format!("step {} ({vehicle_name})", s.spec.kind), &s.plant)?
    {
        None => run_steps(&s, &scenario, &dofs, a.size, a.seconds, a.trace, &bar)?,
        Some(mut rec) => {
            // With a recording, trace so the recorded samples and the printed metrics agree.
            let (runs, st) =
                run_steps_recorded(&s, &scenario, &dofs, a.size, a.seconds, &mut rec, &bar)?;
            stopped = st;
            rec.finish().context("closing the recording")?;
            runs
        }
    };
    bar.finish_and_clear();
    let kind = s.spec.kind;
    if a.json {
        let mut map = serde_json::Map::new();
        for r in &runs {
            let mut v = metrics_json(r);
            if let Some(d) = dofs.iter().find(|d| d.name() == r.dof) {
                let (ts, os) = thesis_entry(kind, *d);
                v["thesis_settling_time_s"] = json!(ts);
                v["thesis_overshoot_pct"] = json!(os.unwrap_or(0.0));
            }
            if a.trace {
                v["times_s"] = json!(r.times_s);
                v["values"] = json!(r.values);
            }
            map.insert(r.dof.clone(), v);
        }
        let doc = json!({
            "controller": kind.name(),
            "lambda": s.spec.lambda,
            "rate_hz": s.cfg.controller_rate_hz,
            "allocation": s.cfg.allocation.name(),
            "seconds": a.seconds,
            "current_ned_m_s": a.current,
            "wall_seconds": t0.elapsed().as_secs_f64(),
            "stopped_by_signal": stopped,
            "recording": a.record.rrd.as_ref().map(|p| p.display().to_string()),
            "dofs": map,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} step responses ({} s each, {} Hz controller, {} allocation{}), thesis Table 6.3 beside:",
            kind,
            a.seconds,
            s.cfg.controller_rate_hz,
            s.cfg.allocation,
            if kind == ControllerKind::ModelBased {
                format!(", λ = {}", s.spec.lambda)
            } else {
                String::new()
            }
        );
        println!(
            "  {:<6} {:>8} {:>13} {:>11} {:>12} | {:>9} {:>9}",
            "DoF", "step", "settling", "overshoot", "ss error", "thesis ts", "thesis os"
        );
        for (r, d) in runs.iter().zip(&dofs) {
            let (ts, os) = thesis_entry(kind, *d);
            let unit = if d.is_rotation() { "rad" } else { "m" };
            println!(
                "  {:<6} {:>4} {:<3} {:>13} {:>10.2}% {:>8.1e} {:<3} | {:>7.1} s {:>9}",
                d.name(),
                r.size,
                unit,
                fmt_opt_s(r.metrics.settling_time_s),
                r.metrics.overshoot_pct,
                r.metrics.steady_state_error,
                unit,
                ts,
                os.map_or("--".to_owned(), |o| format!("{o:.2}%"))
            );
        }
    }
    if stopped {
        eprintln!("stopped by signal; the recording is complete up to here");
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, Args)]
struct PathArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Constant NED current, m/s (the thesis uses 0.1,0.1,0 in Fig. 6.7/6.10).
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    current: [f64; 3],
    /// Speed of the reference along the path, m/s.
    #[arg(long, default_value_t = 0.2)]
    speed: f64,
    /// Seconds to hold the last waypoint after the reference arrives.
    #[arg(long, default_value_t = 60.0)]
    settle_s: f64,
    /// Include the (t, x, y, z) trace at 10 Hz in the JSON.
    #[arg(long)]
    trace: bool,
    #[command(flatten)]
    record: RecordArgs,
    /// Print JSON: {"rms_cross_track_m","max_cross_track_m","final_error_m",...}.
    #[arg(long)]
    json: bool,
}

/// Runs the path experiment.
pub fn run_path(
    s: &Setup,
    current: [f64; 3],
    speed: f64,
    settle_s: f64,
) -> anyhow::Result<PathRun> {
    let scenario = Scenario::in_current(s.plant.clone(), Vector3::from(current));
    Ok(experiments::path_following(
        &s.spec, &s.cfg, &scenario, speed, settle_s,
    )?)
}

fn path(a: &PathArgs) -> anyhow::Result<ExitCode> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 2.0) {
        bail!("--speed {}: expected a speed in (0, 2] m/s", a.speed);
    }
    if !(a.settle_s.is_finite() && a.settle_s >= 0.0) {
        bail!("--settle-s {}: expected a number >= 0", a.settle_s);
    }
    let s = a.control.setup()?;
    let bar = progress(1, "path", a.json);
    let r = match a.record.start(&format!("path {}", s.spec.kind), &s.plant)? {
        None => run_path(&s, a.current, a.speed, a.settle_s)?,
        Some(mut rec) => {
            let scenario = Scenario::in_current(s.plant.clone(), Vector3::from(a.current));
            let curve = *s.plant.thrust_curve();
            let mut failure = None;
            let r = experiments::path_following_observed(
                &s.spec,
                &s.cfg,
                &scenario,
                a.speed,
                a.settle_s,
                &mut |v| {
                    log_or_stop(
                        rec.log_frame(&crate::record::frame_of(v, &curve, 0.0, 0)),
                        &mut failure,
                    )
                },
            )?;
            if let Some(e) = failure {
                return Err(e.into());
            }
            rec.finish().context("closing the recording")?;
            r
        }
    };
    bar.finish_and_clear();
    if a.json {
        let mut doc = json!({
            "controller": s.spec.kind.name(),
            "current_ned_m_s": a.current,
            "speed_m_s": a.speed,
            "rms_cross_track_m": r.rms_cross_track_m,
            "max_cross_track_m": r.max_cross_track_m,
            "final_error_m": r.final_error_m,
            "reference_arrival_s": r.reference_arrival_s,
            "seconds": r.seconds,
            "saturated_s": r.saturated_s,
        });
        if a.trace {
            doc["trace"] = json!(r.trace);
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} on the thesis path at {} m/s, current {:?} m/s: cross-track RMS {:.3} m, max {:.3} m; \
             {:.3} m from the last waypoint after {:.0} s",
            s.spec.kind,
            a.speed,
            a.current,
            r.rms_cross_track_m,
            r.max_cross_track_m,
            r.final_error_m,
            r.seconds
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScenarioArg {
    Uncertainty,
    Current,
    Both,
}

impl From<ScenarioArg> for McScenario {
    fn from(s: ScenarioArg) -> Self {
        match s {
            ScenarioArg::Uncertainty => McScenario::Uncertainty,
            ScenarioArg::Current => McScenario::Current,
            ScenarioArg::Both => McScenario::Both,
        }
    }
}

/// Current estimate on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EstimateArg {
    /// The actual current of the trial.
    True,
    /// The nominal current only.
    Nominal,
}

impl From<EstimateArg> for CurrentEstimate {
    fn from(e: EstimateArg) -> Self {
        match e {
            EstimateArg::True => CurrentEstimate::True,
            EstimateArg::Nominal => CurrentEstimate::Nominal,
        }
    }
}

#[derive(Debug, Args)]
struct McArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// `uncertainty` (±10 % hydrodynamics, §6.3.1), `current` (0.25 m/s ± 10 % in x, y, z,
    /// §6.3.2) or `both` (§6.3.3).
    #[arg(long, value_enum)]
    scenario: ScenarioArg,
    /// Number of trials (the thesis uses 100).
    #[arg(long, default_value_t = 100)]
    trials: usize,
    /// Seed: the same seed gives the same statistics, whatever --threads.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated seconds per step response.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// What the model-based PID is told of the current: the trial's `true` current (the thesis
    /// feeds the disturbance in) or only the `nominal` 0.25 m/s.
    #[arg(long, value_enum, default_value_t = EstimateArg::True)]
    estimate: EstimateArg,
    /// Print JSON: {"dofs":{"surge":{"settling_time_s":{"mean","std","n"},"overshoot_pct":{..},
    /// "steady_state_error":{..},"unsettled":k},...},...}.
    #[arg(long)]
    json: bool,
}

/// Statistics of one DoF over Monte Carlo trials.
#[derive(Debug, Clone, Serialize)]
pub struct DofStats {
    /// Settling time over the trials that settled.
    pub settling_time_s: MeanStd,
    /// Overshoot, %.
    pub overshoot_pct: MeanStd,
    /// Steady-state error.
    pub steady_state_error: MeanStd,
    /// Trials that did not settle.
    pub unsettled: usize,
    /// Per-trial settling times (NaN: did not settle), for box plots.
    #[serde(skip)]
    pub settling_samples: Vec<f64>,
}

/// Result of a Monte Carlo run.
#[derive(Debug, Clone, Serialize)]
pub struct McResult {
    /// Controller name.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Trials.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Simulated seconds per response.
    pub seconds: f64,
    /// Per DoF, in order.
    pub dofs: Vec<(String, DofStats)>,
}

/// Runs `trials` Monte Carlo trials (six step responses each) on `s.threads` threads.
pub fn run_montecarlo(
    s: &Setup,
    scenario: McScenario,
    estimate: CurrentEstimate,
    trials: usize,
    seed: u64,
    seconds: f64,
    bar: &ProgressBar,
) -> anyhow::Result<McResult> {
    let per_trial = map_indexed(
        trials,
        s.threads,
        |i| {
            let sc = mc_trial_scenario(&s.plant, scenario, estimate, seed, i as u64);
            six_steps(&s.spec, &s.cfg, &sc, seconds, false)
        },
        || bar.inc(1),
    )?;
    let dofs = Dof::ALL
        .iter()
        .map(|d| {
            let i = d.index();
            let settling: Vec<f64> = per_trial
                .iter()
                .map(|t| t[i].metrics.settling_time_s.unwrap_or(f64::NAN))
                .collect();
            let settled: Vec<f64> = settling.iter().copied().filter(|x| x.is_finite()).collect();
            let os: Vec<f64> = per_trial
                .iter()
                .map(|t| t[i].metrics.overshoot_pct)
                .collect();
            let sse: Vec<f64> = per_trial
                .iter()
                .map(|t| t[i].metrics.steady_state_error)
                .collect();
            (
                d.name().to_owned(),
                DofStats {
                    settling_time_s: MeanStd::of(&settled),
                    overshoot_pct: MeanStd::of(&os),
                    steady_state_error: MeanStd::of(&sse),
                    unsettled: trials - settled.len(),
                    settling_samples: settling,
                },
            )
        })
        .collect();
    Ok(McResult {
        controller: s.spec.kind.name().to_owned(),
        scenario: scenario.name().to_owned(),
        trials,
        seed,
        seconds,
        dofs,
    })
}

/// JSON of a Monte Carlo result (`dofs` as an object keyed by DoF name).
pub fn mc_json(r: &McResult, wall_seconds: f64) -> serde_json::Value {
    let mut dofs = serde_json::Map::new();
    for (name, st) in &r.dofs {
        dofs.insert(name.clone(), json!(st));
    }
    json!({
        "controller": r.controller,
        "scenario": r.scenario,
        "trials": r.trials,
        "seed": r.seed,
        "seconds": r.seconds,
        "wall_seconds": wall_seconds,
        "dofs": dofs,
    })
}

/// Human table of a Monte Carlo result.
pub fn print_mc(r: &McResult) {
    println!(
        "{} Monte Carlo, scenario {}, {} trials (seed {}), {} s per response:",
        r.controller, r.scenario, r.trials, r.seed, r.seconds
    );
    println!(
        "  {:<6} {:>20} {:>20} {:>22} {:>10}",
        "DoF", "settling (s)", "overshoot (%)", "ss error", "unsettled"
    );
    for (name, st) in &r.dofs {
        let settling = if st.settling_time_s.n == 0 {
            format!("{:>20}", "none settled")
        } else {
            format!(
                "{:>10.2} ± {:<7.2}",
                st.settling_time_s.mean, st.settling_time_s.std
            )
        };
        println!(
            "  {:<6} {settling} {:>10.2} ± {:<7.2} {:>10.2e} ± {:<9.1e} {:>10}",
            name,
            st.overshoot_pct.mean,
            st.overshoot_pct.std,
            st.steady_state_error.mean,
            st.steady_state_error.std,
            st.unsettled
        );
    }
}

fn montecarlo(a: &McArgs) -> anyhow::Result<ExitCode> {
    check_seconds("--seconds", a.seconds)?;
    if a.trials == 0 || a.trials > 100_000 {
        bail!("--trials {}: expected 1..=100000", a.trials);
    }
    let s = a.control.setup()?;
    let bar = progress(a.trials as u64, "trials", a.json);
    let t0 = Instant::now();
    let r = run_montecarlo(
        &s,
        a.scenario.into(),
        a.estimate.into(),
        a.trials,
        a.seed,
        a.seconds,
        &bar,
    )?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&mc_json(&r, wall))?);
    } else {
        print_mc(&r);
        println!("  ({wall:.1} s wall on {} threads)", s.threads);
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, Args)]
struct SweepArgs {
    #[command(flatten)]
    control: ControlArgs,
    /// Current increment, m/s (levels c = step, 2·step, … in x, y and z).
    #[arg(long, default_value_t = 0.1)]
    step: f64,
    /// Simulated seconds per step response.
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// Give up above this current, m/s.
    #[arg(long, default_value_t = 3.0)]
    max: f64,
    /// Add the thesis's ±10 % noise to each level's current, seeded (default: exact levels).
    #[arg(long)]
    seed: Option<u64>,
    /// Print JSON: {"limit_m_s": .., "levels": [{"current_m_s", "settled", "dofs": {..}}, ..]}.
    #[arg(long)]
    json: bool,
}

/// One level of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepLevel {
    /// Current per axis, m/s.
    pub current_m_s: f64,
    /// Every DoF settled.
    pub settled: bool,
    /// The six runs.
    pub runs: Vec<StepRun>,
}

/// Runs the sweep; returns the levels run (the last one failed unless `max` was reached) and
/// the limit: the last level at which every DoF settled (0 if the first failed).
pub fn run_sweep(
    s: &Setup,
    step_m_s: f64,
    seconds: f64,
    max_m_s: f64,
    seed: Option<u64>,
    bar: &ProgressBar,
) -> anyhow::Result<(f64, Vec<SweepLevel>)> {
    let mut levels = Vec::new();
    let mut limit = 0.0;
    let mut k = 1u64;
    loop {
        let c = (k as f64 * step_m_s * 1e9).round() / 1e9;
        if c > max_m_s + 1e-12 {
            break;
        }
        let nominal = Vector3::repeat(c);
        let env = match seed {
            Some(sd) => tether_plant::Environment::with_noisy_current(
                nominal,
                0.1,
                experiments::trial_seed(sd, k),
            ),
            None => tether_plant::Environment::with_current(nominal),
        };
        let scenario = Scenario {
            plant: s.plant.clone(),
            env,
            current_estimate_ned_m_s: nominal,
        };
        bar.set_message(format!("{c:.2} m/s"));
        let runs = run_steps(s, &scenario, &Dof::ALL, None, seconds, false, bar)?;
        let settled = runs.iter().all(|r| r.metrics.settled());
        levels.push(SweepLevel {
            current_m_s: c,
            settled,
            runs,
        });
        if !settled {
            break;
        }
        limit = c;
        k += 1;
    }
    Ok((limit, levels))
}

fn sweep(a: &SweepArgs) -> anyhow::Result<ExitCode> {
    check_seconds("--seconds", a.seconds)?;
    if !(a.step.is_finite() && a.step > 0.0 && a.step <= a.max) {
        bail!("--step {}: expected a number in (0, --max]", a.step);
    }
    let s = a.control.setup()?;
    let levels_max = (a.max / a.step).floor() as u64;
    let bar = progress(levels_max * 6, "sweep", a.json);
    let t0 = Instant::now();
    let (limit, levels) = run_sweep(&s, a.step, a.seconds, a.max, a.seed, &bar)?;
    bar.finish_and_clear();
    if a.json {
        let lv: Vec<_> = levels
            .iter()
            .map(|l| {
                let mut dofs = serde_json::Map::new();
                for r in &l.runs {
                    dofs.insert(r.dof.clone(), metrics_json(r));
                }
                json!({"current_m_s": l.current_m_s, "settled": l.settled, "dofs": dofs})
            })
            .collect();
        let doc = json!({
            "controller": s.spec.kind.name(),
            "limit_m_s": limit,
            "step_m_s": a.step,
            "seconds": a.seconds,
            "wall_seconds": t0.elapsed().as_secs_f64(),
            "levels": lv,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} current sweep ([c c c] m/s, {} s per response):",
            s.spec.kind, a.seconds
        );
        println!(
            "  {:>6}  {:>8}  {:>16}  {:>14}  unsettled DoFs",
            "c", "settled", "max settling (s)", "saturated (s)"
        );
        for l in &levels {
            let max_ts = l
                .runs
                .iter()
                .filter_map(|r| r.metrics.settling_time_s)
                .fold(0.0, f64::max);
            let sat = l.runs.iter().map(|r| r.saturated_s).fold(0.0, f64::max);
            let bad: Vec<&str> = l
                .runs
                .iter()
                .filter(|r| !r.metrics.settled())
                .map(|r| r.dof.as_str())
                .collect();
            println!(
                "  {:>6.2}  {:>8}  {:>16.1}  {:>14.1}  {}",
                l.current_m_s,
                if l.settled { "yes" } else { "no" },
                max_ts,
                sat,
                bad.join(", ")
            );
        }
        println!("  limit: {limit:.2} m/s (thesis: 0.4 m/s linear, 1.1 m/s model-based)");
    }
    Ok(ExitCode::SUCCESS)
}

/// Entry point of `tether experiment`.
pub fn run(cmd: &ExperimentCmd) -> anyhow::Result<ExitCode> {
    match &cmd.what {
        Experiment::Step(a) => step(a),
        Experiment::Path(a) => path(a),
        Experiment::Montecarlo(a) => montecarlo(a),
        Experiment::Sweep(a) => sweep(a),
        Experiment::Compare(a) => crate::report::compare(a),
    }
}
