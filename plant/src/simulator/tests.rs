//! Tests of `simulator`.

use super::*;

fn eta0() -> Vector6<f64> {
    Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
}

#[test]
fn the_accuracy_sized_step_is_the_controller_period_for_the_thesis_vehicle_and_bites_beyond() {
    let p = Params::bluerov2_heavy();
    let e10 = rk4_step_error(&p, 0.01, 0.01);
    assert!(e10 <= PLANT_STEP_TOLERANCE, "10 ms: {e10}");
    assert_eq!(accurate_dt_s(&p, 0.01, PLANT_STEP_TOLERANCE), 0.01);
    // Fourth-order global error: halving h divides it by ≈ 16 (13 here).
    let e5 = rk4_step_error(&p, 0.01, 0.005);
    assert!((8.0..24.0).contains(&(e10 / e5)), "{e10} / {e5}");
    // A 10 Hz controller's 100 ms period is too long a step: the bound splits it.
    let h = accurate_dt_s(&p, 0.1, PLANT_STEP_TOLERANCE);
    assert!(
        h < 0.1 && rk4_step_error(&p, 0.1, h) <= PLANT_STEP_TOLERANCE,
        "{h}"
    );
}

#[test]
fn non_finite_inputs_are_rejected_not_integrated() {
    let p = Params::bluerov2_heavy();
    let s = State::at_rest(&eta0());
    let env = Environment::still();
    let mut u = Vector8::zeros();
    u[2] = f64::NAN;
    assert_eq!(
        step(&s, &Actuation::Thrusters(u), &p, &env, 0.001),
        Err(SimError::NonFinite("actuation"))
    );
    let tau = Vector6::new(f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0);
    assert!(step(&s, &Actuation::BodyWrench(tau), &p, &env, 0.001).is_err());
    let bad_env = Environment::with_current(Vector3::new(0.0, f64::NAN, 0.0));
    assert_eq!(
        step(&s, &Actuation::NONE, &p, &bad_env, 0.001),
        Err(SimError::NonFinite("current"))
    );
    assert_eq!(
        step(&s, &Actuation::NONE, &p, &env, 0.0),
        Err(SimError::BadTimeStep(0.0))
    );
    assert!(step(&s, &Actuation::NONE, &p, &env, f64::NAN).is_err());
    let mut bad = s;
    bad.nu[4] = f64::NAN;
    assert_eq!(
        step(&bad, &Actuation::NONE, &p, &env, 0.001),
        Err(SimError::NonFinite("state"))
    );
}

#[test]
fn thrust_commands_map_through_t_and_k() {
    let p = Params::bluerov2_heavy();
    let mut u = Vector8::zeros();
    u[0] = 0.5; // T1 at 20 N
    let tau = Actuation::Thrusters(u).tau(&p);
    assert!((tau[0] - 20.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    assert!((tau[1] + 20.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    assert!((tau[5] + 20.0 * 0.18879).abs() < 1e-3);
}

#[test]
fn at_rest_the_vehicle_starts_rising_at_net_buoyancy_over_heave_inertia() {
    let p = Params::bluerov2_heavy();
    let s = State::at_rest(&eta0());
    let d = derivative(
        s.ned_from_body.quaternion(),
        &s.nu,
        &Vector6::zeros(),
        &p,
        &Environment::still(),
    );
    // ẇ = −2 N / (m + m_A,heave) with the z_g coupling absent in heave.
    assert!((d.nu[2] + 2.0 / (11.5 + 14.57)).abs() < 1e-3, "{}", d.nu);
}

#[test]
fn the_surface_stops_a_rising_vehicle_unless_it_is_turned_off() {
    let p = Params::bluerov2_heavy();
    let mut s = State::at_rest(&Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0));
    let mut free = s;
    let env = Environment::still();
    assert!(env.surface, "on by default");
    let open = env.without_surface();
    for _ in 0..10_000 {
        s = step(&s, &Actuation::NONE, &p, &env, 0.001).unwrap();
        free = step(&free, &Actuation::NONE, &p, &open, 0.001).unwrap();
    }
    // 10 s at up to 0.17 m/s: 0.5 m of water is not enough without the surface.
    assert_eq!(s.position_ned_m.z, 0.0);
    assert!(s.velocity_ned_m_s().z.abs() < 1e-12);
    assert!(
        free.position_ned_m.z < -0.9,
        "z = {}",
        free.position_ned_m.z
    );
}

proptest::proptest! {
    #[test]
    fn eta_round_trips_the_euler_angles(roll in -3.1..3.1f64, pitch in -1.55..1.55f64, yaw in -3.1..3.1f64) {
        let eta = Vector6::new(1.0, 2.0, 3.0, roll, pitch, yaw);
        let back = State::at_rest(&eta).eta();
        proptest::prop_assert!((back - eta).amax() < 1e-9, "{} vs {}", back, eta);
        let (r, p, y) = State::at_rest(&eta).ned_from_body.euler_angles();
        proptest::prop_assert!((back - Vector6::new(1.0, 2.0, 3.0, r, p, y)).amax() < 1e-12);
    }
}

#[cfg(target_arch = "x86_64")]
proptest::proptest! {
    #[test]
    fn the_avx2_step_gives_the_baseline_steps_bits(
        eta in proptest::array::uniform6(-1.2..1.2f64),
        nu in proptest::array::uniform6(-1.0..1.0f64),
        tau in proptest::array::uniform6(-40.0..40.0f64),
        c in proptest::array::uniform3(-0.5..0.5f64),
    ) {
        if std::arch::is_x86_feature_detected!("avx2") {
            let p = Params::bluerov2_heavy();
            let env = Environment::with_current(Vector3::from(c));
            let s = State::from_eta(&Vector6::from(eta), &Vector6::from(nu));
            let tau = Vector6::from(tau);
            let base = rk4_state(&s, &tau, &p, &env, 0.01);
            #[allow(unsafe_code)]
            // SAFETY: AVX2 is present (checked above).
            let fast = unsafe { rk4_state_avx2(&s, &tau, &p, &env, 0.01) };
            proptest::prop_assert_eq!(base, fast);
        }
    }
}

#[test]
fn derivative_equals_the_matrix_form_of_4_36() {
    // The hot path writes M_RB, M_A and C(ν) out by structure; this is 4.36 with the 6×6
    // matrices, as documented on `derivative`.
    use crate::model::coriolis_force;
    let p = Params::bluerov2_heavy().with_uncertainty(0.1, 7);
    let env = Environment::with_current(Vector3::new(0.2, -0.1, 0.05));
    let s = State::from_eta(
        &Vector6::new(1.0, -2.0, 10.0, 0.1, -0.2, 0.3),
        &Vector6::new(0.3, 0.1, -0.05, 0.2, -0.1, 0.3),
    );
    let tau = Vector6::new(10.0, -5.0, 3.0, 1.0, -0.5, 2.0);
    let rot = s.ned_from_body.to_rotation_matrix();
    let nu_c = current_in_body(&rot, &env.current_ned_m_s);
    let nu_r = s.nu - nu_c;
    let omega = s.nu.fixed_rows::<3>(3).into_owned();
    let vc_dot = -omega.cross(&nu_c.fixed_rows::<3>(0).into_owned());
    let nu_c_dot = Vector6::new(vc_dot.x, vc_dot.y, vc_dot.z, 0.0, 0.0, 0.0);
    let rhs = tau
        - coriolis_force(p.m_rb(), &s.nu)
        - coriolis_force(p.m_a(), &nu_r)
        - damping_force(p.linear_damping(), p.quadratic_damping(), &nu_r)
        - p.hydrostatics().restoring(&rot)
        + p.m_a() * nu_c_dot;
    let expected = p.m_inv() * rhs;
    let d = derivative(s.ned_from_body.quaternion(), &s.nu, &tau, &p, &env);
    assert!((d.nu - expected).amax() < 1e-12, "{} vs {expected}", d.nu);
    assert!((d.position_ned_m_s - rot * s.nu.fixed_rows::<3>(0)).amax() < 1e-14);
    // A stage's quaternion is not unit: R is that of q/|q|.
    let q2 = s.ned_from_body.quaternion() * 1.01;
    let r2 = rotation_of(&q2);
    assert!((r2.matrix() - rot.matrix()).amax() < 1e-14, "{r2} vs {rot}");
}

#[test]
fn rk4_is_fourth_order_on_exponential_decay() {
    let err = |h: f64| {
        let n = (1.0 / h).round() as usize;
        let mut x = 1.0_f64;
        for _ in 0..n {
            x = rk4(x, h, |x| -x);
        }
        (x - (-1.0_f64).exp()).abs()
    };
    let ratio = err(0.1) / err(0.05);
    assert!(
        (14.0..18.0).contains(&ratio),
        "error ratio {ratio} (16 for order 4)"
    );
}

#[test]
fn noisy_current_is_seeded_and_bounded() {
    let c = Vector3::new(0.25, 0.25, 0.25);
    let a = Environment::with_noisy_current(c, 0.1, 3);
    assert_eq!(a, Environment::with_noisy_current(c, 0.1, 3));
    assert_ne!(a, Environment::with_noisy_current(c, 0.1, 4));
    for i in 0..3 {
        assert!((0.225..=0.275).contains(&a.current_ned_m_s[i]));
    }
    assert_eq!(a.current_ned_m_s[0], a.current_ned_m_s[2]);
}

/// (p, q, ν) as one vector, so the generic [`rk4`] can step the plant's derivative.
fn packed(s: &State) -> nalgebra::SVector<f64, 13> {
    let q = s.ned_from_body.quaternion();
    let mut x = nalgebra::SVector::<f64, 13>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&s.position_ned_m);
    x.fixed_rows_mut::<4>(3).copy_from(&q.coords);
    x.fixed_rows_mut::<6>(7).copy_from(&s.nu);
    x
}

#[test]
fn the_plants_unrolled_rk4_is_the_generic_rk4() {
    // The step's written-out RK4 on (p, q, ν) and `rk4` on the packed state agree (the step
    // then normalises q), in a current, rolling and pitching, under thrust.
    let params = Params::bluerov2_heavy();
    let env = Environment::with_current(Vector3::new(0.4, -0.2, 0.1));
    let s = State::from_eta(
        &Vector6::new(1.0, -2.0, 10.0, 0.3, -0.2, 1.1),
        &Vector6::new(0.5, 0.1, -0.2, 0.3, -0.1, 0.2),
    );
    let tau = Vector6::new(20.0, -5.0, 10.0, 1.0, -2.0, 3.0);
    let h = 0.01;
    let f = |x: &nalgebra::SVector<f64, 13>| {
        let q = Quaternion::new(x[6], x[3], x[4], x[5]);
        let nu: Vector6<f64> = x.fixed_rows::<6>(7).into_owned();
        let d = derivative(&q, &nu, &tau, &params, &env);
        let mut dx = nalgebra::SVector::<f64, 13>::zeros();
        dx.fixed_rows_mut::<3>(0).copy_from(&d.position_ned_m_s);
        dx.fixed_rows_mut::<4>(3).copy_from(&d.attitude.coords);
        dx.fixed_rows_mut::<6>(7).copy_from(&d.nu);
        dx
    };
    let x1 = rk4(packed(&s), h, f);
    let q1 = Quaternion::new(x1[6], x1[3], x1[4], x1[5]);
    let mut want = x1;
    want.fixed_rows_mut::<4>(3)
        .copy_from(&(q1.coords / q1.norm()));
    let got = packed(
        &step(
            &s,
            &Actuation::BodyWrench(tau),
            &params,
            &Environment {
                surface: false,
                ..env
            },
            h,
        )
        .unwrap(),
    );
    assert!(
        (got - want).amax() < 1e-12,
        "unrolled vs generic: {:e}",
        (got - want).amax()
    );
}
