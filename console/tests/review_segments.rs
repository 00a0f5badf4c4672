//! `tether review` by segments: a path mission's legs against the mission report, a replayed
//! pilot session's modes, and two step recordings side by side against `experiment compare`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use serde_json::Value;

mod common;

use common::repo;
use common::{ok_json, review, temp_dir, tether};

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn review_of_the_thesis_path_is_one_segment_per_leg_with_the_missions_cross_track() {
    let d = temp_dir("review-path");
    let rrd = d.join("path.rrd");
    let mission = ok_json(&tether(&[
        "run",
        &repo("missions/thesis-path-linear-current.toml"),
        "--rrd",
        rrd.to_str().unwrap(),
        "--json",
    ]));
    let r = review(&rrd);
    let segs = r["segments"].as_array().unwrap();
    let kinds: Vec<&str> = segs.iter().map(|s| s["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["path-leg", "path-leg", "path-leg", "hold"]);
    let legs = mission["metrics"]["paths"][0]["legs"].as_array().unwrap();
    assert_eq!(legs.len(), 3);
    for (s, l) in segs.iter().zip(legs) {
        let leg = &s["leg"];
        for key in ["rms_cross_track_m", "max_cross_track_m"] {
            let (a, b) = (f(&leg[key]), f(&l[key]));
            assert!((a - b).abs() < 1e-6, "{key}: review {a} vs mission {b}");
        }
        assert!((f(&s["t0_s"]) - f(&l["from_s"])).abs() < 1e-9);
        assert!((f(&s["t1_s"]) - f(&l["to_s"])).abs() < 1e-9);
        assert!((f(&leg["reference_speed_m_s"]) - 0.2).abs() < 1e-6, "{leg}");
        let along = f(&leg["along_track_speed_m_s"]);
        assert!((0.18..0.21).contains(&along), "along-track {along}");
    }
    // The corners are the mission's waypoints.
    let corner = segs[1]["leg"]["from_m"].as_array().unwrap();
    assert!((f(&corner[0]) - 5.0).abs() < 1e-6 && f(&corner[1]).abs() < 1e-6);
    // No goal steps out of the moving reference (it was 45 006 of them).
    assert!(r["steps"].as_array().unwrap().len() <= 3);
    let text = tether(&["review", rrd.to_str().unwrap()]);
    assert!(text.status.success());
    let lines = String::from_utf8_lossy(&text.stdout).lines().count();
    assert!(lines <= 40, "{lines} lines");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn review_of_a_replayed_pilot_session_is_one_segment_per_mode() {
    let d = temp_dir("review-session");
    let rrd = d.join("session.rrd");
    let out = tether(&[
        "pilot",
        "--headless",
        "--input",
        &repo("console/tests/data/session.jsonl"),
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = review(&rrd);
    let segs = r["segments"].as_array().unwrap();
    let modes: Vec<(&str, &str)> = segs
        .iter()
        .map(|s| (s["mode"].as_str().unwrap(), s["kind"].as_str().unwrap()))
        .collect();
    assert_eq!(
        modes,
        [
            ("disarmed", "manual"),
            ("manual", "manual"),
            ("station-keep", "hold"),
            ("depth-hold", "hold"),
            ("disarmed", "manual")
        ]
    );
    // Manual flight moved the vehicle; station keeping levelled it (a pitch step) and held.
    let manual = &segs[1]["manual"];
    assert!(f(&manual["distance_m"]) > 0.5, "{manual}");
    assert!((f(&segs[2]["t0_s"]) - 4.0).abs() < 0.011);
    let st = &segs[2]["steps"][0];
    assert_eq!(st["dof"], "pitch");
    assert!(f(&st["settling_time_s"]) < 10.0, "{st}");
    let hold = &segs[3]["hold"];
    assert!(f(&hold["max_abs_error"][2]) < 0.05, "depth held: {hold}");
    // --segment N details one, and a missing one is named.
    let one = tether(&["review", rrd.to_str().unwrap(), "--segment", "3"]);
    let text = String::from_utf8_lossy(&one.stdout);
    assert!(
        text.contains("segment 3: hold in mode station-keep"),
        "{text}"
    );
    let bad = tether(&["review", rrd.to_str().unwrap(), "--segment", "9"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("has segments 1..=5"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn review_of_two_step_recordings_gives_compares_step_table() {
    let d = temp_dir("review-compare");
    let mut files = Vec::new();
    for c in ["linear", "model-based"] {
        let rrd = d.join(format!("{c}.rrd"));
        let out = tether(&[
            "experiment",
            "step",
            "--controller",
            c,
            "--rrd",
            rrd.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        files.push(rrd.to_str().unwrap().to_owned());
    }
    let both = ok_json(&tether(&["review", "--json", &files[0], &files[1]]));
    let report = ok_json(&tether(&[
        "experiment",
        "compare",
        "--controllers",
        "linear,model-based",
        "--trials",
        "1",
        "--mc-seconds",
        "5",
        "--no-sweep",
        "--out",
        d.join("report").to_str().unwrap(),
        "--json",
    ]));
    for k in 0..2 {
        let segs = both["reviews"][k]["segments"].as_array().unwrap();
        assert_eq!(segs.len(), 6);
        for s in segs {
            let st = &s["steps"][0];
            let dof = st["dof"].as_str().unwrap();
            let want = &report["controllers"][k]["steps"][dof];
            for key in ["settling_time_s", "overshoot_pct"] {
                let (a, b) = (f(&st[key]), f(&want[key]));
                assert!(
                    (a - b).abs() < 1e-6,
                    "[{k}] {dof} {key}: review {a} vs compare {b}"
                );
            }
        }
    }
    let svg = d.join("cmp.svg");
    let out = tether(&[
        "review",
        &files[0],
        &files[1],
        "--plot",
        svg.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("[1]") && text.contains("[2]") && text.contains("surge"),
        "{text}"
    );
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(
        svg_text.matches("<path").count(),
        12,
        "six panels, two curves each"
    );
    std::fs::remove_dir_all(&d).unwrap();
}
