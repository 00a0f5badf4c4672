//! Links to a vehicle behind one [`Link`] trait: the embedded simulator ([`embedded`]), Zenoh
//! ([`zenoh`]) and MAVLink (ArduSub dialect, [`mavlink`]; over BlueOS's Zenoh topics too,
//! [`blueos`]); ArduSub's conventions as pure
//! functions ([`ardusub`]) and tether's plant as ArduSub SITL's physics ([`ardupilot_json`]). Only this crate knows zenoh and mavlink types; the rest of the
//! workspace sees tether's own message types ([`Command`], [`Telemetry`], [`SimControl`]) and
//! opens links by name ([`LinkSpec`], [`connect`]).
//!
//! Dependency direction: `plant` ← `autopilot` ← `transport` ← `console`.

pub mod address;
pub mod ardupilot_json;
pub mod ardusub;
pub mod blueos;
pub mod embedded;
pub mod link;
pub mod mavlink;
pub mod realtime;
pub mod spec;
pub mod vehicle_id;
pub mod video;
pub mod wire;
pub mod zenoh;

pub use self::zenoh::{ServeConfig, VehicleInfo, ZenohLink, ZenohOptions};
pub use address::{Address, AddressError};
pub use embedded::{EmbeddedSim, OBSERVE_PERIOD_S, Observer, SAMPLE_QUEUE, SensorSetup, SimConfig};
pub use link::{
    Battery, CameraMount, CancelToken, Capabilities, Command, Heard, HeardHeartbeat, Link,
    LinkClock, LinkError, LinkHealth, LinkNotice, Setpoint, SimControl, StopReason, Telemetry,
    VehicleMode,
};
pub use mavlink::{MavlinkLink, MavlinkOptions, SigningKey};
pub use spec::{ConnectOptions, LinkSpec, connect, connect_ground_station};
