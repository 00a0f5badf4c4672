//! Navigation: what the autopilot flies on. `truth` is the simulator's state (the thesis's
//! experiments); `ekf` is [`ekf::Ekf`] fed by a [`SensorBank`] of the vehicle's instruments, as
//! on a real ROV's topside computer.

pub mod ekf;
pub mod topside;

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use tether_plant::sensors::{PerSensor, Sample, SensorBank, SensorKind, SensorSuite};
use tether_plant::{Environment, Params, State};

pub use ekf::{Ekf, EkfTuning, Fusion, InnovationStats, Nees};
pub use topside::{NavChange, NavChanges, NavStatus, TopsideNavigator};

/// What the autopilot is fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NavigationKind {
    /// The simulator's true η and ν (today's behaviour, bit for bit).
    #[default]
    Truth,
    /// The EKF's estimate from the sensor suite.
    Ekf,
}

impl NavigationKind {
    /// Name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            NavigationKind::Truth => "truth",
            NavigationKind::Ekf => "ekf",
        }
    }
    /// The kind of a name.
    pub fn parse(name: &str) -> Option<NavigationKind> {
        match name {
            "truth" => Some(NavigationKind::Truth),
            "ekf" => Some(NavigationKind::Ekf),
            _ => None,
        }
    }
}

/// How a run navigates: the filter, the suite, its tuning and the seed of the sensors' noise.
#[derive(Debug, Clone, PartialEq)]
pub struct NavigationSpec {
    /// Truth or the EKF.
    pub kind: NavigationKind,
    /// The instruments (ignored for `truth`).
    pub suite: SensorSuite,
    /// The filter's noise model.
    pub tuning: EkfTuning,
    /// Seed of the instruments' noise and biases and of the filter's initial error (a Monte
    /// Carlo trial replaces it with its own trial seed).
    pub seed: u64,
    /// Seconds the filter runs on the vehicle held at rest at its start pose before a run
    /// begins ([`Navigator::align`]), as a pilot holds station before a maneuver: without it
    /// every run would start with the first fix's 0.1 m error. 0: none.
    pub align_s: f64,
    /// Depth of the seabed the DVL locks on when the environment sets none, m.
    pub seabed_depth_m: f64,
}

/// The default alignment, s: the filter's position σ is within 10 % of its steady value by
/// then (USBL at 1 Hz, σ 0.1 m).
pub const DEFAULT_ALIGN_S: f64 = 30.0;

/// Invalid navigation set-up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NavigationError {
    /// The EKF needs sensors.
    #[error(
        "navigation ekf with the sensor suite `{0}`: the EKF needs sensors (the full or no-position suite, or a sensors file)"
    )]
    NoSensors(String),
    /// A suite the EKF cannot navigate with.
    #[error("navigation ekf with the sensor suite `{suite}`: {reason}")]
    Unusable {
        /// Suite name.
        suite: String,
        /// What is missing.
        reason: &'static str,
    },
}

impl NavigationSpec {
    /// Truth navigation (no sensors).
    pub fn truth() -> NavigationSpec {
        NavigationSpec {
            kind: NavigationKind::Truth,
            suite: SensorSuite::truth(),
            tuning: EkfTuning::default(),
            seed: 1,
            align_s: 0.0,
            seabed_depth_m: tether_plant::sensors::DEFAULT_SEABED_DEPTH_M,
        }
    }
    /// The EKF on `suite`, checked: it needs an IMU (attitude and rates), a depth sensor and a
    /// heading reference at least.
    pub fn ekf(suite: SensorSuite) -> Result<NavigationSpec, NavigationError> {
        if suite.is_truth() {
            return Err(NavigationError::NoSensors(suite.name));
        }
        for (kind, reason) in [
            (
                SensorKind::Imu,
                "no IMU: the EKF needs body rates and the gravity vector",
            ),
            (
                SensorKind::Depth,
                "no depth sensor: depth is unobservable without one",
            ),
            (
                SensorKind::Compass,
                "no compass: heading is unobservable without one",
            ),
        ] {
            if !suite.has(kind) {
                return Err(NavigationError::Unusable {
                    suite: suite.name,
                    reason,
                });
            }
        }
        Ok(NavigationSpec {
            kind: NavigationKind::Ekf,
            suite,
            tuning: EkfTuning::default(),
            seed: 1,
            align_s: DEFAULT_ALIGN_S,
            seabed_depth_m: tether_plant::sensors::DEFAULT_SEABED_DEPTH_M,
        })
    }
    /// True for the EKF.
    pub fn is_ekf(&self) -> bool {
        self.kind == NavigationKind::Ekf
    }
    /// The suite's name, or `truth`.
    pub fn label(&self) -> String {
        match self.kind {
            NavigationKind::Truth => "truth".to_owned(),
            NavigationKind::Ekf => format!("ekf/{}", self.suite.name),
        }
    }
}

/// The instruments and the filter, stepped each control tick of a lock-step run.
#[derive(Debug, Clone)]
pub struct Navigator {
    bank: SensorBank,
    ekf: Ekf,
    /// The newest sample of each instrument delivered at the last tick.
    delivered: PerSensor<Option<Sample>>,
}

impl Navigator {
    /// Sensors of `spec.suite` on the vehicle `plant` and an EKF on the controller's `model`,
    /// started at time `t_s` from the true state perturbed by the filter's initial σ (as after
    /// its alignment at the start of a run), all noise from `seed`.
    pub fn new(
        spec: &NavigationSpec,
        plant: &Params,
        model: &Params,
        truth: &State,
        t_s: f64,
        seed: u64,
    ) -> Navigator {
        let mut bank = SensorBank::new(spec.suite.clone(), plant.gravity_m_s2(), seed);
        bank.start_at(t_s);
        bank.set_default_seabed_depth(spec.seabed_depth_m);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6e61_7669_6761_7465);
        let mut n = |s: f64| -> f64 {
            let z: f64 = StandardNormal.sample(&mut rng);
            s * z
        };
        let t = &spec.tuning;
        let p = truth.position_ned_m
            + Vector3::new(
                n(t.initial_position_m),
                n(t.initial_position_m),
                n(t.initial_position_m),
            );
        let dth = Vector3::new(
            n(t.initial_tilt_rad),
            n(t.initial_tilt_rad),
            n(t.initial_heading_rad),
        );
        let mut nu = truth.nu;
        for i in 0..3 {
            nu[i] += n(t.initial_velocity_m_s);
        }
        // q = q̂ ⊗ Exp(δθ): the guess is the truth turned back by δθ.
        let q = truth.ned_from_body * UnitQuaternion::from_scaled_axis(-dth);
        let guess = State {
            position_ned_m: p,
            ned_from_body: q,
            nu,
        };
        Navigator {
            bank,
            ekf: Ekf::new(model.clone(), spec.suite.clone(), spec.tuning, &guess, t_s),
            delivered: PerSensor::default(),
        }
    }

    /// One control tick: the filter predicts over `dt_s` under the commanded wrench `tau`, then
    /// fuses what the instruments deliver at `t_s` from the `truth` in `env`.
    pub fn tick(
        &mut self,
        dt_s: f64,
        tau: &Vector6<f64>,
        t_s: f64,
        truth: &State,
        env: &Environment,
    ) {
        self.ekf.predict(dt_s, tau);
        let samples = self.bank.sample(t_s, truth, env);
        self.delivered = PerSensor::default();
        for s in samples.as_slice() {
            // The outcome is counted in the filter's statistics.
            let _fusion = self.ekf.update(s);
            self.delivered[s.reading.kind()] = Some(*s);
        }
    }

    /// The newest sample of each instrument delivered at the last tick.
    pub fn delivered(&self) -> &PerSensor<Option<Sample>> {
        &self.delivered
    }

    /// Age of each instrument's newest sample at `t_s`, s (None: not fitted or none yet).
    pub fn sample_ages(&self, t_s: f64) -> PerSensor<Option<f64>> {
        self.bank
            .health()
            .map(|_, h| h.last_taken_s.map(|x| t_s - x))
    }

    /// Runs the filter from its start time to `until_s` on a vehicle held at rest at `truth`
    /// (ν = 0) by `hold_tau` (the wrench that holds it there in `env`, which the topside would
    /// have commanded): the instruments see it still, the filter converges.
    pub fn align(
        &mut self,
        until_s: f64,
        dt_s: f64,
        hold_tau: &Vector6<f64>,
        truth: &State,
        env: &Environment,
    ) {
        // The topside knows it is holding the vehicle still with `hold_tau`: the current that
        // explains that thrust is the filter's first guess (the model's, ±10 % off).
        // A hold the model cannot explain (no root) leaves the guess at zero.
        let _explained = self.ekf.initialise_current_from_hold(hold_tau);
        let mut t = self.ekf.t_s();
        while t + dt_s <= until_s + 1e-9 {
            t += dt_s;
            self.tick(dt_s, hold_tau, t, truth, env);
        }
    }

    /// Fuses the samples delivered at the start (`t_s`, before the first tick).
    pub fn start(&mut self, t_s: f64, truth: &State, env: &Environment) {
        let samples = self.bank.sample(t_s, truth, env);
        for s in samples.as_slice() {
            let _fusion = self.ekf.update(s);
        }
    }

    /// The filter.
    pub fn ekf(&self) -> &Ekf {
        &self.ekf
    }
    /// The instruments.
    pub fn bank(&self) -> &SensorBank {
        &self.bank
    }
    /// Injects an outage of one instrument.
    pub fn set_outage(&mut self, kind: SensorKind, from_s: f64, duration_s: f64) {
        self.bank.set_outage(kind, from_s, duration_s);
    }
}

#[cfg(test)]
mod tests;
