//! Flying on estimates: the EKF's consistency over a Monte Carlo, and the autopilot holding,
//! following the thesis path and stepping on the filter's η̂, ν̂ and current estimate instead of
//! the simulator's truth.
#![allow(clippy::unwrap_used)]

use nalgebra::{Vector3, Vector6};
use tether_autopilot::experiments::navigation::{NavResult, NavStudy, run_nav_consistency};
use tether_autopilot::experiments::{
    ExperimentError, MovesSpec, Scenario, Sequential, TrialMap, path_following, run_moves,
    six_steps,
};
use tether_autopilot::navigation::NavigationSpec;
use tether_autopilot::navigation::ekf::Channel;
use tether_autopilot::{
    ClosedLoop, ControllerKind, ControllerSpec, HoldMask, LoopConfig, Reference,
};
use tether_plant::kinematics::wrap_angle;
use tether_plant::sensors::SensorSuite;
use tether_plant::{Environment, Eta, Params, State};

/// A map over `threads` scoped threads, results in index order (as the console's).
struct Threads(usize);

impl TrialMap for Threads {
    fn map<T: Send>(
        &self,
        n: usize,
        f: &(dyn Fn(usize) -> Result<T, ExperimentError> + Sync),
    ) -> Result<Vec<T>, ExperimentError> {
        let chunks: Vec<Vec<usize>> = (0..self.0)
            .map(|k| (k..n).step_by(self.0).collect())
            .collect();
        let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
        let parts: Vec<Vec<(usize, Result<T, ExperimentError>)>> = std::thread::scope(|s| {
            let hs: Vec<_> = chunks
                .iter()
                .map(|c| s.spawn(move || c.iter().map(|&i| (i, f(i))).collect::<Vec<_>>()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (i, r) in parts.into_iter().flatten() {
            out[i] = Some(r?);
        }
        Ok(out.into_iter().map(|x| x.unwrap()).collect())
    }
}

fn on_ekf(kind: ControllerKind, suite: SensorSuite) -> ControllerSpec {
    let mut spec = ControllerSpec::thesis(kind);
    spec.navigation = NavigationSpec::ekf(suite).unwrap();
    spec
}

fn eta0() -> Eta {
    Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.4)
}

#[test]
fn the_navigation_monte_carlo_is_consistent_and_accurate() {
    let spec = on_ekf(ControllerKind::ModelBased, SensorSuite::full());
    let r = run_nav_consistency(
        &spec,
        &LoopConfig::default(),
        &Params::bluerov2_heavy(),
        &NavStudy::DEFAULT,
        &Threads(2),
    )
    .unwrap();
    let (lo, hi) = r.nees_bounds;
    eprintln!(
        "mean NEES position {:.2}, attitude {:.2}, velocity {:.2} (bounds [{lo:.2}, {hi:.2}])",
        r.mean_nees[0], r.mean_nees[1], r.mean_nees[2]
    );
    for k in Channel::ALL {
        let (x, dof, b) = r.mean_nis[k.index()];
        eprintln!(
            "  {:8} NIS {x:.2} of {dof} [{:.2}, {:.2}], rejected {}, resets {}",
            k.name(),
            b.0,
            b.1,
            r.rejected[k.index()],
            r.resets[k.index()]
        );
    }
    eprintln!(
        "  position RMS {:.4} m, attitude RMS {:.4} rad, worst current error {:.4} m/s",
        r.position_rms_m, r.attitude_rms_rad, r.worst_current_error_m_s
    );
    // Position: inside the 95 % interval of a 50-trial mean of χ²(3).
    assert!(
        r.mean_nees[0] > lo && r.mean_nees[0] < hi,
        "NEES position: {:?}",
        r.mean_nees
    );
    // Attitude: never overconfident. Since issue #46 it is conservative (1.69 at 0.3 m/s), in
    // this loop only: flown by the thesis model-based PID the true tilt error is half what it
    // is with the filter riding along on the truth (2.0 against 4.1 mrad RMS at a still-water
    // hold, σ ≈ 3.4 either way; with the sliding mode flying, 3.46 against 3.51), information
    // the loop adds that the filter does not model (issue #46's note).
    assert!(
        r.mean_nees[1] < hi && r.mean_nees[1] > 0.65 * lo,
        "NEES attitude: {:?}",
        r.mean_nees
    );
    // Velocity: never overconfident; conservative by at most 10 % below the interval (the
    // model's acceleration and wrench-change noise is sized for the maneuvers).
    assert!(
        r.mean_nees[2] < hi && r.mean_nees[2] > 0.9 * lo,
        "NEES velocity: {:?}",
        r.mean_nees
    );
    // Each sensor's innovations match their covariance (the gyro is the filter's input: it
    // has none, and its samples are counted).
    assert!(r.mean_nis[Channel::Gyro.index()].0.is_nan());
    assert!(
        r.trials
            .iter()
            .all(|t| t.nis[Channel::Gyro.index()].1 > 4000)
    );
    for k in [
        Channel::Depth,
        Channel::Accel,
        Channel::Compass,
        Channel::Dvl,
        Channel::Usbl,
    ] {
        let (x, _, (lo, hi)) = r.mean_nis[k.index()];
        assert!(
            x > lo && x < hi,
            "{} NIS {x} outside [{lo}, {hi}]",
            k.name()
        );
    }
    assert!(r.position_rms_m <= 0.05, "{}", r.position_rms_m);
    assert!(r.attitude_rms_rad <= 0.01, "{}", r.attitude_rms_rad);
    assert!(
        r.worst_current_error_m_s <= 0.03,
        "{}",
        r.worst_current_error_m_s
    );
}

/// Issue #46's measuring stick: the moves study (random moves up to 3 m and 180° in untold
/// currents up to 1.4 m/s, ±20 % hydrodynamics) on the EKF's estimate settles as on the truth.
#[test]
fn moves_on_estimates_settle_in_strong_untold_currents() {
    let spec = on_ekf(ControllerKind::SlidingMode, SensorSuite::full());
    let plant = Params::bluerov2_heavy();
    let cfg = LoopConfig::default();
    for (max, need) in [(1.4, 97), (1.0, 99)] {
        let study = MovesSpec {
            max_current_m_s: max,
            ..MovesSpec::DEFAULT
        };
        let r = run_moves(&spec, &cfg, &plant, &study, &Threads(2)).unwrap();
        let w = &r.trials[r.worst];
        eprintln!(
            "moves on ekf/full ≤ {max} m/s: {}/100, worst trial {} at {:.3} m / {:.4} rad",
            r.passed, w.trial, w.position_error_m, w.attitude_error_rad
        );
        assert!(r.passed >= need, "{} of 100 at {max} m/s", r.passed);
        // What misses does so by centimetres of position (the USBL-bound estimate), never by
        // attitude (the bias of 0.05–0.2 rad before issue #46).
        assert!(
            r.attitude_error_quantile(1.0) < 0.05,
            "{}",
            r.attitude_error_quantile(1.0)
        );
        assert!(
            r.position_error_quantile(1.0) < 0.4,
            "{}",
            r.position_error_quantile(1.0)
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_navigation_bit_for_bit_on_any_thread_count() {
    let spec = on_ekf(ControllerKind::SlidingMode, SensorSuite::full());
    let study = NavStudy {
        trials: 6,
        seconds: 15.0,
        ..NavStudy::DEFAULT
    };
    let run = |map: &dyn Fn(&NavStudy) -> NavResult| serde_json::to_string(&map(&study)).unwrap();
    let plant = Params::bluerov2_heavy();
    let cfg = LoopConfig::default();
    let one = run(&|s| run_nav_consistency(&spec, &cfg, &plant, s, &Sequential).unwrap());
    let three = run(&|s| run_nav_consistency(&spec, &cfg, &plant, s, &Threads(3)).unwrap());
    assert_eq!(one, three);
    let other = NavStudy { seed: 2, ..study };
    let reseeded = run(&|_| run_nav_consistency(&spec, &cfg, &plant, &other, &Sequential).unwrap());
    assert_ne!(one, reseeded);
}

/// Holds `eta0` for `seconds` in `current` (untold), ±10 % hydrodynamics: RMS and largest true
/// distance from it after 30 s, largest depth and attitude error, and the end's horizontal
/// distance.
fn hold(spec: &ControllerSpec, current: Vector3<f64>, seconds: f64) -> (f64, f64, f64, f64, f64) {
    let plant = spec.model.with_uncertainty(0.1, 5);
    let mut lp = ClosedLoop::new(
        plant,
        Environment::with_current(current),
        State::at_rest(&eta0()),
        spec,
        &LoopConfig::default(),
        Vector3::zeros(),
    )
    .unwrap();
    let r = Reference::hold(eta0());
    let (mut n, mut e2, mut emax, mut dmax, mut amax) = (0.0, 0.0, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..(seconds * 100.0) as usize {
        lp.tick(&r, &HoldMask::ALL, &Vector6::zeros()).unwrap();
        if lp.t_s() >= 30.0 {
            let e = lp.eta() - eta0();
            let d = e.fixed_rows::<3>(0).norm();
            e2 += d * d;
            n += 1.0;
            emax = emax.max(d);
            dmax = dmax.max(e[2].abs());
            for i in 3..6 {
                amax = amax.max(wrap_angle(e[i]).abs());
            }
        }
    }
    let e = lp.eta() - eta0();
    (
        (e2 / n).sqrt(),
        emax,
        dmax,
        amax,
        e.fixed_rows::<2>(0).norm(),
    )
}

#[test]
fn station_keeping_and_the_thesis_path_on_estimates_in_an_untold_current() {
    let current = Vector3::new(0.3, 0.0, 0.0);
    let scenario = |spec: &ControllerSpec| Scenario {
        plant: spec.model.with_uncertainty(0.1, 5),
        env: Environment::with_current(current),
        current_estimate_ned_m_s: Vector3::zeros(),
    };
    for kind in [ControllerKind::SlidingMode, ControllerKind::ModelBasedDob] {
        let truth = ControllerSpec::thesis(kind);
        let ekf = on_ekf(kind, SensorSuite::full());
        let cfg = LoopConfig::default();
        let p_truth = path_following(&truth, &cfg, &scenario(&truth), 0.2, 20.0).unwrap();
        let p_ekf = path_following(&ekf, &cfg, &scenario(&ekf), 0.2, 20.0).unwrap();
        let (h_truth, ..) = hold(&truth, current, 90.0);
        let (h_rms, h_max, ..) = hold(&ekf, current, 90.0);
        eprintln!(
            "{}: path cross-track RMS truth {:.4} m, ekf {:.4} m (max {:.4}); hold RMS truth {h_truth:.4} m, ekf {h_rms:.4} m (max {h_max:.4})",
            kind.name(),
            p_truth.rms_cross_track_m,
            p_ekf.rms_cross_track_m,
            p_ekf.max_cross_track_m
        );
        // On estimates the errors are the estimate's (USBL σ 0.1 m averaged with the DVL):
        // a couple of centimetres, against millimetres on the truth.
        assert!(p_ekf.rms_cross_track_m <= 2.0 * p_truth.rms_cross_track_m.max(0.02));
        assert!(h_rms <= 0.03 && h_max <= 0.06, "{h_rms} {h_max}");
    }
}

#[test]
fn table_6_3_steps_still_settle_on_estimates() {
    let truth = six_steps(
        &ControllerSpec::thesis(ControllerKind::ModelBased),
        &LoopConfig::default(),
        &Scenario::nominal(),
        30.0,
        false,
    )
    .unwrap();
    let ekf = six_steps(
        &on_ekf(ControllerKind::ModelBased, SensorSuite::full()),
        &LoopConfig::default(),
        &Scenario::nominal(),
        30.0,
        false,
    )
    .unwrap();
    for (t, e) in truth.iter().zip(&ekf) {
        let (ts, es) = (
            t.metrics.settling_time_s.unwrap(),
            e.metrics.settling_time_s.unwrap_or(f64::NAN),
        );
        eprintln!(
            "{:?}: settles in {ts:.2} s on the truth, {es:.2} s on ekf/full",
            t.dof
        );
        assert!(es.is_finite(), "{:?} did not settle on estimates", e.dof);
        if t.dof.is_rotation() {
            // Attitude is estimated to milliradians: the same response.
            assert!((es - ts).abs() < 0.5, "{:?}: {ts} vs {es}", t.dof);
        } else {
            // The ±2 cm band is near the position estimate's own error: it settles later.
            assert!(es < 25.0, "{:?}: {es}", t.dof);
        }
    }
}

#[test]
fn without_position_fixes_depth_and_attitude_hold_and_the_position_drifts_slowly() {
    let spec = on_ekf(ControllerKind::SlidingMode, SensorSuite::no_position());
    let (rms, _max, depth, att, drift) = hold(&spec, Vector3::new(0.3, 0.0, 0.0), 120.0);
    eprintln!(
        "no-position, 120 s in 0.3 m/s: depth within {depth:.4} m, attitude within {att:.4} rad, position RMS {rms:.4} m, drift at 120 s {drift:.4} m (DVL dead reckoning)"
    );
    assert!(depth <= 0.05 && att <= 0.02, "{depth} {att}");
    assert!(drift < 0.5, "{drift}");
}
