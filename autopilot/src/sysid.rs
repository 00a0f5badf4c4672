//! System identification (thesis chapter 5): least squares (5.2–5.6), static experiments for
//! the damping (5.7–5.10), dynamic experiments for the inertia (5.11–5.15), run on the simulated
//! plant with the other DoFs held by the linear PID (the thesis restrains the vehicle instead).

use nalgebra::{DMatrix, DVector, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use tether_plant::{Dof, Environment, Params, State};

use crate::closed_loop::{ClosedLoop, LoopConfig, LoopError};
use crate::controller::{ControllerKind, ControllerSpec};
use crate::experiments::thesis_eta0;
use crate::reference::{HoldMask, Reference};

/// Why an identification failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SysidError {
    /// HᵀH is singular (the experiment does not excite the parameter).
    #[error(
        "least squares: HᵀH is singular ({rows} rows, {cols} parameters): the data do not excite every parameter"
    )]
    Singular {
        /// Rows of H.
        rows: usize,
        /// Parameters.
        cols: usize,
    },
    /// Fewer rows than parameters + 1.
    #[error("least squares: {rows} rows for {cols} parameters (need more rows than parameters)")]
    TooFewRows {
        /// Rows.
        rows: usize,
        /// Parameters.
        cols: usize,
    },
    /// Bad loop configuration.
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The simulation diverged.
    #[error("simulation failed: {0}")]
    Sim(#[from] tether_plant::SimError),
}

/// A least-squares estimate with its statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct LsEstimate {
    /// θ̂ = (HᵀH)⁻¹Hᵀy (5.3).
    pub theta: Vec<f64>,
    /// σ̂_θ = sqrt(diag((HᵀH)⁻¹) σ̂²) (5.4).
    pub sigma: Vec<f64>,
    /// ς = σ̂_θ / |θ̂| (5.6).
    pub rel_error: Vec<f64>,
    /// σ̂² = rᵀr / (dim y − dim θ) (5.5).
    pub residual_variance: f64,
    /// Covariance of θ̂: (HᵀH)⁻¹ σ̂² (row-major, dim θ × dim θ).
    pub covariance: Vec<Vec<f64>>,
}

/// Least squares y = Hθ with the thesis's statistics (5.3–5.6).
pub fn least_squares(h: &DMatrix<f64>, y: &DVector<f64>) -> Result<LsEstimate, SysidError> {
    let (rows, cols) = h.shape();
    if rows <= cols {
        return Err(SysidError::TooFewRows { rows, cols });
    }
    let hth = h.transpose() * h;
    let inv = hth
        .try_inverse()
        .ok_or(SysidError::Singular { rows, cols })?;
    let theta = &inv * h.transpose() * y;
    let r = y - h * &theta;
    let var = r.dot(&r) / (rows - cols) as f64;
    let sigma: Vec<f64> = (0..cols).map(|i| (inv[(i, i)] * var).sqrt()).collect();
    let theta: Vec<f64> = theta.iter().copied().collect();
    let rel_error = theta.iter().zip(&sigma).map(|(t, s)| s / t.abs()).collect();
    let covariance = (0..cols)
        .map(|r| (0..cols).map(|c| inv[(r, c)] * var).collect())
        .collect();
    Ok(LsEstimate {
        theta,
        sigma,
        rel_error,
        residual_variance: var,
        covariance,
    })
}

/// Sensor noise added to the measurements of the experiments (1σ, Gaussian, seeded).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorNoise {
    /// Linear velocity (DVL-class), m/s.
    pub velocity_m_s: f64,
    /// Angular rate (MEMS gyro), rad/s.
    pub rate_rad_s: f64,
    /// Linear acceleration (MEMS accelerometer), m/s².
    pub accel_m_s2: f64,
    /// Angular acceleration (differentiated gyro), rad/s².
    pub angular_accel_rad_s2: f64,
}

impl SensorNoise {
    /// No noise.
    pub const NONE: SensorNoise = SensorNoise {
        velocity_m_s: 0.0,
        rate_rad_s: 0.0,
        accel_m_s2: 0.0,
        angular_accel_rad_s2: 0.0,
    };
    /// A realistic small-ROV sensor suite: DVL 5 mm/s, gyro 0.005 rad/s, accelerometer
    /// 0.02 m/s², angular acceleration 0.02 rad/s².
    pub const REALISTIC: SensorNoise = SensorNoise {
        velocity_m_s: 0.005,
        rate_rad_s: 0.005,
        accel_m_s2: 0.02,
        angular_accel_rad_s2: 0.02,
    };

    fn velocity(&self, dof: Dof) -> f64 {
        if dof.is_rotation() {
            self.rate_rad_s
        } else {
            self.velocity_m_s
        }
    }
    fn accel(&self, dof: Dof) -> f64 {
        if dof.is_rotation() {
            self.angular_accel_rad_s2
        } else {
            self.accel_m_s2
        }
    }
}

/// Force levels of the static experiments, per DoF (both signs are used): N or N·m.
/// The small levels make the linear term d_ξ visible beside the quadratic one (at 0.02 N·m the
/// linear drag is a third of the roll moment; at 1 N·m a twentieth).
pub fn static_levels(dof: Dof) -> [f64; 6] {
    if dof.is_rotation() {
        [0.02, 0.05, 0.1, 0.25, 0.5, 1.0]
    } else {
        [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
    }
}

/// Amplitude (N or N·m) and angular frequency (rad/s) of the dynamic experiment's force
/// τ = A sin(ωt): fast enough that inertia, not drag, dominates (acceleration amplitude
/// ≈ 1.5 m/s² and ≈ 1 rad/s², 50–75× the accelerometer noise), slow enough for the thrusters,
/// within their reach (40 N of the 113–160 N a translation can get).
pub fn dynamic_excitation(dof: Dof) -> (f64, f64) {
    if dof.is_rotation() {
        (0.3, 3.0)
    } else {
        (40.0, 1.5)
    }
}

/// Seconds each static level runs before its window, and the window, s.
pub const STATIC_SETTLE_S: f64 = 40.0;
/// See [`STATIC_SETTLE_S`].
pub const STATIC_WINDOW_S: f64 = 10.0;

/// How the vehicle is held while one DoF is excited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rig {
    /// The thesis's rig (§5.1): the vehicle restrained to the one DoF ξ. An ideal frictionless
    /// restraint takes every other component of the plant's equation as a reaction, so along ξ
    /// M_ξξ ν̇_ξ = τ_ξ − [C_RB(ν)ν + C_A(ν)ν + D(ν)ν + g(η)]_ξ with ν = ν_ξ e_ξ (the plant's own
    /// M, C, D and g; RK4 at 1 kHz).
    Restrained,
    /// Free-flying, the other five DoFs held at η0 by the linear PID (no rig needed; coupling
    /// through M_RB's m·z_g terms and the held DoFs biases the estimates by a few %).
    Held,
}

impl std::str::FromStr for Rig {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "restrained" => Ok(Rig::Restrained),
            "held" => Ok(Rig::Held),
            _ => Err(format!("unknown rig {s:?} (expected restrained or held)")),
        }
    }
}

fn rig_run(
    rig: Rig,
    plant: &Params,
    dof: Dof,
    seconds: f64,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    match rig {
        Rig::Held => held_run(plant, dof, seconds, force, sample),
        Rig::Restrained => restrained_run(plant, dof, seconds, force, sample),
    }
}

/// ν̇_ξ on the restrained rig at (x_ξ, ν_ξ) under τ_ξ = `applied` + g_ξ(η) (the a priori
/// compensation of 5.8, so the net excitation is `applied`).
fn restrained_accel(plant: &Params, i: usize, x: f64, v: f64, applied: f64) -> f64 {
    use tether_plant::model::{coriolis_force, damping_force};
    let mut eta = thesis_eta0();
    eta[i] += x;
    let mut nu = Vector6::zeros();
    nu[i] = v;
    let g = plant.hydrostatics().restoring_euler(eta[3], eta[4]);
    let rest = coriolis_force(plant.m_rb(), &nu)
        + coriolis_force(plant.m_a(), &nu)
        + damping_force(plant.linear_damping(), plant.quadratic_damping(), &nu)
        + g;
    let tau = applied + g[i];
    (tau - rest[i]) / plant.m()[(i, i)]
}

fn restrained_run(
    plant: &Params,
    dof: Dof,
    seconds: f64,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    let i = dof.index();
    let cfg = LoopConfig::default();
    let substeps = cfg.substeps()?;
    let h = cfg.plant_dt_s;
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    let (mut x, mut v) = (0.0_f64, 0.0_f64);
    for k in 0..ticks {
        let t = k as f64 * cfg.controller_dt_s();
        let f = force(t);
        for _ in 0..substeps {
            let a = |x: f64, v: f64| restrained_accel(plant, i, x, v, f);
            let (k1x, k1v) = (v, a(x, v));
            let (k2x, k2v) = (v + 0.5 * h * k1v, a(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
            let (k3x, k3v) = (v + 0.5 * h * k2v, a(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
            let (k4x, k4v) = (v + h * k3v, a(x + h * k3x, v + h * k3v));
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        if !(x.is_finite() && v.is_finite()) {
            return Err(SysidError::Sim(tether_plant::SimError::NonFinite(
                "restrained rig",
            )));
        }
        let mut eta = thesis_eta0();
        eta[i] += x;
        let mut nu = Vector6::zeros();
        nu[i] = v;
        sample(
            (k + 1) as f64 * cfg.controller_dt_s(),
            &State::from_eta(&eta, &nu),
            f,
        );
    }
    Ok(())
}

/// A known force τ_ξ applied in one DoF while the linear PID holds the others at η0, gravity and
/// buoyancy compensated with the a priori W, B, r_g (so y = τ − g of 5.8 is the applied force).
fn held_run(
    plant: &Params,
    dof: Dof,
    seconds: f64,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    let i = dof.index();
    let mut mask = [true; 6];
    mask[i] = false;
    let mask = HoldMask(mask);
    let spec = ControllerSpec {
        model: plant.clone(),
        ..ControllerSpec::thesis(ControllerKind::Linear)
    };
    let cfg = LoopConfig::default();
    let mut lp = ClosedLoop::new(
        plant.clone(),
        Environment::still(),
        State::at_rest(&thesis_eta0()),
        &spec,
        &cfg,
        Vector3::zeros(),
    )?;
    let hold = Reference::hold(thesis_eta0());
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    for _ in 0..ticks {
        let t = lp.t_s();
        let rot = lp.state().ned_from_body.to_rotation_matrix();
        let g = plant.hydrostatics().restoring(&rot);
        let f = force(t);
        let mut extra = Vector6::zeros();
        extra[i] = f + g[i];
        lp.tick(&hold, &mask, &extra)?;
        sample(lp.t_s(), lp.state(), f);
    }
    Ok(())
}

/// Result of identifying one DoF.
#[derive(Debug, Clone, PartialEq)]
pub struct DofEstimate {
    /// The DoF.
    pub dof: Dof,
    /// [d_ξ, d_ξ|ξ|] (positive drag coefficients of 5.7) with statistics.
    pub damping: LsEstimate,
    /// [m_ξ] (5.14) with statistics.
    pub inertia: LsEstimate,
    /// Rows used by the static and dynamic fits.
    pub rows: (usize, usize),
}

/// Static (5.7–5.10) then dynamic (5.11–5.14) experiment on `dof` of `plant`, measurements at
/// 10 Hz (static) and 100 Hz (dynamic) with `noise` from a ChaCha8 generator seeded by `seed`.
pub fn identify_dof(
    plant: &Params,
    dof: Dof,
    rig: Rig,
    noise: &SensorNoise,
    seed: u64,
) -> Result<DofEstimate, SysidError> {
    let i = dof.index();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((i as u64 + 1) << 32));
    let gauss = |s: f64| Normal::new(0.0, s.max(1e-300)).ok();
    let (nv, na) = (gauss(noise.velocity(dof)), gauss(noise.accel(dof)));
    let draw = |d: &Option<Normal<f64>>, on: bool, rng: &mut ChaCha8Rng| -> f64 {
        match d {
            Some(n) if on => n.sample(rng),
            _ => 0.0,
        }
    };
    let v_on = noise.velocity(dof) > 0.0;
    let a_on = noise.accel(dof) > 0.0;

    // Static: constant forces; the steady velocity of each level is the mean of the window's
    // 10 Hz measurements (one row of 5.7 per experiment, as the thesis records one steady
    // velocity per force).
    let (mut h_rows, mut y_rows, mut se_rows) = (Vec::new(), Vec::new(), Vec::new());
    for level in static_levels(dof) {
        for f in [level, -level] {
            let mut k = 0usize;
            let mut window: Vec<f64> = Vec::with_capacity(128);
            rig_run(
                rig,
                plant,
                dof,
                STATIC_SETTLE_S + STATIC_WINDOW_S,
                &mut |_| f,
                &mut |t, s, _| {
                    k += 1;
                    if t > STATIC_SETTLE_S && k.is_multiple_of(10) {
                        window.push(s.nu[i] + draw(&nv, v_on, &mut rng));
                    }
                },
            )?;
            let n = window.len().max(1) as f64;
            let xi = window.iter().sum::<f64>() / n;
            let var = window.iter().map(|v| (v - xi).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
            h_rows.push([xi, xi * xi.abs()]);
            y_rows.push(f);
            se_rows.push((var / n).sqrt());
        }
    }
    let h = DMatrix::from_fn(h_rows.len(), 2, |r, c| h_rows[r][c]);
    let mut damping = least_squares(&h, &DVector::from_vec(y_rows))?;
    if se_rows.iter().any(|s| *s > 0.0) {
        // The noise is in the regressor (the measured velocity), and it differs per row: the
        // slow levels are far quieter in force terms than the fast ones. 5.4's single σ̂² then
        // understates σ_θ; propagate each level's measured scatter instead:
        // Cov(θ̂) = A Σ Aᵀ, A = (HᵀH)⁻¹Hᵀ, Σ = diag((d̂ + 2d̂_q|ξ̄_k|)² se_k²).
        let (d1, d2) = (damping.theta[0], damping.theta[1]);
        if let Some(inv) = (h.transpose() * &h).try_inverse() {
            let a = inv * h.transpose();
            let sig = DVector::from_iterator(
                se_rows.len(),
                h_rows
                    .iter()
                    .zip(&se_rows)
                    .map(|(r, se)| ((d1 + 2.0 * d2 * r[0].abs()) * se).powi(2)),
            );
            let cov = &a * DMatrix::from_diagonal(&sig) * a.transpose();
            damping.sigma = (0..2).map(|c| cov[(c, c)].sqrt()).collect();
            damping.rel_error = (0..2)
                .map(|c| damping.sigma[c] / damping.theta[c].abs())
                .collect();
            damping.covariance = (0..2)
                .map(|r| (0..2).map(|c| cov[(r, c)]).collect())
                .collect();
        }
    }
    let (d1, d2) = (damping.theta[0], damping.theta[1]);

    // Dynamic: sinusoidal force; acceleration by central differences of the (true) velocity at
    // 100 Hz plus accelerometer noise; velocity with its own noise.
    let (amp, omega) = dynamic_excitation(dof);
    let mut samples: Vec<(f64, f64)> = Vec::new(); // (ν_ξ, τ_ξ)
    rig_run(
        rig,
        plant,
        dof,
        70.0,
        &mut |t| amp * (omega * t).sin(),
        &mut |_, s, f| samples.push((s.nu[i], f)),
    )?;
    let dt = LoopConfig::default().controller_dt_s();
    let (mut h_dyn, mut y_dyn) = (Vec::new(), Vec::new());
    // The force of sample k acts over (t_{k−1}, t_k]; use the midpoint between k−1 and k+1.
    for k in (1000..samples.len() - 1).step_by(2) {
        let acc = (samples[k + 1].0 - samples[k - 1].0) / (2.0 * dt) + draw(&na, a_on, &mut rng);
        let xi = samples[k].0 + draw(&nv, v_on, &mut rng);
        let tau = 0.5 * (samples[k].1 + samples[k + 1].1);
        h_dyn.push(acc);
        y_dyn.push(tau - d1 * xi - d2 * xi.abs() * xi);
    }
    let h_dyn = DMatrix::from_column_slice(h_dyn.len(), 1, &h_dyn);
    let y_dyn = DVector::from_vec(y_dyn);
    let mut inertia = least_squares(&h_dyn, &y_dyn)?;
    if a_on {
        // The measured acceleration is the regressor: its noise biases plain least squares low by
        // the factor Σa²/(Σa² + nσ_a²). With the accelerometer's σ_a known (the simulated sensor),
        // remove nσ_a² from HᵀH.
        let n = h_dyn.nrows() as f64;
        let sa2 = noise.accel(dof).powi(2);
        let hth = h_dyn.norm_squared() - n * sa2;
        let m = h_dyn.column(0).dot(&y_dyn) / hth;
        let r = &y_dyn - &h_dyn * m;
        // The residual holds both the velocity noise (through y) and m·n_a: σ̂ of 5.4 from it.
        let var = r.dot(&r) / (n - 1.0);
        let sigma = (var / hth).sqrt();
        inertia = LsEstimate {
            theta: vec![m],
            sigma: vec![sigma],
            rel_error: vec![sigma / m.abs()],
            residual_variance: var,
            covariance: vec![vec![sigma * sigma]],
        };
    }
    Ok(DofEstimate {
        dof,
        rows: (h.nrows(), h_dyn.len()),
        damping,
        inertia,
    })
}

/// One identified parameter, by its thesis name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Parameter {
    /// Thesis/SNAME name (`X_u`, `X_uu`, `m_surge`, `X_udot`, ...).
    pub name: String,
    /// DoF name.
    pub dof: String,
    /// The plant's value (a simulated plant; `null` for logged data).
    #[serde(rename = "true")]
    pub truth: Option<f64>,
    /// Unit of the value (`kg`, `N·s/m`, `N`, `µs`, ...).
    pub unit: &'static str,
    /// Estimate.
    pub estimate: f64,
    /// Standard deviation σ̂ (5.4).
    pub sigma: f64,
    /// ς = σ̂ / |θ̂| (5.6).
    pub rel_error: f64,
}

const LIN: [&str; 6] = ["X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r"];
const QUAD: [&str; 6] = ["X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr"];
const ADDED: [&str; 6] = ["X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot"];

/// The parameters of one DoF estimate in SNAME sign (X_u = −d_ξ, X_u̇ = −(m̂_ξ − m_RB,ξ)) beside
/// the plant's values.
pub fn parameters(plant: &Params, e: &DofEstimate) -> Vec<Parameter> {
    let i = e.dof.index();
    let dof = e.dof.name().to_owned();
    let m_rb = plant.m_rb()[(i, i)];
    let m_true = plant.m()[(i, i)];
    let lin = &e.damping;
    let rot = e.dof.is_rotation();
    let p = |name: &str, truth: f64, estimate: f64, sigma: f64, unit: &'static str| Parameter {
        name: name.to_owned(),
        dof: dof.clone(),
        truth: Some(truth),
        unit,
        estimate,
        sigma,
        rel_error: sigma / estimate.abs(),
    };
    vec![
        p(
            LIN[i],
            plant.linear_damping()[i],
            -lin.theta[0],
            lin.sigma[0],
            if rot { "N·m·s/rad" } else { "N·s/m" },
        ),
        p(
            QUAD[i],
            plant.quadratic_damping()[i],
            -lin.theta[1],
            lin.sigma[1],
            if rot { "N·m·s²/rad²" } else { "N·s²/m²" },
        ),
        p(
            &format!("m_{dof}"),
            m_true,
            e.inertia.theta[0],
            e.inertia.sigma[0],
            if rot { "kg·m²" } else { "kg" },
        ),
        p(
            ADDED[i],
            -(m_true - m_rb),
            -(e.inertia.theta[0] - m_rb),
            e.inertia.sigma[0],
            if rot { "kg·m²" } else { "kg" },
        ),
    ]
}

/// Load-cell noise of the bollard-pull rig with `--noise` (1σ per force component, N).
pub const LOAD_CELL_NOISE_N: f64 = 0.1;

/// Simulated bollard pull (thesis §5.3): the vehicle fixed to a six-axis load cell, each
/// thruster in turn swept over u = −1..1 in steps of 0.05 (PWM 1100–1900 µs in 20 µs steps),
/// 20 samples per level. The measured wrench w = t_j F + noise is projected on the thruster's
/// column t_j of T (known geometry): F̂ = t_jᵀw / |t_j|². Then per thruster:
///
/// - linear curve: F = K u, least squares for K (`K_T1` ..);
/// - T200: F = a + b·PWM fitted separately on the forward and reverse samples clear of the
///   dead zone (|F̂| > 0.5 N); dead-zone edges −a/b, maximum forces at 1900 / 1100 µs (σ by the
///   delta method from the fit's covariance): `fwd_max_T1`, `rev_max_T1`, `dead_zone_T1`.
pub fn bollard_pull(
    plant: &Params,
    load_cell_noise_n: f64,
    seed: u64,
) -> Result<Vec<Parameter>, SysidError> {
    use tether_plant::CurveKind;
    let curve = *plant.thrust_curve();
    let t = plant.t();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xB0_11A2D);
    let noise = Normal::new(0.0, load_cell_noise_n.max(1e-300)).ok();
    let mut out = Vec::new();
    for j in 0..tether_plant::THRUSTER_COUNT {
        let col = t.column(j).into_owned();
        let norm2 = col.norm_squared();
        let mut samples: Vec<(f64, f64)> = Vec::new(); // (u, F̂)
        for level in -20..=20 {
            let u = f64::from(level) * 0.05;
            let f = curve.force_n(u);
            for _ in 0..20 {
                let mut w = col * f;
                if load_cell_noise_n > 0.0
                    && let Some(n) = &noise
                {
                    for k in 0..6 {
                        w[k] += n.sample(&mut rng);
                    }
                }
                samples.push((u, col.dot(&w) / norm2));
            }
        }
        let name = |p: &str| format!("{p}_T{}", j + 1);
        let dof = format!("T{}", j + 1);
        match curve.kind {
            CurveKind::Linear => {
                let h = DMatrix::from_fn(samples.len(), 1, |r, _| samples[r].0);
                let y = DVector::from_iterator(samples.len(), samples.iter().map(|s| s.1));
                let e = least_squares(&h, &y)?;
                out.push(Parameter {
                    name: name("K"),
                    dof,
                    truth: Some(curve.k_n),
                    unit: "N",
                    estimate: e.theta[0],
                    sigma: e.sigma[0],
                    rel_error: e.rel_error[0],
                });
            }
            CurveKind::T200 => {
                let side = |fwd: bool| -> Result<(LsEstimate, f64), SysidError> {
                    let rows: Vec<(f64, f64)> = samples
                        .iter()
                        .filter(|(u, f)| {
                            if fwd {
                                *u > 0.0 && *f > 0.5
                            } else {
                                *u < 0.0 && *f < -0.5
                            }
                        })
                        .map(|(u, f)| (curve.pwm_us(*u), *f))
                        .collect();
                    let h = DMatrix::from_fn(
                        rows.len(),
                        2,
                        |r, c| if c == 0 { 1.0 } else { rows[r].0 },
                    );
                    let y = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
                    let e = least_squares(&h, &y)?;
                    let pwm_end = if fwd {
                        curve.pwm_max_us
                    } else {
                        curve.pwm_min_us
                    };
                    Ok((e, pwm_end))
                };
                let (ef, pf) = side(true)?;
                let (er, pr) = side(false)?;
                // F(pwm_end) = a + b·pwm_end; var = Va + p² Vb + 2p Cab.
                let at = |e: &LsEstimate, p: f64| {
                    let v = e.covariance[0][0]
                        + p * p * e.covariance[1][1]
                        + 2.0 * p * e.covariance[0][1];
                    (e.theta[0] + e.theta[1] * p, v.max(0.0).sqrt())
                };
                // Edge −a/b; gradient (−1/b, a/b²).
                let edge = |e: &LsEstimate| {
                    let (a, b) = (e.theta[0], e.theta[1]);
                    let (ga, gb) = (-1.0 / b, a / (b * b));
                    let v = ga * ga * e.covariance[0][0]
                        + gb * gb * e.covariance[1][1]
                        + 2.0 * ga * gb * e.covariance[0][1];
                    (-a / b, v.max(0.0).sqrt())
                };
                let (fmax, sf) = at(&ef, pf);
                let (rmax, sr) = at(&er, pr);
                let (hi, shi) = edge(&ef);
                let (lo, slo) = edge(&er);
                let dz = 0.5 * (hi - lo);
                let sdz = 0.5 * (shi * shi + slo * slo).sqrt();
                let mk =
                    |n: &str, truth: f64, est: f64, sigma: f64, unit: &'static str| Parameter {
                        name: name(n),
                        dof: dof.clone(),
                        truth: Some(truth),
                        unit,
                        estimate: est,
                        sigma,
                        rel_error: sigma / est.abs(),
                    };
                out.push(mk("fwd_max", curve.max_forward_n, fmax, sf, "N"));
                out.push(mk("rev_max", curve.max_reverse_n, -rmax, sr, "N"));
                out.push(mk("dead_zone", curve.dead_zone_us, dz, sdz, "µs"));
            }
        }
    }
    Ok(out)
}

/// Logged data of one DoF: time, applied force τ_ξ (N or N·m, g already removed) and velocity ν_ξ.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedDof {
    /// The DoF.
    pub dof: Dof,
    /// Sample times, s (strictly increasing).
    pub t_s: Vec<f64>,
    /// Force.
    pub tau: Vec<f64>,
    /// Velocity.
    pub nu: Vec<f64>,
}

/// Joint least squares on logged data (a generalisation of 5.7 and 5.11 to any excitation):
/// τ_ξ = m_ξ ν̇_ξ + d_ξ ν_ξ + d_ξ|ξ| |ν_ξ| ν_ξ with ν̇ by central differences (non-uniform
/// sampling allowed). Parameters in SNAME sign, no truth.
pub fn identify_logged(log: &LoggedDof) -> Result<Vec<Parameter>, SysidError> {
    let n = log.t_s.len();
    let (mut h, mut y) = (Vec::new(), Vec::new());
    for k in 1..n.saturating_sub(1) {
        let dt = log.t_s[k + 1] - log.t_s[k - 1];
        if dt <= 0.0 {
            continue;
        }
        let acc = (log.nu[k + 1] - log.nu[k - 1]) / dt;
        let v = log.nu[k];
        h.push([acc, v, v * v.abs()]);
        y.push(log.tau[k]);
    }
    let hm = DMatrix::from_fn(h.len(), 3, |r, c| h[r][c]);
    let e = least_squares(&hm, &DVector::from_vec(y))?;
    let i = log.dof.index();
    let rot = log.dof.is_rotation();
    let dof = log.dof.name().to_owned();
    let p = |name: String, est: f64, sigma: f64, unit: &'static str| Parameter {
        name,
        dof: dof.clone(),
        truth: None,
        unit,
        estimate: est,
        sigma,
        rel_error: sigma / est.abs(),
    };
    Ok(vec![
        p(
            LIN[i].into(),
            -e.theta[1],
            e.sigma[1],
            if rot { "N·m·s/rad" } else { "N·s/m" },
        ),
        p(
            QUAD[i].into(),
            -e.theta[2],
            e.sigma[2],
            if rot { "N·m·s²/rad²" } else { "N·s²/m²" },
        ),
        p(
            format!("m_{dof}"),
            e.theta[0],
            e.sigma[0],
            if rot { "kg·m²" } else { "kg" },
        ),
    ])
}

/// A vehicle file with `identified` parameters written over `base` (the a priori values of the
/// parameters not identified stay). Added mass from m̂_ξ: X_u̇ = −(m̂ − m_RB,ξξ) (5.15).
pub fn identified_vehicle(base: &Params, identified: &[Parameter]) -> tether_plant::VehicleFile {
    let mut vf = base.file().clone();
    let mut added = vf.added_mass_vector();
    let mut lin = vf.linear_damping_vector();
    let mut quad = vf.quadratic_damping_vector();
    for d in Dof::ALL {
        let i = d.index();
        let get = |n: &str| identified.iter().find(|p| p.name == n).map(|p| p.estimate);
        if let Some(v) = get(LIN[i]) {
            lin[i] = v;
        }
        if let Some(v) = get(QUAD[i]) {
            quad[i] = v;
        }
        if let Some(m) = get(&format!("m_{}", d.name())) {
            added[i] = -(m - base.m_rb()[(i, i)]);
        }
    }
    vf.set_hydrodynamics(&added, &lin, &quad);
    let mean = |prefix: &str| {
        let v: Vec<f64> = identified
            .iter()
            .filter(|p| p.name.starts_with(prefix) && p.name.contains("_T"))
            .map(|p| p.estimate)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    if let Some(k) = mean("K_T") {
        vf.thrust_curve.k_n = k;
    }
    if let Some(f) = mean("fwd_max") {
        vf.thrust_curve.max_forward_n = f;
    }
    if let Some(r) = mean("rev_max") {
        vf.thrust_curve.max_reverse_n = r;
    }
    if let Some(d) = mean("dead_zone") {
        vf.thrust_curve.dead_zone_us = d;
    }
    vf.name = format!("{} (identified)", base.name());
    vf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_recovers_a_line_with_thesis_statistics() {
        // y = 2x + 3x|x| exactly, then with known residuals.
        let xs: Vec<f64> = (-10..=10).map(|k| f64::from(k) * 0.1).collect();
        let h = DMatrix::from_fn(xs.len(), 2, |r, c| {
            if c == 0 { xs[r] } else { xs[r] * xs[r].abs() }
        });
        let y = DVector::from_iterator(xs.len(), xs.iter().map(|x| 2.0 * x + 3.0 * x * x.abs()));
        let e = least_squares(&h, &y).unwrap();
        assert!((e.theta[0] - 2.0).abs() < 1e-12 && (e.theta[1] - 3.0).abs() < 1e-12);
        assert!(e.sigma.iter().all(|s| *s < 1e-6));
        let y2 = DVector::from_iterator(
            xs.len(),
            xs.iter()
                .enumerate()
                .map(|(k, x)| 2.0 * x + if k % 2 == 0 { 0.1 } else { -0.1 }),
        );
        let h1 = DMatrix::from_fn(xs.len(), 1, |r, _| xs[r]);
        let e = least_squares(&h1, &y2).unwrap();
        // σ̂² = rᵀr/(n − p) and σ̂_θ = sqrt(σ̂²/Σx²).
        let r = &y2 - &h1 * DVector::from_vec(e.theta.clone());
        let var = r.dot(&r) / 20.0;
        assert!((e.residual_variance - var).abs() < 1e-15);
        let sxx: f64 = xs.iter().map(|x| x * x).sum();
        assert!((e.sigma[0] - (var / sxx).sqrt()).abs() < 1e-12);
        assert!((e.rel_error[0] - e.sigma[0] / e.theta[0].abs()).abs() < 1e-15);
        assert!(matches!(
            least_squares(&h1.rows(0, 1).into_owned(), &y2.rows(0, 1).into_owned()),
            Err(SysidError::TooFewRows { .. })
        ));
    }

    fn identify_all(plant: &Params, rig: Rig, noise: &SensorNoise) -> Vec<Parameter> {
        Dof::ALL
            .iter()
            .flat_map(|d| parameters(plant, &identify_dof(plant, *d, rig, noise, 11).unwrap()))
            .collect()
    }

    #[test]
    fn restrained_rig_identifies_every_parameter_within_2_percent_without_noise() {
        let plant = Params::bluerov2_heavy();
        for p in identify_all(&plant, Rig::Restrained, &SensorNoise::NONE) {
            let truth = p.truth.unwrap();
            let err = (p.estimate - truth).abs() / truth.abs();
            assert!(
                err < 0.02,
                "{}: {} vs {truth} ({:.2} %)",
                p.name,
                p.estimate,
                100.0 * err
            );
        }
    }

    #[test]
    fn with_realistic_noise_estimates_are_within_10_percent_and_3_sigma() {
        let plant = Params::bluerov2_heavy();
        for p in identify_all(&plant, Rig::Restrained, &SensorNoise::REALISTIC) {
            let truth = p.truth.unwrap();
            let err = (p.estimate - truth).abs();
            assert!(
                err / truth.abs() < 0.10,
                "{}: {} vs {truth}",
                p.name,
                p.estimate
            );
            assert!(
                err <= 3.0 * p.sigma,
                "{}: |{} − {truth}| > 3σ = {}",
                p.name,
                p.estimate,
                3.0 * p.sigma
            );
        }
    }

    #[test]
    fn bollard_pull_recovers_linear_k_and_the_t200_dead_zone_and_asymmetry() {
        let plant = Params::bluerov2_heavy();
        for p in bollard_pull(&plant, 0.0, 1).unwrap() {
            assert!(
                (p.estimate - 40.0).abs() < 1e-9,
                "{}: {}",
                p.name,
                p.estimate
            );
        }
        let mut vf = plant.file().clone();
        vf.thrust_curve.kind = tether_plant::CurveKind::T200;
        let t200 = Params::new(vf, "t200").unwrap();
        let ps = bollard_pull(&t200, 0.0, 1).unwrap();
        assert_eq!(ps.len(), 24);
        for p in &ps {
            let truth = p.truth.unwrap();
            assert!(
                (p.estimate - truth).abs() < 1e-6 * truth.abs().max(1.0),
                "{}: {} vs {truth}",
                p.name,
                p.estimate
            );
        }
        // With load-cell noise: within 3σ and 5 %.
        for p in bollard_pull(&t200, LOAD_CELL_NOISE_N, 2).unwrap() {
            let truth = p.truth.unwrap();
            let err = (p.estimate - truth).abs();
            assert!(
                err < 0.05 * truth.abs() && err <= 3.0 * p.sigma,
                "{}: {} ± {} vs {truth}",
                p.name,
                p.estimate,
                p.sigma
            );
        }
    }

    #[test]
    fn logged_data_fit_recovers_a_known_first_order_system() {
        // m v̇ + 3 v + 7 |v| v = τ, integrated finely, logged at 50 Hz.
        let (m, d1, d2) = (20.0, 3.0, 7.0);
        let (mut v, mut log) = (
            0.0_f64,
            LoggedDof {
                dof: Dof::Sway,
                t_s: vec![],
                tau: vec![],
                nu: vec![],
            },
        );
        let h = 1e-4;
        for k in 0..600_000 {
            let t = k as f64 * h;
            let tau = 10.0 * (1.3 * t).sin() + 4.0 * (0.31 * t).sin();
            let f = |v: f64| (tau - d1 * v - d2 * v.abs() * v) / m;
            let (k1, k2) = (f(v), f(v + 0.5 * h * f(v)));
            let k3 = f(v + 0.5 * h * k2);
            let k4 = f(v + h * k3);
            if k % 200 == 0 {
                log.t_s.push(t);
                log.tau.push(tau);
                log.nu.push(v);
            }
            v += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        let ps = identify_logged(&log).unwrap();
        let get = |n: &str| ps.iter().find(|p| p.name == n).unwrap().estimate;
        assert!((get("Y_v") + d1).abs() < 0.02 * d1, "{}", get("Y_v"));
        assert!((get("Y_vv") + d2).abs() < 0.02 * d2, "{}", get("Y_vv"));
        assert!((get("m_sway") - m).abs() < 0.02 * m, "{}", get("m_sway"));
    }
}
