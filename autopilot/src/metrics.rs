//! Step-response and robustness metrics (thesis §6.2.3, §6.3).

use serde::{Deserialize, Serialize};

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

/// Quartiles and whiskers for a box plot: (min, q1, median, q3, max), linear interpolation.
pub fn five_numbers(values: &[f64]) -> Option<[f64; 5]> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
        v[lo] + (v[hi] - v[lo]) * (x - lo as f64)
    };
    Some([v[0], q(0.25), q(0.5), q(0.75), v[v.len() - 1]])
}

#[cfg(test)]
mod tests {
    use super::*;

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
