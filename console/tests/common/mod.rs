//! Helpers shared by the console's integration tests (each test file uses a subset).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

pub mod blueos;
pub mod mavsim;
pub mod sitl;

/// The `tether` binary under test.
pub fn tether_cmd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tether"))
}

/// Runs `tether args…` to completion.
pub fn tether(args: &[&str]) -> Output {
    tether_cmd().args(args).output().unwrap()
}

/// The JSON on stdout of a successful run (the stderr in the failure message otherwise).
pub fn ok_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "failed ({}): {}\nstdout: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A free TCP port on 127.0.0.1 (bound, read, released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Asserts that a run succeeded, showing its stderr if not.
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh folder in the temp dir, unique per test process and `tag`.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tether-test-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `tether review --json FILE`.
pub fn review(path: &Path) -> Value {
    ok_json(&tether(&["review", "--json", path.to_str().unwrap()]))
}

/// The venv's Python (the test peers' interpreter; scripts/setup.sh makes it).
pub fn python() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    assert!(p.exists(), "{} missing: run scripts/setup.sh", p.display());
    p
}

/// A path inside the repository (`missions/…`, `plant/vehicles/…`), as text.
pub fn repo(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
        .display()
        .to_string()
}

/// A test peer script in tests/peers/.
pub fn peer_script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/peers")
        .join(name)
}

/// Runs the Python peer `script` with `args`; its stdout as JSON (the stderr shown if it fails).
pub fn run_peer(script: &str, args: &[&str]) -> Value {
    let out = Command::new(python())
        .arg(peer_script(script))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The event texts of a recording.
pub fn event_texts(path: &Path) -> Vec<String> {
    review_events(path).into_iter().map(|(t, _, _)| t).collect()
}

/// The events of a recording as (text, level, t_s).
pub fn review_events(path: &Path) -> Vec<(String, String, f64)> {
    review(path)["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["text"].as_str().unwrap().to_owned(),
                e["level"].as_str().unwrap().to_owned(),
                e["t_s"].as_f64().unwrap(),
            )
        })
        .collect()
}

/// A child process in its own process group: on drop — also when the test panics — the whole
/// group gets SIGTERM, then SIGKILL after a grace period, and the child is reaped. Wrappers that
/// start the real program as their child (rerun-sdk's Python `rerun`) are stopped with it.
pub struct Proc {
    child: std::process::Child,
    pgid: i32,
    name: String,
}

/// How long a group gets between SIGTERM and SIGKILL.
pub const GRACE: std::time::Duration = std::time::Duration::from_secs(2);

#[allow(unsafe_code)]
fn kill_group(pgid: i32, sig: i32) -> bool {
    // SAFETY: kill(2) with a negative pid signals a process group; no memory is touched.
    unsafe { libc::kill(-pgid, sig) == 0 }
}

impl Proc {
    /// Spawns `cmd` as the leader of a new process group.
    pub fn spawn(cmd: &mut Command, name: &str) -> Proc {
        use std::os::unix::process::CommandExt;
        let child = cmd
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        let pgid = i32::try_from(child.id()).expect("pid fits i32");
        Proc {
            child,
            pgid,
            name: name.to_owned(),
        }
    }

    /// The leader's PID (= the group id).
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// The child, for its pipes.
    pub fn child(&mut self) -> &mut std::process::Child {
        &mut self.child
    }

    /// Sends `sig` to the leader only.
    #[allow(unsafe_code)]
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(self.pgid, sig);
        }
    }

    /// Waits up to `timeout` for the leader to exit.
    pub fn wait_timeout(
        &mut self,
        timeout: std::time::Duration,
    ) -> Option<std::process::ExitStatus> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return Some(st);
            }
            if std::time::Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// True while some process of the group is alive (the leader once reaped).
    pub fn group_alive(&mut self) -> bool {
        // Reap the leader first: a zombie would count as a member.
        self.child.try_wait().ok();
        kill_group(self.pgid, 0)
    }

    /// SIGTERM to the group, up to [`GRACE`] for every member to go, then SIGKILL; reaps the
    /// leader. Returns the leader's exit status.
    pub fn stop(&mut self) -> Option<std::process::ExitStatus> {
        kill_group(self.pgid, libc::SIGTERM);
        let deadline = std::time::Instant::now() + GRACE;
        while self.group_alive() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        if self.group_alive() {
            eprintln!(
                "{}: still running {GRACE:?} after SIGTERM; SIGKILL",
                self.name
            );
            kill_group(self.pgid, libc::SIGKILL);
        }
        self.child.wait().ok()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A tmux server of its own (`tmux -L SOCKET`) for a terminal test. On drop the processes of
/// its panes' sessions get SIGTERM then SIGKILL (a program that survives its terminal's
/// hang-up is stopped too), and the server is killed.
pub struct Tmux {
    socket: String,
}

impl Tmux {
    /// A server with one detached session `t` of `cols`×`rows` running `sh`.
    pub fn new(tag: &str, cols: u16, rows: u16) -> Tmux {
        let t = Tmux {
            socket: format!("tether-test-{}-{tag}", std::process::id()),
        };
        t.run(&[
            "new-session",
            "-d",
            "-s",
            "t",
            "-x",
            &cols.to_string(),
            "-y",
            &rows.to_string(),
            "sh",
        ]);
        t
    }

    /// `tmux -L SOCKET args…`, stdout.
    pub fn run(&self, args: &[&str]) -> String {
        let out = Command::new("tmux")
            .arg("-L")
            .arg(&self.socket)
            .args(args)
            .output()
            .expect("tmux is needed for this test (scripts/setup.sh installs it)");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Types `keys` (tmux key names) into the pane.
    pub fn keys(&self, keys: &[&str]) {
        let mut a = vec!["send-keys", "-t", "t"];
        a.extend_from_slice(keys);
        self.run(&a);
    }

    /// The pane's text now.
    pub fn screen(&self) -> String {
        self.run(&["capture-pane", "-p", "-t", "t"])
    }

    /// Waits up to 30 s for `what(screen)`; panics with the screen otherwise.
    pub fn wait_for(&self, what: &dyn Fn(&str) -> bool, label: &str) -> String {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        loop {
            let screen = self.screen();
            if what(&screen) {
                return screen;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "timed out waiting for {label}; screen:\n{screen}"
            );
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    }

    /// PIDs of the panes' shells (each the leader of its own session).
    pub fn pane_pids(&self) -> Vec<i32> {
        self.run(&["list-panes", "-a", "-F", "#{pane_pid}"])
            .lines()
            .filter_map(|l| l.trim().parse().ok())
            .collect()
    }

    /// Kills the tmux server (the panes' terminals hang up).
    pub fn kill_server(&self) {
        self.run(&["kill-server"]);
    }
}

/// PIDs of the processes in session `sid`.
pub fn session_members(sid: i32) -> Vec<i32> {
    let out = Command::new("ps")
        .args(["-e", "-o", "pid=,sid="])
        .output()
        .expect("ps");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let pid: i32 = it.next()?.parse().ok()?;
            let s: i32 = it.next()?.parse().ok()?;
            (s == sid).then_some(pid)
        })
        .collect()
}

#[allow(unsafe_code)]
fn kill_pid(pid: i32, sig: i32) -> bool {
    // SAFETY: kill(2) on a pid of a test's own tmux session.
    unsafe { libc::kill(pid, sig) == 0 }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let sessions = self.pane_pids();
        self.kill_server();
        let deadline = std::time::Instant::now() + GRACE;
        let alive = || -> Vec<i32> { sessions.iter().flat_map(|s| session_members(*s)).collect() };
        for pid in alive() {
            kill_pid(pid, libc::SIGTERM);
        }
        while !alive().is_empty() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        for pid in alive() {
            eprintln!("tmux test: pid {pid} still running after its terminal went away; SIGKILL");
            kill_pid(pid, libc::SIGKILL);
        }
    }
}

/// A pilot input script in `dir` that arms at 0.1 s (enters manual).
pub fn arm_script(dir: &Path) -> PathBuf {
    let p = dir.join("arm.jsonl");
    std::fs::write(&p, "{\"t_s\":0.1,\"kind\":\"action\",\"action\":\"arm\"}\n").unwrap();
    p
}

/// `tether pilot --headless --realtime --no-gamepad --duration 60 --input ARM` plus `extra`,
/// armed by the script at 0.1 s, in its own process group.
pub fn headless_pilot(dir: &Path, extra: &[&str], stderr: std::process::Stdio) -> Proc {
    Proc::spawn(
        tether_cmd()
            .args([
                "pilot",
                "--headless",
                "--realtime",
                "--no-gamepad",
                "--duration",
                "60",
            ])
            .arg("--input")
            .arg(arm_script(dir))
            .args(extra)
            .stdout(std::process::Stdio::null())
            .stderr(stderr),
        "tether pilot --headless --realtime",
    )
}

/// A test that needs a tool the machine lacks: under `CI=true` (CI installs every tool) that is
/// a failure naming the tool; on a user's fresh clone the test says "skipped: …" and passes.
pub fn skip_unless_ci(why: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{why} — CI=true: the CI machine must have it (the setup step installs it)");
    }
    eprintln!("skipped: {why}");
}

/// A tool binary a test needs: `env`'s path, else `default` (relative to the console crate);
/// None where it is absent (the test says it is skipped; under `CI=true` it fails).
pub fn tool_binary(test: &str, env: &str, default: &str, what: &str) -> Option<PathBuf> {
    let p = std::env::var_os(env)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(default));
    if p.is_file() {
        Some(p)
    } else {
        skip_unless_ci(&format!(
            "{test}: no {what} binary at {} (set {env})",
            p.display()
        ));
        None
    }
}
