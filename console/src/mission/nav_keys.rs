//! The mission keys `navigation` and `sensors`: what the autopilot flies on.

use std::path::Path;

use tether_autopilot::navigation::{NavigationKind, NavigationSpec};
use tether_plant::sensors::{SensorKind, SensorSuite};

/// The mission's `navigation` ("truth" | "ekf") and `sensors` (a suite name, or a sensors
/// file beside the mission): Err((key, reason)).
pub(super) fn navigation_of(
    navigation: &Option<String>,
    sensors: &Option<String>,
    mission: &Path,
) -> Result<NavigationSpec, (&'static str, String)> {
    let kind = match navigation.as_deref() {
        None => None,
        Some(n) => Some(NavigationKind::parse(n).ok_or_else(|| {
            (
                "navigation",
                format!("{n:?}: expected \"truth\" or \"ekf\""),
            )
        })?),
    };
    let suite = match sensors.as_deref() {
        None => None,
        Some(s) => {
            let beside = mission.parent().map(|d| d.join(s));
            let name = match beside {
                Some(b) if SensorSuite::builtin(s).is_none() && b.exists() => {
                    b.display().to_string()
                }
                _ => s.to_owned(),
            };
            Some(SensorSuite::load(&name).map_err(|e| ("sensors", e.to_string()))?)
        }
    };
    match (kind, suite) {
        (None | Some(NavigationKind::Truth), None) => Ok(NavigationSpec::truth()),
        (Some(NavigationKind::Truth), Some(_)) => Err((
            "sensors",
            "sensors go with navigation = \"ekf\" (the truth needs none)".into(),
        )),
        (None | Some(NavigationKind::Ekf), Some(suite)) => {
            NavigationSpec::ekf(suite).map_err(|e| ("sensors", e.to_string()))
        }
        (Some(NavigationKind::Ekf), None) => {
            NavigationSpec::ekf(SensorSuite::full()).map_err(|e| ("navigation", e.to_string()))
        }
    }
}

/// A step's `sensor_outage = { sensor, s }` against the mission's navigation: Err((key,
/// reason)).
pub(super) fn sensor_outage_of(
    sensor: &str,
    seconds: f64,
    navigation: &NavigationSpec,
) -> Result<(SensorKind, f64), (&'static str, String)> {
    let Some(kind) = SensorKind::parse(sensor) else {
        return Err((
            "sensor_outage.sensor",
            format!("{sensor:?}: expected depth, imu, compass, dvl or usbl"),
        ));
    };
    if !(seconds.is_finite() && (0.0..=3600.0).contains(&seconds)) {
        return Err(("sensor_outage.s", format!("{seconds}: seconds in 0..3600")));
    }
    if !navigation.suite.has(kind) {
        return Err((
            "sensor_outage.sensor",
            format!(
                "{sensor:?}: the vehicle has none (navigation {}; give navigation = \"ekf\" and a sensors suite with it)",
                navigation.label()
            ),
        ));
    }
    Ok((kind, seconds))
}

#[cfg(test)]
mod tests {
    use super::super::file::parse;
    use super::*;

    const NAV: &str = r#"
name = "n"
controller = "sliding-mode"
seed = 1
duration_s = 30.0
navigation = "ekf"
sensors = "no-position"

[[step]]
at_s = 0.0
mode = "station-keep"

[[step]]
at_s = 10.0
sensor_outage = { sensor = "dvl", s = 5.0 }

[[expect]]
at_s = 30.0
mode = "station-keep"
"#;

    #[test]
    fn navigation_keys_and_sensor_outages_are_validated_naming_the_key() {
        let m = parse(NAV, Path::new("n.toml")).unwrap();
        assert!(m.navigation.is_ekf());
        assert_eq!(m.navigation.suite.name, "no-position");
        assert_eq!(m.steps[1].sensor_outage, Some((SensorKind::Dvl, 5.0)));
        assert!(m.needs_simulator);
        let bad = |from: &str, to: &str| parse(&NAV.replace(from, to), Path::new("n.toml"));
        // The suite has no USBL to silence.
        let e = bad("sensor = \"dvl\"", "sensor = \"usbl\"").unwrap_err();
        assert!(
            e.key.contains("sensor_outage.sensor") && e.reason.contains("has none"),
            "{e}"
        );
        let e = bad("sensor = \"dvl\"", "sensor = \"sonar\"").unwrap_err();
        assert!(e.reason.contains("\"sonar\""), "{e}");
        let e = bad("s = 5.0", "s = -1.0").unwrap_err();
        assert!(e.key.contains("sensor_outage.s"), "{e}");
        let e = bad("navigation = \"ekf\"", "navigation = \"gps\"").unwrap_err();
        assert_eq!(e.key, "navigation", "{e}");
        let e = bad("navigation = \"ekf\"", "navigation = \"truth\"").unwrap_err();
        assert!(
            e.key == "sensors" && e.reason.contains("navigation = \"ekf\""),
            "{e}"
        );
        let e = bad("sensors = \"no-position\"", "sensors = \"missing.toml\"").unwrap_err();
        assert!(
            e.key == "sensors" && e.reason.contains("missing.toml"),
            "{e}"
        );
        // Without the keys: the truth, as before.
        let plain = NAV
            .replace("navigation = \"ekf\"\n", "")
            .replace("sensors = \"no-position\"\n", "")
            .replace(
                "sensor_outage = { sensor = \"dvl\", s = 5.0 }",
                "mode = \"station-keep\"",
            );
        let m = parse(&plain, Path::new("n.toml")).unwrap();
        assert!(!m.navigation.is_ekf());
    }
}
