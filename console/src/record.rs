//! Recording options shared by every command that runs the vehicle (`--rerun`, `--rrd`), the
//! conversion of a closed-loop tick into a [`Frame`], and Ctrl-C handling.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Args, ValueEnum};
use tether_autopilot::experiments::TickView;
use tether_plant::{Params, ThrustCurve};
use tether_recordings::recorder::{SeriesMode, parse_rerun_arg};
use tether_recordings::{Frame, NavFrame, Recorder, SinkSpec};
use tether_transport::{CancelToken, StopReason};

/// Set by [`exit_at_first_signal`].
static EXIT_AT_FIRST_SIGNAL: AtomicBool = AtomicBool::new(false);

/// For a command with nothing to finish or save (a bench measuring in a tight loop): the first
/// SIGINT/SIGTERM/SIGHUP ends the process at once (exit 130) instead of asking the command to
/// stop at its next check.
pub fn exit_at_first_signal() {
    EXIT_AT_FIRST_SIGNAL.store(true, Ordering::Relaxed);
}

/// Installs the handler of SIGINT, SIGTERM and SIGHUP on the named thread `tether-signals`:
/// the first signal cancels `cancel` (SIGHUP with [`StopReason::HangUp`]) and the running loop
/// finishes cleanly (recording closed, vehicle disarmed); a second one exits at once (130).
pub fn install_signal_handler(cancel: &CancelToken) -> anyhow::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
        .context("installing the SIGINT/SIGTERM/SIGHUP handler")?;
    let token = cancel.clone();
    std::thread::Builder::new()
        .name("tether-signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                let reason = if sig == SIGHUP {
                    StopReason::HangUp
                } else {
                    StopReason::Signal
                };
                if token.cancel(reason) || EXIT_AT_FIRST_SIGNAL.load(Ordering::Relaxed) {
                    eprintln!("stopped by signal");
                    std::process::exit(130);
                }
            }
        })
        .context("starting the signal thread")?;
    Ok(())
}

/// The flow after logging during an observed run: stop (keeping the error) if logging failed,
/// stop when cancelled, else continue.
pub fn log_or_stop(
    res: Result<(), tether_recordings::RecordingError>,
    failure: &mut Option<tether_recordings::RecordingError>,
    cancel: &CancelToken,
) -> tether_autopilot::experiments::Flow {
    use tether_autopilot::experiments::Flow;
    if let Err(e) = res {
        *failure = Some(e);
        return Flow::Stop;
    }
    if cancel.is_cancelled() {
        Flow::Stop
    } else {
        Flow::Continue
    }
}

/// How time series go into a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeriesArg {
    /// One log call per series per tick.
    Rows,
    /// Batched columns (faster for headless runs; see docs/missions-and-review.md, "Rerun").
    Columns,
}

/// `--rerun` and `--rrd`.
#[derive(Debug, Clone, Args)]
pub struct RecordArgs {
    /// Live viewer: `spawn` (start `rerun` from PATH), `connect[=URL]` (default
    /// rerun+http://127.0.0.1:9876/proxy) or `web[:PORT]` (serve Rerun's web viewer on PORT,
    /// default 9090, and the stream on PORT+1: open the printed URL in a browser; loopback
    /// only unless `web=ADDR[:PORT]`, e.g. web=0.0.0.0:9090 for the boat's network; see
    /// docs/missions-and-review.md, "Watching from a browser"). Can be combined with --rrd.
    #[arg(long, value_name = "spawn|connect[=URL]|web[:PORT]", value_parser = parse_rerun_arg)]
    pub rerun: Option<SinkSpec>,
    /// Save the run to this .rrd file (complete even after Ctrl-C).
    #[arg(long, value_name = "PATH")]
    pub rrd: Option<PathBuf>,
    /// How time series are logged (default: rows with a live viewer, columns otherwise).
    #[arg(long, value_enum)]
    pub series: Option<SeriesArg>,
}

impl RecordArgs {
    /// True if any sink is asked for.
    pub fn enabled(&self) -> bool {
        self.rerun.is_some() || self.rrd.is_some()
    }

    /// Starts the recording, or `None` with no sink.
    pub fn start(&self, name: &str, vehicle: &Params) -> anyhow::Result<Option<Recorder>> {
        let mut sinks = Vec::new();
        if let Some(s) = &self.rerun {
            sinks.push(s.clone());
        }
        if let Some(p) = &self.rrd {
            sinks.push(SinkSpec::Rrd(p.clone()));
        }
        if sinks.is_empty() {
            return Ok(None);
        }
        let mode = match self.series {
            Some(SeriesArg::Rows) => SeriesMode::Rows,
            Some(SeriesArg::Columns) => SeriesMode::Columns,
            None if self.rerun.is_some() => SeriesMode::Rows,
            None => SeriesMode::Columns,
        };
        let rec = Recorder::start(&sinks, name, vehicle, mode).context("starting the recording")?;
        if let Some(u) = rec.web_urls() {
            eprintln!("{}", web_banner(u));
        }
        Ok(Some(rec))
    }
}

/// What `--rerun web` prints: the page to open, and the stream for a native viewer.
pub fn web_banner(u: &tether_recordings::WebUrls) -> String {
    format!(
        "web viewer on {}: open {}\n  (a native viewer: rerun {})",
        u.bound, u.viewer, u.grpc
    )
}

/// Closes `recorder` now, or — when it serves the web viewer — flushes it and hands it back to
/// be served until Ctrl-C after the command printed its results ([`linger_and_finish`]).
pub fn finish_unless_web(mut recorder: Recorder) -> anyhow::Result<Option<Recorder>> {
    if recorder.web_urls().is_some() {
        recorder.flush().context("flushing the recording")?;
        Ok(Some(recorder))
    } else {
        recorder.finish().context("closing the recording")?;
        Ok(None)
    }
}

/// Serves a finished run's web viewer until Ctrl-C (the whole run stays in the server's
/// history), then closes the recording. Nothing to wait for when the run was itself stopped.
pub fn linger_and_finish(serving: Option<Recorder>, cancel: &CancelToken) -> anyhow::Result<()> {
    let Some(r) = serving else { return Ok(()) };
    if let Some(u) = r.web_urls()
        && !cancel.is_cancelled()
    {
        serve_until_cancelled(
            &format!("finished; still serving the web viewer at {}", u.viewer),
            cancel,
        );
    }
    r.finish().context("closing the recording")
}

/// Says `what` ("… — Ctrl-C to stop") after what the command printed, then waits for the
/// first signal while the web viewer's own threads serve.
pub fn serve_until_cancelled(what: &str, cancel: &CancelToken) {
    use std::io::Write as _;
    // Only orders the results before the wait; a closed stdout is moot.
    std::io::stdout().flush().ok();
    eprintln!("{what} — Ctrl-C to stop");
    while !cancel.is_cancelled() {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// The frame of a closed-loop tick, with the clock shifted by `t_offset_s`.
pub fn frame_of(
    view: &TickView<'_>,
    curve: &ThrustCurve,
    t_offset_s: f64,
    tick_offset: u64,
) -> Frame {
    let eta = view.state.eta();
    let q = view.state.ned_from_body.coords;
    let a = view.allocation;
    let mut pwm = [0.0; 8];
    for (k, p) in pwm.iter_mut().enumerate() {
        *p = curve.pwm_us(a.u[k]);
    }
    let c = view.env.current_ned_m_s;
    Frame {
        tick: view.tick + tick_offset,
        t_s: view.t_s + t_offset_s,
        eta,
        nu: view.state.nu,
        quaternion_xyzw: [q[0], q[1], q[2], q[3]],
        goal: Some(view.reference.eta_d),
        tau_commanded: a.tau_commanded.into(),
        tau_achieved: a.tau_achieved.into(),
        thrust_n: a.forces_n.into(),
        pwm_us: pwm,
        saturated: a.saturated,
        saturated_mask: a.saturated_mask,
        current_ned_m_s: [c.x, c.y, c.z],
        link_rtt_s: None,
        link_lost: None,
        samples_dropped: None,
        integral_body: Some(view.internals.integral.into()),
        tau_feedforward: Some(view.internals.feedforward.into()),
        tau_feedback: Some(view.internals.feedback.into()),
        disturbance_body: view.disturbance.map(|d| d.wrench_body.into()),
        current_estimate_ned_m_s: view.disturbance.map(|d| {
            [
                d.current_ned_m_s.x,
                d.current_ned_m_s.y,
                d.current_ned_m_s.z,
            ]
        }),
        navigation: view.navigator.map(|nav| {
            nav_frame(
                nav.ekf(),
                view.state,
                nav.sample_ages(view.t_s),
                nav.delivered(),
            )
        }),
        tether: view.tether.map(|t| t.snapshot(view.env)),
        pilot: None,
        battery: view
            .actuators
            .and_then(|(a, p)| tether_recordings::BatteryFrame::of_actuators(a, p)),
    }
}

/// The filter's estimate, 1σ and NEES against the true `state`, its NIS, the instruments'
/// sample ages and the readings `delivered` at this tick.
pub fn nav_frame(
    ekf: &tether_autopilot::navigation::Ekf,
    state: &tether_plant::State,
    age_s: tether_plant::sensors::PerSensor<Option<f64>>,
    delivered: &tether_plant::sensors::PerSensor<Option<tether_plant::sensors::Sample>>,
) -> NavFrame {
    use tether_autopilot::navigation::ekf::{I_ATTITUDE, I_POSITION};
    use tether_plant::sensors::Reading;
    let eta = ekf.eta();
    let c = ekf.current_ned_m_s();
    let nees = ekf.nees(state);
    let mut sigma = [0.0; 6];
    for (i, s) in sigma.iter_mut().enumerate() {
        *s = if i < 3 {
            ekf.sigma(I_POSITION + i)
        } else {
            ekf.sigma(I_ATTITUDE + i - 3)
        };
    }
    let mut f = NavFrame {
        eta_hat: eta.into(),
        sigma,
        current_ned_m_s: [c.x, c.y, c.z],
        nees: [nees.position, nees.attitude, nees.velocity],
        age_s,
        nis: std::array::from_fn(|i| {
            let x = ekf.stats()[i].mean_nis();
            if x.is_finite() { x } else { 0.0 }
        }),
        ..NavFrame::default()
    };
    for s in delivered.iter().filter_map(|(_, s)| s.as_ref()) {
        match s.reading {
            Reading::Depth { depth_m } => f.depth_m = Some(depth_m),
            Reading::Compass { heading_rad } => f.heading_rad = Some(heading_rad),
            Reading::Dvl {
                velocity_body_m_s: v,
                ..
            } => f.dvl_body_m_s = Some([v.x, v.y, v.z]),
            Reading::Usbl {
                position_ned_m: p, ..
            } => f.usbl_ned_m = Some([p.x, p.y, p.z]),
            Reading::Imu { .. } => {}
        }
    }
    f
}
