//! Tests of `input`.

use super::*;

fn axis(axis: PadAxis, value: f32) -> InputEvent {
    InputEvent::Axis {
        pad: 0,
        axis,
        value,
    }
}

fn state() -> InputState {
    let mut s = InputState::new(Mapping::default());
    s.apply(
        &InputEvent::Connected {
            pad: 0,
            name: "pad".into(),
        },
        0.0,
    );
    s
}

#[test]
fn ardusub_layout_signs() {
    let mut s = state();
    s.act(Action::GainUp);
    s.act(Action::GainUp); // 100 %
    s.apply(&axis(PadAxis::RightStickY, 1.0), 0.1);
    assert_eq!(s.wrench()[0], 1.0, "right stick up = forward");
    s.apply(&axis(PadAxis::RightStickY, 0.0), 0.1);
    s.apply(&axis(PadAxis::LeftStickY, 1.0), 0.1);
    assert_eq!(s.wrench()[2], -1.0, "left stick up = ascend (−Z)");
    s.apply(&axis(PadAxis::LeftStickY, 0.0), 0.1);
    s.apply(&axis(PadAxis::LeftStickX, 1.0), 0.1);
    assert_eq!(s.wrench()[5], 1.0, "left stick right = yaw right");
    // The roll/pitch toggle: right stick flies pitch (up = nose down) and roll.
    s.act(Action::RollPitchToggle);
    s.apply(&axis(PadAxis::RightStickY, 1.0), 0.2);
    let w = s.wrench();
    assert_eq!((w[0], w[4]), (0.0, -1.0));
}

#[test]
fn radial_dead_zone_and_expo() {
    let mut s = state();
    // Diagonal inside the radial dead zone (r = 0.099): zero in both axes.
    s.apply(&axis(PadAxis::RightStickX, 0.07), 0.0);
    s.apply(&axis(PadAxis::RightStickY, 0.07), 0.0);
    assert_eq!(s.wrench(), [0.0; 6]);
    // Half stick straight up: r' = (0.5 − 0.1)/0.9 = 0.4444, expo 0.3: 0.7·0.4444 +
    // 0.3·0.4444³ = 0.33744, gain 0.5.
    s.apply(&axis(PadAxis::RightStickX, 0.0), 0.0);
    s.apply(&axis(PadAxis::RightStickY, 0.5), 0.0);
    let v: f64 = 4.0 / 9.0;
    let want = 0.5 * (0.7 * v + 0.3 * v.powi(3));
    assert!((s.wrench()[0] - want).abs() < 1e-6, "{}", s.wrench()[0]);
}

#[test]
fn stale_sticks_go_neutral_but_fresh_ones_do_not() {
    let mut s = state();
    s.apply(&axis(PadAxis::RightStickY, 0.8), 1.0);
    assert_eq!(s.check_stale(2.9), None);
    assert!(s.check_stale(3.0).is_some());
    assert_eq!(s.wrench(), [0.0; 6]);
    assert_eq!(s.stale_trips, 1);
    // Neutral sticks are never stale.
    assert_eq!(s.check_stale(100.0), None);
}

#[test]
fn non_finite_values_are_rejected_and_counted() {
    let mut s = state();
    s.apply(&axis(PadAxis::RightStickY, 0.5), 0.0);
    let before = s.wrench();
    assert!(matches!(
        s.apply(&axis(PadAxis::RightStickY, f32::NAN), 0.1),
        InputOutcome::Rejected(_)
    ));
    assert_eq!(s.wrench(), before);
    s.apply(
        &InputEvent::Action {
            action: Action::Nudge {
                dof: Dof::Yaw,
                step: f64::INFINITY,
            },
        },
        0.2,
    );
    assert_eq!(s.rejected, 2);
}

#[test]
fn losing_the_last_pad_zeroes_the_sticks() {
    let mut s = state();
    s.apply(&axis(PadAxis::LeftStickX, -1.0), 0.0);
    assert_eq!(
        s.apply(&InputEvent::Disconnected { pad: 0 }, 0.1),
        InputOutcome::GamepadLost
    );
    assert_eq!(s.wrench(), [0.0; 6]);
}

#[test]
fn gain_steps_between_limits_and_keys_latch() {
    let mut s = state();
    // ArduSub: 0.25..1.0 in 4 steps from 0.5.
    s.act(Action::GainDown);
    assert_eq!(s.gain(), 0.25);
    s.act(Action::GainDown);
    assert_eq!(s.gain(), 0.25);
    for want in [0.5, 0.75, 1.0, 1.0] {
        s.act(Action::GainUp);
        assert_eq!(s.gain(), want);
    }
    s.act(Action::Nudge {
        dof: Dof::Surge,
        step: 0.25,
    });
    s.act(Action::Nudge {
        dof: Dof::Surge,
        step: 0.25,
    });
    assert_eq!(s.wrench()[0], 0.5);
    s.act(Action::Neutral);
    assert_eq!(s.wrench(), [0.0; 6]);
}

fn press(s: &mut InputState, button: PadButton) -> InputOutcome {
    let down = s.apply(
        &InputEvent::Button {
            pad: 0,
            button,
            pressed: true,
        },
        0.0,
    );
    s.apply(
        &InputEvent::Button {
            pad: 0,
            button,
            pressed: false,
        },
        0.0,
    );
    down
}

fn shifted(s: &mut InputState, button: PadButton) -> InputOutcome {
    let shift = |s: &mut InputState, pressed| {
        s.apply(
            &InputEvent::Button {
                pad: 0,
                button: PadButton::Mode,
                pressed,
            },
            0.0,
        )
    };
    shift(s, true);
    let out = press(s, button);
    shift(s, false);
    out
}

#[test]
fn each_default_button_does_what_ardusub_does() {
    use InputOutcome::Action as A;
    let mut s = state();
    assert_eq!(press(&mut s, PadButton::East), A(Action::Manual), "B");
    assert_eq!(press(&mut s, PadButton::West), A(Action::DepthHold), "X");
    assert_eq!(press(&mut s, PadButton::North), A(Action::Stabilise), "Y");
    assert_eq!(press(&mut s, PadButton::Start), A(Action::Arm), "Start");
    assert_eq!(press(&mut s, PadButton::Select), A(Action::Disarm), "Back");
    assert_eq!(press(&mut s, PadButton::RightThumb), A(Action::InputHold));
    assert_eq!(press(&mut s, PadButton::DPadUp), A(Action::GainUp));
    assert_eq!(s.gain(), 0.75);
    assert_eq!(press(&mut s, PadButton::DPadDown), A(Action::GainDown));
    assert_eq!(s.gain(), 0.5);
    // Shift (Guide) + D-pad: ArduSub's trims, 10 µs of 400 per press.
    shifted(&mut s, PadButton::DPadUp);
    shifted(&mut s, PadButton::DPadUp);
    shifted(&mut s, PadButton::DPadRight);
    assert_eq!(s.trim(), [-0.05, 0.025]);
    assert_eq!(s.gain(), 0.5, "shifted D-pad is not the gain");
    let w = s.wrench();
    assert!(
        (w[Dof::Pitch.index()] + 0.05).abs() < 1e-12
            && (w[Dof::Roll.index()] - 0.025).abs() < 1e-12
    );
    // tether's extras: A station keep, shift + A next controller, shift + left-stick
    // click the roll/pitch toggle.
    assert_eq!(press(&mut s, PadButton::South), A(Action::StationKeep), "A");
    assert_eq!(shifted(&mut s, PadButton::South), A(Action::NextController));
    assert_eq!(
        shifted(&mut s, PadButton::LeftThumb),
        A(Action::RollPitchToggle)
    );
    assert!(s.roll_pitch());
    // The camera mount and the lights act on the simulated camera, on ArduSub's buttons.
    use crate::pilot::input::CameraStep;
    assert_eq!(
        press(&mut s, PadButton::LeftTrigger),
        A(Action::Camera(CameraStep::TiltDown))
    );
    assert_eq!(
        press(&mut s, PadButton::RightTrigger),
        A(Action::Camera(CameraStep::TiltUp))
    );
    assert_eq!(
        press(&mut s, PadButton::LeftThumb),
        A(Action::Camera(CameraStep::TiltCenter))
    );
    assert_eq!(
        press(&mut s, PadButton::DPadLeft),
        A(Action::Camera(CameraStep::Dimmer))
    );
    assert_eq!(
        press(&mut s, PadButton::DPadRight),
        A(Action::Camera(CameraStep::Brighter))
    );
}

#[test]
fn input_hold_keeps_the_sticks_until_they_come_back_then_adds() {
    let mut s = state();
    s.apply(&axis(PadAxis::RightStickY, 1.0), 0.0);
    let surge = s.wrench()[0];
    assert!(s.set_input_hold());
    // Held: the stick is ignored until surge, sway and heave are back at neutral.
    s.apply(&axis(PadAxis::RightStickY, 0.2), 0.0);
    assert_eq!(s.wrench()[0], surge);
    s.apply(&axis(PadAxis::RightStickY, 0.0), 0.0);
    assert_eq!(s.wrench()[0], surge);
    s.apply(&axis(PadAxis::RightStickY, -0.5), 0.0);
    assert!(s.wrench()[0] < surge, "then the stick adds to the hold");
    s.apply(&axis(PadAxis::RightStickY, 0.0), 0.0);
    assert!(!s.set_input_hold(), "pressed with neutral sticks: released");
    assert_eq!(s.wrench(), [0.0; 6]);
}

#[test]
fn on_a_vehicle_with_its_own_buttons_only_tethers_extras_stay_local() {
    let mut s = state();
    s.set_vehicle_buttons(true);
    assert_eq!(
        press(&mut s, PadButton::East),
        InputOutcome::ToVehicle(PadButton::East, ButtonFunction::ModeManual)
    );
    assert_eq!(
        press(&mut s, PadButton::DPadUp),
        InputOutcome::ToVehicle(PadButton::DPadUp, ButtonFunction::GainInc)
    );
    assert_eq!(s.gain(), 1.0, "the vehicle's gain applies");
    assert_eq!(
        press(&mut s, PadButton::South),
        InputOutcome::Action(Action::StationKeep)
    );
    // Bits as ArduSub reads them: B is bit 1 while down.
    s.apply(
        &InputEvent::Button {
            pad: 0,
            button: PadButton::East,
            pressed: true,
        },
        0.0,
    );
    assert_eq!(s.buttons(), 1 << 1);
}

#[test]
fn the_shipped_mappings_load_and_the_ardusub_one_is_the_default() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../mappings");
    let ardusub = Mapping::load(&dir.join("ardusub.toml")).unwrap();
    assert_eq!(ardusub, Mapping::default());
    let old = Mapping::load(&dir.join("tether-0.1.toml")).unwrap();
    let mut s = InputState::new(old);
    s.apply(
        &InputEvent::Connected {
            pad: 0,
            name: "pad".into(),
        },
        0.0,
    );
    use InputOutcome::Action as A;
    assert_eq!(press(&mut s, PadButton::South), A(Action::Manual));
    assert_eq!(press(&mut s, PadButton::East), A(Action::Stabilise));
    assert_eq!(press(&mut s, PadButton::North), A(Action::StationKeep));
    assert_eq!(
        press(&mut s, PadButton::LeftTrigger),
        A(Action::NextController)
    );
    // Its right shoulder held flies pitch and roll.
    s.apply(
        &InputEvent::Button {
            pad: 0,
            button: PadButton::RightTrigger,
            pressed: true,
        },
        0.0,
    );
    assert!(s.roll_pitch());
    s.apply(
        &InputEvent::Button {
            pad: 0,
            button: PadButton::RightTrigger,
            pressed: false,
        },
        0.0,
    );
    assert!(!s.roll_pitch());
}

#[test]
fn mapping_round_trips_and_rejects_bad_files() {
    let m = Mapping::default();
    let text = m.to_toml();
    assert_eq!(Mapping::from_toml(&text, "m.toml").unwrap(), m);
    let bad = text.replace("dead_zone = 0.1", "dead_zone = 0.9");
    let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
    assert!(
        e.contains("m.toml") && e.contains("shaping.dead_zone = 0.9"),
        "{e}"
    );
    let bad = text.replace("expo = 0.3", "expo = 0.3\nexpoo = 1");
    let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
    assert!(e.contains("expoo"), "{e}");
    let bad = text.replace("east = \"manual\"", "mode = \"manual\"");
    let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
    assert!(e.contains("is the shift button"), "{e}");
    let bad = text.replace("east = \"manual\"", "east = \"hover\"");
    let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
    assert!(
        e.contains("buttons.press.east") || e.contains("hover"),
        "{e}"
    );
    let bad = text.replace("surge = \"right-stick-y\"", "surge = \"right-stick-q\"");
    let e = Mapping::from_toml(&bad, "m.toml").unwrap_err().to_string();
    assert!(e.contains("axes.surge"), "{e}");
}

#[test]
fn events_serialise_as_flat_json_lines() {
    let e = InputEvent::Button {
        pad: 0,
        button: PadButton::Start,
        pressed: true,
    };
    let j = serde_json::to_string(&e).unwrap();
    assert_eq!(
        j,
        r#"{"kind":"button","pad":0,"button":"start","pressed":true}"#
    );
    let a: InputEvent =
        serde_json::from_str(r#"{"kind":"action","action":{"nudge":{"dof":"surge","step":0.25}}}"#)
            .unwrap();
    assert_eq!(
        a,
        InputEvent::Action {
            action: Action::Nudge {
                dof: Dof::Surge,
                step: 0.25
            }
        }
    );
}
