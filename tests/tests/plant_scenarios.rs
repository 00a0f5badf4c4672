//! Open-loop scenarios of the plant with known answers (thesis chapters 4–5).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{Vector3, Vector6};
use tether_plant::simulator::relative_velocity;
use tether_plant::{Actuation, Environment, Params, State, Vector8, step};
use tether_tests::{drag_balance_speed, run_open_loop, thesis_eta0};

#[test]
fn free_vehicle_rises_at_terminal_heave_speed_of_net_buoyancy() {
    let p = Params::bluerov2_heavy();
    let s = run_open_loop(
        &State::at_rest(&thesis_eta0()),
        &Actuation::NONE,
        &p,
        &Environment::still(),
        0.001,
        30.0,
    )
    .unwrap();
    // 5.18 w + 36.99 w² = 2 N (Table 5.3, net buoyancy B − W), rising so w < 0.
    let expected = -drag_balance_speed(5.18, 36.99, 2.0);
    assert!((expected + 0.17283).abs() < 1e-4, "root {expected}");
    assert!(
        (s.nu[2] - expected).abs() < 1e-6,
        "w = {}, expected {expected}",
        s.nu[2]
    );
    assert!(
        s.position_ned_m.z < 10.0 - 4.0,
        "depth {}",
        s.position_ned_m.z
    );
    // Pure heave: nothing else moves.
    for i in [0, 1, 3, 4, 5] {
        assert!(s.nu[i].abs() < 1e-9, "nu[{i}] = {}", s.nu[i]);
    }
}

#[test]
fn constant_surge_force_reaches_drag_balance_speed_both_signs() {
    let p = Params::bluerov2_heavy();
    // Below 0.5 m/s only: faster, the Munk moment (Z_ẇ − X_u̇)·u·w of the thesis added masses
    // outgrows the z_g·W restoring moment and open-loop surge is pitch-unstable (see
    // `fast_open_loop_surge_is_pitch_unstable`).
    for force in [-3.0, -1.5, -0.5, 0.5, 1.5, 3.0] {
        // Z = +2 N cancels the net buoyancy so the run is pure surge.
        let tau = Vector6::new(force, 0.0, 2.0, 0.0, 0.0, 0.0);
        let s = run_open_loop(
            &State::at_rest(&thesis_eta0()),
            &Actuation::BodyWrench(tau),
            &p,
            &Environment::still(),
            0.001,
            60.0,
        )
        .unwrap();
        let speed = drag_balance_speed(4.03, 18.18, f64::abs(force));
        let expected = speed.copysign(force);
        assert!(
            (s.nu[0] - expected).abs() < 1e-5,
            "F = {force} N: u = {}, 4.03 u + 18.18 u|u| = F gives {expected}",
            s.nu[0]
        );
        assert!(
            s.nu[2].abs() < 1e-5 && s.nu[4].abs() < 1e-4 && s.eta()[4].abs() < 1e-4,
            "F = {force} N: level surge expected, nu = {:?}",
            s.nu.as_slice()
        );
    }
}

#[test]
fn fast_open_loop_surge_is_pitch_unstable() {
    // Regression guard on the physics of C_A: at 40 N the drag-balance speed is 1.38 m/s, where
    // 9.07·u² ≈ 17 N·m/rad of Munk moment beats 2.26 N·m/rad of restoring moment. The vehicle
    // pitches away instead of surging level (the thesis's printed C_A of 4.44 hides this).
    let p = Params::bluerov2_heavy();
    let tau = Vector6::new(40.0, 0.0, 2.0, 0.0, 0.0, 0.0);
    let s = run_open_loop(
        &State::at_rest(&thesis_eta0()),
        &Actuation::BodyWrench(tau),
        &p,
        &Environment::still(),
        0.001,
        60.0,
    )
    .unwrap();
    assert!(s.eta()[4].abs() > 0.5, "pitch {} rad", s.eta()[4]);
    assert!(s.nu[0] < 0.9 * drag_balance_speed(4.03, 18.18, 40.0));
}

#[test]
fn vehicle_drifts_with_a_constant_current() {
    let p = Params::bluerov2_heavy();
    let current = Vector3::new(0.3, -0.2, 0.0);
    let env = Environment::with_current(current);
    // Heading 30° so BODY and NED differ; 30 m deep, so that 60 s of rising at 0.17 m/s stay
    // clear of the surface.
    let eta0 = Vector6::new(0.0, 0.0, 30.0, 0.0, 0.0, 30f64.to_radians());
    let s = run_open_loop(
        &State::at_rest(&eta0),
        &Actuation::NONE,
        &p,
        &env,
        0.001,
        60.0,
    )
    .unwrap();
    let nu_r = relative_velocity(&s, &env);
    assert!(
        nu_r[0].abs() < 1e-4 && nu_r[1].abs() < 1e-4,
        "nu_r = {nu_r}"
    );
    let v_ned = s.velocity_ned_m_s();
    assert!(
        (v_ned.x - 0.3).abs() < 1e-4 && (v_ned.y + 0.2).abs() < 1e-4,
        "{v_ned}"
    );
    // Still rising at the terminal heave speed relative to the (horizontal) water.
    assert!((nu_r[2] + drag_balance_speed(5.18, 36.99, 2.0)).abs() < 1e-4);
    // Drifted about 60 s × current (minus the spin-up).
    assert!(s.position_ned_m.x > 15.0 && s.position_ned_m.y < -10.0);
}

/// A smooth 1 s manoeuvre: strong wrench, every relative velocity keeps its sign (so the
/// |ν|ν damping stays smooth). Returns the final state and whether any ν_r component flipped.
fn smooth_manoeuvre(dt_s: f64) -> (State, bool) {
    let p = Params::bluerov2_heavy();
    let env = Environment::with_current(Vector3::new(0.1, 0.05, 0.0));
    let tau = Actuation::BodyWrench(Vector6::new(20.0, 10.0, 5.0, 2.0, 2.0, 2.0));
    let mut s = State::from_eta(
        &Vector6::new(0.0, 0.0, 10.0, 0.1, 0.05, 0.2),
        &Vector6::new(0.5, 0.3, 0.2, 0.5, 0.4, 0.6),
    );
    let mut flipped = false;
    for _ in 0..(1.0 / dt_s).round() as usize {
        let next = step(&s, &tau, &p, &env, dt_s).unwrap();
        let (a, b) = (relative_velocity(&s, &env), relative_velocity(&next, &env));
        flipped |= a
            .iter()
            .zip(b.iter())
            .any(|(x, y)| x.signum() != y.signum());
        s = next;
    }
    (s, flipped)
}

fn state_error(a: &State, b: &State) -> f64 {
    (a.position_ned_m - b.position_ned_m).norm()
        + (a.ned_from_body.coords - b.ned_from_body.coords).norm()
        + (a.nu - b.nu).norm()
}

#[test]
fn rk4_error_shrinks_sixteen_fold_when_dt_halves() {
    let (reference, flipped) = smooth_manoeuvre(0.000_312_5);
    assert!(
        !flipped,
        "the manoeuvre must stay smooth (no velocity sign change)"
    );
    for (dt, lo, hi) in [(0.04, 15.0, 20.0), (0.02, 15.0, 18.0), (0.01, 15.0, 17.5)] {
        let coarse = state_error(&smooth_manoeuvre(dt).0, &reference);
        let fine = state_error(&smooth_manoeuvre(dt / 2.0).0, &reference);
        let ratio = coarse / fine;
        assert!(
            (lo..hi).contains(&ratio),
            "dt {dt} -> {}: error ratio {ratio} (errors {coarse:e}, {fine:e})",
            dt / 2.0
        );
    }
}

#[test]
fn quaternion_stays_unit_over_an_hour_of_tumbling() {
    let p = Params::bluerov2_heavy();
    let env = Environment::with_current(Vector3::new(0.2, 0.1, 0.0));
    // Thrusters fighting each other: strong moments about all three axes, little net force.
    let act = Actuation::Thrusters(Vector8::from([1.0, -1.0, 1.0, -1.0, -1.0, -1.0, 1.0, 1.0]));
    let mut s = State::at_rest(&thesis_eta0());
    let dt_s = 0.01;
    let mut worst: f64 = 0.0;
    let mut max_rate: f64 = 0.0;
    for _ in 0..(3600.0 / dt_s) as usize {
        s = step(&s, &act, &p, &env, dt_s).unwrap();
        worst = worst.max((s.ned_from_body.quaternion().norm() - 1.0).abs());
        max_rate = max_rate.max(s.nu.fixed_rows::<3>(3).norm());
    }
    assert!(worst <= 1e-9, "worst |‖q‖ − 1| = {worst}");
    assert!(
        max_rate > 1.0,
        "the vehicle should tumble (max rate {max_rate} rad/s)"
    );
}

#[test]
fn pitching_through_ninety_degrees_does_not_blow_up() {
    let p = Params::bluerov2_heavy();
    // 3 N·m of pitch moment beats the 2.26 N·m maximum restoring moment z_g W: the vehicle loops.
    let act = Actuation::BodyWrench(Vector6::new(0.0, 0.0, 0.0, 0.0, 3.0, 0.0));
    let mut s = State::at_rest(&thesis_eta0());
    let mut max_pitch: f64 = 0.0;
    let mut crossings = 0;
    let mut prev_w = s.ned_from_body.w;
    for _ in 0..20_000 {
        s = step(&s, &act, &p, &Environment::still(), 0.001).unwrap();
        let eta = s.eta();
        assert!(eta.iter().all(|x| x.is_finite()), "eta {eta}");
        max_pitch = max_pitch.max(eta[4].abs());
        // The quaternion scalar changes sign after a full half-turn.
        if s.ned_from_body.w.signum() != prev_w.signum() {
            crossings += 1;
        }
        prev_w = s.ned_from_body.w;
    }
    assert!(max_pitch > 89.0f64.to_radians(), "max |θ| = {max_pitch}");
    assert!(crossings >= 1, "never rotated past 180°");
    assert!(s.nu[4].abs() < 5.0, "pitch rate {} rad/s", s.nu[4]);
}

#[test]
fn same_seed_gives_bit_identical_trajectories() {
    let base = Params::bluerov2_heavy();
    let run = |seed: u64| {
        let p = base.with_uncertainty(0.1, seed);
        let env = Environment::with_noisy_current(Vector3::new(0.25, 0.25, 0.25), 0.1, seed);
        let act = Actuation::Thrusters(Vector8::from([0.3, 0.1, -0.2, 0.4, 0.2, -0.1, 0.3, 0.0]));
        run_open_loop(&State::at_rest(&thesis_eta0()), &act, &p, &env, 0.001, 20.0).unwrap()
    };
    let bits = |s: &State| {
        let mut v: Vec<u64> = s.position_ned_m.iter().map(|x| x.to_bits()).collect();
        v.extend(s.ned_from_body.coords.iter().map(|x| x.to_bits()));
        v.extend(s.nu.iter().map(|x| x.to_bits()));
        v
    };
    let a = run(11);
    assert_eq!(bits(&a), bits(&run(11)));
    assert_ne!(bits(&a), bits(&run(12)));
}
