//! The mission file (TOML): schema, parsing and validation. Errors name the file, the line, the
//! key and the reason; unknown keys are errors.

use std::path::{Path, PathBuf};
use tether_transport::{LinkError, LinkSpec};

use serde::Deserialize;
use tether_autopilot::controller::ControllerKind;
use tether_autopilot::modes::Mode;
use tether_autopilot::navigation::NavigationSpec;
use tether_autopilot::reference::HoldMask;
use tether_plant::Dof;
use tether_plant::sensors::SensorKind;

/// An invalid mission (exit code 2).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}{}: {key}: {reason}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct MissionError {
    /// The mission file.
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key (`step[2].goal_deg`).
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

type V6 = [f64; 6];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    name: String,
    controller: String,
    seed: u64,
    duration_s: f64,
    vehicle: Option<PathBuf>,
    link: Option<String>,
    eta0: Option<V6>,
    eta0_deg: Option<V6>,
    current_known: Option<bool>,
    navigation: Option<String>,
    sensors: Option<String>,
    description: Option<String>,
    #[serde(default)]
    step: Vec<RawStep>,
    #[serde(default)]
    expect: Vec<RawExpect>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStep {
    at_s: f64,
    mode: Option<String>,
    hold: Option<Vec<String>>,
    goal: Option<V6>,
    goal_deg: Option<V6>,
    waypoints: Option<Vec<V6>>,
    waypoints_deg: Option<Vec<V6>>,
    speed_m_s: Option<f64>,
    manual: Option<V6>,
    current: Option<[f64; 3]>,
    uncertainty: Option<f64>,
    outage_s: Option<f64>,
    sensor_outage: Option<RawSensorOutage>,
    hold_shift: Option<V6>,
    commands: Option<String>,
}

/// `sensor_outage = { sensor = "dvl", s = 20 }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensorOutage {
    sensor: String,
    s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExpect {
    at_s: Option<f64>,
    from_s: Option<f64>,
    to_s: Option<f64>,
    eta: Option<V6>,
    eta_deg: Option<V6>,
    tolerance: Option<V6>,
    tolerance_deg: Option<V6>,
    mode: Option<String>,
    armed: Option<bool>,
    max_thrust_saturation_s: Option<f64>,
    settled: Option<bool>,
    max_cross_track_m: Option<f64>,
    current_estimate_ned_m_s: Option<[f64; 3]>,
    current_estimate_tolerance_m_s: Option<f64>,
    relative: Option<bool>,
}

/// A mode a step asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepMode {
    /// Disarm.
    Disarm,
    /// An armed mode (arms first if needed): manual, stabilise, depth hold, station keeping
    /// (their `manual` sticks as the console flies them: rates in the pilot's holds) or a
    /// per-DoF hold of the step's `hold` DoFs (their `manual` sticks ignored).
    Select(Mode),
    /// Go to the step's goal / waypoints.
    Goal,
}

/// What a step does at `at_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Time, s.
    pub at_s: f64,
    /// Mode change.
    pub mode: Option<StepMode>,
    /// Goal pose (radians inside).
    pub goal: Option<V6>,
    /// Waypoints (radians inside).
    pub waypoints: Option<Vec<V6>>,
    /// Speed along the waypoints, m/s.
    pub speed_m_s: f64,
    /// Normalised pilot wrench from now on.
    pub manual: Option<V6>,
    /// NED current, m/s (simulator links only).
    pub current: Option<[f64; 3]>,
    /// Model uncertainty fraction (simulator links only).
    pub uncertainty: Option<f64>,
    /// A telemetry outage of this long from now, s (simulator links and MAVLink links).
    pub outage_s: Option<f64>,
    /// One instrument silent for this long from now, s (simulators with sensors).
    pub sensor_outage: Option<(SensorKind, f64)>,
    /// Move the held setpoint by this much (m, rad), e.g. a depth step in depth hold.
    pub hold_shift: Option<V6>,
    /// Stop (false) or resume (true) sending commands.
    pub commands: Option<bool>,
}

/// The window an expectation is checked over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// At one time.
    At(f64),
    /// Over every tick in [from, to].
    Between(f64, f64),
}

/// What is expected.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    /// When.
    pub window: Window,
    /// Pose and per-DoF tolerance (radians inside).
    pub eta: Option<(V6, V6)>,
    /// Mode name (`hold` matches any hold).
    pub mode: Option<String>,
    /// Vehicle's arming state (from telemetry).
    pub armed: Option<bool>,
    /// Total time with a saturated thruster, up to the window's end (s).
    pub max_thrust_saturation_s: Option<f64>,
    /// At rest: over the window (or the 5 s before `at_s`) the pose moves less than the
    /// tolerance (default 0.02 m, 0.01 rad per DoF).
    pub settled: Option<bool>,
    /// Largest distance from the waypoint path over the window, m.
    pub max_cross_track_m: Option<f64>,
    /// The current the controller's disturbance observer estimates over the window (NED, m/s)
    /// and the tolerance on its distance (m/s; default 0.05).
    pub current_estimate: Option<([f64; 3], f64)>,
    /// `eta` is an offset from the pose of the run's first telemetry (a remote vehicle is
    /// wherever it is when the run starts), not a pose.
    pub relative: bool,
    /// `settled`'s tolerance when no `eta` is given (`tolerance` alone).
    pub settle_tolerance: Option<[f64; 6]>,
    /// Line of the `[[expect]]` table.
    pub line: Option<usize>,
}

/// A validated mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    /// The file it came from.
    pub file: PathBuf,
    /// Name.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Controller.
    pub controller: ControllerKind,
    /// Seed (uncertainty draws).
    pub seed: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Vehicle file (resolved), None = embedded.
    pub vehicle: Option<PathBuf>,
    /// Link (sim | zenoh:<id> | mavlink:<address>).
    pub link: LinkSpec,
    /// Initial pose (radians).
    pub eta0: V6,
    /// Tell the model-based PID the current set by the steps (the thesis does, Fig. 6.4);
    /// on `navigation = "ekf"` the filter's own estimate is used instead.
    pub current_known: bool,
    /// What the autopilot flies on (`navigation`, `sensors`): the truth, or the topside EKF on
    /// the simulator's instruments.
    pub navigation: NavigationSpec,
    /// Steps, by time.
    pub steps: Vec<Step>,
    /// Expectations.
    pub expects: Vec<Expect>,
    /// True if any step needs a simulator link.
    pub needs_simulator: bool,
}

fn deg(v: V6) -> V6 {
    [
        v[0],
        v[1],
        v[2],
        v[3].to_radians(),
        v[4].to_radians(),
        v[5].to_radians(),
    ]
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    /// Line of `key` in the `index`-th `[[table]]` (or at top level with `table` = "").
    fn line_of(&self, table: &str, index: Option<usize>, key: &str) -> Option<usize> {
        let header = format!("[[{table}]]");
        let mut seen: Option<usize> = None;
        let mut in_table = table.is_empty();
        let mut table_line = None;
        for (i, raw) in self.text.lines().enumerate() {
            let l = raw.split('#').next().unwrap_or("").trim();
            if l.starts_with('[') {
                if l == header {
                    seen = Some(seen.map_or(0, |s| s + 1));
                    in_table = Some(seen.unwrap_or(0)) == index;
                    if in_table {
                        table_line = Some(i + 1);
                    }
                } else {
                    in_table = false;
                }
                continue;
            }
            if in_table && !key.is_empty() {
                let k = l.split('=').next().unwrap_or("").trim();
                if k == key {
                    return Some(i + 1);
                }
            }
        }
        table_line
    }

    fn err(&self, table: &str, index: Option<usize>, key: &str, reason: String) -> MissionError {
        let dotted = match index {
            Some(i) => format!("{table}[{i}].{key}"),
            None => key.to_owned(),
        };
        MissionError {
            file: self.file.to_owned(),
            line: self.line_of(table, index, key),
            key: dotted.trim_end_matches('.').to_owned(),
            reason,
        }
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Reads and validates a mission file.
pub fn load(path: &Path) -> Result<Mission, MissionError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MissionError {
        file: file.clone(),
        line: None,
        key: "(file)".into(),
        reason: format!("cannot read: {e}"),
    })?;
    parse(&text, path)
}

/// Parses and validates mission text (`path` names it and anchors relative vehicle paths).
pub fn parse(text: &str, path: &Path) -> Result<Mission, MissionError> {
    let file = path.display().to_string();
    let ctx = Ctx { file: &file, text };
    let de = toml::Deserializer::parse(text).map_err(|e| MissionError {
        file: file.clone(),
        line: e.span().map(|s| text[..s.start].lines().count().max(1)),
        key: "(syntax)".into(),
        reason: e.message().to_owned(),
    })?;
    let raw: RawMission = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.inner();
        MissionError {
            file: file.clone(),
            line: inner.span().map(|s| {
                text[..s.start].lines().count() + usize::from(text[..s.start].ends_with('\n'))
            }),
            key,
            reason: inner.message().to_owned(),
        }
    })?;
    let top = |key: &str, reason: String| ctx.err("", None, key, reason);

    let controller: ControllerKind =
        raw.controller
            .parse()
            .map_err(|e: tether_autopilot::controller::UnknownController| {
                top("controller", e.to_string())
            })?;
    // Samples are kept per 10 ms tick: bound the duration so a typo cannot exhaust memory.
    if !(raw.duration_s.is_finite() && raw.duration_s > 0.0 && raw.duration_s <= 86_400.0) {
        return Err(top(
            "duration_s",
            format!("{} must be a time in (0, 86400] s", raw.duration_s),
        ));
    }
    let eta0 = match (raw.eta0, raw.eta0_deg) {
        (Some(_), Some(_)) => {
            return Err(top("eta0_deg", "give eta0 or eta0_deg, not both".into()));
        }
        (Some(v), None) => v,
        (None, Some(v)) => deg(v),
        (None, None) => [0.0, 0.0, 10.0, 0.0, 0.0, 0.0],
    };
    if !finite(&eta0) {
        return Err(top("eta0", "must be finite".into()));
    }
    let link: LinkSpec = match raw.link {
        None => LinkSpec::Sim,
        Some(l) => l
            .parse()
            .map_err(|e: LinkError| top("link", e.to_string()))?,
    };
    let vehicle = raw.vehicle.map(|v| {
        if v.is_absolute() {
            return v;
        }
        let beside = path.parent().map(|d| d.join(&v));
        match beside {
            Some(b) if b.exists() => b,
            _ => v,
        }
    });

    let navigation = super::nav_keys::navigation_of(&raw.navigation, &raw.sensors, path)
        .map_err(|(key, reason)| top(key, reason))?;

    let mut steps = Vec::new();
    let mut last_t = 0.0;
    let mut needs_simulator = false;
    for (i, s) in raw.step.into_iter().enumerate() {
        let e = |key: &str, reason: String| ctx.err("step", Some(i), key, reason);
        if !(s.at_s.is_finite() && s.at_s >= 0.0 && s.at_s <= raw.duration_s) {
            return Err(e(
                "at_s",
                format!(
                    "{} must be within 0..duration_s ({})",
                    s.at_s, raw.duration_s
                ),
            ));
        }
        if s.at_s < last_t {
            return Err(e(
                "at_s",
                format!(
                    "{} is before the previous step ({last_t}); steps go in time order",
                    s.at_s
                ),
            ));
        }
        last_t = s.at_s;
        let goal = match (s.goal, s.goal_deg) {
            (Some(_), Some(_)) => {
                return Err(e("goal_deg", "give goal or goal_deg, not both".into()));
            }
            (g, gd) => g.or(gd.map(deg)),
        };
        let waypoints = match (s.waypoints, s.waypoints_deg) {
            (Some(_), Some(_)) => {
                return Err(e(
                    "waypoints_deg",
                    "give waypoints or waypoints_deg, not both".into(),
                ));
            }
            (w, wd) => w.or(wd.map(|w| w.into_iter().map(deg).collect())),
        };
        if goal.is_some() && waypoints.is_some() {
            return Err(e("waypoints", "give goal or waypoints, not both".into()));
        }
        if goal.as_ref().is_some_and(|g| !finite(g)) {
            return Err(e("goal", "must be finite".into()));
        }
        if let Some(w) = &waypoints
            && (w.is_empty() || w.iter().any(|p| !finite(p)))
        {
            return Err(e("waypoints", "at least one waypoint, all finite".into()));
        }
        let speed_m_s = s.speed_m_s.unwrap_or(0.2);
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
            return Err(e("speed_m_s", format!("{speed_m_s} must be > 0 m/s")));
        }
        let hold = match &s.hold {
            Some(names) => {
                let mut dofs = Vec::new();
                for n in names {
                    dofs.push(n.parse::<Dof>().map_err(|x| e("hold", x.to_string()))?);
                }
                if dofs.is_empty() {
                    return Err(e("hold", "name at least one DoF".into()));
                }
                Some(HoldMask::of(&dofs))
            }
            None => None,
        };
        let mode = match s.mode.as_deref() {
            None if goal.is_some() || waypoints.is_some() => Some(StepMode::Goal),
            None => None,
            Some("disarm") => Some(StepMode::Disarm),
            Some("manual") => Some(StepMode::Select(Mode::Manual)),
            Some("station-keep") => Some(StepMode::Select(Mode::StationKeep)),
            Some("stabilise" | "stabilize") => Some(StepMode::Select(Mode::Stabilise)),
            Some("depth-hold") => Some(StepMode::Select(Mode::DepthHold)),
            Some("hold") => Some(StepMode::Select(Mode::Hold(hold.ok_or_else(|| {
                e("hold", "mode = \"hold\" needs hold = [DoF names]".into())
            })?))),
            Some("goal") => {
                if goal.is_none() && waypoints.is_none() {
                    return Err(e("mode", "mode = \"goal\" needs goal or waypoints".into()));
                }
                Some(StepMode::Goal)
            }
            Some(other) => {
                return Err(e(
                    "mode",
                    format!(
                        "{other:?}: expected disarm, manual, stabilise, depth-hold, station-keep, \
                         hold or goal"
                    ),
                ));
            }
        };
        if hold.is_some() && !matches!(mode, Some(StepMode::Select(Mode::Hold(_)))) {
            return Err(e("hold", "hold = [...] goes with mode = \"hold\"".into()));
        }
        if let Some(m) = &s.manual
            && (!finite(m) || m.iter().any(|x| x.abs() > 1.0))
        {
            return Err(e("manual", format!("{m:?}: each entry in -1..1")));
        }
        if let Some(c) = &s.current {
            if !finite(c) || c.iter().any(|x| x.abs() > 3.0) {
                return Err(e("current", format!("{c:?}: m/s, each within ±3")));
            }
            needs_simulator = true;
        }
        if let Some(u) = s.uncertainty {
            if !(0.0..1.0).contains(&u) {
                return Err(e("uncertainty", format!("{u}: a fraction in 0..1")));
            }
            needs_simulator = true;
        }
        if let Some(o) = s.outage_s {
            if !(o.is_finite() && (0.0..=600.0).contains(&o)) {
                return Err(e("outage_s", format!("{o}: seconds in 0..600")));
            }
            needs_simulator = true;
        }
        let sensor_outage = match &s.sensor_outage {
            None => None,
            Some(o) => {
                needs_simulator = true;
                Some(
                    super::nav_keys::sensor_outage_of(&o.sensor, o.s, &navigation)
                        .map_err(|(key, reason)| e(key, reason))?,
                )
            }
        };
        if let Some(d) = &s.hold_shift
            && (!finite(d) || d[..3].iter().any(|x| x.abs() > 100.0))
        {
            return Err(e("hold_shift", format!("{d:?}: finite, m within ±100")));
        }
        let commands = match s.commands.as_deref() {
            None => None,
            Some("stop") => Some(false),
            Some("resume") => Some(true),
            Some(other) => {
                return Err(e("commands", format!("{other:?}: expected stop or resume")));
            }
        };
        steps.push(Step {
            at_s: s.at_s,
            mode,
            goal,
            waypoints,
            speed_m_s,
            manual: s.manual,
            current: s.current,
            uncertainty: s.uncertainty,
            outage_s: s.outage_s,
            sensor_outage,
            hold_shift: s.hold_shift,
            commands,
        });
    }

    let mut expects = Vec::new();
    for (i, x) in raw.expect.into_iter().enumerate() {
        let e = |key: &str, reason: String| ctx.err("expect", Some(i), key, reason);
        let in_range = |t: f64| t.is_finite() && (0.0..=raw.duration_s).contains(&t);
        let window = match (x.at_s, x.from_s, x.to_s) {
            (Some(t), None, None) if in_range(t) => Window::At(t),
            (None, Some(a), Some(b)) if in_range(a) && in_range(b) && a <= b => {
                Window::Between(a, b)
            }
            (Some(t), None, None) => {
                return Err(e(
                    "at_s",
                    format!("{t} must be within 0..duration_s ({})", raw.duration_s),
                ));
            }
            (None, Some(a), Some(b)) => {
                return Err(e(
                    "from_s",
                    format!(
                        "[{a}, {b}] must be an interval within 0..duration_s ({})",
                        raw.duration_s
                    ),
                ));
            }
            _ => return Err(e("at_s", "give at_s, or both from_s and to_s".into())),
        };
        let eta = match (x.eta, x.eta_deg) {
            (Some(_), Some(_)) => return Err(e("eta_deg", "give eta or eta_deg, not both".into())),
            (a, b) => a.or(b.map(deg)),
        };
        let tolerance = match (x.tolerance, x.tolerance_deg) {
            (Some(_), Some(_)) => {
                return Err(e(
                    "tolerance_deg",
                    "give tolerance or tolerance_deg, not both".into(),
                ));
            }
            (a, b) => a.or(b.map(deg)),
        };
        if let Some(t) = &tolerance
            && (!finite(t) || t.iter().any(|v| *v < 0.0))
        {
            return Err(e("tolerance", format!("{t:?}: each >= 0")));
        }
        let eta = match (eta, tolerance) {
            (Some(v), Some(t)) => {
                if !finite(&v) {
                    return Err(e("eta", "must be finite".into()));
                }
                Some((v, t))
            }
            (Some(_), None) => return Err(e("tolerance", "eta needs a tolerance".into())),
            (None, _) => None,
        };
        // A tolerance without a pose: how far `settled` lets the pose move.
        let settle_tolerance = match (&eta, tolerance) {
            (None, Some(t)) if x.settled.is_some() => Some(t),
            (None, Some(_)) => {
                return Err(e(
                    "tolerance",
                    "a tolerance needs eta, or settled (how far the pose may move)".into(),
                ));
            }
            _ => None,
        };
        if let Some(m) = &x.mode {
            let known = [
                "disarmed",
                "manual",
                "station-keep",
                "hold",
                "depth-hold",
                "stabilise",
                "goal",
            ];
            if !known.contains(&m.as_str()) && !m.starts_with("hold(") {
                return Err(e(
                    "mode",
                    format!("{m:?}: expected one of {}", known.join(", ")),
                ));
            }
        }
        let current_estimate = match (x.current_estimate_ned_m_s, x.current_estimate_tolerance_m_s)
        {
            (Some(c), tol) => {
                if !c.iter().all(|v| v.is_finite()) {
                    return Err(e(
                        "current_estimate_ned_m_s",
                        format!("{c:?}: expected three finite numbers"),
                    ));
                }
                Some((c, tol.unwrap_or(0.05)))
            }
            (None, Some(_)) => {
                return Err(e(
                    "current_estimate_tolerance_m_s",
                    "given without current_estimate_ned_m_s".into(),
                ));
            }
            (None, None) => None,
        };
        for (key, v) in [
            ("max_thrust_saturation_s", x.max_thrust_saturation_s),
            ("max_cross_track_m", x.max_cross_track_m),
            (
                "current_estimate_tolerance_m_s",
                x.current_estimate_tolerance_m_s,
            ),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                return Err(e(key, format!("{v}: expected a number >= 0")));
            }
        }
        let ex = Expect {
            window,
            eta,
            mode: x.mode,
            armed: x.armed,
            max_thrust_saturation_s: x.max_thrust_saturation_s,
            settled: x.settled,
            max_cross_track_m: x.max_cross_track_m,
            current_estimate,
            relative: x.relative.unwrap_or(false),
            settle_tolerance,
            line: ctx.line_of("expect", Some(i), ""),
        };
        if ex.eta.is_none()
            && ex.mode.is_none()
            && ex.armed.is_none()
            && ex.max_thrust_saturation_s.is_none()
            && ex.settled.is_none()
            && ex.max_cross_track_m.is_none()
            && ex.current_estimate.is_none()
        {
            return Err(e(
                "",
                "expects nothing: give eta, mode, armed, max_thrust_saturation_s, settled, max_cross_track_m or current_estimate_ned_m_s".into(),
            ));
        }
        expects.push(ex);
    }
    if expects.is_empty() {
        return Err(top(
            "expect",
            "a mission needs at least one [[expect]]".into(),
        ));
    }
    Ok(Mission {
        file: path.to_owned(),
        name: raw.name,
        description: raw.description,
        controller,
        seed: raw.seed,
        duration_s: raw.duration_s,
        vehicle,
        link,
        eta0,
        current_known: raw.current_known.unwrap_or(true),
        navigation,
        steps,
        expects,
        needs_simulator,
    })
}

#[cfg(test)]
mod tests;
