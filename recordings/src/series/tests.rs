//! Tests of `series` (moved from `recorder` and `layout`: `series_cover_the_layout`,
//! `the_groups_name_the_flat_series_in_order`).

use super::*;
use crate::layout;
use tether_plant::sensors::PerSensor;

#[test]
fn the_groups_name_the_flat_series_in_order() {
    let flat = flat_paths();
    assert_eq!(flat.len(), 138);
    assert_eq!(SERIES, 138);
    // The link's dropped sensor samples (issue #46), one per instrument.
    assert_eq!(flat[133], "link/samples_dropped/depth");
    assert_eq!(flat[137], "link/samples_dropped/usbl");
    assert_eq!(flat[107], nav_age(SensorKind::Depth));
    // Every instrument's age is logged, in SensorKind::ALL order.
    for (k, kind) in SensorKind::ALL.into_iter().enumerate() {
        assert_eq!(flat[107 + k], nav_age(kind));
    }
    assert_eq!(flat[125], "navigation/nis/usbl");
    // The umbilical's: the tension at the vehicle, then its pull NED.
    assert_eq!(flat[126], TETHER_TENSION);
    assert_eq!(flat[129], "tether/pull/z");
    // The battery's (issue #45): voltage, current, charge.
    assert_eq!(flat[130], "battery/voltage");
    assert_eq!(flat[132], "battery/charge");
    assert_eq!(flat[83], "navigation/estimate/x");
    assert_eq!(flat[106], "navigation/nees/velocity");
    assert_eq!(flat[64], SATURATION_MASK);
    assert_eq!(flat[65], "controller/integral/surge");
    assert_eq!(flat[82], "controller/feedback/N");
    assert_eq!(flat[2], layout::pose(2));
    assert_eq!(flat[17], layout::error(5));
    assert_eq!(flat[29], layout::tau_achieved(5));
    assert_eq!(flat[45], layout::pwm(7));
    assert_eq!(flat[46], SATURATION);
    assert_eq!(flat[52], layout::nu(5));
    assert_eq!(flat[60], layout::disturbance(5));
    assert_eq!(flat[63], layout::current_estimate(2));
    assert_eq!(flat_names("pose/z"), None);
    assert!(SERIES_GROUPS.iter().all(|g| g.len() <= MAX_GROUP));
    // Entities are unique, and a legend has one label per series.
    for (i, g) in SERIES_GROUPS.iter().enumerate() {
        assert_eq!(group(g.entity).map(|h| h.entity), Some(g.entity), "{i}");
        assert_eq!(g.legend_labels().len(), g.len(), "{}", g.entity);
    }
    assert_eq!(
        group("tau/commanded").unwrap().legend_labels()[0],
        "X commanded"
    );
    assert_eq!(group("goal/position").unwrap().legend_labels()[2], "goal z");
}

#[test]
fn series_cover_the_layout() {
    let p = flat_paths();
    assert_eq!(p.len(), SERIES);
    assert_eq!(p[2], "pose/z");
    assert_eq!(p[46], SATURATION);
    assert_eq!(p[52], "nu/r");
    let f = Frame {
        goal: Some(tether_plant::Eta::new(1.0, 0.0, 10.0, 0.0, 0.0, 3.0)),
        eta: tether_plant::Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, -3.0),
        ..Frame::default()
    };
    let v = flat_values(&f);
    assert_eq!(v.len(), SERIES);
    assert_eq!(v[12], Some(1.0));
    assert!((v[17].unwrap() - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
    // No navigation series without a filter; with one, estimate − truth, wrapped.
    assert!(v[83..].iter().all(Option::is_none));
    assert_eq!(p[83], "navigation/estimate/x");
    assert_eq!(p[94], "navigation/error/yaw");
    assert_eq!(p[106], "navigation/nees/velocity");
    let g = Frame {
        navigation: Some(crate::NavFrame {
            eta_hat: [0.1, 0.0, 10.0, 0.0, 0.0, 3.1],
            sigma: [0.02; 6],
            current_ned_m_s: [0.3, 0.0, 0.0],
            nees: [2.0, 3.0, 4.0],
            age_s: PerSensor {
                depth: Some(0.01),
                imu: Some(0.0),
                compass: Some(0.05),
                dvl: None,
                usbl: Some(0.7),
            },
            usbl_ned_m: Some([0.1, -0.2, 10.0]),
            nis: [1.0, 3.0, 3.0, 1.0, 3.0, 3.0],
            ..crate::NavFrame::default()
        }),
        ..f
    };
    let v = flat_values(&g);
    // The ages of the fitted instruments, the reading delivered, the NIS at tick 0 (10 Hz).
    assert_eq!(p[110], "navigation/age/dvl");
    assert_eq!((v[107], v[110], v[111]), (Some(0.01), None, Some(0.7)));
    assert_eq!(p[118], "navigation/sample/usbl/y");
    assert_eq!((v[112], v[118]), (None, Some(-0.2)));
    assert_eq!(
        (p[121].as_str(), v[121]),
        ("navigation/nis/gyro", Some(3.0))
    );
    assert!((v[89].unwrap() - 0.1).abs() < 1e-12);
    assert!((v[94].unwrap() - (6.1 - std::f64::consts::TAU)).abs() < 1e-12);
    assert_eq!(v[101], Some(0.3));
    assert_eq!(v[106], Some(4.0));
    // Off the 10 Hz ticks the controller's internals and the NIS are not logged.
    let h = Frame {
        tick: 3,
        integral_body: Some([1.0; 6]),
        ..g
    };
    let v = flat_values(&h);
    assert!(v[65..83].iter().all(Option::is_none));
    assert!(v[120..].iter().all(Option::is_none));
    let v = flat_values(&Frame { tick: 10, ..h });
    assert_eq!(v[65], Some(1.0));
    assert_eq!(v[120], Some(1.0));
}
