use super::*;
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller::ControllerKind;
use crate::controller_spec::ControllerSpec;
use crate::reference::{HoldMask, Reference};
use tether_plant::Eta;
use tether_plant::sensors::{Reading, Sample};

fn eta0() -> Eta {
    Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.4)
}

/// A station-keeping loop flown on the truth with a navigator riding along (the filter sees
/// the vehicle but does not steer it), in `current`, for `seconds`; calls `each` every tick.
fn ride_along(
    current: Vector3<f64>,
    seconds: f64,
    seed: u64,
    each: impl FnMut(f64, &Navigator, &State),
) -> Navigator {
    ride_along_with(current, seconds, seed, &[], each)
}

/// [`ride_along`] with instrument outages (sensor, from s, for s).
fn ride_along_with(
    current: Vector3<f64>,
    seconds: f64,
    seed: u64,
    outages: &[(SensorKind, f64, f64)],
    mut each: impl FnMut(f64, &Navigator, &State),
) -> Navigator {
    let spec = ControllerSpec::thesis(ControllerKind::SlidingMode);
    let plant = spec.model.with_uncertainty(0.1, seed);
    let mut lp = ClosedLoop::new(
        plant.clone(),
        Environment::with_current(current),
        State::at_rest(&eta0()),
        &spec,
        &LoopConfig::default(),
        Vector3::zeros(),
    )
    .unwrap();
    let nav_spec = NavigationSpec::ekf(SensorSuite::full()).unwrap();
    let mut nav = Navigator::new(&nav_spec, &plant, &spec.model, lp.state(), 0.0, seed);
    for (k, from, dur) in outages {
        nav.set_outage(*k, *from, *dur);
    }
    nav.start(0.0, lp.state(), lp.env());
    let reference = Reference::hold(eta0());
    for _ in 0..(seconds * 100.0) as usize {
        let tau = lp
            .tick(&reference, &HoldMask::ALL, &Vector6::zeros())
            .unwrap()
            .tau_achieved;
        nav.tick(0.01, &tau, lp.t_s(), lp.state(), lp.env());
        each(lp.t_s(), &nav, lp.state());
    }
    nav
}

#[test]
fn the_filter_converges_on_position_attitude_and_current_while_holding_station() {
    let current = Vector3::new(0.3, -0.1, 0.0);
    let (mut n, mut pos2, mut att2) = (0usize, 0.0, 0.0);
    let nav = ride_along(current, 90.0, 3, |t, nav, truth| {
        if t >= 30.0 {
            let e = nav.ekf();
            pos2 += (e.state().position_ned_m - truth.position_ned_m).norm_squared();
            att2 += (e.state().ned_from_body.inverse() * truth.ned_from_body)
                .scaled_axis()
                .norm_squared();
            n += 1;
        }
    });
    let pos_rms = (pos2 / n as f64).sqrt();
    let att_rms = (att2 / n as f64).sqrt();
    let c_err = (nav.ekf().current_ned_m_s() - current).norm();
    eprintln!(
        "position RMS {pos_rms:.4} m, attitude RMS {att_rms:.4} rad, current error {c_err:.4} m/s"
    );
    assert!(pos_rms <= 0.05, "position RMS {pos_rms}");
    assert!(att_rms <= 0.01, "attitude RMS {att_rms}");
    assert!(c_err <= 0.03, "current error {c_err}");
}

#[test]
fn nees_and_nis_stay_inside_their_chi2_bounds_over_a_hold() {
    let (mut n, mut sp, mut sa, mut sv) = (0usize, 0.0, 0.0, 0.0);
    let nav = ride_along(Vector3::new(0.2, 0.2, 0.0), 60.0, 5, |t, nav, truth| {
        if t >= 10.0 {
            let ne = nav.ekf().nees(truth);
            sp += ne.position;
            sa += ne.attitude;
            sv += ne.velocity;
            n += 1;
        }
    });
    let (p, a, v) = (sp / n as f64, sa / n as f64, sv / n as f64);
    eprintln!("mean NEES position {p:.2}, attitude {a:.2}, velocity {v:.2} (3 when consistent)");
    for (name, x) in [("position", p), ("attitude", a), ("velocity", v)] {
        assert!(x > 0.3 && x < 9.0, "{name} NEES {x}");
    }
    for k in ekf::Channel::ALL {
        let s = nav.ekf().stats()[k.index()];
        let m = s.mean_nis();
        eprintln!(
            "{}: fused {} rejected {} mean NIS {m:.2} (dof {})",
            k.name(),
            s.fused,
            s.rejected,
            s.dof
        );
        assert!(s.fused > 0, "{}", k.name());
        assert!(m < 3.0 * s.dof as f64, "{} NIS {m}", k.name());
    }
}

#[test]
fn a_ten_sigma_outlier_fix_is_rejected_and_counted() {
    let spec = ControllerSpec::thesis(ControllerKind::SlidingMode);
    let truth = State::at_rest(&eta0());
    let nav_spec = NavigationSpec::ekf(SensorSuite::full()).unwrap();
    let mut nav = Navigator::new(&nav_spec, &spec.model, &spec.model, &truth, 0.0, 1);
    let env = Environment::default();
    nav.start(0.0, &truth, &env);
    let hover = spec
        .model
        .hydrostatics()
        .restoring(&truth.ned_from_body.to_rotation_matrix());
    for k in 1..=2000 {
        nav.tick(0.01, &hover, k as f64 * 0.01, &truth, &env);
    }
    let before = nav.ekf().stats()[ekf::Channel::Usbl.index()];
    let p = nav.ekf().state().position_ned_m;
    let mut ekf = nav.ekf().clone();
    let fix = Sample {
        taken_s: 20.0,
        reading: Reading::Usbl {
            position_ned_m: truth.position_ned_m + Vector3::new(1.3, 0.0, 0.0),
            sigma_m: 0.13,
        },
    };
    assert!(matches!(ekf.update(&fix), Fusion::Rejected { nis, dof: 3 } if nis > 21.1));
    assert_eq!(
        ekf.stats()[ekf::Channel::Usbl.index()].rejected,
        before.rejected + 1
    );
    assert_eq!(ekf.state().position_ned_m, p);
    // A 1σ fix is fused.
    let fix = Sample {
        taken_s: 20.0,
        reading: Reading::Usbl {
            position_ned_m: truth.position_ned_m + Vector3::new(0.13, 0.0, 0.0),
            sigma_m: 0.13,
        },
    };
    assert!(matches!(ekf.update(&fix), Fusion::Fused { .. }));
}

#[test]
fn navigation_needs_an_imu_a_depth_sensor_and_a_compass() {
    assert!(matches!(
        NavigationSpec::ekf(SensorSuite::truth()),
        Err(NavigationError::NoSensors(_))
    ));
    let mut s = SensorSuite::full();
    s.compass = None;
    let e = NavigationSpec::ekf(s).unwrap_err().to_string();
    assert!(e.contains("no compass"), "{e}");
    assert!(NavigationSpec::ekf(SensorSuite::no_position()).is_ok());
    assert_eq!(NavigationKind::parse("ekf"), Some(NavigationKind::Ekf));
    assert_eq!(NavigationKind::parse("gps"), None);
}

#[test]
fn a_usbl_outage_dead_reckons_on_the_dvl_and_the_fix_brings_the_error_back_within_5_s() {
    let current = Vector3::new(0.3, -0.1, 0.0);
    let (mut sigma_30, mut sigma_40, mut err_in, mut err_after) = (0.0, 0.0, 0.0f64, 0.0f64);
    let mut before = 0.0f64;
    ride_along_with(
        current,
        60.0,
        3,
        &[(SensorKind::Usbl, 30.0, 10.0)],
        |t, nav, truth| {
            let e = nav.ekf();
            let err = (e.state().position_ned_m - truth.position_ned_m).norm();
            if (20.0..30.0).contains(&t) {
                before = before.max(err);
            }
            if (t - 30.0).abs() < 0.005 {
                sigma_30 = e.horizontal_sigma_m();
            }
            if (t - 40.0).abs() < 0.005 {
                sigma_40 = e.horizontal_sigma_m();
            }
            if (30.0..40.5).contains(&t) {
                err_in = err_in.max(err);
            }
            if t >= 45.5 {
                err_after = err_after.max(err);
            }
        },
    );
    eprintln!(
        "σ_h {sigma_30:.3} → {sigma_40:.3} m over the outage; worst error before {before:.3}, in {err_in:.3}, from 5 s after the first fix {err_after:.3} m"
    );
    // A holding vehicle dead-reckons on a DVL with almost no drift: σ grows, slowly.
    assert!(sigma_40 > sigma_30, "σ must grow: {sigma_30} → {sigma_40}");
    assert!(
        err_in < 0.15,
        "dead reckoning on the DVL drifted {err_in} m"
    );
    // The first fix after the outage is taken at 40 s and arrives at 40.5 s.
    assert!(
        err_after < 0.08,
        "error {err_after} m 5 s after the fix returned"
    );
}

#[test]
fn bottom_lock_lost_for_20_s_the_hold_coasts_on_the_model_and_nothing_jumps_when_it_returns() {
    let current = Vector3::new(0.3, -0.1, 0.0);
    let (mut last, mut jump_at_return, mut err_in) = (Vector3::zeros(), 0.0f64, 0.0f64);
    let mut vel_err = 0.0f64;
    ride_along_with(
        current,
        70.0,
        3,
        &[(SensorKind::Dvl, 30.0, 20.0)],
        |t, nav, truth| {
            let e = nav.ekf();
            let p = e.state().position_ned_m;
            // Lock returns at 50 s; the next USBL fix lands at 50.5 s (and may pull the
            // dead-reckoned estimate back, as it should).
            if (49.99..50.45).contains(&t) {
                jump_at_return = jump_at_return.max((p - last).norm());
            }
            last = p;
            if (30.0..50.0).contains(&t) {
                err_in = err_in.max((p - truth.position_ned_m).norm());
                vel_err = vel_err.max((e.nu() - truth.nu).fixed_rows::<3>(0).norm());
            }
        },
    );
    eprintln!(
        "DVL out 20 s: worst position error {err_in:.3} m, velocity error {vel_err:.4} m/s, largest step of p̂ when lock returns {jump_at_return:.4} m"
    );
    assert!(err_in < 0.25, "{err_in}");
    assert!(vel_err < 0.03, "{vel_err}");
    // The regained DVL is blended in: one tick moves the estimate by under 2.5 mm (2.2 since
    // issue #46's process noise, 1.5 before; a 4× stronger blend changed it by 0.05 mm, so the
    // step is not the DVL's first update).
    assert!(jump_at_return < 0.0025, "{jump_at_return}");
}

#[test]
fn alignment_in_a_strong_current_starts_from_the_current_the_hold_thrust_explains() {
    // Regression: aligned from a zero current in 0.6 m/s, the filter linearised the quadratic
    // drag where it has no slope, the velocity left the DVL's gate (193 rejections, 10 resets)
    // and a station-keep trial ran 2.5 m off.
    let mut spec = ControllerSpec::thesis(ControllerKind::SlidingMode);
    spec.navigation = NavigationSpec::ekf(SensorSuite::full()).unwrap();
    let current = Vector3::new(0.52, 0.28, 0.01);
    let lp = ClosedLoop::new(
        spec.model.with_uncertainty(0.1, 66),
        Environment::with_current(current),
        State::at_rest(&eta0()),
        &spec,
        &LoopConfig::default(),
        Vector3::zeros(),
    )
    .unwrap();
    let e = lp.navigator().unwrap().ekf();
    let err = (e.current_ned_m_s() - current).norm();
    let dvl = e.stats()[ekf::Channel::Dvl.index()];
    eprintln!(
        "after 30 s of alignment: current error {err:.4} m/s, DVL rejected {}",
        dvl.rejected
    );
    assert!(err < 0.05, "{err}");
    assert_eq!(dvl.rejected, 0);
    assert_eq!(dvl.resets, 0);
    assert!(!e.dead_reckoning_on_model());
}

#[test]
fn current_from_hold_finds_strong_and_vertical_currents() {
    // Issue #32's moves trial 1: a 1.38 m/s current with −1.15 m/s vertical. The undamped
    // Newton step from zero overshot to 9 m/s (no estimate at all; the filter, started at zero
    // current, then gated its DVL out for good and drifted 5 m between USBL fixes).
    let model = Params::bluerov2_heavy();
    let mut eta = eta0();
    eta[2] = 12.0;
    eta[5] = -2.21;
    for c in [
        Vector3::new(-0.5497, -0.5334, -1.1525),
        Vector3::new(0.978, -0.900, -0.254),
        Vector3::new(1.4, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.05, -0.02, 0.0),
    ] {
        let tau = tether_plant::hold_wrench(&model, &eta, &c);
        let mut ekf = Ekf::new(
            model.clone(),
            SensorSuite::full(),
            EkfTuning::default(),
            &State::at_rest(&eta),
            0.0,
        );
        let found = ekf.initialise_current_from_hold(&tau).unwrap();
        assert!((found - c).norm() < 1e-6, "{c:?}: found {found:?}");
        assert_eq!(ekf.current_ned_m_s(), &found);
    }
}
