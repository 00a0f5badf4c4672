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
    Ok(LsEstimate {
        theta,
        sigma,
        rel_error,
        residual_variance: var,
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
pub fn static_levels(dof: Dof) -> [f64; 4] {
    if dof.is_rotation() {
        [0.1, 0.25, 0.5, 1.0]
    } else {
        [2.0, 5.0, 10.0, 20.0]
    }
}

/// Seconds each static level runs before its window, and the window, s.
pub const STATIC_SETTLE_S: f64 = 40.0;
/// See [`STATIC_SETTLE_S`].
pub const STATIC_WINDOW_S: f64 = 10.0;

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

    // Static: constant forces, steady velocity sampled over the window.
    let (mut h_rows, mut y_rows) = (Vec::new(), Vec::new());
    for level in static_levels(dof) {
        for f in [level, -level] {
            let mut k = 0usize;
            held_run(
                plant,
                dof,
                STATIC_SETTLE_S + STATIC_WINDOW_S,
                &mut |_| f,
                &mut |t, s, _| {
                    k += 1;
                    if t > STATIC_SETTLE_S && k.is_multiple_of(10) {
                        let xi = s.nu[i] + draw(&nv, v_on, &mut rng);
                        h_rows.push([xi, xi * xi.abs()]);
                        y_rows.push(f);
                    }
                },
            )?;
        }
    }
    let h = DMatrix::from_fn(h_rows.len(), 2, |r, c| h_rows[r][c]);
    let damping = least_squares(&h, &DVector::from_vec(y_rows))?;
    let (d1, d2) = (damping.theta[0], damping.theta[1]);

    // Dynamic: sinusoidal force; acceleration by central differences of the (true) velocity at
    // 100 Hz plus accelerometer noise; velocity with its own noise.
    let (amp, omega) = if dof.is_rotation() {
        (0.6, 1.0)
    } else {
        (15.0, 0.6)
    };
    let mut samples: Vec<(f64, f64)> = Vec::new(); // (ν_ξ, τ_ξ)
    held_run(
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
    let inertia = least_squares(
        &DMatrix::from_column_slice(h_dyn.len(), 1, &h_dyn),
        &DVector::from_vec(y_dyn),
    )?;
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
    /// The plant's value (simulated plant).
    #[serde(rename = "true")]
    pub truth: f64,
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
    let p = |name: &str, truth: f64, estimate: f64, sigma: f64| Parameter {
        name: name.to_owned(),
        dof: dof.clone(),
        truth,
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
        ),
        p(
            QUAD[i],
            plant.quadratic_damping()[i],
            -lin.theta[1],
            lin.sigma[1],
        ),
        p(
            &format!("m_{dof}"),
            m_true,
            e.inertia.theta[0],
            e.inertia.sigma[0],
        ),
        p(
            ADDED[i],
            -(m_true - m_rb),
            -(e.inertia.theta[0] - m_rb),
            e.inertia.sigma[0],
        ),
    ]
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
}
