//! Tests of `controller`.

use super::*;
use crate::controller_spec::ControllerSpec;

fn input_at(eta: Vector6<f64>, goal: Vector6<f64>) -> ControlInput {
    ControlInput {
        eta,
        nu: Vector6::zeros(),
        reference: Reference::hold(goal),
        current_ned_m_s: Vector3::zeros(),
        mask: HoldMask::ALL,
        tau_achieved: None,
    }
}

#[test]
fn conditional_anti_windup_stops_the_integral_only_while_the_wrench_falls_short() {
    // A constant 1 m surge error for 1 s; the thrusters deliver nothing (total shortfall)
    // or everything. Thesis default (none): the surge integral grows by K_I·e·t either way.
    let eta = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    let goal = Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    for kind in ControllerKind::ALL {
        for (aw, delivered) in [
            (AntiWindup::None, false),
            (AntiWindup::Conditional, false),
            (AntiWindup::Conditional, true),
        ] {
            let spec = ControllerSpec {
                anti_windup: aw,
                ..ControllerSpec::thesis(kind)
            };
            let mut c = spec.build();
            let mut input = input_at(eta, goal);
            let first = c.update(0.01, &input);
            let mut last = first;
            for _ in 0..100 {
                input.tau_achieved = Some(if delivered { last } else { Vector6::zeros() });
                last = c.update(0.01, &input);
            }
            let growth = last[0] - first[0];
            let frozen = aw == AntiWindup::Conditional && !delivered;
            if frozen {
                assert!(growth.abs() < 1e-9, "{kind} {aw:?}: surge grew {growth}");
            } else {
                assert!(
                    growth > 1e-4,
                    "{kind} {aw:?} delivered {delivered}: {growth}"
                );
            }
        }
    }
    // The thesis controllers keep no anti-windup by default; the robust ones do.
    assert_eq!(
        ControllerSpec::thesis(ControllerKind::ModelBased).anti_windup,
        AntiWindup::None
    );
    assert_eq!(
        ControllerSpec::thesis(ControllerKind::SlidingMode).anti_windup,
        AntiWindup::Conditional
    );
}

#[test]
fn linear_pid_first_tick_is_kp_times_body_error() {
    let mut c = ControllerSpec::thesis(ControllerKind::Linear).build();
    // Heading 90°: a goal 1 m north is 1 m to port in BODY (−y).
    let eta = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let goal = Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let tau = c.update(0.01, &input_at(eta, goal));
    assert!(tau[0].abs() < 1e-12, "{tau}");
    assert!((tau[1] - (-3.0 - 0.2 * 0.01)).abs() < 1e-9, "{tau}");
}

#[test]
fn internals_split_tau_into_feedforward_and_feedback_for_every_controller() {
    let eta = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.3);
    let goal = Vector6::new(1.0, -0.5, 10.5, 0.0, 0.0, 0.6);
    for kind in ControllerKind::ALL {
        let mut c = ControllerSpec::thesis(kind).build();
        let mut tau = Vector6::zeros();
        for _ in 0..50 {
            tau = c.update(0.01, &input_at(eta, goal));
        }
        let i = c.internals();
        assert!(
            (i.feedforward + i.feedback - tau).amax() < 1e-9,
            "{kind}: {i:?} vs {tau}"
        );
        // 50 ticks of a surge error: the integrator moved (the sliding mode's starts where
        // s = 0, the PIDs' at zero and grows with the positive error).
        assert!(i.integral[0].abs() > 1e-3, "{kind}: {i:?}");
        match kind {
            ControllerKind::Linear => assert_eq!(i.feedforward, Vector6::zeros()),
            // The model cancels g(η): +2 N of net buoyancy in heave.
            _ => assert!(i.feedforward[2] > 1.0, "{kind}: {i:?}"),
        }
        c.reset();
        let r = c.internals();
        assert_eq!(
            (r.integral, r.feedforward),
            (Vector6::zeros(), Vector6::zeros())
        );
    }
}

#[test]
fn angle_errors_are_wrapped() {
    let e = pose_error(
        &Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 3.0),
        &Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, -3.0),
        &HoldMask::ALL,
    );
    assert!((e[5] - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
}

#[test]
fn model_based_at_rest_on_goal_cancels_net_buoyancy() {
    let mut c = ControllerSpec::thesis(ControllerKind::ModelBased).build();
    let eta = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    let tau = c.update(0.01, &input_at(eta, eta));
    // g(η) of the controller's model: +2 N in Z (pushes down against 2 N net buoyancy).
    assert!(
        (tau - Vector6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0)).amax() < 1e-12,
        "{tau}"
    );
}

#[test]
fn mask_zeroes_free_dofs_and_their_integrators() {
    let mut c = ControllerSpec::thesis(ControllerKind::Linear).build();
    let eta = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    let goal = Vector6::new(1.0, 1.0, 11.0, 0.0, 0.0, 0.5);
    let mut input = input_at(eta, goal);
    input.mask = HoldMask::of(&[
        tether_plant::Dof::Heave,
        tether_plant::Dof::Roll,
        tether_plant::Dof::Pitch,
    ]);
    let tau = c.update(0.01, &input);
    assert_eq!(tau[0], 0.0);
    assert_eq!(tau[5], 0.0);
    assert!(tau[2] > 2.9);
}

#[test]
fn preload_gives_bumpless_output() {
    for kind in ControllerKind::ALL {
        let mut c = ControllerSpec::thesis(kind).build();
        let mut input = input_at(
            Vector6::new(0.2, -0.1, 10.3, 0.05, -0.02, 0.3),
            Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0),
        );
        input.nu = Vector6::new(0.1, 0.0, -0.05, 0.0, 0.01, 0.02);
        let wanted = Vector6::new(5.0, -3.0, 2.0, 0.1, -0.2, 0.3);
        c.preload(&input, &wanted);
        // The next update integrates one more dt of error: allow K_I·e·dt.
        let tau = c.update(0.0, &input);
        for i in 0..6 {
            let ki = ControllerSpec::thesis(kind).gains.ki[i];
            if ki > 0.0 {
                assert!((tau[i] - wanted[i]).abs() < 1e-9, "{kind} dof {i}: {tau}");
            }
        }
    }
}

#[test]
fn controller_names_parse() {
    for k in ControllerKind::ALL {
        assert_eq!(k.name().parse::<ControllerKind>(), Ok(k));
    }
    assert!("pid".parse::<ControllerKind>().is_err());
}
