//! Least squares with the thesis's statistics (5.2–5.6).

use nalgebra::{DMatrix, DVector};

use super::SysidError;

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
