//! Real ArduSub firmware in the loop: ArduSub SITL (`../shared/ardusub/ardusub`, or where
//! `TETHER_ARDUSUB_SITL` points) with tether's plant as its physics (`tether sim
//! --ardupilot-json`), flown by pymavlink and by tether's console. Skipped, saying so, where
//! the binary is absent (a user's fresh clone); `.ci/run` runs them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, temp_dir, tether};
use serde_json::Value;

/// The SITL binary, or None (and the test says it is skipped).
fn sitl_binary(test: &str) -> Option<PathBuf> {
    let p = std::env::var_os("TETHER_ARDUSUB_SITL")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/ardusub/ardusub")
        });
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {test}: no ArduSub SITL binary at {} (set TETHER_ARDUSUB_SITL)",
            p.display()
        );
        None
    }
}

/// ArduSub SITL instance `n` (MAVLink TCP 5760 + 10n, JSON 9002 + 10n) with tether's plant as
/// its physics; both stopped by their process groups on drop.
struct Sitl {
    _physics: Proc,
    firmware: Proc,
    trace: PathBuf,
    port: u16,
}

impl Sitl {
    fn start(bin: &Path, tag: &str, instance: u16, speedup: u32, eta0: &str) -> Sitl {
        Sitl::start_with(bin, tag, instance, speedup, eta0, &[])
    }

    /// With extra parameter lines (`NAME VALUE`) after ArduPilot's sub-6dof defaults.
    fn start_with(
        bin: &Path,
        tag: &str,
        instance: u16,
        speedup: u32,
        eta0: &str,
        params: &[&str],
    ) -> Sitl {
        let dir = temp_dir(tag);
        let trace = dir.join("trace.csv");
        let physics = Proc::spawn(
            Command::new(env!("CARGO_BIN_EXE_tether"))
                .args([
                    "sim",
                    "--ardupilot-json",
                    "--instance",
                    &instance.to_string(),
                ])
                .args(["--eta0", eta0, "--trace"])
                .arg(&trace)
                .args(["--trace-every", "12"])
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(dir.join("physics.log")).unwrap()),
            &format!("tether sim --ardupilot-json ({tag})"),
        );
        let mut parm = bin.with_file_name("sub-6dof.parm").display().to_string();
        if !params.is_empty() {
            let extra = dir.join("extra.parm");
            std::fs::write(&extra, params.join("\n") + "\n").unwrap();
            parm = format!("{parm},{}", extra.display());
        }
        let firmware = Proc::spawn(
            Command::new(bin)
                .current_dir(&dir)
                .args(["--model", "JSON", "--speedup", &speedup.to_string()])
                .args(["-I", &instance.to_string(), "-w"])
                .args(["--home", "33.810313,-118.393867,0,185", "--defaults"])
                .arg(&parm)
                .arg("--sim-address=127.0.0.1")
                .stdout(std::fs::File::create(dir.join("sitl.log")).unwrap())
                .stderr(Stdio::null()),
            &format!("ardusub SITL ({tag})"),
        );
        // SITL listens on its MAVLink port before it boots.
        let port = 5760 + 10 * instance;
        let deadline = Instant::now() + Duration::from_secs(20);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(Instant::now() < deadline, "SITL never listened on {port}");
            std::thread::sleep(Duration::from_millis(50));
        }
        Sitl {
            _physics: physics,
            firmware,
            trace,
            port,
        }
    }

    /// The plant's truth so far: (t, row by column name).
    fn trace(&self) -> Vec<std::collections::BTreeMap<String, f64>> {
        let text = std::fs::read_to_string(&self.trace).unwrap_or_default();
        let mut lines = text.lines();
        let Some(head) = lines.next() else {
            return Vec::new();
        };
        let head: Vec<&str> = head.split(',').collect();
        lines
            .filter_map(|l| {
                let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
                (v.len() == head.len()).then(|| head.iter().map(|h| h.to_string()).zip(v).collect())
            })
            .collect()
    }
}

fn at(
    trace: &[std::collections::BTreeMap<String, f64>],
    t: f64,
) -> &std::collections::BTreeMap<String, f64> {
    let i = trace.partition_point(|r| r["t_s"] < t).min(trace.len() - 1);
    &trace[i]
}

#[test]
fn ardusub_firmware_flies_tethers_plant_as_the_plant_predicts() {
    let Some(bin) = sitl_binary("ardusub_firmware_flies_tethers_plant_as_the_plant_predicts")
    else {
        return;
    };
    let sitl = Sitl::start(&bin, "sitl-fly", 1, 1, "0,0,0,0,0,0");
    let v = common::run_peer("sitl_peer.py", &["fly", &sitl.port.to_string()]);
    assert_eq!(v["heartbeat"]["type"], 12, "ArduSub's heartbeat: {v}");
    assert_eq!(v["heartbeat"]["autopilot"], 3);
    assert_eq!(v["heartbeat"]["mode"], "MANUAL");
    assert_eq!(v["armed"], true, "{v}");
    // ArduSub's own mixer: z = 250 → channels 5..8 at 1600, x = 500 → 1400/1400/1600/1600.
    assert_eq!(
        v["descend_pwm"],
        serde_json::json!([1500, 1500, 1500, 1500, 1600, 1600, 1600, 1600])
    );
    assert_eq!(
        v["forward_pwm"],
        serde_json::json!([1400, 1400, 1600, 1600, 1500, 1500, 1500, 1500])
    );
    let trace = sitl.trace();
    // The forward thrust as `tether simulate --thrust` predicts it, from the trace's state when
    // ArduSub's PWM went to 1400 on channel 1, 0.9 s on.
    let i0 = trace.iter().position(|r| r["pwm1"] == 1400.0).unwrap();
    let r0 = &trace[i0];
    let r1 = at(&trace, r0["t_s"] + 0.9);
    assert_eq!(r1["pwm1"], 1400.0, "still pushing at t0 + 0.9 s");
    let map = tether_transport::mavlink::ardusub::MotorMap::from_geometry(
        tether_plant::Params::bluerov2_heavy().t(),
    )
    .unwrap();
    let pwm: [u16; 8] = std::array::from_fn(|k| r0[&format!("pwm{}", k + 1)] as u16);
    let u = tether_transport::mavlink::sitl::thruster_commands(&map, &pwm);
    let list = |keys: &[&str]| {
        keys.iter()
            .map(|k| format!("{:.6}", r0[*k]))
            .collect::<Vec<_>>()
            .join(",")
    };
    let thrust: Vec<String> = u.iter().map(|x| format!("{x:.6}")).collect();
    let sim = common::ok_json(&tether(&[
        "simulate",
        "--seconds",
        &format!("{:.3}", r1["t_s"] - r0["t_s"]),
        "--thrust",
        &thrust.join(","),
        "--eta",
        &list(&["x", "y", "z", "roll", "pitch", "yaw"]),
        "--nu",
        &list(&["u", "v", "w", "p", "q", "r"]),
        "--json",
    ]));
    let want = sim["final"]["nu"][0].as_f64().unwrap() - r0["u"];
    let got = r1["u"] - r0["u"];
    assert!(want > 0.3, "the plant surges: {want} m/s in 0.9 s");
    assert!(
        (got - want).abs() <= 0.1 * want,
        "through ArduSub {got} m/s vs tether simulate {want} m/s"
    );
    // The depth ArduSub reports follows the plant's z: relative_alt (its EKF) within 0.2 m,
    // SCALED_PRESSURE2 (noisy, ±0.17 m SIM_BARO_RND) with a median error under 0.2 m.
    let mut rel = Vec::new();
    let mut sp2 = Vec::new();
    for s in v["depth"].as_array().unwrap() {
        let t = s[0].as_f64().unwrap() / 1000.0;
        let z = at(&trace, t)["z"];
        sp2.push((s[1].as_f64().unwrap() - z).abs());
        rel.push((s[2].as_f64().unwrap() - z).abs());
    }
    let deepest = trace.iter().map(|r| r["z"]).fold(0.0, f64::max);
    assert!(deepest > 2.0, "z = 250 descended: {deepest} m");
    let worst = rel.iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.2, "relative_alt off the plant's z by {worst} m");
    sp2.sort_by(f64::total_cmp);
    let median = sp2[sp2.len() / 2];
    assert!(median < 0.2, "SCALED_PRESSURE2 median error {median} m");
}

#[test]
fn ardusubs_alt_hold_holds_tethers_buoyant_plant_for_60_s() {
    let Some(bin) = sitl_binary("ardusubs_alt_hold_holds_tethers_buoyant_plant_for_60_s") else {
        return;
    };
    // Speedup 4: the pair runs in lock-step on the physics clock, 60 s in ≈ 15 s.
    let sitl = Sitl::start(&bin, "sitl-althold", 2, 4, "0,0,0,0,0,0");
    let v = common::run_peer("sitl_peer.py", &["althold", &sitl.port.to_string(), "60"]);
    assert_eq!(v["armed"], true, "{v}");
    assert_eq!(v["alt_hold"], true, "{v}");
    let samples = v["depth"].as_array().unwrap();
    let t0 = samples[0][0].as_f64().unwrap() / 1000.0;
    let t1 = samples[samples.len() - 1][0].as_f64().unwrap() / 1000.0;
    assert!(t1 - t0 >= 59.0, "60 s of physics: {t0}..{t1}");
    let trace = sitl.trace();
    let z0 = at(&trace, t0)["z"];
    let window: Vec<f64> = trace
        .iter()
        .filter(|r| r["t_s"] >= t0 && r["t_s"] <= t1)
        .map(|r| r["z"])
        .collect();
    let worst = window.iter().map(|z| (z - z0).abs()).fold(0.0, f64::max);
    assert!(z0 > 0.5, "it dived first: {z0} m");
    assert!(
        worst < 0.1,
        "ArduSub's ALT_HOLD kept the plant within {worst} m of {z0} m for 60 s"
    );
}

#[test]
fn the_console_holds_depth_through_ardusubs_manual_mode() {
    let Some(bin) = sitl_binary("the_console_holds_depth_through_ardusubs_manual_mode") else {
        return;
    };
    // From the surface (ArduSub zeroes its depth while disarmed): arm in manual and descend at
    // half stick; tether's depth hold at 12 s (its wrench through ArduSub MANUAL and the
    // inverted mixer) to the end. The plant's truth (the trace) is what is held; the console
    // flies on ArduSub's own depth estimate.
    let sitl = Sitl::start(&bin, "sitl-console", 3, 1, "0,0,0,0,0,0");
    let dir = temp_dir("sitl-console-mission");
    let mission = dir.join("hold.toml");
    std::fs::write(
        &mission,
        "name = \"sitl-depth-hold\"\ncontroller = \"model-based\"\nseed = 1\nduration_s = 36.0\n\n\
         [[step]]\nat_s = 0.0\nmode = \"manual\"\nmanual = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 12.0\nmode = \"hold\"\nhold = [\"heave\", \"roll\", \"pitch\"]\n\
         manual = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
         [[expect]]\nat_s = 36.0\narmed = true\nmode = \"depth-hold\"\n",
    )
    .unwrap();
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let out = tether(&[
        "run",
        mission.to_str().unwrap(),
        "--link",
        &link,
        "--link-timeout",
        "30",
        "--json",
    ]);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(report["passed"], true, "{report:#}");
    let events = report["events"].to_string();
    assert!(events.contains("vehicle MANUAL, armed"), "{events}");
    assert!(events.contains("mode manual → depth-hold"), "{events}");
    // The truth: the descent (channels 5..8 at 1600) ends when the hold starts.
    let trace = sitl.trace();
    let down = trace.iter().position(|r| r["pwm5"] == 1600.0).unwrap();
    let hold = down
        + trace[down..]
            .iter()
            .position(|r| r["pwm5"] != 1600.0)
            .unwrap();
    let t_hold = trace[hold]["t_s"];
    let z_hold = trace[hold]["z"];
    assert!(z_hold > 3.0, "it descended: {z_hold} m");
    let settled: Vec<f64> = trace
        .iter()
        .filter(|r| r["t_s"] >= t_hold + 8.0)
        .map(|r| r["z"])
        .collect();
    assert!(
        settled.len() > 1000,
        "{} rows after the hold settled",
        settled.len()
    );
    let (lo, hi) = settled
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
            (a.min(*z), b.max(*z))
        });
    assert!(
        hi - lo < 0.1,
        "tether's hold through ArduSub: the plant between {lo:.3} and {hi:.3} m"
    );
    eprintln!(
        "tether's depth hold through ArduSub MANUAL: entered at {z_hold:.3} m, then {lo:.3}..{hi:.3} m"
    );
}

#[test]
fn the_console_declares_link_lost_when_the_firmware_dies() {
    let Some(bin) = sitl_binary("the_console_declares_link_lost_when_the_firmware_dies") else {
        return;
    };
    let mut sitl = Sitl::start(&bin, "sitl-linklost", 4, 1, "0,0,0,0,0,0");
    let dir = temp_dir("sitl-linklost-console");
    let script = dir.join("arm.jsonl");
    std::fs::write(
        &script,
        "{\"t_s\":0.1,\"kind\":\"action\",\"action\":\"arm\"}\n\
         {\"t_s\":0.5,\"kind\":\"action\",\"action\":{\"nudge\":{\"dof\":\"heave\",\"step\":0.25}}}\n",
    )
    .unwrap();
    let rrd = dir.join("linklost.rrd");
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let mut console = Proc::spawn(
        common::tether_cmd()
            .args([
                "pilot",
                "--headless",
                "--realtime",
                "--no-gamepad",
                "--duration",
                "90",
            ])
            .args(["--link", &link, "--link-timeout", "30", "--input"])
            .arg(&script)
            .arg("--rrd")
            .arg(&rrd)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "tether pilot --link mavlink (SITL)",
    );
    // Armed and pushing down: the pilot's heave stick at 25 % is z = 375, which ArduSub turns
    // into 1550 µs on channels 5..8 (its gain 0.5).
    let deadline = Instant::now() + Duration::from_secs(40);
    while !sitl
        .trace()
        .iter()
        .rev()
        .take(50)
        .any(|r| r["pwm5"] == 1550.0)
    {
        assert!(Instant::now() < deadline, "channel 5 never at 1550 µs");
        std::thread::sleep(Duration::from_millis(100));
    }
    // The firmware dies (SIGTERM, then SIGKILL): telemetry stops.
    sitl.firmware.stop();
    std::thread::sleep(Duration::from_secs(2));
    console.signal(libc::SIGINT);
    assert!(console.wait_timeout(Duration::from_secs(10)).is_some());
    let events = common::event_texts(&rrd);
    let has = |s: &str| events.iter().any(|e| e.contains(s));
    assert!(has("vehicle MANUAL, armed"), "{events:?}");
    assert!(has("LINK LOST: no telemetry for"), "{events:?}");
    assert!(has("mode manual → disarmed: link lost"), "{events:?}");
}

#[test]
fn the_scripted_gamepad_flies_the_firmware_with_its_own_buttons() {
    let Some(bin) = sitl_binary("the_scripted_gamepad_flies_the_firmware_with_its_own_buttons")
    else {
        return;
    };
    let sitl = Sitl::start(&bin, "sitl-gamepad", 5, 1, "0,0,0,0,0,0");
    let dir = temp_dir("sitl-gamepad-console");
    let rrd = dir.join("gamepad.rrd");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sitl-gamepad.jsonl");
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let out = tether(&[
        "pilot",
        "--headless",
        "--realtime",
        "--no-gamepad",
        "--link",
        &link,
        "--link-timeout",
        "30",
        "--input",
        script.to_str().unwrap(),
        "--duration",
        "26",
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let events = common::event_texts(&rrd);
    // The vehicle's own mapping did it; the console followed.
    let order = [
        "Start (button 6) to the vehicle: its BTN6_FUNCTION",
        "vehicle MANUAL, armed",
        "North (button 3) to the vehicle: its BTN3_FUNCTION",
        "vehicle ALT_HOLD, armed",
        "vehicle ALT_HOLD, disarmed",
    ];
    let mut i = 0;
    for want in order {
        i += events[i..]
            .iter()
            .position(|e| e.contains(want))
            .unwrap_or_else(|| panic!("{want:?} after event {i} in {events:#?}"));
    }
    // The right stick surged the plant; ALT_HOLD then held its depth.
    let trace = sitl.trace();
    let fwd = trace
        .iter()
        .map(|r| r["x"])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(fwd > 0.3, "surged {fwd} m");
}
