//! The console's core, single-threaded and clock-free: pilot input in, telemetry in, thruster
//! commands, events, recording frames and a UI snapshot out. The live console runs it on the
//! `tether-tick` thread; replays and missions run it in lock-step on simulated time, so both
//! go through exactly the same decisions.

use std::collections::VecDeque;

use nalgebra::Vector6;
use tether_autopilot::modes::{Failsafe, Mode, ModeEvent};
use tether_autopilot::pilot::{Autopilot, Goal, Measurement};
use tether_autopilot::sticks::PilotStatus;
use tether_plant::ThrustCurve;
use tether_plant::kinematics::wrap_angle;
use tether_recordings::{Cause, Event, EventKind, FailsafeKind, Level};
use tether_transport::{Capabilities, Command, LinkHealth, LinkNotice, Telemetry, VehicleMode};

use super::input::{Action, InputEvent, InputOutcome, InputState};
pub use super::view::{CoreStats, NavView, Snapshot};

mod battery;
mod camera;
mod drops;
mod modes;
mod nav;
mod output;

pub use battery::{BatteryAction, BatteryFailsafe};
pub use camera::CameraSetting;

/// Core settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreConfig {
    /// Controller period, s.
    pub controller_dt_s: f64,
    /// No telemetry for this long → LINK LOST, s.
    pub link_timeout_s: f64,
    /// Speed of waypoint goals, m/s.
    pub path_speed_m_s: f64,
    /// The battery failsafe.
    pub battery: BatteryFailsafe,
}

impl Default for CoreConfig {
    fn default() -> Self {
        CoreConfig {
            controller_dt_s: 0.01,
            link_timeout_s: 0.5,
            path_speed_m_s: 0.25,
            battery: BatteryFailsafe::default(),
        }
    }
}

/// The core.
#[derive(Debug)]
pub struct PilotCore {
    autopilot: Autopilot,
    input: InputState,
    cfg: CoreConfig,
    curve: ThrustCurve,
    link_name: String,
    caps: Capabilities,
    link_health: Option<LinkHealth>,
    telemetry: Option<Telemetry>,
    last_telemetry_s: Option<f64>,
    started_s: Option<f64>,
    link_lost: bool,
    vehicle_timeout_seen: bool,
    now_s: f64,
    events: Vec<Event>,
    /// The simulated camera's mount and lights (ArduSub's camera buttons).
    camera: CameraSetting,
    recent: VecDeque<String>,
    /// Events added so far: a snapshot refreshed in place copies `recent` only when it moved.
    events_serial: u64,
    stats: CoreStats,
    pilot_override: Option<[f64; 6]>,
    /// The vehicle's arming state in the last telemetry (to follow changes made on the vehicle).
    vehicle_armed: Option<bool>,
    /// The pilot's holds at the last tick (for the events of a release, a stop, the surface).
    last_holds: Option<PilotStatus>,
    /// The mode the vehicle is asked to fly itself (see [`Command::vehicle_mode`]).
    vehicle_mode: Option<VehicleMode>,
    /// The topside navigation filter, when the console flies on estimates.
    nav: Option<Box<nav::ConsoleNav>>,
    /// The battery failsafe's state.
    battery: battery::BatteryWatch,
    /// The link's dropped sensor samples, for their warning.
    drops: drops::DropWatch,
}

const RECENT: usize = 8;

impl PilotCore {
    /// A core around `autopilot` (disarmed) with `input`, for a link called `link_name` whose
    /// vehicle can do `caps` (modes it cannot support are refused).
    pub fn new(
        autopilot: Autopilot,
        input: InputState,
        cfg: CoreConfig,
        curve: ThrustCurve,
        link_name: String,
        caps: Capabilities,
    ) -> PilotCore {
        let mut input = input;
        input.set_vehicle_buttons(caps.vehicle_buttons);
        let mut autopilot = autopilot;
        // A vehicle with its own modes (ArduSub over MAVLink) flies stabilise and depth hold.
        autopilot.set_vehicle_flies_holds(caps.vehicle_buttons);
        PilotCore {
            autopilot,
            input,
            cfg,
            curve,
            link_name,
            caps,
            link_health: None,
            telemetry: None,
            last_telemetry_s: None,
            started_s: None,
            link_lost: false,
            vehicle_timeout_seen: false,
            now_s: 0.0,
            events: Vec::new(),
            camera: CameraSetting {
                tilt_rad: -15f64.to_radians(),
                lights: 0.5,
            },
            recent: VecDeque::with_capacity(RECENT),
            events_serial: 0,
            stats: CoreStats::default(),
            pilot_override: None,
            vehicle_armed: None,
            last_holds: None,
            vehicle_mode: None,
            nav: None,
            battery: battery::BatteryWatch::default(),
            drops: drops::DropWatch::default(),
        }
    }

    /// The autopilot (mode, controller, last allocation).
    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    /// The autopilot, mutable (missions set the current estimate).
    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        &mut self.autopilot
    }

    /// The input state.
    pub fn input(&self) -> &InputState {
        &self.input
    }

    /// The newest telemetry.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    /// True while LINK LOST.
    pub fn link_lost(&self) -> bool {
        self.link_lost
    }

    /// Counters.
    pub fn stats(&self) -> CoreStats {
        let mut s = self.stats;
        s.stale_trips = self.input.stale_trips;
        s.rejected_inputs = self.input.rejected;
        s
    }

    /// Events since the last call (for the recording).
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The link's own measure of its health (remote links), for the UI and the recording.
    pub fn set_link_health(&mut self, h: Option<LinkHealth>) {
        if let Some(h) = &h {
            self.watch_drops(h);
        }
        self.link_health = h;
    }

    /// What the link says of the vehicle (refusals, mode changes), as warnings in the log, in
    /// the console's words ([`crate::flags::notice_words`]: the options that answer them).
    pub fn link_notices(&mut self, notices: Vec<LinkNotice>, now_s: f64) {
        for n in notices {
            let words = crate::flags::notice_words(&n);
            self.note(Level::Warn, format!("{}: {words}", self.link_name), now_s);
        }
    }

    /// Adds an event of the console's own (the session's end, a hang-up) at `now_s`.
    pub fn note(&mut self, level: Level, text: String, now_s: f64) {
        self.now_s = now_s;
        self.event(level, text);
    }

    /// A [`EventKind::Note`]: the words say it all.
    fn event(&mut self, level: Level, text: String) {
        self.event_of(level, EventKind::Note, text);
    }

    /// An event: what it is, and its words.
    fn event_of(&mut self, level: Level, kind: EventKind, text: String) {
        if self.recent.len() == RECENT {
            self.recent.pop_front();
        }
        self.recent
            .push_back(format!("{:7.2} {:<5} {text}", self.now_s, level.name()));
        self.events_serial += 1;
        self.events.push(Event {
            tick: self.stats.ticks,
            t_s: self.now_s,
            level,
            kind,
            text,
        });
    }

    fn measurement(&self) -> Option<Measurement> {
        if self.link_lost {
            return None;
        }
        self.nav_measurement()
    }

    fn telemetry_ok(&self) -> bool {
        match self.last_telemetry_s {
            Some(t) => !self.link_lost && self.now_s - t <= self.cfg.link_timeout_s,
            None => false,
        }
    }

    /// Replaces the pilot's wrench (gamepad + keys × gain) by `w` (normalised, −1..1 per DoF)
    /// until called with `None`: missions fly "manual" this way.
    pub fn set_pilot_override(&mut self, w: Option<[f64; 6]>) {
        self.pilot_override = w;
    }

    fn pilot_wrench(&self) -> Vector6<f64> {
        Vector6::from(self.pilot_override.unwrap_or_else(|| self.input.wrench()))
    }

    /// One input event at `now_s`. Returns true when the thruster command changed and should go
    /// out at once (the fast path: [`Self::fast_command`]).
    pub fn on_input(&mut self, ev: &InputEvent, now_s: f64) -> bool {
        self.now_s = now_s;
        self.stats.inputs += 1;
        match self.input.apply(ev, now_s) {
            InputOutcome::Sticks => true,
            InputOutcome::Action(a) => {
                self.act(a);
                true
            }
            InputOutcome::GamepadLost => {
                self.stats.failsafes += 1;
                // Station keeping needs the position: without it the pad's loss goes neutral.
                let telemetry_ok = self.telemetry_ok()
                    && self.caps.position
                    && self.nav_measurement().is_some()
                    && self.navigator().is_none_or(|n| n.status().position_ok);
                let before = self.autopilot.mode();
                self.mode_event(
                    ModeEvent::Failsafe(Failsafe::GamepadLost { telemetry_ok }),
                    Cause::Failsafe(FailsafeKind::GamepadLost),
                    ": gamepad lost",
                );
                if before == self.autopilot.mode() {
                    self.event_of(
                        Level::Error,
                        EventKind::Failsafe {
                            failsafe: FailsafeKind::GamepadLost,
                            change: None,
                        },
                        "gamepad lost: sticks neutral".into(),
                    );
                }
                true
            }
            InputOutcome::GamepadConnected(name) => {
                self.event(Level::Info, format!("gamepad connected: {name}"));
                false
            }
            InputOutcome::ToVehicle(button, _) => {
                // The vehicle's BTNn_FUNCTION decides (it may differ from this mapping's name).
                let n = button.sdl_index();
                self.event(
                    Level::Info,
                    format!(
                        "{} (button {n}) to the vehicle: its BTN{n}_FUNCTION",
                        super::input::file_word(&button)
                    ),
                );
                true
            }
            InputOutcome::Rejected(what) => {
                let n = self.input.rejected;
                self.event(
                    Level::Warn,
                    format!("non-finite input ignored: {what} ({n} so far)"),
                );
                false
            }
        }
    }

    fn act(&mut self, a: Action) {
        match a {
            Action::Arm => self.select_mode(ModeEvent::Arm),
            Action::Disarm => self.select_mode(ModeEvent::Disarm),
            Action::Manual => self.select_mode(ModeEvent::Select(Mode::Manual)),
            Action::StationKeep => self.select_mode(ModeEvent::Select(Mode::StationKeep)),
            Action::Camera(step) => self.camera_step(step),
            Action::DepthHold => self.select_mode(ModeEvent::Select(Mode::DepthHold)),
            Action::Stabilise => self.select_mode(ModeEvent::Select(Mode::Stabilise)),
            Action::GainUp | Action::GainDown => {
                let g = self.input.gain() * 100.0;
                self.event(Level::Info, format!("pilot gain {g:.0} %"));
            }
            Action::NextController => {
                let next =
                    (self.autopilot.active_controller() + 1) % self.autopilot.controller_count();
                let old = self.autopilot.controller_name();
                if self.autopilot.select_controller(next).is_ok()
                    && old != self.autopilot.controller_name()
                {
                    let new = self.autopilot.controller_name();
                    self.event(Level::Info, format!("controller {old} → {new} (bumpless)"));
                }
            }
            Action::InputHold => {
                if !self.autopilot.mode().armed() {
                    self.stats.refusals += 1;
                    self.event_of(
                        Level::Warn,
                        EventKind::Refused,
                        "refused: input hold needs the vehicle armed".into(),
                    );
                } else if self.input.set_input_hold() {
                    self.event(Level::Info, "input hold set".into());
                } else {
                    self.event(Level::Info, "input hold released".into());
                }
            }
            Action::RollPitchToggle => {
                let what = if self.input.roll_pitch() {
                    "pitch and roll"
                } else {
                    "surge and sway"
                };
                self.event(Level::Info, format!("right stick: {what}"));
            }
            Action::Trim { dof, .. } => {
                let [p, r] = self.input.trim();
                self.event(
                    Level::Info,
                    format!(
                        "{dof} trim: pitch {:+.0} %, roll {:+.0} %",
                        p * 100.0,
                        r * 100.0
                    ),
                );
            }
            Action::Neutral | Action::Nudge { .. } => {}
            Action::Goal { eta } => {
                let eta = Vector6::from(eta);
                self.goal(Goal::Pose(eta), format!("goal {}", fmt_pose(&eta)));
            }
            Action::Move { delta } => {
                let Some(m) = self.measurement() else {
                    self.stats.refusals += 1;
                    self.event_of(
                        Level::Warn,
                        EventKind::Refused,
                        "refused: a move needs telemetry".into(),
                    );
                    return;
                };
                let eta = moved(&m.eta, &delta);
                self.goal(
                    Goal::Pose(eta),
                    format!("move {delta:?} → {}", fmt_pose(&eta)),
                );
            }
        }
    }

    /// New telemetry, received at `now_s`.
    pub fn on_telemetry(&mut self, t: Telemetry, now_s: f64) {
        self.now_s = now_s;
        if self.link_lost {
            self.link_lost = false;
            self.event_of(
                Level::Warn,
                EventKind::LinkBack,
                "link restored: telemetry again (still disarmed; arm to fly)".into(),
            );
        }
        self.last_telemetry_s = Some(now_s);
        self.telemetry = Some(t);
        // A vehicle armed or disarmed on its own side (its buttons, another ground station):
        // the console follows the change.
        if self.caps.vehicle_buttons && !t.command_timeout {
            let was = self.vehicle_armed.replace(t.armed);
            if was == Some(!t.armed) && t.armed != self.autopilot.mode().armed() {
                let ev = if t.armed {
                    ModeEvent::Arm
                } else {
                    ModeEvent::Disarm
                };
                self.mode_event(ev, Cause::Vehicle, ": the vehicle changed it");
            }
        }
        if t.command_timeout && !self.vehicle_timeout_seen {
            self.vehicle_timeout_seen = true;
            self.stats.failsafes += 1;
            self.event_of(
                Level::Error,
                EventKind::Failsafe {
                    failsafe: FailsafeKind::VehicleTimeout,
                    change: None,
                },
                "vehicle disarmed itself: commands stopped (its command timeout)".into(),
            );
            if self.autopilot.mode().armed() {
                self.mode_event(
                    ModeEvent::Disarm,
                    Cause::Failsafe(FailsafeKind::VehicleTimeout),
                    ": the vehicle's failsafe",
                );
            }
        }
        if !t.command_timeout {
            self.vehicle_timeout_seen = false;
        }
        self.battery_check(&t, now_s);
    }

    /// One control tick at `now_s`: safety checks, the controller, allocation. Returns the
    /// command to send, or `None` while the link is lost (stop commanding).
    pub fn tick(&mut self, now_s: f64) -> Option<Command> {
        self.now_s = now_s;
        self.stats.ticks += 1;
        let started = *self.started_s.get_or_insert(now_s);
        if let Some(why) = self.input.check_stale(now_s) {
            self.event(Level::Warn, why);
        }
        let last = self.last_telemetry_s.unwrap_or(started);
        if now_s - last > self.cfg.link_timeout_s {
            if !self.link_lost {
                self.link_lost = true;
                self.stats.failsafes += 1;
                self.event_of(
                    Level::Error,
                    EventKind::Failsafe {
                        failsafe: FailsafeKind::LinkLost,
                        change: None,
                    },
                    format!(
                        "LINK LOST: no telemetry for {:.2} s; commands stopped",
                        now_s - last
                    ),
                );
                self.mode_event(
                    ModeEvent::Failsafe(Failsafe::LinkLost),
                    Cause::Failsafe(FailsafeKind::LinkLost),
                    ": link lost",
                );
            }
            self.stats.silent_ticks += 1;
            return None;
        }
        self.nav_tick();
        if let Some(c) = self.nav_current() {
            self.autopilot.set_current_estimate(c);
        }
        let pilot = self.pilot_wrench();
        match self.measurement() {
            Some(m) => {
                self.autopilot.update(self.cfg.controller_dt_s, &m, &pilot);
            }
            None => {
                self.autopilot.reallocate(&pilot);
            }
        }
        self.nav_applied();
        self.hold_events();
        Some(self.command())
    }

    /// The command after an input event, between ticks: the controller's output held, the new
    /// pilot wrench allocated (None while the link is lost).
    pub fn fast_command(&mut self) -> Option<Command> {
        if self.link_lost {
            return None;
        }
        let pilot = self.pilot_wrench();
        self.autopilot.reallocate(&pilot);
        self.nav_applied();
        Some(self.command())
    }

    /// The command of the last allocation: thruster commands, or for a vehicle that allocates
    /// itself (ArduSub over MAVLink) the commanded wrench normalised by the full-stick wrench
    /// (each axis −1..1, the vehicle's mixer turns it into thrusts).
    fn command(&self) -> Command {
        let armed = self.autopilot.mode().armed();
        let a = self.autopilot.last_allocation();
        let mut c = if !self.caps.thruster_commands && self.caps.wrench_commands {
            let full = self.autopilot.wrench_max();
            let w = Vector6::from_fn(|i, _| {
                if full[i] > 0.0 {
                    (a.tau_commanded[i] / full[i]).clamp(-1.0, 1.0)
                } else {
                    0.0
                }
            });
            Command::wrench(armed, if armed { w } else { Vector6::zeros() })
        } else {
            Command::thrusters(armed, a.u)
        };
        c.buttons = self.input.buttons();
        c.closed_loop = self.autopilot.closed_loop();
        c.vehicle_mode = self.vehicle_mode;
        c
    }
}

/// The vehicle's own mode that flies the console's `mode` on a vehicle with modes (ArduSub):
/// stabilise and depth hold; None for the modes the console flies itself.
fn vehicle_mode_of(mode: Mode) -> Option<VehicleMode> {
    match mode {
        Mode::Stabilise => Some(VehicleMode::Stabilise),
        Mode::DepthHold => Some(VehicleMode::DepthHold),
        _ => None,
    }
}

/// η moved by [forward, right, down] in the heading frame and by angle increments.
pub fn moved(eta: &Vector6<f64>, delta: &[f64; 6]) -> Vector6<f64> {
    let (s, c) = eta[5].sin_cos();
    let mut out = *eta;
    out[0] += delta[0] * c - delta[1] * s;
    out[1] += delta[0] * s + delta[1] * c;
    out[2] += delta[2];
    for i in 3..6 {
        out[i] = wrap_angle(eta[i] + delta[i]);
    }
    out
}

/// "x y z m, φ θ ψ deg".
pub fn fmt_pose(eta: &Vector6<f64>) -> String {
    format!(
        "({:.2}, {:.2}, {:.2}) m, ({:.1}, {:.1}, {:.1})°",
        eta[0],
        eta[1],
        eta[2],
        eta[3].to_degrees(),
        eta[4].to_degrees(),
        eta[5].to_degrees()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_are_in_the_heading_frame() {
        let eta = Vector6::new(1.0, 1.0, 10.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let m = moved(&eta, &[2.0, 1.0, 0.5, 0.0, 0.0, std::f64::consts::PI]);
        // Facing east: forward is +y, right is −x.
        assert!((m[0] - 0.0).abs() < 1e-12 && (m[1] - 3.0).abs() < 1e-12);
        assert!((m[2] - 10.5).abs() < 1e-12);
        assert!(
            (m[5] + std::f64::consts::FRAC_PI_2).abs() < 1e-12,
            "wrapped: {}",
            m[5]
        );
    }
}
