//! Step responses (thesis §6.2): one DoF stepped from rest, the others held.

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};
use tether_plant::{Dof, Eta, State};

use super::{ExperimentError, Flow, Scenario, TickView, thesis_eta0, thesis_step_size};
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller_spec::ControllerSpec;
use crate::metrics::{SETTLING_BAND, StepMetrics, step_metrics};
use crate::navigation::Navigator;
use crate::reference::{GoalRamp, HoldMask, Reference};

/// One step response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRun {
    /// The DoF stepped.
    pub dof: Dof,
    /// Step size (m or rad).
    pub size: f64,
    /// Metrics of the stepped DoF.
    pub metrics: StepMetrics,
    /// Seconds with at least one thruster saturated.
    pub saturated_s: f64,
    /// Control effort: the mean over ticks of Σ|F_i|, the eight thrusters' force magnitudes, N.
    #[serde(default)]
    pub mean_thrust_n: f64,
    /// Chattering: the mean over ticks of (1/8) Σ|u_i(k) − u_i(k−1)|, the thruster commands'
    /// change per tick (normalised, 1 = full range per tick).
    #[serde(default)]
    pub mean_abs_du: f64,
    /// Sample times, s (empty unless a trace was asked for).
    pub times_s: Vec<f64>,
    /// The stepped coordinate of η relative to its initial value (empty unless asked for).
    pub values: Vec<f64>,
    /// Pose η at the end of the run.
    pub final_eta: Eta,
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
    /// None: the raw step (the thesis). Some([m/s, rad/s]): the goal reached along a
    /// [`GoalRamp`] with these rate limits (issue #32's reference shaping); the settling time
    /// still counts from the start of the move.
    pub ramp: Option<[f64; 2]>,
}

impl StepGoal {
    /// The thesis step of `dof` (1 m or 0.5 rad from 6.12).
    pub fn thesis(dof: Dof, seconds: f64) -> StepGoal {
        StepGoal {
            eta0: thesis_eta0(),
            dof,
            size: thesis_step_size(dof),
            seconds,
            ramp: None,
        }
    }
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
    step_run(spec, cfg, scenario, goal_spec, trace, &mut None, observer)
}

/// [`step_response_observed`] flying on a copy of `aligned` when it holds a navigator (one
/// aligned for this scenario's start), and leaving the new loop's freshly aligned one there when
/// it holds none (truth-fed loops: nothing either way).
fn step_run(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    goal_spec: &StepGoal,
    trace: bool,
    aligned: &mut Option<Navigator>,
    observer: &mut dyn FnMut(&TickView<'_>) -> Flow,
) -> Result<StepRun, ExperimentError> {
    let StepGoal {
        eta0,
        dof,
        size,
        seconds,
        ramp,
    } = *goal_spec;
    let eta0 = &eta0;
    let mut goal = *eta0;
    goal[dof.index()] += size;
    let ramp = ramp.map(|[v, w]| GoalRamp::new(eta0, &goal, 0.0, v, w));
    let reference_at = |t_s: f64| ramp.as_ref().map_or(Reference::hold(goal), |r| r.at(t_s));
    let mut reference = reference_at(0.0);
    let mut lp = ClosedLoop::with_navigator(
        scenario.plant.clone(),
        scenario.env,
        State::at_rest(eta0),
        spec,
        cfg,
        scenario.current_estimate_ned_m_s,
        aligned.as_ref(),
    )?;
    if aligned.is_none() {
        *aligned = lp.navigator().cloned();
    }
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    let mut times = Vec::with_capacity(ticks + 1);
    let mut values = Vec::with_capacity(ticks + 1);
    times.push(0.0);
    values.push(0.0);
    let i = dof.index();
    let mut saturated_ticks = 0usize;
    let (mut thrust_sum, mut du_sum, mut done) = (0.0, 0.0, 0usize);
    let mut last_u = lp.last_allocation().u;
    let mut unwrapped = 0.0;
    if observer(&TickView::of(&lp, &reference)) == Flow::Continue {
        for _ in 0..ticks {
            reference = reference_at(lp.t_s());
            let a = lp.tick(&reference, &HoldMask::ALL, &Vector6::zeros())?;
            if a.is_saturated() {
                saturated_ticks += 1;
            }
            thrust_sum += a.forces_n.abs().sum();
            du_sum += (a.u - last_u).abs().sum() / 8.0;
            last_u = a.u;
            done += 1;
            let eta = *lp.eta();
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
            if observer(&TickView::of(&lp, &reference)) == Flow::Stop {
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
        dof,
        size,
        metrics,
        saturated_s: saturated_ticks as f64 / cfg.controller_rate_hz,
        mean_thrust_n: thrust_sum / done.max(1) as f64,
        mean_abs_du: du_sum / done.max(1) as f64,
        times_s,
        values,
        final_eta: lp.state().eta(),
    })
}

/// The six thesis step responses (one DoF at a time, 1 m / 0.5 rad from 6.12). On estimates the
/// six start from one pose in one water with one seed: the filter is aligned once and each
/// loop flies on a copy (bit for bit what six alignments give).
pub fn six_steps(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    scenario: &Scenario,
    seconds: f64,
    trace: bool,
) -> Result<Vec<StepRun>, ExperimentError> {
    let mut aligned = None;
    Dof::ALL
        .iter()
        .map(|&d| {
            let goal = StepGoal::thesis(d, seconds);
            step_run(spec, cfg, scenario, &goal, trace, &mut aligned, &mut |_| {
                Flow::Continue
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControllerKind;
    use crate::experiments::trial_seed;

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
