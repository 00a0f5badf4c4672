//! Tests of `segments`.

use super::*;
use tether_autopilot::reference::PathReference;

fn sample(t_s: f64, eta: Eta, goal: Option<Eta>) -> Sample {
    Sample {
        nav_error: None,
        t_s,
        eta,
        goal,
        saturated: 0,
    }
}

#[test]
fn a_moving_reference_is_legs_not_thousands_of_steps() {
    let start = Eta::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
    let path = PathReference::new(
        vec![
            start,
            Eta::new(5.0, 0.0, 10.0, 0.0, 0.0, 0.0),
            Eta::new(5.0, 5.0, 10.0, 0.0, 0.0, 0.0),
            Eta::new(0.0, 5.0, 10.0, 0.0, 0.0, 0.0),
        ],
        0.3,
    );
    // The vehicle trails the reference 0.1 m to the side; 100 Hz samples.
    let s: Vec<Sample> = (0..9000)
        .map(|k| {
            let t = k as f64 * 0.01;
            let g = path.at(t).eta_d;
            let mut eta = g;
            eta[2] += 0.1;
            sample(t, eta, Some(g))
        })
        .collect();
    let seg = segments(&s, Some("manual"), &[(0.0, "goal".to_owned())]);
    let kinds: Vec<SegmentKind> = seg.iter().map(|x| x.kind).collect();
    assert_eq!(
        kinds,
        [
            SegmentKind::PathLeg,
            SegmentKind::PathLeg,
            SegmentKind::PathLeg,
            SegmentKind::Hold
        ]
    );
    for (k, x) in seg[..3].iter().enumerate() {
        let l = x.leg.as_ref().unwrap();
        assert_eq!((l.leg, l.legs), (k + 1, 3));
        assert!((l.max_cross_track_m - 0.1).abs() < 1e-9, "{l:?}");
        assert!((l.reference_speed_m_s - 0.3).abs() < 1e-3, "{l:?}");
        assert!((l.along_track_speed_m_s - 0.3).abs() < 1e-3, "{l:?}");
    }
    // The corners are the waypoints (5 m / 0.3 m/s is not a whole number of ticks).
    let l2 = seg[1].leg.as_ref().unwrap();
    assert!(
        (l2.from_m[0] - 5.0).abs() < 1e-9 && l2.from_m[1].abs() < 1e-9,
        "{l2:?}"
    );
    assert!((l2.to_m[1] - 5.0).abs() < 1e-9, "{l2:?}");
    // Leg windows follow the reference's leg times.
    assert!((seg[1].t0_s - 5.0 / 0.3).abs() < 0.011, "{}", seg[1].t0_s);
    assert!(seg[3].hold.as_ref().unwrap().max_position_error_m - 0.1 < 1e-9);
}

#[test]
fn goal_steps_and_holds_by_mode() {
    let at = |z: f64| Eta::new(0.0, 0.0, z, 0.0, 0.0, 0.0);
    let mut s = Vec::new();
    for k in 0..300 {
        let t = k as f64 * 0.1;
        let (eta, goal) = if t < 10.0 {
            (at(10.0), None)
        } else if t < 20.0 {
            (at(10.0), Some(at(10.0)))
        } else {
            (at(10.0 + (t - 20.0) / 10.0), Some(at(11.0)))
        };
        s.push(sample(t, eta, goal));
    }
    let modes = [(10.0, "station-keep".to_owned()), (20.0, "goal".to_owned())];
    let seg = segments(&s, Some("manual"), &modes);
    let kinds: Vec<(SegmentKind, &str)> = seg.iter().map(|x| (x.kind, x.mode.as_str())).collect();
    assert_eq!(
        kinds,
        [
            (SegmentKind::Manual, "manual"),
            (SegmentKind::Hold, "station-keep"),
            (SegmentKind::Step, "goal")
        ]
    );
    assert_eq!(seg[2].steps.len(), 1);
    assert_eq!(seg[2].steps[0].dof, tether_plant::Dof::Heave);
    assert!((seg[1].t1_s - 20.0).abs() < 1e-9);
}

#[test]
fn mode_changes_are_read_from_the_event_texts() {
    let (first, ch) = mode_changes([
        (0.5, "mode disarmed → manual"),
        (1.0, "gamepad connected"),
        (4.0, "mode manual → goal: 3 waypoints"),
    ]);
    assert_eq!(first.as_deref(), Some("disarmed"));
    assert_eq!(ch, [(0.5, "manual".to_owned()), (4.0, "goal".to_owned())]);
}
