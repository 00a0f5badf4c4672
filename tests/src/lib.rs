//! Shared helpers for tether's cross-crate integration tests (`tests/tests/*.rs`).

use tether_plant::{Actuation, Environment, Params, SimError, State, step};

/// Initial pose of every thesis simulation (6.12): 10 m deep, level, heading north.
pub use tether_autopilot::experiments::thesis_eta0;

/// Runs the plant open loop for `seconds` with a constant actuation; returns the final state.
pub fn run_open_loop(
    start: &State,
    actuation: &Actuation,
    params: &Params,
    env: &Environment,
    dt_s: f64,
    seconds: f64,
) -> Result<State, SimError> {
    let steps = (seconds / dt_s).round() as u64;
    let mut s = *start;
    for _ in 0..steps {
        s = step(&s, actuation, params, env, dt_s)?;
    }
    Ok(s)
}

/// Positive root of a·x + b·x² = f for a, b, f > 0 (steady speed under linear + quadratic drag).
pub fn drag_balance_speed(a: f64, b: f64, f: f64) -> f64 {
    (-a + (a * a + 4.0 * b * f).sqrt()) / (2.0 * b)
}

/// A [`TrialMap`] on `threads` scoped threads taking indices round-robin from a shared counter
/// (results in index order), so tests can show that statistics do not depend on how the work
/// is spread, without the console's own parallel map.
///
/// [`TrialMap`]: tether_autopilot::experiments::TrialMap
#[derive(Debug, Clone, Copy)]
pub struct Threads(pub usize);

impl tether_autopilot::experiments::TrialMap for Threads {
    // Test helper: a poisoned lock means a trial panicked, which is a failed test anyway.
    #[allow(clippy::expect_used)]
    fn map<T: Send>(
        &self,
        n: usize,
        f: &(dyn Fn(usize) -> Result<T, tether_autopilot::experiments::ExperimentError> + Sync),
    ) -> Result<Vec<T>, tether_autopilot::experiments::ExperimentError> {
        use std::sync::Mutex;
        use std::sync::atomic::{AtomicUsize, Ordering};
        let next = AtomicUsize::new(0);
        let out: Mutex<Vec<(usize, Result<T, _>)>> = Mutex::new(Vec::with_capacity(n));
        std::thread::scope(|s| {
            for _ in 0..self.0.max(1) {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        let r = f(i);
                        out.lock()
                            .expect("no thread panics while holding it")
                            .push((i, r));
                    }
                });
            }
        });
        let mut v = out.into_inner().expect("no thread panicked");
        v.sort_by_key(|(i, _)| *i);
        v.into_iter().map(|(_, r)| r).collect()
    }
}
