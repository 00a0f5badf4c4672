//! Links to a vehicle behind one [`Link`] trait: the embedded simulator, Zenoh and MAVLink
//! (ArduSub dialect). Only this crate knows zenoh and mavlink types; the rest of the
//! workspace sees tether's own message types ([`Command`], [`Telemetry`], [`SimControl`]) and
//! opens links by name ([`LinkSpec`], [`connect`]).
//!
//! Dependency direction: `plant` ← `autopilot` ← `transport` ← `console`.

pub mod address;
pub mod link;
pub mod mavlink;
pub mod sim;
pub mod spec;
pub mod vehicle_id;
pub mod wire;
pub mod zenoh_link;

pub use address::{Address, AddressError};
pub use link::{
    CancelToken, Capabilities, Command, Link, LinkClock, LinkError, LinkHealth, Setpoint,
    SimControl, StopReason, Telemetry, VehicleMode,
};
pub use mavlink::{MavlinkLink, MavlinkOptions, SigningKey};
pub use sim::{EmbeddedSim, SensorSetup, SimConfig};
pub use spec::{ConnectOptions, LinkSpec, connect};
pub use zenoh_link::{ServeConfig, VehicleInfo, ZenohLink, ZenohOptions};
