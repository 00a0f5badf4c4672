//! ArduSub SITL (`../shared/ardusub/ardusub`, or where `TETHER_ARDUSUB_SITL` points) with
//! tether's plant as its physics (`tether sim --ardupilot-json`), for the tests that fly real
//! ArduSub firmware; both processes stopped by their groups on drop.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::{Proc, temp_dir, tool_binary};

/// The SITL binary, or None (and the test says it is skipped; under `CI=true` it fails).
pub fn sitl_binary(test: &str) -> Option<PathBuf> {
    tool_binary(
        test,
        "TETHER_ARDUSUB_SITL",
        "../../shared/ardusub/ardusub",
        "ArduSub SITL",
    )
}

/// ArduSub SITL instance `n` (MAVLink TCP 5760 + 10n, JSON 9002 + 10n) with tether's plant as
/// its physics; both stopped by their process groups on drop.
pub struct Sitl {
    pub physics: Proc,
    pub firmware: Proc,
    pub trace: PathBuf,
    pub dir: PathBuf,
    pub port: u16,
}

impl Sitl {
    pub fn start(bin: &Path, tag: &str, instance: u16, speedup: u32, eta0: &str) -> Sitl {
        Sitl::start_with(bin, tag, instance, speedup, eta0, &[], &[], &[])
    }

    /// With extra parameter lines (`NAME VALUE`) after ArduPilot's sub-6dof defaults, extra
    /// arguments of the firmware and of `tether sim --ardupilot-json`.
    #[allow(clippy::too_many_arguments)]
    pub fn start_with(
        bin: &Path,
        tag: &str,
        instance: u16,
        speedup: u32,
        eta0: &str,
        params: &[&str],
        firmware_args: &[&str],
        physics_args: &[&str],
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
                .args(physics_args)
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
                .args(firmware_args)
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
            physics,
            firmware,
            trace,
            dir,
            port,
        }
    }

    /// The plant's truth so far: (t, row by column name).
    pub fn trace(&self) -> Vec<std::collections::BTreeMap<String, f64>> {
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

pub fn at(
    trace: &[std::collections::BTreeMap<String, f64>],
    t: f64,
) -> &std::collections::BTreeMap<String, f64> {
    let i = trace.partition_point(|r| r["t_s"] < t).min(trace.len() - 1);
    &trace[i]
}

/// What ArduSub's ALT_HOLD did under the console's depth hold in a surge
/// ([`consoles_depth_hold_in_a_surge`]), from the plant's truth.
#[derive(Debug)]
pub struct HeldInSurge {
    /// The largest heading change during the 6 s of surge, degrees.
    pub heading_deg: f64,
    /// The largest depth change, m.
    pub depth_m: f64,
    /// The fastest surge, m/s.
    pub speed_m_s: f64,
}

impl HeldInSurge {
    /// The figures measured over a direct TCP link to the firmware (1.06°, 0.056 m), with room.
    pub fn assert_held(&self) {
        assert!(self.speed_m_s > 0.3, "it surged: {self:?}");
        assert!(
            self.heading_deg < 4.0,
            "heading wandered {:.2}° (measured 1.06°)",
            self.heading_deg
        );
        assert!(
            self.depth_m < 0.12,
            "depth wandered {:.3} m (measured 0.056 m)",
            self.depth_m
        );
    }
}

/// Down at half stick from the surface, then the console's depth hold at 10 s — ArduSub's own
/// ALT_HOLD (the console asks for it and sends the sticks) — and a quarter stick of surge for
/// 6 s from 14 s, flown by `tether run` over `link` to the firmware of `sitl`; the mission must
/// pass and say the vehicle flies it.
pub fn consoles_depth_hold_in_a_surge(sitl: &Sitl, link: &str, tag: &str) -> HeldInSurge {
    let text = "name = \"sitl-vehicle-althold\"\ncontroller = \"sliding-mode\"\nseed = 1\n\
         duration_s = 24.0\n\n\
         [[step]]\nat_s = 0.0\nmode = \"manual\"\nmanual = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 10.0\nmode = \"depth-hold\"\nmanual = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 14.0\nmanual = [0.25, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
         [[step]]\nat_s = 20.0\nmanual = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
         [[expect]]\nat_s = 24.0\narmed = true\nmode = \"depth-hold\"\n";
    let mission = temp_dir(&format!("{tag}-mission")).join("mission.toml");
    std::fs::write(&mission, text).unwrap();
    let report = super::mavsim::passing_mission(link, &mission, &["--link-timeout", "30"]);
    let events = report["events"].to_string();
    assert!(
        events.contains("flown by the vehicle: ALT_HOLD"),
        "{events}"
    );
    assert!(
        events.contains("vehicle ALT_HOLD"),
        "the vehicle took it: {events}"
    );
    // The truth during the surge: the plant moved forward, its heading and depth held.
    let trace = sitl.trace();
    let t_surge = trace
        .iter()
        .find(|r| r["pwm1"] != 1500.0 && r["t_s"] > 1.0 && r["u"] > 0.2)
        .map(|r| r["t_s"])
        .expect("a surge in the trace");
    let during: Vec<_> = trace
        .iter()
        .filter(|r| r["t_s"] >= t_surge && r["t_s"] <= t_surge + 6.0)
        .collect();
    assert!(during.len() > 500, "{} rows at 100 Hz", during.len());
    let (psi0, z0) = (during[0]["yaw"], during[0]["z"]);
    let heading_deg = during
        .iter()
        .map(|r| tether_plant::kinematics::wrap_angle(r["yaw"] - psi0).abs())
        .fold(0.0, f64::max)
        .to_degrees();
    let depth_m = during
        .iter()
        .map(|r| (r["z"] - z0).abs())
        .fold(0.0, f64::max);
    let speed_m_s = during.iter().map(|r| r["u"]).fold(0.0, f64::max);
    eprintln!(
        "{tag}: ArduSub ALT_HOLD under the console's depth hold over {link}, 6 s of surge: \
         heading {heading_deg:.2}°, depth {depth_m:.3} m, up to {speed_m_s:.2} m/s"
    );
    HeldInSurge {
        heading_deg,
        depth_m,
        speed_m_s,
    }
}
