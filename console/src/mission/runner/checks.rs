//! A mission's expectations checked against its logged samples: poses in windows, modes, arming,
//! thrust saturation, settling, cross-track error and the current estimate.

use super::*;
use crate::mission::file::Expect;

pub(super) const DOF_TOL_DEFAULT: [f64; 6] = [0.02, 0.02, 0.02, 0.01, 0.01, 0.01];

/// a − b per DoF, angles wrapped.
pub(super) fn err6(a: &Eta, b: &[f64; 6]) -> [f64; 6] {
    pose_error(a, &Eta::from(*b), &HoldMask::ALL).into()
}

pub(super) fn fmt_eta(v: &Eta) -> String {
    fmt6(&(*v).into())
}

pub(super) fn fmt6(v: &[f64; 6]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

pub(super) fn window_samples(w: Window, samples: &[Sample]) -> &[Sample] {
    let eps = 1e-9;
    match w {
        Window::At(t) => {
            // No sample at or after t (the run ended or was stopped before): an empty window,
            // which fails its check.
            let i = samples
                .iter()
                .position(|s| s.t_s >= t - eps)
                .unwrap_or(samples.len());
            &samples[i..(i + 1).min(samples.len())]
        }
        Window::Between(a, b) => {
            let i = samples.partition_point(|s| s.t_s < a - eps);
            let j = samples.partition_point(|s| s.t_s <= b + eps);
            &samples[i..j.max(i)]
        }
    }
}

pub(super) fn mode_matches(want: &str, m: Mode) -> bool {
    want == m.name() || (want == "hold" && matches!(m, Mode::Hold(_)))
}

/// One check of an expectation, before it is named and placed.
struct Outcome {
    key: &'static str,
    expected: String,
    got: String,
    error: String,
    json: Value,
    pass: bool,
}

/// "differs" when a sample broke the expectation, "-" otherwise.
fn differs(bad: bool) -> String {
    if bad { "differs".into() } else { "-".into() }
}

pub(super) fn check_all(
    m: &Mission,
    samples: &[Sample],
    paths: &[PathSeg],
    dt: f64,
) -> Vec<CheckResult> {
    let mut out = Vec::new();
    for (i, x) in m.expects.iter().enumerate() {
        let w = window_samples(x.window, samples);
        let outcomes = if w.is_empty() {
            vec![Outcome {
                key: "window",
                expected: "samples".into(),
                got: "none".into(),
                error: "-".into(),
                json: json!(null),
                pass: false,
            }]
        } else {
            [
                x.eta
                    .map(|(eta, tol)| pose_check(x, &eta, &tol, samples, w)),
                x.mode.as_deref().map(|want| mode_check(want, w)),
                x.armed.map(|want| armed_check(want, w)),
                x.max_thrust_saturation_s
                    .map(|max| saturation_check(x.window, max, samples, dt)),
                x.settled.map(|want| settled_check(x, want, samples, w)),
                x.current_estimate
                    .and_then(|(want, tol)| current_check(want, tol, w)),
                x.max_cross_track_m
                    .map(|max| cross_track_check(max, paths, w)),
            ]
            .into_iter()
            .flatten()
            .collect()
        };
        out.extend(outcomes.into_iter().map(|o| CheckResult {
            key: format!("expect[{i}].{}", o.key),
            line: x.line,
            window: x.window,
            expected: o.expected,
            got: o.got,
            error: o.error,
            json: o.json,
            pass: o.pass,
        }));
    }
    out
}

/// The pose (relative to the first sample's with `relative`) within its tolerance at every
/// sample of the window; reports the worst sample (largest error as a fraction of tolerance).
fn pose_check(
    x: &Expect,
    eta: &[f64; 6],
    tol: &[f64; 6],
    samples: &[Sample],
    w: &[Sample],
) -> Outcome {
    let start = samples.first().map_or(Eta::zeros(), |s| s.eta);
    let eta: &[f64; 6] = &if x.relative {
        std::array::from_fn(|k| {
            let v = start[k] + eta[k];
            if k >= 3 {
                tether_plant::kinematics::wrap_angle(v)
            } else {
                v
            }
        })
    } else {
        *eta
    };
    let mut worst = (f64::NEG_INFINITY, w[0]);
    for s in w {
        let e = err6(&s.eta, eta);
        let r = (0..6)
            .map(|k| {
                if tol[k] > 0.0 {
                    e[k].abs() / tol[k]
                } else if e[k] == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                }
            })
            .fold(f64::NEG_INFINITY, f64::max);
        if r > worst.0 {
            worst = (r, *s);
        }
    }
    let e = err6(&worst.1.eta, eta);
    Outcome {
        key: "eta",
        expected: format!("{} ± {}", fmt6(eta), fmt6(tol)),
        got: format!("{} at {:.2} s", fmt_eta(&worst.1.eta), worst.1.t_s),
        error: fmt6(&e),
        json: json!({"expected": eta, "tolerance": tol, "got": worst.1.eta.as_slice(), "t_s": worst.1.t_s, "error": e}),
        pass: (0..6).all(|k| e[k].abs() <= tol[k]),
    }
}

/// The mode at every sample of the window.
fn mode_check(want: &str, w: &[Sample]) -> Outcome {
    let bad = w.iter().find(|s| !mode_matches(want, s.mode));
    let got = bad.unwrap_or(&w[w.len() - 1]);
    Outcome {
        key: "mode",
        expected: want.to_owned(),
        got: format!("{} at {:.2} s", got.mode.name(), got.t_s),
        error: differs(bad.is_some()),
        json: json!({"expected": want, "got": got.mode.name(), "t_s": got.t_s}),
        pass: bad.is_none(),
    }
}

/// Armed (or not) at every sample of the window.
fn armed_check(want: bool, w: &[Sample]) -> Outcome {
    let bad = w.iter().find(|s| s.vehicle_armed != want);
    let got = bad.unwrap_or(&w[w.len() - 1]);
    Outcome {
        key: "armed",
        expected: want.to_string(),
        got: format!("{} at {:.2} s", got.vehicle_armed, got.t_s),
        error: differs(bad.is_some()),
        json: json!({"expected": want, "got": got.vehicle_armed, "t_s": got.t_s}),
        pass: bad.is_none(),
    }
}

/// Seconds with a thruster saturated, up to `at_s` (from the start) or over the window.
fn saturation_check(window: Window, max: f64, samples: &[Sample], dt: f64) -> Outcome {
    let (from, to) = match window {
        Window::At(t) => (0.0, t),
        Window::Between(a, b) => (a, b),
    };
    let sat = samples
        .iter()
        .filter(|s| s.t_s >= from - 1e-9 && s.t_s <= to + 1e-9 && s.saturated > 0)
        .count() as f64
        * dt;
    Outcome {
        key: "max_thrust_saturation_s",
        expected: format!("≤ {max:.2} s"),
        got: format!("{sat:.2} s"),
        error: format!("{:+.2} s", sat - max),
        json: json!({"expected_max_s": max, "got_s": sat}),
        pass: sat <= max + 1e-9,
    }
}

/// Settled: the pose moved less than the tolerance over the window (the 5 s before `at_s`).
fn settled_check(x: &Expect, want: bool, samples: &[Sample], w: &[Sample]) -> Outcome {
    let ws = match x.window {
        Window::At(t) => window_samples(Window::Between((t - 5.0).max(0.0), t), samples),
        Window::Between(..) => w,
    };
    let tol = x
        .eta
        .map(|(_, t)| t)
        .or(x.settle_tolerance)
        .unwrap_or(DOF_TOL_DEFAULT);
    let mut span = [0.0_f64; 6];
    for s in ws {
        let e = err6(&s.eta, &ws[0].eta.into());
        for k in 0..6 {
            span[k] = span[k].max(e[k].abs());
        }
    }
    let is = (0..6).all(|k| span[k] <= tol[k]);
    Outcome {
        key: "settled",
        expected: format!("{want} (moves ≤ {})", fmt6(&tol)),
        got: format!("{is} (moved {})", fmt6(&span)),
        error: "-".into(),
        json: json!({"expected": want, "got": is, "moved": span, "tolerance": tol}),
        pass: is == want,
    }
}

/// The observer's current estimate within `tol` of `want` at every sample; reports the worst.
fn current_check(want: [f64; 3], tol: f64, w: &[Sample]) -> Option<Outcome> {
    let (s, d) = w
        .iter()
        .map(|s| {
            let d = s.current_estimate_ned_m_s.map(|c| {
                ((c[0] - want[0]).powi(2) + (c[1] - want[1]).powi(2) + (c[2] - want[2]).powi(2))
                    .sqrt()
            });
            (s, d)
        })
        .max_by(|a, b| {
            a.1.unwrap_or(f64::INFINITY)
                .total_cmp(&b.1.unwrap_or(f64::INFINITY))
        })?;
    let got = match s.current_estimate_ned_m_s {
        Some(c) => format!(
            "({:.3}, {:.3}, {:.3}) m/s at {:.2} s",
            c[0], c[1], c[2], s.t_s
        ),
        None => format!(
            "no estimate at {:.2} s (the controller has no observer: use model-based-dob)",
            s.t_s
        ),
    };
    Some(Outcome {
        key: "current_estimate_ned_m_s",
        expected: format!(
            "({:.3}, {:.3}, {:.3}) ± {tol:.3} m/s",
            want[0], want[1], want[2]
        ),
        got,
        error: d.map_or("-".into(), |d| format!("{d:.3} m/s")),
        json: json!({"expected": want, "tolerance_m_s": tol, "got": s.current_estimate_ned_m_s, "t_s": s.t_s, "error_m_s": d}),
        pass: d.is_some_and(|d| d <= tol),
    })
}

/// The largest distance from the path of the waypoints in force at the window's start.
fn cross_track_check(max: f64, paths: &[PathSeg], w: &[Sample]) -> Outcome {
    let t0 = w[0].t_s;
    let Some(p) = paths.iter().rev().find(|p| p.at_s <= t0 + 1e-9) else {
        return Outcome {
            key: "max_cross_track_m",
            expected: format!("≤ {max:.3} m"),
            got: "no waypoints before the window".into(),
            error: "-".into(),
            json: json!(null),
            pass: false,
        };
    };
    let got = w
        .iter()
        .map(|s| {
            p.path
                .cross_track_m(&Vector3::new(s.eta[0], s.eta[1], s.eta[2]))
        })
        .fold(0.0, f64::max);
    Outcome {
        key: "max_cross_track_m",
        expected: format!("≤ {max:.3} m"),
        got: format!("{got:.3} m"),
        error: format!("{:+.3} m", got - max),
        json: json!({"expected_max_m": max, "got_m": got}),
        pass: got <= max,
    }
}
