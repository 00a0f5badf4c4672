//! `--rt-priority`: the live loops' own threads run SCHED_FIFO where the OS permits it, read
//! back from /proc for every thread of a running console; a denied request (CAP_SYS_NICE
//! dropped, RLIMIT_RTPRIO 0) falls back with one warning and the session runs as before.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{headless_pilot, skip_unless_ci, temp_dir};
use tether_transport::realtime::{RtPriority, probe};

/// Every thread of `pid` by name: (scheduling policy, real-time priority) from
/// /proc/PID/task/TID/stat (fields 41 and 40; 0 = SCHED_OTHER, 1 = SCHED_FIFO).
fn threads(pid: u32) -> BTreeMap<String, Vec<(u32, u32)>> {
    let mut out: BTreeMap<String, Vec<(u32, u32)>> = BTreeMap::new();
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return out;
    };
    for t in tasks.flatten() {
        let (Ok(comm), Ok(stat)) = (
            std::fs::read_to_string(t.path().join("comm")),
            std::fs::read_to_string(t.path().join("stat")),
        ) else {
            continue;
        };
        // The fields after the command name, which is in parentheses: field 3 is the first.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        let (rt_priority, policy) = (f[40 - 3].parse().unwrap(), f[41 - 3].parse().unwrap());
        out.entry(comm.trim().to_owned())
            .or_default()
            .push((policy, rt_priority));
    }
    out
}

#[test]
fn the_tick_and_plant_threads_run_sched_fifo_the_input_threads_one_below_and_the_rest_do_not() {
    if let Err(e) = probe(RtPriority::Fifo(40)) {
        return skip_unless_ci(&format!("SCHED_FIFO not permitted on this machine: {e}"));
    }
    let dir = temp_dir("rt-threads");
    let mut pilot = headless_pilot(&dir, &["--rt-priority", "45"], Stdio::null());
    let deadline = Instant::now() + Duration::from_secs(30);
    let seen = loop {
        let t = threads(pilot.id());
        if t.contains_key("tether-tick") && t.contains_key("tether-sim") {
            break t;
        }
        assert!(Instant::now() < deadline, "no tick thread: {t:?}");
        std::thread::sleep(Duration::from_millis(50));
    };
    pilot.signal(libc::SIGINT);
    pilot
        .wait_timeout(Duration::from_secs(20))
        .expect("pilot did not stop");
    assert_eq!(seen["tether-tick"], vec![(1, 45)], "{seen:?}");
    assert_eq!(seen["tether-sim"], vec![(1, 45)], "{seen:?}");
    // The pilot's input path is real-time too: the script reader (as the gamepad's thread) one
    // below the tick, so a stick's event is stamped and forwarded before anything else runs.
    assert_eq!(seen["tether-script"], vec![(1, 44)], "{seen:?}");
    // Everything else at normal priority: the main thread (the UI's), the logger, the camera,
    // the signal thread, whatever else runs.
    for (name, list) in &seen {
        if !["tether-tick", "tether-sim", "tether-script"].contains(&name.as_str()) {
            assert!(list.iter().all(|(p, _)| *p == 0), "{name}: {list:?}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_denied_request_falls_back_with_one_warning() {
    // Root loses CAP_SYS_NICE (bounding and inheritable sets) and gets RLIMIT_RTPRIO 0.
    let dropped = [
        "setpriv",
        "--bounding-set=-sys_nice",
        "--inh-caps=-sys_nice",
    ];
    if !std::path::Path::new("/usr/bin/setpriv").is_file()
        || !std::path::Path::new("/usr/bin/prlimit").is_file()
    {
        return skip_unless_ci("setpriv/prlimit (util-linux) not installed");
    }
    let out = Command::new(dropped[0])
        .args(&dropped[1..])
        .args(["prlimit", "--rtprio=0:0", "--"])
        .arg(env!("CARGO_BIN_EXE_tether"))
        .args(["bench", "pilot", "--seconds", "2", "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(
        warnings[0].contains("--rt-priority 40: SCHED_FIFO 40 not permitted")
            && warnings[0].contains("running at normal priority"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["tick_scheduling"], "SCHED_OTHER", "{v}");
    assert_eq!(v["rt_priority"], "off", "{v}");
    // The session ran as before: 200 ticks in 2 s, none missed, inputs answered.
    let ticks = v["stats"]["ticks"].as_u64().unwrap();
    assert!((195..=202).contains(&ticks), "{ticks} ticks");
    assert!(v["input_to_command"]["n"].as_u64().unwrap() > 10, "{v}");
}

#[test]
fn rt_priority_off_and_bad_values_are_told_apart() {
    let out = common::tether(&[
        "bench",
        "pilot",
        "--seconds",
        "2",
        "--json",
        "--rt-priority",
        "off",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["tick_scheduling"], "SCHED_OTHER");
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning:"));
    let bad = common::tether(&["bench", "pilot", "--rt-priority", "100"]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("expected off or a SCHED_FIFO priority 1..=99"),
        "{err}"
    );
}
