//! The filter's process noise Q: what the model copy can get wrong, sized by the forces it adds
//! up rather than by their sum.
//!
//! The model's linear acceleration is v̇ = M⁻¹(τ − C_A(ν_r)ν_r − D(ν_r)ν_r − …) (thesis 4.36,
//! Fossen 2011 eq. 7.190). Each hydrodynamic term is uncertain by a fraction (the Monte Carlo
//! plants draw ±10–20 % per coefficient) and the thrust by its own. A vehicle holding station in
//! a 1 m/s current has a net acceleration of zero and drag and thrust of 100 N each: its model
//! errs by up to 20 N there, which a noise sized on the net (issue #32's tuning) called zero.
//! Per linear axis i the model's acceleration error is taken as
//! σ_i = f_h (|D(ν_r)ν_r|_i + |C_A(ν_r)ν_r|_i + |M_A ν̇|_i) / M_ii + f_τ |τ_i| / M_ii  (m/s²),
//! its white-noise density on the velocity σ_i per √Hz (a correlation time of about a second:
//! the error is a slowly varying force, which the DVL corrects at its ping rate), and the
//! accelerometer, which is compared with the model's acceleration, gets it in its R too.

use nalgebra::{Matrix3, Vector3, Vector6};
use tether_plant::Params;
use tether_plant::model::damping_force;
use tether_plant::sensors::SensorSuite;

use super::{
    EkfTuning, I_ACCEL_BIAS, I_ATTITUDE, I_CURRENT, I_GYRO_BIAS, I_HEADING_BIAS, I_POSITION,
    I_VELOCITY, N,
};

/// The model copy's uncertain terms, kept once per filter.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct UncertainTerms {
    linear_damping: Vector6<f64>,
    quadratic_damping: Vector6<f64>,
    /// The positive added-mass diagonal m_A (kg, kg·m²).
    added_mass: Vector6<f64>,
    /// 1 / M_ii of the linear axes, 1/kg.
    inv_mass: Vector3<f64>,
}

/// The model's uncertain linear accelerations at one predict, m/s² per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GrossAccel {
    /// (|D ν_r| + |C_A ν_r| + |M_A ν̇|) / M_ii.
    pub hydrodynamic: Vector3<f64>,
    /// |τ| / M_ii.
    pub thrust: Vector3<f64>,
}

impl GrossAccel {
    /// σ of the model's linear acceleration per axis under `tuning`, m/s².
    pub fn sigma(&self, tuning: &EkfTuning) -> Vector3<f64> {
        self.hydrodynamic * tuning.hydrodynamic_error_fraction
            + self.thrust * tuning.thrust_error_fraction
    }
}

impl UncertainTerms {
    /// The terms of `model`.
    pub fn of(model: &Params) -> UncertainTerms {
        let m = model.m();
        UncertainTerms {
            linear_damping: *model.linear_damping(),
            quadratic_damping: *model.quadratic_damping(),
            added_mass: -model.file().added_mass_vector(),
            inv_mass: Vector3::new(1.0 / m[(0, 0)], 1.0 / m[(1, 1)], 1.0 / m[(2, 2)]),
        }
    }

    /// The gross uncertain accelerations at (R, v, ω) in the current `current_ned` under `tau`,
    /// with `nu_dot` the model's ν̇ there: ν_r = [v − Rᵀ v_c; ω], C_A's linear rows
    /// −(M_A,1:3 v_r) × ω (Fossen 2011 eq. 6.43 for a diagonal M_A).
    pub fn gross_linear_accel(
        &self,
        r: &Matrix3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        current_ned: &Vector3<f64>,
        tau: &Vector6<f64>,
        nu_dot: &Vector6<f64>,
    ) -> GrossAccel {
        let v_r = v - r.transpose() * current_ned;
        let nu_r = Vector6::new(v_r.x, v_r.y, v_r.z, w.x, w.y, w.z);
        let d = damping_force(&self.linear_damping, &self.quadratic_damping, &nu_r);
        let m_a = &self.added_mass;
        let b1 = Vector3::new(m_a[0] * v_r.x, m_a[1] * v_r.y, m_a[2] * v_r.z);
        let c_a = b1.cross(w);
        GrossAccel {
            hydrodynamic: Vector3::from_fn(|i, _| {
                (d[i].abs() + c_a[i].abs() + (m_a[i] * nu_dot[i]).abs()) * self.inv_mass[i]
            }),
            thrust: Vector3::from_fn(|i, _| tau[i].abs() * self.inv_mass[i]),
        }
    }
}

/// What the process noise of one predict depends on.
#[derive(Debug, Clone, Copy)]
pub(super) struct NoiseInputs<'a> {
    /// σ of the model's linear acceleration per axis, m/s² ([`GrossAccel::sigma`]).
    pub model_sigma: &'a Vector3<f64>,
    /// ω̂, rad/s.
    pub rate: &'a Vector3<f64>,
    /// |v̂_c|, m/s.
    pub current_speed_m_s: f64,
    /// σ of the hard-iron heading error, rad.
    pub heading_bias_sigma: f64,
    /// The gyro's white-noise density squared, rad²/s ([`gyro_density_sq`]).
    pub gyro_density_sq: f64,
    /// The velocity rests on the model alone (no DVL lately).
    pub model_only: bool,
}

/// The gyro's white noise turns the attitude: σ per sample at its rate is a density σ/√rate,
/// rad/s per √Hz; its square (1e-8 with no IMU).
pub(super) fn gyro_density_sq(suite: &SensorSuite) -> f64 {
    suite
        .imu
        .map_or(1e-8, |s| s.gyro_noise_rad_s.powi(2) / s.rate_hz.max(1.0))
}

/// The diagonal of Q (variance per second of each error state, in the `I_*` order).
pub(super) fn noise(tuning: &EkfTuning, x: &NoiseInputs) -> [f64; N] {
    let t = tuning;
    let mut q = [0.0; N];
    let model_only = if x.model_only {
        t.model_only_accel_noise
    } else {
        0.0
    };
    let turn_rad_s = x.rate.norm();
    for i in 0..3 {
        q[I_POSITION + i] = 1e-8;
        q[I_ATTITUDE + i] = x.gyro_density_sq + 1e-10;
        q[I_VELOCITY + i] = (t.linear_accel_noise + model_only + x.model_sigma[i]).powi(2);
        // The model error the current estimate absorbs is fixed in BODY: as the vehicle turns
        // by dψ it moves in NED by up to |v_c| f dψ.
        q[I_CURRENT + i] = t.current_walk.powi(2)
            + (t.current_turn_fraction * x.current_speed_m_s).powi(2) * turn_rad_s;
        q[I_GYRO_BIAS + i] = t.gyro_bias_walk.powi(2);
        q[I_ACCEL_BIAS + i] = t.accel_bias_walk.powi(2);
    }
    // The hard-iron heading error moves by up to b/H per radian turned.
    q[I_HEADING_BIAS] = x.heading_bias_sigma.powi(2) * x.rate.z.abs() + 1e-12;
    q
}
