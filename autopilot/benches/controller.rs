//! Criterion benchmarks of one controller iteration and one allocation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector3, Vector6};
use tether_autopilot::{
    AllocationMethod, Allocator, ControlInput, ControllerKind, ControllerSpec, HoldMask, Reference,
};
use tether_plant::Params;

fn benches(c: &mut Criterion) {
    let input = ControlInput {
        eta: Vector6::new(0.3, -0.2, 10.4, 0.05, -0.03, 0.2),
        nu: Vector6::new(0.1, 0.05, -0.02, 0.01, 0.02, -0.03),
        reference: Reference::hold(Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.5)),
        current_ned_m_s: Vector3::new(0.2, 0.2, 0.0),
        mask: HoldMask::ALL,
        tau_achieved: Some(Vector6::new(5.0, -2.0, 3.0, 0.1, 0.0, 0.4)),
    };
    for kind in ControllerKind::ALL {
        let mut ctl = ControllerSpec::thesis(kind).build();
        c.bench_function(&format!("controller/{kind}"), |b| {
            b.iter(|| ctl.update(0.01, black_box(&input)))
        });
    }
    let ramp = tether_autopilot::reference::GoalRamp::new(
        &Vector6::new(0.0, 0.0, 12.0, 0.0, 0.0, -2.9),
        &Vector6::new(0.8, 2.4, 11.6, 0.0, 0.0, 1.6),
        0.0,
        0.25,
        0.25,
    );
    c.bench_function("reference/goal_ramp", |b| {
        b.iter(|| ramp.at(black_box(7.3)))
    });
    let params = Params::bluerov2_heavy();
    for m in AllocationMethod::ALL {
        let a = Allocator::new(&params, m);
        let tau = Vector6::new(30.0, -10.0, 15.0, 0.5, -0.4, 3.0);
        c.bench_function(&format!("allocation/{m}"), |b| {
            b.iter(|| a.allocate(black_box(&tau)))
        });
        let saturating = Vector6::new(-31.0, -38.7, -150.0, 2.7, -20.0, 10.7);
        c.bench_function(&format!("allocation/{m}/saturated"), |b| {
            b.iter(|| a.allocate(black_box(&saturating)))
        });
    }
}

criterion_group!(controller, benches);
criterion_main!(controller);
