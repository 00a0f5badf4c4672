//! Real ArduSub firmware in the loop: ArduSub SITL (`../shared/ardusub/ardusub`, or where
//! `TETHER_ARDUSUB_SITL` points) with tether's plant as its physics (`tether sim
//! --ardupilot-json`), flown by pymavlink and by tether's console. Skipped, saying so, where
//! the binary is absent (a user's fresh clone); `.ci/run` runs them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::sitl::{Sitl, at, sitl_binary};
use common::{Proc, temp_dir, tether};
use serde_json::Value;

/// `tether pilot --headless` on `link` (its recording at `rrd`), armed by a script at 0.1 s
/// with the heave stick at 25 % from 0.5 s (ArduSub at gain 0.5: 1550 µs on channels 5..8).
fn pilot_arm_and_descend(link: &str, dir: &Path, rrd: &Path, duration_s: u32) -> Proc {
    let script = dir.join("arm.jsonl");
    std::fs::write(
        &script,
        "{\"t_s\":0.1,\"kind\":\"action\",\"action\":\"arm\"}\n\
         {\"t_s\":0.5,\"kind\":\"action\",\"action\":{\"nudge\":{\"dof\":\"heave\",\"step\":0.25}}}\n",
    )
    .unwrap();
    Proc::spawn(
        common::tether_cmd()
            .args(["pilot", "--headless", "--realtime", "--no-gamepad"])
            .args(["--duration", &duration_s.to_string()])
            .args(["--link", link, "--link-timeout", "30", "--input"])
            .arg(&script)
            .arg("--rrd")
            .arg(rrd)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        &format!("tether pilot --link {link} (SITL)"),
    )
}

/// A mission that arms in manual, descends at half stick, enters depth hold at `hold_s`, runs
/// `extra` steps (TOML) and expects depth hold still armed at `duration_s`.
fn descend_then_hold(name: &str, hold_s: f64, duration_s: f64, extra: &str) -> String {
    format!(
        "name = \"{name}\"\ncontroller = \"model-based\"\nseed = 1\nduration_s = {duration_s:.1}\n\n\
         [[step]]\nat_s = 0.0\nmode = \"manual\"\nmanual = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = {hold_s:.1}\nmode = \"hold\"\nhold = [\"heave\", \"roll\", \"pitch\"]\n\
         manual = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n{extra}\
         [[expect]]\nat_s = {duration_s:.1}\narmed = true\nmode = \"hold\"\n"
    )
}

/// `tether run` of the mission `text` against this SITL's MAVLink port (plus `extra`
/// arguments): its JSON report, which must say it passed.
fn run_mission(sitl: &Sitl, tag: &str, text: &str, extra: &[&str]) -> Value {
    let dir = temp_dir(tag);
    let mission = dir.join("mission.toml");
    std::fs::write(&mission, text).unwrap();
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let mut args = vec![
        "run",
        mission.to_str().unwrap(),
        "--link",
        &link,
        "--link-timeout",
        "30",
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = tether(&args);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(report["passed"], true, "{report:#}");
    report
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
    let map = tether_transport::ardusub::MotorMap::from_geometry(
        tether_plant::Params::bluerov2_heavy().t(),
    )
    .unwrap();
    let pwm: [u16; 8] = std::array::from_fn(|k| r0[&format!("pwm{}", k + 1)] as u16);
    let u = tether_transport::ardupilot_json::thruster_commands(&map, &pwm);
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
    let report = run_mission(
        &sitl,
        "sitl-console-mission",
        &descend_then_hold("sitl-depth-hold", 12.0, 36.0, ""),
        &[],
    );
    let events = report["events"].to_string();
    assert!(events.contains("vehicle MANUAL, armed"), "{events}");
    assert!(
        events.contains("mode manual → hold(heave,roll,pitch)"),
        "{events}"
    );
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
    let rrd = dir.join("linklost.rrd");
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let mut console = pilot_arm_and_descend(&link, &dir, &rrd, 90);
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
        "30",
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
        "start (button 6) to the vehicle: its BTN6_FUNCTION",
        "vehicle MANUAL, armed",
        "north (button 3) to the vehicle: its BTN3_FUNCTION",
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
    // The left stick took it down (ArduSub's throttle: channels 5..8 well above 1500); from
    // 4 s after it let go (Y pressed 1 s after) until just before the disarm, ALT_HOLD held
    // the plant's depth.
    let end = trace
        .iter()
        .rposition(|r| r["pwm5"] >= 1560.0)
        .expect("the left stick descended");
    let t_end = trace[end]["t_s"];
    let held: Vec<f64> = trace
        .iter()
        .filter(|r| r["t_s"] >= t_end + 4.0 && r["t_s"] <= t_end + 11.0)
        .map(|r| r["z"])
        .collect();
    assert!(held.len() > 500, "{} rows in ALT_HOLD", held.len());
    let (lo, hi) = held
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
            (a.min(*z), b.max(*z))
        });
    assert!(lo > 0.5, "it went down: {lo} m");
    assert!(hi - lo < 0.1, "ALT_HOLD kept {lo:.3}..{hi:.3} m");
}

/// The truth's response to a 1 m depth step: it starts at the first trace row after `after_s`
/// where the plant is 3 cm deeper than its mean over the 2 s before (the same mark for any
/// autopilot; the few tenths of a second before it are not counted): (t0, z0 = that mean,
/// metrics over the next `window_s` with the ±5 cm band, the span of the last 10 s).
fn depth_step_response(
    trace: &[std::collections::BTreeMap<String, f64>],
    after_s: f64,
    window_s: f64,
) -> (f64, f64, tether_autopilot::metrics::StepMetrics, f64) {
    let mean_before = |i: usize| {
        let t = trace[i]["t_s"];
        let w: Vec<f64> = trace[..i]
            .iter()
            .filter(|r| r["t_s"] >= t - 2.0)
            .map(|r| r["z"])
            .collect();
        w.iter().sum::<f64>() / w.len().max(1) as f64
    };
    let i0 = (1..trace.len())
        .find(|&i| trace[i]["t_s"] > after_s && trace[i]["z"] - mean_before(i) > 0.03)
        .unwrap_or_else(|| panic!("no depth step after {after_s} s"));
    let (t0, z0) = (trace[i0]["t_s"], mean_before(i0));
    let rows: Vec<_> = trace[i0..]
        .iter()
        .filter(|r| r["t_s"] <= t0 + window_s)
        .collect();
    let times: Vec<f64> = rows.iter().map(|r| r["t_s"] - t0).collect();
    let values: Vec<f64> = rows.iter().map(|r| r["z"] - z0).collect();
    assert!(
        times.last().copied().unwrap_or(0.0) >= window_s - 0.5,
        "the trace covers {window_s} s after the step"
    );
    let m = tether_autopilot::metrics::step_metrics(&times, &values, 0.0, 1.0, 0.05);
    let tail: Vec<f64> = rows
        .iter()
        .filter(|r| r["t_s"] >= t0 + window_s - 10.0)
        .map(|r| r["z"])
        .collect();
    let span = tail.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - tail.iter().copied().fold(f64::INFINITY, f64::min);
    (t0, z0, m, span)
}

#[test]
fn simulator_controls_and_the_physics_recording_work_behind_the_firmware() {
    let test = "simulator_controls_and_the_physics_recording_work_behind_the_firmware";
    let Some(bin) = sitl_binary(test) else {
        return;
    };
    let dir = temp_dir("sitl-controls-run");
    let rrd = dir.join("physics.rrd");
    let mut sitl = Sitl::start_with(
        &bin,
        "sitl-controls",
        6,
        1,
        "0,0,0,0,0,0",
        &[],
        &[],
        &["--rrd", rrd.to_str().unwrap()],
    );
    // Armed in MANUAL with neutral sticks (ArduSub: 1500 µs, no thrust) at the surface: a
    // 0.3 m/s northward current at 2 s carries the plant with it; ±10 % uncertainty at 3 s; a
    // 1.5 s telemetry outage of the console's link at 12 s (LINK LOST, the console disarms).
    let mission = dir.join("controls.toml");
    std::fs::write(
        &mission,
        "name = \"sitl-controls\"\ncontroller = \"model-based\"\nseed = 3\nduration_s = 15.0\n\n\
         [[step]]\nat_s = 0.0\nmode = \"manual\"\nmanual = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 2.0\ncurrent = [0.3, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 3.0\nuncertainty = 0.1\n\n\
         [[step]]\nat_s = 12.0\noutage_s = 1.5\n\n\
         [[expect]]\nat_s = 11.5\narmed = true\nmode = \"manual\"\n",
    )
    .unwrap();
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    // Without --sim-control the MAVLink link is no simulator: the mission says how to fix it.
    let refused = tether(&["run", mission.to_str().unwrap(), "--link", &link, "--json"]);
    let text = String::from_utf8_lossy(&refused.stdout).to_string()
        + &String::from_utf8_lossy(&refused.stderr);
    assert!(text.contains("give --sim-control"), "{text}");
    let report = run_mission(
        &sitl,
        "sitl-controls-mission",
        &std::fs::read_to_string(&mission).unwrap(),
        &["--sim-control", "127.0.0.1:9063"],
    );
    let events = report["events"].to_string();
    for want in [
        "physics: current set to [0.300, 0.000, 0.000] m/s NED",
        "physics: model uncertainty ±10 % (seed 3)",
        "LINK LOST: no telemetry for",
    ] {
        assert!(events.contains(want), "{want:?} in {events}");
    }
    // The physics' own log says when (its clock): the plant drifts with the water from then.
    let log = std::fs::read_to_string(sitl.dir.join("physics.log")).unwrap();
    let t_c: f64 = log
        .lines()
        .find_map(|l| {
            l.split_once("t = ")?
                .1
                .split_once(" s: current set to")?
                .0
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no current in {log}"));
    let trace = sitl.trace();
    let x_at = |t: f64| at(&trace, t)["x"];
    assert!(
        x_at(t_c).abs() < 0.01,
        "still before the current: {}",
        x_at(t_c)
    );
    // Neutral thrust: the relative velocity decays (X_u, X_u|u|), the ground speed → 0.3 m/s.
    let speed = x_at(t_c + 8.0) - x_at(t_c + 7.0);
    assert!(
        (speed - 0.3).abs() < 0.03,
        "ground speed {speed} m/s 7..8 s into a 0.3 m/s current"
    );
    // The physics' recording: stopping the physics closes it; rerun-sdk reads it back, with
    // the truth and ArduSub's PWM of every step (100 Hz) and the controls as events.
    let last_x = trace.last().unwrap()["x"];
    sitl.firmware.stop();
    sitl.physics.stop();
    let log = std::fs::read_to_string(sitl.dir.join("physics.log")).unwrap();
    assert!(log.contains("recorded "), "{log}");
    let peer = common::run_peer(
        "rrd_check.py",
        &[
            rrd.to_str().unwrap(),
            "/pose/position#0",
            "/pwm#0",
            "/pwm#4",
        ],
    );
    let rows = |e: &str| peer["rows"][e].as_u64().unwrap_or(0);
    let t_end = trace.last().unwrap()["t_s"];
    assert!(
        rows("/pose/position#0") as f64 > 0.9 * 100.0 * t_end,
        "{} pose rows over {t_end} s",
        rows("/pose/position#0")
    );
    assert_eq!(rows("/pwm#0"), rows("/pose/position#0"));
    assert!(
        (peer["final"]["/pose/position#0"].as_f64().unwrap() - last_x).abs() < 0.05,
        "{peer}"
    );
    assert_eq!(peer["final"]["/pwm#4"].as_f64().unwrap(), 1500.0, "{peer}");
    let events = common::event_texts(&rrd);
    assert!(
        events
            .iter()
            .any(|e| e.contains("current set to [0.300, 0.000, 0.000]")),
        "{events:?}"
    );
}

#[test]
fn ardusubs_gcs_failsafe_disarms_and_the_console_says_why() {
    let test = "ardusubs_gcs_failsafe_disarms_and_the_console_says_why";
    let Some(bin) = sitl_binary(test) else {
        return;
    };
    // The console on a UDP port of the firmware (SERIAL1), as over a tether: frozen, its
    // datagrams wait in the socket (TCP would make SITL close the link instead); a passive
    // observer on SERIAL0 (system 254, sends nothing) times what the firmware does.
    let udp = 14771;
    let sitl = Sitl::start_with(
        &bin,
        "sitl-fsgcs",
        7,
        1,
        "0,0,0,0,0,0",
        &[],
        &["--serial1", &format!("udpclient:127.0.0.1:{udp}")],
        &[],
    );
    let watch_log = sitl.dir.join("watch.jsonl");
    let _watch = Proc::spawn(
        Command::new(common::python())
            .arg(common::peer_script("sitl_peer.py"))
            .args(["watch", &sitl.port.to_string()])
            .stdout(std::fs::File::create(&watch_log).unwrap())
            .stderr(Stdio::null()),
        "sitl_peer.py watch",
    );
    let dir = temp_dir("sitl-fsgcs-console");
    let rrd = dir.join("fsgcs.rrd");
    let link = format!("mavlink:udpin:127.0.0.1:{udp}");
    let mut console = pilot_arm_and_descend(&link, &dir, &rrd, 120);
    // Armed and pushing down (1550 µs), and 32 s after boot: ArduSub's "heartbeat lost"
    // warning is held back in its first 30 s (failsafe.cpp).
    let deadline = Instant::now() + Duration::from_secs(90);
    loop {
        let tr = sitl.trace();
        if tr
            .last()
            .is_some_and(|r| r["t_s"] > 32.0 && r["pwm5"] == 1550.0)
        {
            break;
        }
        assert!(Instant::now() < deadline, "never armed and descending");
        std::thread::sleep(Duration::from_millis(200));
    }
    let frozen = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    console.signal(libc::SIGSTOP);
    // FS_GCS_TIMEOUT is 5 s: the firmware must have acted by 8 s.
    std::thread::sleep(Duration::from_secs(8));
    console.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(1500));
    console.signal(libc::SIGINT);
    assert!(console.wait_timeout(Duration::from_secs(10)).is_some());
    let seen: Vec<Value> = std::fs::read_to_string(&watch_log)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    // "Disarming motors" goes out as the firmware disarms (its HEARTBEAT up to 1 s later).
    let after_freeze = |v: &&Value| v["wall_s"].as_f64().unwrap() > frozen;
    let disarm = seen
        .iter()
        .filter(after_freeze)
        .find(|v| v["text"] == "Disarming motors")
        .unwrap_or_else(|| panic!("no disarm after the freeze: {seen:?}"))["wall_s"]
        .as_f64()
        .unwrap();
    assert!(
        seen.iter()
            .filter(after_freeze)
            .any(|v| v["armed"] == false),
        "{seen:?}"
    );
    let after = disarm - frozen;
    assert!(
        (4.5..6.0).contains(&after),
        "ArduSub disarmed {after:.2} s after the console's last heartbeat (FS_GCS_TIMEOUT 5)"
    );
    let events = common::event_texts(&rrd);
    let has = |s: &str| events.iter().any(|e| e.contains(s));
    assert!(
        has("vehicle says: MYGCS: 255, heartbeat lost"),
        "{events:#?}"
    );
    assert!(has("vehicle MANUAL, disarmed"), "{events:#?}");
    eprintln!("ArduSub's GCS failsafe disarmed {after:.2} s after the console froze");
}

#[test]
fn tethers_depth_hold_takes_a_1_m_step_through_ardusub_manual() {
    let test = "tethers_depth_hold_takes_a_1_m_step_through_ardusub_manual";
    let Some(bin) = sitl_binary(test) else {
        return;
    };
    // Down at half stick, tether's depth hold at 10 s; at 30 s (the EKF's origin is set by
    // then, ~20 s after boot) the held depth moves 1 m down.
    let sitl = Sitl::start(&bin, "sitl-tether-step", 8, 1, "0,0,0,0,0,0");
    let report = run_mission(
        &sitl,
        "sitl-tether-step-mission",
        &descend_then_hold(
            "sitl-depth-step",
            10.0,
            55.0,
            "[[step]]\nat_s = 30.0\nhold_shift = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]\n\n",
        ),
        &[],
    );
    assert!(
        report["events"]
            .to_string()
            .contains("hold moved by (0.00, 0.00, 1.00) m"),
        "{report:#}"
    );
    // The console's own view (ArduSub's depth estimate) has the step in its metrics.
    let steps = report["metrics"]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 1, "{steps:?}");
    assert_eq!(steps[0]["dof"], "heave");
    // The truth: the plant moved 1 m and settled. tether holds ArduSub's depth *estimate*, so
    // the truth follows the EKF's drift later on (≈ 0.2 m over 10 s was seen ~17 s after a
    // step): the window is the 16 s after the step.
    let trace = sitl.trace();
    let (t0, z0, m, span) = depth_step_response(&trace, 28.0, 16.0);
    let later = at(&trace, trace.last().unwrap()["t_s"])["z"] - z0;
    eprintln!(
        "tether's hold, 1 m step through ArduSub MANUAL (truth): from {z0:.3} m at {t0:.2} s, \
         settling (±5 cm) {:?} s, overshoot {:.1} %, error at 16 s {:.3} m, span 6..16 s \
         {span:.3} m, at the end {later:.3} m; the console's own view (ArduSub's estimate): {}",
        m.settling_time_s, m.overshoot_pct, m.steady_state_error, steps[0]
    );
    // Reached: first inside ±5 cm of the new depth within 8 s; from then to 16 s within
    // ±10 cm (what follows the EKF's drift is the estimate's, not the hold's).
    let rows: Vec<_> = trace
        .iter()
        .filter(|r| r["t_s"] >= t0 && r["t_s"] <= t0 + 16.0)
        .collect();
    let reach = rows
        .iter()
        .position(|r| (r["z"] - z0 - 1.0).abs() < 0.05)
        .expect("reached the new depth");
    let t_reach = rows[reach]["t_s"] - t0;
    let worst = rows[reach..]
        .iter()
        .map(|r| (r["z"] - z0 - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!("reached ±5 cm in {t_reach:.2} s, then within {worst:.3} m to 16 s");
    assert!(t_reach < 8.0, "reached after {t_reach} s");
    assert!(worst < 0.1, "then off by up to {worst} m");
    assert!(m.overshoot_pct < 15.0, "{m:?}");
    assert!(span < 0.15, "held within {span} m");
}

#[test]
fn ardusubs_alt_hold_takes_a_1_m_depth_target_on_tethers_plant() {
    let test = "ardusubs_alt_hold_takes_a_1_m_depth_target_on_tethers_plant";
    let Some(bin) = sitl_binary(test) else {
        return;
    };
    // Lock-step on the physics clock: 4× real time.
    let sitl = Sitl::start(&bin, "sitl-ardusub-step", 9, 4, "0,0,0,0,0,0");
    let v = common::run_peer("sitl_peer.py", &["depthstep", &sitl.port.to_string()]);
    assert_eq!(v["armed"], true, "{v}");
    assert_eq!(v["alt_hold"], true, "{v}");
    let t_cmd = v["step_boot_ms"].as_f64().unwrap() / 1000.0;
    let trace = sitl.trace();
    let (t0, z0, m, span) = depth_step_response(&trace, t_cmd - 1.0, 25.0);
    // What ArduSub itself believes (relative_alt): from the step to the end.
    let est: Vec<f64> = v["depth"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s[2].as_f64().unwrap())
        .collect();
    let moved_truth = at(&trace, t0 + 25.0)["z"] - z0;
    let moved_est = est[est.len() - 1] - est[0];
    eprintln!(
        "ArduSub ALT_HOLD, target 1 m deeper (truth): from {z0:.3} m at {t0:.2} s, moved \
         {moved_truth:.3} m (its estimate {moved_est:.3} m), settling (±5 cm of 1 m) {:?} s, \
         overshoot {:.1} %, last-10-s span {span:.3} m",
        m.settling_time_s, m.overshoot_pct
    );
    // It goes down and holds what it reaches (see the note: it stops short of the target).
    assert!(moved_truth > 0.3, "moved {moved_truth} m");
    assert!(span < 0.1, "held within {span} m");
}

#[test]
fn the_consoles_depth_hold_is_ardusubs_own_alt_hold_on_the_firmware() {
    let test = "the_consoles_depth_hold_is_ardusubs_own_alt_hold_on_the_firmware";
    let Some(bin) = sitl_binary(test) else {
        return;
    };
    // Through tether's depth hold via MANUAL the heading wandered 50° in such a surge (the
    // thesis vehicle is directionally unstable); ArduSub's ALT_HOLD holds it.
    let sitl = Sitl::start(&bin, "sitl-vehicle-althold", 10, 1, "0,0,0,0,0,0");
    let link = format!("mavlink:tcpout:127.0.0.1:{}", sitl.port);
    let held = common::sitl::consoles_depth_hold_in_a_surge(&sitl, &link, "sitl-vehicle-althold");
    held.assert_held();
}

/// The NAMED_VALUE_FLOATs after each step of `mav_peer.py camera URL`, by step name.
fn camera_steps(url: &str) -> std::collections::BTreeMap<String, Value> {
    let v = common::run_peer("mav_peer.py", &["camera", url]);
    v["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["step"].as_str().unwrap().to_owned(), s.clone()))
        .collect()
}

#[test]
fn tethers_simulated_vehicle_moves_its_camera_mount_as_ardusub_firmware_does() {
    let Some(bin) = sitl_binary("tethers_simulated_vehicle_moves_its_camera_mount") else {
        return;
    };
    // The firmware, its physics serving a camera (to a port no one reads: the camera runs on
    // the servo's tilt), then tether's own MAVLink vehicle with the firmware's mount range.
    let sink = format!("udp:127.0.0.1:{}", common::free_port());
    let sitl = Sitl::start_with(
        &bin,
        "sitl-camera",
        12,
        1,
        "0,0,0,0,0,0",
        &[],
        &[],
        &[
            "--camera",
            &sink,
            "--camera-size",
            "320x180",
            "--camera-fps",
            "10",
        ],
    );
    let firmware = camera_steps(&format!("tcp:127.0.0.1:{}", sitl.port));
    let trace = sitl.trace();
    let physics_log = std::fs::read_to_string(sitl.dir.join("physics.log")).unwrap();
    drop(sitl);
    let sim = common::mavsim::MavSim::start(
        "mavsim-camera",
        &[
            "--param",
            "MNT1_PITCH_MIN=-90",
            "--param",
            "MNT1_PITCH_MAX=20",
        ],
    );
    let ours = camera_steps(&format!("udpout:127.0.0.1:{}", sim.port));
    sim.stop();
    let value = |s: &std::collections::BTreeMap<String, Value>, step: &str, name: &str| {
        s[step]["values"][name].as_f64().unwrap()
    };
    // The same nine values, in the EXTENDED_STATUS stream at the asked 10 Hz.
    let names = |s: &std::collections::BTreeMap<String, Value>| {
        let mut n: Vec<String> = s["released_down"]["values"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        n.sort();
        n
    };
    assert_eq!(names(&firmware), names(&ours));
    assert_eq!(names(&ours).len(), 9, "{:?}", names(&ours));
    let rate = ours["released_down"]["counts"]["CamTilt"].as_f64().unwrap();
    assert!((8.0..=12.0).contains(&rate), "CamTilt {rate} a second");
    // CamTilt step by step: level 0.1825, fully up 0, 2 s of tilt-down at 30 °/s, centred.
    for (step, want) in [
        ("start", Some(0.1825)),
        ("released", Some(0.0)),
        ("released_down", None),
        ("released_centre", Some(0.1825)),
    ] {
        let (f, o) = (
            value(&firmware, step, "CamTilt"),
            value(&ours, step, "CamTilt"),
        );
        if let Some(w) = want {
            assert!((f - w).abs() < 1e-3, "firmware {step}: {f}");
        }
        assert!(
            (f - o).abs() < 0.03,
            "{step}: firmware CamTilt {f}, tether's {o}"
        );
    }
    let down = value(&ours, "released_down", "CamTilt");
    assert!(
        (0.45..0.62).contains(&down),
        "2 s down from +20° at 30 °/s: {down}"
    );
    // Lights in 1/8 steps from half (SITL's defaults drive no lights servo: it stays at 0.5).
    let lights: Vec<f64> = [
        "released_centre",
        "released_b1",
        "released_b2",
        "released_d",
    ]
    .iter()
    .map(|s| value(&ours, s, "Lights1"))
    .collect();
    assert_eq!(lights, [0.5, 0.625, 0.75, 0.625]);
    assert_eq!(value(&firmware, "released_d", "Lights1"), 0.5);
    // The firmware's mount servo (SERVO10) reached tether's physics, which drives its camera
    // from it: level 1754 µs, fully up 1900, lower after the tilt-down.
    let pwm10: Vec<f64> = trace.iter().map(|r| r["pwm10"]).collect();
    let up = pwm10
        .iter()
        .position(|&p| p == 1900.0)
        .expect("SERVO10 fully up");
    // (Before the mount starts, SITL's channel sits at 0 or 1000 µs.)
    assert!(
        pwm10[..up].contains(&1754.0),
        "SERVO10 level before the tilt-up"
    );
    let lowest = pwm10[up..].iter().copied().fold(f64::MAX, f64::min);
    assert!(
        (1300.0..1600.0).contains(&lowest),
        "SERVO10 after 2 s down: {lowest} µs"
    );
    assert!(
        physics_log.contains("camera 320×180 at 10 fps"),
        "{physics_log}"
    );
}
