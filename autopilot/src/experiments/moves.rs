//! Moves in water the controller does not know (issue #32): each trial holds station, then
//! steps to a random goal — up to [`MovesSpec::max_move_m`] away in any direction and up to
//! [`MovesSpec::max_turn_rad`] of heading — in its random untold current (any direction, up to
//! a bound), random heading and ±[`MovesSpec::uncertainty`] hydrodynamics. Judged by the worst
//! error over the window [`MovesSpec::check_from_s`, `MovesSpec::after_s`] after the move and
//! by the settling time (the first time after which the error stays within tolerance).

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tether_plant::kinematics::wrap_angle;
use tether_plant::{Environment, Params, State};

use super::{
    ExperimentError, Scenario, TrialMap, goal_errors, thesis_eta0, trial_seed, worst_trial,
};
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller_spec::ControllerSpec;
use crate::metrics::quantile_nearest_rank;
use crate::reference::{GoalRamp, HoldMask, Reference};

/// What a moves Monte Carlo draws and how it judges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MovesSpec {
    /// Trials.
    pub trials: usize,
    /// Seed: trial i depends only on (seed, i).
    pub seed: u64,
    /// Seconds of station keeping at the start pose before the move.
    pub hold_s: f64,
    /// Seconds simulated after the move.
    pub after_s: f64,
    /// The judged window starts this long after the move, s (it ends at `after_s`).
    pub check_from_s: f64,
    /// Current speed drawn from U(0, max), direction uniform on the sphere, m/s (NED).
    pub max_current_m_s: f64,
    /// Hydrodynamic uncertainty fraction of the plant (0.2: ±20 %).
    pub uncertainty: f64,
    /// The move's length drawn from U(0, max), direction uniform on the sphere, m.
    pub max_move_m: f64,
    /// The heading change drawn from U(−max, max), rad.
    pub max_turn_rad: f64,
    /// Position tolerance, m (Euclidean distance to the goal).
    pub tolerance_m: f64,
    /// Attitude tolerance, rad (each of roll, pitch, yaw).
    pub tolerance_rad: f64,
    /// How the move is given to the controller: None, a raw step (the goal at once); or the
    /// rate limits (m/s, rad/s) of a [`GoalRamp`].
    pub ramp: Option<[f64; 2]>,
}

impl MovesSpec {
    /// Issue #32's study: 100 trials, 5 s hold, judged 40–45 s after the move, currents up to
    /// 1.4 m/s, ±20 %, moves up to 3 m and 180°, 0.1 m and 0.05 rad.
    pub const DEFAULT: MovesSpec = MovesSpec {
        trials: 100,
        seed: 1,
        hold_s: 5.0,
        after_s: 45.0,
        check_from_s: 40.0,
        max_current_m_s: 1.4,
        uncertainty: 0.2,
        max_move_m: 3.0,
        max_turn_rad: std::f64::consts::PI,
        tolerance_m: 0.1,
        tolerance_rad: 0.05,
        ramp: None,
    };
}

/// One trial's draw and outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MoveTrial {
    /// Trial index.
    pub trial: usize,
    /// The trial's seed (`trial_seed(seed, trial)`: the plant's draw), to replay it.
    pub trial_seed: u64,
    /// The water current, NED m/s.
    pub current_ned_m_s: [f64; 3],
    /// The start pose η (NED m, rad).
    pub eta0: [f64; 6],
    /// The goal η.
    pub goal: [f64; 6],
    /// Seconds after the move until the error stayed within tolerance (None: never).
    pub settling_s: Option<f64>,
    /// Largest distance to the goal in the judged window, m.
    pub position_error_m: f64,
    /// Largest roll, pitch or yaw error in the judged window, rad.
    pub attitude_error_rad: f64,
    /// Both within tolerance.
    pub passed: bool,
    /// Seconds with at least one thruster saturated (from the move on).
    pub saturated_s: f64,
}

/// A moves Monte Carlo's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovesResult {
    /// Controller name.
    pub controller: String,
    /// The study.
    pub spec: MovesSpec,
    /// Trials within tolerance over the judged window.
    pub passed: usize,
    /// The trial with the largest error relative to its tolerance.
    pub worst: usize,
    /// Every trial, in index order.
    pub trials: Vec<MoveTrial>,
}

impl MovesResult {
    /// The `q`-quantile (0..1) of the judged position errors, m (nearest rank).
    pub fn position_error_quantile(&self, q: f64) -> f64 {
        quantile_nearest_rank(self.trials.iter().map(|t| t.position_error_m), q)
    }
    /// The `q`-quantile of the judged attitude errors, rad.
    pub fn attitude_error_quantile(&self, q: f64) -> f64 {
        quantile_nearest_rank(self.trials.iter().map(|t| t.attitude_error_rad), q)
    }
    /// The `q`-quantile of the settling times, s (a trial that never settles counts as ∞).
    pub fn settling_quantile(&self, q: f64) -> f64 {
        quantile_nearest_rank(
            self.trials
                .iter()
                .map(|t| t.settling_s.unwrap_or(f64::INFINITY)),
            q,
        )
    }
}

fn unit_on_sphere(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        if v.norm() > 1e-9 {
            return v.normalize();
        }
    }
}

/// The draw of trial `trial`: the scenario (perturbed plant, current, nothing told), the start
/// pose and the goal.
pub fn move_trial(
    nominal: &Params,
    spec: &MovesSpec,
    trial: usize,
) -> (Scenario, Vector6<f64>, Vector6<f64>) {
    let s = trial_seed(spec.seed, trial as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(s ^ 0x6d6f_7665_735f_3332);
    let current = unit_on_sphere(&mut rng) * rng.random_range(0.0..=spec.max_current_m_s);
    let heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let step = unit_on_sphere(&mut rng) * rng.random_range(0.0..=spec.max_move_m);
    let turn = rng.random_range(-spec.max_turn_rad..=spec.max_turn_rad);
    let plant = if spec.uncertainty > 0.0 {
        nominal.with_uncertainty(spec.uncertainty, s)
    } else {
        nominal.clone()
    };
    let scenario = Scenario {
        plant,
        env: Environment::with_current(current),
        current_estimate_ned_m_s: Vector3::zeros(),
    };
    let mut eta0 = thesis_eta0();
    // Mid-water: a 3 m move up from the thesis's 10 m stays well under the surface.
    eta0[2] = 12.0;
    eta0[5] = heading;
    let mut goal = eta0;
    for i in 0..3 {
        goal[i] += step[i];
    }
    goal[5] = wrap_angle(heading + turn);
    (scenario, eta0, goal)
}

/// Runs trial `trial` of `spec` with controller `ctrl`.
pub fn moves_trial(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    spec: &MovesSpec,
    trial: usize,
) -> Result<MoveTrial, ExperimentError> {
    let (scenario, eta0, goal) = move_trial(nominal, spec, trial);
    let seed = trial_seed(spec.seed, trial as u64);
    let mut lp = ClosedLoop::new(
        scenario.plant,
        scenario.env,
        State::at_rest(&eta0),
        ctrl,
        cfg,
        scenario.current_estimate_ned_m_s,
    )?;
    lp.reseed_navigation(ctrl, seed);
    let hold = Reference::hold(eta0);
    for _ in 0..(spec.hold_s * cfg.controller_rate_hz).round() as u64 {
        lp.tick(&hold, &HoldMask::ALL, &Vector6::zeros())?;
    }
    let ramp = spec
        .ramp
        .map(|[v, w]| GoalRamp::new(&eta0, &goal, lp.t_s(), v, w));
    let ticks = (spec.after_s * cfg.controller_rate_hz).round() as u64;
    let (mut pos, mut att, mut saturated) = (0.0f64, 0.0f64, 0u64);
    let mut last_outside: Option<f64> = Some(0.0);
    for k in 1..=ticks {
        let reference = match &ramp {
            Some(r) => r.at(lp.t_s()),
            None => Reference::hold(goal),
        };
        if lp
            .tick(&reference, &HoldMask::ALL, &Vector6::zeros())?
            .is_saturated()
        {
            saturated += 1;
        }
        let t = k as f64 / cfg.controller_rate_hz;
        let (e_pos, e_att) = goal_errors(lp.eta(), &goal);
        if e_pos > spec.tolerance_m || e_att > spec.tolerance_rad {
            last_outside = Some(t);
        }
        if t >= spec.check_from_s - 1e-9 {
            pos = pos.max(e_pos);
            att = att.max(e_att);
        }
    }
    let c = &scenario.env.current_ned_m_s;
    let passed = pos <= spec.tolerance_m && att <= spec.tolerance_rad;
    Ok(MoveTrial {
        trial,
        trial_seed: seed,
        current_ned_m_s: [c.x, c.y, c.z],
        eta0: eta0.into(),
        goal: goal.into(),
        settling_s: last_outside.filter(|t| *t < spec.after_s - 1e-9),
        position_error_m: pos,
        attitude_error_rad: att,
        passed,
        saturated_s: saturated as f64 / cfg.controller_rate_hz,
    })
}

/// Runs every trial of `spec` through `map` (results in trial order, independent of threads).
pub fn run_moves(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    spec: &MovesSpec,
    map: &impl TrialMap,
) -> Result<MovesResult, ExperimentError> {
    let trials = map.map(spec.trials, &|i| moves_trial(ctrl, cfg, nominal, spec, i))?;
    let worst = worst_trial(
        trials
            .iter()
            .map(|t| (t.position_error_m, t.attitude_error_rad)),
        spec.tolerance_m,
        spec.tolerance_rad,
    );
    Ok(MovesResult {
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
    fn move_draws_depend_only_on_seed_and_trial_and_stay_in_bounds() {
        let p = Params::bluerov2_heavy();
        let spec = MovesSpec::DEFAULT;
        let (mut long, mut turned) = (0.0f64, 0.0f64);
        for i in 0..100 {
            let (a, eta0, goal) = move_trial(&p, &spec, i);
            let (b, eta0b, goalb) = move_trial(&p, &spec, i);
            assert_eq!((a, eta0, goal), (b, eta0b, goalb));
            let (a, ..) = move_trial(&p, &spec, i);
            assert!(a.env.current_ned_m_s.norm() <= 1.4 + 1e-12);
            assert_eq!(a.current_estimate_ned_m_s, Vector3::zeros(), "never told");
            let d = (goal.fixed_rows::<3>(0) - eta0.fixed_rows::<3>(0)).norm();
            assert!(d <= 3.0 + 1e-12, "{d}");
            assert!(goal[2] > 8.0, "under the surface: {}", goal[2]);
            assert_eq!((goal[3], goal[4]), (0.0, 0.0), "level goals");
            long = long.max(d);
            turned = turned.max(wrap_angle(goal[5] - eta0[5]).abs());
        }
        // The draws reach the bounds' neighbourhood.
        assert!(long > 2.7 && turned > 2.8, "{long} m, {turned} rad");
    }

    #[test]
    fn the_worst_trial_is_the_largest_error_relative_to_its_tolerance() {
        let e = [(0.05, 0.01), (0.02, 0.04), (0.09, 0.0)];
        // 0.05/0.1 = 0.5, 0.04/0.05 = 0.8, 0.09/0.1 = 0.9.
        assert_eq!(worst_trial(e.into_iter(), 0.1, 0.05), 2);
        assert_eq!(worst_trial(e.into_iter(), 0.1, 0.01), 1);
        assert_eq!(worst_trial(std::iter::empty(), 0.1, 0.05), 0);
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let v = || (1..=10).map(f64::from);
        assert_eq!(quantile_nearest_rank(v(), 0.5), 5.0);
        assert_eq!(quantile_nearest_rank(v(), 0.9), 9.0);
        assert_eq!(quantile_nearest_rank(v(), 1.0), 10.0);
        assert_eq!(quantile_nearest_rank(v(), 0.0), 1.0);
        assert!(quantile_nearest_rank(std::iter::empty(), 0.5).is_nan());
    }
}
