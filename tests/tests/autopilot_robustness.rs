//! Monte Carlo and current-sweep experiments (§6.3) through the console's parallel runners.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use tether_autopilot::experiments::{CurrentEstimate, McScenario};
use tether_autopilot::{ControllerKind, ControllerSpec, LoopConfig};
use tether_console::experiment::{Bar, Setup, mc_json, run_montecarlo, run_sweep};
use tether_plant::Params;

fn setup(kind: ControllerKind, threads: usize) -> Setup {
    Setup {
        plant: Params::bluerov2_heavy(),
        spec: ControllerSpec::thesis(kind),
        cfg: LoopConfig::default(),
        threads,
    }
}

fn mc(scenario: McScenario, threads: usize, seed: u64) -> tether_console::experiment::McResult {
    let s = setup(ControllerKind::ModelBased, threads);
    run_montecarlo(
        &s,
        scenario,
        CurrentEstimate::True,
        6,
        seed,
        20.0,
        &Bar::hidden(),
    )
    .unwrap()
}

#[test]
fn monte_carlo_statistics_do_not_depend_on_the_thread_count() {
    for scenario in [McScenario::Both, McScenario::Current] {
        let one = mc(scenario, 1, 42);
        assert_eq!(mc_json(&one, 0.0), mc_json(&mc(scenario, 2, 42), 0.0));
        // And the trials really differ from each other (the seed reaches the plant).
        let surge = &one.dofs[0].1;
        assert!(
            surge.overshoot_pct.std > 0.0 || surge.steady_state_error.std > 0.0,
            "{surge:?}"
        );
        assert_ne!(mc_json(&one, 0.0), mc_json(&mc(scenario, 2, 43), 0.0));
    }
}

#[test]
fn model_uncertainty_spreads_the_linear_pid_little() {
    // §6.3.1: ±10 % hydrodynamics changes the responses by about 1.5 % at most.
    let r = run_montecarlo(
        &setup(ControllerKind::Linear, 2),
        McScenario::Uncertainty,
        CurrentEstimate::True,
        10,
        7,
        60.0,
        &Bar::hidden(),
    )
    .unwrap();
    for (name, st) in &r.dofs {
        assert_eq!(st.unsettled, 0, "{name}");
        assert!(
            st.settling_time_s.std < 0.05 * st.settling_time_s.mean,
            "{name}: {:?}",
            st.settling_time_s
        );
    }
}

#[test]
fn model_based_sweep_limit_is_at_least_twice_the_linear_one() {
    let (lin, lin_levels) = run_sweep(
        &setup(ControllerKind::Linear, 2),
        0.1,
        120.0,
        3.0,
        None,
        &Bar::hidden(),
    )
    .unwrap();
    let (mb, mb_levels) = run_sweep(
        &setup(ControllerKind::ModelBased, 2),
        0.1,
        120.0,
        3.0,
        None,
        &Bar::hidden(),
    )
    .unwrap();
    assert!(
        (0.2..=0.5).contains(&lin),
        "linear limit {lin} m/s (thesis 0.4)"
    );
    assert!(
        mb >= 2.0 * lin,
        "model-based limit {mb} m/s vs linear {lin} m/s"
    );
    // Both sweeps end at a failing level, right after the limit.
    assert!(!lin_levels.last().unwrap().settled && !mb_levels.last().unwrap().settled);
    assert!((mb_levels.last().unwrap().current_m_s - mb - 0.1).abs() < 1e-9);
    // The model-based limit is the thruster limit: its failing level saturates a thruster.
    assert!(
        mb_levels
            .last()
            .unwrap()
            .runs
            .iter()
            .any(|r| r.saturated_s > 1.0)
    );
}
