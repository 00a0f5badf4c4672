//! Sensor samples the console's queue drops (issue #46): counted by the link per instrument
//! ([`LinkHealth::samples_dropped`]), shown in the TUI and recorded; a drop that goes on is a
//! warning event, once per episode.

use tether_plant::sensors::{PerSensor, SensorKind};
use tether_recordings::{EventKind, Level};
use tether_transport::LinkHealth;

use super::PilotCore;

/// The drop rate is judged over windows of this long, s.
pub(crate) const WINDOW_S: f64 = 1.0;
/// Windows in a row with drops before the warning: a drop that goes on, not one hiccup.
pub(crate) const SUSTAINED_WINDOWS: u32 = 2;

/// Per instrument: the count at the window's start, the windows in a row with drops, and
/// whether this episode was reported.
#[derive(Debug, Clone, Default)]
pub(super) struct DropWatch {
    window_start_s: Option<f64>,
    at_start: PerSensor<u64>,
    dropping: PerSensor<u32>,
    warned: PerSensor<bool>,
}

impl DropWatch {
    /// At `now_s` with the link's counts so far: per instrument, Some(drops in the last window)
    /// when its drop has just become sustained.
    fn update(&mut self, now_s: f64, dropped: &PerSensor<u64>) -> PerSensor<Option<u64>> {
        let mut out = PerSensor::default();
        let Some(start) = self.window_start_s else {
            self.window_start_s = Some(now_s);
            self.at_start = *dropped;
            return out;
        };
        if now_s - start < WINDOW_S {
            return out;
        }
        for k in SensorKind::ALL {
            let n = dropped[k].saturating_sub(self.at_start[k]);
            if n == 0 {
                self.dropping[k] = 0;
                self.warned[k] = false;
                continue;
            }
            self.dropping[k] += 1;
            if self.dropping[k] >= SUSTAINED_WINDOWS && !self.warned[k] {
                self.warned[k] = true;
                out[k] = Some(n);
            }
        }
        self.window_start_s = Some(now_s);
        self.at_start = *dropped;
        out
    }
}

impl PilotCore {
    /// Watches the link's dropped samples: a sustained drop is a warning.
    pub(super) fn watch_drops(&mut self, health: &LinkHealth) {
        let due = self.drops.update(self.now_s, &health.samples_dropped);
        for (k, n) in due.iter() {
            if let Some(n) = *n {
                self.event_of(
                    Level::Warn,
                    EventKind::SamplesDropped(k),
                    format!(
                        "{}: {n} samples dropped in the last {WINDOW_S:.0} s — the console is not draining its sensor queue, the filter misses them",
                        k.name()
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sustained_drop_warns_once_per_episode_and_a_hiccup_not_at_all() {
        let mut w = DropWatch::default();
        let mut d = PerSensor::splat(0u64);
        let mut warned = Vec::new();
        // 10 s at 10 Hz: the DVL drops one sample at 2.0 s (a hiccup); the IMU drops 50 a
        // second from 4 to 7 s, then again from 8.5 s.
        for step in 0..=100u32 {
            let t = f64::from(step) * 0.1;
            if step == 20 {
                d.dvl += 1;
            }
            if (40..70).contains(&step) || step >= 85 {
                d.imu += 5;
            }
            for (k, n) in w.update(t, &d).iter() {
                if let Some(n) = n {
                    warned.push((t, k, *n));
                }
            }
        }
        assert_eq!(warned.len(), 2, "{warned:?}");
        // At the end of the second window with drops ((3, 4] had the first 5, (4, 5] 50).
        assert_eq!(warned[0].1, SensorKind::Imu);
        assert!(
            (warned[0].0 - 5.0).abs() < 1e-9 && warned[0].2 == 50,
            "{warned:?}"
        );
        // (7, 8] was clean: a new episode from 8.5 s, warned at the end of its second window.
        assert!((warned[1].0 - 10.0).abs() < 1e-9, "{warned:?}");
        assert_eq!((warned[1].1, warned[1].2), (SensorKind::Imu, 50));
    }
}
