//! The console's navigation: the topside EKF fed by the link's sensor samples, and its
//! failsafes. The answers (docs/navigation.md, failsafes):
//!
//! - **position lost** (no fresh USBL fix or DVL, or σ_h > 2 m) in a mode that holds x/y →
//!   depth hold: depth and heading held, the velocity decays; when the position is back
//!   (σ_h ≤ 1 m) the vehicle returns to station keeping *where it is then* (no jump back to
//!   the old target).
//! - **DVL lost** → the filter dead-reckons on the model and the last current estimate, the
//!   position σ grows; the hold continues. Lock back → blended in over 2 s.
//! - **depth sensor lost** → as ArduSub (`Sub::failsafe_sensors_check`, ArduSub/failsafe.cpp:
//!   "Depth sensor error!" and MANUAL from a depth-holding mode); the pilot reselects a hold
//!   when it is back. The IMU (attitude) likewise.
//! - **compass lost** → heading on the gyro alone (it drifts with the gyro bias): a warning.

use nalgebra::{Vector3, Vector6};
use tether_autopilot::modes::{Mode, ModeEvent};
use tether_autopilot::navigation::{NavChange, NavStatus, TopsideNavigator};
use tether_autopilot::pilot::Measurement;
use tether_plant::State;
use tether_plant::sensors::{Sample, SensorKind};
use tether_recordings::{Cause, EventKind, FailsafeKind, Level, ModeChange, NavFrame};

use super::PilotCore;
use crate::pilot::view::NavView;

/// The console's navigation state.
#[derive(Debug)]
pub(super) struct ConsoleNav {
    pub(super) filter: TopsideNavigator,
    /// Samples received since the last tick.
    pub(super) inbox: Vec<Sample>,
    /// The wrench the thrusters applied since the last tick (what the filter predicts with).
    pub(super) applied_tau: Vector6<f64>,
    /// The mode to return to when the position is back (set by the position failsafe).
    pub(super) resume: Option<Mode>,
}

impl ConsoleNav {
    pub(super) fn new(filter: TopsideNavigator) -> ConsoleNav {
        ConsoleNav {
            filter,
            inbox: Vec::with_capacity(256),
            applied_tau: Vector6::zeros(),
            resume: None,
        }
    }
}

fn needs_position(mode: Mode) -> bool {
    match mode {
        Mode::StationKeep | Mode::Goal => true,
        Mode::Hold(m) => m.0[0] || m.0[1],
        _ => false,
    }
}

fn needs_depth(mode: Mode) -> bool {
    match mode {
        Mode::StationKeep | Mode::Goal | Mode::DepthHold => true,
        Mode::Hold(m) => m.0[2],
        _ => false,
    }
}

impl PilotCore {
    /// Flies on the topside filter `filter` instead of the telemetry's η and ν (needs a link
    /// that delivers sensor samples).
    pub fn fly_on_estimates(&mut self, filter: TopsideNavigator) {
        self.nav = Some(Box::new(ConsoleNav::new(filter)));
    }

    /// Where the link puts the samples it received (drained every tick); None when the console
    /// flies on telemetry.
    pub fn sample_inbox(&mut self) -> Option<&mut Vec<Sample>> {
        self.nav.as_deref_mut().map(|n| &mut n.inbox)
    }

    /// Takes the link's sensor samples into the filter's inbox (nothing when flying on the
    /// telemetry). Call it beside every `recv`.
    pub fn receive_samples(&mut self, link: &mut dyn tether_transport::Link) {
        if let Some(inbox) = self.sample_inbox() {
            link.sensor_samples(inbox);
        }
    }

    /// The topside filter, when flying on estimates.
    pub fn navigator(&self) -> Option<&TopsideNavigator> {
        self.nav.as_deref().map(|n| &n.filter)
    }

    /// The measurement the autopilot flies on: the estimate when flying on estimates (None
    /// until the filter has started), the telemetry otherwise.
    pub(super) fn nav_measurement(&self) -> Option<Measurement> {
        let t = self.telemetry?;
        match self.nav.as_deref() {
            None => Some(Measurement {
                t_s: t.t_s,
                eta: t.eta,
                nu: t.nu,
            }),
            Some(n) => {
                let e = n.filter.ekf()?;
                Some(Measurement {
                    t_s: t.t_s,
                    eta: e.eta(),
                    nu: *e.nu(),
                })
            }
        }
    }

    /// Why `mode` cannot be flown on the navigation now (None: it can).
    pub(super) fn nav_refusal(&self, mode: Mode) -> Option<String> {
        let n = self.nav.as_deref()?;
        if !mode.armed() || mode == Mode::Manual {
            return None;
        }
        if let Some(w) = n.filter.waiting_for() {
            return Some(format!(
                "refused: {mode} flies on the navigation filter, which has not started (waiting for {w})"
            ));
        }
        let st = n.filter.status();
        let suite = &n.filter.suite().name;
        if needs_position(mode) {
            let s = n.filter.suite();
            if !s.has(SensorKind::Usbl) && !s.has(SensorKind::Dvl) {
                return Some(format!(
                    "refused: {mode} needs a position and the suite `{suite}` has neither a USBL nor a DVL"
                ));
            }
            if !st.position_ok {
                return Some(format!(
                    "refused: {mode} needs the position and it is lost (σ_h {:.2} m, no fresh USBL fix or DVL)",
                    st.sigma_horizontal_m
                ));
            }
        }
        if needs_depth(mode) && !st.depth_ok {
            return Some(format!(
                "refused: {mode} needs the depth sensor and it delivers nothing"
            ));
        }
        None
    }

    /// What a suite without a fix holds when station keeping is selected (said once).
    pub(super) fn nav_entered(&mut self, mode: Mode) {
        let Some(n) = self.nav.as_deref() else {
            return;
        };
        let s = n.filter.suite();
        if needs_position(mode) && !s.has(SensorKind::Usbl) {
            let text = format!(
                "{mode} on `{}` (no position fix): holds depth, attitude and the velocity over ground \
                 (DVL dead reckoning); the position is not observed and drifts, its σ grows",
                s.name
            );
            self.event(Level::Warn, text);
        }
    }

    /// The filter's step at the tick: predict to the vehicle's time, fuse the inbox, answer
    /// what changed.
    pub(super) fn nav_tick(&mut self) {
        let Some(t) = self.telemetry else {
            return;
        };
        let Some(n) = self.nav.as_deref_mut() else {
            return;
        };
        let changes = n.filter.step(t.t_s, &n.applied_tau, &n.inbox);
        n.inbox.clear();
        if changes.is_empty() {
            return;
        }
        for c in changes.iter() {
            self.nav_change(c);
        }
    }

    fn nav_change(&mut self, c: NavChange) {
        let mode = self.autopilot.mode();
        let (suite, st) = match self.nav.as_deref() {
            Some(n) => (n.filter.suite().name.clone(), n.filter.status()),
            None => return,
        };
        match c {
            NavChange::Aligned(t) => self.event(
                Level::Info,
                format!(
                    "navigation: EKF on `{suite}` started at t {t:.2} s from its first readings (σ_h {:.2} m)",
                    st.sigma_horizontal_m
                ),
            ),
            NavChange::Restarted(gap) => {
                let text = format!(
                    "navigation: no data for {gap:.0} s: the EKF restarts from the next readings"
                );
                if mode.armed() && mode != Mode::Manual {
                    // One failsafe: reported (and counted) by the change into manual after it.
                    self.event(Level::Error, text);
                    self.nav_failsafe(
                        FailsafeKind::NavigationRestart,
                        Mode::Manual,
                        "the navigation restarts".into(),
                    );
                } else {
                    self.stats.failsafes += 1;
                    let kind = EventKind::Failsafe {
                        failsafe: FailsafeKind::NavigationRestart,
                        change: None,
                    };
                    self.event_of(Level::Error, kind, text);
                }
            }
            NavChange::SensorLost(k) => self.sensor_lost(k, mode, &st),
            NavChange::SensorBack(k) => {
                let what = match k {
                    SensorKind::Dvl => "velocity over ground fused again (blended in over 2 s)",
                    SensorKind::Usbl => "position fixes fused again",
                    SensorKind::Depth | SensorKind::Imu => {
                        "delivering again (select a hold to use it)"
                    }
                    SensorKind::Compass => "heading fused again",
                };
                self.event_of(
                    Level::Info,
                    EventKind::SensorBack(k),
                    format!("{} back: {what}", k.name()),
                );
            }
            NavChange::PositionLost(sigma) => {
                if needs_position(mode) {
                    if let Some(n) = self.nav.as_deref_mut() {
                        n.resume = Some(Mode::StationKeep);
                    }
                    self.nav_failsafe(
                        FailsafeKind::PositionLost,
                        Mode::DepthHold,
                        format!(
                            "position lost (σ_h {sigma:.2} m, no fresh USBL fix or DVL): holding depth \
                             and heading, the velocity decays"
                        ),
                    );
                } else {
                    self.event_of(
                        Level::Warn,
                        EventKind::PositionLost,
                        format!("navigation: position lost (σ_h {sigma:.2} m)"),
                    );
                }
            }
            NavChange::PositionBack(sigma) => {
                let resume = self.nav.as_deref_mut().and_then(|n| n.resume.take());
                match resume {
                    Some(m) if mode == Mode::DepthHold => {
                        self.event_of(
                            Level::Info,
                            EventKind::PositionBack,
                            format!(
                                "navigation: position back (σ_h {sigma:.2} m): {m} resumed where the vehicle is"
                            ),
                        );
                        self.mode_event(ModeEvent::Select(m), Cause::PositionBack, ": position back");
                    }
                    _ => self.event_of(
                        Level::Info,
                        EventKind::PositionBack,
                        format!("navigation: position back (σ_h {sigma:.2} m)"),
                    ),
                }
            }
        }
    }

    fn sensor_lost(&mut self, k: SensorKind, mode: Mode, st: &NavStatus) {
        let age = st.instruments[k].age_s.unwrap_or_default();
        match k {
            SensorKind::Depth | SensorKind::Imu => {
                let what = if k == SensorKind::Depth {
                    "Depth sensor error"
                } else {
                    "IMU error"
                };
                let uses = if k == SensorKind::Depth {
                    needs_depth(mode)
                } else {
                    mode.armed() && mode != Mode::Manual
                };
                if uses {
                    let failsafe = if k == SensorKind::Depth {
                        FailsafeKind::DepthSensor
                    } else {
                        FailsafeKind::Imu
                    };
                    self.nav_failsafe(
                        failsafe,
                        Mode::Manual,
                        format!("{what}: nothing for {age:.1} s; manual, as ArduSub does"),
                    );
                } else {
                    self.event_of(
                        Level::Error,
                        EventKind::SensorLost(k),
                        format!("{what}: nothing for {age:.1} s"),
                    );
                }
            }
            SensorKind::Dvl => self.event_of(
                Level::Warn,
                EventKind::SensorLost(k),
                format!(
                    "DVL: no velocity for {age:.1} s (bottom lock lost?): dead reckoning on the model \
                     and the current estimate, the position σ grows"
                ),
            ),
            SensorKind::Usbl => {
                let on = if st.instruments[SensorKind::Dvl].fresh {
                    "the DVL"
                } else {
                    "the model"
                };
                // The fix named for what it is: a USBL, or an SBL (Underwater GPS G2).
                let system = self
                    .nav
                    .as_deref()
                    .and_then(|n| n.filter.suite().position_fix())
                    .map_or("USBL", |f| f.system());
                self.event_of(
                    Level::Warn,
                    EventKind::SensorLost(k),
                    format!("{system}: no fix for {age:.1} s: dead reckoning on {on}"),
                );
            }
            SensorKind::Compass => self.event_of(
                Level::Warn,
                EventKind::SensorLost(k),
                format!("compass: nothing for {age:.1} s: heading on the gyro alone (it drifts)"),
            ),
        }
    }

    /// A navigation failsafe: into `to` (an Error event reporting it and the change), counted.
    fn nav_failsafe(&mut self, failsafe: FailsafeKind, to: Mode, why: String) {
        self.stats.failsafes += 1;
        let m = self.nav_measurement();
        let old = self.autopilot.mode();
        let report = |change| EventKind::Failsafe { failsafe, change };
        match self.autopilot.handle(ModeEvent::Select(to), m.as_ref()) {
            Ok((old, new)) if old != new => {
                let change = ModeChange { from: old, to: new };
                self.event_of(
                    Level::Error,
                    report(Some(change)),
                    format!("{why}: mode {old} → {new}"),
                );
            }
            Ok(_) => self.event_of(Level::Error, report(None), why),
            Err(e) => self.event_of(
                Level::Error,
                report(None),
                format!("{why}: leaving {old} was refused ({e})"),
            ),
        }
    }

    /// Records the wrench the thrusters apply until the next tick.
    pub(super) fn nav_applied(&mut self) {
        let armed = self.autopilot.mode().armed();
        let tau = self.autopilot.last_allocation().tau_achieved;
        if let Some(n) = self.nav.as_deref_mut() {
            n.applied_tau = if armed { tau } else { Vector6::zeros() };
        }
    }

    /// The controller's current estimate from the filter (faded in by its σ).
    pub(super) fn nav_current(&self) -> Option<Vector3<f64>> {
        self.nav
            .as_deref()
            .and_then(|n| n.filter.ekf())
            .map(|e| e.current_for_control())
    }

    /// The recording's navigation frame: the estimate beside the telemetry's truth.
    pub(super) fn nav_frame(&self) -> Option<NavFrame> {
        let t = self.telemetry?;
        let filter = &self.nav.as_deref()?.filter;
        let ekf = filter.ekf()?;
        let q = nalgebra::Quaternion::new(
            t.quaternion_xyzw[3],
            t.quaternion_xyzw[0],
            t.quaternion_xyzw[1],
            t.quaternion_xyzw[2],
        );
        let truth = State {
            position_ned_m: Vector3::new(t.eta[0], t.eta[1], t.eta[2]),
            ned_from_body: nalgebra::UnitQuaternion::from_quaternion(q),
            nu: t.nu,
        };
        let st = filter.status();
        let ages = st.instruments.map(|_, i| i.age_s);
        Some(crate::record::nav_frame(
            ekf,
            &truth,
            ages,
            filter.delivered(),
        ))
    }

    /// What the UI shows.
    /// [`Self::nav_view`] into `out`, the label rewritten only when the suite changed.
    pub(super) fn nav_view_into(&self, out: &mut Option<NavView>) {
        let Some(n) = self.nav.as_deref() else {
            *out = None;
            return;
        };
        match out {
            Some(v) if v.label.strip_prefix("ekf/") == Some(n.filter.suite().name.as_str()) => {
                v.status = n.filter.status();
                v.waiting_for = n.filter.waiting_for();
            }
            _ => *out = self.nav_view(),
        }
    }

    pub(super) fn nav_view(&self) -> Option<NavView> {
        let n = self.nav.as_deref()?;
        Some(NavView {
            label: format!("ekf/{}", n.filter.suite().name),
            status: n.filter.status(),
            waiting_for: n.filter.waiting_for(),
        })
    }
}
