//! A BlueOS vehicle's network on 127.0.0.1, from real parts: a Zenoh router (eclipse-zenoh's
//! own router mode, as BlueOS runs zenohd) and Blue Robotics' mavlink-server
//! (`../shared/mavlink-server/`, or where `TETHER_MAVLINK_SERVER` points) with its Zenoh
//! endpoints (JSON and raw) and a MAVLink endpoint to the vehicle. Each is stopped by its
//! process group on drop.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{Proc, free_port, peer_script, python, temp_dir, tool_binary};

/// The mavlink-server binary, or None (the test says it is skipped; under `CI=true` it fails).
pub fn mavlink_server_binary(test: &str) -> Option<PathBuf> {
    tool_binary(
        test,
        "TETHER_MAVLINK_SERVER",
        "../../shared/mavlink-server/mavlink-server",
        "mavlink-server",
    )
}

fn wait_listening(port: u16, what: &str) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "{what} never listened on {port}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A Zenoh router on `tcp/127.0.0.1:PORT` (eclipse-zenoh, `tests/peers/zenoh_peer.py router`).
pub struct Router {
    pub proc: Proc,
    pub port: u16,
}

impl Router {
    pub fn start() -> Router {
        let port = free_port();
        let proc = Proc::spawn(
            Command::new(python())
                .arg(peer_script("zenoh_peer.py"))
                .args(["router", &format!("tcp/127.0.0.1:{port}")])
                .stdout(Stdio::null())
                .stderr(Stdio::null()),
            "zenoh router (eclipse-zenoh)",
        );
        wait_listening(port, "the Zenoh router");
        Router { proc, port }
    }

    /// The router as a Zenoh endpoint.
    pub fn endpoint(&self) -> String {
        format!("tcp/127.0.0.1:{}", self.port)
    }
}

/// mavlink-server between a MAVLink endpoint (`udpclient://…` to `tether sim --mavlink`,
/// `udpserver://…` for a pymavlink vehicle, `tcpclient://…` to ArduSub SITL) and a router:
/// its `zenoh` (JSON) and `zenohraw` endpoints as BlueOS enables them.
pub struct MavlinkServer {
    pub proc: Proc,
    pub dir: PathBuf,
}

impl MavlinkServer {
    pub fn start(bin: &Path, tag: &str, router: &Router, vehicle_endpoint: &str) -> MavlinkServer {
        let dir = temp_dir(tag);
        // Without a file it would connect to tcp/127.0.0.1:7447 and scout multicast.
        let cfg = dir.join("zenoh-client.json5");
        std::fs::write(
            &cfg,
            format!(
                "{{ mode: \"client\", connect: {{ endpoints: [\"{}\"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}\n",
                router.endpoint()
            ),
        )
        .unwrap();
        let web = free_port();
        let proc = Proc::spawn(
            Command::new(bin)
                .current_dir(&dir)
                .args([
                    vehicle_endpoint,
                    "zenoh://127.0.0.1:0",
                    "zenohraw://127.0.0.1:0",
                ])
                .args(["--web-server", &format!("127.0.0.1:{web}")])
                .arg("--log-path")
                .arg(dir.join("logs"))
                .arg("--zenoh-config-file")
                .arg(&cfg)
                .stdout(std::fs::File::create(dir.join("stdout.log")).unwrap())
                .stderr(std::fs::File::create(dir.join("stderr.log")).unwrap()),
            &format!("mavlink-server ({tag})"),
        );
        wait_listening(web, "mavlink-server's web API");
        MavlinkServer { proc, dir }
    }
}
