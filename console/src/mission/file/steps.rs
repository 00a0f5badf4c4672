//! `[[step]]`: its time, its target (goal or waypoints), its mode, the disturbances it starts
//! (current, uncertainty, outages: these need the simulator) and its command stop / resume.

use super::*;
use crate::args::pose_problem;

/// An error at key `key` of step `i`.
type StepErr<'a> = dyn Fn(&str, String) -> MissionError + 'a;

/// Validates step `i` (the previous one at `last_t`); returns it and whether it needs the
/// simulator (it changes the water or the instruments).
pub(super) fn step(
    ctx: &Ctx<'_>,
    i: usize,
    s: RawStep,
    duration_s: f64,
    last_t: f64,
    navigation: &NavigationSpec,
) -> Result<(Step, bool), MissionError> {
    let e = |key: &str, reason: String| ctx.err("step", Some(i), key, reason);
    check_time(&e, s.at_s, duration_s, last_t)?;
    let (goal, waypoints) = targets(&e, &s)?;
    let speed_m_s = s.speed_m_s.unwrap_or(0.2);
    if !(speed_m_s.is_finite() && (0.01..=2.0).contains(&speed_m_s)) {
        return Err(e(
            "speed_m_s",
            format!("{speed_m_s} must be a speed in [0.01, 2] m/s (the vehicle's top is ≈ 1.5)"),
        ));
    }
    let hold = hold_mask(&e, s.hold.as_deref())?;
    let mode = step_mode(
        &e,
        s.mode.as_deref(),
        hold,
        goal.is_some() || waypoints.is_some(),
    )?;
    if hold.is_some() && !matches!(mode, Some(StepMode::Select(Mode::Hold(_)))) {
        return Err(e("hold", "hold = [...] goes with mode = \"hold\"".into()));
    }
    if let Some(m) = &s.manual
        && (!finite(m) || m.iter().any(|x| x.abs() > 1.0))
    {
        return Err(e("manual", format!("{m:?}: each entry in -1..1")));
    }
    let (sensor_outage, needs_simulator) = disturbances(&e, &s, navigation)?;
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
    let step = Step {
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
    };
    Ok((step, needs_simulator))
}

/// `at_s` within the mission and not before the previous step.
fn check_time(
    e: &StepErr<'_>,
    at_s: f64,
    duration_s: f64,
    last_t: f64,
) -> Result<(), MissionError> {
    if !(at_s.is_finite() && at_s >= 0.0 && at_s <= duration_s) {
        return Err(e(
            "at_s",
            format!("{at_s} must be within 0..duration_s ({duration_s})"),
        ));
    }
    if at_s < last_t {
        return Err(e(
            "at_s",
            format!("{at_s} is before the previous step ({last_t}); steps go in time order"),
        ));
    }
    Ok(())
}

/// The goal or the waypoints (in radians), one of them at most, finite.
fn targets(e: &StepErr<'_>, s: &RawStep) -> Result<(Option<V6>, Option<Vec<V6>>), MissionError> {
    let goal = match (s.goal, s.goal_deg) {
        (Some(_), Some(_)) => {
            return Err(e("goal_deg", "give goal or goal_deg, not both".into()));
        }
        (g, gd) => g.or(gd.map(deg)),
    };
    let waypoints = match (&s.waypoints, &s.waypoints_deg) {
        (Some(_), Some(_)) => {
            return Err(e(
                "waypoints_deg",
                "give waypoints or waypoints_deg, not both".into(),
            ));
        }
        (w, wd) => w
            .clone()
            .or(wd.as_ref().map(|w| w.iter().copied().map(deg).collect())),
    };
    if goal.is_some() && waypoints.is_some() {
        return Err(e("waypoints", "give goal or waypoints, not both".into()));
    }
    let degrees = s.goal_deg.is_some();
    let given = s.goal.or(s.goal_deg);
    if let Some(why) = given.and_then(|g| pose_problem(&g, degrees)) {
        return Err(e(if degrees { "goal_deg" } else { "goal" }, why));
    }
    let wp_degrees = s.waypoints_deg.is_some();
    let wp_key = if wp_degrees {
        "waypoints_deg"
    } else {
        "waypoints"
    };
    if let Some(w) = s.waypoints.as_ref().or(s.waypoints_deg.as_ref()) {
        if w.is_empty() {
            return Err(e(wp_key, "at least one waypoint".into()));
        }
        if let Some((i, why)) = w
            .iter()
            .enumerate()
            .find_map(|(i, p)| pose_problem(p, wp_degrees).map(|why| (i, why)))
        {
            return Err(e(wp_key, format!("waypoint {}: {why}", i + 1)));
        }
    }
    Ok((goal, waypoints))
}

/// `hold = [DoF names]`: at least one.
fn hold_mask(e: &StepErr<'_>, names: Option<&[String]>) -> Result<Option<HoldMask>, MissionError> {
    let Some(names) = names else {
        return Ok(None);
    };
    let mut dofs = Vec::new();
    for n in names {
        dofs.push(n.parse::<Dof>().map_err(|x| e("hold", x.to_string()))?);
    }
    if dofs.is_empty() {
        return Err(e("hold", "name at least one DoF".into()));
    }
    Ok(Some(HoldMask::of(&dofs)))
}

/// The step's mode: as named, or `goal` when it has a target and names none.
fn step_mode(
    e: &StepErr<'_>,
    mode: Option<&str>,
    hold: Option<HoldMask>,
    has_target: bool,
) -> Result<Option<StepMode>, MissionError> {
    Ok(match mode {
        None if has_target => Some(StepMode::Goal),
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
            if !has_target {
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
    })
}

/// The current, uncertainty, link outage and sensor outage a step starts, checked; returns the
/// sensor outage and whether any of them needs the simulator.
fn disturbances(
    e: &StepErr<'_>,
    s: &RawStep,
    navigation: &NavigationSpec,
) -> Result<(Option<(SensorKind, f64)>, bool), MissionError> {
    let mut needs_simulator = false;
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
                super::super::nav_keys::sensor_outage_of(&o.sensor, o.s, navigation)
                    .map_err(|(key, reason)| e(key, reason))?,
            )
        }
    };
    Ok((sensor_outage, needs_simulator))
}
