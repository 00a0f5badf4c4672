//! Tests of `file`.

use super::*;

const GOOD: &str = r#"
name = "t"
controller = "model-based"
seed = 1
duration_s = 60.0
eta0_deg = [0.0, 0.0, 10.0, 0.0, 0.0, 90.0]

[[step]]
at_s = 0.0
mode = "station-keep"

[[step]]
at_s = 5.0
goal_deg = [2.0, 0.0, 10.0, 0.0, 0.0, 45.0]
current = [0.1, 0.0, 0.0]

[[expect]]
at_s = 30.0
eta = [2.0, 0.0, 10.0, 0.0, 0.0, 0.7853981633974483]
tolerance = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02]
"#;

fn parse_str(text: &str) -> Result<Mission, MissionError> {
    parse(text, Path::new("m.toml"))
}

#[test]
fn degrees_are_converted_and_goals_imply_goal_mode() {
    let m = parse_str(GOOD).unwrap();
    assert!((m.eta0[5] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(m.eta0[2], 10.0, "positions stay in metres");
    assert_eq!(m.steps[1].mode, Some(StepMode::Goal));
    assert!((m.steps[1].goal.unwrap()[5] - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    assert!(m.needs_simulator);
    assert_eq!(m.link, LinkSpec::Sim);
}

#[test]
fn errors_name_file_line_key_and_reason() {
    let e = parse_str(&GOOD.replace(
        "mode = \"station-keep\"",
        "mode = \"station-keep\"\nspeed = 1",
    ))
    .unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("m.toml", Some(11)));
    assert!(
        e.key.contains("step[0]") && e.reason.contains("unknown field `speed`"),
        "{e}"
    );

    let e = parse_str(&GOOD.replace("mode = \"station-keep\"", "mode = \"hover\"")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "m.toml:10: step[0].mode: \"hover\": expected disarm, manual, stabilise, depth-hold, station-keep, hold or goal"
    );

    let e = parse_str(&GOOD.replace("at_s = 30.0", "at_s = 90.0")).unwrap_err();
    assert_eq!(e.line, Some(18));
    assert_eq!(e.key, "expect[0].at_s");

    let e = parse_str(&GOOD.replace("tolerance = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02]\n", ""))
        .unwrap_err();
    assert_eq!(e.key, "expect[0].tolerance");

    let e = parse_str(&GOOD.replace(
        "goal_deg = [2.0, 0.0, 10.0, 0.0, 0.0, 45.0]",
        "goal_deg = [2.0, 0.0]",
    ))
    .unwrap_err();
    assert!(e.key.contains("goal_deg") && e.line == Some(14), "{e}");

    let e = parse_str(&GOOD.replace("controller = \"model-based\"", "controller = \"fuzzy\""))
        .unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("controller", Some(3)));

    // A huge duration is refused, not allocated for.
    let e = parse_str(&GOOD.replace("duration_s = 60.0", "duration_s = 1e12")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "m.toml:5: duration_s: 1000000000000 must be a time in (0, 86400] s"
    );
}
