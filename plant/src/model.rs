//! Kinetic model terms (thesis §4.3): M_RB, M_A, C_RB, C_A, D(ν) and g(η).
//!
//! Kinetics (4.36): M_RB ν̇ + C_RB(ν)ν + M_A ν̇_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g(η) = τ.

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

use crate::kinematics::skew;

/// Rigid-body inertia M_RB (thesis 4.38) for a CG at `r_g_m` and principal moments
/// `inertia_kg_m2` = [I_x, I_y, I_z] (products of inertia zero). With x_g = y_g = 0 this is the
/// thesis's simplified 4.39. Units: kg, kg·m, kg·m².
pub fn rigid_body_mass(
    mass_kg: f64,
    r_g_m: &Vector3<f64>,
    inertia_kg_m2: &Vector3<f64>,
) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    let s = skew(r_g_m) * mass_kg;
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * mass_kg));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s));
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&s);
    m.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&Matrix3::from_diagonal(inertia_kg_m2));
    m
}

/// Added mass M_A = −diag(X_u̇, Y_v̇, Z_ẇ, K_ṗ, M_q̇, N_ṙ) (thesis 4.43), from the SNAME
/// derivatives (negative numbers for a physical vehicle).
pub fn added_mass(derivatives: &Vector6<f64>) -> Matrix6<f64> {
    Matrix6::from_diagonal(&(-derivatives))
}

/// Coriolis–centripetal matrix of a symmetric 6×6 inertia `m` at velocity `nu`, by the
/// skew-symmetric construction (Fossen 2011, eqs. 3.46 and 6.43):
///
/// C(ν) = [[0, −S(M₁₁ν₁ + M₁₂ν₂)], [−S(M₁₁ν₁ + M₁₂ν₂), −S(M₂₁ν₁ + M₂₂ν₂)]].
///
/// Used for C_RB(ν) from M_RB and C_A(ν_r) from M_A. The thesis's printed 4.40 and 4.44 miss
/// terms and have sign slips; this construction satisfies νᵀC(ν)ν = 0.
pub fn coriolis(m: &Matrix6<f64>, nu: &Vector6<f64>) -> Matrix6<f64> {
    let (a1, a2) = momentum_halves(m, nu);
    let s1 = skew(&a1);
    let mut c = Matrix6::zeros();
    c.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-s1));
    c.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-s1));
    c.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-skew(&a2)));
    c
}

/// C(ν)ν without forming the matrix (same construction as [`coriolis`]):
/// [−a₁ × ν₂; −a₁ × ν₁ − a₂ × ν₂] with a₁ = M₁₁ν₁ + M₁₂ν₂, a₂ = M₂₁ν₁ + M₂₂ν₂. N and N·m.
#[inline]
pub fn coriolis_force(m: &Matrix6<f64>, nu: &Vector6<f64>) -> Vector6<f64> {
    let (a1, a2) = momentum_halves(m, nu);
    let v1 = nu.fixed_rows::<3>(0).into_owned();
    let v2 = nu.fixed_rows::<3>(3).into_owned();
    let top = -a1.cross(&v2);
    let bottom = -a1.cross(&v1) - a2.cross(&v2);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

#[inline]
fn momentum_halves(m: &Matrix6<f64>, nu: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let p = m * nu;
    (
        p.fixed_rows::<3>(0).into_owned(),
        p.fixed_rows::<3>(3).into_owned(),
    )
}

/// The structure of the thesis vehicle's inertia, kept for the plant derivative's hot path: M_RB
/// from m, r_g and the principal moments (4.38), M_A = diag(m_A) (4.43), and M⁻¹ row-major.
/// [`RigidBodyTerms::coriolis_forces`] equals `coriolis_force(M_RB, ν) + coriolis_force(M_A, ν_r)`
/// without the two 6×6 products (tested against them).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBodyTerms {
    mass_kg: f64,
    r_g_m: Vector3<f64>,
    inertia_kg_m2: Vector3<f64>,
    m_a_linear: Vector3<f64>,
    m_a_angular: Vector3<f64>,
    m_inv_rows: [[f64; 6]; 6],
}

impl RigidBodyTerms {
    /// From m (kg), r_g (m), [I_x I_y I_z] (kg·m²), the added-mass diagonal m_A (kg, kg·m², the
    /// positive diagonal of M_A) and M⁻¹.
    pub fn new(
        mass_kg: f64,
        r_g_m: &Vector3<f64>,
        inertia_kg_m2: &Vector3<f64>,
        m_a_diagonal: &Vector6<f64>,
        m_inv: &Matrix6<f64>,
    ) -> RigidBodyTerms {
        let mut m_inv_rows = [[0.0; 6]; 6];
        for (i, row) in m_inv_rows.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = m_inv[(i, j)];
            }
        }
        RigidBodyTerms {
            mass_kg,
            r_g_m: *r_g_m,
            inertia_kg_m2: *inertia_kg_m2,
            m_a_linear: Vector3::new(m_a_diagonal[0], m_a_diagonal[1], m_a_diagonal[2]),
            m_a_angular: Vector3::new(m_a_diagonal[3], m_a_diagonal[4], m_a_diagonal[5]),
            m_inv_rows,
        }
    }

    /// C_RB(ν)ν + C_A(ν_r)ν_r (N, N·m) for ν = [v; ω] and ν_r = [v_r; ω] (an irrotational
    /// current), by the construction of [`coriolis_force`] with the momenta written out:
    /// M_RB ν = [m(v − r_g × ω); m r_g × v + I ω], M_A ν_r = [m_A,1:3 v_r; m_A,4:6 ω].
    #[inline]
    pub fn coriolis_forces(
        &self,
        v: &Vector3<f64>,
        omega: &Vector3<f64>,
        v_r: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let m = self.mass_kg;
        let a1 = (v - self.r_g_m.cross(omega)) * m;
        let a2 = self.r_g_m.cross(v) * m + self.inertia_kg_m2.component_mul(omega);
        let b1 = self.m_a_linear.component_mul(v_r);
        let b2 = self.m_a_angular.component_mul(omega);
        let top = -(a1 + b1).cross(omega);
        let bottom = -a1.cross(v) - b1.cross(v_r) - (a2 + b2).cross(omega);
        (top, bottom)
    }

    /// M_A[:, 0:3] a for a linear acceleration a (m/s²): [m_A,1:3 ∘ a; 0], N.
    #[inline]
    pub fn added_mass_linear(&self, a: &Vector3<f64>) -> Vector3<f64> {
        self.m_a_linear.component_mul(a)
    }

    /// M⁻¹ x.
    #[inline]
    pub fn m_inv_mul(&self, x: &[f64; 6]) -> Vector6<f64> {
        let mut out = [0.0; 6];
        for (o, row) in out.iter_mut().zip(&self.m_inv_rows) {
            *o = row[0] * x[0]
                + row[1] * x[1]
                + row[2] * x[2]
                + row[3] * x[3]
                + row[4] * x[4]
                + row[5] * x[5];
        }
        Vector6::from(out)
    }
}

/// Damping D(ν) = −diag(X_u + X_u|u||u|, …, N_r + N_r|r||r|) (thesis 4.45–4.48), from the SNAME
/// linear and quadratic derivatives (negative numbers).
pub fn damping(linear: &Vector6<f64>, quadratic: &Vector6<f64>, nu: &Vector6<f64>) -> Matrix6<f64> {
    Matrix6::from_diagonal(&damping_diagonal(linear, quadratic, nu))
}

/// D(ν)ν, the damping force and moment (N, N·m) of [`damping`] without forming the matrix.
#[inline]
pub fn damping_force(
    linear: &Vector6<f64>,
    quadratic: &Vector6<f64>,
    nu: &Vector6<f64>,
) -> Vector6<f64> {
    damping_diagonal(linear, quadratic, nu).component_mul(nu)
}

#[inline]
fn damping_diagonal(
    linear: &Vector6<f64>,
    quadratic: &Vector6<f64>,
    nu: &Vector6<f64>,
) -> Vector6<f64> {
    -(linear + quadratic.component_mul(&nu.abs()))
}

/// Hydrostatic weight and buoyancy of the vehicle (thesis §4.3.3, Table 5.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hydrostatics {
    /// W = m g (4.49), N.
    pub weight_n: f64,
    /// B = ρ g ∇ (4.50), N.
    pub buoyancy_n: f64,
    /// Centre of gravity in BODY, m.
    pub r_g_m: Vector3<f64>,
    /// Centre of buoyancy in BODY, m.
    pub r_b_m: Vector3<f64>,
}

impl Hydrostatics {
    /// Restoring forces g(η) from Euler angles (thesis 4.53 for r_b = 0, x_g = y_g = 0; general
    /// form Fossen 2011, eq. 4.6). N and N·m, in BODY.
    pub fn restoring_euler(&self, roll: f64, pitch: f64) -> Vector6<f64> {
        let (sphi, cphi) = roll.sin_cos();
        let (sth, cth) = pitch.sin_cos();
        let (w, b) = (self.weight_n, self.buoyancy_n);
        let (g, bb) = (self.r_g_m, self.r_b_m);
        Vector6::new(
            (w - b) * sth,
            -(w - b) * cth * sphi,
            -(w - b) * cth * cphi,
            -(g.y * w - bb.y * b) * cth * cphi + (g.z * w - bb.z * b) * cth * sphi,
            (g.z * w - bb.z * b) * sth + (g.x * w - bb.x * b) * cth * cphi,
            -(g.x * w - bb.x * b) * cth * sphi - (g.y * w - bb.y * b) * sth,
        )
    }

    /// Restoring forces g(q) from the attitude `ned_from_body`, valid at every attitude:
    /// g = −[f_g + f_b; r_g × f_g + r_b × f_b] with f_g = Rᵀ[0 0 W]ᵀ, f_b = −Rᵀ[0 0 B]ᵀ
    /// (Fossen 2011, eq. 4.5). This is the thesis's quaternion form 4.54, whose printed Y and M
    /// rows carry sign slips (2ε₂ε₃ − 2ε₁η should read +, and M's sign is flipped). N and N·m.
    #[inline]
    pub fn restoring(&self, ned_from_body: &Rotation3<f64>) -> Vector6<f64> {
        // Rᵀ e₃: the NED down axis expressed in BODY (third row of R).
        let m = ned_from_body.matrix();
        let down_b = Vector3::new(m[(2, 0)], m[(2, 1)], m[(2, 2)]);
        let f_g = down_b * self.weight_n;
        let f_b = down_b * -self.buoyancy_n;
        let f = f_g + f_b;
        let moment = self.r_g_m.cross(&f_g) + self.r_b_m.cross(&f_b);
        -Vector6::new(f.x, f.y, f.z, moment.x, moment.y, moment.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use proptest::prelude::*;

    fn thesis_m_rb() -> Matrix6<f64> {
        rigid_body_mass(
            11.5,
            &Vector3::new(0.0, 0.0, 0.02),
            &Vector3::new(0.16, 0.16, 0.16),
        )
    }

    fn thesis_m_a() -> Matrix6<f64> {
        added_mass(&Vector6::new(-5.5, -12.7, -14.57, -0.12, -0.12, -0.12))
    }

    #[test]
    fn rigid_body_mass_matches_thesis_4_39() {
        let m = thesis_m_rb();
        let mzg = 11.5 * 0.02;
        assert_eq!(m[(0, 0)], 11.5);
        assert_eq!(m[(2, 2)], 11.5);
        assert!((m[(0, 4)] - mzg).abs() < 1e-15);
        assert!((m[(1, 3)] + mzg).abs() < 1e-15);
        assert!((m[(3, 1)] + mzg).abs() < 1e-15);
        assert!((m[(4, 0)] - mzg).abs() < 1e-15);
        assert_eq!(m[(0, 5)], 0.0);
        assert_eq!(m[(2, 3)], 0.0);
        assert_eq!(m[(5, 5)], 0.16);
        assert_eq!(m, m.transpose());
    }

    #[test]
    fn added_mass_is_positive_diagonal() {
        let m = thesis_m_a();
        assert_eq!(m[(0, 0)], 5.5);
        assert_eq!(m[(2, 2)], 14.57);
        assert_eq!(m[(5, 5)], 0.12);
        assert_eq!(m[(0, 1)], 0.0);
    }

    #[test]
    fn coriolis_of_pure_surge_and_heave_gives_munk_moment() {
        // A body moving forward and down in still water feels the Munk pitch moment
        // −(Z_ẇ − X_u̇)… here −(M_A,33 − M_A,11) u w, which the thesis's printed 4.44 omits.
        let nu = Vector6::new(0.5, 0.0, 0.2, 0.0, 0.0, 0.0);
        let f = coriolis_force(&thesis_m_a(), &nu);
        let expected = -(14.57 - 5.5) * 0.5 * 0.2;
        assert!((f[4] - expected).abs() < 1e-12, "{f}");
        assert!(f[0].abs() < 1e-15 && f[3].abs() < 1e-15 && f[5].abs() < 1e-15);
    }

    #[test]
    fn damping_matches_table_5_3_form() {
        let lin = Vector6::new(-4.03, -6.22, -5.18, -0.07, -0.07, -0.07);
        let quad = Vector6::new(-18.18, -21.66, -36.99, -1.55, -1.55, -1.55);
        let nu = Vector6::new(0.5, -0.2, 0.1, 0.3, -0.4, 1.0);
        let f = damping_force(&lin, &quad, &nu);
        assert!((f[0] - (4.03 * 0.5 + 18.18 * 0.25)).abs() < 1e-12);
        assert!((f[1] - (6.22 * -0.2 - 21.66 * 0.04)).abs() < 1e-12);
        assert!((damping(&lin, &quad, &nu) * nu - f).amax() < 1e-15);
    }

    #[test]
    fn level_restoring_force_is_net_buoyancy() {
        let h = Hydrostatics {
            weight_n: 112.8,
            buoyancy_n: 114.8,
            r_g_m: Vector3::new(0.0, 0.0, 0.02),
            r_b_m: Vector3::zeros(),
        };
        let g = h.restoring(&Rotation3::identity());
        assert!(
            (g - Vector6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0)).amax() < 1e-12,
            "{g}"
        );
        // Pitch up by θ: restoring moment z_g W sin θ (4.53).
        let g = h.restoring_euler(0.0, 0.3);
        assert!((g[4] - 0.02 * 112.8 * 0.3f64.sin()).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn coriolis_does_no_work(nu in proptest::array::uniform6(-3.0..3.0f64)) {
            let nu = Vector6::from(nu);
            for m in [thesis_m_rb(), thesis_m_a(), thesis_m_rb() + thesis_m_a()] {
                let c = coriolis(&m, &nu);
                let power = nu.dot(&(c * nu));
                prop_assert!(power.abs() < 1e-10, "nu^T C nu = {power}");
                prop_assert!((c * nu - coriolis_force(&m, &nu)).amax() < 1e-12);
                // C is skew-symmetric for this construction.
                prop_assert!((c + c.transpose()).amax() < 1e-12);
            }
        }

        #[test]
        fn restoring_quaternion_form_equals_euler_form(roll in -3.1..3.1f64, pitch in -1.5..1.5f64, yaw in -3.1..3.1f64,
            rg in proptest::array::uniform3(-0.05..0.05f64), rb in proptest::array::uniform3(-0.05..0.05f64)) {
            let h = Hydrostatics { weight_n: 112.8, buoyancy_n: 114.8, r_g_m: Vector3::from(rg), r_b_m: Vector3::from(rb) };
            let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            let a = h.restoring(&q.to_rotation_matrix());
            let b = h.restoring_euler(roll, pitch);
            prop_assert!((a - b).amax() < 1e-10, "{a} vs {b}");
        }
    }

    #[test]
    fn total_mass_is_symmetric_positive_definite() {
        let m = thesis_m_rb() + thesis_m_a();
        assert_eq!(m, m.transpose());
        let eig = m.symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "eigenvalues {eig}");
        assert!(m.cholesky().is_some());
    }
}
