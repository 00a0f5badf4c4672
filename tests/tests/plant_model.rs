//! The derived model matrices against the thesis's printed values.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

use nalgebra::{Matrix6, SMatrix};
use tether_plant::Params;

/// Thrust configuration matrix as printed in thesis eq. 4.62.
#[rustfmt::skip]
const T_4_62: [[f64; 8]; 6] = [
    [0.707, 0.707, -0.707, -0.707, 0.0, 0.0, 0.0, 0.0],
    [-0.707, 0.707, -0.707, 0.707, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 1.0, -1.0],
    [0.06, -0.06, 0.06, -0.06, -0.218, -0.218, 0.218, 0.218],
    [0.06, 0.06, -0.06, -0.06, 0.120, -0.120, 0.120, -0.120],
    [-0.1888, 0.1888, 0.1888, -0.1888, 0.0, 0.0, 0.0, 0.0],
];

#[test]
fn thrust_configuration_matrix_matches_eq_4_62() {
    let p = Params::bluerov2_heavy();
    let t = p.t();
    for (i, row) in T_4_62.iter().enumerate() {
        for (j, expected) in row.iter().enumerate() {
            let got = t[(i, j)];
            assert!(
                (got - expected).abs() <= 1e-3,
                "T[{i}][{j}] = {got}, thesis 4.62 prints {expected}"
            );
        }
    }
}

#[test]
fn pseudo_inverse_is_a_right_inverse() {
    let p = Params::bluerov2_heavy();
    let identity = p.t() * p.t_pinv();
    assert!(
        (identity - Matrix6::identity()).amax() < 1e-12,
        "T T+ = {identity}"
    );
    // And it is the Moore–Penrose inverse: T+ T is a symmetric projector.
    let proj: SMatrix<f64, 8, 8> = p.t_pinv() * p.t();
    assert!((proj - proj.transpose()).amax() < 1e-12);
    assert!((proj * proj - proj).amax() < 1e-12);
    // nalgebra's SVD pseudo-inverse agrees.
    let svd = p.t().pseudo_inverse(1e-12).unwrap();
    assert!((svd - p.t_pinv()).amax() < 1e-10);
}

#[test]
fn total_mass_matrix_is_symmetric_positive_definite_with_thesis_entries() {
    let p = Params::bluerov2_heavy();
    let m = p.m();
    assert_eq!(m, m.transpose());
    assert!(m.symmetric_eigenvalues().min() > 0.0);
    // Diagonal: m + |X_u̇| etc. (Tables 5.1, 5.2).
    let expected = [17.0, 24.2, 26.07, 0.28, 0.28, 0.28];
    for (i, e) in expected.iter().enumerate() {
        assert!((m[(i, i)] - e).abs() < 1e-12, "M[{i}][{i}] = {}", m[(i, i)]);
    }
    // CG coupling m z_g = 0.23 kg m (4.39).
    assert!((m[(0, 4)] - 0.23).abs() < 1e-12);
    assert!((m[(1, 3)] + 0.23).abs() < 1e-12);
}
