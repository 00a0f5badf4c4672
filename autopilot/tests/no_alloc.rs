//! Controller iterations and allocation allocate nothing on the heap.
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Vector3, Vector6};
use tether_autopilot::{
    AllocationMethod, Allocator, ControlInput, ControllerKind, ControllerSpec, HoldMask, Reference,
};
use tether_plant::Params;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the test's own thread is counted: the harness's threads may allocate meanwhile.
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counting(on: bool) {
    COUNTING.with(|c| c.set(on));
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.try_with(std::cell::Cell::get).unwrap_or(false) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_iterations_and_allocation_do_not_allocate() {
    let params = Params::bluerov2_heavy();
    let mut controllers: Vec<_> = ControllerKind::ALL
        .iter()
        .map(|k| ControllerSpec::thesis(*k).build())
        .collect();
    let allocators: Vec<_> = AllocationMethod::ALL
        .iter()
        .map(|m| Allocator::new(&params, *m))
        .collect();
    let mut input = ControlInput {
        eta: Vector6::new(0.3, -0.2, 10.4, 0.05, -0.03, 0.2),
        nu: Vector6::new(0.1, 0.05, -0.02, 0.01, 0.02, -0.03),
        reference: Reference::hold(Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.5)),
        current_ned_m_s: Vector3::new(0.2, 0.2, 0.0),
        mask: HoldMask::ALL,
    };
    counting(true);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut sum = 0.0;
    for i in 0..2_000 {
        input.eta[0] = 0.3 + i as f64 * 1e-4;
        for c in controllers.iter_mut() {
            let tau = c.update(0.01, &input);
            for a in &allocators {
                // Some of these saturate (×8), so the redistribution loop runs too.
                sum += a.allocate(&(tau * (1.0 + (i % 8) as f64 * 5.0))).u.sum();
            }
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    counting(false);
    assert_eq!(
        after - before,
        0,
        "heap allocations in 12 000 controller + allocation iterations"
    );
    assert!(sum.is_finite());
}
