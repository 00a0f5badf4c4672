//! The vehicle server against ≥ 10 000 bad payloads on a real Zenoh session (loopback): every
//! one is rejected and counted by reason, nothing moves the vehicle, and it keeps running and
//! obeying a good console afterwards.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::time::{Duration, Instant};

use nalgebra::Vector6;
use tether_plant::{Params, State};
use tether_transport::wire::{self, StatusMsg};
use tether_transport::zenoh::{ServeConfig, ZenohOptions};
use tether_transport::{CancelToken, Command, Link, SimConfig, ZenohLink};
use zenoh::Wait;

/// xorshift64*: a fixed-seed generator, so the payloads are the same every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

const GOOD: &str = r#"{"v":1,"vehicle":"bad1","console":"fuzz","seq":1,"sent_unix_s":1.0,"armed":true,"thrusters":[0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5]}"#;

/// One bad payload: random bytes, a truncated or mutated good command, another version,
/// another vehicle, NaN, out of range, unknown fields, from a console without a token.
fn bad(rng: &mut Rng) -> Vec<u8> {
    match rng.below(9) {
        0 => (0..rng.below(200)).map(|_| rng.next() as u8).collect(),
        1 => GOOD.as_bytes()[..rng.below(GOOD.len() as u64) as usize].to_vec(),
        2 => {
            let mut b = GOOD.as_bytes().to_vec();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(b.len() as u64) as usize;
                b[i] = rng.next() as u8;
            }
            // A mutation can land in a digit and stay valid: keep only the broken ones.
            if serde_json::from_slice::<serde_json::Value>(&b).is_ok() {
                b.truncate(b.len() / 2);
            }
            b
        }
        3 => GOOD
            .replace("\"v\":1", &format!("\"v\":{}", 2 + rng.below(100)))
            .into(),
        4 => GOOD.replace("bad1", "other").into(),
        5 => GOOD.replace("0.5,0.5,0.5", "NaN,0.5,0.5").into(),
        6 => GOOD
            .replace(
                "0.5,0.5,0.5",
                &format!("{},0.5,0.5", 1.01 + (rng.below(1000) as f64) / 10.0),
            )
            .into(),
        7 => GOOD
            .replace("\"armed\":true", "\"armed\":true,\"boost\":1")
            .into(),
        _ => GOOD.replace("\"fuzz\"", "\"no-token\"").into(),
    }
}

#[test]
fn ten_thousand_bad_payloads_are_rejected_counted_and_move_nothing() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let cancel = CancelToken::new();
    let mut sim = SimConfig::new(
        Params::bluerov2_heavy(),
        State::at_rest(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)),
    );
    sim.period_s = sim.plant_dt_s;
    sim.command_timeout_s = 0.5;
    let cfg = ServeConfig {
        vehicle_id: "bad1".into(),
        zenoh: ZenohOptions {
            listen: vec![ep.clone()],
            ..ZenohOptions::default()
        },
        sim,
        telemetry_hz: 50.0,
    };
    let server = {
        let cancel = cancel.clone();
        std::thread::Builder::new()
            .name("test-vehicle".into())
            .spawn(move || tether_transport::zenoh::serve(&cfg, &cancel, &mut |_| {}))
            .unwrap()
    };
    // The fuzzer is a peer of its own (the zenoh crate's session, not tether's) and a console
    // with a token (so its well-formed commands are judged on content).
    let mut zcfg = zenoh::Config::default();
    zcfg.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
        .unwrap();
    zcfg.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    // The vehicle may not listen yet when this session opens: retry the connection every
    // 100 ms (zenoh's default backs off from 1 s to 4 s, most of the wait below).
    zcfg.insert_json5(
        "connect/retry",
        "{period_init_ms: 100, period_max_ms: 200, period_increase_factor: 1.0}",
    )
    .unwrap();
    let s = zenoh::open(zcfg).wait().unwrap();
    let _token = s
        .liveliness()
        .declare_token(wire::console_key("bad1", "fuzz"))
        .wait()
        .unwrap();
    let status = || -> Option<StatusMsg> {
        let r = s
            .get(wire::status_key("bad1"))
            .timeout(Duration::from_secs(1))
            .wait()
            .ok()?;
        let mut st = None;
        while let Ok(reply) = r.recv() {
            if let Ok(smp) = reply.result() {
                st = StatusMsg::parse(&smp.payload().to_bytes()).ok();
            }
        }
        st
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    while status().is_none_or(|st| !st.consoles.contains(&"fuzz".to_owned())) {
        assert!(
            Instant::now() < deadline,
            "the vehicle never saw the fuzzer's token"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut rng = Rng(0x7e7e_7e7e_1234_5678);
    let n = 10_000;
    for i in 0..n {
        s.put(wire::command_key("bad1"), bad(&mut rng))
            .wait()
            .unwrap();
        if i % 500 == 0 {
            std::thread::sleep(Duration::from_millis(5)); // let the vehicle keep up
        }
    }
    // Wait until all are counted.
    let deadline = Instant::now() + Duration::from_secs(20);
    let st = loop {
        let st = status().unwrap();
        if st.rejected.total() >= n {
            break st;
        }
        assert!(
            Instant::now() < deadline,
            "only {} counted: {:?}",
            st.rejected.total(),
            st.rejected
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(st.rejected.total(), n, "{:?}", st.rejected);
    assert_eq!(st.commands_accepted, 0);
    assert!(!st.armed && st.commander.is_none(), "{st:?}");
    let r = st.rejected;
    assert!(
        r.malformed > 1000
            && r.version > 500
            && r.wrong_vehicle > 500
            && r.out_of_range > 500
            && r.not_commander > 500,
        "every reason exercised: {r:?}"
    );
    // Still running, and a good console flies it.
    let opts = ZenohOptions {
        connect: vec![ep.clone()],
        ..ZenohOptions::default()
    };
    let mut link = ZenohLink::connect("bad1", "good", &opts, Duration::from_secs(5)).unwrap();
    let t0 = link.recv(Duration::from_secs(2)).unwrap().unwrap();
    assert!(
        t0.u.iter().all(|u| *u == 0.0) && !t0.armed,
        "nothing moved the thrusters"
    );
    let mut last = t0;
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        link.send(&Command::thrusters(
            true,
            tether_plant::Vector8::repeat(0.1),
        ))
        .unwrap();
        if let Some(t) = link.recv(Duration::from_millis(10)).unwrap() {
            last = t;
        }
    }
    assert!(last.armed && last.t_s > t0.t_s, "{last:?}");
    drop(link);
    cancel.cancel(tether_transport::StopReason::Signal);
    server.join().unwrap().unwrap();
}
