//! The simulator: state, environment, the kinetic derivative and a fixed-step RK4 step.

use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Vector8;
use crate::model::{coriolis_force, damping_force};
use crate::vehicle::Params;

/// Default plant time step, s (1 kHz).
pub const DEFAULT_DT_S: f64 = 0.001;

/// Vehicle state: position in NED, attitude as a unit quaternion (BODY → NED), and ν in BODY.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// p = [x y z] in NED, m (z is depth).
    pub position_ned_m: Vector3<f64>,
    /// Rotation from BODY to NED, q = [η ε₁ ε₂ ε₃] (thesis 4.26–4.35).
    pub ned_from_body: UnitQuaternion<f64>,
    /// ν = [u v w p q r] in BODY, m/s and rad/s.
    pub nu: Vector6<f64>,
}

impl State {
    /// State at pose η = [x y z φ θ ψ] (NED, rad) with body velocity ν.
    pub fn from_eta(eta: &Vector6<f64>, nu: &Vector6<f64>) -> State {
        State {
            position_ned_m: Vector3::new(eta[0], eta[1], eta[2]),
            ned_from_body: UnitQuaternion::from_euler_angles(eta[3], eta[4], eta[5]),
            nu: *nu,
        }
    }

    /// At rest at pose η.
    pub fn at_rest(eta: &Vector6<f64>) -> State {
        State::from_eta(eta, &Vector6::zeros())
    }

    /// η = [x y z φ θ ψ] with Euler angles from the quaternion (ZYX, 4.17).
    pub fn eta(&self) -> Vector6<f64> {
        let (roll, pitch, yaw) = self.ned_from_body.euler_angles();
        let p = self.position_ned_m;
        Vector6::new(p.x, p.y, p.z, roll, pitch, yaw)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position_ned_m.iter().all(|x| x.is_finite())
            && self.ned_from_body.coords.iter().all(|x| x.is_finite())
            && self.nu.iter().all(|x| x.is_finite())
    }

    /// Velocity over ground in NED, m/s: ṗ = R_b^n(q) v (4.30).
    pub fn velocity_ned_m_s(&self) -> Vector3<f64> {
        self.ned_from_body * self.nu.fixed_rows::<3>(0).into_owned()
    }
}

/// The water around the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Constant, irrotational current in NED, m/s (thesis §6.3.2, Fossen 2011 §10.3).
    pub current_ned_m_s: Vector3<f64>,
}

impl Environment {
    /// Still water.
    pub fn still() -> Environment {
        Environment::default()
    }

    /// A constant NED current, m/s.
    pub fn with_current(current_ned_m_s: Vector3<f64>) -> Environment {
        Environment { current_ned_m_s }
    }

    /// The current of thesis 6.15: the nominal current scaled by (1 + δ), one δ ~ U(−f, f) per
    /// trial from a ChaCha8 generator seeded with `seed` (for [c c c] this is [c+ε, c+ε, c+ε]
    /// with ε ~ U(−f c, f c)).
    pub fn with_noisy_current(
        nominal_ned_m_s: Vector3<f64>,
        fraction: f64,
        seed: u64,
    ) -> Environment {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6375_7272_656e_7421);
        let delta = if fraction > 0.0 {
            rng.random_range(-fraction..=fraction)
        } else {
            0.0
        };
        Environment::with_current(nominal_ned_m_s * (1.0 + delta))
    }
}

/// What drives the plant during one step (held constant over the step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation {
    /// Normalised thruster commands u ∈ [−1, 1] (clamped), through the thrust curve and T.
    Thrusters(Vector8),
    /// A wrench τ = [X Y Z K M N] in BODY (N, N·m), applied directly.
    BodyWrench(Vector6<f64>),
}

impl Actuation {
    /// No thrust.
    pub const NONE: Actuation = Actuation::BodyWrench(Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0));

    /// The BODY wrench this actuation applies, τ = T F(u) (4.58) or the wrench itself.
    #[inline]
    pub fn tau(&self, params: &Params) -> Vector6<f64> {
        match self {
            Actuation::Thrusters(u) => params.t() * params.thrust_curve().forces_n(u),
            Actuation::BodyWrench(tau) => *tau,
        }
    }

    fn is_finite(&self) -> bool {
        match self {
            Actuation::Thrusters(u) => u.iter().all(|x| x.is_finite()),
            Actuation::BodyWrench(t) => t.iter().all(|x| x.is_finite()),
        }
    }
}

/// Why a step was refused. Nothing is integrated when a step fails.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A NaN or infinity in the named input.
    #[error("non-finite {0} rejected: the plant integrates finite values only")]
    NonFinite(&'static str),
    /// dt must be finite and > 0.
    #[error("time step dt_s = {0} rejected: expected a finite number > 0")]
    BadTimeStep(f64),
}

/// Time derivative of the state: ṗ (NED), q̇ (raw quaternion), ν̇ (BODY).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDot {
    /// ṗ = R_b^n(q) v, m/s.
    pub position_ned_m_s: Vector3<f64>,
    /// q̇ = ½ q ⊗ [0, ω] (= T_q(q) ω, 4.32–4.33).
    pub attitude: Quaternion<f64>,
    /// ν̇, m/s² and rad/s².
    pub nu: Vector6<f64>,
}

/// Kinetics and kinematics at (q, ν) under the constant wrench `tau` (BODY):
///
/// (M_RB + M_A) ν̇ = τ − C_RB(ν)ν − C_A(ν_r)ν_r − D(ν_r)ν_r − g(q) + M_A ν̇_c     (4.36)
///
/// with ν_r = ν − ν_c, ν_c = [Rᵀ v_c; 0] for the NED current v_c, and ν̇_c = [−ω × Rᵀv_c; 0] its
/// rate in the rotating BODY frame (the current is constant in NED, so M_A ν̇_r = M_A ν̇ − M_A ν̇_c).
/// `q` need not be exactly unit (RK4 stages): it is normalised here.
#[inline]
pub fn derivative(
    q: &Quaternion<f64>,
    nu: &Vector6<f64>,
    tau: &Vector6<f64>,
    params: &Params,
    env: &Environment,
) -> StateDot {
    let uq = UnitQuaternion::new_normalize(*q);
    let rot = uq.to_rotation_matrix();
    let v = nu.fixed_rows::<3>(0).into_owned();
    let omega = nu.fixed_rows::<3>(3).into_owned();
    let vc_b = rot.inverse_transform_vector(&env.current_ned_m_s);
    let nu_c = Vector6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0);
    let nu_r = nu - nu_c;
    let vc_dot = -omega.cross(&vc_b);
    let nu_c_dot = Vector6::new(vc_dot.x, vc_dot.y, vc_dot.z, 0.0, 0.0, 0.0);

    let rhs = tau
        - coriolis_force(params.m_rb(), nu)
        - coriolis_force(params.m_a(), &nu_r)
        - damping_force(params.linear_damping(), params.quadratic_damping(), &nu_r)
        - params.hydrostatics().restoring(&rot)
        + params.m_a() * nu_c_dot;
    let nu_dot = params.m_inv() * rhs;
    let q_dot = uq.quaternion() * Quaternion::from_imag(omega) * 0.5;
    StateDot {
        position_ned_m_s: rot * v,
        attitude: q_dot,
        nu: nu_dot,
    }
}

/// One fixed-step RK4 step of length `dt_s` with the actuation held constant (zero-order hold).
/// A pure function: the same inputs give the same bits. The quaternion is renormalised at the
/// end of the step. Non-finite state, actuation, current or dt are rejected, never integrated.
pub fn step(
    state: &State,
    actuation: &Actuation,
    params: &Params,
    env: &Environment,
    dt_s: f64,
) -> Result<State, SimError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(SimError::BadTimeStep(dt_s));
    }
    if !actuation.is_finite() {
        return Err(SimError::NonFinite("actuation"));
    }
    if !env.current_ned_m_s.iter().all(|x| x.is_finite()) {
        return Err(SimError::NonFinite("current"));
    }
    if !state.is_finite() {
        return Err(SimError::NonFinite("state"));
    }
    let tau = actuation.tau(params);
    let next = rk4(state, &tau, params, env, dt_s);
    if next.is_finite() {
        Ok(next)
    } else {
        Err(SimError::NonFinite("result of the step (diverged)"))
    }
}

#[inline]
fn rk4(s: &State, tau: &Vector6<f64>, params: &Params, env: &Environment, h: f64) -> State {
    let p0 = s.position_ned_m;
    let q0 = *s.ned_from_body.quaternion();
    let nu0 = s.nu;
    let k1 = derivative(&q0, &nu0, tau, params, env);
    let k2 = derivative(
        &(q0 + k1.attitude * (h / 2.0)),
        &(nu0 + k1.nu * (h / 2.0)),
        tau,
        params,
        env,
    );
    let k3 = derivative(
        &(q0 + k2.attitude * (h / 2.0)),
        &(nu0 + k2.nu * (h / 2.0)),
        tau,
        params,
        env,
    );
    let k4 = derivative(
        &(q0 + k3.attitude * h),
        &(nu0 + k3.nu * h),
        tau,
        params,
        env,
    );
    let w = h / 6.0;
    State {
        position_ned_m: p0
            + (k1.position_ned_m_s
                + (k2.position_ned_m_s + k3.position_ned_m_s) * 2.0
                + k4.position_ned_m_s)
                * w,
        ned_from_body: UnitQuaternion::new_normalize(
            q0 + (k1.attitude + (k2.attitude + k3.attitude) * 2.0 + k4.attitude) * w,
        ),
        nu: nu0 + (k1.nu + (k2.nu + k3.nu) * 2.0 + k4.nu) * w,
    }
}

/// Relative velocity ν_r = ν − ν_c (4.37) of a state in the given water, BODY.
pub fn relative_velocity(state: &State, env: &Environment) -> Vector6<f64> {
    let vc_b = state
        .ned_from_body
        .inverse_transform_vector(&env.current_ned_m_s);
    state.nu - Vector6::new(vc_b.x, vc_b.y, vc_b.z, 0.0, 0.0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eta0() -> Vector6<f64> {
        Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    }

    #[test]
    fn non_finite_inputs_are_rejected_not_integrated() {
        let p = Params::bluerov2_heavy();
        let s = State::at_rest(&eta0());
        let env = Environment::still();
        let mut u = Vector8::zeros();
        u[2] = f64::NAN;
        assert_eq!(
            step(&s, &Actuation::Thrusters(u), &p, &env, 0.001),
            Err(SimError::NonFinite("actuation"))
        );
        let tau = Vector6::new(f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(step(&s, &Actuation::BodyWrench(tau), &p, &env, 0.001).is_err());
        let bad_env = Environment::with_current(Vector3::new(0.0, f64::NAN, 0.0));
        assert_eq!(
            step(&s, &Actuation::NONE, &p, &bad_env, 0.001),
            Err(SimError::NonFinite("current"))
        );
        assert_eq!(
            step(&s, &Actuation::NONE, &p, &env, 0.0),
            Err(SimError::BadTimeStep(0.0))
        );
        assert!(step(&s, &Actuation::NONE, &p, &env, f64::NAN).is_err());
        let mut bad = s;
        bad.nu[4] = f64::NAN;
        assert_eq!(
            step(&bad, &Actuation::NONE, &p, &env, 0.001),
            Err(SimError::NonFinite("state"))
        );
    }

    #[test]
    fn thrust_commands_map_through_t_and_k() {
        let p = Params::bluerov2_heavy();
        let mut u = Vector8::zeros();
        u[0] = 0.5; // T1 at 20 N
        let tau = Actuation::Thrusters(u).tau(&p);
        assert!((tau[0] - 20.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!((tau[1] + 20.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!((tau[5] + 20.0 * 0.18879).abs() < 1e-3);
    }

    #[test]
    fn at_rest_the_vehicle_starts_rising_at_net_buoyancy_over_heave_inertia() {
        let p = Params::bluerov2_heavy();
        let s = State::at_rest(&eta0());
        let d = derivative(
            s.ned_from_body.quaternion(),
            &s.nu,
            &Vector6::zeros(),
            &p,
            &Environment::still(),
        );
        // ẇ = −2 N / (m + m_A,heave) with the z_g coupling absent in heave.
        assert!((d.nu[2] + 2.0 / (11.5 + 14.57)).abs() < 1e-3, "{}", d.nu);
    }

    #[test]
    fn noisy_current_is_seeded_and_bounded() {
        let c = Vector3::new(0.25, 0.25, 0.25);
        let a = Environment::with_noisy_current(c, 0.1, 3);
        assert_eq!(a, Environment::with_noisy_current(c, 0.1, 3));
        assert_ne!(a, Environment::with_noisy_current(c, 0.1, 4));
        for i in 0..3 {
            assert!((0.225..=0.275).contains(&a.current_ned_m_s[i]));
        }
        assert_eq!(a.current_ned_m_s[0], a.current_ned_m_s[2]);
    }
}
