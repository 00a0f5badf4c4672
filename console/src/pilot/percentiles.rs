//! Latency figures of a live session (input → command, tick lateness) and of the benches.

use tether_autopilot::metrics::nearest_rank_in_sorted;

/// Percentiles of a sample, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Percentiles {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// Of `samples` (µs).
    pub fn of(mut samples: Vec<f64>) -> Percentiles {
        if samples.is_empty() {
            return Percentiles::default();
        }
        // Up to 10⁷ tick samples: sorted once for the three quantiles.
        samples.sort_by(f64::total_cmp);
        let at = |q: f64| nearest_rank_in_sorted(&samples, q);
        Percentiles {
            n: samples.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        }
    }
}
