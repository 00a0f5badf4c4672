//! A mission's expectations checked against its logged samples: poses in windows, modes, arming,
//! thrust saturation, settling, cross-track error and the current estimate.

use super::*;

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

pub(super) fn check_all(
    m: &Mission,
    samples: &[Sample],
    paths: &[PathSeg],
    dt: f64,
) -> Vec<CheckResult> {
    let mut out = Vec::new();
    for (i, x) in m.expects.iter().enumerate() {
        let w = window_samples(x.window, samples);
        let mk =
            |key: &str, expected: String, got: String, error: String, json: Value, pass: bool| {
                CheckResult {
                    key: format!("expect[{i}].{key}"),
                    line: x.line,
                    window: x.window,
                    expected,
                    got,
                    error,
                    json,
                    pass,
                }
            };
        if w.is_empty() {
            out.push(mk(
                "window",
                "samples".into(),
                "none".into(),
                "-".into(),
                json!(null),
                false,
            ));
            continue;
        }
        if let Some((eta, tol)) = &x.eta {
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
            // The worst sample: largest error as a fraction of its tolerance.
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
            let pass = (0..6).all(|k| e[k].abs() <= tol[k]);
            out.push(mk(
                "eta",
                format!("{} ± {}", fmt6(eta), fmt6(tol)),
                format!("{} at {:.2} s", fmt_eta(&worst.1.eta), worst.1.t_s),
                fmt6(&e),
                json!({"expected": eta, "tolerance": tol, "got": worst.1.eta.as_slice(), "t_s": worst.1.t_s, "error": e}),
                pass,
            ));
        }
        if let Some(want) = &x.mode {
            let bad = w.iter().find(|s| !mode_matches(want, s.mode));
            let got = bad.unwrap_or(&w[w.len() - 1]);
            out.push(mk(
                "mode",
                want.clone(),
                format!("{} at {:.2} s", got.mode.name(), got.t_s),
                if bad.is_some() {
                    "differs".into()
                } else {
                    "-".into()
                },
                json!({"expected": want, "got": got.mode.name(), "t_s": got.t_s}),
                bad.is_none(),
            ));
        }
        if let Some(want) = x.armed {
            let bad = w.iter().find(|s| s.vehicle_armed != want);
            let got = bad.unwrap_or(&w[w.len() - 1]);
            out.push(mk(
                "armed",
                want.to_string(),
                format!("{} at {:.2} s", got.vehicle_armed, got.t_s),
                if bad.is_some() {
                    "differs".into()
                } else {
                    "-".into()
                },
                json!({"expected": want, "got": got.vehicle_armed, "t_s": got.t_s}),
                bad.is_none(),
            ));
        }
        if let Some(max) = x.max_thrust_saturation_s {
            let (from, to) = match x.window {
                Window::At(t) => (0.0, t),
                Window::Between(a, b) => (a, b),
            };
            let sat = samples
                .iter()
                .filter(|s| s.t_s >= from - 1e-9 && s.t_s <= to + 1e-9 && s.saturated > 0)
                .count() as f64
                * dt;
            out.push(mk(
                "max_thrust_saturation_s",
                format!("≤ {max:.2} s"),
                format!("{sat:.2} s"),
                format!("{:+.2} s", sat - max),
                json!({"expected_max_s": max, "got_s": sat}),
                sat <= max + 1e-9,
            ));
        }
        if let Some(want) = x.settled {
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
            out.push(mk(
                "settled",
                format!("{want} (moves ≤ {})", fmt6(&tol)),
                format!("{is} (moved {})", fmt6(&span)),
                "-".into(),
                json!({"expected": want, "got": is, "moved": span, "tolerance": tol}),
                is == want,
            ));
        }
        if let Some((want, tol)) = x.current_estimate {
            // The worst sample: the largest distance from the expected current.
            let worst = w
                .iter()
                .map(|s| {
                    let d = s.current_estimate_ned_m_s.map(|c| {
                        ((c[0] - want[0]).powi(2)
                            + (c[1] - want[1]).powi(2)
                            + (c[2] - want[2]).powi(2))
                        .sqrt()
                    });
                    (s, d)
                })
                .max_by(|a, b| {
                    a.1.unwrap_or(f64::INFINITY)
                        .total_cmp(&b.1.unwrap_or(f64::INFINITY))
                });
            if let Some((s, d)) = worst {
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
                out.push(mk(
                    "current_estimate_ned_m_s",
                    format!("({:.3}, {:.3}, {:.3}) ± {tol:.3} m/s", want[0], want[1], want[2]),
                    got,
                    d.map_or("-".into(), |d| format!("{d:.3} m/s")),
                    json!({"expected": want, "tolerance_m_s": tol, "got": s.current_estimate_ned_m_s, "t_s": s.t_s, "error_m_s": d}),
                    d.is_some_and(|d| d <= tol),
                ));
            }
        }
        if let Some(max) = x.max_cross_track_m {
            let t0 = w[0].t_s;
            let seg = paths.iter().rev().find(|p| p.at_s <= t0 + 1e-9);
            match seg {
                Some(p) => {
                    let got = w
                        .iter()
                        .map(|s| {
                            p.path
                                .cross_track_m(&Vector3::new(s.eta[0], s.eta[1], s.eta[2]))
                        })
                        .fold(0.0, f64::max);
                    out.push(mk(
                        "max_cross_track_m",
                        format!("≤ {max:.3} m"),
                        format!("{got:.3} m"),
                        format!("{:+.3} m", got - max),
                        json!({"expected_max_m": max, "got_m": got}),
                        got <= max,
                    ));
                }
                None => out.push(mk(
                    "max_cross_track_m",
                    format!("≤ {max:.3} m"),
                    "no waypoints before the window".into(),
                    "-".into(),
                    json!(null),
                    false,
                )),
            }
        }
    }
    out
}
