//! A logger thread between the control tick and the [`Recorder`]: the tick hands frames to a
//! bounded queue and never waits; when the queue is full the oldest frame is dropped and counted.
//! Events (rare, and never to be lost) have their own queue.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded, select};

use crate::frame::{Event, Frame};
use crate::recorder::{Recorder, RecordingError};

/// Capacity of the event queue (events are a few per second at most).
const EVENT_CAPACITY: usize = 4096;

enum Control {
    Event(Event),
    Flush,
}

/// Counters of a [`Logger`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoggerStats {
    /// Frames written.
    pub frames: u64,
    /// Events written.
    pub events: u64,
    /// Frames dropped because the queue was full.
    pub dropped_frames: u64,
    /// Events dropped because their (large) queue was full.
    pub dropped_events: u64,
}

/// The logger thread (`tether-logger`) and its queues.
#[derive(Debug)]
pub struct Logger {
    frames: Option<Sender<Frame>>,
    // Kept so the producer can drop the oldest frame when the queue is full.
    oldest: Receiver<Frame>,
    control: Option<Sender<Control>>,
    dropped_frames: Arc<AtomicU64>,
    dropped_events: Arc<AtomicU64>,
    handle: Option<JoinHandle<Result<(u64, u64), RecordingError>>>,
}

fn run(
    mut recorder: Recorder,
    frames: Receiver<Frame>,
    control: Receiver<Control>,
) -> Result<(u64, u64), RecordingError> {
    let (mut frames_open, mut control_open) = (true, true);
    while frames_open || control_open {
        select! {
            recv(frames) -> f => match f {
                Ok(f) => recorder.log_frame(&f)?,
                Err(_) => frames_open = false,
            },
            recv(control) -> c => match c {
                Ok(Control::Event(e)) => recorder.log_event(&e)?,
                Ok(Control::Flush) => recorder.flush()?,
                Err(_) => control_open = false,
            },
        }
        if !frames_open && control_open {
            for c in control.iter() {
                match c {
                    Control::Event(e) => recorder.log_event(&e)?,
                    Control::Flush => recorder.flush()?,
                }
            }
            control_open = false;
        }
        if frames_open && !control_open {
            for f in frames.iter() {
                recorder.log_frame(&f)?;
            }
            frames_open = false;
        }
    }
    let counts = (recorder.frames(), recorder.events());
    recorder.finish()?;
    Ok(counts)
}

impl Logger {
    /// Moves `recorder` onto a named thread fed by a frame queue of `capacity` frames.
    pub fn spawn(recorder: Recorder, capacity: usize) -> std::io::Result<Logger> {
        let (ftx, frx) = bounded::<Frame>(capacity.max(1));
        let (ctx, crx) = bounded::<Control>(EVENT_CAPACITY);
        let oldest = frx.clone();
        let handle = std::thread::Builder::new()
            .name("tether-logger".to_owned())
            .spawn(move || run(recorder, frx, crx))?;
        Ok(Logger {
            frames: Some(ftx),
            oldest,
            control: Some(ctx),
            dropped_frames: Arc::new(AtomicU64::new(0)),
            dropped_events: Arc::new(AtomicU64::new(0)),
            handle: Some(handle),
        })
    }

    /// Queues a frame; never blocks: when the queue is full the oldest frame is dropped.
    pub fn frame(&self, mut f: Frame) {
        let Some(tx) = &self.frames else { return };
        loop {
            match tx.try_send(f) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) => {
                    if self.oldest.try_recv().is_ok() {
                        self.dropped_frames.fetch_add(1, Ordering::Relaxed);
                    }
                    f = back;
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }

    fn control(&self, c: Control) {
        if let Some(tx) = &self.control
            && tx.try_send(c).is_err()
        {
            self.dropped_events.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Queues an event; never blocks.
    pub fn event(&self, e: Event) {
        self.control(Control::Event(e));
    }

    /// Asks the logger thread to flush the sinks (the `.rrd` is readable up to here).
    pub fn flush(&self) {
        self.control(Control::Flush);
    }

    /// Frames dropped so far.
    pub fn dropped_frames(&self) -> u64 {
        self.dropped_frames.load(Ordering::Relaxed)
    }

    /// Closes the queues, waits for the thread to write everything and finish the recording
    /// (the `.rrd` gets its footer).
    pub fn shutdown(mut self) -> Result<LoggerStats, RecordingError> {
        self.frames = None;
        self.control = None;
        let (frames, events) = match self.handle.take().map(JoinHandle::join) {
            Some(Ok(r)) => r?,
            Some(Err(_)) => return Err(RecordingError::Sdk("the logger thread panicked".into())),
            None => (0, 0),
        };
        Ok(LoggerStats {
            frames,
            events,
            dropped_frames: self.dropped_frames(),
            dropped_events: self.dropped_events.load(Ordering::Relaxed),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Level;
    use crate::recorder::{SeriesMode, SinkSpec};

    #[test]
    fn a_full_queue_drops_the_oldest_frames_and_never_blocks_the_producer() {
        let dir = std::env::temp_dir().join(format!("tether-logger-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("logger.rrd");
        let params = tether_plant::Params::bluerov2_heavy();
        let rec = Recorder::start(
            &[SinkSpec::Rrd(path.clone())],
            "logger test",
            &params,
            SeriesMode::Rows,
        )
        .unwrap();
        let logger = Logger::spawn(rec, 8).unwrap();
        let n = 20_000u64;
        for i in 0..n {
            logger.frame(Frame {
                tick: i,
                t_s: i as f64 * 0.01,
                ..Frame::default()
            });
        }
        logger.event(Event {
            tick: n,
            t_s: n as f64 * 0.01,
            level: Level::Warn,
            text: "failsafe: test".into(),
        });
        let stats = logger.shutdown().unwrap();
        assert_eq!(stats.frames + stats.dropped_frames, n, "{stats:?}");
        // Drops prove the producer did not wait for the writer.
        assert!(
            stats.dropped_frames > 0,
            "a queue of 8 cannot keep up with a tight loop: {stats:?}"
        );
        assert_eq!((stats.events, stats.dropped_events), (1, 0));
        // The file is complete and holds the frames that were written, and the event.
        let review = crate::review_file(&path, false).unwrap();
        assert!(review.complete);
        assert_eq!(review.failsafes.len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
