//! Deterministic parallel map over trial indices on named worker threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Worker threads to use by default: all cores.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Computes `f(i)` for `i` in `0..n` on `threads` named threads (`tether-trial-K`) and returns
/// the results in index order, so the result does not depend on the thread count. `on_done` is
/// called after each item (progress bars). The first error stops the remaining work.
pub fn map_indexed<T, E, F, P>(n: usize, threads: usize, f: F, on_done: P) -> Result<Vec<T>, E>
where
    T: Send,
    E: Send,
    F: Fn(usize) -> Result<T, E> + Sync,
    P: Fn() + Sync,
{
    let threads = threads.clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let slots: Mutex<Vec<Option<Result<T, E>>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for k in 0..threads {
            let (next, failed, slots, f, on_done) = (&next, &failed, &slots, &f, &on_done);
            let spawned = std::thread::Builder::new()
                .name(format!("tether-trial-{k}"))
                .spawn_scoped(scope, move || {
                    loop {
                        if failed.load(Ordering::Relaxed) {
                            break;
                        }
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        let r = f(i);
                        if r.is_err() {
                            failed.store(true, Ordering::Relaxed);
                        }
                        if let Ok(mut s) = slots.lock() {
                            s[i] = Some(r);
                        }
                        on_done();
                    }
                });
            if spawned.is_err() {
                // Could not start a worker: the others (or, at worst, the loop below) do the work.
                break;
            }
        }
    });
    let slots = slots.into_inner().unwrap_or_else(|p| p.into_inner());
    let mut out = Vec::with_capacity(n);
    for (i, s) in slots.into_iter().enumerate() {
        match s {
            Some(r) => out.push(r?),
            // Not computed (no worker could start, or stopped after an error elsewhere).
            None => out.push(f(i)?),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_are_in_index_order_for_any_thread_count() {
        let one: Result<Vec<usize>, ()> = map_indexed(50, 1, |i| Ok(i * i), || {});
        let four: Result<Vec<usize>, ()> = map_indexed(50, 4, |i| Ok(i * i), || {});
        assert_eq!(one, four);
        assert_eq!(one.unwrap()[7], 49);
    }

    #[test]
    fn errors_propagate() {
        let r: Result<Vec<usize>, String> = map_indexed(
            10,
            2,
            |i| {
                if i == 3 {
                    Err(format!("bad {i}"))
                } else {
                    Ok(i)
                }
            },
            || {},
        );
        assert_eq!(r, Err("bad 3".to_owned()));
    }
}
