//! The scalar time series of a recording, as one table: each [`SeriesGroup`] is one entity
//! (one instance per series, so a group's samples share one set of time columns and row ids —
//! a third of the bytes of one entity per series), with its series' names, their legend and the
//! function that reads its values from a [`Frame`]. The recorder logs from this table, review
//! names its series from it, the blueprint's views and the tests check against it: a series
//! added here is logged, named and reviewed without another list to keep in step.

use tether_plant::kinematics::wrap_angle;
use tether_plant::sensors::SensorKind;

use crate::frame::Frame;
use crate::layout::{
    DOF_NAMES, INTERNALS_EVERY_TICKS, LINK_LOST, LINK_RTT, LINK_SAMPLES_DROPPED, NAV_SAMPLE_DEPTH,
    NAV_SAMPLE_HEADING, NIS_NAMES, NU_NAMES, SATURATION, SATURATION_MASK, SENSOR_NAMES, TAU_NAMES,
    TETHER_TENSION, THRUSTER_NAMES, nav_age,
};

/// The most series in one group (the eight thrusters).
pub const MAX_GROUP: usize = 8;

/// A group's values in one frame (the first [`SeriesGroup::len`] are used).
pub type GroupValues = [f64; MAX_GROUP];

/// How the viewer's legend names a group's series.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legend {
    /// Each series by its name.
    Names,
    /// `"<prefix> <name>"` (e.g. `goal x`).
    Before(&'static str),
    /// `"<name> <suffix>"` (e.g. `X commanded`).
    After(&'static str),
    /// A single series' label.
    Single(&'static str),
}

/// One entity of scalar series.
#[derive(Debug, Clone, Copy)]
pub struct SeriesGroup {
    /// Entity path.
    pub entity: &'static str,
    /// Prefix of its series' flat names (`pose` → `pose/x`, …; what `tether review` and its
    /// JSON call them).
    pub prefix: &'static str,
    /// The series' names; empty: a single series whose flat name is the entity path.
    pub names: &'static [&'static str],
    /// Their legend.
    pub legend: Legend,
    /// The group's values in a frame, or None when it is not logged at that tick (no goal, no
    /// observer, no navigation filter, not a 10 Hz tick, no reading).
    pub values: fn(&Frame) -> Option<GroupValues>,
}

impl SeriesGroup {
    /// Number of series.
    pub fn len(&self) -> usize {
        self.names.len().max(1)
    }

    /// Never true: a group has at least one series.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The flat names of its series, in order.
    pub fn flat_names(&self) -> Vec<String> {
        if self.names.is_empty() {
            vec![self.entity.to_owned()]
        } else {
            self.names
                .iter()
                .map(|n| format!("{}/{n}", self.prefix))
                .collect()
        }
    }

    /// The legend's labels, in order.
    pub fn legend_labels(&self) -> Vec<String> {
        match self.legend {
            Legend::Single(label) => vec![label.to_owned()],
            Legend::Names => self.names.iter().map(|n| (*n).to_owned()).collect(),
            Legend::Before(p) => self.names.iter().map(|n| format!("{p} {n}")).collect(),
            Legend::After(s) => self.names.iter().map(|n| format!("{n} {s}")).collect(),
        }
    }
}

const XYZ: [&str; 3] = ["x", "y", "z"];
const RPY: [&str; 3] = ["roll", "pitch", "yaw"];

/// `src` into the first entries of a group's values.
fn put<const N: usize>(src: [f64; N]) -> GroupValues {
    let mut v = [0.0; MAX_GROUP];
    v[..N].copy_from_slice(&src);
    v
}

fn three(v: &[f64], from: usize) -> GroupValues {
    put([v[from], v[from + 1], v[from + 2]])
}

/// Goal − pose, angles wrapped, for η components from..from+3.
fn goal_error(f: &Frame, from: usize) -> Option<GroupValues> {
    let g = f.goal?;
    Some(put(std::array::from_fn::<f64, 3, _>(|i| {
        let e = g[from + i] - f.eta[from + i];
        if from + i >= 3 { wrap_angle(e) } else { e }
    })))
}

/// Estimate − truth, angles wrapped, for η components from..from+3.
fn navigation_error(f: &Frame, from: usize) -> Option<GroupValues> {
    let n = f.navigation.as_ref()?;
    Some(put(std::array::from_fn::<f64, 3, _>(|i| {
        let e = n.eta_hat[from + i] - f.eta[from + i];
        if from + i >= 3 { wrap_angle(e) } else { e }
    })))
}

/// The controller's internals and the NIS are logged at 10 Hz ([`INTERNALS_EVERY_TICKS`]).
fn slow(f: &Frame) -> bool {
    f.tick.is_multiple_of(INTERNALS_EVERY_TICKS)
}

fn single(x: Option<f64>) -> Option<GroupValues> {
    x.map(|x| put([x]))
}

macro_rules! age {
    ($kind:expr) => {
        SeriesGroup {
            entity: nav_age($kind),
            prefix: nav_age($kind),
            names: &[],
            legend: Legend::Single("sample age (s)"),
            values: |f| single(f.navigation.as_ref()?.age_s[$kind]),
        }
    };
}

/// Every scalar series group, in logging order: pose 6, goal 6, error 6, τ commanded 6,
/// τ achieved 6, thrust 8, pwm 8, saturation 1, ν 6, link round trip and loss 2 (remote links
/// only), disturbance estimate 6 and the current it implies 3 (a controller with an observer),
/// the saturated thrusters' bit mask 1, the controller's integrators, feedforward and feedback
/// 6 + 6 + 6 (at 10 Hz, when a controller ran), and the navigation filter's estimate, its error
/// against the truth, its 1σ, its current and NEES 6 + 6 + 6 + 3 + 3, each instrument's sample
/// age 5, the depth, compass, DVL and USBL readings when one arrives 1 + 1 + 3 + 3, and the
/// mean NIS of the six streams 6 (at 10 Hz) (only when the autopilot flies on estimates).
pub const SERIES_GROUPS: [SeriesGroup; 44] = [
    SeriesGroup {
        entity: "pose/position",
        prefix: "pose",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| Some(three(f.eta.as_slice(), 0)),
    },
    SeriesGroup {
        entity: "pose/attitude",
        prefix: "pose",
        names: &RPY,
        legend: Legend::Names,
        values: |f| Some(three(f.eta.as_slice(), 3)),
    },
    SeriesGroup {
        entity: "goal/position",
        prefix: "goal",
        names: &XYZ,
        legend: Legend::Before("goal"),
        values: |f| Some(three(f.goal?.as_slice(), 0)),
    },
    SeriesGroup {
        entity: "goal/attitude",
        prefix: "goal",
        names: &RPY,
        legend: Legend::Before("goal"),
        values: |f| Some(three(f.goal?.as_slice(), 3)),
    },
    SeriesGroup {
        entity: "error/position",
        prefix: "error",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| goal_error(f, 0),
    },
    SeriesGroup {
        entity: "error/attitude",
        prefix: "error",
        names: &RPY,
        legend: Legend::Names,
        values: |f| goal_error(f, 3),
    },
    SeriesGroup {
        entity: "tau/commanded",
        prefix: "tau/commanded",
        names: &TAU_NAMES,
        legend: Legend::After("commanded"),
        values: |f| Some(put(f.tau_commanded)),
    },
    SeriesGroup {
        entity: "tau/achieved",
        prefix: "tau/achieved",
        names: &TAU_NAMES,
        legend: Legend::After("achieved"),
        values: |f| Some(put(f.tau_achieved)),
    },
    SeriesGroup {
        entity: "thrust",
        prefix: "thrust",
        names: &THRUSTER_NAMES,
        legend: Legend::Names,
        values: |f| Some(put(f.thrust_n)),
    },
    SeriesGroup {
        entity: "pwm",
        prefix: "pwm",
        names: &THRUSTER_NAMES,
        legend: Legend::Names,
        values: |f| Some(put(f.pwm_us)),
    },
    SeriesGroup {
        entity: SATURATION,
        prefix: SATURATION,
        names: &[],
        legend: Legend::Single("saturated thrusters"),
        values: |f| single(Some(f64::from(f.saturated))),
    },
    SeriesGroup {
        entity: "nu",
        prefix: "nu",
        names: &NU_NAMES,
        legend: Legend::Names,
        values: |f| {
            let nu: [f64; 6] = f.nu.into();
            Some(put(nu))
        },
    },
    SeriesGroup {
        entity: LINK_RTT,
        prefix: LINK_RTT,
        names: &[],
        legend: Legend::Single("round trip (ms)"),
        values: |f| single(f.link_rtt_s.map(|s| s * 1e3)),
    },
    SeriesGroup {
        entity: LINK_LOST,
        prefix: LINK_LOST,
        names: &[],
        legend: Legend::Single("telemetry lost"),
        values: |f| single(f.link_lost.map(|n| n as f64)),
    },
    SeriesGroup {
        entity: "estimate/disturbance",
        prefix: "estimate/disturbance",
        names: &TAU_NAMES,
        legend: Legend::Names,
        values: |f| f.disturbance_body.map(put),
    },
    SeriesGroup {
        entity: "estimate/current",
        prefix: "estimate/current",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| f.current_estimate_ned_m_s.map(put),
    },
    SeriesGroup {
        entity: SATURATION_MASK,
        prefix: SATURATION_MASK,
        names: &[],
        legend: Legend::Single("saturated (bit k: T(k+1))"),
        values: |f| single(Some(f64::from(f.saturated_mask))),
    },
    SeriesGroup {
        entity: "controller/integral",
        prefix: "controller/integral",
        names: &DOF_NAMES,
        legend: Legend::Before("∫e"),
        values: |f| f.integral_body.filter(|_| slow(f)).map(put),
    },
    SeriesGroup {
        entity: "controller/feedforward",
        prefix: "controller/feedforward",
        names: &TAU_NAMES,
        legend: Legend::After("feedforward"),
        values: |f| f.tau_feedforward.filter(|_| slow(f)).map(put),
    },
    SeriesGroup {
        entity: "controller/feedback",
        prefix: "controller/feedback",
        names: &TAU_NAMES,
        legend: Legend::After("feedback"),
        values: |f| f.tau_feedback.filter(|_| slow(f)).map(put),
    },
    SeriesGroup {
        entity: "navigation/estimate/position",
        prefix: "navigation/estimate",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| Some(three(&f.navigation.as_ref()?.eta_hat, 0)),
    },
    SeriesGroup {
        entity: "navigation/estimate/attitude",
        prefix: "navigation/estimate",
        names: &RPY,
        legend: Legend::Names,
        values: |f| Some(three(&f.navigation.as_ref()?.eta_hat, 3)),
    },
    SeriesGroup {
        entity: "navigation/error/position",
        prefix: "navigation/error",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| navigation_error(f, 0),
    },
    SeriesGroup {
        entity: "navigation/error/attitude",
        prefix: "navigation/error",
        names: &RPY,
        legend: Legend::Names,
        values: |f| navigation_error(f, 3),
    },
    SeriesGroup {
        entity: "navigation/sigma/position",
        prefix: "navigation/sigma",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| Some(three(&f.navigation.as_ref()?.sigma, 0)),
    },
    SeriesGroup {
        entity: "navigation/sigma/attitude",
        prefix: "navigation/sigma",
        names: &RPY,
        legend: Legend::Names,
        values: |f| Some(three(&f.navigation.as_ref()?.sigma, 3)),
    },
    SeriesGroup {
        entity: "navigation/current",
        prefix: "navigation/current",
        names: &XYZ,
        legend: Legend::Names,
        values: |f| Some(put(f.navigation.as_ref()?.current_ned_m_s)),
    },
    SeriesGroup {
        entity: "navigation/nees",
        prefix: "navigation/nees",
        names: &["position", "attitude", "velocity"],
        legend: Legend::Names,
        values: |f| Some(put(f.navigation.as_ref()?.nees)),
    },
    age!(SensorKind::Depth),
    age!(SensorKind::Imu),
    age!(SensorKind::Compass),
    age!(SensorKind::Dvl),
    age!(SensorKind::Usbl),
    SeriesGroup {
        entity: NAV_SAMPLE_DEPTH,
        prefix: NAV_SAMPLE_DEPTH,
        names: &[],
        legend: Legend::Single("depth reading (m)"),
        values: |f| single(f.navigation.as_ref()?.depth_m),
    },
    SeriesGroup {
        entity: NAV_SAMPLE_HEADING,
        prefix: NAV_SAMPLE_HEADING,
        names: &[],
        legend: Legend::Single("compass reading (rad)"),
        values: |f| single(f.navigation.as_ref()?.heading_rad),
    },
    SeriesGroup {
        entity: "navigation/sample/dvl",
        prefix: "navigation/sample/dvl",
        names: &["u", "v", "w"],
        legend: Legend::Before("DVL"),
        values: |f| f.navigation.as_ref()?.dvl_body_m_s.map(put),
    },
    SeriesGroup {
        entity: "navigation/sample/usbl",
        prefix: "navigation/sample/usbl",
        names: &XYZ,
        legend: Legend::Before("USBL"),
        values: |f| f.navigation.as_ref()?.usbl_ned_m.map(put),
    },
    SeriesGroup {
        entity: "navigation/nis",
        prefix: "navigation/nis",
        names: &NIS_NAMES,
        legend: Legend::After("NIS"),
        values: |f| Some(put(f.navigation.as_ref()?.nis)).filter(|_| slow(f)),
    },
    SeriesGroup {
        entity: TETHER_TENSION,
        prefix: TETHER_TENSION,
        names: &[],
        legend: Legend::Single("tension at the vehicle (N)"),
        values: |f| single(f.tether.map(|t| t.tension_at_vehicle_n())),
    },
    SeriesGroup {
        entity: "tether/pull",
        prefix: "tether/pull",
        names: &XYZ,
        legend: Legend::Before("pull NED"),
        values: |f| Some(put(f.tether?.pull_ned_n)),
    },
    SeriesGroup {
        entity: "battery/voltage",
        prefix: "battery/voltage",
        names: &[],
        legend: Legend::Single("battery voltage (V)"),
        values: |f| single(f.battery.map(|b| b.voltage_v)),
    },
    SeriesGroup {
        entity: "battery/current",
        prefix: "battery/current",
        names: &[],
        legend: Legend::Single("battery current (A)"),
        values: |f| single(f.battery.map(|b| b.current_a).filter(|x| x.is_finite())),
    },
    SeriesGroup {
        entity: "battery/charge",
        prefix: "battery/charge",
        names: &[],
        legend: Legend::Single("battery charge (%)"),
        values: |f| single(f.battery.map(|b| b.charge_pct).filter(|x| x.is_finite())),
    },
    SeriesGroup {
        entity: LINK_SAMPLES_DROPPED,
        prefix: LINK_SAMPLES_DROPPED,
        names: &SENSOR_NAMES,
        legend: Legend::Names,
        values: |f| {
            let d = f.samples_dropped?;
            Some(put(SensorKind::ALL.map(|k| d[k] as f64)))
        },
    },
];

/// Number of scalar series over all groups.
pub const SERIES: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < SERIES_GROUPS.len() {
        let k = SERIES_GROUPS[i].names.len();
        n += if k == 0 { 1 } else { k };
        i += 1;
    }
    n
};

/// The group whose entity is `entity`.
pub fn group(entity: &str) -> Option<&'static SeriesGroup> {
    SERIES_GROUPS.iter().find(|g| g.entity == entity)
}

/// The flat names (`pose/x`, …) of the series of group entity `entity`, if it is one.
pub fn flat_names(entity: &str) -> Option<Vec<String>> {
    group(entity).map(SeriesGroup::flat_names)
}

/// Every series' flat name, in table order.
pub fn flat_paths() -> Vec<String> {
    SERIES_GROUPS
        .iter()
        .flat_map(SeriesGroup::flat_names)
        .collect()
}

/// Every series' value in `f`, in table order (None where its group is not logged).
pub fn flat_values(f: &Frame) -> Vec<Option<f64>> {
    SERIES_GROUPS
        .iter()
        .flat_map(|g| {
            let v = (g.values)(f);
            (0..g.len()).map(move |i| v.map(|v| v[i]))
        })
        .collect()
}

#[cfg(test)]
mod tests;
