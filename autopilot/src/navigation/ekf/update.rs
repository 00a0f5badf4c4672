//! The measurement updates of [`Ekf`]: one model per instrument, the χ² gate with its reset,
//! the consider-state current while dead reckoning, and the error-state injection (see the
//! parent module's equations).

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use tether_plant::sensors::{Reading, Sample, wrap_pi};

use super::{
    Channel, DVL_REENTRY_S, Ekf, Fusion, I_ACCEL_BIAS, I_ATTITUDE, I_CURRENT, I_GYRO_BIAS,
    I_HEADING_BIAS, I_POSITION, I_VELOCITY, N, REJECTIONS_BEFORE_RESET, chi2_gate, skew,
};

impl Ekf {
    /// Fuses one sensor sample (see the module's measurement models).
    pub fn update(&mut self, sample: &Sample) -> Fusion {
        let kind = sample.reading.kind();
        if !self.suite.has(kind) {
            return Fusion::Ignored;
        }
        match sample.reading {
            Reading::Depth { depth_m } => {
                let Some(s) = self.suite.depth else {
                    return Fusion::Ignored;
                };
                let (p, _) = self.at_time(sample.taken_s);
                let mut h = SMatrix::<f64, 1, N>::zeros();
                h[(0, I_POSITION + 2)] = 1.0;
                let r = SVector::<f64, 1>::new(depth_m - p.z);
                let rd = SVector::<f64, 1>::new(s.noise_m.powi(2) + s.bias_m.powi(2) + 1e-8);
                self.fuse(Channel::Depth, &r, &h, &rd)
            }
            Reading::Imu {
                gyro_rad_s,
                specific_force_m_s2,
            } => self.fuse_imu(&gyro_rad_s, &specific_force_m_s2),
            Reading::Compass { heading_rad } => {
                let Some(s) = self.suite.compass else {
                    return Fusion::Ignored;
                };
                let (phi, theta, psi) = self.q.euler_angles();
                let mut h = SMatrix::<f64, 1, N>::zeros();
                let ct = theta.cos().max(1e-3);
                h[(0, I_ATTITUDE + 1)] = phi.sin() / ct;
                h[(0, I_ATTITUDE + 2)] = phi.cos() / ct;
                h[(0, I_HEADING_BIAS)] = 1.0;
                let r = SVector::<f64, 1>::new(wrap_pi(heading_rad - psi - self.heading_bias));
                let rd = SVector::<f64, 1>::new(s.noise_rad.powi(2) + 1e-10);
                self.fuse(Channel::Compass, &r, &h, &rd)
            }
            Reading::Dvl {
                velocity_body_m_s, ..
            } => {
                let Some(s) = self.suite.dvl else {
                    return Fusion::Ignored;
                };
                let (_, v) = self.at_time(sample.taken_s);
                let mut h = SMatrix::<f64, 3, N>::zeros();
                h.fixed_view_mut::<3, 3>(0, I_VELOCITY)
                    .copy_from(&Matrix3::identity());
                let r = velocity_body_m_s - v;
                // Lock regained after dead reckoning: the DVL is blended back in over
                // DVL_REENTRY_S (R × 100 falling to × 1), so the estimate does not jump.
                if self.dead_reckoning_on_model() {
                    self.dvl_reentry_s = Some(self.t_s);
                }
                let blend = self.dvl_reentry_s.map_or(1.0, |t0| {
                    let x = (1.0 - (self.t_s - t0) / DVL_REENTRY_S).max(0.0);
                    1.0 + 99.0 * x * x
                });
                let sd = (s.noise_m_s.powi(2) + (s.scale_error * v.norm()).powi(2) + 1e-10) * blend;
                let out = self.fuse(Channel::Dvl, &r, &h, &SVector::<f64, 3>::new(sd, sd, sd));
                if matches!(out, Fusion::Fused { .. }) {
                    self.last_dvl_s = Some(self.t_s);
                }
                out
            }
            Reading::Usbl {
                position_ned_m,
                sigma_m,
            } => {
                let (p, _) = self.at_time(sample.taken_s);
                let mut h = SMatrix::<f64, 3, N>::zeros();
                h.fixed_view_mut::<3, 3>(0, I_POSITION)
                    .copy_from(&Matrix3::identity());
                let r = position_ned_m - p;
                let sd = sigma_m * sigma_m + 1e-8;
                self.fuse(Channel::Usbl, &r, &h, &SVector::<f64, 3>::new(sd, sd, sd))
            }
        }
    }

    /// The IMU sample: the gyro sets ω̂ = ω_gyro − b̂_g (an input, counted as used), then the
    /// accelerometer (every `accel_every`-th, only while quasi-static).
    fn fuse_imu(
        &mut self,
        gyro_rad_s: &Vector3<f64>,
        specific_force_m_s2: &Vector3<f64>,
    ) -> Fusion {
        let Some(s) = self.suite.imu else {
            return Fusion::Ignored;
        };
        self.last_gyro = Some(*gyro_rad_s);
        self.set_rate_from_gyro();
        let st = &mut self.stats[Channel::Gyro.index()];
        st.fused += 1;
        st.dof = 3;
        self.accel_samples += 1;
        if !self
            .accel_samples
            .is_multiple_of(self.tuning.accel_every.max(1))
        {
            return Fusion::Input;
        }
        let v = self.nu.fixed_rows::<3>(0).into_owned();
        let w = self.nu.fixed_rows::<3>(3).into_owned();
        let v_dot = self.nu_dot.fixed_rows::<3>(0).into_owned();
        let g_b = self
            .q
            .inverse_transform_vector(&Vector3::new(0.0, 0.0, self.gravity_m_s2));
        let kinematic = v_dot + w.cross(&v);
        // Gravity is a reference only while the vehicle is nearly unaccelerated: in a
        // maneuver the model's acceleration, which the measurement is compared with,
        // errs by more than the tilt it would correct (the gyro carries the attitude
        // through it).
        if kinematic.norm() > self.tuning.accel_quasi_static_m_s2
            || w.norm() > self.tuning.accel_quasi_static_rad_s
        {
            return Fusion::Input;
        }
        let f_hat = kinematic - g_b + self.accel_bias;
        let jac = &self.model_jacobian;
        let mut h = SMatrix::<f64, 3, N>::zeros();
        h.fixed_view_mut::<3, 3>(0, I_ATTITUDE)
            .copy_from(&(-skew(&g_b)));
        // v̇ is the model's: it depends on v and on the current (an unconverged current
        // shows as acceleration, not as tilt), and through ω = ω_gyro − b_g on the gyro bias.
        h.fixed_view_mut::<3, 3>(0, I_VELOCITY)
            .copy_from(&(skew(&w) + jac.fixed_columns::<3>(3)));
        h.fixed_view_mut::<3, 3>(0, I_CURRENT)
            .copy_from(&jac.fixed_columns::<3>(9));
        h.fixed_view_mut::<3, 3>(0, I_GYRO_BIAS)
            .copy_from(&(skew(&v) - jac.fixed_columns::<3>(6)));
        h.fixed_view_mut::<3, 3>(0, I_ACCEL_BIAS)
            .copy_from(&Matrix3::identity());
        let r = specific_force_m_s2 - f_hat;
        let floor =
            self.tuning.accel_model_sigma + self.tuning.accel_model_fraction * kinematic.norm();
        let sa = s.accel_noise_m_s2.powi(2) + floor.powi(2);
        let rd = SVector::<f64, 3>::new(sa, sa, sa);
        // The gyro's outcome stands for the sample; the accelerometer's is counted.
        let _accel = self.fuse(Channel::Accel, &r, &h, &rd);
        Fusion::Input
    }

    /// ω̂ = the last gyro sample − b̂_g (nothing before the first sample).
    fn set_rate_from_gyro(&mut self) {
        if let Some(g) = self.last_gyro {
            let w = g - self.gyro_bias;
            for i in 0..3 {
                self.nu[3 + i] = w[i];
            }
        }
    }

    /// P Hᵀ and S = H P Hᵀ + R, as dense fixed-size products: at 19 states nalgebra's
    /// vectorised 19 × 19 · 19 × M is cheaper than the loop over H's non-zero columns it
    /// replaced (issue #46: that loop was 16 % of an estimate-fed Monte Carlo's time).
    fn innovation_covariance<const M: usize>(
        &self,
        h: &SMatrix<f64, M, N>,
        r_diag: &SVector<f64, M>,
    ) -> (SMatrix<f64, N, M>, SMatrix<f64, M, M>) {
        // `mul_to` on references: `self.cov * …` by value would copy P (13 % of the time).
        let mut ph = SMatrix::<f64, N, M>::zeros();
        self.cov.mul_to(&h.transpose(), &mut ph);
        let mut s = SMatrix::<f64, M, M>::zeros();
        h.mul_to(&ph, &mut s);
        for i in 0..M {
            s[(i, i)] += r_diag[i];
        }
        (ph, s)
    }

    fn fuse<const M: usize>(
        &mut self,
        channel: Channel,
        r: &SVector<f64, M>,
        h: &SMatrix<f64, M, N>,
        r_diag: &SVector<f64, M>,
    ) -> Fusion {
        let (ph, s) = self.innovation_covariance(h, r_diag);
        let Some(s_inv) = s.try_inverse() else {
            return Fusion::Ignored;
        };
        let mut s_inv = s_inv;
        let mut ph = ph;
        let mut s_mat = s;
        let nis = (r.transpose() * s_inv * r)[(0, 0)];
        if !nis.is_finite() {
            return Fusion::Ignored;
        }
        let gate = chi2_gate(M);
        let st = &mut self.stats[channel.index()];
        st.dof = M;
        st.last_nis = nis;
        if nis > gate {
            st.rejected += 1;
            st.consecutive_rejections += 1;
            if st.consecutive_rejections < REJECTIONS_BEFORE_RESET {
                return Fusion::Rejected { nis, dof: M };
            }
            // The accelerometer is compared with the model's acceleration: a few rejections in
            // a row are right (a transient); only a long run of them (2 s at 20 Hz) means the
            // tilt is lost.
            if channel == Channel::Accel && st.consecutive_rejections < 4 * REJECTIONS_BEFORE_RESET
            {
                return Fusion::Rejected { nis, dof: M };
            }
            // Reset: the states this sample sees get the innovation's size as variance
            // (P += (rᵀr / M) H_dᵀH_d, H_d its motion columns), so it passes and pulls the
            // estimate back.
            st.resets += 1;
            st.consecutive_rejections = 0;
            // Only the vehicle's motion states (p, θ, ν) are inflated: a bias or the current
            // must not absorb what the motion did.
            let alpha = r.norm_squared() / M as f64;
            let mut hd = *h;
            for c in I_CURRENT..N {
                hd.column_mut(c).fill(0.0);
            }
            self.cov += hd.transpose() * hd * alpha;
            let (ph2, s2) = self.innovation_covariance(h, r_diag);
            ph = ph2;
            let Some(inv) = s2.try_inverse() else {
                return Fusion::Ignored;
            };
            s_inv = inv;
            s_mat = s2;
        } else {
            st.consecutive_rejections = 0;
            st.fused += 1;
            st.nis_sum += nis;
        }
        let mut k = ph * s_inv;
        if self.dead_reckoning_on_model() {
            // Without the DVL the current is seen only through the position's second integral
            // and the model's acceleration, where the model's own error would be read as
            // current: the last estimate is kept
            // (a Schmidt "consider" state: its gain rows zeroed, and the covariance by Joseph's
            // form, which holds for any gain, expanded: (I − KH)P(I − KH)ᵀ + KRKᵀ =
            // P − K(HP) − (HP)ᵀKᵀ + K S Kᵀ, with HP = (PHᵀ)ᵀ already at hand).
            for c in I_CURRENT..I_CURRENT + 3 {
                k.row_mut(c).fill(0.0);
            }
            let ks = k * s_mat;
            for row in 0..N {
                for col in row..N {
                    let mut acc = 0.0;
                    for i in 0..M {
                        acc += ks[(row, i)] * k[(col, i)]
                            - k[(row, i)] * ph[(col, i)]
                            - ph[(row, i)] * k[(col, i)];
                    }
                    let v = self.cov[(row, col)] + acc;
                    self.cov[(row, col)] = v;
                    self.cov[(col, row)] = v;
                }
            }
        } else {
            // P −= K (PHᵀ)ᵀ = PHᵀ S⁻¹ HP: symmetric, so the upper triangle is formed and
            // mirrored (half the work, and P stays exactly symmetric).
            for row in 0..N {
                for col in row..N {
                    let mut acc = 0.0;
                    for i in 0..M {
                        acc += k[(row, i)] * ph[(col, i)];
                    }
                    let v = self.cov[(row, col)] - acc;
                    self.cov[(row, col)] = v;
                    self.cov[(col, row)] = v;
                }
            }
        }
        let dx = k * r;
        self.inject(&dx);
        Fusion::Fused { nis, dof: M }
    }

    fn inject(&mut self, dx: &SVector<f64, N>) {
        self.p_ned += dx.fixed_rows::<3>(I_POSITION);
        self.q *= UnitQuaternion::from_scaled_axis(dx.fixed_rows::<3>(I_ATTITUDE).into_owned());
        for i in 0..3 {
            self.nu[i] += dx[I_VELOCITY + i];
        }
        self.current_ned += dx.fixed_rows::<3>(I_CURRENT);
        self.gyro_bias += dx.fixed_rows::<3>(I_GYRO_BIAS);
        self.set_rate_from_gyro();
        self.accel_bias += dx.fixed_rows::<3>(I_ACCEL_BIAS);
        self.heading_bias += dx[I_HEADING_BIAS];
    }
}
