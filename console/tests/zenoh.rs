//! The Zenoh link end to end, real sessions on 127.0.0.1: `tether sim --zenoh` as the vehicle,
//! eclipse-zenoh (Python) and tether's console as peers, zenoh's own router mode in between.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, free_port, ok_json, python, temp_dir, tether};
use serde_json::Value;

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

fn peer() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/zenoh_peer.py")
}

/// `tether vehicles --json` through `connect`: tether's own vehicles.
fn vehicles(connect: &str, extra: &[&str]) -> Vec<Value> {
    let mut args = vec![
        "vehicles",
        "--zenoh-connect",
        connect,
        "--json",
        "--timeout",
        "1",
        "--only",
        "tether",
    ];
    args.extend_from_slice(extra);
    ok_json(&tether(&args))["tether"]
        .as_array()
        .unwrap()
        .clone()
}

/// `tether sim --zenoh --vehicle-id ID` with `args`, once `tether vehicles` through `seen_via`
/// lists it.
fn sim(id: &str, args: &[&str], seen_via: &str, extra: &[&str]) -> Proc {
    let p = Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args(["sim", "--zenoh", "--vehicle-id", id])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        &format!("tether sim {id}"),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    while !vehicles(seen_via, extra).iter().any(|v| v["vehicle"] == id) {
        assert!(Instant::now() < deadline, "vehicle {id} never came up");
        std::thread::sleep(Duration::from_millis(100));
    }
    p
}

fn status_of(connect: &str, id: &str) -> Value {
    vehicles(connect, &[])
        .into_iter()
        .find(|v| v["vehicle"] == id)
        .unwrap_or_else(|| panic!("{id} not listed"))["status"]
        .clone()
}

#[test]
fn a_python_peer_flies_the_vehicle_as_the_plant_predicts() {
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim("py1", &["--listen", &ep], &ep, &[]);
    let out = Command::new(python())
        .arg(peer())
        .args(["fly", &ep, "py1", "3", "0.25", "0", "0", "0", "0", "0"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["received"].as_u64().unwrap() >= 100,
        "telemetry at 50 Hz: {v}"
    );
    let (start, end) = (&v["start"], &v["end"]);
    assert_eq!(end["armed"], true);
    assert_eq!(end["commander"], "py");
    // The thrusters the vehicle applied for the peer's wrench, through tether simulate from
    // the same start: the same surge within 10 %.
    let u: Vec<String> = end["u"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap().to_string())
        .collect();
    let eta: Vec<String> = start["eta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let nu: Vec<String> = start["nu"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let dt = end["t_s"].as_f64().unwrap() - start["t_s"].as_f64().unwrap();
    let sim = ok_json(&tether(&[
        "simulate",
        "--seconds",
        &format!("{dt:.3}"),
        "--thrust",
        &u.join(","),
        "--eta",
        &eta.join(","),
        "--nu",
        &nu.join(","),
        "--json",
    ]));
    let want = sim["final"]["nu"][0].as_f64().unwrap();
    let got = end["nu"][0].as_f64().unwrap();
    assert!(want > 0.2, "the plant surges: {want}");
    assert!(
        (got - want).abs() <= 0.1 * want,
        "surge over zenoh {got} m/s vs the embedded plant {want} m/s"
    );
    let dx = end["eta"][0].as_f64().unwrap() - start["eta"][0].as_f64().unwrap();
    let want_dx = sim["final"]["eta"][0].as_f64().unwrap() - start["eta"][0].as_f64().unwrap();
    assert!(
        (dx - want_dx).abs() <= 0.1 * want_dx,
        "moved {dx} m vs {want_dx} m"
    );
}

const HOLD: &str = "name = \"zenoh-hold\"\ncontroller = \"model-based\"\nseed = 1\nduration_s = 20.0\n\n\
[[step]]\nat_s = 0.0\ncurrent = [0.3, 0.0, 0.0]\ngoal = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]\n\n\
[[expect]]\nfrom_s = 15.0\nto_s = 20.0\neta = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]\n\
tolerance = [0.1, 0.1, 0.1, 0.05, 0.05, 0.05]\n";

fn final_eta(report: &Value) -> Vec<f64> {
    report["final_eta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn a_mission_over_zenoh_holds_station_in_a_current_like_the_embedded_link() {
    let dir = temp_dir("zenoh-mission");
    let m = dir.join("hold.toml");
    std::fs::write(&m, HOLD).unwrap();
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim("hold1", &["--listen", &ep], &ep, &[]);
    let rrd = dir.join("hold.rrd");
    let z = ok_json(&tether(&[
        "run",
        m.to_str().unwrap(),
        "--link",
        "zenoh:hold1",
        "--zenoh-connect",
        &ep,
        "--rrd",
        rrd.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(z["passed"], true, "{z}");
    assert_eq!(z["link"], "zenoh:hold1");
    // The link's health is in the recording: a round trip per tick, the loss count.
    let r = common::review(&rrd);
    assert!(
        r["samples"]["link/rtt_ms"].as_u64().unwrap() >= 1000,
        "{}",
        r["samples"]
    );
    assert!(r["samples"]["link/lost"].as_u64().unwrap() >= 1000);
    let embedded = ok_json(&tether(&["run", m.to_str().unwrap(), "--json"]));
    assert_eq!(embedded["passed"], true);
    let (a, b) = (final_eta(&z), final_eta(&embedded));
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < 0.05, "zenoh {a:?} vs embedded {b:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_same_mission_passes_through_zenohs_router() {
    let dir = temp_dir("zenoh-router");
    let m = dir.join("hold.toml");
    std::fs::write(
        &m,
        HOLD.replace("duration_s = 20.0", "duration_s = 16.0")
            .replace("from_s = 15.0\nto_s = 20.0", "from_s = 14.0\nto_s = 16.0"),
    )
    .unwrap();
    let port = free_port();
    let router_ep = endpoint(port);
    // zenoh's own router (eclipse-zenoh in router mode), nothing of tether's in between.
    let mut router = Proc::spawn(
        Command::new(python())
            .arg(peer())
            .args(["router", &router_ep])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
        "zenoh router",
    );
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(router.child().stdout.as_mut().unwrap()),
        &mut line,
    )
    .unwrap();
    assert!(line.contains("router up"), "{line}");
    let client = ["--zenoh-mode", "client"];
    let _sim = sim(
        "routed1",
        &[
            "--zenoh-mode",
            "client",
            "--connect",
            &router_ep,
            "--listen",
            "tcp/127.0.0.1:0",
        ],
        &router_ep,
        &client,
    );
    let z = ok_json(&tether(&[
        "run",
        m.to_str().unwrap(),
        "--link",
        "zenoh:routed1",
        "--zenoh-connect",
        &router_ep,
        "--zenoh-mode",
        "client",
        "--json",
    ]));
    assert_eq!(z["passed"], true, "{z}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn killing_the_console_disarms_the_vehicle_within_the_command_timeout() {
    let dir = temp_dir("zenoh-kill");
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim(
        "kill1",
        &["--listen", &ep, "--command-timeout", "0.5"],
        &ep,
        &[],
    );
    let console = common::headless_pilot(
        &dir,
        &["--link", "zenoh:kill1", "--zenoh-connect", &ep],
        Stdio::null(),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    while status_of(&ep, "kill1")["armed"] != true {
        assert!(Instant::now() < deadline, "never armed");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Watch the telemetry from here (an independent peer), then SIGKILL the console.
    let mut watch = Proc::spawn(
        Command::new(python())
            .arg(peer())
            .args(["listen", &ep, "kill1", "3"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
        "watcher",
    );
    std::thread::sleep(Duration::from_millis(300));
    let killed = Instant::now();
    console.signal(libc::SIGKILL);
    let mut disarmed_after = None;
    while killed.elapsed() < Duration::from_secs(3) {
        if status_of(&ep, "kill1")["armed"] == false {
            disarmed_after = Some(killed.elapsed().as_secs_f64());
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let after = disarmed_after.expect("still armed 3 s after the console died");
    // The status query itself takes a few tens of ms: the bound is the issue's.
    assert!(
        after <= 0.5 + 0.2 + 0.1,
        "disarmed {after:.3} s after the kill"
    );
    // Whichever failsafe acted first: the command timeout, or the console's liveliness token
    // going with its TCP connection (a killed process's sockets close at once).
    let st = status_of(&ep, "kill1");
    let why = st["failsafe_reason"].as_str().unwrap();
    assert!(
        why.contains("no valid command") || why.contains("went away"),
        "{st}"
    );
    assert_eq!(st["mode"], "failsafe");
    watch.stop();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_vehicles_are_listed_and_flown_separately_and_a_second_console_is_refused() {
    let (pa, pb) = (free_port(), free_port());
    let (ea, eb) = (endpoint(pa), endpoint(pb));
    let _a = sim("twin-a", &["--listen", &ea], &ea, &[]);
    let _b = sim("twin-b", &["--listen", &eb, "--connect", &ea], &ea, &[]);
    // One network: through twin-a's endpoint both are listed (zenoh's gossip tells the new
    // peer about twin-b within moments).
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let ids: Vec<String> = vehicles(&ea, &[])
            .iter()
            .map(|v| v["vehicle"].as_str().unwrap().to_owned())
            .collect();
        if ids.contains(&"twin-a".into()) && ids.contains(&"twin-b".into()) {
            break;
        }
        assert!(Instant::now() < deadline, "listed {ids:?}");
        std::thread::sleep(Duration::from_millis(200));
    }
    // A Python console flies twin-a; twin-b stays disarmed.
    let fly = Command::new(python())
        .arg(peer())
        .args(["fly", &ea, "twin-a", "1", "0.2", "0", "0", "0", "0", "0"])
        .output()
        .unwrap();
    assert!(
        fly.status.success(),
        "{}",
        String::from_utf8_lossy(&fly.stderr)
    );
    let a = status_of(&ea, "twin-a");
    let b = status_of(&eb, "twin-b");
    assert!(a["commands_accepted"].as_u64().unwrap() >= 50, "{a}");
    assert_eq!(b["commands_accepted"], 0, "{b}");
    // While one console holds twin-b, another console's commands are refused.
    let mut holder = Proc::spawn(
        Command::new(python())
            .arg(peer())
            .args(["fly", &eb, "twin-b", "4", "0", "0", "0", "0", "0", "0.1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "holder",
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while status_of(&eb, "twin-b")["commander"] != "py" {
        assert!(Instant::now() < deadline, "the holder never took command");
        std::thread::sleep(Duration::from_millis(50));
    }
    let dir = temp_dir("zenoh-second");
    let script = common::arm_script(&dir);
    let second = tether(&[
        "pilot",
        "--headless",
        "--realtime",
        "--no-gamepad",
        "--duration",
        "1",
        "--link",
        "zenoh:twin-b",
        "--zenoh-connect",
        &eb,
        "--console-id",
        "second",
        "--input",
        script.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        second.status.success(),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    let st = status_of(&eb, "twin-b");
    assert_eq!(st["commander"], "py", "{st}");
    assert!(
        st["rejected"]["not_commander"].as_u64().unwrap() >= 50,
        "{st}"
    );
    holder.stop();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_the_credentials_a_peer_reads_nothing_and_commands_nothing() {
    let dir = temp_dir("zenoh-auth");
    let creds = dir.join("credentials.txt");
    std::fs::write(&creds, "tether:s3cret\n").unwrap();
    let port = free_port();
    let ep = endpoint(port);
    let server_cfg = dir.join("server.json5");
    std::fs::write(
        &server_cfg,
        format!(
            "{{ transport: {{ auth: {{ usrpwd: {{ user: \"tether\", password: \"s3cret\", dictionary_file: \"{}\" }} }} }} }}",
            creds.display()
        ),
    )
    .unwrap();
    let client_cfg = dir.join("client.json5");
    std::fs::write(
        &client_cfg,
        "{ transport: { auth: { usrpwd: { user: \"tether\", password: \"s3cret\" } } } }",
    )
    .unwrap();
    let with = ["--zenoh-config", client_cfg.to_str().unwrap()];
    let _sim = sim(
        "auth1",
        &[
            "--listen",
            &ep,
            "--zenoh-config",
            server_cfg.to_str().unwrap(),
        ],
        &ep,
        &with,
    );
    // Without credentials: nothing listed, no telemetry, and its commands never arrive.
    assert!(vehicles(&ep, &[]).is_empty(), "listed without credentials");
    let out = Command::new(python())
        .arg(peer())
        .args(["listen", &ep, "auth1", "2"])
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["received"], 0, "{v}");
    let fly = Command::new(python())
        .arg(peer())
        .args(["fly", &ep, "auth1", "1", "0.2", "0", "0", "0", "0", "0"])
        .output()
        .unwrap();
    assert!(!fly.status.success(), "flew without credentials");
    let st = &vehicles(&ep, &with)[0]["status"];
    assert_eq!(st["commands_accepted"], 0, "{st}");
    // With them: telemetry.
    let out = Command::new(python())
        .arg(peer())
        .args(["listen", &ep, "auth1", "1.5", client_cfg.to_str().unwrap()])
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["received"].as_u64().unwrap() >= 40, "{v}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_link_measures_the_round_trip() {
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim("bench1", &["--listen", &ep], &ep, &[]);
    let j = ok_json(&tether(&[
        "bench",
        "link",
        "--link",
        "zenoh:bench1",
        "--zenoh-connect",
        &ep,
        "--exchanges",
        "300",
        "--json",
    ]));
    let rtt = &j["round_trip"];
    assert_eq!(rtt["n"], 300, "{j}");
    let (p50, p99) = (
        rtt["p50_us"].as_f64().unwrap(),
        rtt["p99_us"].as_f64().unwrap(),
    );
    assert!(p50 > 0.0 && p50 <= p99, "{rtt}");
    // 50 Hz telemetry over the measured second (the echoes of the commands come on top).
    let hz = j["telemetry_hz"].as_f64().unwrap();
    assert!(hz >= 45.0, "{j}");
    // Telemetry is published with congestion control "drop" (a vehicle never blocks on a slow
    // link): under the bench's burst of echoes a few may drop, never many.
    let lost = j["lost"].as_u64().unwrap();
    let received = j["telemetry_received"].as_u64().unwrap();
    assert!(
        lost * 100 <= received,
        "{lost} of {received} telemetry lost: {j}"
    );
}

#[test]
fn experiment_step_over_zenoh_matches_the_lockstep_response() {
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim("step1", &["--listen", &ep], &ep, &[]);
    let args = [
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "12",
        "--json",
    ];
    let mut remote: Vec<&str> = args.to_vec();
    remote.extend(["--link", "zenoh:step1", "--zenoh-connect", &ep]);
    let z = ok_json(&tether(&remote));
    let l = ok_json(&tether(&args));
    let (zy, ly) = (&z["dofs"]["yaw"], &l["dofs"]["yaw"]);
    let (zs, ls) = (
        zy["settling_time_s"].as_f64().expect("settled over zenoh"),
        ly["settling_time_s"].as_f64().unwrap(),
    );
    assert!(
        (zs - ls).abs() <= 0.2,
        "settling {zs} s over zenoh vs {ls} s lock-step"
    );
    let (zo, lo) = (
        zy["overshoot_pct"].as_f64().unwrap(),
        ly["overshoot_pct"].as_f64().unwrap(),
    );
    assert!((zo - lo).abs() <= 0.5, "overshoot {zo} % vs {lo} %");
    assert_eq!(z["link"], "zenoh:step1");
}

/// Station keeping on the console's own EKF (issue #27): the vehicle publishes its instruments'
/// samples, not truth, for the topside filter.
const NAV_HOLD: &str = "name = \"zenoh-nav\"\ncontroller = \"sliding-mode\"\nseed = 1\nduration_s = 25.0\n\
current_known = false\nnavigation = \"ekf\"\nsensors = \"full\"\n\n\
[[step]]\nat_s = 0.0\ncurrent = [0.2, 0.1, 0.0]\ngoal = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]\n\n\
[[expect]]\nfrom_s = 15.0\nto_s = 25.0\neta = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]\n\
tolerance = [0.15, 0.15, 0.05, 0.05, 0.05, 0.05]\n";

#[test]
fn a_zenoh_vehicle_publishes_its_sensor_samples_and_the_console_flies_on_its_own_ekf() {
    let dir = temp_dir("zenoh-nav");
    let m = dir.join("nav.toml");
    std::fs::write(&m, NAV_HOLD).unwrap();
    let port = free_port();
    let ep = endpoint(port);
    let _sim = sim("nav1", &["--listen", &ep, "--sensors", "full"], &ep, &[]);
    assert_eq!(status_of(&ep, "nav1")["capabilities"]["sensors"], true);
    // An independent peer reads the samples as transport/ZENOH.md documents them.
    let py = common::run_peer("zenoh_peer.py", &["sensors", &ep, "nav1", "2"]);
    let n = |k: &str| py["per_sensor"][k].as_u64().unwrap_or(0);
    // In 2 s: IMU at 100 Hz, depth and compass at 10 Hz or more, DVL pings, USBL at 1 Hz.
    assert!(n("imu") >= 150, "{py}");
    assert!(n("depth") >= 15 && n("compass") >= 15, "{py}");
    assert!(n("dvl") >= 5 && n("usbl") >= 1, "{py}");
    assert_eq!(py["monotonic"], true, "{py}");
    let depth = py["last"]["depth"]["depth_m"].as_f64().unwrap();
    assert!((depth - 10.0).abs() < 0.5, "{py}");
    let z = ok_json(&tether(&[
        "run",
        m.to_str().unwrap(),
        "--link",
        "zenoh:nav1",
        "--zenoh-connect",
        &ep,
        "--json",
    ]));
    assert_eq!(z["passed"], true, "{z}");
    let events = z["events"].to_string();
    assert!(events.contains("EKF on `full` started"), "{events}");
    std::fs::remove_dir_all(&dir).unwrap();
}
