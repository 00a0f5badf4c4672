//! The control tick allocates nothing once running: a counting global allocator counts the
//! allocations made on the `tether-tick` thread (by its native id) while a live session on the
//! real-time embedded simulator runs a stick sweep with a recording logger attached.

#![allow(unsafe_code, clippy::unwrap_used, clippy::expect_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use tether_console::pilot::live::{TICK_THREAD, TICKS_DONE};

struct Counting;

static TICK_ALLOCS: AtomicU64 = AtomicU64::new(0);

fn on_tick() -> bool {
    let id = TICK_THREAD.load(Ordering::Relaxed);
    // SAFETY: pthread_self(3) has no preconditions and never fails.
    id != 0 && unsafe { libc::pthread_self() } as u64 == id
}

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is an atomic.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if on_tick() {
            TICK_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if on_tick() {
            TICK_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

#[test]
fn the_tick_allocates_nothing_after_warm_up() {
    let seconds = 6.0;
    let dir = std::env::temp_dir().join(format!("tether-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("sweep.rrd");
    let plant = tether_plant::Params::bluerov2_heavy();
    let rec = tether_recordings::Recorder::start(
        &[tether_recordings::SinkSpec::Rrd(rrd.clone())],
        "allocation audit",
        &plant,
        tether_recordings::recorder::SeriesMode::Rows,
    )
    .unwrap();
    let logger = tether_recordings::Logger::spawn(rec, 4096).unwrap();
    let handle = std::thread::spawn(move || {
        let rt = tether_console::rt_args::RtGranted::OFF;
        let cancel = tether_transport::CancelToken::new();
        tether_console::cmd::bench::pilot::stick_sweep(
            seconds,
            Some(logger),
            &rt,
            &cancel,
            &[],
            None,
        )
        .unwrap()
    });
    // Warm-up: the first second (mode changes, the first events, buffers reaching their size).
    while TICKS_DONE.load(Ordering::Relaxed) < 150 {
        std::thread::sleep(Duration::from_millis(10));
    }
    let (t0, a0) = (
        TICKS_DONE.load(Ordering::Relaxed),
        TICK_ALLOCS.load(Ordering::Relaxed),
    );
    while TICKS_DONE.load(Ordering::Relaxed) < 450 {
        std::thread::sleep(Duration::from_millis(10));
    }
    let (t1, a1) = (
        TICKS_DONE.load(Ordering::Relaxed),
        TICK_ALLOCS.load(Ordering::Relaxed),
    );
    let report = handle.join().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(report.stats.inputs > 50, "{:?}", report.stats);
    assert_eq!(
        a1 - a0,
        0,
        "{} allocations on the tick thread over ticks {t0}..{t1} (stick sweep, recording on)",
        a1 - a0
    );
}
