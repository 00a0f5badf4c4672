//! `tether bench controller`: one controller iteration, one allocation, the EKF and the goal
//! ramp, each timed by the median of `--runs` runs (the criterion benches time the same).

use std::hint::black_box;

use nalgebra::Vector6;
use serde_json::json;

use super::{ControllerBench, THESIS_LINEAR_MS, THESIS_MODEL_BASED_MS, navigation, time_ns};

pub(super) fn controller(b: &ControllerBench) -> anyhow::Result<()> {
    use tether_autopilot::{AllocationMethod, Allocator, ControllerKind, ControllerSpec};
    let params = tether_plant::Params::bluerov2_heavy();
    let input = tether_autopilot::fixtures::control_input();
    // One tick per timed item: controllers, allocations, the two saturated allocations, the
    // EKF's rows and the goal ramp.
    let items =
        ControllerKind::ALL.len() + AllocationMethod::ALL.len() + 2 + navigation::TIMED_ROWS + 1;
    let bar = &crate::cmd::experiment::progress(items as u64, "timing", b.json);
    let mut results = Vec::new();
    for kind in ControllerKind::ALL {
        let mut c = ControllerSpec::thesis(kind).build();
        let ns = time_ns(bar, b.iterations, b.runs, |i| {
            let mut inp = input;
            inp.eta[0] += (i & 7) as f64 * 1e-3;
            black_box(c.update(0.01, black_box(&inp)));
        });
        results.push(ns);
    }
    let mut alloc = Vec::new();
    for m in AllocationMethod::ALL {
        let a = Allocator::new(&params, m);
        let ns = time_ns(bar, b.iterations, b.runs, |i| {
            let tau = Vector6::new(30.0 + (i & 7) as f64, -10.0, 15.0, 0.5, -0.4, 3.0);
            black_box(a.allocate(black_box(&tau)));
        });
        alloc.push(ns);
    }
    // Saturating wrench: the redistribution iterates.
    let red = Allocator::new(&params, AllocationMethod::Redistributed);
    let red_sat = time_ns(bar, b.iterations / 10 + 1, b.runs, |i| {
        let tau = Vector6::new(90.0 + (i & 7) as f64, 0.0, 0.0, 0.0, 0.0, 10.0);
        black_box(red.allocate(black_box(&tau)));
    });
    // Saturating wrench: the optimal allocation solves its QP (Clarabel), each call afresh.
    let opt = Allocator::new(&params, AllocationMethod::Optimal);
    let opt_sat = time_ns(bar, b.iterations / 100 + 1, b.runs, |i| {
        let tau = Vector6::new(-31.0 - (i & 7) as f64, -38.7, -150.0, 2.7, -20.0, 10.7);
        black_box(opt.allocate(black_box(&tau)));
    });
    let nav = navigation::navigation_ns(bar, b.iterations / 10 + 1, b.runs);
    // Issue #32's reference shaping: the goal ramp's reference at one tick's time.
    let ramp = tether_autopilot::fixtures::goal_ramp();
    let ramp_ns = time_ns(bar, b.iterations, b.runs, |i| {
        black_box(ramp.at(black_box((i % 2000) as f64 * 0.01)));
    });
    bar.finish_and_clear();
    let t = Times {
        controllers: results,
        alloc,
        red_sat,
        opt_sat,
        nav,
        ramp_ns,
    };
    if b.json {
        println!("{}", serde_json::to_string_pretty(&t.json(b))?);
    } else {
        t.print();
    }
    Ok(())
}

/// The medians, ns per call.
struct Times {
    /// Per controller kind, in [`ControllerKind::ALL`](tether_autopilot::ControllerKind::ALL)
    /// order.
    controllers: Vec<f64>,
    /// Per allocation method, in its `ALL` order.
    alloc: Vec<f64>,
    red_sat: f64,
    opt_sat: f64,
    nav: navigation::NavTimes,
    ramp_ns: f64,
}

impl Times {
    fn json(&self, b: &ControllerBench) -> serde_json::Value {
        json!({
            "ekf_predict_ns": self.nav.predict,
            "ekf_update_depth_ns": self.nav.updates[0],
            "ekf_update_imu_ns": self.nav.updates[1],
            "ekf_update_compass_ns": self.nav.updates[2],
            "ekf_update_dvl_ns": self.nav.updates[3],
            "ekf_update_usbl_ns": self.nav.updates[4],
            "navigation_tick_ns": self.nav.tick,
            "navigation_sampling_ns": self.nav.sampling,
            "navigation_filter_per_tick_ns": self.nav.tick - self.nav.sampling,
            "linear_step_ns": self.controllers[0],
            "model_based_step_ns": self.controllers[1],
            "sliding_mode_step_ns": self.controllers[2],
            "model_based_dob_step_ns": self.controllers[3],
            "goal_ramp_ns": self.ramp_ns,
            "allocation_optimal_ns": self.alloc[3],
            "allocation_optimal_saturated_ns": self.opt_sat,
            "allocation_ns": self.alloc[0],
            "allocation_scaled_ns": self.alloc[1],
            "allocation_redistributed_ns": self.alloc[2],
            "allocation_redistributed_saturated_ns": self.red_sat,
            "thesis_linear_ms": THESIS_LINEAR_MS,
            "thesis_model_based_ms": THESIS_MODEL_BASED_MS,
            "iterations": b.iterations,
            "runs": b.runs,
        })
    }

    fn print(&self) {
        println!(
            "{:<34} {:>12} {:>22}",
            "per iteration (median)", "tether", "thesis (Simulink)"
        );
        println!(
            "{:<34} {:>9.0} ns {:>19.3} ms",
            "linear PID", self.controllers[0], THESIS_LINEAR_MS
        );
        println!(
            "{:<34} {:>9.0} ns {:>19.3} ms",
            "model-based PID", self.controllers[1], THESIS_MODEL_BASED_MS
        );
        println!("{:<34} {:>9.0} ns", "sliding mode", self.controllers[2]);
        println!(
            "{:<34} {:>9.0} ns",
            "model-based PID + observer", self.controllers[3]
        );
        println!(
            "{:<34} {:>9.0} ns",
            "goal ramp (reference at t)", self.ramp_ns
        );
        println!(
            "{:<34} {:>9.0} ns",
            "allocation pinv (thesis)", self.alloc[0]
        );
        println!("{:<34} {:>9.0} ns", "allocation scaled", self.alloc[1]);
        println!(
            "{:<34} {:>9.0} ns",
            "allocation redistributed", self.alloc[2]
        );
        println!(
            "{:<34} {:>9.0} ns",
            "allocation redistributed, saturated", self.red_sat
        );
        println!("{:<34} {:>9.0} ns", "allocation optimal", self.alloc[3]);
        println!(
            "{:<34} {:>9.0} ns",
            "allocation optimal, saturated (QP)", self.opt_sat
        );
        println!(
            "{:<34} {:>9.0} ns",
            "EKF predict (19 states)", self.nav.predict
        );
        for (name, ns) in ["depth", "IMU (gyro + accel)", "compass", "DVL", "USBL"]
            .iter()
            .zip(self.nav.updates)
        {
            println!("{:<34} {:>9.0} ns", format!("EKF update {name}"), ns);
        }
        println!(
            "{:<34} {:>9.0} ns",
            "navigation tick (full suite, mean)", self.nav.tick
        );
        println!(
            "{:<34} {:>9.0} ns",
            "  of which the sensors' sampling", self.nav.sampling
        );
        println!(
            "{:<34} {:>9.0} ns",
            "  the filter (predict + updates)",
            self.nav.tick - self.nav.sampling
        );
    }
}
