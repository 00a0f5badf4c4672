//! The RK4 step and the derivative allocate nothing on the heap (fixed-size nalgebra only).
#![allow(unsafe_code)] // a counting global allocator needs `unsafe impl GlobalAlloc`
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Vector3, Vector6};
use tether_plant::{Actuation, Environment, Params, State, Vector8, step};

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
fn plant_step_does_not_allocate() {
    let params = Params::bluerov2_heavy();
    let env = Environment::with_current(Vector3::new(0.2, 0.1, 0.0));
    let act = Actuation::Thrusters(Vector8::from([0.5, -0.2, 0.1, 0.3, -0.4, 0.2, 0.1, -0.3]));
    let mut s = State::from_eta(
        &Vector6::new(0.0, 0.0, 10.0, 0.1, 0.2, 0.3),
        &Vector6::zeros(),
    );
    counting(true);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for _ in 0..10_000 {
        s = step(&s, &act, &params, &env, 0.001).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    counting(false);
    assert_eq!(after - before, 0, "heap allocations in 10 000 steps");
    // The run did something, and the counter works: this Vec allocates.
    assert!(s.nu.norm() > 0.01);
    counting(true);
    let v: Vec<f64> = s.nu.iter().copied().collect();
    counting(false);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after && v.len() == 6);
}
