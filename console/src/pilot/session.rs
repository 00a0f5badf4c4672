//! Building a pilot session (autopilot + input + core) and running it in lock-step on
//! simulated time: what `tether pilot --input FILE --headless` does and what the tests check.

use nalgebra::Vector6;
use tether_autopilot::ControllerSpec;
use tether_autopilot::LoopConfig;
use tether_autopilot::controller::{ControllerKind, PidGains};
use tether_autopilot::modes::Mode;
use tether_autopilot::navigation::{NavigationSpec, TopsideNavigator};
use tether_autopilot::pilot::Autopilot;
use tether_plant::{Params, Vector8};
use tether_recordings::{Event, Level, Recorder};
use tether_transport::{CancelToken, Capabilities, Command, Link, SensorSetup};

use super::core::{CoreConfig, PilotCore};
use super::input::{InputState, Mapping};
use super::script::TimedEvent;

/// `spec` active and a second controller to switch to, sharing derivative form, λ and model of
/// `spec`: the other thesis controller, or for a robust controller the model-based PID.
pub fn controller_set(spec: &ControllerSpec) -> Vec<ControllerSpec> {
    let mut other = spec.clone();
    other.kind = match spec.kind {
        ControllerKind::ModelBased => ControllerKind::Linear,
        _ => ControllerKind::ModelBased,
    };
    other.gains = match other.kind {
        ControllerKind::Linear => PidGains::THESIS_LINEAR,
        _ => PidGains::THESIS_MODEL_BASED,
    };
    other.anti_windup = ControllerSpec::thesis(other.kind).anti_windup;
    vec![spec.clone(), other]
}

/// A core for `model` (the topside's vehicle model: T, T⁺, thrust curve), for a link called
/// `link_name` that can do `caps`.
pub fn build_core(
    model: &Params,
    spec: &ControllerSpec,
    cfg: &LoopConfig,
    mapping: Mapping,
    link_name: String,
    caps: Capabilities,
) -> anyhow::Result<PilotCore> {
    let ap = Autopilot::new(model, &controller_set(spec), cfg.allocation)?;
    let core_cfg = CoreConfig {
        controller_dt_s: cfg.controller_dt_s(),
        ..CoreConfig::default()
    };
    Ok(PilotCore::new(
        ap,
        InputState::new(mapping),
        core_cfg,
        *model.thrust_curve(),
        link_name,
        caps,
    ))
}

/// The instruments a simulator link must carry for `nav` (None: it flies on the truth).
pub fn sensors_for(nav: &NavigationSpec) -> Option<SensorSetup> {
    nav.is_ekf().then(|| SensorSetup {
        suite: nav.suite.clone(),
        seed: nav.seed,
        seabed_depth_m: nav.seabed_depth_m,
        queue: tether_transport::SAMPLE_QUEUE,
    })
}

/// Makes `core` fly on the topside EKF when `nav` asks for it: the link (`link_name`, able to
/// do `caps`) must deliver sensor samples. `launch_eta` is the start pose the topside is told
/// (used only without a USBL fix).
pub fn attach_navigation(
    core: &mut PilotCore,
    nav: &NavigationSpec,
    model: &Params,
    launch_eta: &Vector6<f64>,
    link_name: &str,
    caps: Capabilities,
) -> anyhow::Result<()> {
    if !nav.is_ekf() {
        return Ok(());
    }
    anyhow::ensure!(
        caps.sensors,
        "--navigation ekf: {link_name} delivers no sensor samples (over MAVLink the vehicle flies \
         on its own estimate: use --navigation truth; a Zenoh vehicle needs `tether sim --zenoh \
         --sensors SUITE`)"
    );
    let launch = nalgebra::Vector3::new(launch_eta[0], launch_eta[1], launch_eta[2]);
    core.fly_on_estimates(TopsideNavigator::new(nav, model.clone(), launch));
    Ok(())
}

/// One tick of a lock-step run, for observers and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Time of the tick (the telemetry it used), s.
    pub t_s: f64,
    /// Mode after the tick.
    pub mode: Mode,
    /// The command sent (None: link lost, nothing sent).
    pub command: Option<Command>,
    /// Commanded wrench.
    pub tau_commanded: Vector6<f64>,
    /// Pose measured.
    pub eta: Vector6<f64>,
    /// Velocity measured.
    pub nu: Vector6<f64>,
}

impl TickRecord {
    /// Thruster commands (zero when nothing was sent).
    pub fn u(&self) -> Vector8 {
        self.command
            .and_then(|c| c.thruster_commands().copied())
            .unwrap_or_else(Vector8::zeros)
    }
}

/// What a lock-step replay feeds the core: `script` at its times, until `duration_s` of
/// simulated time, a tick every `dt_s`.
#[derive(Debug, Clone, Copy)]
pub struct Replay<'a> {
    /// The input events, at their times.
    pub script: &'a [TimedEvent],
    /// Simulated seconds to run to (absolute: a core that ran continues).
    pub duration_s: f64,
    /// The controller period, s.
    pub dt_s: f64,
}

/// Runs `core` against a lock-step `link` until `duration_s` of simulated time, feeding
/// `script` at its times (an event at t_s is handled before the first tick at or after t_s).
/// A core that already ran continues from its telemetry's time (script times are absolute).
/// A cancelled `cancel` (SIGINT/SIGTERM/SIGHUP) ends the run at the next tick (the recording
/// is then closed by the caller). Events and frames go to `recorder` if given; `observe` sees
/// every tick. Returns all events.
pub fn run_lockstep(
    link: &mut dyn Link,
    core: &mut PilotCore,
    replay: Replay<'_>,
    mut recorder: Option<&mut Recorder>,
    cancel: &CancelToken,
    mut observe: impl FnMut(&TickRecord),
) -> anyhow::Result<Vec<Event>> {
    let Replay {
        script,
        duration_s,
        dt_s,
    } = replay;
    let mut events = Vec::new();
    if core.telemetry().is_none()
        && let Some(t) = link.recv(std::time::Duration::ZERO)?
    {
        // The vehicle's state at the start (a lock-step link's first telemetry).
        core.on_telemetry(t, t.t_s);
        core.receive_samples(link);
    }
    let mut now_s = core.telemetry().map_or(0.0, |t| t.t_s);
    let ticks = ((duration_s - now_s) / dt_s).round().max(0.0) as u64;
    let mut next = script.partition_point(|e| e.t_s < now_s - 1e-9);
    for k in 0..=ticks {
        while let Some(ev) = script.get(next) {
            if ev.t_s > now_s + 1e-9 {
                break;
            }
            if core.on_input(&ev.event, now_s)
                && let Some(c) = core.fast_command()
            {
                link.send(&c)?;
            }
            next += 1;
        }
        let command = core.tick(now_s);
        if let Some(c) = &command {
            link.send(c)?;
        }
        let t = core.telemetry().copied();
        let a = core.autopilot().last_allocation();
        observe(&TickRecord {
            t_s: now_s,
            mode: core.autopilot().mode(),
            command,
            tau_commanded: a.tau_commanded,
            eta: t.map_or(Vector6::zeros(), |t| t.eta),
            nu: t.map_or(Vector6::zeros(), |t| t.nu),
        });
        log_tick(core, recorder.as_deref_mut(), &mut events)?;
        if let Some(why) = cancel.reason() {
            stopped_event(core, why, now_s, recorder.as_deref_mut(), &mut events)?;
            break;
        }
        if k == ticks {
            break;
        }
        match link.recv(std::time::Duration::ZERO) {
            Ok(Some(t)) => {
                now_s = t.t_s;
                core.on_telemetry(t, now_s);
            }
            Ok(None) => now_s += dt_s,
            Err(e) => return Err(e.into()),
        }
        core.receive_samples(link);
    }
    Ok(events)
}

/// After a lock-step tick: the core's frame and new events to `recorder` (if any), the events
/// kept in `events`.
pub fn log_tick(
    core: &mut PilotCore,
    recorder: Option<&mut Recorder>,
    events: &mut Vec<Event>,
) -> anyhow::Result<()> {
    let new_events = core.drain_events();
    if let Some(r) = recorder {
        if let Some(f) = core.frame() {
            r.log_frame(&f)?;
        }
        for e in &new_events {
            r.log_event(e)?;
        }
    }
    events.extend(new_events);
    Ok(())
}

/// The event that says why a run stopped early (SIGINT, SIGTERM, SIGHUP), into the run's
/// events and the recording; the vehicle is left disarmed by the caller's link drop.
pub(crate) fn stopped_event(
    core: &mut PilotCore,
    why: tether_transport::StopReason,
    now_s: f64,
    recorder: Option<&mut Recorder>,
    events: &mut Vec<Event>,
) -> anyhow::Result<()> {
    core.note(
        Level::Warn,
        format!("{}: run stopped early, recording closed", why.describe()),
        now_s,
    );
    let new_events = core.drain_events();
    if let Some(r) = recorder {
        for e in &new_events {
            r.log_event(e)?;
        }
    }
    events.extend(new_events);
    Ok(())
}

/// An event in a JSON report: time, level, words and its fields (`kind`, `mode_from`, …).
pub fn event_json(e: &Event) -> serde_json::Value {
    let mut v = serde_json::json!({"t_s": e.t_s, "level": e.level.name(), "text": e.text});
    if let (Some(o), Ok(serde_json::Value::Object(f))) =
        (v.as_object_mut(), serde_json::to_value(e.kind.fields()))
    {
        o.extend(f);
    }
    v
}
