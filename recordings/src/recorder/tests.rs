//! Tests of `recorder`.

use super::*;

#[test]
fn rerun_arg_parses() {
    assert_eq!(parse_rerun_arg("spawn"), Ok(SinkSpec::Spawn));
    assert_eq!(
        parse_rerun_arg("connect"),
        Ok(SinkSpec::Connect(DEFAULT_VIEWER_URL.into()))
    );
    assert_eq!(
        parse_rerun_arg("connect=rerun+http://127.0.0.1:9000/proxy"),
        Ok(SinkSpec::Connect(
            "rerun+http://127.0.0.1:9000/proxy".into()
        ))
    );
    assert!(parse_rerun_arg("viewer").is_err());
    assert!(parse_url("not a url").is_err());
    assert!(parse_url(DEFAULT_VIEWER_URL).is_ok());
}

#[test]
fn series_cover_the_layout() {
    let p = series_paths();
    assert_eq!(p.len(), SERIES);
    assert_eq!(p[2], "pose/z");
    assert_eq!(p[46], layout::SATURATION);
    assert_eq!(p[52], "nu/r");
    let f = Frame {
        goal: Some(tether_plant::Eta::new(1.0, 0.0, 10.0, 0.0, 0.0, 3.0)),
        eta: tether_plant::Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, -3.0),
        ..Frame::default()
    };
    let v = series_values(&f);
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
            age_s: [Some(0.01), Some(0.0), Some(0.05), None, Some(0.7)],
            usbl_ned_m: Some([0.1, -0.2, 10.0]),
            nis: [1.0, 3.0, 3.0, 1.0, 3.0, 3.0],
            ..crate::NavFrame::default()
        }),
        ..f
    };
    let v = series_values(&g);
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
    // Every series belongs to a group, in group order.
    let flat: Vec<String> = layout::SERIES_GROUPS
        .iter()
        .flat_map(|(e, _, _)| layout::flat_names(e).unwrap_or_default())
        .collect();
    assert_eq!(flat, p);
}
