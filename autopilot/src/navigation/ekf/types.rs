//! The filter's tuning, its innovation streams and their statistics.

use tether_plant::sensors::SensorKind;

/// The filter's noise and initial uncertainty. Defaults are tuned on the thesis vehicle with
/// the controller's model copy: over the 50-trial navigation Monte Carlo
/// ([`crate::experiments::navigation`], ±10 %, currents up to 0.3 and 1.0 m/s) the mean NEES of
/// position, attitude and velocity and the NIS of depth, accelerometer, compass, DVL and USBL
/// fall inside their 95 % χ² bounds, and the moves study (±20 %, currents up to 1.4 m/s)
/// settles on the estimate as on the truth (the tests hold both).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfTuning {
    /// White linear acceleration nothing in the model explains, m/s² per √Hz.
    pub linear_accel_noise: f64,
    /// Fraction of each gross hydrodynamic force (drag, added-mass Coriolis and inertia) taken as
    /// the σ of the model's error on it (the `process` module's equation).
    pub hydrodynamic_error_fraction: f64,
    /// Fraction of the commanded thrust taken as the σ of the thrust's error (the allocation's
    /// and the thrusters' mismatch).
    pub thrust_error_fraction: f64,
    /// White linear acceleration added while no DVL velocity has been fused for
    /// [`DVL_STALE_S`] (bottom lock lost, or no DVL fitted), m/s² per √Hz: the model alone then
    /// carries the velocity, and its error is no longer corrected every ping.
    pub model_only_accel_noise: f64,
    /// Random walk of the current, m/s per √s.
    pub current_walk: f64,
    /// Random walk of the current while the vehicle turns, as a fraction of |v̂_c| per √rad: the
    /// model error the current absorbs is fixed in BODY and turns with the vehicle.
    pub current_turn_fraction: f64,
    /// Random walk of the gyro bias, rad/s per √s.
    pub gyro_bias_walk: f64,
    /// Random walk of the accelerometer bias, m/s² per √s.
    pub accel_bias_walk: f64,
    /// σ of the model's acceleration in the accelerometer's prediction, m/s² (added to R):
    /// this floor plus [`EkfTuning::accel_model_fraction`] of the predicted acceleration. (Issue
    /// #46 tried adding the process noise's gross σ, or a share of it: the accelerometer's NIS
    /// fell below its bound at 1 m/s, and at a 10 % share one strong-current move lost its
    /// attitude altogether, 2.5 m off — the current estimate absorbs that error, so the model's
    /// acceleration at a hold errs far less than the forces it adds up.)
    pub accel_model_sigma: f64,
    /// Fraction of the predicted acceleration |v̇ + ω × v| taken as its σ (the model's error
    /// is largest when it is asked for the most).
    pub accel_model_fraction: f64,
    /// The accelerometer is fused every this many IMU samples (2: at 50 Hz from 100 Hz): the
    /// model acceleration it is compared with errs slowly, not white, so fusing every sample
    /// would count the same error twice.
    pub accel_every: u64,
    /// The accelerometer is fused only while the predicted acceleration |v̇ + ω × v| is below
    /// this, m/s² …
    pub accel_quasi_static_m_s2: f64,
    /// … and |ω̂| below this, rad/s.
    pub accel_quasi_static_rad_s: f64,
    /// Initial σ of each position axis, m (0.1: a first acoustic fix).
    pub initial_position_m: f64,
    /// Initial σ of roll and pitch, rad (0.005: levelled on the accelerometer at rest, with the
    /// accelerometer bias's ambiguity).
    pub initial_tilt_rad: f64,
    /// Initial σ of heading, rad (0.01: the compass at rest).
    pub initial_heading_rad: f64,
    /// Initial σ of each linear velocity, m/s.
    pub initial_velocity_m_s: f64,
    /// Initial σ of each horizontal current component, m/s (the filter starts at zero current).
    pub initial_current_m_s: f64,
    /// Initial σ of the vertical current, m/s (currents are mostly horizontal).
    pub initial_vertical_current_m_s: f64,
}

impl Default for EkfTuning {
    fn default() -> Self {
        EkfTuning {
            linear_accel_noise: 5e-5,
            hydrodynamic_error_fraction: 0.01,
            thrust_error_fraction: 0.0,
            model_only_accel_noise: 0.02,
            current_walk: 0.002,
            current_turn_fraction: 0.1,
            gyro_bias_walk: 1e-5,
            accel_bias_walk: 1e-5,
            accel_model_sigma: 0.002,
            accel_model_fraction: 0.2,
            accel_every: 2,
            accel_quasi_static_m_s2: 0.2,
            accel_quasi_static_rad_s: 0.2,
            initial_position_m: 0.1,
            initial_tilt_rad: 0.005,
            initial_heading_rad: 0.01,
            initial_velocity_m_s: 0.005,
            initial_current_m_s: 0.3,
            initial_vertical_current_m_s: 0.1,
        }
    }
}

/// What became of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fusion {
    /// Fused; its NIS and dimension.
    Fused {
        /// rᵀ S⁻¹ r.
        nis: f64,
        /// Dimension of the measurement.
        dof: usize,
    },
    /// Rejected by the χ² gate.
    Rejected {
        /// rᵀ S⁻¹ r.
        nis: f64,
        /// Dimension.
        dof: usize,
    },
    /// Used as an input, not a measurement (the gyro: ω̂ is its reading less the bias), and the
    /// rest of its sample (the accelerometer) counted on its own stream.
    Input,
    /// Not used (its sensor is not in the filter's suite, or S was singular).
    Ignored,
}

/// An innovation stream: one per sensor, the IMU's two parts apart (the gyro is the filter's
/// input, counted but with no innovation; the accelerometer is gated and counted on its own, so
/// a maneuver that makes the model's acceleration doubtful does not cost the gyro).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Pressure depth (1).
    Depth,
    /// Gyro (3).
    Gyro,
    /// Accelerometer (3).
    Accel,
    /// Compass (1).
    Compass,
    /// DVL (3).
    Dvl,
    /// USBL (3).
    Usbl,
}

impl Channel {
    /// All, in order.
    pub const ALL: [Channel; 6] = [
        Channel::Depth,
        Channel::Gyro,
        Channel::Accel,
        Channel::Compass,
        Channel::Dvl,
        Channel::Usbl,
    ];
    /// Name in tables and recordings.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Depth => "depth",
            Channel::Gyro => "gyro",
            Channel::Accel => "accel",
            Channel::Compass => "compass",
            Channel::Dvl => "dvl",
            Channel::Usbl => "usbl",
        }
    }
    /// Measurement dimension.
    pub fn dof(self) -> usize {
        match self {
            Channel::Depth | Channel::Compass => 1,
            _ => 3,
        }
    }
    /// The instrument it comes from.
    pub fn sensor(self) -> SensorKind {
        match self {
            Channel::Depth => SensorKind::Depth,
            Channel::Gyro | Channel::Accel => SensorKind::Imu,
            Channel::Compass => SensorKind::Compass,
            Channel::Dvl => SensorKind::Dvl,
            Channel::Usbl => SensorKind::Usbl,
        }
    }
    /// True for the gyro, the filter's input (its samples are counted, it has no NIS).
    pub fn is_input(self) -> bool {
        self == Channel::Gyro
    }
    /// Position in [`Channel::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Seconds without a fused DVL velocity after which the filter dead-reckons on the model alone
/// (and says so through [`Ekf::dead_reckoning_on_model`]).
pub const DVL_STALE_S: f64 = 1.0;

/// Seconds over which a regained DVL is blended back in.
pub const DVL_REENTRY_S: f64 = 2.0;

/// Consecutive gate rejections after which a stream is trusted again: the covariance of the
/// states it sees is inflated until the sample passes (the estimate, not the sensor, was wrong; without this a
/// heading estimate that left the gate would never come back).
pub const REJECTIONS_BEFORE_RESET: u32 = 10;

/// Innovation statistics of one stream.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InnovationStats {
    /// Samples fused.
    pub fused: u64,
    /// Samples rejected by the gate.
    pub rejected: u64,
    /// Σ NIS over fused samples.
    pub nis_sum: f64,
    /// Dimension of the sensor's measurement.
    pub dof: usize,
    /// NIS of the last sample.
    pub last_nis: f64,
    /// Rejections in a row now.
    pub consecutive_rejections: u32,
    /// Times the covariance was inflated after [`REJECTIONS_BEFORE_RESET`] rejections.
    pub resets: u64,
}

impl InnovationStats {
    /// Mean NIS of the fused samples (≈ dof when the filter is consistent).
    pub fn mean_nis(&self) -> f64 {
        if self.fused == 0 {
            f64::NAN
        } else {
            self.nis_sum / self.fused as f64
        }
    }
}

/// Normalised estimation error squared of position, attitude and linear velocity against a
/// true state: e P⁻¹ e per block (each ≈ 3 on average when consistent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nees {
    /// Position (3).
    pub position: f64,
    /// Attitude (3, BODY error angle).
    pub attitude: f64,
    /// Linear velocity (3).
    pub velocity: f64,
}

/// χ²(dof) 99.99 % quantile: the gate.
pub fn chi2_gate(dof: usize) -> f64 {
    match dof {
        1 => 15.137,
        2 => 18.421,
        3 => 21.108,
        6 => 27.856,
        _ => 10.0 * dof as f64,
    }
}
