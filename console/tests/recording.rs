//! Rerun recordings end to end: files checked with Rerun's own CLI (`rerun rrd verify`) and an
//! independent reader (rerun-sdk's Python `RrdReader`), `tether review` against the live numbers,
//! and what Ctrl-C and `kill -9` leave behind.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{Proc, ok_json, temp_dir, tether};

/// rerun-sdk's native `rerun` binary (the venv's `rerun` is a Python wrapper that starts it as
/// its child): started directly so that stopping the test's process stops the server.
fn rerun_native() -> PathBuf {
    let lib = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/lib");
    std::fs::read_dir(&lib)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run scripts/setup.sh (make test does)",
                lib.display()
            )
        })
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
        .find(|p| p.is_file())
        .expect("rerun-sdk's native rerun binary in .venv (scripts/setup.sh installs it)")
}

fn venv_bin(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../.venv/bin")
        .join(name);
    assert!(
        p.exists(),
        "{} missing: run scripts/setup.sh (make test does)",
        p.display()
    );
    p
}

fn rrd_verify(path: &Path) -> Output {
    Command::new(venv_bin("rerun"))
        .args(["rrd", "verify"])
        .arg(path)
        .output()
        .unwrap()
}

fn python_read(path: &Path, entities: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/rrd_check.py");
    let out = Command::new(venv_bin("python"))
        .arg(script)
        .arg(path)
        .args(entities)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rrd_check.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn step_recording_verifies_and_an_independent_reader_sees_the_simulated_depth() {
    let dir = temp_dir("step");
    let rrd = dir.join("step.rrd");
    let live = ok_json(&tether(&[
        "experiment",
        "step",
        "--controller",
        "linear",
        "--seconds",
        "30",
        "--rrd",
        rrd.to_str().unwrap(),
        "--json",
    ]));
    let v = rrd_verify(&rrd);
    assert!(
        v.status.success(),
        "rerun rrd verify: {}{}",
        String::from_utf8_lossy(&v.stdout),
        String::from_utf8_lossy(&v.stderr)
    );
    let py = python_read(&rrd, &["/pose/position#2", "/pose/attitude#2"]);
    let entities: Vec<&str> = py["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    for e in [
        "/world",
        "/world/vehicle",
        "/world/vehicle/hull",
        "/world/vehicle/thrusters",
        "/world/goal",
        "/world/trail",
        "/world/current",
        "/world/seabed",
        "/pose/position",
        "/pose/attitude",
        "/goal/position",
        "/error/attitude",
        "/tau/commanded",
        "/tau/achieved",
        "/thrust",
        "/pwm",
        "/nu",
        "/saturation/thrusters",
        "/events",
    ] {
        assert!(entities.contains(&e), "{e} missing from {entities:?}");
    }
    // The last recorded depth is the final depth the simulator reported for the last run (yaw).
    let final_depth = live["dofs"]["yaw"]["final_eta"][2].as_f64().unwrap();
    let recorded = py["final"]["/pose/position#2"].as_f64().unwrap();
    assert!(
        (recorded - final_depth).abs() < 1e-12,
        "recorded {recorded} vs simulated {final_depth}"
    );
    // 6 runs × (30 s × 100 Hz + the initial sample).
    assert_eq!(py["rows"]["/pose/position#2"], 6 * 3001);
    // The controller's internals at 10 Hz: the linear PID's τ is all feedback.
    let internals = python_read(
        &rrd,
        &[
            "/controller/feedforward#0",
            "/controller/feedback#0",
            "/controller/integral#0",
            "/tau/commanded#0",
            "/saturation/mask",
        ],
    );
    let rows = internals["rows"]["/controller/feedback#0"]
        .as_u64()
        .unwrap();
    assert!(
        (6 * 300..=6 * 301).contains(&rows),
        "{rows} internals samples"
    );
    assert_eq!(internals["final"]["/controller/feedforward#0"], 0.0);
    // The last internals sample is at most 90 ms before the last τ sample, at the end of a
    // settled response: the feedback is the commanded surge force.
    let t_of = |e: &str| internals["final_t"][e].as_f64().unwrap();
    let dt = t_of("/tau/commanded#0") - t_of("/controller/feedback#0");
    assert!((0.0..0.095).contains(&dt), "{dt}");
    let v_of = |e: &str| internals["final"][e].as_f64().unwrap();
    let (fb, tau) = (v_of("/controller/feedback#0"), v_of("/tau/commanded#0"));
    assert!((fb - tau).abs() < 1e-3, "feedback {fb} vs τ {tau}");
    assert_eq!(internals["rows"]["/saturation/mask"], 6 * 3001);

    // tether review recomputes the live metrics from the recording.
    let review = ok_json(&tether(&["review", rrd.to_str().unwrap(), "--json"]));
    assert_eq!(review["complete"], true);
    let steps = review["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 6);
    for (step, dof) in steps
        .iter()
        .zip(["surge", "sway", "heave", "roll", "pitch", "yaw"])
    {
        let l = &live["dofs"][dof];
        let (ls, rs) = (
            l["settling_time_s"].as_f64(),
            step["settling_time_s"].as_f64(),
        );
        match (ls, rs) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-6, "{dof}: settling {a} vs {b}"),
            (None, None) => {}
            other => panic!("{dof}: settled live/review {other:?}"),
        }
        let (lo, ro) = (
            l["overshoot_pct"].as_f64().unwrap(),
            step["overshoot_pct"].as_f64().unwrap(),
        );
        assert!((lo - ro).abs() < 1e-9, "{dof}: overshoot {lo} vs {ro}");
        let (le, re) = (
            l["steady_state_error"].as_f64().unwrap(),
            step["steady_state_error"].as_f64().unwrap(),
        );
        assert!((le - re).abs() < 1e-12, "{dof}: sse {le} vs {re}");
    }
    assert!(review["duration_s"].as_f64().unwrap() > 180.0);
    let events = review["events"].as_array().unwrap();
    assert!(
        events
            .iter()
            .any(|e| e["text"].as_str().unwrap().contains("run 6/6"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn wait_for_size(path: &Path, bytes: u64, limit: Duration) {
    let t0 = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(
            t0.elapsed() < limit,
            "{} never reached {bytes} bytes",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn long_step_run(rrd: &Path) -> Proc {
    Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args([
                "experiment",
                "step",
                "--controller",
                "linear",
                "--seconds",
                "20000",
                "--rrd",
            ])
            .arg(rrd)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "tether experiment step",
    )
}

/// The exit status within `limit` (the process is stopped by its drop otherwise).
fn wait_with_timeout(child: &mut Proc, limit: Duration) -> std::process::ExitStatus {
    child
        .wait_timeout(limit)
        .unwrap_or_else(|| panic!("tether did not exit within {limit:?}"))
}

#[test]
fn sigint_mid_run_finishes_a_verifiable_recording() {
    let dir = temp_dir("sigint");
    let rrd = dir.join("int.rrd");
    let mut child = long_step_run(&rrd);
    wait_for_size(&rrd, 1_000_000, Duration::from_secs(60));
    child.signal(libc::SIGINT);
    let status = wait_with_timeout(&mut child, Duration::from_secs(30));
    assert_eq!(status.code(), Some(130), "exit status {status:?}");
    let v = rrd_verify(&rrd);
    assert!(
        v.status.success(),
        "rerun rrd verify: {}",
        String::from_utf8_lossy(&v.stderr)
    );
    let review = ok_json(&tether(&["review", rrd.to_str().unwrap(), "--json"]));
    assert_eq!(review["complete"], true);
    assert!(
        review["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["text"].as_str().unwrap().contains("stopped by signal"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn kill_9_leaves_a_file_readable_up_to_the_last_flush() {
    let dir = temp_dir("kill9");
    let rrd = dir.join("k9.rrd");
    let mut child = long_step_run(&rrd);
    wait_for_size(&rrd, 2_000_000, Duration::from_secs(60));
    child.signal(libc::SIGKILL); // no handler runs, no footer is written
    wait_with_timeout(&mut child, Duration::from_secs(10));
    // Rerun's verifier rejects it (no footer), tether review says so clearly...
    assert!(!rrd_verify(&rrd).status.success());
    let out = tether(&["review", rrd.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("truncated") && err.contains("--partial"),
        "{err}"
    );
    // ...and everything flushed before the kill is still there, for tether and for rerun-sdk.
    let partial = ok_json(&tether(&[
        "review",
        "--partial",
        rrd.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(partial["complete"], false);
    let duration = partial["duration_s"].as_f64().unwrap();
    assert!(duration > 10.0, "only {duration} s readable");
    let py = python_read(&rrd, &["/pose/position#2"]);
    let rows = py["rows"]["/pose/position#2"].as_u64().unwrap();
    // Both readers see the same complete chunks of the truncated file (the series are
    // flushed in batches of 1000 ticks, so pose/z may end a batch before other series).
    assert_eq!(
        Some(rows),
        partial["samples"]["pose/z"].as_u64(),
        "rerun-sdk and tether review disagree on the truncated file"
    );
    assert!(rows >= 1000, "at least one batch of pose/z: {rows}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn review_rejects_non_recordings_truncations_and_other_apps_clearly() {
    let dir = temp_dir("bad");
    let text = dir.join("notes.rrd");
    std::fs::write(&text, "this is not a recording\n").unwrap();
    let out = tether(&["review", text.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("notes.rrd: not a Rerun recording"));

    let good = dir.join("good.rrd");
    ok_json(&tether(&[
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "10",
        "--rrd",
        good.to_str().unwrap(),
        "--json",
    ]));
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = tether(&["review", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cut.rrd: truncated"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let other = dir.join("other.rrd");
    let py = format!(
        "import rerun as rr\nrr.init('someone_else')\nrr.save({:?})\nrr.log('x', rr.Scalars(1.0))\nrr.disconnect()\n",
        other.to_str().unwrap()
    );
    let st = Command::new(venv_bin("python"))
        .args(["-c", &py])
        .status()
        .unwrap();
    assert!(st.success());
    let out = tether(&["review", other.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("application \"someone_else\", not of tether"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn spawn_without_a_viewer_says_how_to_install_one() {
    let out = Command::new(env!("CARGO_BIN_EXE_tether"))
        .args([
            "experiment",
            "step",
            "--dof",
            "yaw",
            "--seconds",
            "1",
            "--rerun",
            "spawn",
        ])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot start the Rerun viewer")
            && err.contains("pip install rerun-sdk==0.36.3"),
        "{err}"
    );
}

#[test]
fn connect_streams_to_a_real_rerun_server_and_fails_fast_without_one() {
    // No viewer: a clear error at once (rerun's client would otherwise block for ever).
    let free_port = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    };
    let port = free_port();
    let url = format!("connect=rerun+http://127.0.0.1:{port}/proxy");
    let out = tether(&[
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "1",
        "--rerun",
        &url,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no Rerun viewer is listening there"));

    // A real gRPC server from rerun-sdk on loopback: live stream and file together.
    let mut server = Proc::spawn(
        Command::new(rerun_native())
            .args([
                "--serve-grpc",
                "--bind",
                "127.0.0.1",
                "--port",
                &port.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "rerun --serve-grpc",
    );
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "rerun --serve-grpc did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let dir = temp_dir("connect");
    let rrd = dir.join("both.rrd");
    let out = tether(&[
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "20",
        "--rerun",
        &url,
        "--rrd",
        rrd.to_str().unwrap(),
        "--json",
    ]);
    server.stop();
    assert!(
        !server.group_alive(),
        "the server and its children are gone"
    );
    let v = ok_json(&out);
    assert!(v["dofs"]["yaw"]["settled"].as_bool().unwrap());
    assert!(rrd_verify(&rrd).status.success());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Xvfb and Mesa's software Vulkan (lavapipe), which the native viewer needs without a screen.
fn headless_display_tools() -> Result<(), String> {
    let xvfb = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).any(|d| d.join("Xvfb").is_file()))
        .unwrap_or(false);
    let lavapipe = std::fs::read_dir("/usr/share/vulkan/icd.d")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .any(|e| e.file_name().to_string_lossy().starts_with("lvp_icd"))
        })
        .unwrap_or(false);
    match (xvfb, lavapipe) {
        (true, true) => Ok(()),
        _ => Err(
            "Xvfb or mesa-vulkan-drivers not installed (`make screenshots` installs them)".into(),
        ),
    }
}

#[test]
fn the_default_blueprint_shows_the_vehicle_in_the_3d_view() {
    if let Err(why) = headless_display_tools() {
        common::skip_unless_ci(&why);
        return;
    }
    let dir = temp_dir("screenshot");
    let rrd = dir.join("path.rrd");
    let out = tether(&[
        "run",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../missions/thesis-path-linear-current.toml")
            .to_str()
            .unwrap(),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A display number and a gRPC port of this test only.
    let display = format!(":{}", 90 + std::process::id() % 100);
    let mut xvfb = Proc::spawn(
        Command::new("Xvfb")
            .args([display.as_str(), "-screen", "0", "1600x900x24"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "Xvfb",
    );
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{}", &display[1..]));
    let t0 = Instant::now();
    while !socket.exists() {
        assert!(t0.elapsed() < Duration::from_secs(10), "Xvfb did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let shot = dir.join("shot.png");
    let mut viewer = Proc::spawn(
        Command::new(rerun_native())
            .env("DISPLAY", &display)
            .args(["--bind", "127.0.0.1", "--port", &port.to_string()])
            .args(["--window-size", "1600x900", "--screenshot-to"])
            .arg(&shot)
            .arg(&rrd)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "rerun --screenshot-to",
    );
    // It exits (102) once the screenshot is written.
    assert!(
        viewer.wait_timeout(Duration::from_secs(120)).is_some(),
        "the viewer did not exit"
    );
    viewer.stop();
    xvfb.stop();
    assert!(shot.is_file(), "no screenshot");
    let check = Command::new(venv_bin("python"))
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/check_screenshot.py"))
        .arg(&shot)
        .arg(dir.join("small.png"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(text.contains("hull yellow covers"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_on_estimates_carries_the_filter_beside_the_truth() {
    let dir = temp_dir("nav");
    let rrd = dir.join("nav.rrd");
    ok_json(&tether(&[
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "10",
        "--navigation",
        "ekf",
        "--rrd",
        rrd.to_str().unwrap(),
        "--json",
    ]));
    let v = rrd_verify(&rrd);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let series = [
        "/navigation/error/position#0",
        "/navigation/sigma/position#0",
        "/navigation/error/attitude#2",
        "/navigation/current#0",
        "/navigation/nees#0",
    ];
    let health = [
        "/navigation/age/usbl",
        "/navigation/sample/usbl#0",
        "/navigation/sample/depth",
        "/navigation/nis#5",
    ];
    let all: Vec<&str> = series.iter().chain(&health).copied().collect();
    let py = python_read(&rrd, &all);
    let entities: Vec<&str> = py["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_str().unwrap())
        .collect();
    for e in [
        "/navigation/estimate/position",
        "/navigation/estimate/attitude",
        "/navigation/error/position",
        "/navigation/sigma/attitude",
        "/navigation/current",
        "/navigation/nees",
    ] {
        assert!(entities.contains(&e), "{e} missing from {entities:?}");
    }
    for s in series {
        // 10 s × 100 Hz + the initial sample.
        assert_eq!(py["rows"][s], 1001, "{s}");
    }
    let last = |s: &str| py["final"][s].as_f64().unwrap();
    let rows = |s: &str| py["rows"][s].as_u64().unwrap();
    // Each sensor's health every tick, its readings when they arrive (USBL at 1 Hz, depth at
    // 10 Hz), the NIS at 10 Hz.
    assert_eq!(rows("/navigation/age/usbl"), 1001);
    assert!(
        (9..=11).contains(&rows("/navigation/sample/usbl#0")),
        "{py}"
    );
    assert!(
        (95..=205).contains(&rows("/navigation/sample/depth")),
        "{py}"
    );
    assert_eq!(rows("/navigation/nis#5"), 101);
    let age = last("/navigation/age/usbl");
    assert!((0.5..1.6).contains(&age), "USBL age {age} s");
    let nis = last("/navigation/nis#5");
    assert!(nis > 0.3 && nis < 10.0, "USBL NIS {nis}");
    // After a 0.5 rad yaw step: the estimate within centimetres and milliradians of the truth,
    // its σ a few centimetres, the NEES finite.
    assert!(last("/navigation/error/position#0").abs() < 0.1);
    assert!(last("/navigation/error/attitude#2").abs() < 0.02);
    let sigma = last("/navigation/sigma/position#0");
    assert!(sigma > 0.001 && sigma < 0.1, "{sigma}");
    assert!(last("/navigation/nees#0").is_finite());
    // Still water: the current estimate stays near zero.
    assert!(last("/navigation/current#0").abs() < 0.05);
    // tether review reports the estimate's error beside the control error, from the file.
    let review = ok_json(&tether(&["review", rrd.to_str().unwrap(), "--json"]));
    let segs = review["segments"].as_array().unwrap();
    assert!(!segs.is_empty());
    for s in segs {
        let e = &s["estimate"];
        let rms = e["rms_position_error_m"].as_f64().unwrap();
        assert!(rms > 0.0 && rms < 0.1, "{s}");
        assert!(e["rms_attitude_error_rad"].as_f64().unwrap() < 0.02, "{s}");
    }
    // A recording flown on the truth has none.
    let truth_rrd = dir.join("truth.rrd");
    ok_json(&tether(&[
        "experiment",
        "step",
        "--dof",
        "yaw",
        "--seconds",
        "5",
        "--rrd",
        truth_rrd.to_str().unwrap(),
        "--json",
    ]));
    let review = ok_json(&tether(&["review", truth_rrd.to_str().unwrap(), "--json"]));
    assert!(
        review["segments"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s.get("estimate").is_none())
    );
}

/// Issue #46: a console that stops draining its sensor queue (a stalled consumer on the
/// real-time simulator, its queue cut to 16) sees the drops per instrument in the link's
/// health, warns once per instrument whose drop goes on, and records both; rerun-sdk reads
/// them back.
#[test]
fn a_stalled_sensor_queue_is_seen_in_link_health_an_event_and_the_recording() {
    use tether_autopilot::navigation::NavigationSpec;
    use tether_autopilot::{ControllerKind, ControllerSpec, LoopConfig};
    use tether_console::pilot::input::Mapping;
    use tether_console::pilot::session::{attach_navigation, build_core, sensors_for};
    use tether_plant::sensors::{SensorKind, SensorSuite};
    use tether_plant::{Params, State};
    use tether_recordings::{EventKind, Level};
    use tether_transport::{EmbeddedSim, Link, SimConfig};

    let eta0 = nalgebra::Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.3);
    let model = Params::bluerov2_heavy();
    let nav = NavigationSpec::ekf(SensorSuite::full()).unwrap();
    let mut sensors = sensors_for(&nav);
    sensors.as_mut().unwrap().queue = 16;
    let mut link = EmbeddedSim::realtime(&SimConfig {
        sensors,
        ..SimConfig::new(model.clone(), State::at_rest(&eta0))
    })
    .unwrap();
    let mut core = build_core(
        &model,
        &ControllerSpec::thesis(ControllerKind::SlidingMode),
        &LoopConfig::default(),
        Mapping::default(),
        "sim".into(),
        link.capabilities(),
    )
    .unwrap();
    attach_navigation(&mut core, &nav, &model, &eta0, "sim", link.capabilities()).unwrap();
    let d = temp_dir("stalled-sensors");
    let rrd = d.join("stalled.rrd");
    let mut rec = tether_recordings::Recorder::start(
        &[tether_recordings::SinkSpec::Rrd(rrd.clone())],
        "stalled sensor queue",
        &model,
        tether_recordings::recorder::SeriesMode::Rows,
    )
    .unwrap();
    // 2.6 s: telemetry taken and the core ticking, the samples never drained.
    let mut events = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(2600) {
        if let Some(t) = link.recv(Duration::from_millis(20)).unwrap() {
            core.on_telemetry(t, t.t_s);
            // The command is not sent: the vehicle stays disarmed at rest.
            let _command = core.tick(t.t_s);
            core.set_link_health(link.health());
            if let Some(f) = core.frame() {
                rec.log_frame(&f).unwrap();
            }
            for e in core.drain_events() {
                rec.log_event(&e).unwrap();
                events.push(e);
            }
        }
    }
    let frame = core.frame().unwrap();
    rec.finish().unwrap();
    let h = link.health().unwrap();
    drop(link);
    // LinkHealth: ≥ 2.4 s of the IMU at 100 Hz less the 16 the queue held, per instrument.
    let imu = h.samples_dropped[SensorKind::Imu];
    assert!(imu >= 200, "{h:?}");
    assert!(h.samples_dropped[SensorKind::Depth] >= 30, "{h:?}");
    assert_eq!(frame.samples_dropped.map(|d| d.imu > 0), Some(true));
    // One warning per instrument whose drop went on (the IMU's, the depth's at least), none
    // twice: typed, with the instrument as a field.
    let warned: Vec<SensorKind> = events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::SamplesDropped(k) => {
                assert_eq!(e.level, Level::Warn);
                Some(k)
            }
            _ => None,
        })
        .collect();
    assert!(warned.contains(&SensorKind::Imu) && warned.contains(&SensorKind::Depth));
    let mut unique = warned.clone();
    unique.dedup();
    assert_eq!(unique.len(), warned.len(), "{warned:?}");
    // The recording, read by rerun-sdk: the IMU's drop count rises to the frame's, and the
    // events carry their kind and instrument.
    let py = python_read(
        &rrd,
        &["/link/samples_dropped#1", "/link/samples_dropped#0"],
    );
    let last_imu = py["final"]["/link/samples_dropped#1"].as_f64().unwrap();
    assert_eq!(last_imu, frame.samples_dropped.unwrap().imu as f64, "{py}");
    assert!(
        py["final"]["/link/samples_dropped#0"].as_f64().unwrap() >= 30.0,
        "{py}"
    );
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/rrd_check.py");
    let out = Command::new(venv_bin("python"))
        .arg(script)
        .arg(&rrd)
        .arg("--events")
        .output()
        .unwrap();
    let ev = ok_json(&out);
    let recorded: Vec<&Value> = ev["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "samples-dropped")
        .collect();
    assert_eq!(recorded.len(), warned.len(), "{ev}");
    assert!(recorded.iter().any(|e| e["sensor"] == "imu"), "{ev}");
    std::fs::remove_dir_all(&d).unwrap();
}
