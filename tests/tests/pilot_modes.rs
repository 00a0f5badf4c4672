//! The pilot's holds in closed loop, as ArduSub pilots fly them: the heading held in surge
//! through a cross current (the thesis vehicle is directionally unstable in surge), the yaw stick
//! as a turn rate, the throttle as a climb rate, station keeping flown by the sticks — each
//! released where the motion stopped, with no bounce back; and bumpless entries at speed.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{Vector3, Vector6};
use tether_autopilot::modes::{Mode, ModeEvent};
use tether_autopilot::pilot::{Autopilot, Measurement};
use tether_autopilot::sticks::PilotLimits;
use tether_autopilot::{AllocationMethod, ControllerKind, ControllerSpec};
use tether_plant::kinematics::wrap_angle;
use tether_plant::simulator::{Actuation, Simulator};
use tether_plant::{Environment, Params, State};

const DT: f64 = 0.01;

/// The console's loop in lock-step: the autopilot on the plant's truth at 100 Hz, the plant at
/// 1 kHz.
struct Rig {
    sim: Simulator,
    ap: Autopilot,
    substeps: usize,
}

impl Rig {
    fn new(kind: ControllerKind, current: Vector3<f64>, told: bool) -> Rig {
        let plant = Params::bluerov2_heavy();
        let eta0 = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
        let sim = Simulator::new(
            plant.clone(),
            Environment::with_current(current),
            State::at_rest(&eta0),
            0.001,
        )
        .unwrap();
        let substeps = sim.substeps(DT).unwrap();
        let mut ap = Autopilot::new(
            &plant,
            &[ControllerSpec::thesis(kind)],
            AllocationMethod::Pinv,
        )
        .unwrap();
        if told {
            ap.set_current_estimate(current);
        }
        ap.handle(ModeEvent::Arm, None).unwrap();
        Rig { sim, ap, substeps }
    }

    fn m(&self) -> Measurement {
        let s = self.sim.state();
        Measurement {
            t_s: self.sim.t_s(),
            eta: s.eta(),
            nu: s.nu,
        }
    }

    fn select(&mut self, mode: Mode) {
        let m = self.m();
        self.ap.handle(ModeEvent::Select(mode), Some(&m)).unwrap();
    }

    /// One tick; returns the commanded wrench.
    fn tick(&mut self, pilot: &Vector6<f64>) -> Vector6<f64> {
        let m = self.m();
        let a = *self.ap.update(DT, &m, pilot);
        self.sim
            .advance(&Actuation::Thrusters(a.u), self.substeps)
            .unwrap();
        a.tau_commanded
    }

    fn eta(&self) -> Vector6<f64> {
        self.sim.state().eta()
    }
}

fn stick(dof: usize, x: f64) -> Vector6<f64> {
    let mut v = Vector6::zeros();
    v[dof] = x;
    v
}

/// Heading (°) and depth (m) errors, largest over 40 s of 25 % surge in a 0.05 m/s cross
/// current, from the entry values.
fn surge_through_cross_current(kind: ControllerKind, mode: Mode, told: bool) -> (f64, f64) {
    let mut rig = Rig::new(kind, Vector3::new(0.0, 0.05, 0.0), told);
    rig.select(mode);
    let (psi0, z0) = (rig.eta()[5], rig.eta()[2]);
    let (mut heading, mut depth): (f64, f64) = (0.0, 0.0);
    for _ in 0..4000 {
        rig.tick(&stick(0, 0.25));
        let eta = rig.eta();
        heading = heading.max(wrap_angle(eta[5] - psi0).abs());
        depth = depth.max((eta[2] - z0).abs());
    }
    (heading.to_degrees(), depth)
}

#[test]
fn depth_hold_keeps_heading_and_depth_in_surge_through_an_untold_cross_current() {
    // The pilot's default controller, not told the current: 0.22° and 1 mm measured.
    let (heading, depth) =
        surge_through_cross_current(ControllerKind::SlidingMode, Mode::DepthHold, false);
    assert!(heading < 2.0, "heading {heading:.2}° off the entry heading");
    assert!(depth < 0.05, "depth {depth:.3} m off the entry depth");
    let (heading, _) =
        surge_through_cross_current(ControllerKind::SlidingMode, Mode::Stabilise, false);
    assert!(heading < 2.0, "stabilise: heading {heading:.2}° off");
    // The thesis model-based PID told the current holds the heading too (0.44°).
    let (heading, _) =
        surge_through_cross_current(ControllerKind::ModelBased, Mode::DepthHold, true);
    assert!(
        heading < 2.0,
        "model-based, told: heading {heading:.2}° off"
    );
}

#[test]
fn a_missions_hold_without_the_heading_still_yaws_away_in_surge() {
    // The per-DoF hold of heave, roll and pitch leaves the yaw to the (centred) stick: the thesis
    // vehicle is directionally unstable in surge (the Munk moment (Y_v̇ − X_u̇)·u·v), which is
    // why depth hold now holds the heading.
    let mask = tether_autopilot::HoldMask::of(&[
        tether_plant::Dof::Heave,
        tether_plant::Dof::Roll,
        tether_plant::Dof::Pitch,
    ]);
    let (heading, _) =
        surge_through_cross_current(ControllerKind::SlidingMode, Mode::Hold(mask), false);
    // Measured: through 180° (179.7° of wrapped heading error) within the 40 s.
    assert!(
        heading > 90.0,
        "the free heading held by itself: {heading:.1}°"
    );
}

/// Unwrapped heading history.
fn unwrap(prev: &mut f64, acc: &mut f64, psi: f64) -> f64 {
    *acc += wrap_angle(psi - *prev);
    *prev = psi;
    *acc
}

#[test]
fn yaw_stick_in_stabilise_turns_at_the_commanded_rate_and_holds_where_the_turn_stopped() {
    let lim = PilotLimits::ARDUSUB;
    for kind in [ControllerKind::SlidingMode, ControllerKind::ModelBased] {
        let mut rig = Rig::new(kind, Vector3::zeros(), true);
        rig.select(Mode::Stabilise);
        let (mut prev, mut acc) = (rig.eta()[5], 0.0);
        let mut psi = Vec::new();
        let mut rates = Vec::new();
        // 25 % yaw stick for 4 s, then released; 16 s more.
        for k in 0..2000 {
            let p = if k < 400 {
                stick(5, 0.25)
            } else {
                Vector6::zeros()
            };
            rig.tick(&p);
            psi.push(unwrap(&mut prev, &mut acc, rig.eta()[5]));
            if (200..400).contains(&k) {
                rates.push(rig.sim.state().nu[5]);
            }
        }
        let want = 0.25 * lim.yaw_rate_max_rad_s; // 37.97 °/s
        let rate = rates.iter().sum::<f64>() / rates.len() as f64;
        assert!(
            (rate - want).abs() < 0.1 * want,
            "{kind}: turned at {:.2}°/s for {:.2}°/s",
            rate.to_degrees(),
            want.to_degrees()
        );
        // Where the turn stopped: the first tick after the release whose heading no longer grows.
        let stop = (401..psi.len()).find(|&k| psi[k] <= psi[k - 1]).unwrap();
        let after = &psi[stop..];
        let top = after.iter().copied().fold(f64::MIN, f64::max);
        let low = after.iter().copied().fold(f64::MAX, f64::min);
        let fin = psi[psi.len() - 1];
        assert!(
            (top - psi[stop]).to_degrees() < 1.0 && (psi[stop] - low).to_degrees() < 1.0,
            "{kind}: held within {:.3}°..{:.3}° of {:.2}° where the turn stopped",
            (low - psi[stop]).to_degrees(),
            (top - psi[stop]).to_degrees(),
            psi[stop].to_degrees()
        );
        let overshoot = (psi[..].iter().copied().fold(f64::MIN, f64::max) - fin).to_degrees();
        assert!(overshoot < 2.0, "{kind}: overshoot {overshoot:.3}°");
    }
}

#[test]
fn heave_stick_in_depth_hold_descends_at_the_commanded_rate_and_holds_the_new_depth() {
    let lim = PilotLimits::ARDUSUB;
    for kind in [ControllerKind::SlidingMode, ControllerKind::ModelBased] {
        let mut rig = Rig::new(kind, Vector3::zeros(), true);
        rig.select(Mode::DepthHold);
        let (mut ws, mut zs) = (Vec::new(), Vec::new());
        // Half stick down for 5 s, released; 15 s more.
        for k in 0..2000 {
            let p = if k < 500 {
                stick(2, 0.5)
            } else {
                Vector6::zeros()
            };
            rig.tick(&p);
            if (300..500).contains(&k) {
                ws.push(rig.sim.state().nu[2]);
            }
            zs.push(rig.eta()[2]);
        }
        let want = lim.heave_rate_m_s(0.5); // 0.5 m/s
        let w = ws.iter().sum::<f64>() / ws.len() as f64;
        assert!(
            (w - want).abs() < 0.1 * want,
            "{kind}: {w:.3} m/s for {want}"
        );
        // From 5 s after the release: within 3 cm of the depth held at the end.
        let fin = zs[zs.len() - 1];
        let worst = zs[1000..]
            .iter()
            .map(|z| (z - fin).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.03,
            "{kind}: depth moved {worst:.3} m around {fin:.3} m"
        );
        // It went down 2.5 m and the brake's coast, not further.
        assert!((fin - 12.5).abs() < 0.1, "{kind}: held at {fin:.3} m");
    }
}

#[test]
fn station_keeping_flown_by_the_sticks_stops_where_released_without_bounce_back() {
    // 50 % surge stick for 5 s (0.5 m/s), released: the vehicle brakes and holds where it
    // stopped, in still water and in a 0.3 m/s current it is not told (ahead and abeam).
    for kind in [ControllerKind::SlidingMode, ControllerKind::ModelBasedDob] {
        for current in [
            Vector3::zeros(),
            Vector3::new(0.3, 0.0, 0.0),
            Vector3::new(0.0, 0.3, 0.0),
        ] {
            let mut rig = Rig::new(kind, current, false);
            rig.select(Mode::StationKeep);
            for _ in 0..3000 {
                rig.tick(&Vector6::zeros());
            }
            let x0 = rig.eta()[0];
            let mut xs = Vec::new();
            for k in 0..3000 {
                let p = if k < 500 {
                    stick(0, 0.5)
                } else {
                    Vector6::zeros()
                };
                rig.tick(&p);
                xs.push(rig.eta());
            }
            let far = xs.iter().map(|e| e[0]).fold(f64::MIN, f64::max);
            let fin = xs[xs.len() - 1];
            let back = far - fin[0];
            assert!(
                back < 0.1,
                "{kind} in {current:?}: moved back {back:.3} m from where it stopped"
            );
            // Held within 0.1 m of the final position from 5 s after the release on.
            let spread = xs[1000..]
                .iter()
                .map(|e| (e[0] - fin[0]).hypot(e[1] - fin[1]))
                .fold(0.0, f64::max);
            assert!(
                spread < 0.1,
                "{kind} in {current:?}: wandered {spread:.3} m"
            );
            // 2.5 m at 0.5 m/s, and the brake's coast.
            assert!(
                (fin[0] - x0 - 2.5).abs() < 0.15,
                "{kind} in {current:?}: moved {:.3} m",
                fin[0] - x0
            );
        }
    }
}

#[test]
fn switching_modes_at_speed_steps_the_thrust_by_at_most_5_percent_of_full_stick() {
    // At a quarter stick of surge (1.14 m/s): stabilise → depth hold → station keeping →
    // stabilise → manual → depth hold, one change a 10 s. The largest change of the commanded
    // wrench in one 10 ms tick after each switch, against full stick per DoF (113 N, 113 N,
    // 160 N, …). Without the shaping (today's captured pose at rest) the surge stepped 26–28 N.
    let mut rig = Rig::new(ControllerKind::SlidingMode, Vector3::zeros(), true);
    let full = *rig.ap.wrench_max();
    rig.select(Mode::Stabilise);
    let p = stick(0, 0.25);
    let mut last = Vector6::zeros();
    for _ in 0..1500 {
        last = rig.tick(&p);
    }
    for mode in [
        Mode::DepthHold,
        Mode::StationKeep,
        Mode::Stabilise,
        Mode::Manual,
        Mode::DepthHold,
    ] {
        rig.select(mode);
        for _ in 0..1000 {
            let t = rig.tick(&p);
            for i in 0..6 {
                let step = (t[i] - last[i]).abs();
                assert!(
                    step <= 0.05 * full[i],
                    "into {mode}: DoF {i} stepped {step:.2} (full stick {:.1})",
                    full[i]
                );
            }
            last = t;
        }
    }
}

#[test]
fn depth_hold_stops_its_target_under_the_surface() {
    // Full stick up from 1 m: the target stops at ArduSub's SURFACE_DEPTH (10 cm) and the
    // vehicle holds there, in the water.
    let lim = PilotLimits::ARDUSUB;
    let mut rig = Rig::new(ControllerKind::SlidingMode, Vector3::zeros(), true);
    rig.sim = Simulator::new(
        Params::bluerov2_heavy(),
        Environment::default(),
        State::at_rest(&Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0)),
        0.001,
    )
    .unwrap();
    rig.select(Mode::DepthHold);
    let mut shallowest = f64::MAX;
    for _ in 0..2000 {
        rig.tick(&stick(2, -1.0));
        shallowest = shallowest.min(rig.eta()[2]);
    }
    let s = rig.ap.pilot_status().unwrap();
    assert!(s.at_surface, "{s:?}");
    assert_eq!(s.depth_m, Some(lim.surface_depth_m));
    assert!(
        (rig.eta()[2] - lim.surface_depth_m).abs() < 0.02,
        "held at {:.3} m",
        rig.eta()[2]
    );
    assert!(shallowest > 0.05, "it stayed under: {shallowest:.3} m");
}

#[test]
fn a_spinning_tumbled_vehicle_entering_depth_hold_is_righted_and_held() {
    // Rolled 25°, pitched 72°, spinning at 4 rad/s (a tumble in manual, as pymavlink's mixer
    // table leaves tether sim --mavlink): the sliding mode alone kept it coning (roll 20–70°,
    // the heading spinning, 6 s on); the thesis PID rights it and hands back.
    let plant = Params::bluerov2_heavy();
    let mut rig = Rig::new(ControllerKind::SlidingMode, Vector3::zeros(), true);
    let mut st = State::at_rest(&Vector6::new(
        0.0,
        0.0,
        7.4,
        25f64.to_radians(),
        72f64.to_radians(),
        23f64.to_radians(),
    ));
    st.nu = Vector6::new(0.3, 0.0, 0.0, 1.0, -1.0, 4.0);
    rig.sim = Simulator::new(plant, Environment::default(), st, 0.001).unwrap();
    rig.select(Mode::DepthHold);
    let mut recovered = false;
    for _ in 0..400 {
        rig.tick(&Vector6::zeros());
        recovered |= rig.ap.recovering();
    }
    assert!(recovered, "the upset was flown by the recovery controller");
    assert!(!rig.ap.recovering(), "and handed back within 4 s");
    let (e4, z4) = (rig.eta(), rig.eta()[2]);
    for _ in 0..200 {
        rig.tick(&Vector6::zeros());
    }
    let e = rig.eta();
    assert!(
        e[3].abs() < 2f64.to_radians() && e[4].abs() < 2f64.to_radians(),
        "level at 6 s: {e}"
    );
    assert!(
        wrap_angle(e[5] - e4[5]).abs() < 2f64.to_radians(),
        "heading held: {e4} → {e}"
    );
    assert!(
        (e[2] - z4).abs() < 0.05,
        "depth held: {z4:.3} → {:.3}",
        e[2]
    );
}
