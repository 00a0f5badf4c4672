//! Autopilot (thesis chapter 6): the linear and the nonlinear model-based PID behind one
//! [`Controller`] trait, control allocation with explicit saturation, references and goals,
//! step-response metrics, and a lock-step closed-loop runner for headless experiments.
//!
//! Pure library like `tether-plant`: no threads, no I/O, no clocks. Everything takes `dt_s`
//! and state and returns new values, so every experiment is deterministic.

pub mod allocation;
pub mod closed_loop;
pub mod controller;
pub mod controller_spec;
pub mod experiments;
pub mod fixtures;
pub mod joystick;
pub mod metrics;
pub mod modes;
pub mod navigation;
pub mod pilot;
pub mod reference;
pub mod robust;
pub mod sticks;
pub mod sysid;

pub use allocation::{Allocation, AllocationMethod, Allocator};
pub use closed_loop::{ClosedLoop, LoopConfig};
pub use controller::{ControlInput, Controller, ControllerKind, Derivative, PidGains};
pub use controller_spec::ControllerSpec;
pub use metrics::StepMetrics;
pub use modes::{Failsafe, Mode, ModeEvent};
pub use pilot::{Autopilot, Goal, Measurement};
pub use reference::{HoldMask, Reference};
