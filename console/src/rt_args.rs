//! `--rt-priority N|off`: real-time scheduling of a live command's own loop threads (the pilot's
//! control tick, the simulated vehicle's plant thread), probed once at start.

use clap::Args;
use tether_transport::realtime::{self, RtPriority};

/// `--rt-priority`.
#[derive(Debug, Clone, Args)]
pub struct RtArgs {
    /// SCHED_FIFO priority (1–99) of the live loop's own threads — the control tick, the
    /// simulated vehicle's plant thread — or `off`. Where the OS does not permit it (no
    /// CAP_SYS_NICE and `ulimit -r` below it) the command says so once and runs at normal
    /// priority. Memory is locked (mlockall) when real-time scheduling is granted. Logging, the
    /// UI, the viewer sinks and the gamepad always run at normal priority.
    #[arg(long, value_name = "N|off", default_value_t = RtPriority::DEFAULT)]
    pub rt_priority: RtPriority,
}

/// What the live loops get.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtGranted {
    /// The priority to apply (Off when refused or not asked).
    pub priority: RtPriority,
    /// Why not what was asked (printed once already).
    pub warning: Option<String>,
}

impl RtGranted {
    /// Normal priority, nothing to say (a lock-step run, or `--rt-priority off`).
    pub const OFF: RtGranted = RtGranted {
        priority: RtPriority::Off,
        warning: None,
    };
}

impl RtArgs {
    /// Probes the request; on a refusal prints the one warning and gives `Off`; when granted
    /// locks memory (a refusal of that is a warning too, the priority stays). Decided once per
    /// process: later calls (the next mission of `run --all`) return the same answer silently.
    pub fn resolve(&self) -> RtGranted {
        static DECIDED: std::sync::OnceLock<RtGranted> = std::sync::OnceLock::new();
        DECIDED.get_or_init(|| self.decide()).clone()
    }

    fn decide(&self) -> RtGranted {
        match realtime::probe(self.rt_priority) {
            Ok(RtPriority::Off) => RtGranted::OFF,
            Ok(p) => {
                let warning = realtime::lock_memory().err().map(|e| {
                    let w = format!("--rt-priority {p}: {e}; memory not locked");
                    eprintln!("warning: {w}");
                    w
                });
                RtGranted {
                    priority: p,
                    warning,
                }
            }
            Err(e) => {
                let w = format!(
                    "--rt-priority {}: {e}; running at normal priority (--rt-priority off silences this)",
                    self.rt_priority
                );
                eprintln!("warning: {w}");
                RtGranted {
                    priority: RtPriority::Off,
                    warning: Some(w),
                }
            }
        }
    }
}
