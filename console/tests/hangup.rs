//! The pilot console when its terminal goes away (SIGHUP, a killed tmux, a dropped SSH
//! session): the vehicle is disarmed, the recording finished, the process gone within 2 s
//! with exit status 129, and no busy loop on the way out.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, Tmux, review_events, temp_dir};

/// utime + stime of `pid` in seconds, None once it is gone.
fn cpu_s(pid: i32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which is in parentheses and may contain spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    if f.first() == Some(&"Z") {
        return None; // a zombie: it has exited
    }
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ
}

/// `pid` exits within 2 s of its terminal going away, using less than half a core meanwhile: a
/// spinning UI burns ≥ 1 CPU-second per second, the clean exit a fraction.
fn exits_without_spinning(pid: i32) {
    let (took_s, cpu) = watch_exit(pid, Duration::from_secs(2));
    assert!(
        cpu <= 0.5 * took_s + 0.05,
        "{cpu:.2} s CPU in the {took_s:.2} s to exit"
    );
}

/// Waits for `pid` to go; returns (seconds it took, CPU seconds it used meanwhile).
fn watch_exit(pid: i32, limit: Duration) -> (f64, f64) {
    let t0 = Instant::now();
    let cpu0 = cpu_s(pid).expect("running when the terminal went away");
    let mut last = cpu0;
    while let Some(c) = cpu_s(pid) {
        last = c;
        assert!(
            t0.elapsed() < limit,
            "pid {pid} still running {limit:?} after its terminal went away ({:.2} s CPU meanwhile)",
            c - cpu0
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    (t0.elapsed().as_secs_f64(), last - cpu0)
}

fn child_of(pid: i32) -> i32 {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let out = Command::new("pgrep")
            .args(["-P", &pid.to_string()])
            .output()
            .unwrap();
        if let Some(p) = String::from_utf8_lossy(&out.stdout)
            .lines()
            .find_map(|l| l.trim().parse().ok())
        {
            return p;
        }
        assert!(Instant::now() < deadline, "no child of {pid}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `tether pilot --rrd FILE` in a tmux pane, through a wrapper shell that survives the
/// hang-up and writes tether's exit status to `status`. Armed (manual) when it returns. No
/// simulated camera: its picture in progress (≈ 50 ms of CPU on two threads) is work, not the
/// spin [`exits_without_spinning`] looks for, and on a 0.1 s exit it alone crossed the bound.
fn armed_pilot_in_tmux(tag: &str, dir: &Path) -> (Tmux, i32) {
    let tmux = Tmux::new(tag, 130, 42);
    let cmd = format!(
        "sh -c \"trap '' HUP; {} pilot --no-gamepad --no-viewer --no-camera --rrd {} 2>{}; echo \\$? > {}\"",
        env!("CARGO_BIN_EXE_tether"),
        dir.join("dive.rrd").display(),
        dir.join("stderr").display(),
        dir.join("status").display(),
    );
    tmux.keys(&[&cmd, "Enter"]);
    tmux.wait_for(&|s| s.contains("DISARMED") && s.contains("depth"), "the UI");
    tmux.keys(&["Enter"]);
    tmux.wait_for(&|s| s.contains("MANUAL") && s.contains(" ARMED "), "armed");
    let wrapper = child_of(tmux.pane_pids()[0]);
    (tmux, child_of(wrapper))
}

fn status_of(dir: &Path) -> i32 {
    let p = dir.join("status");
    let deadline = Instant::now() + Duration::from_secs(5);
    while !p.exists() {
        assert!(
            Instant::now() < deadline,
            "the wrapper wrote no exit status"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(50));
    std::fs::read_to_string(&p).unwrap().trim().parse().unwrap()
}

/// The recording is complete (`tether review` without --partial) and ends with the hang-up and
/// the confirmed disarm.
fn assert_recording_says_disarmed(rrd: &Path) {
    let events = review_events(rrd);
    let n = events.len();
    assert!(n >= 3, "{events:?}");
    let lost = &events[n - 2];
    assert!(
        lost.0.contains("terminal lost") && lost.0.contains("disarming the vehicle"),
        "{events:?}"
    );
    assert_eq!(lost.1, "ERROR");
    assert!(
        events[n - 1]
            .0
            .contains("vehicle disarmed (telemetry confirmed"),
        "{events:?}"
    );
}

#[test]
fn killing_the_tmux_session_disarms_closes_the_recording_and_exits() {
    let dir = temp_dir("hangup-tmux");
    let (tmux, pid) = armed_pilot_in_tmux("hup-kill", &dir);
    tmux.kill_server();
    exits_without_spinning(pid);
    assert_eq!(status_of(&dir), 129);
    assert_recording_says_disarmed(&dir.join("dive.rrd"));
    let stderr = std::fs::read_to_string(dir.join("stderr")).unwrap();
    assert!(
        stderr.contains("hung up") && stderr.contains("recording"),
        "{stderr}"
    );
    drop(tmux);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sighup_to_the_console_disarms_closes_the_recording_and_exits() {
    let dir = temp_dir("hangup-signal");
    let (tmux, pid) = armed_pilot_in_tmux("hup-signal", &dir);
    let kill = Command::new("kill")
        .args(["-HUP", &pid.to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    exits_without_spinning(pid);
    assert_eq!(status_of(&dir), 129);
    assert_recording_says_disarmed(&dir.join("dive.rrd"));
    // The terminal was still there: the UI restored it (the shell prompt back, cooked mode).
    tmux.keys(&[
        "stty -a | grep -c -w -e -icanon -e -echo; echo DONE-$((40+2))",
        "Enter",
    ]);
    let s = tmux.wait_for(&|s| s.contains("DONE-42"), "the shell");
    assert!(s.contains("\n0\n"), "terminal restored:\n{s}");
    drop(tmux);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sighup_ends_a_headless_realtime_session_like_a_hang_up() {
    let dir = temp_dir("hangup-headless");
    let rrd = dir.join("headless.rrd");
    // No simulated camera, as in `armed_pilot_in_tmux`.
    let mut p = common::headless_pilot(
        &dir,
        &["--rrd", rrd.to_str().unwrap(), "--no-camera"],
        Stdio::piped(),
    );
    // Armed once the recording has the arming in it (the logger flushes as it goes).
    std::thread::sleep(Duration::from_millis(800));
    let pid = i32::try_from(p.id()).unwrap();
    p.signal(libc::SIGHUP);
    exits_without_spinning(pid);
    let status = p.wait_timeout(Duration::from_secs(1)).unwrap();
    assert_eq!(status.code(), Some(129));
    let mut stderr = String::new();
    std::io::Read::read_to_string(p.child().stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(stderr.contains("SIGHUP"), "{stderr}");
    let events = review_events(&rrd);
    assert!(
        events
            .iter()
            .any(|e| e.0.starts_with("mode disarmed → manual")),
        "{events:?}"
    );
    assert_recording_says_disarmed(&rrd);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn on_hangup_station_keep_holds_position_until_sigterm() {
    let dir = temp_dir("hangup-hold");
    let rrd = dir.join("hold.rrd");
    let mut p = common::headless_pilot(
        &dir,
        &[
            "--on-hangup",
            "station-keep",
            "--rrd",
            rrd.to_str().unwrap(),
        ],
        Stdio::null(),
    );
    std::thread::sleep(Duration::from_millis(800));
    p.signal(libc::SIGHUP);
    // Still flying a second later: the hang-up was taken as "hold".
    assert!(
        p.wait_timeout(Duration::from_secs(1)).is_none(),
        "exited on SIGHUP"
    );
    p.signal(libc::SIGTERM);
    let status = p.wait_timeout(Duration::from_secs(2)).unwrap();
    assert_eq!(status.code(), Some(129));
    let events = review_events(&rrd);
    let texts: Vec<&str> = events.iter().map(|e| e.0.as_str()).collect();
    let hold = texts
        .iter()
        .position(|t| t.contains("terminal lost") && t.contains("station keeping"))
        .unwrap_or_else(|| panic!("{texts:?}"));
    assert!(
        texts[hold + 1].starts_with("mode manual → station-keep"),
        "{texts:?}"
    );
    assert!(
        texts
            .iter()
            .any(|t| t.contains("stopped after the hang-up: disarming"))
    );
    assert!(
        texts
            .last()
            .unwrap()
            .contains("vehicle disarmed (telemetry confirmed"),
        "{texts:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sighup_stops_a_mission_like_sigint_with_a_complete_recording() {
    let dir = temp_dir("hangup-mission");
    let rrd = dir.join("mission.rrd");
    let mission = dir.join("long.toml");
    std::fs::write(
        &mission,
        "name = \"long\"\ncontroller = \"model-based\"\nseed = 1\nduration_s = 3600.0\n\n\
         [[step]]\nat_s = 0.0\nmode = \"station-keep\"\n\n\
         [[expect]]\nat_s = 3600.0\narmed = true\n",
    )
    .unwrap();
    for (sig, name) in [(libc::SIGHUP, "SIGHUP"), (libc::SIGINT, "SIGINT")] {
        let mut p = Proc::spawn(
            Command::new(env!("CARGO_BIN_EXE_tether"))
                .arg("run")
                .arg(&mission)
                .arg("--realtime")
                .arg("--rrd")
                .arg(&rrd)
                .stdout(Stdio::null())
                .stderr(Stdio::null()),
            "tether run --realtime",
        );
        std::thread::sleep(Duration::from_millis(700));
        p.signal(sig);
        let status = p
            .wait_timeout(Duration::from_secs(2))
            .unwrap_or_else(|| panic!("{name}: still running after 2 s"));
        // The hour was not flown: an expectation fails (exit 1), the run is reported.
        assert_eq!(status.code(), Some(1), "{name}");
        let events = review_events(&rrd);
        let last = &events.last().unwrap().0;
        assert!(
            last.contains(name) && last.contains("run stopped early"),
            "{name}: {events:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
