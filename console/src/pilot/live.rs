//! The live console's threads (DESIGN.md "Threads"): `tether-gamepad` (gilrs) and the UI (main
//! thread) and `tether-script` (an `--input` replay) send stamped input on one bounded channel
//! to `tether-tick`, which owns the link and the core and ticks at a fixed rate; the logger
//! (`tether-logger`) and the UI get frames, events and snapshots without ever blocking it.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use crossbeam_channel::{Receiver, Sender, bounded, select};
use tether_plant::Eta;
use tether_recordings::{Logger, LoggerStats};
use tether_transport::{CancelToken, Command, Link};

use super::core::{CoreStats, PilotCore, Snapshot};
use super::gamepad::{self, Stamped};
use super::script::{ScriptWriter, TimedEvent};
use super::tui;

/// Percentiles of a sample, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Percentiles {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// Of `samples` (µs).
    pub fn of(mut samples: Vec<f64>) -> Percentiles {
        if samples.is_empty() {
            return Percentiles::default();
        }
        samples.sort_by(f64::total_cmp);
        let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
        Percentiles {
            n: samples.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        }
    }
}

/// How the live session runs.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Control period.
    pub period: Duration,
    /// Events to replay at their times (`--input`).
    pub script: Vec<TimedEvent>,
    /// Save the pilot's input here (`--record-input`).
    pub record_input: Option<PathBuf>,
    /// End after this long (s); without it, a headless session ends 2 s after its script.
    pub duration_s: Option<f64>,
    /// Read gamepads with gilrs.
    pub gamepad: bool,
    /// Run the terminal UI on this thread.
    pub tui: Option<tui::UiInfo>,
    /// Stop request (signals).
    pub cancel: CancelToken,
}

/// What a live session measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LiveReport {
    /// Core counters.
    pub stats: CoreStats,
    /// Input event read → thruster command sent, inside the console.
    pub input_to_command: Percentiles,
    /// Lateness of each tick behind its fixed-rate deadline (start + k·period).
    pub tick_jitter: Percentiles,
    /// Deadlines skipped because a tick was more than a period late.
    pub missed_ticks: u64,
    /// Mode at the end.
    pub final_mode: String,
    /// Pose at the end.
    pub final_eta: Eta,
    /// Input events written by `--record-input`.
    pub input_recorded: u64,
    /// What the logger did.
    #[serde(skip)]
    pub logger: Option<LoggerStats>,
    /// Wall-clock seconds.
    pub wall_s: f64,
}

struct TickOut {
    missed: u64,
    core: PilotCore,
    latencies_us: Vec<f64>,
    jitter_us: Vec<f64>,
}

/// The core's new events (and, with `frame`, its frame) to the logger; without a logger the
/// events are dropped (nothing else reads them) and no frame is built.
fn forward(core: &mut PilotCore, logger: Option<&Logger>, frame: bool) {
    let events = core.drain_events();
    if let Some(l) = logger {
        for e in events {
            l.event(e);
        }
        if frame && let Some(f) = core.frame() {
            l.frame(f);
        }
    }
}

/// What `tether-tick` owns and talks to.
struct TickCtx {
    link: Box<dyn Link>,
    core: PilotCore,
    input: Receiver<Stamped>,
    stop: Receiver<()>,
    period: Duration,
    start: Instant,
    logger: Option<Arc<Logger>>,
    record: Option<Sender<TimedEvent>>,
    snapshot: Arc<Mutex<Option<Snapshot>>>,
}

fn tick_thread(ctx: TickCtx) -> anyhow::Result<TickOut> {
    let TickCtx {
        mut link,
        mut core,
        input,
        stop,
        period,
        start,
        logger,
        record,
        snapshot,
    } = ctx;
    let mut latencies_us = Vec::with_capacity(4096);
    let mut jitter_us = Vec::with_capacity(1 << 16);
    let mut n: u64 = 0;
    let mut missed: u64 = 0;
    let mut input_log_dropped: u64 = 0;
    let secs = |at: Instant| at.saturating_duration_since(start).as_secs_f64();
    // Fixed-rate schedule: tick k is due at tick0 + k·period (no drift from wake-up latency).
    let tick0 = Instant::now();
    let mut k: u32 = 1;
    loop {
        let deadline = tick0 + period * k;
        let wait = deadline.saturating_duration_since(Instant::now());
        select! {
            recv(input) -> msg => {
                if let Ok(st) = msg {
                    let t_s = secs(st.at);
                    if let Some(r) = &record
                        && r.try_send(TimedEvent { t_s, event: st.event.clone() }).is_err()
                    {
                        input_log_dropped += 1;
                    }
                    if core.on_input(&st.event, secs(Instant::now()))
                        && let Some(c) = core.fast_command()
                    {
                        link.send(&c).context("sending a command")?;
                        if latencies_us.len() < 1_000_000 {
                            latencies_us.push(st.at.elapsed().as_secs_f64() * 1e6);
                        }
                    }
                }
            }
            recv(stop) -> _ => break,
            default(wait) => {}
        }
        let at = Instant::now();
        if at < deadline {
            continue;
        }
        let late = at.saturating_duration_since(deadline);
        if jitter_us.len() < 10_000_000 {
            jitter_us.push(late.as_secs_f64() * 1e6);
        }
        let behind = (late.as_secs_f64() / period.as_secs_f64()).floor() as u32;
        missed += u64::from(behind);
        k += 1 + behind;
        let now = secs(Instant::now());
        if let Some(t) = link.recv(Duration::ZERO).context("receiving telemetry")? {
            core.on_telemetry(t, now);
        }
        if let Some(c) = core.tick(now) {
            link.send(&c).context("sending a command")?;
        }
        forward(&mut core, logger.as_deref(), true);
        n += 1;
        if n.is_multiple_of(5)
            && let Ok(mut g) = snapshot.try_lock()
        {
            *g = Some(core.snapshot());
        }
    }
    // Leave the vehicle disarmed.
    let disarm = link.send(&Command::NEUTRAL);
    forward(&mut core, logger.as_deref(), false);
    disarm.context("sending the final disarm")?;
    if input_log_dropped > 0 {
        eprintln!(
            "--record-input: {input_log_dropped} input events dropped (the writer fell behind)"
        );
    }
    Ok(TickOut {
        missed,
        core,
        latencies_us,
        jitter_us,
    })
}

/// Runs a live session until the UI quits, `--duration` passes, the script ends (headless) or
/// SIGINT/SIGTERM arrives.
pub fn run(
    link: Box<dyn Link>,
    core: PilotCore,
    logger: Option<Logger>,
    cfg: LiveConfig,
) -> anyhow::Result<LiveReport> {
    let start = Instant::now();
    let (input_tx, input_rx) = bounded::<Stamped>(1024);
    let (stop_tx, stop_rx) = bounded::<()>(1);
    let snapshot = Arc::new(Mutex::new(None));
    let logger = logger.map(Arc::new);
    let stop_flag = Arc::new(AtomicBool::new(false));

    let (rec_tx, rec_thread) = match &cfg.record_input {
        Some(path) => {
            let mut w = ScriptWriter::create(path)?;
            let (tx, rx) = bounded::<TimedEvent>(65_536);
            let h = std::thread::Builder::new()
                .name("tether-input-log".into())
                .spawn(move || -> anyhow::Result<u64> {
                    for ev in rx {
                        w.write(&ev)?;
                    }
                    w.finish()
                })?;
            (Some(tx), Some(h))
        }
        None => (None, None),
    };

    let tick = {
        let (snapshot, logger, period) = (snapshot.clone(), logger.clone(), cfg.period);
        std::thread::Builder::new()
            .name("tether-tick".into())
            .spawn(move || {
                tick_thread(TickCtx {
                    link,
                    core,
                    input: input_rx,
                    stop: stop_rx,
                    period,
                    start,
                    logger,
                    record: rec_tx,
                    snapshot,
                })
            })?
    };

    let pad = if cfg.gamepad {
        let (h, status) = gamepad::spawn(input_tx.clone(), stop_flag.clone())?;
        Some((h, status))
    } else {
        None
    };

    let script_done = Arc::new(AtomicBool::new(cfg.script.is_empty()));
    let script_end_s = cfg.script.last().map_or(0.0, |e| e.t_s);
    let script = if cfg.script.is_empty() {
        None
    } else {
        let (tx, events, done, stop) = (
            input_tx.clone(),
            cfg.script.clone(),
            script_done.clone(),
            stop_flag.clone(),
        );
        Some(
            std::thread::Builder::new()
                .name("tether-script".into())
                .spawn(move || {
                    for ev in events {
                        let due = start + Duration::from_secs_f64(ev.t_s);
                        while Instant::now() < due {
                            if stop.load(Ordering::Relaxed) {
                                return;
                            }
                            std::thread::sleep(
                                (due - Instant::now()).min(Duration::from_millis(20)),
                            );
                        }
                        let st = Stamped {
                            at: Instant::now(),
                            event: ev.event,
                        };
                        if tx.send(st).is_err() {
                            return;
                        }
                    }
                    done.store(true, Ordering::Relaxed);
                })?,
        )
    };

    let duration = cfg.duration_s;
    let headless_end = script_end_s + 2.0;
    let has_script = !cfg.script.is_empty();
    let should_stop = || {
        let t = start.elapsed().as_secs_f64();
        cfg.cancel.is_cancelled() || tick.is_finished() || duration.is_some_and(|d| t >= d)
    };
    let ui_result = match cfg.tui {
        Some(info) => {
            let status = pad.as_ref().map(|(_, s)| s.clone());
            tui::run(
                snapshot.clone(),
                input_tx.clone(),
                info,
                status,
                &should_stop,
            )
        }
        None => {
            while !should_stop() {
                let t = start.elapsed().as_secs_f64();
                if duration.is_none()
                    && (!has_script || (script_done.load(Ordering::Relaxed) && t >= headless_end))
                {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            Ok(())
        }
    };

    stop_flag.store(true, Ordering::Relaxed);
    // A full slot means a stop is already pending; a closed one that the tick thread ended.
    stop_tx.try_send(()).ok();
    let out = tick
        .join()
        .map_err(|_| anyhow::anyhow!("the tick thread panicked"))?;
    drop(input_tx);
    if let Some((h, _)) = pad
        && h.join().is_err()
    {
        eprintln!("tether-gamepad: the gamepad thread panicked");
    }
    if let Some(h) = script
        && h.join().is_err()
    {
        eprintln!("tether-script: the script thread panicked");
    }
    let out = out?;
    ui_result?;
    let input_recorded = match rec_thread {
        Some(h) => h
            .join()
            .map_err(|_| anyhow::anyhow!("the input recorder panicked"))??,
        None => 0,
    };
    let logger = match logger {
        Some(l) => Some(
            Arc::try_unwrap(l)
                .map_err(|_| anyhow::anyhow!("logger still shared at shutdown"))?
                .shutdown()
                .context("finishing the recording")?,
        ),
        None => None,
    };
    let snap = out.core.snapshot();
    Ok(LiveReport {
        stats: out.core.stats(),
        input_to_command: Percentiles::of(out.latencies_us),
        tick_jitter: Percentiles::of(out.jitter_us),
        missed_ticks: out.missed,
        final_mode: snap.mode,
        final_eta: snap.eta,
        input_recorded,
        logger,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
