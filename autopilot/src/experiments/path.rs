//! Path following (thesis 6.13).

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};
use tether_plant::State;

use super::{ExperimentError, Flow, Scenario, TickView, thesis_eta0};
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller_spec::ControllerSpec;
use crate::reference::{HoldMask, PathReference, thesis_path};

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
        if observer(&TickView::of(&lp, &r)) == Flow::Stop {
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
