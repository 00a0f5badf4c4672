use super::server::{ControlRefusal, Plant};
use super::*;
use crate::link::SimControl;
use crate::wire::SimMsg;
use tether_plant::Params;
use tether_plant::Simulator;

fn packet(magic: u16, rate: u16, frame: u32, pwm: &[u16]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(magic.to_le_bytes());
    b.extend(rate.to_le_bytes());
    b.extend(frame.to_le_bytes());
    for p in pwm {
        b.extend(p.to_le_bytes());
    }
    b
}

#[test]
fn servo_packets_parse_and_anything_else_is_refused() {
    let mut pwm = [1500u16; 16];
    pwm[0] = 1400;
    // SERVO10 is the camera mount's tilt on ArduSub SITL (1754 µs level, as observed).
    pwm[9] = 1754;
    pwm[15] = 0;
    let p = parse_servo_packet(&packet(MAGIC_16, 1200, 7, &pwm)).unwrap();
    assert_eq!(
        (p.frame_rate, p.frame_count, p.pwm[0], p.pwm[7]),
        (1200, 7, 1400, 1500)
    );
    assert_eq!(p.aux_pwm, [1500, 1754, 1500, 1500, 1500, 1500, 1500, 0]);
    let p32 = parse_servo_packet(&packet(MAGIC_32, 400, 1, &[1600u16; 32])).unwrap();
    assert_eq!(p32.pwm, [1600; 8]);
    assert!(parse_servo_packet(&packet(MAGIC_16, 1200, 7, &[1500u16; 15])).is_none());
    assert!(parse_servo_packet(&packet(1234, 1200, 7, &pwm)).is_none());
    assert!(parse_servo_packet(&packet(MAGIC_16, 0, 7, &pwm)).is_none());
    assert!(parse_servo_packet(&[]).is_none());
}

#[test]
fn ardusubs_forward_pwm_drives_the_thesis_thrusters_forward() {
    let p = Params::bluerov2_heavy();
    let map = MotorMap::from_geometry(p.t()).unwrap();
    // x = 500 at gain 0.5: channels 1..4 = 1400, 1400, 1600, 1600 (README, observed).
    let u = thruster_commands(&map, &[1400, 1400, 1600, 1600, 1500, 1500, 1500, 1500]);
    let tau = p.t() * p.thrust_curve().forces_n(&u);
    assert!(
        tau[0] > 20.0 && tau[1].abs() < 1e-9 && tau[5].abs() < 1e-9,
        "{tau:?}"
    );
    // z = 250: channels 5..8 at 1600 push down (+Z).
    let u = thruster_commands(&map, &[1500, 1500, 1500, 1500, 1600, 1600, 1600, 1600]);
    let tau = p.t() * p.thrust_curve().forces_n(&u);
    assert!(
        tau[2] > 10.0 && tau[3].abs() < 1e-9 && tau[4].abs() < 1e-9,
        "{tau:?}"
    );
    assert_eq!(thruster_commands(&map, &[0; 8]), Vector8::zeros());
}

#[test]
fn sim_messages_change_the_running_plant_and_outages_are_refused() {
    let p = Params::bluerov2_heavy();
    let mut plant = Plant {
        nominal: p.clone(),
        params: p.clone(),
        env: tether_plant::Environment::still(),
    };
    let mut sim = Simulator::new(
        p.clone(),
        plant.env,
        State::at_rest(&Default::default()),
        1e-3,
    )
    .unwrap();
    let msg = |c: &SimControl| serde_json::to_vec(&SimMsg::of(c, PHYSICS_ID, "t")).unwrap();
    let current = SimControl::SetCurrent(Vector3::new(0.3, -0.1, 0.05));
    let text = plant.apply(&msg(&current), Some(&mut sim)).unwrap();
    assert_eq!(text, "current set to [0.300, -0.100, 0.050] m/s NED");
    assert_eq!(sim.env().current_ned_m_s, Vector3::new(0.3, -0.1, 0.05));
    let unc = SimControl::SetUncertainty {
        fraction: 0.1,
        seed: 7,
    };
    plant.apply(&msg(&unc), Some(&mut sim)).unwrap();
    assert_eq!(sim.params(), &p.with_uncertainty(0.1, 7));
    assert_ne!(sim.params(), &p);
    // An outage would stop ArduSub's clock: refused, saying whose it is.
    let why = plant
        .apply(
            &msg(&SimControl::Outage { duration_s: 1.0 }),
            Some(&mut sim),
        )
        .unwrap_err();
    assert_eq!(why, ControlRefusal::LinkOutage);
    assert!(why.to_string().contains("the link's"), "{why}");
    // Another vehicle's message, and garbage: refused, the plant unchanged.
    let other = serde_json::to_vec(&SimMsg::of(&current, "rov1", "t")).unwrap();
    assert!(plant.apply(&other, Some(&mut sim)).is_err());
    assert!(plant.apply(b"{", Some(&mut sim)).is_err());
    let bad = SimControl::SetUncertainty {
        fraction: 1.5,
        seed: 1,
    };
    assert!(plant.apply(&msg(&bad), Some(&mut sim)).is_err());
    assert_eq!(sim.params(), &p.with_uncertainty(0.1, 7));
    // Before SITL's first packet the plant does not exist yet: kept for when it does.
    let mut later = plant.clone();
    later
        .apply(&msg(&SimControl::SetCurrent(Vector3::x())), None)
        .unwrap();
    assert_eq!(later.env.current_ned_m_s, Vector3::x());
}

#[test]
fn control_ports_follow_the_sitl_instance() {
    assert_eq!(control_address(0).unwrap().port(), 9003);
    assert_eq!(control_address(2).unwrap().port(), 9023);
    assert!(control_address(7000).is_none());
}

#[test]
fn the_state_message_has_no_space_after_the_colons() {
    let m = state_json(
        1.5,
        &Vector3::zeros(),
        &Vector3::new(0.0, 0.0, -9.80665),
        &Vector3::new(1.0, 2.0, 3.0),
        &Vector3::zeros(),
        [1.0, 0.0, 0.0, 0.0],
    );
    assert!(m.starts_with('\n') && m.ends_with('\n'));
    assert!(!m.contains(": "), "{m}");
    assert!(
        m.contains("\"accel_body\":[0.000000000, 0.000000000, -9.806650000]"),
        "{m}"
    );
    assert!(
        m.contains("\"position\":[1.000000000, 2.000000000, 3.000000000]"),
        "{m}"
    );
}
