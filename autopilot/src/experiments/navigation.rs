//! Navigation consistency: a Monte Carlo of step goals in every DoF flown on the EKF's
//! estimate, judged by how the filter's errors compare with its own covariance (NEES) and how
//! each sensor's innovations compare with theirs (NIS), and by the estimate's accuracy.
//!
//! A consistent filter has mean NEES ≈ the block's dimension (3) and mean NIS ≈ the sensor's;
//! over N trials the mean of N χ²(n) draws lies in [χ²_{nN}(0.025), χ²_{nN}(0.975)]/N with 95 %
//! probability (Bar-Shalom, Li & Kirubarajan 2001, §5.4: the N-run average NEES test). Each
//! trial's time average from `judge_from_s` counts as one draw.

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tether_plant::{Dof, Environment, Params, State};

use super::{ExperimentError, TrialMap, thesis_eta0, thesis_step_size, trial_seed};
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller_spec::ControllerSpec;
use crate::navigation::ekf::Channel;
use crate::reference::{HoldMask, Reference};

/// What a navigation Monte Carlo draws and how long it flies.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavStudy {
    /// Trials (trial i steps in DoF i mod 6).
    pub trials: usize,
    /// Seed: trial i depends only on (seed, i).
    pub seed: u64,
    /// Simulated seconds per trial.
    pub seconds: f64,
    /// The goal steps at this time (the filter has converged on the start pose), s.
    pub step_at_s: f64,
    /// The filter is judged from this time on (after its start-up), s.
    pub judge_from_s: f64,
    /// Current speed drawn from U(0, max), direction uniform in the horizontal plane, m/s; the
    /// controller is not told it (it flies on the filter's estimate).
    pub max_current_m_s: f64,
    /// Hydrodynamic uncertainty of the plant (0.1: ±10 %).
    pub uncertainty: f64,
}

impl NavStudy {
    /// 50 trials of 45 s, the step at 10 s, judged from 10 s, currents up to 0.3 m/s, ±10 %.
    pub const DEFAULT: NavStudy = NavStudy {
        trials: 50,
        seed: 1,
        seconds: 45.0,
        step_at_s: 10.0,
        judge_from_s: 10.0,
        max_current_m_s: 0.3,
        uncertainty: 0.1,
    };
}

/// One trial's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavTrial {
    /// Trial index.
    pub trial: usize,
    /// The stepped DoF.
    pub dof: Dof,
    /// The current, NED m/s.
    pub current_ned_m_s: [f64; 3],
    /// Time-mean NEES of position, attitude, linear velocity.
    pub nees: [f64; 3],
    /// Per innovation stream (in [`Channel::ALL`] order): mean NIS and samples fused (0: none).
    pub nis: [(f64, u64); 6],
    /// Samples rejected by the gate, per stream.
    pub rejected: [u64; 6],
    /// Covariance resets after repeated rejections, per stream.
    pub resets: [u64; 6],
    /// RMS position error of the estimate, m.
    pub position_rms_m: f64,
    /// RMS attitude error (angle of the error rotation), rad.
    pub attitude_rms_rad: f64,
    /// Current estimate error at the end, m/s.
    pub current_error_m_s: f64,
    /// Largest true position error from the goal over the last 5 s, m (the control result).
    pub hold_error_m: f64,
}

/// The whole study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavResult {
    /// Controller name.
    pub controller: String,
    /// Suite name.
    pub suite: String,
    /// The study.
    pub study: NavStudy,
    /// Mean over trials of the time-mean NEES: position, attitude, velocity.
    pub mean_nees: [f64; 3],
    /// 95 % bounds of a mean of N χ²(3) draws.
    pub nees_bounds: (f64, f64),
    /// Per stream: mean NIS over trials (NaN if not fitted, and for the gyro, the filter's input), its
    /// dimension and 95 % bounds.
    pub mean_nis: [(f64, usize, (f64, f64)); 6],
    /// Samples rejected by the gate over all trials, per stream.
    pub rejected: [u64; 6],
    /// Covariance resets over all trials, per stream.
    pub resets: [u64; 6],
    /// RMS of the trials' position RMS, m.
    pub position_rms_m: f64,
    /// RMS of the trials' attitude RMS, rad.
    pub attitude_rms_rad: f64,
    /// Largest end-of-run current error, m/s.
    pub worst_current_error_m_s: f64,
    /// Every trial.
    pub trials: Vec<NavTrial>,
}

/// The standard normal quantile z_p (Acklam's rational approximation, |error| < 1.2·10⁻⁹).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// χ²_k quantile p by the Wilson–Hilferty cube (accurate to < 1 % for k ≥ 10).
pub fn chi2_quantile(k: f64, p: f64) -> f64 {
    let z = normal_quantile(p);
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// The 95 % interval of the mean of `n` χ²(`dof`) draws.
pub fn mean_chi2_bounds(dof: usize, n: usize) -> (f64, f64) {
    let k = (dof * n) as f64;
    (
        chi2_quantile(k, 0.025) / n as f64,
        chi2_quantile(k, 0.975) / n as f64,
    )
}

/// Runs trial `trial`: start at rest at a random heading, hold, step the DoF by the thesis's
/// size at `step_at_s`, fly `study.seconds` on the estimate in a random untold current.
pub fn nav_trial(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    study: &NavStudy,
    trial: usize,
) -> Result<NavTrial, ExperimentError> {
    let seed = trial_seed(study.seed, trial as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6e61_7673_7475_6479);
    let dof = Dof::ALL[trial % 6];
    let dir = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let speed = rng.random_range(0.0..=study.max_current_m_s);
    let current = Vector3::new(dir.cos(), dir.sin(), 0.0) * speed;
    let mut eta0 = thesis_eta0();
    eta0[5] = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let mut goal = eta0;
    goal[dof.index()] += sign * thesis_step_size(dof);
    let plant = if study.uncertainty > 0.0 {
        nominal.with_uncertainty(study.uncertainty, seed)
    } else {
        nominal.clone()
    };
    let mut lp = ClosedLoop::new(
        plant,
        Environment::with_current(current),
        State::at_rest(&eta0),
        ctrl,
        cfg,
        Vector3::zeros(),
    )?;
    lp.reseed_navigation(ctrl, seed);
    let start = Reference::hold(eta0);
    let stepped = Reference::hold(goal);
    let ticks = (study.seconds * cfg.controller_rate_hz).round() as u64;
    let (mut n, mut nees, mut pos2, mut att2, mut hold) = (0u64, [0.0; 3], 0.0, 0.0, 0.0f64);
    for _ in 0..ticks {
        let reference = if lp.t_s() + 1e-9 < study.step_at_s {
            &start
        } else {
            &stepped
        };
        lp.tick(reference, &HoldMask::ALL, &Vector6::zeros())?;
        let Some(nav) = lp.navigator() else {
            continue;
        };
        if lp.t_s() + 1e-9 < study.judge_from_s {
            continue;
        }
        let ekf = nav.ekf();
        let truth = lp.state();
        let e = ekf.nees(truth);
        nees[0] += e.position;
        nees[1] += e.attitude;
        nees[2] += e.velocity;
        let est = ekf.state();
        pos2 += (est.position_ned_m - truth.position_ned_m).norm_squared();
        att2 += (est.ned_from_body.inverse() * truth.ned_from_body)
            .scaled_axis()
            .norm_squared();
        n += 1;
        if lp.t_s() >= study.seconds - 5.0 {
            hold = hold.max((truth.position_ned_m - goal.fixed_rows::<3>(0)).norm());
        }
    }
    let n_f = n.max(1) as f64;
    let (nis, rejected, resets, current_error_m_s) = match lp.navigator() {
        Some(nav) => {
            let st = nav.ekf().stats();
            (
                Channel::ALL.map(|k| (st[k.index()].mean_nis(), st[k.index()].fused)),
                Channel::ALL.map(|k| st[k.index()].rejected),
                Channel::ALL.map(|k| st[k.index()].resets),
                (nav.ekf().current_ned_m_s() - current).norm(),
            )
        }
        None => ([(f64::NAN, 0); 6], [0; 6], [0; 6], f64::NAN),
    };
    Ok(NavTrial {
        trial,
        dof,
        current_ned_m_s: [current.x, current.y, current.z],
        nees: nees.map(|x| x / n_f),
        nis,
        rejected,
        resets,
        position_rms_m: (pos2 / n_f).sqrt(),
        attitude_rms_rad: (att2 / n_f).sqrt(),
        current_error_m_s,
        hold_error_m: hold,
    })
}

/// Runs every trial of `study` through `map` (results in trial order, independent of threads).
pub fn run_nav_consistency(
    ctrl: &ControllerSpec,
    cfg: &LoopConfig,
    nominal: &Params,
    study: &NavStudy,
    map: &impl TrialMap,
) -> Result<NavResult, ExperimentError> {
    let trials = map.map(study.trials, &|i| nav_trial(ctrl, cfg, nominal, study, i))?;
    let n = trials.len().max(1) as f64;
    let mean = |f: &dyn Fn(&NavTrial) -> f64| trials.iter().map(f).sum::<f64>() / n;
    let mean_nees = [0, 1, 2].map(|b| mean(&|t| t.nees[b]));
    let suite = &ctrl.navigation.suite;
    let mean_nis = Channel::ALL.map(|k| {
        let i = k.index();
        let used: Vec<f64> = trials
            .iter()
            .filter(|t| t.nis[i].1 > 0)
            .map(|t| t.nis[i].0)
            .collect();
        let dof = k.dof();
        if used.is_empty() || !suite.has(k.sensor()) || k.is_input() {
            (f64::NAN, dof, (f64::NAN, f64::NAN))
        } else {
            (
                used.iter().sum::<f64>() / used.len() as f64,
                dof,
                mean_chi2_bounds(dof, used.len()),
            )
        }
    });
    Ok(NavResult {
        controller: ctrl.kind.name().to_owned(),
        suite: suite.name.clone(),
        study: *study,
        mean_nees,
        nees_bounds: mean_chi2_bounds(3, trials.len()),
        mean_nis,
        rejected: Channel::ALL.map(|k| trials.iter().map(|t| t.rejected[k.index()]).sum()),
        resets: Channel::ALL.map(|k| trials.iter().map(|t| t.resets[k.index()]).sum()),
        position_rms_m: mean(&|t| t.position_rms_m.powi(2)).sqrt(),
        attitude_rms_rad: mean(&|t| t.attitude_rms_rad.powi(2)).sqrt(),
        worst_current_error_m_s: trials
            .iter()
            .map(|t| t.current_error_m_s)
            .fold(0.0, f64::max),
        trials,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_bounds_match_the_tables() {
        // χ²₁₅₀: 0.025 → 117.98, 0.975 → 185.80 (tables); the 50-run NEES interval of a 3-DoF
        // block is [2.36, 3.72].
        let (lo, hi) = mean_chi2_bounds(3, 50);
        assert!((lo - 117.98 / 50.0).abs() < 0.01, "{lo}");
        assert!((hi - 185.80 / 50.0).abs() < 0.01, "{hi}");
        assert!((normal_quantile(0.975) - 1.959_964).abs() < 1e-6);
        assert!((normal_quantile(0.01) + 2.326_348).abs() < 1e-6);
    }
}
