//! Step-response and robustness metrics (thesis §6.2.3, §6.3).

use serde::{Deserialize, Serialize};
use tether_plant::kinematics::wrap_angle;
use tether_plant::{Dof, Eta};

/// Settling band: ±2 % of the step size (thesis §6.2.3).
pub const SETTLING_BAND: f64 = 0.02;

/// Metrics of one step response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// Last entry into the ±2 % band of the step size after which the response stays inside,
    /// s since the step; `None` if the response ends outside the band (did not settle).
    pub settling_time_s: Option<f64>,
    /// Largest excursion beyond the target in the step's direction, % of the step size (0 if
    /// none).
    pub overshoot_pct: f64,
    /// |target − final value| at the end of the run (m or rad).
    pub steady_state_error: f64,
}

impl StepMetrics {
    /// True if the response settled.
    pub fn settled(&self) -> bool {
        self.settling_time_s.is_some()
    }
}

/// Metrics of the response `values` sampled at `times_s` (s since the step) for a step from
/// `initial` to `target`. `band` is the settling band as a fraction of |target − initial|.
pub fn step_metrics(
    times_s: &[f64],
    values: &[f64],
    initial: f64,
    target: f64,
    band: f64,
) -> StepMetrics {
    let size = (target - initial).abs();
    let dir = (target - initial).signum();
    let tol = band * size;
    let last_outside = values.iter().rposition(|y| (y - target).abs() > tol);
    let settling_time_s = match last_outside {
        None => Some(times_s.first().copied().unwrap_or(0.0)),
        Some(i) if i + 1 < values.len() => Some(times_s[i + 1]),
        Some(_) => None,
    };
    let peak = values
        .iter()
        .map(|y| dir * (y - target))
        .fold(0.0, f64::max);
    let overshoot_pct = if size > 0.0 { 100.0 * peak / size } else { 0.0 };
    let steady_state_error = values
        .last()
        .map(|y| (target - y).abs())
        .unwrap_or(f64::NAN);
    StepMetrics {
        settling_time_s,
        overshoot_pct,
        steady_state_error,
    }
}

/// Mean and (sample) standard deviation of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for fewer than two values.
    pub std: f64,
    /// Number of values.
    pub n: usize,
}

impl MeanStd {
    /// Statistics of `values` (NaN mean for an empty set).
    pub fn of(values: &[f64]) -> MeanStd {
        let n = values.len();
        if n == 0 {
            return MeanStd {
                mean: f64::NAN,
                std: 0.0,
                n,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        MeanStd { mean, std, n }
    }
}

/// A pose sample of a run or a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSample {
    /// Time, s.
    pub t_s: f64,
    /// Pose η (NED, m, rad).
    pub eta: Eta,
}

/// A new goal: at `t_s` the vehicle was at `from` and was told to go to `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalChange {
    /// When, s.
    pub t_s: f64,
    /// The pose then.
    pub from: Eta,
    /// The goal (NaN in a DoF whose goal is unknown).
    pub to: Eta,
}

/// The response of one DoF to one goal change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalStep {
    /// When the goal changed, s.
    pub t_s: f64,
    /// The stepped DoF.
    pub dof: Dof,
    /// Its coordinate at the change (m or rad).
    pub from: f64,
    /// Its goal.
    pub to: f64,
    /// Until the next goal change (or the last sample), s.
    pub duration_s: f64,
    /// Metrics over that window (±2 % band of the step size).
    #[serde(flatten)]
    pub metrics: StepMetrics,
}

/// Step metrics of every DoF that a goal change moves by more than 1e-9 (m or rad), each over
/// the samples from the change to the next one (`samples` sorted by time). Angles: the step is
/// the wrapped difference, and the response is unwrapped sample to sample, so a yaw step across
/// ±π is measured as the short turn it is. The one implementation behind `tether review` and
/// the mission runner's metrics.
pub fn goal_steps(samples: &[PoseSample], changes: &[GoalChange]) -> Vec<GoalStep> {
    let mut steps = Vec::new();
    for (k, ch) in changes.iter().enumerate() {
        let t_end = changes.get(k + 1).map_or(f64::INFINITY, |c| c.t_s);
        let lo = samples.partition_point(|s| s.t_s < ch.t_s - 1e-9);
        let hi = samples.partition_point(|s| s.t_s < t_end - 1e-9);
        let window = &samples[lo..hi.max(lo)];
        for d in Dof::ALL {
            let i = d.index();
            let (from, to) = (ch.from[i], ch.to[i]);
            let size = if d.is_rotation() {
                wrap_angle(to - from)
            } else {
                to - from
            };
            // Skips NaN (unknown goal) too.
            if size.is_nan() || size.abs() <= 1e-9 {
                continue;
            }
            let (mut times, mut values) = (Vec::new(), Vec::new());
            let mut unwrapped = 0.0;
            for s in window {
                let v = if d.is_rotation() {
                    unwrapped += wrap_angle(s.eta[i] - from - unwrapped);
                    unwrapped
                } else {
                    s.eta[i] - from
                };
                times.push(s.t_s - ch.t_s);
                values.push(v);
            }
            steps.push(GoalStep {
                t_s: ch.t_s,
                dof: d,
                from,
                to,
                duration_s: times.last().copied().unwrap_or(0.0),
                metrics: step_metrics(&times, &values, 0.0, size, SETTLING_BAND),
            });
        }
    }
    steps
}

/// The `q`-quantile (0 ≤ q ≤ 1, clamped) of `values` by **nearest rank**: the ⌈q·n⌉-th
/// smallest of the n values (the smallest for q = 0, the largest for q = 1); NaN when there are
/// none. Every percentile tether reports (studies, tick latencies) is this one: it is always a
/// value that occurred, so "p99 = 0.1 m" means a trial really ended 0.1 m off.
pub fn quantile_nearest_rank(values: impl IntoIterator<Item = f64>, q: f64) -> f64 {
    let mut v: Vec<f64> = values.into_iter().collect();
    v.sort_by(f64::total_cmp);
    nearest_rank_in_sorted(&v, q)
}

/// [`quantile_nearest_rank`] of values already sorted ascending (several quantiles of one
/// sample sort it once); NaN when empty.
pub fn nearest_rank_in_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// The `q`-quantile (0 ≤ q ≤ 1, clamped) of `values` by **linear interpolation** between the
/// closest ranks (position q·(n − 1) of the sorted values, numpy's default); NaN when there are
/// none. The median (q = 0.5) averages the two middle values of an even count; box plots and
/// benchmark medians use this one.
pub fn quantile_linear(values: impl IntoIterator<Item = f64>, q: f64) -> f64 {
    let mut v: Vec<f64> = values.into_iter().collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    linear_in_sorted(&v, q)
}

fn linear_in_sorted(sorted: &[f64], q: f64) -> f64 {
    let x = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (x - lo as f64)
}

/// Quartiles and whiskers for a box plot: (min, q1, median, q3, max), each
/// [`quantile_linear`].
pub fn five_numbers(values: &[f64]) -> Option<[f64; 5]> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    Some([0.0, 0.25, 0.5, 0.75, 1.0].map(|q| linear_in_sorted(&v, q)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles_are_values_that_occurred() {
        let v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(quantile_nearest_rank(v, 0.0), 1.0);
        assert_eq!(quantile_nearest_rank(v, 0.5), 3.0);
        assert_eq!(quantile_nearest_rank(v, 0.8), 4.0);
        assert_eq!(quantile_nearest_rank(v, 0.81), 5.0);
        assert_eq!(quantile_nearest_rank(v, 1.0), 5.0);
        let hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile_nearest_rank(hundred.iter().copied(), 0.99), 99.0);
        assert_eq!(quantile_nearest_rank(hundred.iter().copied(), 0.5), 50.0);
        assert!(quantile_nearest_rank([], 0.5).is_nan());
        assert_eq!(
            quantile_nearest_rank([1.0, f64::INFINITY], 1.0),
            f64::INFINITY
        );
    }

    #[test]
    fn linear_quantiles_interpolate_between_ranks() {
        assert_eq!(quantile_linear([4.0, 1.0, 3.0, 2.0], 0.5), 2.5);
        assert_eq!(quantile_linear([1.0, 2.0, 3.0], 0.5), 2.0);
        assert_eq!(quantile_linear([0.0, 10.0], 0.25), 2.5);
        assert_eq!(quantile_linear([7.0], 0.9), 7.0);
        assert!(quantile_linear([], 0.5).is_nan());
        assert_eq!(
            five_numbers(&[1.0, 2.0, 3.0, 4.0, 5.0]),
            Some([1.0, 2.0, 3.0, 4.0, 5.0])
        );
    }

    #[test]
    fn goal_steps_measure_each_moved_dof_until_the_next_goal() {
        // x steps 0 → 1 at t = 0 (first-order response, τ = 1 s); yaw steps across ±π at 10 s.
        let mut samples = Vec::new();
        for k in 0..=2000 {
            let t = f64::from(k) * 0.01;
            let x = if t < 10.0 { 1.0 - (-t).exp() } else { 1.0 };
            let yaw = if t < 10.0 {
                3.0
            } else {
                wrap_angle(3.0 + 0.5 * (1.0 - (-(t - 10.0)).exp()))
            };
            samples.push(PoseSample {
                t_s: t,
                eta: Eta::new(x, 0.0, 10.0, 0.0, 0.0, yaw),
            });
        }
        let changes = [
            GoalChange {
                t_s: 0.0,
                from: Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, 3.0),
                to: Eta::new(1.0, 0.0, 10.0, 0.0, 0.0, 3.0),
            },
            GoalChange {
                t_s: 10.0,
                from: samples[1000].eta,
                to: Eta::new(1.0, 0.0, 10.0, 0.0, 0.0, wrap_angle(3.5)),
            },
        ];
        let steps = goal_steps(&samples, &changes);
        assert_eq!(steps.len(), 2, "{steps:?}");
        let (x, yaw) = (&steps[0], &steps[1]);
        assert_eq!((x.dof, yaw.dof), (Dof::Surge, Dof::Yaw));
        // 2 % band of 1 − e^(−t): t = ln 50 = 3.912 s (sampled at 10 ms).
        let ts = x.metrics.settling_time_s.unwrap();
        assert!((ts - 50f64.ln()).abs() < 0.011, "{ts}");
        assert!((x.duration_s - 9.99).abs() < 1e-9);
        assert!((yaw.metrics.settling_time_s.unwrap() - 50f64.ln()).abs() < 0.011);
        assert!(
            yaw.metrics.overshoot_pct.abs() < 1e-9,
            "the short turn, no wrap jump"
        );
    }

    #[test]
    fn settling_is_last_entry_into_band() {
        let t: Vec<f64> = (0..8).map(f64::from).collect();
        // Step 0 → 1: overshoots to 1.3, re-enters the ±0.02 band at t = 5 for good.
        let y = [0.0, 0.8, 1.3, 0.99, 0.95, 1.01, 0.995, 1.0];
        let m = step_metrics(&t, &y, 0.0, 1.0, SETTLING_BAND);
        assert_eq!(m.settling_time_s, Some(5.0));
        assert!((m.overshoot_pct - 30.0).abs() < 1e-9);
        assert_eq!(m.steady_state_error, 0.0);
    }

    #[test]
    fn ending_outside_the_band_is_not_settled() {
        let t = [0.0, 1.0, 2.0];
        let m = step_metrics(&t, &[0.0, 0.5, 0.9], 0.0, 1.0, SETTLING_BAND);
        assert_eq!(m.settling_time_s, None);
        assert!(!m.settled());
        assert!((m.steady_state_error - 0.1).abs() < 1e-12);
        assert_eq!(m.overshoot_pct, 0.0);
    }

    #[test]
    fn negative_steps_measure_overshoot_downwards() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let m = step_metrics(&t, &[0.0, -0.6, -0.55, -0.5], 0.0, -0.5, SETTLING_BAND);
        assert!((m.overshoot_pct - 20.0).abs() < 1e-9);
        assert_eq!(m.settling_time_s, Some(3.0));
    }

    #[test]
    fn mean_std_and_quartiles() {
        let s = MeanStd::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - 1.2909944487358056).abs() < 1e-12);
        assert_eq!(
            five_numbers(&[4.0, 1.0, 3.0, 2.0, 5.0]),
            Some([1.0, 2.0, 3.0, 4.0, 5.0])
        );
    }
}
