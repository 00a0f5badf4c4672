//! Closed-loop step responses against the thesis (§6.2, Table 6.3).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::Vector3;
use tether_autopilot::experiments::{Scenario, StepRun, six_steps};
use tether_autopilot::{ControllerKind, ControllerSpec, LoopConfig};
use tether_plant::{Dof, Params};

fn steps(kind: ControllerKind, current: f64) -> Vec<StepRun> {
    let scenario = Scenario::in_current(Params::bluerov2_heavy(), Vector3::repeat(current));
    six_steps(
        &ControllerSpec::thesis(kind),
        &LoopConfig::default(),
        &scenario,
        120.0,
        false,
    )
    .unwrap()
}

fn settling(r: &StepRun) -> f64 {
    r.metrics
        .settling_time_s
        .unwrap_or_else(|| panic!("{} did not settle: {:?}", r.dof, r.metrics))
}

#[test]
fn linear_pid_reproduces_table_6_3() {
    let runs = steps(ControllerKind::Linear, 0.0);
    // Surge and sway: within 15 % of the thesis settling time and 3 points of its overshoot.
    for (dof, ts, os) in [(Dof::Surge, 36.0, 28.69), (Dof::Sway, 41.0, 30.68)] {
        let r = &runs[dof.index()];
        let t = settling(r);
        assert!(
            (t - ts).abs() <= 0.15 * ts,
            "{dof}: settling {t} s vs thesis {ts} s"
        );
        assert!(
            (r.metrics.overshoot_pct - os).abs() <= 3.0,
            "{dof}: overshoot {} % vs thesis {os} %",
            r.metrics.overshoot_pct
        );
    }
    // Heave, roll, pitch: slow (≈50 s in the thesis: the integrator removes the buoyancy and
    // restoring offsets) and without overshoot.
    for dof in [Dof::Heave, Dof::Roll, Dof::Pitch] {
        let r = &runs[dof.index()];
        let t = settling(r);
        assert!((40.0..65.0).contains(&t), "{dof}: settling {t} s");
        assert!(
            r.metrics.overshoot_pct < 0.5,
            "{dof}: overshoot {} %",
            r.metrics.overshoot_pct
        );
    }
    // Yaw: fastest of the linear responses, small overshoot (thesis 16 s, 6.6 %).
    let yaw = &runs[Dof::Yaw.index()];
    assert!(
        settling(yaw) < 20.0 && (3.0..12.0).contains(&yaw.metrics.overshoot_pct),
        "{yaw:?}"
    );
}

#[test]
fn model_based_beats_linear_as_in_the_thesis() {
    let lin = steps(ControllerKind::Linear, 0.0);
    let mb = steps(ControllerKind::ModelBased, 0.0);
    for d in Dof::ALL {
        let (l, m) = (&lin[d.index()], &mb[d.index()]);
        assert!(
            settling(m) < settling(l),
            "{d}: model-based {} s vs linear {} s",
            settling(m),
            settling(l)
        );
        assert!(
            m.metrics.steady_state_error < 0.02 * m.size,
            "{d}: {:?}",
            m.metrics
        );
    }
    for d in [Dof::Surge, Dof::Sway] {
        let (l, m) = (&lin[d.index()], &mb[d.index()]);
        assert!(
            m.metrics.overshoot_pct < l.metrics.overshoot_pct,
            "{d}: overshoot {} % vs {} %",
            m.metrics.overshoot_pct,
            l.metrics.overshoot_pct
        );
    }
    // λ = 1: translations settle in about 10 s, rotations in about 4.5 s, < 1 % overshoot.
    for d in Dof::ALL {
        let m = &mb[d.index()];
        let limit = if d.is_rotation() { 6.0 } else { 13.0 };
        assert!(
            settling(m) < limit && m.metrics.overshoot_pct < 1.0,
            "{d}: {:?}",
            m.metrics
        );
    }
}

#[test]
fn model_based_settles_every_dof_in_a_quarter_metre_per_second_current() {
    let mb = steps(ControllerKind::ModelBased, 0.25);
    for r in &mb {
        let t = settling(r);
        assert!(t < 15.0, "{}: {t} s", r.dof);
    }
    // The linear PID still settles at 0.25 m/s, but far slower and with large overshoot (§6.3.2).
    let lin = steps(ControllerKind::Linear, 0.25);
    let surge = &lin[Dof::Surge.index()];
    assert!(
        settling(surge) > 50.0 && surge.metrics.overshoot_pct > 50.0,
        "{:?}",
        surge.metrics
    );
}

#[test]
fn the_accuracy_sized_plant_step_keeps_every_thesis_step_figure_of_the_1_ms_step() {
    let default = LoopConfig::default();
    assert_eq!(
        default.plant_dt_s,
        tether_plant::simulator::accurate_dt_s(
            &Params::bluerov2_heavy(),
            default.controller_dt_s(),
            tether_plant::simulator::PLANT_STEP_TOLERANCE
        ),
        "the default is what the error bound picks for the thesis vehicle"
    );
    let fine = LoopConfig {
        plant_dt_s: 0.001,
        ..default
    };
    for kind in ControllerKind::THESIS {
        let spec = ControllerSpec::thesis(kind);
        let a = six_steps(&spec, &default, &Scenario::nominal(), 120.0, false).unwrap();
        let b = six_steps(&spec, &fine, &Scenario::nominal(), 120.0, false).unwrap();
        for (x, y) in a.iter().zip(&b) {
            let (tx, ty) = (
                x.metrics.settling_time_s.unwrap(),
                y.metrics.settling_time_s.unwrap(),
            );
            assert!(
                (tx - ty).abs() <= 0.01 + 1e-9,
                "{kind} {:?}: {tx} vs {ty}",
                x.dof
            );
            let (ox, oy) = (x.metrics.overshoot_pct, y.metrics.overshoot_pct);
            assert!((ox - oy).abs() <= 0.01, "{kind} {:?}: {ox} vs {oy}", x.dof);
        }
    }
}
