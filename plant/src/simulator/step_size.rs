//! Sizing the plant's RK4 step to accuracy: step doubling on seeded probe runs
//! (`--plant-dt-ms auto`).

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Actuation, Environment, State, step};
use crate::Vector8;
use crate::vehicle::Params;

/// Error tolerance of [`accurate_dt_s`]: the largest difference, in m, m/s, rad/s and
/// quaternion units, between a probe run at step h and the same run at h/2 (step doubling on
/// whole trajectories): 0.1 mm, two orders below the ±2 % settling band of a 1 m step (±0.02 m)
/// and of a 0.5 rad one (±0.01 rad). The thesis vehicle at 100 Hz: 2.9·10⁻⁵ at 10 ms (taken),
/// 5.4·10⁻⁴ at 20 ms.
pub const PLANT_STEP_TOLERANCE: f64 = 1e-4;

/// The step-doubling error of RK4 at step `h_s` on probe runs held over `period_s` (the
/// controller's zero-order hold): four seeded 30 s runs of `params` in currents of up to 1 m/s per
/// axis, the eight thruster commands a random walk (±0.05 per period, within ±1) held over each
/// period, the whole run integrated at h and at h/2; the largest component of the difference of
/// the two at any period boundary, × 16/15 (Richardson: the half step is 16× more accurate).
/// Infinite if a run diverges.
pub fn rk4_step_error(params: &Params, period_s: f64, h_s: f64) -> f64 {
    let n = (period_s / h_s).round().max(1.0) as usize;
    let periods = (30.0 / period_s).round() as usize;
    let mut worst: f64 = 0.0;
    for run in 0..4u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(0x7374_6570_7369_7a65 ^ run);
        let env = Environment::with_current(Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0)))
            .without_surface();
        let mut coarse = State::at_rest(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0));
        let mut fine = coarse;
        let mut u = Vector8::zeros();
        for _ in 0..periods {
            for k in 0..8 {
                u[k] = (u[k] + rng.random_range(-0.05..=0.05)).clamp(-1.0, 1.0);
            }
            let act = Actuation::Thrusters(u);
            for _ in 0..n {
                let Ok(c) = step(&coarse, &act, params, &env, h_s) else {
                    return f64::INFINITY;
                };
                coarse = c;
                for _ in 0..2 {
                    let Ok(f) = step(&fine, &act, params, &env, h_s / 2.0) else {
                        return f64::INFINITY;
                    };
                    fine = f;
                }
            }
            let d = (coarse.position_ned_m - fine.position_ned_m)
                .amax()
                .max((coarse.nu - fine.nu).amax())
                .max((coarse.ned_from_body.coords - fine.ned_from_body.coords).amax());
            worst = worst.max(d * 16.0 / 15.0);
        }
    }
    worst
}

/// The plant step for a run whose actuation is held over `period_s` (the controller's zero-order
/// hold): the largest period/n (n = 1, 2, …, down to 0.1 ms) whose [`rk4_step_error`] stays
/// within `tolerance`, so each held command is integrated in whole steps. For the thesis
/// vehicle and a 100 Hz controller this is the full 10 ms period at [`PLANT_STEP_TOLERANCE`].
pub fn accurate_dt_s(params: &Params, period_s: f64, tolerance: f64) -> f64 {
    let max_n = (period_s / 1e-4).floor().max(1.0) as u32;
    for n in 1..=max_n {
        let h = period_s / f64::from(n);
        if rk4_step_error(params, period_s, h) <= tolerance {
            return h;
        }
    }
    period_s / f64::from(max_n)
}
