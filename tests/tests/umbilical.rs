//! Issue #33's umbilical in the closed loop: station keeping on Blue Robotics' Fathom tether in
//! a 0.3 m/s current, the node-count convergence of the pull on the vehicle in that case, and
//! the same seed giving the same bits with a cable.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::Vector3;
use tether_autopilot::experiments::{StationSpec, StationTrial, station_keeping_trial};
use tether_autopilot::{ControllerKind, ControllerSpec, LoopConfig};
use tether_plant::Params;
use tether_plant::cable::{CableParams, TetherSpec};

/// One trial of the station-keeping study in a horizontal 0.3 m/s current (the current not
/// told, ±10 % hydrodynamics), sliding mode, on `cable` (None: none) to the surface above the
/// start, judged over the last 5 s of `seconds` (as the study: 40–45 s).
fn hold(cable: Option<CableParams>, trial: usize, seconds: f64) -> StationTrial {
    hold_to(cable, None, trial, seconds)
}

/// [`hold`] with the cable's anchor at `anchor` (NED) instead.
fn hold_to(
    cable: Option<CableParams>,
    anchor: Option<Vector3<f64>>,
    trial: usize,
    seconds: f64,
) -> StationTrial {
    let spec = StationSpec {
        horizontal_current_m_s: Some(0.3),
        seconds,
        check_from_s: seconds - 5.0,
        ..StationSpec::DEFAULT
    };
    let cfg = LoopConfig {
        tether: cable.map(|c| TetherSpec {
            anchor_ned_m: anchor,
            ..TetherSpec::to_surface(c, Vector3::new(-0.2, 0.0, 0.0))
        }),
        ..LoopConfig::default()
    };
    let ctrl = ControllerSpec::thesis(ControllerKind::SlidingMode);
    station_keeping_trial(&ctrl, &cfg, &Params::bluerov2_heavy(), &spec, trial).unwrap()
}

fn fathom(length_m: f64, segments: usize) -> CableParams {
    CableParams {
        segments,
        ..CableParams::fathom(length_m)
    }
}

/// The spread of `pulls`: largest over smallest, less one.
fn spread(pulls: &[f64]) -> f64 {
    let (lo, hi) = pulls
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    hi / lo - 1.0
}

#[test]
fn the_pull_on_the_vehicle_converges_with_node_count_while_keeping_station() {
    // 25 m to the boat above (2.5, 1.25, 0.625 m segments), steady after 200 s: the cable
    // streams down-current in a bight and pulls ≈ 1.2 N (its buoyancy and its drag).
    let above: Vec<f64> = [10, 20, 40]
        .iter()
        .map(|&n| {
            hold(Some(fathom(25.0, n)), 0, 240.0)
                .mean_tether_pull_n
                .unwrap()
        })
        .collect();
    // 50 m to a boat 20 m away (5, 2.5, 1.25 m segments): ≈ 2.8 N.
    let off: Vec<f64> = [10, 20, 40]
        .iter()
        .map(|&n| {
            let anchor = Some(Vector3::new(-20.0, 0.0, 0.0));
            hold_to(Some(fathom(50.0, n)), anchor, 0, 240.0)
                .mean_tether_pull_n
                .unwrap()
        })
        .collect();
    eprintln!("mean pull with 10, 20, 40 segments: boat above {above:?} N, 20 m off {off:?} N");
    assert!(above.iter().all(|p| (1.0..1.5).contains(p)), "{above:?}");
    assert!(off.iter().all(|p| (2.5..3.2).contains(p)), "{off:?}");
    assert!(spread(&above) < 0.05, "within 5 % of each other: {above:?}");
    assert!(spread(&off) < 0.05, "within 5 % of each other: {off:?}");
}

#[test]
fn sliding_mode_keeps_station_on_50_m_of_fathom_and_spends_thrust_on_it() {
    let free = hold(None, 3, 45.0);
    let tethered = hold(Some(CableParams::fathom(50.0)), 3, 45.0);
    eprintln!("no cable: {free:?}\n50 m:     {tethered:?}");
    assert_eq!(free.current_ned_m_s, tethered.current_ned_m_s);
    assert!(tethered.passed, "{tethered:?}");
    assert!(
        tethered.mean_thrust_n > free.mean_thrust_n + 0.5 * tethered.mean_tether_pull_n.unwrap(),
        "the thrusters carry the cable's pull: {} N vs {} N",
        tethered.mean_thrust_n,
        free.mean_thrust_n
    );
}

#[test]
fn a_tethered_trial_is_the_same_bits_for_the_same_seed() {
    let a = hold(Some(CableParams::fathom(25.0)), 1, 45.0);
    let b = hold(Some(CableParams::fathom(25.0)), 1, 45.0);
    assert_eq!(a, b);
    assert!(a.mean_tether_pull_n.unwrap() > 0.0);
}
