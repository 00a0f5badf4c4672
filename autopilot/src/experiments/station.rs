//! Station keeping in water the controller does not know: a Monte Carlo of random currents (any
//! direction, up to a bound), random headings and ±10 % model error, each trial a move to a goal
//! 3/1/1 m away (as `missions/robust-station-keep.toml`) judged by the worst error late in the run.

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tether_plant::{Environment, Params, State};

use super::{
    ExperimentError, Scenario, TrialMap, goal_errors, thesis_eta0, trial_seed, worst_trial,
};
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller_spec::ControllerSpec;
use crate::metrics::quantile_nearest_rank;
use crate::reference::{HoldMask, Reference};

/// What a station-keeping Monte Carlo draws and how it judges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StationSpec {
    /// Trials.
    pub trials: usize,
    /// Seed: trial i depends only on (seed, i).
    pub seed: u64,
    /// Simulated seconds per trial.
    pub seconds: f64,
    /// The window [check_from_s, seconds] in which the errors are judged.
    pub check_from_s: f64,
    /// Current speed drawn from U(0, max), direction uniform on the sphere, m/s (NED).
    pub max_current_m_s: f64,
    /// Instead: every trial in a horizontal current of exactly this speed, m/s, its direction
    /// drawn uniform on the horizon (the draws of the rest stay the same).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_current_m_s: Option<f64>,
    /// Hydrodynamic uncertainty fraction of the plant (0.1: ±10 %).
    pub uncertainty: f64,
    /// Whether the controller is told the trial's current (false: it is told 0).
    pub current_known: bool,
    /// Position tolerance, m (Euclidean distance to the goal).
    pub tolerance_m: f64,
    /// Attitude tolerance, rad (each of roll, pitch, yaw).
    pub tolerance_rad: f64,
}

impl StationSpec {
    /// The study of issue 16: 100 trials, 45 s each judged from 40 s, currents up to 0.7 m/s,
    /// ±10 % hydrodynamics, the current not told, 0.1 m and 0.05 rad.
    pub const DEFAULT: StationSpec = StationSpec {
        trials: 100,
        seed: 1,
        seconds: 45.0,
        check_from_s: 40.0,
        max_current_m_s: 0.7,
        horizontal_current_m_s: None,
        uncertainty: 0.1,
        current_known: false,
        tolerance_m: 0.1,
        tolerance_rad: 0.05,
    };
}

/// The goal offset from the start, NED m (the mission's [3, 1, 11] from [0, 0, 10]).
pub const STATION_GOAL_OFFSET_M: [f64; 3] = [3.0, 1.0, 1.0];

/// One trial's draw and outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StationTrial {
    /// Trial index.
    pub trial: usize,
    /// The water current, NED m/s.
    pub current_ned_m_s: [f64; 3],
    /// Start and goal heading, rad.
    pub heading_rad: f64,
    /// Largest distance to the goal in the judged window, m.
    pub position_error_m: f64,
    /// Largest roll, pitch or yaw error in the judged window, rad.
    pub attitude_error_rad: f64,
    /// Both within tolerance.
    pub passed: bool,
    /// Seconds with at least one thruster saturated.
    pub saturated_s: f64,
    /// Mean over the judged window of Σ|F_k|, the eight thrusters' force magnitudes, N.
    pub mean_thrust_n: f64,
    /// Mean over the judged window of the umbilical's pull on the vehicle, N (None without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_tether_pull_n: Option<f64>,
}

/// A station-keeping Monte Carlo's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StationResult {
    /// Controller name.
    pub controller: String,
    /// The study.
    pub spec: StationSpec,
    /// Trials that stayed within tolerance.
    pub passed: usize,
    /// The trial with the largest error relative to its tolerance.
    pub worst: usize,
    /// Every trial, in index order.
    pub trials: Vec<StationTrial>,
}

impl StationResult {
    /// The `q`-quantile (0..1) of the trials' largest position errors, m (nearest rank).
    pub fn position_error_quantile(&self, q: f64) -> f64 {
        quantile_nearest_rank(self.trials.iter().map(|t| t.position_error_m), q)
    }
    /// The `q`-quantile of the trials' largest attitude errors, rad (nearest rank).
    pub fn attitude_error_quantile(&self, q: f64) -> f64 {
        quantile_nearest_rank(self.trials.iter().map(|t| t.attitude_error_rad), q)
    }
    /// The mean over the trials of their mean thrust Σ|F_k| in the judged window, N.
    pub fn mean_thrust_n(&self) -> f64 {
        self.trials.iter().map(|t| t.mean_thrust_n).sum::<f64>() / self.trials.len().max(1) as f64
    }
    /// The mean over the trials of the umbilical's mean pull in the judged window, N (None
    /// without one).
    pub fn mean_tether_pull_n(&self) -> Option<f64> {
        let pulls: Option<Vec<f64>> = self.trials.iter().map(|t| t.mean_tether_pull_n).collect();
        pulls.map(|p| p.iter().sum::<f64>() / p.len().max(1) as f64)
    }
}

/// The draw of trial `trial`: the scenario (perturbed plant, current, what the controller is
/// told), the start pose and the goal.
pub fn station_trial(
    nominal: &Params,
    spec: &StationSpec,
    trial: usize,
) -> (Scenario, Vector6<f64>, Vector6<f64>) {
    let s = trial_seed(spec.seed, trial as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(s ^ 0x7374_6174_696f_6e21);
    let dir = loop {
        let v = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        if v.norm() > 1e-9 {
            break v.normalize();
        }
    };
    let speed = rng.random_range(0.0..=spec.max_current_m_s);
    let heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let current = match spec.horizontal_current_m_s {
        None => dir * speed,
        Some(c) => {
            let a = dir.y.atan2(dir.x);
            Vector3::new(c * a.cos(), c * a.sin(), 0.0)
        }
    };
    let plant = if spec.uncertainty > 0.0 {
        nominal.with_uncertainty(spec.uncertainty, s)
    } else {
        nominal.clone()
    };
    let scenario = Scenario {
        plant,
        env: Environment::with_current(current),
        current_estimate_ned_m_s: if spec.current_known {
            current
        } else {
            Vector3::zeros()
        },
    };
    let mut eta0 = thesis_eta0();
    eta0[5] = heading;
    let mut goal = eta0;
    for (i, d) in STATION_GOAL_OFFSET_M.iter().enumerate() {
        goal[i] += d;
    }
    (scenario, eta0, goal)
}

/// Runs trial `trial` of `spec` with controller `ctrl`.
pub fn station_keeping_trial(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    spec: &StationSpec,
    trial: usize,
) -> Result<StationTrial, ExperimentError> {
    let (scenario, eta0, goal) = station_trial(nominal, spec, trial);
    let mut lp = ClosedLoop::new(
        scenario.plant,
        scenario.env,
        State::at_rest(&eta0),
        ctrl,
        cfg,
        scenario.current_estimate_ned_m_s,
    )?;
    // Each trial's instruments draw their own noise and biases (nothing without navigation).
    lp.reseed_navigation(ctrl, trial_seed(spec.seed, trial as u64));
    let reference = Reference::hold(goal);
    let ticks = (spec.seconds * cfg.controller_rate_hz).round() as u64;
    let (mut pos, mut att, mut saturated) = (0.0f64, 0.0f64, 0u64);
    let (mut thrust, mut pull, mut judged) = (0.0, 0.0, 0u64);
    for _ in 0..ticks {
        let a = lp.tick(&reference, &HoldMask::ALL, &Vector6::zeros())?;
        if a.is_saturated() {
            saturated += 1;
        }
        let forces_n = a.forces_n.abs().sum();
        if lp.t_s() >= spec.check_from_s - 1e-9 {
            let (p, a) = goal_errors(lp.eta(), &goal);
            pos = pos.max(p);
            att = att.max(a);
            thrust += forces_n;
            judged += 1;
            if let Some(t) = lp.tether() {
                pull += t.force_ned_n(lp.env()).norm();
            }
        }
    }
    let per = |x: f64| x / judged.max(1) as f64;
    let c = &scenario.env.current_ned_m_s;
    Ok(StationTrial {
        trial,
        current_ned_m_s: [c.x, c.y, c.z],
        heading_rad: eta0[5],
        position_error_m: pos,
        attitude_error_rad: att,
        passed: pos <= spec.tolerance_m && att <= spec.tolerance_rad,
        saturated_s: saturated as f64 / cfg.controller_rate_hz,
        mean_thrust_n: per(thrust),
        mean_tether_pull_n: lp.tether().map(|_| per(pull)),
    })
}

/// Runs every trial of `spec` through `map` (results in trial order, independent of threads).
pub fn run_station_keeping(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    spec: &StationSpec,
    map: &impl TrialMap,
) -> Result<StationResult, ExperimentError> {
    let trials = map.map(spec.trials, &|i| {
        station_keeping_trial(ctrl, cfg, nominal, spec, i)
    })?;
    let worst = worst_trial(
        trials
            .iter()
            .map(|t| (t.position_error_m, t.attitude_error_rad)),
        spec.tolerance_m,
        spec.tolerance_rad,
    );
    Ok(StationResult {
        controller: ctrl.kind.name().to_owned(),
        spec: *spec,
        passed: trials.iter().filter(|t| t.passed).count(),
        worst,
        trials,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn station_draws_depend_only_on_seed_and_trial_and_stay_in_bounds() {
        let p = Params::bluerov2_heavy();
        let spec = StationSpec::DEFAULT;
        let mut dirs = Vec::new();
        for i in 0..50 {
            let (a, eta0, goal) = station_trial(&p, &spec, i);
            let (b, ..) = station_trial(&p, &spec, i);
            assert_eq!(a, b);
            let c = a.env.current_ned_m_s;
            assert!(c.norm() <= 0.7 + 1e-12, "{c}");
            assert_eq!(a.current_estimate_ned_m_s, Vector3::zeros());
            assert!(eta0[5].abs() <= std::f64::consts::PI);
            assert_eq!(goal[5], eta0[5]);
            assert_eq!((goal[0], goal[1], goal[2]), (3.0, 1.0, 11.0));
            dirs.push(c);
        }
        // Every octant's sign appears in every axis: the directions really spread.
        for axis in 0..3 {
            assert!(dirs.iter().any(|c| c[axis] > 0.1));
            assert!(dirs.iter().any(|c| c[axis] < -0.1));
        }
    }
}
