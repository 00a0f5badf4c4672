//! The fixed inputs that `tether bench controller`, the criterion benches and the allocation
//! tests time and count: one controller input off its goal and one goal ramp, so every figure
//! they print is of the same case.

use nalgebra::{Vector3, Vector6};

use crate::controller::ControlInput;
use crate::reference::{GoalRamp, HoldMask, Reference};

/// A vehicle 0.3 m, 0.2 m and 0.4 m off its goal in translation and a few hundredths of a
/// radian in attitude, moving slowly, in a 0.2/0.2/0 m/s current it is told, with the last
/// tick's achieved wrench: every term of every controller is non-zero.
pub fn control_input() -> ControlInput {
    ControlInput {
        eta: Vector6::new(0.3, -0.2, 10.4, 0.05, -0.03, 0.2),
        nu: Vector6::new(0.1, 0.05, -0.02, 0.01, 0.02, -0.03),
        reference: Reference::hold(Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.5)),
        current_ned_m_s: Vector3::new(0.2, 0.2, 0.0),
        mask: HoldMask::ALL,
        tau_achieved: Some(Vector6::new(5.0, -2.0, 3.0, 0.1, 0.0, 0.4)),
    }
}

/// The goal ramp of issue #32's worst moves trial (2.5 m and 1.6 rad at 0.25 m/s and rad/s).
pub fn goal_ramp() -> GoalRamp {
    GoalRamp::new(
        &Vector6::new(0.0, 0.0, 12.0, 0.0, 0.0, -2.9),
        &Vector6::new(0.8, 2.4, 11.6, 0.0, 0.0, 1.6),
        0.0,
        0.25,
        0.25,
    )
}
