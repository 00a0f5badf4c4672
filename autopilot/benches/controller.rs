//! Criterion benchmarks of one controller iteration and one allocation.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector6;
use tether_autopilot::{AllocationMethod, Allocator, ControllerKind, ControllerSpec};
use tether_plant::Params;

fn benches(c: &mut Criterion) {
    let input = tether_autopilot::fixtures::control_input();
    for kind in ControllerKind::ALL {
        let mut ctl = ControllerSpec::thesis(kind).build();
        c.bench_function(&format!("controller/{kind}"), |b| {
            b.iter(|| ctl.update(0.01, black_box(&input)))
        });
    }
    let ramp = tether_autopilot::fixtures::goal_ramp();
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
