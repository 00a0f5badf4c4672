//! An error-state extended Kalman filter for the BlueROV2: attitude as a unit quaternion with a
//! three-component error (no Euler singularity), position, linear velocity, the water current and
//! the sensor biases the filter can see, the velocity predicted with the controller's own model
//! copy and the attitude with the gyro.
//!
//! Nominal state x̂ = (p̂ NED, q̂ BODY→NED, v̂ BODY, v̂_c NED, b̂_g, b̂_a, b̂_ψ); error state
//! δx = [δp δθ δv δv_c δb_g δb_a δb_ψ] (19), with the true attitude q = q̂ ⊗ Exp(δθ) (δθ in
//! BODY). The body rate is not a state: ω̂ = ω_gyro − b̂_g, the gyro an *input* (a model-aided
//! inertial navigation system). Issue #46 measured why: with ω a state predicted by the ±20 %
//! model, the gyro's innovations carried no information (mean NIS 0.07 of 3) and the model's
//! Munk-moment error, through ∂ω̇/∂θ, tilted the estimate by up to 0.12 rad in strong currents.
//!
//! **Predict** over dt with the commanded wrench τ (Euler step of the model, 4.36):
//! v̂⁺ = v̂ + f_v(q̂, ν̂, v̂_c, τ) dt, p̂⁺ = p̂ + R(q̂) v̂ dt, q̂⁺ = q̂ ⊗ Exp(ω̂ dt), biases and current
//! constant; P⁺ = Φ P Φᵀ + Q dt with Φ = I + A dt and the error dynamics
//! δṗ = R δv − R [v̂]× δθ, δθ̇ = −[ω̂]× δθ − δb_g − n_g,
//! δv̇ = ∂f_v/∂θ δθ + ∂f_v/∂v δv − ∂f_v/∂ω δb_g + ∂f_v/∂v_c δv_c (forward differences of the
//! model, 12 evaluations, refreshed at 12.5 Hz). Q ([`process`]) carries the gyro's white noise on
//! the attitude and, on the velocity, the model's error sized by the *gross* forces it adds up —
//! the drag, the added-mass Coriolis and inertia terms and the thrust, each uncertain — not by the
//! net acceleration (a vehicle holding in a current has a net of zero and the largest error);
//! random walks on the current (faster while the vehicle turns: the model error the current
//! estimate absorbs is fixed in BODY, so it moves in NED as the vehicle turns) and on the biases,
//! and on b_ψ a variance growth per radian turned (the hard-iron error changes with heading).
//!
//! **Update** with each sample: innovation r = z − h(x̂), S = H P Hᵀ + R, NIS = rᵀ S⁻¹ r; a
//! sample with NIS above the χ² 99.99 % quantile of its dimension is rejected and counted;
//! otherwise K = P Hᵀ S⁻¹, δx = K r, P ← P − K S Kᵀ (symmetrised), δx injected into x̂ (the
//! reset Jacobian taken as I). Measurement models:
//! - depth: h = p_z; accelerometer: h = v̇_model + ω × v − Rᵀ[0 0 g]ᵀ + b_a
//!   (H_θ = −[Rᵀ g]×, H_v = [ω]× + ∂v̇/∂v, H_c = ∂v̇/∂v_c, H_bg = [v]× − ∂v̇/∂ω, R with the
//!   model's gross acceleration error); compass: h = ψ(q̂) + b_ψ
//!   (H_θ = [0, sin φ/cos θ, cos φ/cos θ]);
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

mod process;
mod types;
mod update;

pub use types::{
    Channel, DVL_REENTRY_S, DVL_STALE_S, EkfTuning, Fusion, InnovationStats, Nees,
    REJECTIONS_BEFORE_RESET, chi2_gate,
};

/// Error-state dimension.
pub const N: usize = 19;
/// The error-state covariance P.
pub type Covariance = SMatrix<f64, N, N>;

/// Index of δp in the error state.
pub const I_POSITION: usize = 0;
/// Index of δθ (BODY).
pub const I_ATTITUDE: usize = 3;
/// Index of δv (linear ν).
pub const I_VELOCITY: usize = 6;
/// Index of δv_c (NED current).
pub const I_CURRENT: usize = 9;
/// Index of δb_g.
pub const I_GYRO_BIAS: usize = 12;
/// Index of δb_a.
pub const I_ACCEL_BIAS: usize = 15;
/// Index of δb_ψ.
pub const I_HEADING_BIAS: usize = 18;

/// The motion states p, θ, v (the first 9): the only rows of the error dynamics A that are
/// not zero.
const MOTION: usize = 9;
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

/// ∂v̇/∂[δθ, v, ω, v_c] of the model (3 × 12).
type LinearJacobian = SMatrix<f64, 3, 12>;

/// The navigation filter. Pure: `predict` and `update` change only it.
#[derive(Debug, Clone)]
pub struct Ekf {
    model: Params,
    /// The model's uncertain terms, for the process noise (from `model`, once).
    uncertain: process::UncertainTerms,
    suite: SensorSuite,
    tuning: EkfTuning,
    gravity_m_s2: f64,
    t_s: f64,
    p_ned: Vector3<f64>,
    q: UnitQuaternion<f64>,
    /// [v̂; ω̂]: ω̂ = the last gyro sample − b̂_g.
    nu: Vector6<f64>,
    /// The last gyro sample, rad/s (None: none yet; ω̂ is then the start's).
    last_gyro: Option<Vector3<f64>>,
    current_ned: Vector3<f64>,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    heading_bias: f64,
    /// σ of the hard-iron heading error, rad (from the suite, once).
    heading_bias_sigma: f64,
    /// The gyro's white-noise density squared, rad²/s (from the suite, once).
    gyro_density_sq: f64,
    cov: Covariance,
    nu_dot: Vector6<f64>,
    /// ∂v̇/∂[δθ, v, ω, v_c] of the model, and the predicts done (for its refresh).
    model_jacobian: LinearJacobian,
    predicts: u64,
    /// When a DVL velocity was last fused, s (None: never).
    last_dvl_s: Option<f64>,
    /// When the DVL came back after dead reckoning, s.
    dvl_reentry_s: Option<f64>,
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
            d[I_CURRENT + i] = sq(t.initial_current_m_s);
            d[I_GYRO_BIAS + i] = sq(suite.imu.map_or(1e-3, |s| s.gyro_bias_rad_s.max(1e-5)));
            d[I_ACCEL_BIAS + i] = sq(suite.imu.map_or(1e-3, |s| s.accel_bias_m_s2.max(1e-5)));
        }
        d[I_CURRENT + 2] = sq(t.initial_vertical_current_m_s);
        d[I_ATTITUDE] = sq(t.initial_tilt_rad);
        d[I_ATTITUDE + 1] = sq(t.initial_tilt_rad);
        d[I_ATTITUDE + 2] = sq(t.initial_heading_rad);
        let hb = heading_bias_sigma(&suite);
        let gd = process::gyro_density_sq(&suite);
        d[I_HEADING_BIAS] = sq(hb.max(1e-5));
        Ekf {
            gravity_m_s2: model.gravity_m_s2(),
            uncertain: process::UncertainTerms::of(&model),
            model,
            suite,
            tuning,
            t_s,
            p_ned: initial.position_ned_m,
            q: initial.ned_from_body,
            nu: initial.nu,
            last_gyro: None,
            current_ned: Vector3::zeros(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
            heading_bias: 0.0,
            heading_bias_sigma: hb,
            gyro_density_sq: gd,
            cov: Covariance::from_diagonal(&d),
            nu_dot: Vector6::zeros(),
            model_jacobian: LinearJacobian::zeros(),
            predicts: 0,
            last_dvl_s: None,
            dvl_reentry_s: None,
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

    /// ∂v̇/∂[δθ, v, ω, v_c] of the model at the estimate, by forward differences (12 model
    /// evaluations; `f0` is ν̇ there).
    fn model_jacobian_at(&self, f0: &Vector6<f64>, tau: &Vector6<f64>) -> LinearJacobian {
        let mut jac = LinearJacobian::zeros();
        let lin = |x: Vector6<f64>| x.fixed_rows::<3>(0).into_owned();
        let f0 = lin(*f0);
        for j in 0..3 {
            let h = 1e-6;
            let mut e = Vector3::zeros();
            e[j] = h;
            let q = self.q * UnitQuaternion::from_scaled_axis(e);
            let col = (lin(self.model_nu_dot(&q, &self.nu, &self.current_ned, tau)) - f0) / h;
            jac.set_column(j, &col);
            let mut c = self.current_ned;
            c[j] += h;
            let col = (lin(self.model_nu_dot(&self.q, &self.nu, &c, tau)) - f0) / h;
            jac.set_column(9 + j, &col);
        }
        for j in 0..6 {
            let h = 1e-6 * (1.0 + self.nu[j].abs());
            let mut nu = self.nu;
            nu[j] += h;
            let col = (lin(self.model_nu_dot(&self.q, &nu, &self.current_ned, tau)) - f0) / h;
            jac.set_column(3 + j, &col);
        }
        jac
    }

    /// P ← Φ P Φᵀ for Φ = I + A dt, in place, using A's block structure: only its first 9 rows
    /// (p, θ, v) are non-zero, each with at most four 3-wide blocks (δṗ = R δv − R[v]× δθ,
    /// δθ̇ = −[ω]× δθ − δb_g, δv̇ = J_θ δθ + J_v δv − J_ω δb_g + J_c δv_c), so
    /// Φ P Φᵀ = P + dt (AP + (AP)ᵀ) + dt² A P Aᵀ touches only the 9 motion rows and columns; the
    /// 9 × 9 corner is symmetrised (the rest is symmetric by construction).
    fn propagate_covariance(
        &mut self,
        r: &Matrix3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        dt_s: f64,
    ) {
        let jac = &self.model_jacobian;
        let a_pth = -r * skew(v);
        let a_thth = -skew(w);
        let j_th = jac.fixed_columns::<3>(0).into_owned();
        let j_v = jac.fixed_columns::<3>(3).into_owned();
        let j_w = jac.fixed_columns::<3>(6).into_owned();
        let j_c = jac.fixed_columns::<3>(9).into_owned();
        let pc = &self.cov;
        let p_th = pc.fixed_rows::<3>(I_ATTITUDE);
        let p_v = pc.fixed_rows::<3>(I_VELOCITY);
        let p_c = pc.fixed_rows::<3>(I_CURRENT);
        let p_bg = pc.fixed_rows::<3>(I_GYRO_BIAS);
        let mut ap = SMatrix::<f64, MOTION, N>::zeros();
        ap.fixed_rows_mut::<3>(I_POSITION)
            .copy_from(&(a_pth * p_th + r * p_v));
        ap.fixed_rows_mut::<3>(I_ATTITUDE)
            .copy_from(&(a_thth * p_th - p_bg));
        ap.fixed_rows_mut::<3>(I_VELOCITY)
            .copy_from(&(j_th * p_th + j_v * p_v - j_w * p_bg + j_c * p_c));
        // A P Aᵀ = Σ_b (AP)[:, b] A[:, b]ᵀ over A's column blocks θ, v, v_c, b_g (9 × 3 each).
        let col = |p: Matrix3<f64>, th: Matrix3<f64>, vel: Matrix3<f64>| {
            let mut b = SMatrix::<f64, MOTION, 3>::zeros();
            b.fixed_rows_mut::<3>(I_POSITION).copy_from(&p);
            b.fixed_rows_mut::<3>(I_ATTITUDE).copy_from(&th);
            b.fixed_rows_mut::<3>(I_VELOCITY).copy_from(&vel);
            b
        };
        let z = Matrix3::zeros();
        let b_th = col(a_pth, a_thth, j_th);
        let b_v = col(*r, z, j_v);
        let b_c = col(z, z, j_c);
        let b_bg = col(z, -Matrix3::identity(), -j_w);
        let apat = ap.fixed_columns::<3>(I_ATTITUDE) * b_th.transpose()
            + ap.fixed_columns::<3>(I_VELOCITY) * b_v.transpose()
            + ap.fixed_columns::<3>(I_CURRENT) * b_c.transpose()
            + ap.fixed_columns::<3>(I_GYRO_BIAS) * b_bg.transpose();
        let p = &mut self.cov;
        for row in 0..MOTION {
            for c in MOTION..N {
                let x = p[(row, c)] + ap[(row, c)] * dt_s;
                p[(row, c)] = x;
                p[(c, row)] = x;
            }
        }
        let dt2 = dt_s * dt_s;
        for row in 0..MOTION {
            for c in row..MOTION {
                let x = p[(row, c)]
                    + (ap[(row, c)] + ap[(c, row)]) * dt_s
                    + 0.5 * (apat[(row, c)] + apat[(c, row)]) * dt2;
                p[(row, c)] = x;
                p[(c, row)] = x;
            }
        }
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
    /// `tau` (N, N·m). The attitude turns at ω̂ (the gyro's, held since its last sample).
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
        // Nominal state.
        let dp = r * v * dt_s;
        self.dr_position += dp;
        self.dr_velocity += f0.fixed_rows::<3>(0) * dt_s;
        self.p_ned += dp;
        self.q *= UnitQuaternion::from_scaled_axis(w * dt_s);
        for i in 0..3 {
            self.nu[i] += f0[i] * dt_s;
        }
        self.nu_dot = f0;
        self.t_s += dt_s;
        self.propagate_covariance(&r, &v, &w, dt_s);
        let model_sigma = self
            .uncertain
            .gross_linear_accel(&r, &v, &w, &self.current_ned, tau, &f0)
            .sigma(&self.tuning);
        let q = process::noise(
            &self.tuning,
            &process::NoiseInputs {
                model_sigma: &model_sigma,
                rate: &w,
                current_speed_m_s: self.current_ned.norm(),
                heading_bias_sigma: self.heading_bias_sigma,
                gyro_density_sq: self.gyro_density_sq,
                model_only: self.dead_reckoning_on_model(),
            },
        );
        for (i, qi) in q.iter().enumerate() {
            self.cov[(i, i)] += qi * dt_s;
        }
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
