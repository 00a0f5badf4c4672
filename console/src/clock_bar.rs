//! A progress bar for runs that last a wall-clock time given in advance (`bench pilot`,
//! `pilot --headless --realtime --duration S`): its position follows the clock, on the named
//! thread `tether-clock-bar`, so the run's own threads never draw.

use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `seconds` of wall clock, advanced every 250 ms until dropped. Hidden for `--json`
/// and when stderr is not a terminal (indicatif's own test).
#[derive(Debug)]
pub struct ClockBar {
    bar: ProgressBar,
    ticker: Option<std::thread::JoinHandle<()>>,
}

impl ClockBar {
    /// Starts the bar (`what` is its label).
    pub fn start(seconds: f64, what: &str, json: bool) -> Self {
        if json {
            return ClockBar {
                bar: ProgressBar::hidden(),
                ticker: None,
            };
        }
        let tenths = (seconds * 10.0).ceil() as u64;
        let bar = ProgressBar::new(tenths);
        bar.set_style(
            ProgressStyle::with_template("{msg:>12} {bar:36} {elapsed} of {len_s} (ETA {eta})")
                .map(|s| {
                    s.with_key(
                        "len_s",
                        move |st: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                            // A failed write to the bar's buffer only loses this label.
                            let _ = write!(w, "{:.0} s", st.len().unwrap_or(0) as f64 / 10.0);
                        },
                    )
                })
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(what.to_owned());
        let b = bar.clone();
        let t0 = Instant::now();
        let ticker = std::thread::Builder::new()
            .name("tether-clock-bar".into())
            .spawn(move || {
                while !b.is_finished() {
                    b.set_position(((t0.elapsed().as_secs_f64() * 10.0) as u64).min(tenths));
                    std::thread::sleep(Duration::from_millis(250));
                }
            })
            .ok(); // no ticker thread: the bar stays at 0, the run is unaffected
        ClockBar { bar, ticker }
    }
}

impl Drop for ClockBar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
        if let Some(t) = self.ticker.take() {
            // The ticker only draws; a panic there has nothing to report.
            let _ = t.join();
        }
    }
}
