//! The EKF as a real ROV's topside computer runs it: fed by the samples a link delivers (each
//! stamped with the vehicle time it was taken), started from the first readings rather than
//! from the simulator's truth, and watching each instrument's health so the console can answer
//! a lost sensor with a defined failsafe.
//!
//! Start (alignment): the filter starts once it has a depth, an IMU and a compass reading, and
//! the first USBL fix when the suite has a USBL. Roll and pitch come from the specific force at
//! rest, f = −Rᵀ g (f_x = g sin θ, f_y = −g sin φ cos θ, f_z = −g cos φ cos θ; Fossen 2021
//! §2.2 with g = [0 0 g] in NED), heading from the compass, position from the fix (without one:
//! the launch point the topside was told, at the measured depth), velocity from the DVL (zero
//! without one); the initial σ are the tuning's.
//!
//! Health: an instrument is *stale* when its newest sample was taken longer ago than
//! [`stale_after_s`] (a few of its periods plus its latency). The position is *held* while a
//! fresh USBL fix or a fresh DVL (dead reckoning) backs it and σ_h ≤ [`POSITION_LOST_SIGMA_M`];
//! it is *lost* otherwise and *back* once a source is fresh again and σ_h ≤
//! [`POSITION_BACK_SIGMA_M`].

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use tether_plant::sensors::{PerSensor, Reading, Sample, SensorKind, SensorSuite};
use tether_plant::{Params, State};

use super::{Ekf, NavigationSpec};

/// σ_h above which the position is lost, m.
pub const POSITION_LOST_SIGMA_M: f64 = 2.0;
/// σ_h below which a lost position is back, m (hysteresis).
pub const POSITION_BACK_SIGMA_M: f64 = 1.0;
/// Longest gap the filter predicts across (a link outage); a longer one restarts it, s.
pub const MAX_GAP_S: f64 = 60.0;
/// Longest single prediction step, s.
const PREDICT_STEP_S: f64 = 0.01;

/// After how long without a sample `kind` of `suite` is stale, s: five of its periods plus its
/// latency (a dropout of a sample or two is not a loss), at least 0.25 s; the DVL after 1 s
/// (its ping rate falls with altitude), the USBL after three missed fixes.
pub fn stale_after_s(suite: &SensorSuite, kind: SensorKind) -> f64 {
    let by_rate = |rate_hz: f64, latency_s: f64, n: f64| (n / rate_hz + latency_s).max(0.25);
    match kind {
        SensorKind::Depth => suite
            .depth
            .map_or(f64::INFINITY, |s| by_rate(s.rate_hz, s.latency_s, 5.0)),
        SensorKind::Imu => suite
            .imu
            .map_or(f64::INFINITY, |s| by_rate(s.rate_hz, s.latency_s, 5.0)),
        SensorKind::Compass => suite
            .compass
            .map_or(f64::INFINITY, |s| by_rate(s.rate_hz, s.latency_s, 5.0)),
        SensorKind::Dvl => suite.dvl.map_or(f64::INFINITY, |s| 1.0 + s.latency_s),
        SensorKind::Usbl => suite
            .usbl
            .map_or(f64::INFINITY, |s| by_rate(s.rate_hz, s.latency_s, 3.0)),
    }
}

/// What the topside knows of one instrument.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InstrumentStatus {
    /// Fitted in the suite.
    pub fitted: bool,
    /// Samples received.
    pub received: u64,
    /// When the newest sample was taken, vehicle time, s.
    pub last_taken_s: Option<f64>,
    /// Age of the newest sample now, s (None: none yet).
    pub age_s: Option<f64>,
    /// Fitted and delivering (its newest sample is not stale).
    pub fresh: bool,
}

/// The filter's state as the console shows it and acts on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavStatus {
    /// The filter has started (see the module's alignment).
    pub aligned: bool,
    /// Per instrument.
    pub instruments: PerSensor<InstrumentStatus>,
    /// The horizontal position is held (a fresh fix or DVL, σ_h within bounds).
    pub position_ok: bool,
    /// The depth sensor delivers.
    pub depth_ok: bool,
    /// The velocity rests on the model and the current estimate (no DVL velocity fused).
    pub dead_reckoning_on_model: bool,
    /// σ_h, m (∞ before the start).
    pub sigma_horizontal_m: f64,
}

/// A change the console reports and answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NavChange {
    /// The filter started at this time (vehicle time, s).
    Aligned(f64),
    /// An instrument went stale.
    SensorLost(SensorKind),
    /// A stale instrument delivers again.
    SensorBack(SensorKind),
    /// The horizontal position is lost (σ_h, m).
    PositionLost(f64),
    /// The horizontal position is held again (σ_h, m).
    PositionBack(f64),
    /// A gap longer than [`MAX_GAP_S`]: the filter restarts from the next readings.
    Restarted(f64),
}

/// The changes of one step, without allocating.
#[derive(Debug, Clone, Copy, Default)]
pub struct NavChanges {
    buf: [Option<NavChange>; 12],
    len: usize,
}

impl NavChanges {
    fn push(&mut self, c: NavChange) {
        if self.len < self.buf.len() {
            self.buf[self.len] = Some(c);
            self.len += 1;
        }
    }
    /// The changes in order.
    pub fn iter(&self) -> impl Iterator<Item = NavChange> + '_ {
        self.buf[..self.len].iter().flatten().copied()
    }
    /// None happened.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The newest reading of each kind before the start.
#[derive(Debug, Clone, Copy, Default)]
struct FirstReadings {
    depth_m: Option<f64>,
    specific_force: Option<Vector3<f64>>,
    gyro: Option<Vector3<f64>>,
    heading_rad: Option<f64>,
    dvl: Option<Vector3<f64>>,
    fix: Option<Vector3<f64>>,
}

/// The topside filter (pure: no threads, no clock but the samples' and the telemetry's).
#[derive(Debug, Clone)]
pub struct TopsideNavigator {
    spec: NavigationSpec,
    model: Params,
    launch_ned_m: Vector3<f64>,
    ekf: Option<Box<Ekf>>,
    first: FirstReadings,
    instruments: PerSensor<InstrumentStatus>,
    stale_s: PerSensor<f64>,
    position_ok: bool,
    ever_positioned: bool,
    now_s: f64,
    delivered: PerSensor<Option<Sample>>,
}

impl TopsideNavigator {
    /// A filter with `spec`'s suite and tuning predicting with the controller's `model`;
    /// `launch_ned_m` is where the topside was told the vehicle starts (used only without a
    /// USBL fix).
    pub fn new(spec: &NavigationSpec, model: Params, launch_ned_m: Vector3<f64>) -> Self {
        let instruments = PerSensor::from_fn(|k| InstrumentStatus {
            fitted: spec.suite.has(k),
            ..InstrumentStatus::default()
        });
        let stale_s = PerSensor::from_fn(|k| stale_after_s(&spec.suite, k));
        TopsideNavigator {
            spec: spec.clone(),
            model,
            launch_ned_m,
            ekf: None,
            first: FirstReadings::default(),
            instruments,
            stale_s,
            position_ok: false,
            ever_positioned: false,
            now_s: 0.0,
            delivered: PerSensor::default(),
        }
    }

    /// The filter once started.
    pub fn ekf(&self) -> Option<&Ekf> {
        self.ekf.as_deref()
    }

    /// The suite it fuses.
    pub fn suite(&self) -> &SensorSuite {
        &self.spec.suite
    }

    /// The estimate as a state, once started.
    pub fn estimate(&self) -> Option<State> {
        self.ekf.as_ref().map(|e| e.state())
    }

    /// What the start still waits for (None once started).
    pub fn waiting_for(&self) -> Option<&'static str> {
        if self.ekf.is_some() {
            return None;
        }
        let f = &self.first;
        Some(if f.depth_m.is_none() {
            "a depth reading"
        } else if f.specific_force.is_none() {
            "an IMU reading"
        } else if f.heading_rad.is_none() {
            "a compass reading"
        } else {
            "the first USBL fix"
        })
    }

    /// One console tick at vehicle time `vehicle_t_s` (the newest telemetry's): the filter
    /// predicts up to it under `tau` (the wrench the thrusters applied since the last tick),
    /// then fuses `samples` (taken at or before it). Returns what changed.
    pub fn step(&mut self, vehicle_t_s: f64, tau: &Vector6<f64>, samples: &[Sample]) -> NavChanges {
        let mut changes = NavChanges::default();
        let newest_sample = samples.iter().map(|s| s.taken_s).fold(f64::MIN, f64::max);
        let t = vehicle_t_s.max(newest_sample).max(self.now_s);
        self.now_s = t;
        self.delivered = PerSensor::default();
        for s in samples {
            let kind = s.reading.kind();
            self.delivered[kind] = Some(*s);
            let st = &mut self.instruments[kind];
            st.received += 1;
            st.last_taken_s = Some(st.last_taken_s.map_or(s.taken_s, |x| x.max(s.taken_s)));
        }
        if let Some(ekf) = self.ekf.as_deref_mut() {
            let gap = t - ekf.t_s();
            if gap > MAX_GAP_S {
                self.ekf = None;
                self.first = FirstReadings::default();
                changes.push(NavChange::Restarted(gap));
            } else {
                let mut left = gap;
                while left > 1e-9 {
                    let h = left.min(PREDICT_STEP_S);
                    ekf.predict(h, tau);
                    left -= h;
                }
                for s in samples {
                    // The outcome is counted in the filter's statistics.
                    let _fusion = ekf.update(s);
                }
            }
        }
        if self.ekf.is_none() {
            self.gather(samples);
            if let Some(initial) = self.initial_state() {
                let ekf = Ekf::new(
                    self.model.clone(),
                    self.spec.suite.clone(),
                    self.spec.tuning,
                    &initial,
                    t,
                );
                self.ekf = Some(Box::new(ekf));
                changes.push(NavChange::Aligned(t));
            }
        }
        self.health(t, &mut changes);
        changes
    }

    fn gather(&mut self, samples: &[Sample]) {
        let f = &mut self.first;
        for s in samples {
            match s.reading {
                Reading::Depth { depth_m } => f.depth_m = Some(depth_m),
                Reading::Imu {
                    gyro_rad_s,
                    specific_force_m_s2,
                } => {
                    f.gyro = Some(gyro_rad_s);
                    f.specific_force = Some(specific_force_m_s2);
                }
                Reading::Compass { heading_rad } => f.heading_rad = Some(heading_rad),
                Reading::Dvl {
                    velocity_body_m_s, ..
                } => f.dvl = Some(velocity_body_m_s),
                Reading::Usbl { position_ned_m, .. } => f.fix = Some(position_ned_m),
            }
        }
    }

    /// The first guess from the first readings (module doc), None while one is missing.
    fn initial_state(&self) -> Option<State> {
        let f = &self.first;
        let depth = f.depth_m?;
        let sf = f.specific_force?;
        let heading = f.heading_rad?;
        let position = if self.spec.suite.has(SensorKind::Usbl) {
            f.fix?
        } else {
            Vector3::new(self.launch_ned_m.x, self.launch_ned_m.y, depth)
        };
        let roll = (-sf.y).atan2(-sf.z);
        let pitch = sf.x.atan2((sf.y * sf.y + sf.z * sf.z).sqrt());
        let v = f.dvl.unwrap_or_default();
        let w = f.gyro.unwrap_or_default();
        Some(State {
            position_ned_m: Vector3::new(position.x, position.y, depth),
            ned_from_body: UnitQuaternion::from_euler_angles(roll, pitch, heading),
            nu: Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z),
        })
    }

    fn health(&mut self, t: f64, changes: &mut NavChanges) {
        for k in SensorKind::ALL {
            let st = &mut self.instruments[k];
            if !st.fitted {
                continue;
            }
            st.age_s = st.last_taken_s.map(|x| t - x);
            let fresh = st.age_s.is_some_and(|a| a <= self.stale_s[k]);
            // Only a sensor that delivered once can be lost (not one still starting).
            if st.fresh && !fresh {
                changes.push(NavChange::SensorLost(k));
            } else if !st.fresh && fresh && st.received > 1 && self.ekf.is_some() {
                changes.push(NavChange::SensorBack(k));
            }
            st.fresh = fresh;
        }
        let sigma = self.sigma_horizontal_m();
        let source =
            self.instruments[SensorKind::Usbl].fresh || self.instruments[SensorKind::Dvl].fresh;
        let ok = if self.position_ok {
            source && sigma <= POSITION_LOST_SIGMA_M
        } else {
            self.ekf.is_some() && source && sigma <= POSITION_BACK_SIGMA_M
        };
        if self.position_ok && !ok {
            changes.push(NavChange::PositionLost(sigma));
        } else if !self.position_ok && ok && self.ever_positioned {
            // The first time is the start, not a return.
            changes.push(NavChange::PositionBack(sigma));
        }
        self.ever_positioned |= ok;
        self.position_ok = ok;
    }

    fn sigma_horizontal_m(&self) -> f64 {
        self.ekf
            .as_ref()
            .map_or(f64::INFINITY, |e| e.horizontal_sigma_m())
    }

    /// The newest sample of each instrument received at the last step.
    pub fn delivered(&self) -> &PerSensor<Option<Sample>> {
        &self.delivered
    }

    /// The status now.
    pub fn status(&self) -> NavStatus {
        NavStatus {
            aligned: self.ekf.is_some(),
            instruments: self.instruments,
            position_ok: self.position_ok,
            depth_ok: self.instruments[SensorKind::Depth].fresh,
            dead_reckoning_on_model: self
                .ekf
                .as_ref()
                .is_none_or(|e| e.dead_reckoning_on_model()),
            sigma_horizontal_m: self.sigma_horizontal_m(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::{ClosedLoop, LoopConfig};
    use crate::controller::ControllerKind;
    use crate::controller_spec::ControllerSpec;
    use crate::reference::{HoldMask, Reference};
    use tether_plant::Environment;
    use tether_plant::sensors::SensorBank;

    /// A truth-fed station keep at `eta0` with the instruments of `suite` and a topside filter
    /// riding along on their samples (as the console's would); `outages` (sensor, from, for).
    fn ride(
        suite: SensorSuite,
        eta0: Vector6<f64>,
        seconds: f64,
        outages: &[(SensorKind, f64, f64)],
        mut each: impl FnMut(f64, &TopsideNavigator, &State, &NavChanges),
    ) -> TopsideNavigator {
        let spec = ControllerSpec::thesis(ControllerKind::SlidingMode);
        let plant = spec.model.with_uncertainty(0.1, 3);
        let mut lp = ClosedLoop::new(
            plant.clone(),
            Environment::with_current(Vector3::new(0.2, 0.1, 0.0)),
            State::at_rest(&eta0),
            &spec,
            &LoopConfig::default(),
            Vector3::zeros(),
        )
        .unwrap();
        let nav_spec = NavigationSpec::ekf(suite.clone()).unwrap();
        let mut bank = SensorBank::new(suite, plant.gravity_m_s2(), 3);
        for (k, from, dur) in outages {
            bank.set_outage(*k, *from, *dur);
        }
        let launch = Vector3::new(eta0[0], eta0[1], eta0[2]);
        let mut topside = TopsideNavigator::new(&nav_spec, spec.model.clone(), launch);
        let reference = Reference::hold(eta0);
        let mut tau = Vector6::zeros();
        for _ in 0..(seconds * 100.0) as usize {
            let samples = bank.sample(lp.t_s(), lp.state(), lp.env());
            let changes = topside.step(lp.t_s(), &tau, samples.as_slice());
            each(lp.t_s(), &topside, lp.state(), &changes);
            tau = lp
                .tick(&reference, &HoldMask::ALL, &Vector6::zeros())
                .unwrap()
                .tau_achieved;
        }
        topside
    }

    #[test]
    fn the_topside_filter_starts_from_its_first_readings_not_from_the_truth() {
        let eta0 = Vector6::new(1.0, -1.0, 12.0, 0.05, -0.03, 0.4);
        let mut aligned_at = None;
        let nav = ride(SensorSuite::full(), eta0, 20.0, &[], |t, nav, truth, ch| {
            if ch.iter().any(|c| matches!(c, NavChange::Aligned(_))) {
                aligned_at = Some(t);
                let e = nav.estimate().unwrap().eta();
                let te = truth.eta();
                // Levelled on the specific force, heading from the compass, the fix's position.
                assert!((e[3] - te[3]).abs() < 0.01, "roll {} vs {}", e[3], te[3]);
                assert!((e[4] - te[4]).abs() < 0.01, "pitch {} vs {}", e[4], te[4]);
                assert!((e[5] - te[5]).abs() < 0.05, "heading {} vs {}", e[5], te[5]);
                assert!((e[2] - te[2]).abs() < 0.05, "depth {} vs {}", e[2], te[2]);
                let dp = (e.fixed_rows::<2>(0) - te.fixed_rows::<2>(0)).norm();
                assert!(dp < 0.5, "position {dp} m off at the start");
            }
            if nav.ekf().is_none() {
                assert!(nav.waiting_for().is_some());
            }
        });
        // The USBL fixes at 1 Hz and arrive 0.5 s late: the start waits for the first.
        let t0 = aligned_at.expect("the filter started");
        assert!((0.4..=1.6).contains(&t0), "started at {t0} s");
        let st = nav.status();
        assert!(st.aligned && st.position_ok && st.depth_ok);
        assert!(st.instruments.iter().all(|(_, i)| i.fitted && i.fresh));
        assert!(st.sigma_horizontal_m < 0.2, "σ_h {}", st.sigma_horizontal_m);
    }

    #[test]
    fn a_usbl_outage_is_a_lost_and_returned_sensor_while_the_dvl_holds_the_position() {
        let eta0 = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
        let mut seen = Vec::new();
        ride(
            SensorSuite::full(),
            eta0,
            40.0,
            &[(SensorKind::Usbl, 10.0, 10.0)],
            |t, nav, _, ch| {
                for c in ch.iter() {
                    seen.push((t, c));
                }
                if t > 5.0 {
                    assert!(nav.status().position_ok, "position lost at {t} s");
                }
            },
        );
        let lost = seen
            .iter()
            .find(|(_, c)| *c == NavChange::SensorLost(SensorKind::Usbl))
            .expect("USBL lost");
        let back = seen
            .iter()
            .find(|(_, c)| *c == NavChange::SensorBack(SensorKind::Usbl))
            .expect("USBL back");
        // Stale after three missed fixes plus the latency; back with the first fix after.
        assert!((12.5..=14.5).contains(&lost.0), "lost at {} s", lost.0);
        assert!((20.0..=21.7).contains(&back.0), "back at {} s", back.0);
        assert!(
            !seen
                .iter()
                .any(|(_, c)| matches!(c, NavChange::PositionLost(_))),
            "{seen:?}"
        );
    }

    #[test]
    fn without_a_fix_losing_the_dvl_loses_the_position_and_its_return_brings_it_back() {
        let eta0 = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
        let mut seen = Vec::new();
        let nav = ride(
            SensorSuite::no_position(),
            eta0,
            40.0,
            &[(SensorKind::Dvl, 10.0, 20.0)],
            |t, _, _, ch| {
                for c in ch.iter() {
                    seen.push((t, c));
                }
            },
        );
        let at = |f: &dyn Fn(&NavChange) -> bool| seen.iter().find(|(_, c)| f(c)).map(|x| x.0);
        let aligned = at(&|c| matches!(c, NavChange::Aligned(_))).unwrap();
        assert!(aligned < 0.2, "no fix to wait for: started at {aligned} s");
        let lost = at(&|c| matches!(c, NavChange::PositionLost(_))).expect("position lost");
        let back = at(&|c| matches!(c, NavChange::PositionBack(_))).expect("position back");
        assert!((10.5..=11.5).contains(&lost), "lost at {lost} s");
        assert!((30.0..=31.5).contains(&back), "back at {back} s");
        assert!(nav.status().position_ok);
    }
}
