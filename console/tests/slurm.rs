//! The Slurm job scripts (scripts/slurm/) on a real single-node Slurm: munged, slurmctld and
//! slurmd from Debian's `slurm-wlm` and `munge` (scripts/setup.sh installs them), configured in
//! a temp directory on free loopback ports, each started in the foreground in its own process
//! group and stopped by PID at the end — also when the test fails (jobs are cancelled first).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, free_port, skip_unless_ci, temp_dir, tether};
use serde_json::Value;

const DAEMONS: [&str; 3] = [
    "/usr/sbin/munged",
    "/usr/sbin/slurmctld",
    "/usr/sbin/slurmd",
];

/// Why Slurm cannot run here, if it cannot.
fn slurm_missing() -> Option<String> {
    for d in DAEMONS {
        if !Path::new(d).is_file() {
            return Some(format!(
                "{d} not installed (scripts/setup.sh installs slurm-wlm and munge)"
            ));
        }
    }
    // slurmd runs the jobs as their user and must be root for that.
    #[allow(unsafe_code)]
    // SAFETY: geteuid(2) has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    (!root).then(|| "slurmd needs root (a single-node test cluster runs as root)".to_owned())
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap()
        .trim()
        .to_owned()
}

/// A single-node Slurm cluster of this test; dropping it cancels every job, waits for them to
/// go, then stops slurmd, slurmctld and munged by PID.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    // Dropped in this order after `drop` below cancelled the jobs.
    slurmd: Option<Proc>,
    slurmctld: Option<Proc>,
    munged: Option<Proc>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        for sub in ["munge", "state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        use std::os::unix::fs::PermissionsExt;
        // munged refuses a socket directory others cannot enter and a key others can read.
        for d in [dir.to_path_buf(), dir.join("munge")] {
            std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let key = dir.join("munge/munge.key");
        let mut bytes = vec![0u8; 1024];
        use std::io::Read as _;
        std::fs::File::open("/dev/urandom")
            .unwrap()
            .read_exact(&mut bytes)
            .unwrap();
        std::fs::write(&key, &bytes).unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o400)).unwrap();
        let socket = dir.join("munge/munge.socket");
        let p = |s: &str| dir.join(s).display().to_string();
        let munged = Proc::spawn(
            Command::new(DAEMONS[0])
                .arg("--foreground")
                .arg(format!("--key-file={}", key.display()))
                .arg(format!("--socket={}", socket.display()))
                .arg(format!("--pid-file={}", p("munge/munged.pid")))
                .arg(format!("--log-file={}", p("log/munged.log")))
                .arg(format!("--seed-file={}", p("munge/munged.seed")))
                .stdout(Stdio::null())
                .stderr(Stdio::null()),
            "munged",
        );
        // The daemons talk over loopback whatever the host name resolves to.
        let host = hostname();
        let conf = dir.join("slurm.conf");
        let text = format!(
            "ClusterName=tethertest\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
             AuthType=auth/munge\nAuthInfo=socket={sock}\nCredType=cred/munge\n\
             SlurmctldPort={ctld}\nSlurmdPort={d}\n\
             StateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={ctldpid}\nSlurmdPidFile={dpid}\n\
             SlurmctldLogFile={ctldlog}\nSlurmdLogFile={dlog}\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nReturnToService=2\n\
             MpiDefault=none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=1000 State=UNKNOWN\n\
             PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            sock = socket.display(),
            // As many as the machine has: more than it has would drain the node.
            cpus = std::thread::available_parallelism().map_or(1, |n| n.get()),
            ctld = free_port(),
            d = free_port(),
            state = p("state"),
            spool = p("spool"),
            ctldpid = p("slurmctld.pid"),
            dpid = p("slurmd.pid"),
            ctldlog = p("log/slurmctld.log"),
            dlog = p("log/slurmd.log"),
        );
        std::fs::write(&conf, text).unwrap();
        let mut c = Cluster {
            dir: dir.to_path_buf(),
            conf,
            slurmd: None,
            slurmctld: None,
            munged: Some(munged),
        };
        c.wait_for("munged's socket", || socket.exists());
        let daemon = |bin: &str, name: &str, conf: &Path| {
            Proc::spawn(
                Command::new(bin)
                    .arg("-D")
                    .arg("-f")
                    .arg(conf)
                    .env("SLURM_CONF", conf)
                    .stdout(Stdio::null())
                    .stderr(Stdio::null()),
                name,
            )
        };
        c.slurmctld = Some(daemon(DAEMONS[1], "slurmctld", &c.conf));
        c.slurmd = Some(daemon(DAEMONS[2], "slurmd", &c.conf));
        c.wait_for("the node to be idle", || {
            let o = c.cmd("scontrol", &["show", "node"]);
            String::from_utf8_lossy(&o.stdout).contains("State=IDLE")
        });
        c
    }

    fn wait_for(&self, what: &str, mut ready: impl FnMut() -> bool) {
        let deadline = Instant::now() + Duration::from_secs(60);
        while !ready() {
            assert!(
                Instant::now() < deadline,
                "Slurm test cluster: no {what} after 60 s; logs in {}",
                self.dir.join("log").display()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A Slurm client command against this cluster.
    fn cmd(&self, bin: &str, args: &[&str]) -> Output {
        Command::new(bin)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap_or_else(|e| panic!("{bin}: {e}"))
    }

    /// Waits (polling squeue) until no job is pending or running.
    fn wait_idle(&self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let q = self.cmd("squeue", &["-h", "-o", "%i %T %r"]);
            assert!(q.status.success(), "{}", String::from_utf8_lossy(&q.stderr));
            let text = String::from_utf8_lossy(&q.stdout).trim().to_owned();
            if text.is_empty() {
                return;
            }
            assert!(Instant::now() < deadline, "jobs still queued: {text}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// The state of job `id` (COMPLETED, FAILED, CANCELLED, ...) and its reason.
    fn job_state(&self, id: &str) -> (String, String) {
        let o = self.cmd("scontrol", &["show", "job", "-o", id]);
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let field = |k: &str| {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(k))
                .unwrap_or_else(|| panic!("job {id}: no {k} in {text}"))
                .to_owned()
        };
        (field("JobState="), field("Reason="))
    }

    /// Every task's state of array job `id`, by task id.
    fn array_states(&self, id: &str) -> Vec<(u32, String)> {
        let o = self.cmd("scontrol", &["show", "job", "-o", id]);
        let mut v: Vec<(u32, String)> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| {
                let get = |k: &str| {
                    l.split_whitespace()
                        .find_map(|w| w.strip_prefix(k))
                        .unwrap_or_default()
                        .to_owned()
                };
                (get("ArrayTaskId=").parse().unwrap_or(0), get("JobState="))
            })
            .collect();
        v.sort();
        v
    }

    /// `scripts/slurm/submit.sh KIND N PARTS OUT args…` with `tether_bin` as the binary.
    fn submit(&self, tether_bin: &Path, what: &[&str], args: &[&str]) -> Value {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm/submit.sh");
        let o = Command::new(script)
            .args(what)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .env("TETHER", tether_bin)
            .current_dir(&self.dir)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "submit.sh: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        serde_json::from_slice(&o.stdout).unwrap()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.slurmctld.is_some() {
            // Cancel what is left (a failed assertion mid-run), give the steps a moment to go.
            self.cmd("scancel", &["--full", "--user=root"]);
            let deadline = Instant::now() + Duration::from_secs(10);
            while Instant::now() < deadline {
                let q = self.cmd("squeue", &["-h"]);
                if q.stdout.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        self.slurmd.take();
        self.slurmctld.take();
        self.munged.take();
    }
}

fn id(v: &Value, k: &str) -> String {
    v[k].as_u64()
        .unwrap_or_else(|| panic!("no {k} in {v}"))
        .to_string()
}

const MC: [&str; 8] = [
    "--scenario",
    "both",
    "--trials",
    "40",
    "--seconds",
    "20",
    "--seed",
    "3",
];

#[test]
fn a_four_shard_montecarlo_array_on_real_slurm_merges_bit_for_bit_and_a_failed_shard_is_named() {
    if let Some(why) = slurm_missing() {
        return skip_unless_ci(&why);
    }
    let dir = temp_dir("slurm");
    let cluster = Cluster::start(&dir);
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_tether"));

    // The whole run, here, unsharded.
    let whole = tether(
        &["experiment", "montecarlo"]
            .iter()
            .copied()
            .chain(MC)
            .chain(["--json"])
            .collect::<Vec<_>>(),
    );
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    let whole: Value = serde_json::from_slice(&whole.stdout).unwrap();

    // 1. Four shards as a job array, the merge after it (afterok).
    let out = dir.join("mc.json");
    let t0 = Instant::now();
    let jobs = cluster.submit(
        &bin,
        &[
            "montecarlo",
            "4",
            dir.join("parts").to_str().unwrap(),
            out.to_str().unwrap(),
        ],
        &MC,
    );
    cluster.wait_idle(Duration::from_secs(300));
    let wall_s = t0.elapsed().as_secs_f64();
    eprintln!("4-shard array + merge on Slurm: {wall_s:.1} s wall");
    let tasks = cluster.array_states(&id(&jobs, "array"));
    assert_eq!(
        tasks,
        (1..=4)
            .map(|k| (k, "COMPLETED".to_owned()))
            .collect::<Vec<_>>()
    );
    assert_eq!(cluster.job_state(&id(&jobs, "merge")).0, "COMPLETED");
    // The failure report never ran: its afternotok could not be satisfied.
    assert_eq!(
        cluster.job_state(&id(&jobs, "report")),
        (
            "CANCELLED".to_owned(),
            "DependencyNeverSatisfied".to_owned()
        )
    );
    let merged: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(merged["shards"], 4);
    assert_eq!(merged["trials"], 40);
    // Bit for bit: the printed statistics (shortest round-trip f64) are the same text.
    assert_eq!(
        serde_json::to_string(&merged["dofs"]).unwrap(),
        serde_json::to_string(&whole["dofs"]).unwrap()
    );

    // 2. Shard 3 of a second run gets a bad vehicle file: its task fails, the merge never runs,
    //    the report names the missing shard.
    let bad = dir.join("bad-vehicle.toml");
    std::fs::write(&bad, "this is not a vehicle\n").unwrap();
    let wrapper = dir.join("tether-shard3-bad.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/bash\nif [ \"${{SLURM_ARRAY_TASK_ID:-}}\" = 3 ] && [ \"$1\" = experiment ]; then\n  exec {bin} \"$@\" --vehicle {bad}\nfi\nexec {bin} \"$@\"\n",
            bin = bin.display(),
            bad = bad.display()
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    let parts2 = dir.join("parts2");
    let out2 = dir.join("mc2.json");
    let jobs = cluster.submit(
        &wrapper,
        &[
            "montecarlo",
            "4",
            parts2.to_str().unwrap(),
            out2.to_str().unwrap(),
        ],
        &MC,
    );
    cluster.wait_idle(Duration::from_secs(300));
    let tasks = cluster.array_states(&id(&jobs, "array"));
    let failed: Vec<u32> = tasks
        .iter()
        .filter(|(_, s)| s != "COMPLETED")
        .map(|(k, _)| *k)
        .collect();
    assert_eq!(failed, vec![3], "{tasks:?}");
    assert_eq!(
        cluster.job_state(&id(&jobs, "merge")),
        (
            "CANCELLED".to_owned(),
            "DependencyNeverSatisfied".to_owned()
        )
    );
    assert_eq!(cluster.job_state(&id(&jobs, "report")).0, "FAILED");
    assert!(!out2.exists(), "a merge was written from 3 of 4 parts");
    let logs = parts2.join("logs");
    let log = |prefix: &str| {
        let f = std::fs::read_dir(&logs)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.file_name().unwrap().to_str().unwrap().starts_with(prefix))
            .unwrap_or_else(|| panic!("no {prefix}* log in {}", logs.display()));
        std::fs::read_to_string(f).unwrap()
    };
    let report = log("tether-missing-");
    assert!(
        report.contains("shard 3/4 missing") && report.contains("part-3.json"),
        "{report}"
    );
    assert!(
        report.contains("refusing to merge 3 of 4 parts"),
        "{report}"
    );
    let task3 = log(&format!("tether-mc-{}_3", id(&jobs, "array")));
    assert!(task3.contains("bad-vehicle.toml"), "{task3}");
    drop(cluster);
    std::fs::remove_dir_all(&dir).unwrap();
}
