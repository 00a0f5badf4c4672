//! Sensor models: what a BlueROV2 Heavy's instruments report of the true state.
//!
//! [`SensorBank::sample`] is called once per control tick with the true state; each fitted
//! sensor that is due takes a reading (true value + its per-dive constant bias + white noise
//! from the bank's seeded ChaCha8 generator), and readings are delivered when their latency has
//! passed, stamped with the time they were *taken*. No threads, no clocks: the same suite, seed
//! and states give the same samples bit for bit. Sensors are sampled on the tick grid (a 5.5 Hz
//! DVL pings at the first 100 Hz tick after it is due).
//!
//! Measurement equations (true state p, R = R_b^n(q), ν = [v; ω], NED current irrelevant here):
//! - depth: z_d = p_z + b_d + n
//! - IMU: ω_m = ω + b_g + n, f_m = (v̇ + ω × v) − Rᵀ [0, 0, g]ᵀ + b_a + n (specific force, v̇
//!   the tick's mean body acceleration)
//! - compass: ψ_m = heading of the level-frame field [H cos ψ, −H sin ψ] + b_hi (hard iron,
//!   body-fixed), + n
//! - DVL: v_m = (1 + s) v + n while bottom lock holds (altitude h = seabed − p_z within range,
//!   speed over ground below the limit); its ping rate follows the altitude
//!   ([`suite::dvl_ping_rate_hz`])
//! - The acoustic position fix ([`acoustic`]: a USBL, or an SBL such as Water Linked's
//!   Underwater GPS G2): p_m = p + n, σ per axis growing with the range |p − p_topside|
//!   (USBL: max(floor, k r); SBL: max(floor, r √(ε_r² + sin² ε_θ))), delivered `latency_s` late.
//!   The EKF takes either as the one position channel, [`SensorKind::Usbl`].

pub mod acoustic;
mod per_sensor;
mod suite;

use nalgebra::{Vector2, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

pub use acoustic::UsblSpec;
pub use per_sensor::PerSensor;
pub use suite::{
    CompassSpec, DepthSpec, DvlSpec, ImuSpec, SUITE_NAMES, SensorSuite, SensorsError,
    dvl_ping_rate_hz,
};

use crate::simulator::{Environment, State};

/// Readings in flight per sensor (latency × rate must stay below this).
pub const PENDING: usize = 4;

/// The instruments, in a fixed order (recordings and tables list them so; values per
/// instrument are a [`PerSensor`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SensorKind {
    /// Pressure depth (Bar30).
    Depth,
    /// Gyro and accelerometer of the flight controller.
    Imu,
    /// Magnetic heading.
    Compass,
    /// Doppler velocity log (DVL A50 class).
    Dvl,
    /// The acoustic position fix: a USBL or an SBL ([`acoustic::PositionFix`]); the suite
    /// says which (`SensorSuite::position_fix`).
    Usbl,
}

impl SensorKind {
    /// All kinds in order.
    pub const ALL: [SensorKind; 5] = [
        SensorKind::Depth,
        SensorKind::Imu,
        SensorKind::Compass,
        SensorKind::Dvl,
        SensorKind::Usbl,
    ];
    /// Name in files, flags and recordings.
    pub const fn name(self) -> &'static str {
        match self {
            SensorKind::Depth => "depth",
            SensorKind::Imu => "imu",
            SensorKind::Compass => "compass",
            SensorKind::Dvl => "dvl",
            SensorKind::Usbl => "usbl",
        }
    }
    /// The kind of a name.
    pub fn parse(name: &str) -> Option<SensorKind> {
        SensorKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// What an instrument reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// Depth, m (NED z).
    Depth {
        /// m.
        depth_m: f64,
    },
    /// Body rates and specific force in BODY.
    Imu {
        /// ω_m, rad/s.
        gyro_rad_s: Vector3<f64>,
        /// f_m, m/s².
        specific_force_m_s2: Vector3<f64>,
    },
    /// Magnetic heading, rad.
    Compass {
        /// ψ_m, rad in (−π, π].
        heading_rad: f64,
    },
    /// Velocity over ground in BODY and altitude, with bottom lock.
    Dvl {
        /// v_m, m/s.
        velocity_body_m_s: Vector3<f64>,
        /// Altitude above the seabed, m.
        altitude_m: f64,
    },
    /// Position fix in NED with the fix's own σ per axis (as acoustic boxes report it).
    Usbl {
        /// p_m, m.
        position_ned_m: Vector3<f64>,
        /// σ per axis, m.
        sigma_m: f64,
    },
}

impl Reading {
    /// The instrument.
    pub fn kind(&self) -> SensorKind {
        match self {
            Reading::Depth { .. } => SensorKind::Depth,
            Reading::Imu { .. } => SensorKind::Imu,
            Reading::Compass { .. } => SensorKind::Compass,
            Reading::Dvl { .. } => SensorKind::Dvl,
            Reading::Usbl { .. } => SensorKind::Usbl,
        }
    }
}

/// A reading and when it was taken (simulated time, s); it arrives `latency_s` later.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// When the instrument measured, s.
    pub taken_s: f64,
    /// What it measured.
    pub reading: Reading,
}

/// Up to all sensors' deliveries of one tick, without allocating.
#[derive(Debug, Clone, Copy)]
pub struct Samples {
    buf: [Sample; SensorKind::ALL.len() * PENDING],
    len: usize,
}

impl Samples {
    fn new() -> Samples {
        Samples {
            buf: [Sample {
                taken_s: 0.0,
                reading: Reading::Depth { depth_m: 0.0 },
            }; SensorKind::ALL.len() * PENDING],
            len: 0,
        }
    }
    fn push(&mut self, s: Sample) {
        if self.len < self.buf.len() {
            self.buf[self.len] = s;
            self.len += 1;
        }
    }
    /// The samples, in sensor order, oldest first per sensor.
    pub fn as_slice(&self) -> &[Sample] {
        &self.buf[..self.len]
    }
}

/// One instrument's state as the topside sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorHealth {
    /// Fitted in the suite.
    pub fitted: bool,
    /// Readings delivered.
    pub delivered: u64,
    /// Readings lost (dropout, outage, or no bottom lock).
    pub lost: u64,
    /// When the last delivered reading was taken, s.
    pub last_taken_s: Option<f64>,
    /// In an injected outage now.
    pub in_outage: bool,
    /// The DVL's bottom lock at its last ping (None for other sensors or before the first).
    pub bottom_lock: Option<bool>,
}

/// Per-dive constant errors, drawn once from the seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorBiases {
    /// b_d, m.
    pub depth_m: f64,
    /// b_g, rad/s.
    pub gyro_rad_s: Vector3<f64>,
    /// b_a, m/s².
    pub accel_m_s2: Vector3<f64>,
    /// Hard-iron residual in the body's horizontal plane, µT.
    pub hard_iron_ut: Vector2<f64>,
    /// The DVL's scale-factor error s (v_m = (1 + s) v + n).
    pub dvl_scale: f64,
}

/// The seabed when the environment has none set: 30 m deep, 20 m below the thesis's 10 m start
/// (the DVL A50 locks from 0.05 to 50 m altitude). The plant does not collide with it.
pub const DEFAULT_SEABED_DEPTH_M: f64 = 30.0;

/// The vehicle's instruments, sampled on the control tick.
#[derive(Debug, Clone)]
pub struct SensorBank {
    suite: SensorSuite,
    rng: ChaCha8Rng,
    gravity_m_s2: f64,
    biases: SensorBiases,
    next_due_s: PerSensor<f64>,
    pending: PerSensor<[Option<Sample>; PENDING]>,
    outage_s: PerSensor<(f64, f64)>,
    health: PerSensor<SensorHealth>,
    last_nu: Option<(f64, Vector6<f64>)>,
    seabed_depth_m: f64,
}

/// A white-noise draw N(0, σ²).
fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    let z: f64 = rng.sample(StandardNormal);
    sigma * z
}

fn gauss3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gauss(rng, sigma), gauss(rng, sigma), gauss(rng, sigma))
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

impl SensorBank {
    /// The instruments of `suite` on a vehicle whose gravity is `gravity_m_s2` (W/m), their
    /// biases and noise drawn from `seed`.
    pub fn new(suite: SensorSuite, gravity_m_s2: f64, seed: u64) -> SensorBank {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7365_6e73_6f72_7321);
        let z = |s: Option<f64>| s.unwrap_or(0.0);
        let depth_m = gauss(&mut rng, z(suite.depth.map(|s| s.bias_m)));
        let gyro_rad_s = gauss3(&mut rng, z(suite.imu.map(|s| s.gyro_bias_rad_s)));
        let accel_m_s2 = gauss3(&mut rng, z(suite.imu.map(|s| s.accel_bias_m_s2)));
        let alpha = rng.random_range(0.0..std::f64::consts::TAU);
        let hard_iron_ut =
            Vector2::new(alpha.cos(), alpha.sin()) * z(suite.compass.map(|s| s.hard_iron_ut));
        let dvl_scale = gauss(&mut rng, z(suite.dvl.map(|s| s.scale_error)));
        let health = PerSensor::from_fn(|k| SensorHealth {
            fitted: suite.has(k),
            ..SensorHealth::default()
        });
        SensorBank {
            suite,
            rng,
            gravity_m_s2,
            biases: SensorBiases {
                depth_m,
                gyro_rad_s,
                accel_m_s2,
                hard_iron_ut,
                dvl_scale,
            },
            next_due_s: PerSensor::splat(0.0),
            pending: PerSensor::splat([None; PENDING]),
            outage_s: PerSensor::splat((0.0, 0.0)),
            health,
            last_nu: None,
            seabed_depth_m: DEFAULT_SEABED_DEPTH_M,
        }
    }

    /// The seabed depth used when the environment sets none, m (default
    /// [`DEFAULT_SEABED_DEPTH_M`]).
    pub fn set_default_seabed_depth(&mut self, depth_m: f64) {
        self.seabed_depth_m = depth_m;
    }

    /// Starts every instrument's schedule at `t_s` (default 0): the first readings are taken
    /// then.
    pub fn start_at(&mut self, t_s: f64) {
        self.next_due_s = PerSensor::splat(t_s);
    }

    /// The suite.
    pub fn suite(&self) -> &SensorSuite {
        &self.suite
    }
    /// The per-dive biases drawn (for tests and the recording's truth).
    pub fn biases(&self) -> &SensorBiases {
        &self.biases
    }
    /// Each instrument's health.
    pub fn health(&self) -> &PerSensor<SensorHealth> {
        &self.health
    }

    /// The instrument delivers nothing from `from_s` for `duration_s` (an acoustic shadow, a
    /// lost lock, a cable fault). Readings already in flight still arrive.
    pub fn set_outage(&mut self, kind: SensorKind, from_s: f64, duration_s: f64) {
        self.outage_s[kind] = (from_s, from_s + duration_s.max(0.0));
    }

    fn in_outage(&self, kind: SensorKind, t_s: f64) -> bool {
        let (a, b) = self.outage_s[kind];
        t_s >= a && t_s < b
    }

    /// One tick at time `t_s` with the true `state` in `env`: the readings due now are taken,
    /// and the readings whose latency has passed are returned.
    pub fn sample(&mut self, t_s: f64, state: &State, env: &Environment) -> Samples {
        const EPS: f64 = 1e-9;
        // The tick's mean body acceleration, from the previous tick's ν.
        let nu_dot = match self.last_nu {
            Some((t0, nu0)) if t_s > t0 => (state.nu - nu0) / (t_s - t0),
            _ => Vector6::zeros(),
        };
        self.last_nu = Some((t_s, state.nu));
        for kind in SensorKind::ALL {
            let i = kind;
            self.health[i].in_outage = self.in_outage(kind, t_s);
            if !self.suite.has(kind) || t_s + EPS < self.next_due_s[i] {
                continue;
            }
            let (reading, period_s, dropout) = self.take(kind, state, env, &nu_dot);
            self.next_due_s[i] = self.next_due_s[i].max(t_s - period_s) + period_s;
            let lost = self.health[i].in_outage || self.rng.random::<f64>() < dropout;
            match reading {
                Some(r) if !lost => {
                    if let Some(slot) = self.pending[i].iter_mut().find(|s| s.is_none()) {
                        *slot = Some(Sample {
                            taken_s: t_s,
                            reading: r,
                        });
                    } else {
                        self.health[i].lost += 1;
                    }
                }
                _ => self.health[i].lost += 1,
            }
        }
        let mut out = Samples::new();
        for kind in SensorKind::ALL {
            let i = kind;
            let latency = self.latency_s(kind);
            // Oldest first.
            self.pending[i].sort_by(|a, b| match (a, b) {
                (Some(a), Some(b)) => a.taken_s.total_cmp(&b.taken_s),
                (Some(_), None) => std::cmp::Ordering::Less,
                (None, Some(_)) => std::cmp::Ordering::Greater,
                (None, None) => std::cmp::Ordering::Equal,
            });
            for slot in self.pending[i].iter_mut() {
                if let Some(s) = *slot
                    && s.taken_s + latency <= t_s + EPS
                {
                    out.push(s);
                    self.health[i].delivered += 1;
                    self.health[i].last_taken_s = Some(s.taken_s);
                    *slot = None;
                }
            }
        }
        out
    }

    fn latency_s(&self, kind: SensorKind) -> f64 {
        let s = &self.suite;
        match kind {
            SensorKind::Depth => s.depth.map_or(0.0, |x| x.latency_s),
            SensorKind::Imu => s.imu.map_or(0.0, |x| x.latency_s),
            SensorKind::Compass => s.compass.map_or(0.0, |x| x.latency_s),
            SensorKind::Dvl => s.dvl.map_or(0.0, |x| x.latency_s),
            SensorKind::Usbl => s.position_fix().map_or(0.0, |x| x.latency_s()),
        }
    }

    /// One reading of a fitted sensor (None: no bottom lock), its period until the next, and
    /// its dropout fraction.
    fn take(
        &mut self,
        kind: SensorKind,
        state: &State,
        env: &Environment,
        nu_dot: &Vector6<f64>,
    ) -> (Option<Reading>, f64, f64) {
        let p = state.position_ned_m;
        let b = self.biases;
        let rng = &mut self.rng;
        match kind {
            SensorKind::Depth => {
                let Some(s) = self.suite.depth else {
                    return (None, f64::INFINITY, 0.0);
                };
                let depth_m = p.z + b.depth_m + gauss(rng, s.noise_m);
                (Some(Reading::Depth { depth_m }), 1.0 / s.rate_hz, s.dropout)
            }
            SensorKind::Imu => {
                let Some(s) = self.suite.imu else {
                    return (None, f64::INFINITY, 0.0);
                };
                let v = Vector3::new(state.nu[0], state.nu[1], state.nu[2]);
                let w = Vector3::new(state.nu[3], state.nu[4], state.nu[5]);
                let v_dot = Vector3::new(nu_dot[0], nu_dot[1], nu_dot[2]);
                let g_body = state.ned_from_body.inverse_transform_vector(&Vector3::new(
                    0.0,
                    0.0,
                    self.gravity_m_s2,
                ));
                let f = v_dot + w.cross(&v) - g_body;
                let gyro_rad_s = w + b.gyro_rad_s + gauss3(rng, s.gyro_noise_rad_s);
                let specific_force_m_s2 = f + b.accel_m_s2 + gauss3(rng, s.accel_noise_m_s2);
                (
                    Some(Reading::Imu {
                        gyro_rad_s,
                        specific_force_m_s2,
                    }),
                    1.0 / s.rate_hz,
                    s.dropout,
                )
            }
            SensorKind::Compass => {
                let Some(s) = self.suite.compass else {
                    return (None, f64::INFINITY, 0.0);
                };
                let psi = state.eta()[5];
                // The field in the heading frame (x forward, y starboard, level).
                let h = Vector2::new(
                    s.field_horizontal_ut * psi.cos(),
                    -s.field_horizontal_ut * psi.sin(),
                ) + b.hard_iron_ut;
                let heading_rad = wrap_pi((-h.y).atan2(h.x) + gauss(rng, s.noise_rad));
                (
                    Some(Reading::Compass { heading_rad }),
                    1.0 / s.rate_hz,
                    s.dropout,
                )
            }
            SensorKind::Dvl => {
                let Some(s) = self.suite.dvl else {
                    return (None, f64::INFINITY, 0.0);
                };
                let seabed = env.seabed_depth_m.unwrap_or(self.seabed_depth_m);
                let altitude_m = seabed - p.z;
                let v = Vector3::new(state.nu[0], state.nu[1], state.nu[2]);
                let lock = altitude_m >= s.min_altitude_m
                    && altitude_m <= s.max_altitude_m
                    && v.norm() <= s.max_speed_m_s;
                self.health[SensorKind::Dvl].bottom_lock = Some(lock);
                let period = 1.0 / dvl_ping_rate_hz(altitude_m.max(0.0));
                if !lock {
                    return (None, period, s.dropout);
                }
                let velocity_body_m_s = v * (1.0 + b.dvl_scale) + gauss3(rng, s.noise_m_s);
                (
                    Some(Reading::Dvl {
                        velocity_body_m_s,
                        altitude_m,
                    }),
                    period,
                    s.dropout,
                )
            }
            SensorKind::Usbl => {
                let Some(fix) = self.suite.position_fix() else {
                    return (None, f64::INFINITY, 0.0);
                };
                let sigma_m = fix.sigma_m(&p);
                let position_ned_m = p + gauss3(rng, sigma_m);
                (
                    Some(Reading::Usbl {
                        position_ned_m,
                        sigma_m,
                    }),
                    1.0 / fix.rate_hz(),
                    fix.dropout(),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests;
