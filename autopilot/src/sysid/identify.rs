//! Static (5.7–5.10) and dynamic (5.11–5.15) experiments on one DoF.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tether_plant::{Dof, Params};

use super::SysidError;
use super::least_squares::{LsEstimate, least_squares};
use super::rigs::{
    Rig, STATIC_SETTLE_S, STATIC_WINDOW_S, SensorNoise, dynamic_excitation, rig_run, static_levels,
};
use crate::closed_loop::LoopConfig;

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
