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
