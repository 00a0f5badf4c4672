//! Identification from logged data: a joint least-squares fit per DoF, and the kinematics that
//! turn a recording (pose, achieved wrench, optionally ν) into per-DoF logs.

use nalgebra::{DMatrix, DVector, Rotation3, Vector6};
use tether_plant::kinematics::{j_euler, wrap_angle};
use tether_plant::{Dof, Eta, Params};

use super::SysidError;
use super::least_squares::least_squares;
use super::params::{ParamId, Parameter};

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
    let d = log.dof;
    Ok(vec![
        Parameter::new(ParamId::LinearDamping(d), None, -e.theta[1], e.sigma[1]),
        Parameter::new(ParamId::QuadraticDamping(d), None, -e.theta[2], e.sigma[2]),
        Parameter::new(ParamId::Inertia(d), None, e.theta[0], e.sigma[0]),
    ])
}

/// One logged sample of a free-flying vehicle: time, pose η, the achieved wrench τ (BODY) and,
/// when the recording has it, the body velocity ν.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedSample {
    /// Time, s.
    pub t_s: f64,
    /// Pose η (NED, m, rad).
    pub eta: Eta,
    /// Achieved wrench τ (BODY, N, N·m), restoring forces not removed.
    pub tau: Vector6<f64>,
    /// Body velocity ν, if logged.
    pub nu: Option<Vector6<f64>>,
}

/// Per-DoF logs from samples that carry ν: τ_ξ − g_ξ(η) of `plant` and ν_ξ as logged.
pub fn logged_from_nu(samples: &[LoggedSample], plant: &Params) -> Vec<LoggedDof> {
    let mut logs = empty_logs();
    for s in samples {
        let Some(nu) = s.nu else { continue };
        push_sample(&mut logs, plant, s, &nu);
    }
    logs
}

/// Per-DoF logs reconstructing ν where the recording has none: ν = J(η)⁻¹ η̇ with η̇ by central
/// differences of the pose (angles wrapped), τ_ξ − g_ξ(η). Samples at the ends and where J is
/// singular are skipped.
pub fn logged_from_pose(samples: &[LoggedSample], plant: &Params) -> Vec<LoggedDof> {
    let mut logs = empty_logs();
    for k in 1..samples.len().saturating_sub(1) {
        let (a, s, b) = (&samples[k - 1], &samples[k], &samples[k + 1]);
        let dt = b.t_s - a.t_s;
        if dt <= 0.0 {
            continue;
        }
        let eta_dot = Vector6::from_fn(|i, _| {
            let d = if Dof::ALL[i].is_rotation() {
                wrap_angle(b.eta[i] - a.eta[i])
            } else {
                b.eta[i] - a.eta[i]
            };
            d / dt
        });
        let Some(j_inv) = j_euler(&s.eta).try_inverse() else {
            continue;
        };
        push_sample(&mut logs, plant, s, &(j_inv * eta_dot));
    }
    logs
}

fn empty_logs() -> Vec<LoggedDof> {
    Dof::ALL
        .iter()
        .map(|d| LoggedDof {
            dof: *d,
            t_s: vec![],
            tau: vec![],
            nu: vec![],
        })
        .collect()
}

fn push_sample(logs: &mut [LoggedDof], plant: &Params, s: &LoggedSample, nu: &Vector6<f64>) {
    let rot = Rotation3::from_euler_angles(
        s.eta[Dof::Roll.index()],
        s.eta[Dof::Pitch.index()],
        s.eta[Dof::Yaw.index()],
    );
    let g = plant.hydrostatics().restoring(&rot);
    for (i, log) in logs.iter_mut().enumerate() {
        log.t_s.push(s.t_s);
        log.tau.push(s.tau[i] - g[i]);
        log.nu.push(nu[i]);
    }
}
