//! Autopilot: controllers (linear PID, model-based PID), control allocation, references and
//! goals, modes, step-response metrics and system identification (thesis chapter 6).
//!
//! Pure library like `tether-plant`: no threads, no I/O, no clocks. Built by issue #3; this
//! skeleton only fixes the crate's place in the dependency graph (`plant` ← `autopilot`).

pub use tether_plant as plant;
