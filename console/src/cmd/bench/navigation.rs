//! `tether bench controller`'s navigation rows: the EKF's predict, each update, a whole tick.

use std::hint::black_box;

use nalgebra::{Vector3, Vector6};
use tether_plant::{Environment, State};

use super::time_ns;

/// EKF timings, ns: one predict, one update per instrument, and a whole 100 Hz navigation
/// tick (predict, the instruments' sampling and the updates due, averaged over the ticks).
pub(super) struct NavTimes {
    pub(super) predict: f64,
    pub(super) updates: [f64; 5],
    pub(super) tick: f64,
    /// The instruments' sampling alone (the simulator's share of `tick`).
    pub(super) sampling: f64,
}

/// How many items [`navigation_ns`] times: predict, five updates, a tick, the sampling.
pub(super) const TIMED_ROWS: usize = 8;

pub(super) fn navigation_ns(
    bar: &indicatif::ProgressBar,
    iterations: u64,
    runs: usize,
) -> NavTimes {
    use tether_autopilot::navigation::{Ekf, EkfTuning, NavigationSpec, Navigator};
    use tether_plant::sensors::{Reading, Sample, SensorSuite};
    let model = tether_plant::Params::bluerov2_heavy();
    let truth = State::from_eta(
        &Vector6::new(1.0, 2.0, 10.0, 0.02, -0.01, 0.5),
        &Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.05),
    );
    let tau = Vector6::new(5.0, -2.0, 1.0, 0.1, 0.2, -0.3);
    let mut ekf = Ekf::new(
        model.clone(),
        SensorSuite::full(),
        EkfTuning::default(),
        &truth,
        0.0,
    );
    let predict = time_ns(bar, iterations, runs, |_| {
        ekf.predict(0.01, black_box(&tau))
    });
    let p = truth.position_ned_m;
    let v = Vector3::new(0.1, 0.0, 0.0);
    let samples = [
        Reading::Depth { depth_m: p.z },
        Reading::Imu {
            gyro_rad_s: Vector3::new(0.0, 0.0, 0.05),
            specific_force_m_s2: Vector3::new(0.0, 0.0, -9.8),
        },
        Reading::Compass { heading_rad: 0.5 },
        Reading::Dvl {
            velocity_body_m_s: v,
            altitude_m: 20.0,
        },
        Reading::Usbl {
            position_ned_m: p,
            sigma_m: 0.1,
        },
    ];
    let updates = samples.map(|reading| {
        time_ns(bar, iterations, runs, |_| {
            black_box(ekf.update(black_box(&Sample {
                taken_s: ekf.t_s(),
                reading,
            })));
        })
    });
    let spec = NavigationSpec::ekf(SensorSuite::full()).unwrap_or_else(|_| NavigationSpec::truth());
    let env = Environment::with_current(Vector3::new(0.2, 0.1, 0.0));
    let mut nav = Navigator::new(&spec, &model, &model, &truth, 0.0, 1);
    let mut k = 0u64;
    let tick = time_ns(bar, iterations, runs, |_| {
        k += 1;
        nav.tick(0.01, black_box(&tau), k as f64 * 0.01, &truth, &env);
    });
    // The same ticks' sampling alone: the rest of `tick` is the filter's (predict + updates).
    let mut bank =
        tether_plant::sensors::SensorBank::new(spec.suite.clone(), model.gravity_m_s2(), 1);
    let mut j = 0u64;
    let sampling = time_ns(bar, iterations, runs, |_| {
        j += 1;
        black_box(bank.sample(j as f64 * 0.01, &truth, &env));
    });
    NavTimes {
        predict,
        updates,
        tick,
        sampling,
    }
}
