//! Links to a vehicle behind one `Link` trait: the embedded simulator, Zenoh and MAVLink
//! (ArduSub dialect). Only this crate knows zenoh and mavlink types; the rest of the workspace
//! sees tether's own message types. Built by the console and link issues; this skeleton fixes
//! the crate's place in the dependency graph (`autopilot` ← `transport` ← `console`).

pub use tether_autopilot as autopilot;
