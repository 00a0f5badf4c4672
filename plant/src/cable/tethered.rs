//! The umbilical on a vehicle: a [`CableState`] whose first node rides on the vehicle's tether
//! attachment point and whose last is an anchor (a boat at the surface, fixed or moving, or a
//! clump weight), coupled to the plant's step by [`crate::Simulator`].
//!
//! Coupling (predictor–corrector, explicit): the cable's pull at the start of a plant step, F₀
//! (NED, at the attachment point r_a in BODY), as the wrench τ_c = [Rᵀ F; r_a × Rᵀ F] held
//! over the vehicle's RK4 step (as the actuation is) predicts the vehicle's motion; the cable
//! advances along it in sub-steps of at most half [`CableParams::max_dt_s`], its vehicle end
//! moving at the mean velocity of the attachment point; the vehicle's step is then taken again
//! under the mean of F₀ and the pull at the end, F₁ (Heun's scheme on the coupling). Holding F₀
//! alone (forward Euler on the coupling) fed energy into the vehicle bouncing on the first
//! segment's spring EA / l₀ and never let a taut cable settle; the mean of the two does. The
//! vehicle's step must stay well inside the spring's period: dt √(EA / (l₀ m_vehicle)) ≪ 2
//! (Fathom, 20 segments of 5 m on the BlueROV2 Heavy at 10 ms: 0.15).

use nalgebra::{Vector3, Vector6};

use super::{CableEnds, CableParams, CableState};
use crate::simulator::{Environment, State};

/// A tether from a vehicle to an anchor.
#[derive(Debug, Clone, PartialEq)]
pub struct Tether {
    /// The cable.
    pub params: CableParams,
    /// Where the cable leaves the vehicle, BODY, m (the BlueROV2's penetrator is at the rear).
    pub attachment_body_m: Vector3<f64>,
    /// The anchor's position, NED, m.
    pub anchor_ned_m: Vector3<f64>,
    /// The anchor's velocity, NED, m/s (a boat under way; zero for a fixed point).
    pub anchor_velocity_ned_m_s: Vector3<f64>,
    /// The nodes.
    pub state: CableState,
}

impl Tether {
    /// A tether laid straight from `vehicle`'s attachment point to the anchor, at rest.
    pub fn new(
        params: CableParams,
        attachment_body_m: Vector3<f64>,
        anchor_ned_m: Vector3<f64>,
        anchor_velocity_ned_m_s: Vector3<f64>,
        vehicle: &State,
    ) -> Tether {
        let ends = CableEnds {
            vehicle: (
                Self::attachment_ned(vehicle, &attachment_body_m),
                Vector3::zeros(),
            ),
            anchor: (anchor_ned_m, anchor_velocity_ned_m_s),
        };
        Tether {
            params,
            attachment_body_m,
            anchor_ned_m,
            anchor_velocity_ned_m_s,
            state: CableState::straight(&params, &ends),
        }
    }

    /// The attachment point of `vehicle`, NED, m.
    fn attachment_ned(vehicle: &State, attachment_body_m: &Vector3<f64>) -> Vector3<f64> {
        vehicle.position_ned_m + vehicle.ned_from_body * attachment_body_m
    }

    /// The cable's pull on the vehicle now, NED, N.
    pub fn force_ned_n(&self, env: &Environment) -> Vector3<f64> {
        self.state
            .vehicle_force_ned_n(&self.params, &env.current_ned_m_s)
    }

    /// The cable's wrench on `vehicle`, BODY: [Rᵀ F; r_a × Rᵀ F] (N, N·m).
    pub fn wrench_body(&self, vehicle: &State, env: &Environment) -> Vector6<f64> {
        let f_body = vehicle.ned_from_body.inverse() * self.force_ned_n(env);
        let m = self.attachment_body_m.cross(&f_body);
        Vector6::new(f_body.x, f_body.y, f_body.z, m.x, m.y, m.z)
    }

    /// Advances the cable over the vehicle's step from `before` to `after` (`dt_s` long).
    pub fn advance(&mut self, before: &State, after: &State, env: &Environment, dt_s: f64) {
        let p0 = Self::attachment_ned(before, &self.attachment_body_m);
        let p1 = Self::attachment_ned(after, &self.attachment_body_m);
        let v = (p1 - p0) / dt_s;
        let substeps = (dt_s / (0.5 * self.params.max_dt_s())).ceil().max(1.0) as usize;
        let h = dt_s / substeps as f64;
        for k in 0..substeps {
            let t = k as f64 * h;
            let ends = CableEnds {
                vehicle: (p0 + v * t, v),
                anchor: (self.anchor_ned_m, self.anchor_velocity_ned_m_s),
            };
            self.state
                .step(&self.params, &ends, &env.current_ned_m_s, h);
            self.anchor_ned_m += self.anchor_velocity_ned_m_s * h;
        }
    }
}
