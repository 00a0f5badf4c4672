//! The MAVLink ground station against the simulated ArduSub in one process, over UDP and TCP
//! on 127.0.0.1, and the vehicle's receive path under bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::net::UdpSocket;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use tether_plant::{Params, State};
use tether_transport::mavlink::{MavSimConfig, MavSimStats, serve_mavlink};
use tether_transport::{CancelToken, Command, Link, MavlinkLink, MavlinkOptions, SimConfig};

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Vehicle {
    cancel: CancelToken,
    thread: Option<JoinHandle<MavSimStats>>,
}

impl Vehicle {
    fn start(address: String, params: Vec<(String, f32)>) -> Vehicle {
        let cancel = CancelToken::new();
        let c = cancel.clone();
        let thread = std::thread::spawn(move || {
            let cfg = MavSimConfig {
                address,
                sim: SimConfig::new(
                    Params::bluerov2_heavy(),
                    State::at_rest(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)),
                ),
                key: None,
                params,
                position: true,
            };
            serve_mavlink(&cfg, &c, &mut |_| {}).unwrap()
        });
        std::thread::sleep(Duration::from_millis(100));
        Vehicle {
            cancel,
            thread: Some(thread),
        }
    }

    fn stop(mut self) -> MavSimStats {
        self.cancel.cancel(tether_transport::StopReason::Signal);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        self.cancel.cancel(tether_transport::StopReason::Signal);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn newest(link: &mut MavlinkLink, for_s: f64, cmd: &Command) -> tether_transport::Telemetry {
    let t0 = Instant::now();
    let mut last = None;
    while t0.elapsed().as_secs_f64() < for_s {
        link.send(cmd).unwrap();
        if let Some(t) = link.recv(Duration::from_millis(20)).unwrap() {
            last = Some(t);
        }
    }
    last.expect("telemetry")
}

#[test]
fn the_ground_station_arms_flies_and_reads_the_vehicle_over_udp() {
    let port = free_udp_port();
    let v = Vehicle::start(format!("udpin:127.0.0.1:{port}"), vec![]);
    let mut link = MavlinkLink::connect(
        &format!("udpout:127.0.0.1:{port}"),
        &MavlinkOptions::default(),
        &Params::bluerov2_heavy(),
        Duration::from_secs(5),
    )
    .unwrap();
    assert!(link.capabilities().position);
    assert!(!link.capabilities().thruster_commands);
    let notices = link.notices();
    assert!(
        notices.iter().any(|n| n.contains("MANUAL, disarmed")),
        "{notices:?}"
    );
    assert!(
        !notices.iter().any(|n| n.contains("JS_GAIN_DEFAULT")),
        "the gain was read: {notices:?}"
    );
    let t = newest(&mut link, 0.3, &Command::NEUTRAL);
    assert!(!t.armed);
    assert!((t.eta[2] - 10.0).abs() < 0.2, "depth {}", t.eta[2]);
    // Arm and push forward at 10 % of full stick for 2 s.
    let fwd = Command::wrench(true, Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0));
    let t1 = newest(&mut link, 2.0, &fwd);
    assert!(t1.armed, "armed through COMMAND_LONG");
    assert!(t1.eta[0] > 0.1, "surged: x = {}", t1.eta[0]);
    assert!(t1.nu[0] > 0.05, "u = {}", t1.nu[0]);
    // SERVO_OUTPUT_RAW through the motor map: the horizontal thrusters push, forward.
    assert!(
        t1.u.iter().take(4).all(|u| u.abs() > 0.05),
        "u = {:?}",
        t1.u
    );
    let h = link.health().unwrap();
    assert!(h.received > 50, "{h:?}");
    assert!(h.last_rtt_s.is_some_and(|r| r < 0.05), "{h:?}");
    // Disarm.
    let t2 = newest(&mut link, 0.5, &Command::NEUTRAL);
    assert!(!t2.armed);
    drop(link);
    let stats = v.stop();
    assert!(stats.manual_control > 30, "{stats:?}");
    assert_eq!(stats.rx.dropped(), 0, "{stats:?}");
}
