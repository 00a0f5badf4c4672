//! `--load N`: bounded CPU hogs beside the measurement, so a figure under load is reproducible.

use std::hint::black_box;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context;
use tether_transport::CancelToken;

/// The most hogs `--load` starts.
pub const MAX_LOAD: usize = 64;

/// Starts `n` busy threads `tether-load-K` at normal priority; each stops by itself after
/// `seconds` (or at `cancel`). Returns their handles.
pub fn spawn(n: usize, seconds: f64, cancel: &CancelToken) -> anyhow::Result<Vec<JoinHandle<u64>>> {
    let until = Instant::now() + Duration::from_secs_f64(seconds.max(0.0));
    (0..n)
        .map(|k| {
            let cancel = cancel.clone();
            std::thread::Builder::new()
                .name(format!("tether-load-{k}"))
                .spawn(move || hog(until, &cancel))
                .with_context(|| format!("starting CPU hog {k}"))
        })
        .collect()
}

/// Spins until `until`: a dependent chain of multiplications (no memory traffic, no syscalls
/// but the clock every 4096 rounds). Returns the rounds done.
fn hog(until: Instant, cancel: &CancelToken) -> u64 {
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut rounds = 0u64;
    loop {
        for _ in 0..4096 {
            x = black_box(x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1));
        }
        rounds += 1;
        if Instant::now() >= until || cancel.is_cancelled() {
            return rounds.wrapping_add(x & 1);
        }
    }
}

/// Waits for the hogs; the rounds they spun in total (0 without hogs).
pub fn join(hogs: Vec<JoinHandle<u64>>) -> u64 {
    // A hog that panicked spun nothing we can count; the bench's figures stand.
    hogs.into_iter().map(|h| h.join().unwrap_or(0)).sum()
}
