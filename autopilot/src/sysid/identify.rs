//! Static (5.7–5.10) and dynamic (5.11–5.15) experiments on one DoF.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tether_plant::{Dof, Params};

use super::SysidError;
use super::least_squares::{LsEstimate, least_squares};
use super::rigs::{
    Rig, STATIC_SETTLE_S, STATIC_WINDOW_S, SensorNoise, SysidNavigation, dynamic_excitation,
    rig_run, static_levels,
};

/// Half-span of the central difference of ν̂ in the dynamic experiment on estimates, s.
pub const ESTIMATE_DIFF_S: f64 = 0.25;

/// Settle time of a static level on estimates, s: the thesis's [`STATIC_SETTLE_S`], but in
/// heave ten time constants of the a priori `model` at the level's terminal speed,
/// T = m/(d + 2 d_q |ξ|) with d |ξ| + d_q ξ² = |f| (5.7), within 15..40 s: 40 s at 20 N would
/// carry the free vehicle 30 m up or down, out of the DVL's range of the seabed. (The other
/// DoFs keep 40 s: in surge the held pitch's slow mode left the 20 N level 10 % short of its
/// terminal speed after 15 s.)
fn settle_on_estimates(model: &Params, dof: Dof, f: f64) -> f64 {
    if dof != Dof::Heave {
        return STATIC_SETTLE_S;
    }
    let i = dof.index();
    let d = -model.linear_damping()[i];
    let dq = -model.quadratic_damping()[i];
    let v = if dq > 1e-12 {
        (-d + (d * d + 4.0 * dq * f.abs()).sqrt()) / (2.0 * dq)
    } else {
        f.abs() / d.max(1e-12)
    };
    let tau_s = model.m()[(i, i)] / (d + 2.0 * dq * v).max(1e-12);
    (10.0 * tau_s).clamp(15.0, STATIC_SETTLE_S)
}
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
    identify_dof_with(plant, dof, rig, noise, seed, None)
}

/// [`identify_dof`] measuring the navigation filter's ν̂ when `nav` is given (the sensors'
/// noise is then the instruments'; `noise` adds to it). On estimates the dynamic experiment's
/// acceleration is the central difference of ν̂ over ±[`ESTIMATE_DIFF_S`] instead of ±10 ms:
/// between DVL pings ν̂ follows the filter's a priori model, and a span of several pings keeps
/// that model out of the identified mass (the span's sinc bias, sin(ωh)/(ωh), is divided out).
pub fn identify_dof_with(
    plant: &Params,
    dof: Dof,
    rig: Rig,
    noise: &SensorNoise,
    seed: u64,
    nav: Option<&SysidNavigation>,
) -> Result<DofEstimate, SysidError> {
    let i = dof.index();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((i as u64 + 1) << 32));
    let meas = Measurement::new(noise, dof);
    let (static_rows, damping) = static_experiment(plant, dof, rig, nav, &meas, &mut rng)?;
    let (dynamic_rows, inertia) =
        dynamic_experiment(plant, dof, rig, nav, &meas, &damping, &mut rng)?;
    Ok(DofEstimate {
        dof,
        rows: (static_rows, dynamic_rows),
        damping,
        inertia,
    })
}

/// The measurement noise of one DoF's experiments: velocity and acceleration, each Gaussian
/// with the noise model's σ (off when σ = 0).
struct Measurement {
    velocity: Option<Normal<f64>>,
    accel: Option<Normal<f64>>,
    accel_sigma: f64,
}

impl Measurement {
    fn new(noise: &SensorNoise, dof: Dof) -> Measurement {
        // No noise for σ = 0; a non-finite σ (refused by the noise model's checks) gives None.
        let gauss = |s: f64| (s > 0.0).then(|| Normal::new(0.0, s).ok()).flatten();
        Measurement {
            velocity: gauss(noise.velocity(dof)),
            accel: gauss(noise.accel(dof)),
            accel_sigma: noise.accel(dof),
        }
    }

    fn velocity_noise(&self, rng: &mut ChaCha8Rng) -> f64 {
        self.velocity.map_or(0.0, |n| n.sample(rng))
    }

    fn accel_noise(&self, rng: &mut ChaCha8Rng) -> f64 {
        self.accel.map_or(0.0, |n| n.sample(rng))
    }
}

/// The static experiment (thesis 5.7): constant forces ±level; the steady velocity of each is
/// the mean of the window's 10 Hz measurements (one row per experiment, as the thesis records
/// one steady velocity per force). Returns the rows and the damping estimate [d, d_q].
fn static_experiment(
    plant: &Params,
    dof: Dof,
    rig: Rig,
    nav: Option<&SysidNavigation>,
    meas: &Measurement,
    rng: &mut ChaCha8Rng,
) -> Result<(usize, LsEstimate), SysidError> {
    let i = dof.index();
    let (mut h_rows, mut y_rows, mut se_rows) = (Vec::new(), Vec::new(), Vec::new());
    for level in static_levels(dof) {
        for f in [level, -level] {
            let mut k = 0usize;
            let mut window: Vec<f64> = Vec::with_capacity(128);
            let settle_s = match nav {
                Some(n) => settle_on_estimates(&n.model, dof, f),
                None => STATIC_SETTLE_S,
            };
            rig_run(
                rig,
                plant,
                dof,
                settle_s + STATIC_WINDOW_S,
                nav,
                &mut |_| f,
                &mut |t, s, _| {
                    k += 1;
                    if t > settle_s && k.is_multiple_of(10) {
                        window.push(s.nu[i] + meas.velocity_noise(rng));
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
    Ok((h.nrows(), damping))
}

/// The dynamic experiment (thesis 5.8): a sinusoidal force; acceleration by central
/// differences of the velocity (over ±10 ms, or ±[`ESTIMATE_DIFF_S`] on estimates, the span's
/// sinc bias divided out) plus accelerometer noise, velocity with its own noise; the known
/// damping and the held rig's rigid-body coupling removed from the force. Returns the rows and
/// the inertia estimate (errors-in-variables corrected when the accelerometer is noisy).
fn dynamic_experiment(
    plant: &Params,
    dof: Dof,
    rig: Rig,
    nav: Option<&SysidNavigation>,
    meas: &Measurement,
    damping: &LsEstimate,
    rng: &mut ChaCha8Rng,
) -> Result<(usize, LsEstimate), SysidError> {
    let i = dof.index();
    let (d1, d2) = (damping.theta[0], damping.theta[1]);
    // Dynamic: sinusoidal force; acceleration by central differences of the (true) velocity at
    // 100 Hz plus accelerometer noise; velocity with its own noise.
    let (amp, omega) = dynamic_excitation(dof);
    let mut samples: Vec<(nalgebra::Vector6<f64>, f64)> = Vec::new(); // (ν, τ_ξ)
    rig_run(
        rig,
        plant,
        dof,
        70.0,
        nav,
        &mut |t| amp * (omega * t).sin(),
        &mut |_, s, f| samples.push((s.nu, f)),
    )?;
    // The free vehicle of the held rig moves in the other DoFs too (the PID holds them, not
    // perfectly): its rigid-body coupling along ξ, [M_RB ν̇ + C_RB(ν)ν]_ξ − M_RB,ξξ ν̇_ξ, with
    // the weighed mass and centre of gravity (known a priori, not identified), is removed
    // from y (on the restrained rig it is the rig's reaction, zero along ξ).
    let m_rb = *plant.m_rb();
    let coupling = |nu: &nalgebra::Vector6<f64>, nu_dot: &nalgebra::Vector6<f64>| -> f64 {
        if rig == Rig::Restrained {
            return 0.0;
        }
        let c = tether_plant::model::coriolis_force(&m_rb, nu);
        (m_rb * nu_dot)[i] - m_rb[(i, i)] * nu_dot[i] + c[i]
    };
    let dt = LoopConfig::default().controller_dt_s();
    let (mut h_dyn, mut y_dyn) = (Vec::new(), Vec::new());
    let span = if nav.is_some() {
        (ESTIMATE_DIFF_S / dt).round() as usize
    } else {
        1
    };
    let half_s = span as f64 * dt;
    let sinc = if span > 1 {
        (omega * half_s).sin() / (omega * half_s)
    } else {
        1.0
    };
    // The force of sample k acts over (t_{k−1}, t_k]; use the midpoint between k−1 and k+1.
    for k in (1000..samples.len() - span).step_by(2) {
        let nu_dot = (samples[k + span].0 - samples[k - span].0) / (2.0 * half_s * sinc);
        let acc = nu_dot[i] + meas.accel_noise(rng);
        let xi = samples[k].0[i] + meas.velocity_noise(rng);
        let tau = 0.5 * (samples[k].1 + samples[k + 1].1);
        h_dyn.push(acc);
        y_dyn.push(tau - d1 * xi - d2 * xi.abs() * xi - coupling(&samples[k].0, &nu_dot));
    }
    let h_dyn = DMatrix::from_column_slice(h_dyn.len(), 1, &h_dyn);
    let y_dyn = DVector::from_vec(y_dyn);
    let mut inertia = least_squares(&h_dyn, &y_dyn)?;
    if meas.accel.is_some() {
        // The measured acceleration is the regressor: its noise biases plain least squares low by
        // the factor Σa²/(Σa² + nσ_a²). With the accelerometer's σ_a known (the simulated sensor),
        // remove nσ_a² from HᵀH.
        let n = h_dyn.nrows() as f64;
        let sa2 = meas.accel_sigma.powi(2);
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
    Ok((h_dyn.nrows(), inertia))
}
