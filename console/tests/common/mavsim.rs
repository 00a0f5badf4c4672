//! `tether sim --mavlink` as a test vehicle: started on a free UDP port, stopped by SIGINT with
//! the counters it prints.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::{Proc, temp_dir, tether};

/// A free UDP port on 127.0.0.1 (bound, read, released).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `tether sim --mavlink udpin:127.0.0.1:PORT` with `args`, its stderr in a file.
pub struct MavSim {
    pub proc: Proc,
    pub log: PathBuf,
    pub port: u16,
}

impl MavSim {
    pub fn start(tag: &str, args: &[&str]) -> MavSim {
        let port = free_udp_port();
        let log = temp_dir(tag).join("sim.log");
        let file = std::fs::File::create(&log).unwrap();
        let proc = Proc::spawn(
            Command::new(env!("CARGO_BIN_EXE_tether"))
                .args(["sim", "--mavlink", &format!("udpin:127.0.0.1:{port}")])
                .args(args)
                .stdout(Stdio::null())
                .stderr(file),
            &format!("tether sim --mavlink ({tag})"),
        );
        let s = MavSim { proc, log, port };
        let deadline = Instant::now() + Duration::from_secs(20);
        while !s.log_text().contains("MAVLink vehicle") {
            assert!(Instant::now() < deadline, "the vehicle never came up");
            std::thread::sleep(Duration::from_millis(20));
        }
        s
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGINT, then the counters it printed.
    pub fn stop(mut self) -> (Value, String) {
        self.proc.signal(libc::SIGINT);
        let st = self.proc.wait_timeout(Duration::from_secs(5));
        assert!(st.is_some_and(|s| s.success()), "exit {st:?}");
        let text = self.log_text();
        let line = text
            .lines()
            .find_map(|l| l.strip_prefix("tether sim: stopped; "))
            .unwrap_or_else(|| panic!("no counters in {text}"));
        (serde_json::from_str(line).unwrap(), text)
    }
}

/// `tether run MISSION --link LINK --json` plus `extra`: its JSON report, asserted passed.
pub fn passing_mission(link: &str, mission: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["run", mission.to_str().unwrap(), "--link", link, "--json"];
    args.extend_from_slice(extra);
    let out = tether(&args);
    let report: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    assert!(out.status.success(), "{report:#}");
    assert_eq!(report["passed"], true, "{report:#}");
    report
}
