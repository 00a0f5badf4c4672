use super::*;
use tether_autopilot::joystick::ButtonFunction;
use tether_plant::Params;

#[test]
fn modes_round_trip_through_numbers_and_names() {
    for m in SubMode::ALL {
        assert_eq!(SubMode::from_number(m.number()), Some(m));
        assert_eq!(SubMode::from_name(&m.name().to_lowercase()), Some(m));
    }
    assert_eq!(SubMode::Manual.number(), 19);
    assert_eq!(SubMode::PosHold.number(), 16);
    assert_eq!(SubMode::from_number(5), None);
}

#[test]
fn the_mixer_normalises_each_group_separately() {
    // Forward alone: the horizontal motors at ±1 (M1, M2 −, M3, M4 +), verticals idle.
    let f = mix(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    assert_eq!(f, [-1.0, -1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    // Forward + lateral + yaw at 1: yfl of M1 = 1 − 1 + 1 = 1, M3 = −1 + 1 + 1 = 1,
    // M4 = 1 + 1 − 1 = 1, M2 = −1 − 1 − 1 = −3 → the group is divided by 3.
    let m = mix(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0]);
    let want = [1.0 / 3.0, -1.0, 1.0 / 3.0, 1.0 / 3.0];
    for (a, b) in m.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{m:?}");
    }
    // Throttle up 0.5 and roll 0.5: M5 = 0.5 − 0.5 = 0, M6 = −0.5 − 0.5 = −1.
    let v = mix(&[0.5, 0.0, 0.0, 0.5, 0.0, 0.0]);
    assert_eq!(&v[4..], &[0.0, -1.0, 0.0, -1.0]);
    assert_eq!(motor_pwm_us(v[5]), 1100);
    assert_eq!(motor_pwm_us(0.25), 1600);
    assert!((motor_out_of_pwm(1600) - 0.25).abs() < 1e-12);
}

#[test]
fn manual_control_maps_to_rc_channels_as_ardusub_does() {
    let s = Sticks {
        x: 500,
        y: -1000,
        z: 1000,
        r: 250,
        s: 100,
        t: -50,
        buttons: 0,
    };
    // gain 0.5: x·0.2, z·0.4 + 1500 − 200.
    assert_eq!(rc_channels(&s, 0.5), [1600, 1450, 1700, 1550, 1600, 1300]);
    assert_eq!(rc_channels(&Sticks::NEUTRAL, 0.5), [1500; 6]);
    // gain 1: full stick clamps at 1900 / 1100.
    let full = Sticks {
        x: 1000,
        z: 0,
        ..Sticks::NEUTRAL
    };
    assert_eq!(rc_channels(&full, 1.0)[4], 1900);
    assert_eq!(rc_channels(&full, 1.0)[2], 1100);
    let a = axis_inputs(&rc_channels(&s, 0.5));
    assert!((a[axis::FORWARD] - 0.25).abs() < 1e-12);
    assert!((a[axis::THROTTLE] - 0.5).abs() < 1e-12);
    assert!((a[axis::LATERAL] + 0.5).abs() < 1e-12);
}

#[test]
fn out_of_range_sticks_are_refused_and_int16_max_is_neutral() {
    assert!(Sticks::from_message(1001, 0, 500, 0, None, None, 0).is_err());
    assert!(Sticks::from_message(0, 0, -1, 0, None, None, 0).is_err());
    assert!(Sticks::from_message(0, 0, 500, 0, Some(-2000), None, 0).is_err());
    let s = Sticks::from_message(i16::MAX, 0, i16::MAX, 0, None, None, 0).unwrap();
    assert_eq!(s, Sticks::NEUTRAL);
}

#[test]
fn sticks_for_a_wrench_give_back_the_wrench_through_ardusub() {
    let w = Vector6::new(0.3, -0.2, 0.1, 0.05, -0.4, 0.25);
    for gain in [0.5, 1.0] {
        let a = axis_inputs(&rc_channels(&sticks_for_wrench(&w, gain), gain));
        let back = wrench_of_axis_inputs(&a);
        // One stick count is 1/1000 of full stick: ≤ 2.5e-3 after PWM rounding.
        assert!((back - w).amax() < 2.6e-3, "gain {gain}: {back:?}");
    }
    // Above the gain, the sticks saturate.
    let s = sticks_for_wrench(&Vector6::new(0.8, 0.0, 0.0, 0.0, 0.0, 0.0), 0.5);
    assert_eq!(s.x, 1000);
}

#[test]
fn ardusub_motors_map_onto_the_thesis_thrusters_by_geometry() {
    let p = Params::bluerov2_heavy();
    let map = MotorMap::from_geometry(p.t()).unwrap();
    let mut seen = map.thruster;
    seen.sort_unstable();
    assert_eq!(seen, [0, 1, 2, 3, 4, 5, 6, 7], "a permutation: {map:?}");
    // Horizontal motors onto horizontal thrusters, vertical onto vertical.
    for i in 0..8 {
        let col = p.t().column(map.thruster[i]);
        let horizontal = col[2].abs() < 1e-9;
        assert_eq!(horizontal, i < 4, "M{} → T{}", i + 1, map.thruster[i] + 1);
    }
    // Each single mixer axis pushes the thesis vehicle the way ArduSub means it.
    let curve = p.thrust_curve();
    for (k, dof) in [
        (axis::FORWARD, 0),
        (axis::LATERAL, 1),
        (axis::ROLL, 3),
        (axis::PITCH, 4),
        (axis::YAW, 5),
    ] {
        let mut a = [0.0; 6];
        a[k] = 1.0;
        let u = map.thruster_commands(&mix(&a));
        let tau = p.t() * curve.forces_n(&u);
        assert!(tau[dof] > 1.0, "axis {k}: τ = {tau:?}");
    }
    let mut up = [0.0; 6];
    up[axis::THROTTLE] = 1.0;
    let tau = p.t() * curve.forces_n(&map.thruster_commands(&mix(&up)));
    assert!(tau[2] < -100.0, "throttle up is −Z: {tau:?}");
    let u = Vector8::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    assert_eq!(map.thruster_commands(&map.motor_outputs(&u)), u);
}

#[test]
fn ardusubs_motor_numbers_are_the_thesis_thrusters_with_these_directions() {
    // The thesis numbers the thrusters as the BlueROV2 Heavy's ArduSub motors; its
    // direction vectors are the opposite of ArduSub's positive thrust except on T6, T7.
    let p = Params::bluerov2_heavy();
    let map = MotorMap::from_geometry(p.t()).unwrap();
    assert_eq!(map.thruster, [0, 1, 2, 3, 4, 5, 6, 7]);
    assert_eq!(map.sign, [-1, -1, -1, -1, -1, 1, 1, -1]);
    // Forward and lateral also pitch and roll the thesis vehicle: 9.6 N·m per 113 N.
    let b = mixer_wrench_matrix(&p, &map);
    assert!((b[(4, 0)] - 9.62).abs() < 0.01, "{b}");
    assert!((b[(3, 1)] + 9.62).abs() < 0.01, "{b}");
    assert!((b[(0, 0)] - 113.14).abs() < 0.01 && (b[(2, 2)] - 160.0).abs() < 1e-9);
}

#[test]
fn a_single_mixer_axis_gives_the_autopilots_full_stick_wrench() {
    // The console maps the wrench normalised by max_pure_wrench onto the mixer's axes:
    // full forward, lateral, heave and yaw through ArduSub's mixer give that wrench.
    let p = Params::bluerov2_heavy();
    let map = MotorMap::from_geometry(p.t()).unwrap();
    let full = tether_autopilot::pilot::max_pure_wrench(&p);
    for dof in [0, 1, 2, 5] {
        let mut w = Vector6::zeros();
        w[dof] = 1.0;
        let u = map.thruster_commands(&mix(&axis_inputs_of_wrench(&w)));
        let tau = p.t() * p.thrust_curve().forces_n(&u);
        let ratio = tau[dof] / full[dof];
        assert!((ratio - 1.0).abs() < 0.02, "DoF {dof}: {ratio}");
    }
}

#[test]
fn the_wrench_mixer_gives_the_asked_wrench_through_ardusubs_mixer() {
    let p = Params::bluerov2_heavy();
    let map = MotorMap::from_geometry(p.t()).unwrap();
    let full = tether_autopilot::pilot::max_pure_wrench(&p);
    let wm = WrenchMixer::new(&p, &map, full).unwrap();
    let b = mixer_wrench_matrix(&p, &map);
    // Forward alone also pitches the thesis vehicle: the horizontal thrusters sit off the
    // centre of gravity.
    assert!(b[(0, 0)] > 100.0 && b[(4, 0)].abs() > 1.0, "{b}");
    for w in [
        Vector6::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.1, -0.15, 0.2, 0.05, -0.05, 0.1),
        Vector6::new(0.0, 0.0, -0.3, 0.0, 0.1, 0.0),
    ] {
        let (v, clamped) = wm.inputs(&w, 1.0);
        assert_eq!(clamped, 0);
        let a = axis_inputs(&rc_channels(&sticks_for_wrench(&v, 1.0), 1.0));
        let u = map.thruster_commands(&mix(&a));
        let tau = p.t() * p.thrust_curve().forces_n(&u);
        let want = w.component_mul(&full);
        // PWM is whole microseconds: 1/400 of full thrust per step.
        assert!((tau - want).amax() < 1.5, "asked {want:?}, got {tau:?}");
    }
    // Too much surge for gain 0.5: surge saturates at the gain, its pitch compensation
    // (within the pitch stick's range) and yaw stay as asked.
    let (v, clamped) = wm.inputs(&Vector6::new(0.9, 0.0, 0.0, 0.0, 0.0, 0.2), 0.5);
    assert_eq!(clamped, 1);
    assert!(
        (v[0] - 0.5).abs() < 1e-12 && (v[5] - 0.2).abs() < 1e-9,
        "{v:?}"
    );
    assert!(
        (v[4] + 0.9 * 113.14 * 9.62 / 113.14 / 19.2).abs() < 0.01,
        "{v:?}"
    );
}

#[test]
fn quantised_sticks_carry_the_fraction_so_the_mean_yaw_is_exact() {
    for gain in [0.5, 1.0, 0.35] {
        let mut q = StickQuantizer::default();
        // 0.3 of one µs step of yaw: plain rounding would send nothing.
        let v = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.3 / 400.0);
        let plain = rc_channels(&sticks_for_wrench(&v, gain), gain)[3];
        assert_eq!(plain, 1500, "gain {gain}: rounding alone loses it");
        let n = 1000;
        let mean = (0..n)
            .map(|_| f64::from(rc_channels(&q.sticks(&v, gain), gain)[3]) - 1500.0)
            .sum::<f64>()
            / f64::from(n);
        assert!((mean - 0.3).abs() < 2e-3, "gain {gain}: mean {mean} µs");
    }
    // Whole offsets come out exact on every channel, on the vehicle's own rounding.
    let mut q = StickQuantizer::default();
    let v = Vector6::new(0.1, -0.05, 0.2, 0.0025, -0.01, 0.0);
    let rc = rc_channels(&q.sticks(&v, 1.0), 1.0);
    assert_eq!(rc, [1496, 1501, 1420, 1500, 1540, 1480]);
}

#[test]
fn ardusubs_default_buttons_do_what_its_joystick_cpp_says() {
    let mut js = Joystick::default();
    let mut gain = 0.5;
    let gains = &tether_autopilot::joystick::PilotGain::ARDUSUB;
    let press = |js: &mut Joystick, gain: &mut f64, bits: u32| {
        let out = js.buttons(bits, gain, gains, true);
        js.buttons(0, gain, gains, true);
        out
    };
    assert_eq!(
        press(&mut js, &mut gain, 1 << 1),
        vec![(
            1,
            ButtonFunction::ModeManual,
            JsEffect::Mode(SubMode::Manual)
        )]
    );
    assert_eq!(
        press(&mut js, &mut gain, 1 << 2)[0].2,
        JsEffect::Mode(SubMode::AltHold)
    );
    assert_eq!(
        press(&mut js, &mut gain, 1 << 3)[0].2,
        JsEffect::Mode(SubMode::Stabilize)
    );
    assert_eq!(press(&mut js, &mut gain, 1 << 6)[0].2, JsEffect::Arm);
    assert_eq!(press(&mut js, &mut gain, 1 << 4)[0].2, JsEffect::Disarm);
    // Gain steps 0.25..1 in 4: 0.5 → 0.75 → 1 → 1; held does not repeat.
    assert_eq!(
        press(&mut js, &mut gain, 1 << 11)[0].2,
        JsEffect::Gain(0.75)
    );
    js.buttons(1 << 11, &mut gain, gains, true);
    js.buttons(1 << 11, &mut gain, gains, true);
    js.buttons(0, &mut gain, gains, true);
    assert_eq!(gain, 1.0);
    press(&mut js, &mut gain, 1 << 12);
    assert_eq!(gain, 0.75);
    // Shift (5) + D-pad up: pitch trim −10 µs, repeating while held.
    js.buttons((1 << 5) | (1 << 11), &mut gain, gains, true);
    js.buttons((1 << 5) | (1 << 11), &mut gain, gains, true);
    js.buttons(0, &mut gain, gains, true);
    assert_eq!((js.pitch_trim, gain), (-20, 0.75));
    let rc = js.rc_channels(&Sticks::NEUTRAL, 0.5);
    assert_eq!(rc[0], 1480, "trim on the pitch channel: {rc:?}");
    // Input hold: x = 600, z = 800 held; the sticks are ignored until neutral.
    js.pitch_trim = 0;
    let fwd = Sticks {
        x: 600,
        z: 800,
        ..Sticks::NEUTRAL
    };
    js.rc_channels(&fwd, 0.5);
    assert_eq!(
        press(&mut js, &mut gain, 1 << 8)[0].2,
        JsEffect::Say("#Input Hold Set")
    );
    let rc = js.rc_channels(&Sticks { x: 900, ..fwd }, 0.5);
    assert_eq!((rc[4], rc[2]), (1620, 1620), "held, stick ignored: {rc:?}");
    let rc = js.rc_channels(&Sticks::NEUTRAL, 0.5);
    assert_eq!(rc[4], 1620, "neutral: the hold stays");
    let rc = js.rc_channels(
        &Sticks {
            x: 100,
            ..Sticks::NEUTRAL
        },
        0.5,
    );
    assert_eq!(rc[4], 1640, "then the stick adds to it");
    js.rc_channels(&Sticks::NEUTRAL, 0.5);
    assert_eq!(
        press(&mut js, &mut gain, 1 << 8)[0].2,
        JsEffect::Say("#Input Hold Disabled")
    );
    assert_eq!(js.rc_channels(&Sticks::NEUTRAL, 0.5), [1500; 6]);
    // Camera tilt down on LB: it moves while held, and stops when let go.
    assert_eq!(
        js.buttons(1 << 9, &mut gain, gains, true)[0].2,
        JsEffect::None
    );
    assert_eq!(js.tilt_drive(), TiltDrive::Down);
    js.buttons(0, &mut gain, gains, true);
    assert_eq!(js.tilt_drive(), TiltDrive::Still);
    // Shift + LB is the mount's pan: the BlueROV2 has none.
    let effects: Vec<_> = js
        .buttons((1 << 5) | (1 << 9), &mut gain, gains, true)
        .iter()
        .map(|e| e.2)
        .collect();
    assert_eq!(
        effects,
        vec![
            JsEffect::None,
            JsEffect::NoHardware(ButtonFunction::MountPanLeft)
        ]
    );
    assert_eq!(js.tilt_drive(), TiltDrive::Still);
    js.buttons(0, &mut gain, gains, true);
    // Lights and centre once a press, not again while held.
    assert_eq!(
        js.buttons(1 << 14, &mut gain, gains, true)[0].2,
        JsEffect::Lights1(true)
    );
    assert!(js.buttons(1 << 14, &mut gain, gains, true).is_empty());
    assert_eq!(
        press(&mut js, &mut gain, 1 << 7)[0].2,
        JsEffect::MountCenter
    );
}

#[test]
fn parameters_refuse_bad_values_by_name() {
    let mut p = ParamSet::default();
    assert_eq!(p.get("FS_PILOT_TIMEOUT"), 3.0);
    assert!(p.set("FS_PILOT_TIMEOUT", 1.5).is_ok());
    assert_eq!(p.get("FS_PILOT_TIMEOUT"), 1.5);
    let e = p.set("FS_PILOT_TIMEOUT", 9.0).unwrap_err().to_string();
    assert!(
        e.contains("FS_PILOT_TIMEOUT = 9") && e.contains("0.1..3"),
        "{e}"
    );
    assert!(
        p.set("FS_GCS_ENABLE", 1.5)
            .unwrap_err()
            .to_string()
            .contains("whole")
    );
    assert_eq!(
        p.set("NOPE", 1.0),
        Err(ArduSubError::UnknownParameter("NOPE".into()))
    );
    assert!(p.set("JS_GAIN_DEFAULT", f32::NAN).is_err());
}
