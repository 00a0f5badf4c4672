//! The thesis experiments (§6.2–6.3) as pure, single-threaded functions: step responses, path
//! following, Monte Carlo trials and current-sweep levels. Parallelism lives in the console.

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use tether_plant::{Dof, Environment, Params, SimError, State};

use crate::closed_loop::{ClosedLoop, LoopConfig, LoopError};
use crate::controller::ControllerSpec;
use crate::metrics::{SETTLING_BAND, StepMetrics, step_metrics};
use crate::reference::{HoldMask, PathReference, Reference, thesis_path};

/// Initial pose of all thesis simulations (6.12).
pub fn thesis_eta0() -> Vector6<f64> {
    Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
}

/// Step size of the thesis experiments: 1 m in translation, 0.5 rad in rotation.
pub fn thesis_step_size(dof: Dof) -> f64 {
    if dof.is_rotation() { 0.5 } else { 1.0 }
}

/// One Table 6.3 cell: settling time (s) and overshoot (%), `None` where the thesis prints "--".
pub type ThesisEntry = (f64, Option<f64>);

/// Thesis Table 6.3: (DoF, linear PID, model-based PID).
pub const THESIS_TABLE_6_3: [(Dof, ThesisEntry, ThesisEntry); 6] = [
    (Dof::Surge, (36.0, Some(28.69)), (21.0, Some(5.49))),
    (Dof::Sway, (41.0, Some(30.68)), (22.0, Some(5.33))),
    (Dof::Heave, (49.0, None), (23.0, Some(6.68))),
    (Dof::Roll, (52.0, None), (5.2, Some(1.32))),
    (Dof::Pitch, (52.0, None), (5.2, Some(1.32))),
    (Dof::Yaw, (16.0, Some(6.6)), (5.2, Some(2.51))),
];

/// The water and the plant a run happens in.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The plant's parameters (perturbed in Monte Carlo trials).
    pub plant: Params,
    /// The water.
    pub env: Environment,
    /// What the controller is told of the current (NED, m/s).
    pub current_estimate_ned_m_s: Vector3<f64>,
}

impl Scenario {
    /// Thesis vehicle in still water.
    pub fn nominal() -> Scenario {
        Scenario::in_current(Params::bluerov2_heavy(), Vector3::zeros())
    }

    /// `plant` in a constant current the controller knows exactly.
    pub fn in_current(plant: Params, current_ned_m_s: Vector3<f64>) -> Scenario {
        Scenario {
            plant,
            env: Environment::with_current(current_ned_m_s),
            current_estimate_ned_m_s: current_ned_m_s,
        }
    }
}

/// Why an experiment could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExperimentError {
    /// Bad loop configuration.
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The plant refused a step (non-finite values: the run diverged).
    #[error("simulation failed: {0}")]
    Sim(#[from] SimError),
}

/// One step response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRun {
    /// The DoF stepped.
    pub dof: String,
    /// Step size (m or rad).
    pub size: f64,
    /// Metrics of the stepped DoF.
    pub metrics: StepMetrics,
    /// Seconds with at least one thruster saturated.
    pub saturated_s: f64,
    /// Sample times, s (empty unless a trace was asked for).
    pub times_s: Vec<f64>,
    /// The stepped coordinate of η relative to its initial value (empty unless asked for).
    pub values: Vec<f64>,
    /// Pose η at the end of the run.
    pub final_eta: [f64; 6],
}

/// A step goal: from rest at `eta0`, move `dof` by `size` (m or rad) and watch for `seconds`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepGoal {
    /// Initial pose (at rest).
    pub eta0: Vector6<f64>,
    /// The DoF stepped; the others hold η0.
    pub dof: Dof,
    /// Step size, m or rad.
    pub size: f64,
    /// Simulated duration, s.
    pub seconds: f64,
}

impl StepGoal {
    /// The thesis step of `dof` (1 m or 0.5 rad from 6.12).
    pub fn thesis(dof: Dof, seconds: f64) -> StepGoal {
        StepGoal {
            eta0: thesis_eta0(),
            dof,
            size: thesis_step_size(dof),
            seconds,
        }
    }
}

/// What an observer of a closed-loop run sees after each sample (and once at t = 0).
#[derive(Debug, Clone, Copy)]
pub struct TickView<'a> {
    /// Controller ticks done (0 for the initial sample).
    pub tick: u64,
    /// Simulated time, s.
    pub t_s: f64,
    /// Plant state.
    pub state: &'a State,
    /// The reference in force.
    pub reference: &'a Reference,
    /// The last allocation (zero wrench before the first tick).
    pub allocation: &'a crate::Allocation,
    /// The water.
    pub env: &'a Environment,
}

/// Whether an observed run goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Stop now (e.g. Ctrl-C); the metrics cover the samples so far.
    Stop,
}

/// Runs a step goal, holding the other DoFs; records the stepped coordinate at the controller
/// rate. With `trace`, the samples are returned too.
pub fn step_response(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    goal_spec: &StepGoal,
    trace: bool,
) -> Result<StepRun, ExperimentError> {
    step_response_observed(spec, cfg, scenario, goal_spec, trace, &mut |_| {
        Flow::Continue
    })
}

/// [`step_response`] calling `observer` at t = 0 and after every controller tick (recording,
/// progress, cancellation).
pub fn step_response_observed(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    goal_spec: &StepGoal,
    trace: bool,
    observer: &mut dyn FnMut(&TickView<'_>) -> Flow,
) -> Result<StepRun, ExperimentError> {
    let StepGoal {
        eta0,
        dof,
        size,
        seconds,
    } = *goal_spec;
    let eta0 = &eta0;
    let mut goal = *eta0;
    goal[dof.index()] += size;
    let reference = Reference::hold(goal);
    let mut lp = ClosedLoop::new(
        scenario.plant.clone(),
        scenario.env,
        State::at_rest(eta0),
        spec,
        cfg,
        scenario.current_estimate_ned_m_s,
    )?;
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    let mut times = Vec::with_capacity(ticks + 1);
    let mut values = Vec::with_capacity(ticks + 1);
    times.push(0.0);
    values.push(0.0);
    let i = dof.index();
    let mut saturated_ticks = 0usize;
    let mut unwrapped = 0.0;
    fn view<'a>(
        lp: &'a ClosedLoop,
        reference: &'a Reference,
        env: &'a Environment,
    ) -> TickView<'a> {
        TickView {
            tick: lp.ticks(),
            t_s: lp.t_s(),
            state: lp.state(),
            reference,
            allocation: lp.last_allocation(),
            env,
        }
    }
    if observer(&view(&lp, &reference, &scenario.env)) == Flow::Continue {
        for _ in 0..ticks {
            if lp
                .tick(&reference, &HoldMask::ALL, &Vector6::zeros())?
                .is_saturated()
            {
                saturated_ticks += 1;
            }
            let eta = lp.state().eta();
            let v = if dof.is_rotation() {
                // Unwrap relative to the previous sample so a yaw of 0.5 rad never jumps by 2π.
                let prev: f64 = unwrapped;
                unwrapped = prev + tether_plant::kinematics::wrap_angle(eta[i] - eta0[i] - prev);
                unwrapped
            } else {
                eta[i] - eta0[i]
            };
            times.push(lp.t_s());
            values.push(v);
            if observer(&view(&lp, &reference, &scenario.env)) == Flow::Stop {
                break;
            }
        }
    }
    let metrics = step_metrics(&times, &values, 0.0, size, SETTLING_BAND);
    let (times_s, values) = if trace {
        (times, values)
    } else {
        (Vec::new(), Vec::new())
    };
    Ok(StepRun {
        dof: dof.name().to_owned(),
        size,
        metrics,
        saturated_s: saturated_ticks as f64 / cfg.controller_rate_hz,
        times_s,
        values,
        final_eta: lp.state().eta().into(),
    })
}

/// The six thesis step responses (one DoF at a time, 1 m / 0.5 rad from 6.12).
pub fn six_steps(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    seconds: f64,
    trace: bool,
) -> Result<Vec<StepRun>, ExperimentError> {
    Dof::ALL
        .iter()
        .map(|&d| step_response(spec, cfg, scenario, &StepGoal::thesis(d, seconds), trace))
        .collect()
}

/// Result of following a path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathRun {
    /// RMS distance to the polyline over the run, m.
    pub rms_cross_track_m: f64,
    /// Largest distance to the polyline, m.
    pub max_cross_track_m: f64,
    /// Distance to the last waypoint at the end, m.
    pub final_error_m: f64,
    /// Time the reference reached the last waypoint, s.
    pub reference_arrival_s: f64,
    /// Simulated time, s.
    pub seconds: f64,
    /// Seconds with a saturated thruster.
    pub saturated_s: f64,
    /// (t, x, y, z) samples at 10 Hz.
    pub trace: Vec<[f64; 4]>,
}

/// Follows the thesis path (6.13) with a reference moving at `speed_m_s`, then holds the last
/// waypoint for `settle_s`.
pub fn path_following(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    speed_m_s: f64,
    settle_s: f64,
) -> Result<PathRun, ExperimentError> {
    path_following_observed(spec, cfg, scenario, speed_m_s, settle_s, &mut |_| {
        Flow::Continue
    })
}

/// [`path_following`] calling `observer` after every controller tick.
pub fn path_following_observed(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    speed_m_s: f64,
    settle_s: f64,
    observer: &mut dyn FnMut(&TickView<'_>) -> Flow,
) -> Result<PathRun, ExperimentError> {
    let path = PathReference::new(thesis_path(), speed_m_s);
    let seconds = path.arrival_s() + settle_s;
    let mut lp = ClosedLoop::new(
        scenario.plant.clone(),
        scenario.env,
        State::at_rest(&thesis_eta0()),
        spec,
        cfg,
        scenario.current_estimate_ned_m_s,
    )?;
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    let decimate = (cfg.controller_rate_hz / 10.0).round().max(1.0) as usize;
    let (mut sum2, mut max, mut sat) = (0.0, 0.0f64, 0usize);
    let mut trace = Vec::with_capacity(ticks / decimate + 1);
    for k in 0..ticks {
        let r = path.at(lp.t_s());
        if lp
            .tick(&r, &HoldMask::ALL, &Vector6::zeros())?
            .is_saturated()
        {
            sat += 1;
        }
        let p = lp.state().position_ned_m;
        let d = path.cross_track_m(&p);
        sum2 += d * d;
        max = max.max(d);
        if k % decimate == 0 {
            trace.push([lp.t_s(), p.x, p.y, p.z]);
        }
        let view = TickView {
            tick: lp.ticks(),
            t_s: lp.t_s(),
            state: lp.state(),
            reference: &r,
            allocation: lp.last_allocation(),
            env: &scenario.env,
        };
        if observer(&view) == Flow::Stop {
            break;
        }
    }
    let last = thesis_path()[3];
    let p = lp.state().position_ned_m;
    Ok(PathRun {
        rms_cross_track_m: (sum2 / (lp.ticks().max(1)) as f64).sqrt(),
        max_cross_track_m: max,
        final_error_m: (p - last.fixed_rows::<3>(0)).norm(),
        reference_arrival_s: path.arrival_s(),
        seconds: lp.t_s(),
        saturated_s: sat as f64 / cfg.controller_rate_hz,
        trace,
    })
}

/// Monte Carlo scenarios of thesis §6.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum McScenario {
    /// §6.3.1: ±10 % on every hydrodynamic parameter of the plant (the controller keeps the
    /// nominal model).
    Uncertainty,
    /// §6.3.2: current [c+ε c+ε c+ε], c = 0.25 m/s, ε ~ U(−0.1c, 0.1c).
    Current,
    /// §6.3.3: both.
    Both,
}

impl McScenario {
    /// Command-line name.
    pub const fn name(self) -> &'static str {
        match self {
            McScenario::Uncertainty => "uncertainty",
            McScenario::Current => "current",
            McScenario::Both => "both",
        }
    }
}

/// Nominal current of the thesis Monte Carlo scenarios, m/s per axis (6.15).
pub const MC_CURRENT_M_S: f64 = 0.25;
/// Spread of the thesis Monte Carlo scenarios (±10 %).
pub const MC_SPREAD: f64 = 0.1;

/// SplitMix64 (Steele et al. 2014): decorrelates trial seeds.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of trial `trial` of a Monte Carlo run seeded with `seed`: depends on nothing else, so
/// results do not depend on how trials are spread over threads.
pub fn trial_seed(seed: u64, trial: u64) -> u64 {
    splitmix64(seed ^ splitmix64(trial))
}

/// What the model-based PID is told of the current in a Monte Carlo trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CurrentEstimate {
    /// The trial's actual current, noise included: the thesis feeds the disturbance into the
    /// controller (Fig. 6.4), so this is the default.
    True,
    /// Only the nominal 0.25 m/s: shows how the model-based PID copes with an estimate that is
    /// up to 10 % off (its tiny K_I leaves the mismatch as a steady-state error).
    Nominal,
}

/// The scenario of one Monte Carlo trial.
pub fn mc_trial_scenario(
    nominal: &Params,
    scenario: McScenario,
    estimate: CurrentEstimate,
    seed: u64,
    trial: u64,
) -> Scenario {
    let s = trial_seed(seed, trial);
    let plant = match scenario {
        McScenario::Uncertainty | McScenario::Both => nominal.with_uncertainty(MC_SPREAD, s),
        McScenario::Current => nominal.clone(),
    };
    let c = Vector3::repeat(MC_CURRENT_M_S);
    match scenario {
        McScenario::Uncertainty => Scenario::in_current(plant, Vector3::zeros()),
        McScenario::Current | McScenario::Both => {
            let env = Environment::with_noisy_current(c, MC_SPREAD, s);
            let current_estimate_ned_m_s = match estimate {
                CurrentEstimate::True => env.current_ned_m_s,
                CurrentEstimate::Nominal => c,
            };
            Scenario {
                plant,
                env,
                current_estimate_ned_m_s,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControllerKind;

    #[test]
    fn trial_seeds_are_distinct_and_stable() {
        let a: Vec<u64> = (0..100).map(|i| trial_seed(1, i)).collect();
        let mut b = a.clone();
        b.sort_unstable();
        b.dedup();
        assert_eq!(b.len(), 100);
        assert_eq!(trial_seed(1, 5), a[5]);
        assert_ne!(trial_seed(2, 5), a[5]);
    }

    #[test]
    fn yaw_step_of_the_model_based_pid_settles_near_thesis_speed() {
        let spec = ControllerSpec::thesis(ControllerKind::ModelBased);
        let r = step_response(
            &spec,
            &LoopConfig::default(),
            &Scenario::nominal(),
            &StepGoal::thesis(Dof::Yaw, 30.0),
            true,
        )
        .unwrap();
        assert!(r.metrics.settled(), "{:?}", r.metrics);
        assert_eq!(r.times_s.len(), 3001);
        assert!((r.values.last().unwrap() - 0.5).abs() < 0.01);
    }
}
