//! `[[expect]]`: its window, the pose and tolerance it expects, and the other checks (mode,
//! armed, saturation, settling, cross-track, current estimate), at least one of them.

use super::*;
use crate::args::pose_problem;

/// An error at key `key` of expectation `i`.
type ExpectErr<'a> = dyn Fn(&str, String) -> MissionError + 'a;

/// Validates expectation `i`.
pub(super) fn expect(
    ctx: &Ctx<'_>,
    i: usize,
    x: RawExpect,
    duration_s: f64,
) -> Result<Expect, MissionError> {
    let e = |key: &str, reason: String| ctx.err("expect", Some(i), key, reason);
    let window = window(&e, &x, duration_s)?;
    let (eta, settle_tolerance) = pose(&e, &x)?;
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
    let current_estimate = current_estimate(&e, &x)?;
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
    Ok(ex)
}

/// `at_s`, or `from_s` and `to_s`, within the mission.
fn window(e: &ExpectErr<'_>, x: &RawExpect, duration_s: f64) -> Result<Window, MissionError> {
    let in_range = |t: f64| t.is_finite() && (0.0..=duration_s).contains(&t);
    match (x.at_s, x.from_s, x.to_s) {
        (Some(t), None, None) if in_range(t) => Ok(Window::At(t)),
        (None, Some(a), Some(b)) if in_range(a) && in_range(b) && a <= b => {
            Ok(Window::Between(a, b))
        }
        (Some(t), None, None) => Err(e(
            "at_s",
            format!("{t} must be within 0..duration_s ({duration_s})"),
        )),
        (None, Some(a), Some(b)) => Err(e(
            if in_range(a) { "to_s" } else { "from_s" },
            format!(
                "[from_s {a}, to_s {b}] must be an interval within 0..duration_s ({duration_s})"
            ),
        )),
        _ => Err(e("at_s", "give at_s, or both from_s and to_s".into())),
    }
}

/// (pose, tolerance) expected, and the tolerance of `settled` without a pose.
type ExpectedPose = (Option<(V6, V6)>, Option<V6>);

/// The pose expected with its tolerance (radians inside), and the tolerance of `settled` when
/// it is given without a pose (how far the pose may move).
fn pose(e: &ExpectErr<'_>, x: &RawExpect) -> Result<ExpectedPose, MissionError> {
    let eta_key = if x.eta_deg.is_some() {
        "eta_deg"
    } else {
        "eta"
    };
    let eta = match (x.eta, x.eta_deg) {
        (Some(_), Some(_)) => return Err(e("eta_deg", "give eta or eta_deg, not both".into())),
        (a, b) => {
            let given = a.or(b);
            if let Some(why) = given.and_then(|p| pose_problem(&p, b.is_some())) {
                return Err(e(eta_key, why));
            }
            a.or(b.map(deg))
        }
    };
    let tolerance_key = if x.tolerance_deg.is_some() {
        "tolerance_deg"
    } else {
        "tolerance"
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
        return Err(e(tolerance_key, format!("{t:?}: each >= 0")));
    }
    let eta = match (eta, tolerance) {
        (Some(v), Some(t)) => Some((v, t)),
        (Some(_), None) => return Err(e("tolerance", "eta needs a tolerance".into())),
        (None, _) => None,
    };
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
    Ok((eta, settle_tolerance))
}

/// The current estimate expected and its tolerance (0.05 m/s unless given).
fn current_estimate(
    e: &ExpectErr<'_>,
    x: &RawExpect,
) -> Result<Option<([f64; 3], f64)>, MissionError> {
    match (x.current_estimate_ned_m_s, x.current_estimate_tolerance_m_s) {
        (Some(c), tol) => {
            if !c.iter().all(|v| v.is_finite()) {
                return Err(e(
                    "current_estimate_ned_m_s",
                    format!("{c:?}: expected three finite numbers"),
                ));
            }
            Ok(Some((c, tol.unwrap_or(0.05))))
        }
        (None, Some(_)) => Err(e(
            "current_estimate_tolerance_m_s",
            "given without current_estimate_ned_m_s".into(),
        )),
        (None, None) => Ok(None),
    }
}
