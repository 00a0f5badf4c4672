//! An error-state extended Kalman filter for the BlueROV2: attitude as a unit quaternion with a
//! three-component error (no Euler singularity), position, ν, the water current and the sensor
//! biases the filter can see, predicted with the controller's own model copy.
//!
//! Nominal state x̂ = (p̂ NED, q̂ BODY→NED, ν̂ BODY, v̂_c NED, b̂_g, b̂_a, b̂_ψ); error state
//! δx = [δp δθ δν δv_c δb_g δb_a δb_ψ] (22), with the true attitude q = q̂ ⊗ Exp(δθ) (δθ in
//! BODY).
//!
//! **Predict** over dt with the commanded wrench τ (Euler step of the model, 4.36):
//! ν̂⁺ = ν̂ + f(q̂, ν̂, v̂_c, τ) dt, p̂⁺ = p̂ + R(q̂) v̂ dt, q̂⁺ = q̂ ⊗ Exp(ω̂ dt), biases and current
//! constant; P⁺ = Φ P Φᵀ + Q dt with Φ = I + A dt and the error dynamics
//! δṗ = R δv − R [v̂]× δθ, δθ̇ = −[ω̂]× δθ + δω, δν̇ = ∂f/∂ν δν + ∂f/∂θ δθ + ∂f/∂v_c δv_c
//! (the ν rows by forward differences of the model, 12 evaluations, refreshed at 12.5 Hz). Q carries the model's
//! error (the ±10 % the controller's copy has) as white acceleration noise, random walks on the
//! current and the biases, and on b_ψ a variance growth per radian turned (the hard-iron error
//! changes with heading).
//!
//! **Update** with each sample: innovation r = z − h(x̂), S = H P Hᵀ + R, NIS = rᵀ S⁻¹ r; a
//! sample with NIS above the χ² 99.99 % quantile of its dimension is rejected and counted;
//! otherwise K = P Hᵀ S⁻¹, δx = K r, P ← P − K S Kᵀ (symmetrised), δx injected into x̂ (the
//! reset Jacobian taken as I). Measurement models:
//! - depth: h = p_z; gyro: h = ω + b_g; accelerometer: h = v̇_model + ω × v − Rᵀ[0 0 g]ᵀ + b_a
//!   (H_θ = −[Rᵀ g]×, H_v = [ω]× + ∂v̇/∂v, H_c = ∂v̇/∂v_c); compass: h = ψ(q̂) + b_ψ (H_θ = [0, sin φ/cos θ, cos φ/cos θ]);
//!   DVL: h = v, R = σ² + (s |v̂|)² for its scale error s (a DVL over ground reads zero at rest;
//!   a constant velocity *bias* state was tried and dropped: learnt only through the USBL, it
//!   soaked up the model's error and offset a holding vehicle's position by up to 10 cm);
//!   USBL: h = p.
//!
//! **Late samples** (the USBL fix, the DVL ping) are fused at the time they were taken by
//! *delayed-state innovation*: r is formed against the estimate at that time as the filter now
//! sees it — today's p̂ (v̂) less what the prediction alone moved it since (a 2.56 s ring of the
//! cumulative predicted displacement Σ R v̂ dt and velocity change Σ f dt) — and the correction
//! is applied to the current state with the current covariance. Comparing with the estimate as
//! it *was* then would count every correction made since twice (a persistent 8 cm offset of a
//! holding vehicle, found by the consistency tests). It costs no re-propagation, so the tick's
//! cost stays flat; the approximation is that the covariance is today's, not the lagged one.

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use tether_plant::sensors::SensorSuite;
use tether_plant::simulator::derivative;
use tether_plant::{Environment, Eta, Params, State};

mod types;
mod update;

pub use types::{
    Channel, DVL_REENTRY_S, DVL_STALE_S, EkfTuning, Fusion, InnovationStats, Nees,
    REJECTIONS_BEFORE_RESET, chi2_gate,
};

/// Error-state dimension.
pub const N: usize = 22;
/// The error-state covariance P.
pub type Covariance = SMatrix<f64, N, N>;

/// Index of δp in the error state.
pub const I_POSITION: usize = 0;
/// Index of δθ (BODY).
pub const I_ATTITUDE: usize = 3;
/// Index of δv (linear ν).
pub const I_VELOCITY: usize = 6;
/// Index of δω (angular ν).
pub const I_RATE: usize = 9;
/// Index of δv_c (NED current).
pub const I_CURRENT: usize = 12;
/// Index of δb_g.
pub const I_GYRO_BIAS: usize = 15;
/// Index of δb_a.
pub const I_ACCEL_BIAS: usize = 18;
/// Index of δb_ψ.
pub const I_HEADING_BIAS: usize = 21;

/// The motion states p, θ, ν (the first 12): the only rows of the error dynamics A that are
/// not zero.
const MOTION: usize = 12;
/// Largest step of the current initialisation's Newton iteration, m/s.
const MAX_NEWTON_STEP_M_S: f64 = 0.5;

/// The model's Jacobian is refreshed every this many predicts (12.5 Hz at 100 Hz): it follows the
/// state, whose time constants are seconds.
const JACOBIAN_EVERY: u64 = 8;

/// Samples of p̂ and v̂ kept for late measurements (2.56 s at 100 Hz, above the 2 s latency a
/// sensors file may set).
const HISTORY: usize = 256;

/// [a]×, the cross-product matrix.
fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The navigation filter. Pure: `predict` and `update` change only it.
#[derive(Debug, Clone)]
pub struct Ekf {
    model: Params,
    suite: SensorSuite,
    tuning: EkfTuning,
    gravity_m_s2: f64,
    t_s: f64,
    p_ned: Vector3<f64>,
    q: UnitQuaternion<f64>,
    nu: Vector6<f64>,
    current_ned: Vector3<f64>,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    heading_bias: f64,
    /// σ of the hard-iron heading error, rad (from the suite, once).
    heading_bias_sigma: f64,
    cov: Covariance,
    nu_dot: Vector6<f64>,
    last_tau: Vector6<f64>,
    /// ∂ν̇/∂[δθ, ν, v_c] of the model, and the predicts done (for its refresh).
    model_jacobian: SMatrix<f64, 6, 12>,
    predicts: u64,
    /// When a DVL velocity was last fused, s (None: never).
    last_dvl_s: Option<f64>,
    /// When the DVL came back after dead reckoning, s.
    dvl_reentry_s: Option<f64>,
    /// ∂v̇/∂v and ∂v̇/∂v_c of the model at the last predict.
    dvdot_dv: Matrix3<f64>,
    dvdot_dc: Matrix3<f64>,
    /// (t, Σ predicted displacement R v̂ dt, Σ predicted Δv̂ f dt) at each predict: what the
    /// prediction alone moved the estimate since then (measurement corrections excluded).
    history: [(f64, Vector3<f64>, Vector3<f64>); HISTORY],
    dr_position: Vector3<f64>,
    dr_velocity: Vector3<f64>,
    head: usize,
    stats: [InnovationStats; 6],
    accel_samples: u64,
}

impl Ekf {
    /// A filter predicting with `model` (the controller's copy), fusing the sensors of `suite`,
    /// starting at `initial` (its first guess of the state) at time `t_s` with zero current.
    pub fn new(
        model: Params,
        suite: SensorSuite,
        tuning: EkfTuning,
        initial: &State,
        t_s: f64,
    ) -> Ekf {
        let mut d = SVector::<f64, N>::zeros();
        let t = &tuning;
        let sq = |x: f64| x * x;
        for i in 0..3 {
            d[I_POSITION + i] = sq(t.initial_position_m);
            d[I_VELOCITY + i] = sq(t.initial_velocity_m_s);
            d[I_RATE + i] = sq(t.initial_rate_rad_s);
            d[I_CURRENT + i] = sq(t.initial_current_m_s);
            d[I_GYRO_BIAS + i] = sq(suite.imu.map_or(1e-3, |s| s.gyro_bias_rad_s.max(1e-5)));
            d[I_ACCEL_BIAS + i] = sq(suite.imu.map_or(1e-3, |s| s.accel_bias_m_s2.max(1e-5)));
        }
        d[I_CURRENT + 2] = sq(t.initial_vertical_current_m_s);
        d[I_ATTITUDE] = sq(t.initial_tilt_rad);
        d[I_ATTITUDE + 1] = sq(t.initial_tilt_rad);
        d[I_ATTITUDE + 2] = sq(t.initial_heading_rad);
        let hb = heading_bias_sigma(&suite);
        d[I_HEADING_BIAS] = sq(hb.max(1e-5));
        Ekf {
            gravity_m_s2: model.gravity_m_s2(),
            model,
            suite,
            tuning,
            t_s,
            p_ned: initial.position_ned_m,
            q: initial.ned_from_body,
            nu: initial.nu,
            current_ned: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            heading_bias: 0.0,
            heading_bias_sigma: hb,
            cov: Covariance::from_diagonal(&d),
            nu_dot: Vector6::zeros(),
            last_tau: Vector6::zeros(),
            model_jacobian: SMatrix::zeros(),
            predicts: 0,
            last_dvl_s: None,
            dvl_reentry_s: None,
            dvdot_dv: Matrix3::zeros(),
            dvdot_dc: Matrix3::zeros(),
            history: [(t_s, Vector3::zeros(), Vector3::zeros()); HISTORY],
            dr_position: Vector3::zeros(),
            dr_velocity: Vector3::zeros(),
            head: 0,
            stats: [InnovationStats::default(); 6],
            accel_samples: 0,
        }
    }

    /// ν̇ of the model at (q, ν) in the current v_c under τ (4.36, the plant's own derivative
    /// with the model's parameters).
    fn model_nu_dot(
        &self,
        q: &UnitQuaternion<f64>,
        nu: &Vector6<f64>,
        current: &Vector3<f64>,
        tau: &Vector6<f64>,
    ) -> Vector6<f64> {
        let env = Environment {
            current_ned_m_s: *current,
            surface: false,
            seabed_depth_m: None,
        };
        derivative(q.quaternion(), nu, tau, &self.model, &env).nu
    }

    /// ∂ν̇/∂[δθ, ν, v_c] of the model at the estimate, by forward differences (12 model
    /// evaluations; `f0` is ν̇ there).
    fn model_jacobian_at(&self, f0: &Vector6<f64>, tau: &Vector6<f64>) -> SMatrix<f64, 6, 12> {
        let mut jac = SMatrix::<f64, 6, 12>::zeros();
        for j in 0..3 {
            let h = 1e-6;
            let mut e = Vector3::zeros();
            e[j] = h;
            let q = self.q * UnitQuaternion::from_scaled_axis(e);
            let col = (self.model_nu_dot(&q, &self.nu, &self.current_ned, tau) - f0) / h;
            jac.set_column(j, &col);
            let mut c = self.current_ned;
            c[j] += h;
            let col = (self.model_nu_dot(&self.q, &self.nu, &c, tau) - f0) / h;
            jac.set_column(9 + j, &col);
        }
        for j in 0..6 {
            let h = 1e-6 * (1.0 + self.nu[j].abs());
            let mut nu = self.nu;
            nu[j] += h;
            let col = (self.model_nu_dot(&self.q, &nu, &self.current_ned, tau) - f0) / h;
            jac.set_column(3 + j, &col);
        }
        jac
    }

    /// Φ P Φᵀ for Φ = I + A dt, using A's block structure: only its first 12 rows (p, θ, ν)
    /// are non-zero, each with at most four 3-wide blocks (δṗ = R δv − R[v]× δθ,
    /// δθ̇ = −[ω]× δθ + δω, δν̇ = J [δθ δv δω δv_c]), so Φ P Φᵀ = P + dt (AP + (AP)ᵀ) +
    /// dt² A P Aᵀ costs 4·10³ multiply-adds instead of the dense product's 2·10⁴.
    fn propagated_covariance(
        &self,
        r: &Matrix3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        dt_s: f64,
    ) -> Covariance {
        let jac = &self.model_jacobian;
        let a_pth = -r * skew(v);
        let a_thth = -skew(w);
        let j_th = jac.fixed_columns::<3>(0).into_owned();
        let j_v = jac.fixed_columns::<3>(3).into_owned();
        let j_w = jac.fixed_columns::<3>(6).into_owned();
        // The current is seen through the linear force balance only: its Munk and damping
        // moments are left out of the error dynamics, so the rotational model's error is not
        // explained as current (the nominal prediction keeps them).
        let mut j_c = jac.fixed_columns::<3>(9).into_owned();
        j_c.fixed_rows_mut::<3>(3).fill(0.0);
        let pc = &self.cov;
        let p_th = pc.fixed_rows::<3>(I_ATTITUDE);
        let p_v = pc.fixed_rows::<3>(I_VELOCITY);
        let p_w = pc.fixed_rows::<3>(I_RATE);
        let p_c = pc.fixed_rows::<3>(I_CURRENT);
        let mut ap = SMatrix::<f64, MOTION, N>::zeros();
        ap.fixed_rows_mut::<3>(I_POSITION)
            .copy_from(&(a_pth * p_th + r * p_v));
        ap.fixed_rows_mut::<3>(I_ATTITUDE)
            .copy_from(&(a_thth * p_th + p_w));
        ap.fixed_rows_mut::<6>(I_VELOCITY)
            .copy_from(&(j_th * p_th + j_v * p_v + j_w * p_w + j_c * p_c));
        // A's columns per state block (12 × 3): A P Aᵀ = Σ_b (AP)[:, b] A[:, b]ᵀ.
        let mut b_th = SMatrix::<f64, MOTION, 3>::zeros();
        b_th.fixed_rows_mut::<3>(I_POSITION).copy_from(&a_pth);
        b_th.fixed_rows_mut::<3>(I_ATTITUDE).copy_from(&a_thth);
        b_th.fixed_rows_mut::<6>(I_VELOCITY).copy_from(&j_th);
        let mut b_v = SMatrix::<f64, MOTION, 3>::zeros();
        b_v.fixed_rows_mut::<3>(I_POSITION).copy_from(r);
        b_v.fixed_rows_mut::<6>(I_VELOCITY).copy_from(&j_v);
        let mut b_w = SMatrix::<f64, MOTION, 3>::zeros();
        b_w.fixed_rows_mut::<3>(I_ATTITUDE)
            .copy_from(&Matrix3::identity());
        b_w.fixed_rows_mut::<6>(I_VELOCITY).copy_from(&j_w);
        let mut b_c = SMatrix::<f64, MOTION, 3>::zeros();
        b_c.fixed_rows_mut::<6>(I_VELOCITY).copy_from(&j_c);
        let apat = ap.fixed_columns::<3>(I_ATTITUDE) * b_th.transpose()
            + ap.fixed_columns::<3>(I_VELOCITY) * b_v.transpose()
            + ap.fixed_columns::<3>(I_RATE) * b_w.transpose()
            + ap.fixed_columns::<3>(I_CURRENT) * b_c.transpose();
        let mut p = *pc;
        {
            let mut top = p.fixed_rows_mut::<MOTION>(0);
            top += ap * dt_s;
        }
        {
            let mut left = p.fixed_columns_mut::<MOTION>(0);
            left += ap.transpose() * dt_s;
        }
        {
            let mut corner = p.fixed_view_mut::<MOTION, MOTION>(0, 0);
            corner += apat * (dt_s * dt_s);
        }
        p
    }

    /// Sets the current estimate to the one that explains a vehicle held still by `tau`: the
    /// root of the model's linear ν̇(q̂, ν̂, v_c, τ) = 0 by Newton's method (finite-difference
    /// Jacobian, steps of at most 0.5 m/s, at most 60, from the current estimate). A vehicle at rest in a current
    /// pushes against it with its thrust; starting from zero instead, the filter linearises
    /// the quadratic drag at zero relative speed, where it has no slope, and underrates what
    /// the current does (a 0.6 m/s current then drove the velocity out of the DVL's gate).
    /// The covariance is left as it is. Returns the estimate, or None if the iteration did not
    /// converge (the estimate is then unchanged).
    pub fn initialise_current_from_hold(&mut self, tau: &Vector6<f64>) -> Option<Vector3<f64>> {
        let lin = |ekf: &Ekf, c: &Vector3<f64>| -> Vector3<f64> {
            ekf.model_nu_dot(&ekf.q, &ekf.nu, c, tau)
                .fixed_rows::<3>(0)
                .into_owned()
        };
        let mut c = self.current_ned;
        for _ in 0..60 {
            let f = lin(self, &c);
            if f.norm() < 1e-9 {
                break;
            }
            let mut jac = Matrix3::zeros();
            for j in 0..3 {
                let mut cj = c;
                cj[j] += 1e-6;
                jac.set_column(j, &((lin(self, &cj) - f) / 1e-6));
            }
            let step = jac.try_inverse()? * f;
            // Damped: the drag is nearly flat at zero relative speed, where a full step
            // overshoots a strong current by several m/s.
            c -= step * (MAX_NEWTON_STEP_M_S / step.norm()).min(1.0);
            if !c.iter().all(|x| x.is_finite()) || c.norm() > 5.0 {
                return None;
            }
        }
        (lin(self, &c).norm() < 1e-6).then(|| {
            self.current_ned = c;
            c
        })
    }

    /// Propagates the estimate and its covariance over `dt_s` under the commanded BODY wrench
    /// `tau` (N, N·m).
    pub fn predict(&mut self, dt_s: f64, tau: &Vector6<f64>) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let f0 = self.model_nu_dot(&self.q, &self.nu, &self.current_ned, tau);
        let rot = self.q.to_rotation_matrix();
        let r = *rot.matrix();
        let v = self.nu.fixed_rows::<3>(0).into_owned();
        let w = self.nu.fixed_rows::<3>(3).into_owned();
        // The model's Jacobian (τ enters 4.36 additively, so it depends on the state only and
        // changes with it slowly: refreshed every JACOBIAN_EVERY-th predict).
        if self.predicts.is_multiple_of(JACOBIAN_EVERY) {
            self.model_jacobian = self.model_jacobian_at(&f0, tau);
        }
        self.predicts += 1;
        // The model acceleration's sensitivities, for the accelerometer's H.
        self.dvdot_dv = self.model_jacobian.fixed_view::<3, 3>(0, 3).into_owned();
        self.dvdot_dc = self.model_jacobian.fixed_view::<3, 3>(0, 9).into_owned();
        // Nominal state.
        self.dr_position += r * v * dt_s;
        self.dr_velocity += f0.fixed_rows::<3>(0) * dt_s;
        self.p_ned += r * v * dt_s;
        self.q *= UnitQuaternion::from_scaled_axis(w * dt_s);
        self.nu += f0 * dt_s;
        self.nu_dot = f0;
        self.t_s += dt_s;
        // Covariance: Φ P Φᵀ + Q dt with Φ = I + A dt.
        let mut p = self.propagated_covariance(&r, &v, &w, dt_s);
        let t = &self.tuning;
        let hb = self.heading_bias_sigma;
        // The model's error grows with what it is asked: the net acceleration it predicts, and
        // how fast the wrench changes (the response to a changing wrench goes through the added
        // mass, ±10 % wrong; a steady wrench's error is a force the current estimate absorbs).
        let dtau_accel = self.model.m_inv() * (tau - self.last_tau);
        self.last_tau = *tau;
        let model_only = if self.dead_reckoning_on_model() {
            t.model_only_accel_noise
        } else {
            0.0
        };
        let q_lin = t.linear_accel_noise
            + model_only
            + t.model_error_fraction * f0.fixed_rows::<3>(0).norm()
            + t.wrench_change_fraction * dtau_accel.fixed_rows::<3>(0).norm();
        let q_ang =
            t.angular_accel_noise + t.angular_model_error_fraction * f0.fixed_rows::<3>(3).norm();
        for i in 0..3 {
            p[(I_POSITION + i, I_POSITION + i)] += 1e-8 * dt_s;
            p[(I_ATTITUDE + i, I_ATTITUDE + i)] += 1e-10 * dt_s;
            p[(I_VELOCITY + i, I_VELOCITY + i)] += q_lin * q_lin * dt_s;
            p[(I_RATE + i, I_RATE + i)] += q_ang * q_ang * dt_s;
            p[(I_CURRENT + i, I_CURRENT + i)] += t.current_walk.powi(2) * dt_s;
            p[(I_GYRO_BIAS + i, I_GYRO_BIAS + i)] += t.gyro_bias_walk.powi(2) * dt_s;
            p[(I_ACCEL_BIAS + i, I_ACCEL_BIAS + i)] += t.accel_bias_walk.powi(2) * dt_s;
        }
        // The hard-iron heading error moves by up to b/H per radian turned.
        p[(I_HEADING_BIAS, I_HEADING_BIAS)] += hb * hb * w.z.abs() * dt_s + 1e-12 * dt_s;
        // Symmetric again once per tick (Φ P Φᵀ's two sides round differently), in place.
        for row in 0..N {
            for col in row + 1..N {
                let m = 0.5 * (p[(row, col)] + p[(col, row)]);
                p[(row, col)] = m;
                p[(col, row)] = m;
            }
        }
        self.cov = p;
        self.head = (self.head + 1) % HISTORY;
        self.history[self.head] = (self.t_s, self.dr_position, self.dr_velocity);
    }

    /// p̂ and v̂ at the earlier time `t_s` as the filter now sees them: today's estimate with
    /// what the prediction alone did since then taken back (p̂(t) − Σ R v̂ dt over (t_s, t]).
    /// Corrections made since `t_s` stay in, so a late sample is not compared with an estimate
    /// the filter has already corrected (which would count those corrections twice).
    fn at_time(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let mut then = self.history[self.head];
        for k in 0..HISTORY {
            let e = self.history[(self.head + HISTORY - k) % HISTORY];
            then = e;
            if e.0 <= t_s + 1e-9 {
                break;
            }
        }
        let v_now = self.nu.fixed_rows::<3>(0).into_owned();
        (
            self.p_ned - (self.dr_position - then.1),
            v_now - (self.dr_velocity - then.2),
        )
    }

    /// The estimate as a plant state (p̂, q̂, ν̂).
    pub fn state(&self) -> State {
        State {
            position_ned_m: self.p_ned,
            ned_from_body: self.q,
            nu: self.nu,
        }
    }
    /// η̂ = [x y z φ θ ψ].
    pub fn eta(&self) -> Eta {
        self.state().eta()
    }
    /// ν̂.
    pub fn nu(&self) -> &Vector6<f64> {
        &self.nu
    }
    /// True while no DVL velocity has been fused for [`DVL_STALE_S`] (or none is fitted): the
    /// velocity rests on the model and the current estimate alone.
    pub fn dead_reckoning_on_model(&self) -> bool {
        match self.last_dvl_s {
            Some(t) => self.t_s - t > DVL_STALE_S,
            None => self.t_s > DVL_STALE_S || self.suite.dvl.is_none(),
        }
    }
    /// ν̇ the model predicted at the last `predict`.
    pub fn predicted_nu_dot(&self) -> &Vector6<f64> {
        &self.nu_dot
    }
    /// v̂_c, NED, m/s.
    pub fn current_ned_m_s(&self) -> &Vector3<f64> {
        &self.current_ned
    }
    /// The current estimate as a controller should use it, NED m/s: v̂_c weighted by how well it
    /// is known, w = clamp((0.1 − σ)/(0.1 − 0.03), 0, 1) with σ the larger horizontal 1σ in m/s.
    /// A model-based controller fed an unconverged current feeds it forward, the plant moves,
    /// and the filter blames the current: the weight breaks that loop at start-up and fades the
    /// estimate in without a jump.
    pub fn current_for_control(&self) -> Vector3<f64> {
        let sigma = self.sigma(I_CURRENT).max(self.sigma(I_CURRENT + 1));
        let w = ((0.1 - sigma) / (0.1 - 0.03)).clamp(0.0, 1.0);
        self.current_ned * w
    }
    /// b̂_g, rad/s.
    pub fn gyro_bias(&self) -> &Vector3<f64> {
        &self.gyro_bias
    }
    /// The error-state covariance P (order: see the `I_*` indices).
    pub fn covariance(&self) -> &Covariance {
        &self.cov
    }
    /// 1σ of an error-state component.
    pub fn sigma(&self, index: usize) -> f64 {
        self.cov[(index, index)].max(0.0).sqrt()
    }
    /// 1σ of the horizontal position, m (√(σ_x² + σ_y²)).
    pub fn horizontal_sigma_m(&self) -> f64 {
        (self.cov[(0, 0)] + self.cov[(1, 1)]).max(0.0).sqrt()
    }
    /// The filter's time, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }
    /// The suite it fuses.
    pub fn suite(&self) -> &SensorSuite {
        &self.suite
    }
    /// Innovation statistics per stream, indexed by [`Channel::index`].
    pub fn stats(&self) -> &[InnovationStats; 6] {
        &self.stats
    }
    /// NEES of position, attitude and linear velocity against `truth`.
    pub fn nees(&self, truth: &State) -> Nees {
        let dp = truth.position_ned_m - self.p_ned;
        let dth = (self.q.inverse() * truth.ned_from_body).scaled_axis();
        let dv = truth.nu.fixed_rows::<3>(0) - self.nu.fixed_rows::<3>(0);
        let block = |i: usize, e: &Vector3<f64>| {
            let p = self.cov.fixed_view::<3, 3>(i, i).into_owned();
            p.try_inverse()
                .map_or(f64::INFINITY, |pi| (e.transpose() * pi * e)[(0, 0)])
        };
        Nees {
            position: block(I_POSITION, &dp),
            attitude: block(I_ATTITUDE, &dth),
            velocity: block(I_VELOCITY, &dv.into_owned()),
        }
    }
}

/// σ of the heading error a hard-iron residual b in a random horizontal direction causes in a
/// field H: the error is ≈ (b/H) sin(ψ − α) with α uniform, whose σ is (b/H)/√2.
fn heading_bias_sigma(suite: &SensorSuite) -> f64 {
    suite.compass.map_or(0.0, |c| {
        (c.hard_iron_ut / c.field_horizontal_ut)
            .clamp(0.0, 1.0)
            .asin()
            / std::f64::consts::SQRT_2
    })
}
