//! [`PerSensor`]: one value per instrument, by name. What used to be `[T; 5]` arrays indexed by
//! a kind's position: a kind added to [`SensorKind`] is now a compile error in
//! [`PerSensor::get`] and [`PerSensor::from_fn`] until it has a field here, never an index out
//! of range at run time.

use std::ops::{Index, IndexMut};

use serde::{Deserialize, Serialize};

use super::SensorKind;

/// One `T` per instrument.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PerSensor<T> {
    /// Pressure depth.
    pub depth: T,
    /// Gyro and accelerometer.
    pub imu: T,
    /// Magnetic heading.
    pub compass: T,
    /// Doppler velocity log.
    pub dvl: T,
    /// Acoustic position fix (USBL or SBL).
    pub usbl: T,
}

impl<T> PerSensor<T> {
    /// `f(kind)` for every kind.
    pub fn from_fn(mut f: impl FnMut(SensorKind) -> T) -> PerSensor<T> {
        PerSensor {
            depth: f(SensorKind::Depth),
            imu: f(SensorKind::Imu),
            compass: f(SensorKind::Compass),
            dvl: f(SensorKind::Dvl),
            usbl: f(SensorKind::Usbl),
        }
    }
    /// The same value for every kind.
    pub fn splat(x: T) -> PerSensor<T>
    where
        T: Clone,
    {
        PerSensor::from_fn(|_| x.clone())
    }
    /// The value of `kind`.
    pub fn get(&self, kind: SensorKind) -> &T {
        match kind {
            SensorKind::Depth => &self.depth,
            SensorKind::Imu => &self.imu,
            SensorKind::Compass => &self.compass,
            SensorKind::Dvl => &self.dvl,
            SensorKind::Usbl => &self.usbl,
        }
    }
    /// The value of `kind`, to change.
    pub fn get_mut(&mut self, kind: SensorKind) -> &mut T {
        match kind {
            SensorKind::Depth => &mut self.depth,
            SensorKind::Imu => &mut self.imu,
            SensorKind::Compass => &mut self.compass,
            SensorKind::Dvl => &mut self.dvl,
            SensorKind::Usbl => &mut self.usbl,
        }
    }
    /// (kind, value) in [`SensorKind::ALL`] order.
    pub fn iter(&self) -> impl Iterator<Item = (SensorKind, &T)> {
        SensorKind::ALL.into_iter().map(move |k| (k, self.get(k)))
    }
    /// `f(kind, value)` for every kind.
    pub fn map<U>(&self, mut f: impl FnMut(SensorKind, &T) -> U) -> PerSensor<U> {
        PerSensor::from_fn(|k| f(k, self.get(k)))
    }
}

impl<T> Index<SensorKind> for PerSensor<T> {
    type Output = T;
    fn index(&self, kind: SensorKind) -> &T {
        self.get(kind)
    }
}

impl<T> IndexMut<SensorKind> for PerSensor<T> {
    fn index_mut(&mut self, kind: SensorKind) -> &mut T {
        self.get_mut(kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_its_own_field_in_all_order() {
        let p = PerSensor::from_fn(|k| k.name());
        let names: Vec<_> = p.iter().map(|(k, n)| (k, *n)).collect();
        assert_eq!(names.len(), SensorKind::ALL.len());
        for (k, n) in names {
            assert_eq!(n, k.name());
            assert_eq!(p[k], k.name());
        }
        let mut q = PerSensor::splat(0u32);
        q[SensorKind::Dvl] += 3;
        assert_eq!((q.dvl, q.usbl, q.depth), (3, 0, 0));
        assert_eq!(q.map(|_, x| x * 2).dvl, 6);
    }
}
