//! Links to a vehicle behind one [`Link`] trait: the embedded simulator now, Zenoh and MAVLink
//! (ArduSub dialect) later. Only this crate knows zenoh and mavlink types; the rest of the
//! workspace sees tether's own message types ([`Command`], [`Telemetry`], [`SimControl`]).
//!
//! Dependency direction: `autopilot` ← `transport` ← `console`.

pub mod link;
pub mod sim;

pub use link::{Command, Link, LinkClock, LinkError, SimControl, Telemetry};
pub use sim::{EmbeddedSim, SimConfig};
pub use tether_autopilot as autopilot;
