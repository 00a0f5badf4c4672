//! The current sweep (thesis §6.3.2): raise an equal current [c c c] until some DoF no longer
//! settles.

use nalgebra::Vector3;
use serde::Serialize;
use tether_plant::{Dof, Environment, Params};

use super::step::{StepGoal, StepRun, step_response};
use super::{ExperimentError, Scenario, TrialMap, trial_seed};
use crate::closed_loop::LoopConfig;
use crate::controller::ControllerSpec;

/// One level of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepLevel {
    /// Current per axis, m/s.
    pub current_m_s: f64,
    /// Every DoF settled.
    pub settled: bool,
    /// The six runs, in DoF order.
    pub runs: Vec<StepRun>,
}

/// Runs the sweep: levels c = step, 2·step, … up to `max_m_s`, each the six thesis steps in
/// [c c c] (with `seed`, each level's current carries the thesis's ±10 % noise), stopping at the
/// first level where a DoF does not settle. `on_level(c)` is called before each level
/// (progress). Returns the limit (the last level at which every DoF settled, 0 if the first
/// failed) and the levels run.
#[allow(clippy::too_many_arguments)]
pub fn run_sweep(
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    plant: &Params,
    step_m_s: f64,
    seconds: f64,
    max_m_s: f64,
    seed: Option<u64>,
    map: &impl TrialMap,
    on_level: &mut dyn FnMut(f64),
) -> Result<(f64, Vec<SweepLevel>), ExperimentError> {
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
            Some(sd) => Environment::with_noisy_current(nominal, 0.1, trial_seed(sd, k)),
            None => Environment::with_current(nominal),
        };
        let scenario = Scenario {
            plant: plant.clone(),
            env,
            current_estimate_ned_m_s: nominal,
        };
        on_level(c);
        let runs = map.map(Dof::ALL.len(), &|i| {
            step_response(
                spec,
                cfg,
                &scenario,
                &StepGoal::thesis(Dof::ALL[i], seconds),
                false,
            )
        })?;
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
