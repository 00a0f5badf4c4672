//! Issue #33's umbilical through the binary: a tethered mission drawn in the recording (read
//! back by rerun-sdk, an independent reader) and its load reviewed per span; the experiments'
//! `--tether`; the refusals of a cable where there is no simulator to carry it.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use common::{ok_json, review, run_peer, temp_dir, tether};

fn mission() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../missions/station-keep-on-fathom-tether.toml"
    )
    .to_owned()
}

#[test]
fn a_tethered_mission_draws_its_cable_and_review_reports_the_load_per_span() {
    let dir = temp_dir("umbilical-mission");
    let rrd = dir.join("sk.rrd");
    let rrd_s = rrd.to_str().unwrap();
    let report = ok_json(&tether(&["run", &mission(), "--rrd", rrd_s, "--json"]));
    let metrics = &report["metrics"];
    let pull = metrics["tether"]["mean_pull_n"].as_f64().unwrap();
    assert!((1.0..3.0).contains(&pull), "{metrics}");
    let r = review(&rrd);
    let load = &r["tether"];
    let spans = load["spans"].as_array().unwrap();
    // 50 m of Fathom in 2.5 m segments: 20 spans, the first at the vehicle.
    assert_eq!(spans.len(), 20, "{load}");
    assert_eq!(spans[0]["span"], 1);
    let mean = load["mean_tension_n"].as_f64().unwrap();
    assert!(
        (mean - pull).abs() < 1e-9,
        "review {mean} N vs the run's {pull} N"
    );
    for s in spans {
        let (m, x) = (s["mean_n"].as_f64().unwrap(), s["max_n"].as_f64().unwrap());
        assert!(m > 0.5 && m <= x && x < 20.0, "{s}");
    }
    // rerun-sdk reads the same recording: the cable's line strip, the tension at 100 Hz and the
    // spans at 10 Hz, the last tension what review read.
    let py = run_peer(
        "rrd_check.py",
        &[
            rrd_s,
            "/tether/tension",
            "/tether/spans#0",
            "/tether/pull#1",
        ],
    );
    let entities = py["entities"].to_string();
    assert!(entities.contains("\"/world/tether\""), "{entities}");
    assert_eq!(py["rows"]["/tether/tension"], 18_001, "{py}");
    let span_rows = py["rows"]["/tether/spans#0"].as_u64().unwrap();
    assert!((1800..=1802).contains(&span_rows), "{py}");
    // The cross current (NED +y) pulls the cable, and the vehicle with it, to +y.
    assert!(
        py["final"]["/tether/pull#1"].as_f64().unwrap() > 0.5,
        "{py}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn station_keeping_reports_the_cables_pull_and_a_cable_out_of_reach_is_named() {
    let out = ok_json(&tether(&[
        "experiment",
        "station-keep",
        "--controller",
        "sliding-mode",
        "--horizontal-current",
        "0.3",
        "--tether",
        "fathom:25",
        "--trials",
        "2",
        "--json",
    ]));
    for t in out["trials"].as_array().unwrap() {
        let c: Vec<f64> = t["current_ned_m_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((c[0].hypot(c[1]) - 0.3).abs() < 1e-12 && c[2] == 0.0, "{t}");
        assert!(t["mean_tether_pull_n"].as_f64().unwrap() > 0.1, "{t}");
        assert!(t["passed"].as_bool().unwrap(), "{t}");
    }
    // The default anchor is the surface above the thesis start, 10 m up: 5 m cannot reach it.
    let short = tether(&[
        "experiment",
        "station-keep",
        "--tether",
        "fathom:5",
        "--trials",
        "1",
    ]);
    let err = String::from_utf8_lossy(&short.stderr);
    assert!(!short.status.success());
    assert!(
        err.contains("--tether") && err.contains("10.0 m from the attachment point"),
        "{err}"
    );
    let high = tether(&[
        "experiment",
        "step",
        "--tether-anchor",
        "0,0,-50",
        "--check-args",
    ]);
    assert_eq!(high.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&high.stderr).contains("--tether-anchor"),
        "{}",
        String::from_utf8_lossy(&high.stderr)
    );
}

#[test]
fn a_cable_is_refused_where_no_simulator_carries_it() {
    let pilot = tether(&[
        "pilot",
        "--headless",
        "--link",
        "zenoh:rov1",
        "--tether",
        "fathom:20",
        "--check-args",
    ]);
    let err = String::from_utf8_lossy(&pilot.stderr);
    assert_eq!(pilot.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--tether fathom:20") && err.contains("tether sim --tether"),
        "{err}"
    );
    let run = tether(&["run", &mission(), "--link", "zenoh:rov1", "--check-args"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("a tether is the embedded simulator's"),
        "{err}"
    );
}

#[test]
fn shards_with_and_without_a_cable_do_not_merge() {
    let dir = temp_dir("umbilical-shards");
    let part = |k: usize, cable: &str| {
        let out = dir.join(format!("part-{k}.json")).display().to_string();
        let args = [
            "experiment",
            "montecarlo",
            "--scenario",
            "current",
            "--trials",
            "2",
            "--seconds",
            "5",
            "--shard",
            &format!("{k}/2"),
            "--out",
            &out,
            "--tether",
            cable,
        ];
        let run = tether(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        out
    };
    let (a, b) = (part(1, "fathom:25"), part(2, "none"));
    let merged = tether(&["experiment", "merge", &a, &b]);
    let err = String::from_utf8_lossy(&merged.stderr);
    assert_eq!(merged.status.code(), Some(2), "{err}");
    assert!(err.contains("tether"), "the mismatch is named: {err}");
    // The same cable on both: they merge.
    let b = part(2, "fathom:25");
    ok_json(&tether(&["experiment", "merge", &a, &b, "--json"]));
    std::fs::remove_dir_all(&dir).unwrap();
}
