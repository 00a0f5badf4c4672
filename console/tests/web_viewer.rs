//! `--rerun web`: tether serves Rerun's web viewer and the stream itself; real headless Chromium
//! (Debian's `chromium`, software WebGL) opens the printed URL and must draw the vehicle in the
//! 3D view and lines in a time-series panel, or the simulated camera's decoded picture on the
//! pilot tab (tests/peers/web_screenshot.py checks the pixels).
//! Every process is in its own process group, stopped by PID also when a test fails.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, python, review, skip_unless_ci, temp_dir};
use serde_json::Value;

/// A port P with P and P + 1 free on loopback (the web viewer and its gRPC stream).
fn free_port_pair() -> u16 {
    for _ in 0..50 {
        let a = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let p = a.local_addr().unwrap().port();
        if p < 65534 && std::net::TcpListener::bind(("127.0.0.1", p + 1)).is_ok() {
            return p;
        }
    }
    panic!("no two consecutive free ports on 127.0.0.1");
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port`.
fn wait_listening(port: u16, proc: &mut Proc, what: &str) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            proc.child().try_wait().unwrap().is_none(),
            "{what} exited before serving"
        );
        assert!(Instant::now() < deadline, "{what}: nothing on port {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Debian's Chromium and the peer's websocket client, or why not.
fn browser() -> Result<PathBuf, String> {
    let chromium = PathBuf::from("/usr/bin/chromium");
    if !chromium.is_file() {
        return Err("chromium not installed (scripts/setup.sh installs Debian's chromium)".into());
    }
    let ok = Command::new(python())
        .args(["-c", "import websocket, numpy, PIL"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        return Err("the venv lacks websocket-client (scripts/setup.sh installs it)".into());
    }
    Ok(chromium)
}

fn viewer_url(port: u16) -> String {
    format!(
        "http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{}%2Fproxy",
        port + 1
    )
}

/// Starts a browser peer on `url` that screenshots into `out`.
fn open_browser(chromium: &Path, url: &str, out: &Path) -> Proc {
    open_browser_checking(chromium, url, out, "telemetry")
}

/// The same, checking the default view (`telemetry`) or the pilot tab's camera (`camera`).
fn open_browser_checking(chromium: &Path, url: &str, out: &Path, check: &str) -> Proc {
    Proc::spawn(
        Command::new(python())
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/peers/web_screenshot.py"))
            .args([
                url,
                out.to_str().unwrap(),
                "--timeout",
                "150",
                "--check",
                check,
            ])
            .arg("--chromium")
            .arg(chromium)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        "web_screenshot.py",
    )
}

/// The peer's verdict: the vehicle's hull in the 3D view, lines in the series panel.
fn drawn(peer: Proc, out: &Path) -> Value {
    let v = verdict(peer, out);
    let hull = v["hull_share"].as_f64().unwrap();
    let series = v["series_share"].as_f64().unwrap();
    assert!((0.001..=0.10).contains(&hull), "hull share {hull}: {v}");
    assert!(series >= 0.0005, "series share {series}: {v}");
    v
}

/// The peer's JSON once it passed its check (its screenshot at `out`).
fn verdict(mut peer: Proc, out: &Path) -> Value {
    let status = peer
        .wait_timeout(Duration::from_secs(180))
        .expect("the browser peer did not finish");
    let mut text = String::new();
    use std::io::Read as _;
    peer.child()
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    let mut err = String::new();
    peer.child()
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let v: Value = serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("peer output {text:?} ({e}); stderr {err}"));
    assert!(
        status.success(),
        "the view was not drawn: {v} (last screenshot {})",
        out.display()
    );
    assert!(out.is_file(), "no screenshot at {}", out.display());
    v
}

/// SIGINT to `proc`, then its exit status (it must stop within 20 s).
fn interrupt(proc: &mut Proc, what: &str) -> std::process::ExitStatus {
    proc.signal(libc::SIGINT);
    proc.wait_timeout(Duration::from_secs(20))
        .unwrap_or_else(|| panic!("{what} did not stop on SIGINT"))
}

fn mission(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../missions")
        .join(name)
        .to_str()
        .unwrap()
        .to_owned()
}

#[test]
fn two_browsers_at_once_watch_a_lockstep_mission_served_by_tether() {
    let chromium = match browser() {
        Ok(c) => c,
        Err(why) => return skip_unless_ci(&why),
    };
    let dir = temp_dir("web-run");
    let rrd = dir.join("run.rrd");
    let port = free_port_pair();
    let web = format!("web:{port}");
    let stdout = std::fs::File::create(dir.join("run.out")).unwrap();
    let stderr = std::fs::File::create(dir.join("run.err")).unwrap();
    let mut run = Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args(["run", &mission("thesis-path-linear-current.toml")])
            .args(["--rerun", &web, "--rrd", rrd.to_str().unwrap()])
            .stdout(stdout)
            .stderr(stderr),
        "tether run --rerun web",
    );
    wait_listening(port, &mut run, "tether run --rerun web");
    let url = viewer_url(port);
    let (s1, s2) = (dir.join("shot-1.png"), dir.join("shot-2.png"));
    let b1 = open_browser(&chromium, &url, &s1);
    let b2 = open_browser(&chromium, &url, &s2);
    let v1 = drawn(b1, &s1);
    let v2 = drawn(b2, &s2);
    eprintln!("browser 1: {v1}\nbrowser 2: {v2}");
    // The browsers are gone; tether still serves the finished run until the first signal,
    // then exits with the mission's verdict.
    assert!(
        run.child().try_wait().unwrap().is_none(),
        "tether stopped serving when the browsers left"
    );
    let err = std::fs::read_to_string(dir.join("run.err")).unwrap();
    assert!(err.contains(&format!("open {url}")), "{err}");
    assert!(err.contains("still serving the web viewer"), "{err}");
    let st = interrupt(&mut run, "tether");
    let out = std::fs::read_to_string(dir.join("run.out")).unwrap();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(out.contains("PASS"), "{out}");
    // The .rrd beside the web sink is whole: the mission's 135 s of sim_time.
    let r = review(&rrd);
    assert!(r["complete"].as_bool().unwrap(), "{r}");
    let d = r["duration_s"].as_f64().unwrap();
    assert!((d - 135.0).abs() < 0.5, "duration {d}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_web_viewer_plays_the_simulated_camera_on_the_pilot_tab() {
    let chromium = match browser() {
        Ok(c) => c,
        Err(why) => return skip_unless_ci(&why),
    };
    let dir = temp_dir("web-camera");
    let port = free_port_pair();
    // 2 m above the seabed, the mooring ahead: the camera (on by default on the embedded
    // simulator when the session is viewed) sees lit sand, the block and its line.
    let mut pilot = common::headless_pilot(
        &dir,
        &[
            "--rerun",
            &format!("web:{port}"),
            "--camera-size",
            "640x360",
            "--seabed-depth",
            "12",
        ],
        Stdio::null(),
    );
    wait_listening(port, &mut pilot, "tether pilot --rerun web");
    let shot = dir.join("camera.png");
    let v = verdict(
        open_browser_checking(&chromium, &viewer_url(port), &shot, "camera"),
        &shot,
    );
    // The browser decoded the H.264 stream (WebCodecs) and drew it: coloured water and sand
    // over most of the panel (an undecoded view stays grey), with texture, not a flat fill.
    let share = v["camera_share"].as_f64().unwrap();
    let std = v["camera_std"].as_f64().unwrap();
    assert!(share >= 0.4, "camera share {share}: {v}");
    assert!(std >= 4.0, "camera brightness spread {std}: {v}");
    let st = interrupt(&mut pilot, "tether pilot");
    assert_eq!(st.code(), Some(0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn review_open_rerun_web_serves_a_recording_with_tethers_blueprint() {
    let chromium = match browser() {
        Ok(c) => c,
        Err(why) => return skip_unless_ci(&why),
    };
    let dir = temp_dir("web-review");
    let rrd = dir.join("hold.rrd");
    let out = common::tether(&[
        "run",
        &mission("station-keeping-in-current.toml"),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    common::assert_ok(&out);
    let port = free_port_pair();
    let web = format!("web:{port}");
    let mut served = Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args(["review", rrd.to_str().unwrap(), "--open", "--rerun", &web])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "tether review --open --rerun web",
    );
    wait_listening(port, &mut served, "tether review --rerun web");
    let shot = dir.join("shot.png");
    drawn(open_browser(&chromium, &viewer_url(port), &shot), &shot);
    let st = interrupt(&mut served, "review");
    assert_eq!(st.code(), Some(0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sim_zenoh_records_the_served_vehicle_at_100_hz() {
    // No browser needed: the served vehicle's truth reaches the recording (and the web sink
    // beside it) through the plant thread's observer.
    let dir = temp_dir("web-sim");
    let rrd = dir.join("sim.rrd");
    let port = free_port_pair();
    let zport = free_port_pair();
    let mut sim = Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args(["sim", "--zenoh", "--vehicle-id", "web1"])
            .args(["--listen", &format!("tcp/127.0.0.1:{zport}")])
            .args(["--eta0", "1,2,3,0,0,0.5"])
            .args(["--rerun", &format!("web:{port}"), "--rrd"])
            .arg(&rrd)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "tether sim --zenoh --rerun web",
    );
    wait_listening(port, &mut sim, "tether sim --rerun web");
    // Real time: let the plant run a second of simulated time.
    std::thread::sleep(Duration::from_secs(1));
    let st = interrupt(&mut sim, "sim");
    assert_eq!(st.code(), Some(0));
    let r = review(&rrd);
    assert!(r["complete"].as_bool().unwrap(), "{r}");
    let d = r["duration_s"].as_f64().unwrap();
    assert!((0.5..30.0).contains(&d), "duration {d}");
    // Disarmed at rest: the vehicle stays where it started (it is neutrally buoyant only
    // roughly, so within centimetres over a few seconds).
    let eta = r["final_eta"].as_array().unwrap();
    let e: Vec<f64> = eta.iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(
        (e[0] - 1.0).abs() < 0.05 && (e[1] - 2.0).abs() < 0.05,
        "{e:?}"
    );
    assert!((e[5] - 0.5).abs() < 0.05, "{e:?}");
    // One frame per 10 ms of simulated time (the plant steps at 1 kHz).
    let n = r["samples"]["pose/z"].as_f64().unwrap();
    assert!(
        (n - (d * 100.0 + 1.0)).abs() <= 2.0,
        "{n} pose samples over {d} s"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_lockstep_experiment_prints_its_results_then_serves_until_ctrl_c_and_exits_0() {
    let dir = temp_dir("web-step");
    let port = free_port_pair();
    let stdout = dir.join("step.json");
    let mut step = Proc::spawn(
        Command::new(env!("CARGO_BIN_EXE_tether"))
            .args([
                "experiment",
                "step",
                "--dof",
                "yaw",
                "--seconds",
                "5",
                "--json",
            ])
            .args(["--rerun", &format!("web:{port}")])
            .stdout(std::fs::File::create(&stdout).unwrap())
            .stderr(Stdio::null()),
        "tether experiment step --rerun web",
    );
    wait_listening(port, &mut step, "tether experiment step --rerun web");
    // The results are out while the run is still served.
    let deadline = Instant::now() + Duration::from_secs(60);
    let v: Value = loop {
        let text = std::fs::read_to_string(&stdout).unwrap();
        if let Ok(v) = serde_json::from_str(&text) {
            break v;
        }
        assert!(Instant::now() < deadline, "no results on stdout: {text:?}");
        assert!(
            step.child().try_wait().unwrap().is_none(),
            "exited before serving"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let settle = v["dofs"]["yaw"]["settling_time_s"].as_f64();
    assert!(settle.is_some_and(|t| t > 0.5 && t < 5.0), "{v}");
    assert!(std::net::TcpStream::connect(("127.0.0.1", port + 1)).is_ok());
    let st = interrupt(&mut step, "experiment step");
    // The Ctrl-C ended the serving, not the experiment: success.
    assert_eq!(st.code(), Some(0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_web_port_in_use_is_refused_with_the_address_named() {
    let port = free_port_pair();
    let _taken = std::net::TcpListener::bind(("127.0.0.1", port + 1)).unwrap();
    let out = common::tether(&[
        "run",
        &mission("station-keeping-in-current.toml"),
        "--rerun",
        &format!("web:{port}"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("127.0.0.1:{}", port + 1)), "{err}");
    assert!(err.contains("pick another port"), "{err}");
    let bad = common::tether(&[
        "run",
        &mission("station-keeping-in-current.toml"),
        "--rerun",
        "web:0",
    ]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("port 0: expected 1..=65534"), "{err}");
}
