//! The experiment rigs: the thesis's restrained rig (one DoF free, the vehicle's own terms) and
//! a rig where the linear PID holds the other DoFs, with the simulated sensors' noise.

use nalgebra::{Vector2, Vector3, Vector6};
use serde::Serialize;
use tether_plant::simulator::rk4;
use tether_plant::{Dof, Environment, Params, State};

use super::SysidError;
use crate::closed_loop::{ClosedLoop, LoopConfig};
use crate::controller::ControllerKind;
use crate::controller_spec::ControllerSpec;
use crate::experiments::thesis_eta0;
use crate::reference::{HoldMask, Reference};

/// Sensor noise added to the measurements of the experiments (1σ, Gaussian, seeded).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorNoise {
    /// Linear velocity (DVL-class), m/s.
    pub velocity_m_s: f64,
    /// Angular rate (MEMS gyro), rad/s.
    pub rate_rad_s: f64,
    /// Linear acceleration (MEMS accelerometer), m/s².
    pub accel_m_s2: f64,
    /// Angular acceleration (differentiated gyro), rad/s².
    pub angular_accel_rad_s2: f64,
}

impl SensorNoise {
    /// No noise.
    pub const NONE: SensorNoise = SensorNoise {
        velocity_m_s: 0.0,
        rate_rad_s: 0.0,
        accel_m_s2: 0.0,
        angular_accel_rad_s2: 0.0,
    };
    /// A realistic small-ROV sensor suite: DVL 5 mm/s, gyro 0.005 rad/s, accelerometer
    /// 0.02 m/s², angular acceleration 0.02 rad/s².
    pub const REALISTIC: SensorNoise = SensorNoise {
        velocity_m_s: 0.005,
        rate_rad_s: 0.005,
        accel_m_s2: 0.02,
        angular_accel_rad_s2: 0.02,
    };

    pub(crate) fn velocity(&self, dof: Dof) -> f64 {
        if dof.is_rotation() {
            self.rate_rad_s
        } else {
            self.velocity_m_s
        }
    }
    pub(crate) fn accel(&self, dof: Dof) -> f64 {
        if dof.is_rotation() {
            self.angular_accel_rad_s2
        } else {
            self.accel_m_s2
        }
    }
}

/// Force levels of the static experiments, per DoF (both signs are used): N or N·m.
/// The small levels make the linear term d_ξ visible beside the quadratic one (at 0.02 N·m the
/// linear drag is a third of the roll moment; at 1 N·m a twentieth).
pub fn static_levels(dof: Dof) -> [f64; 6] {
    if dof.is_rotation() {
        [0.02, 0.05, 0.1, 0.25, 0.5, 1.0]
    } else {
        [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
    }
}

/// Amplitude (N or N·m) and angular frequency (rad/s) of the dynamic experiment's force
/// τ = A sin(ωt): fast enough that inertia, not drag, dominates (acceleration amplitude
/// ≈ 1.5 m/s² and ≈ 1 rad/s², 50–75× the accelerometer noise), slow enough for the thrusters,
/// within their reach (40 N of the 113–160 N a translation can get).
pub fn dynamic_excitation(dof: Dof) -> (f64, f64) {
    if dof.is_rotation() {
        (0.3, 3.0)
    } else {
        (40.0, 1.5)
    }
}

/// Seconds each static level runs before its window, and the window, s.
pub const STATIC_SETTLE_S: f64 = 40.0;
/// See [`STATIC_SETTLE_S`].
pub const STATIC_WINDOW_S: f64 = 10.0;

/// How the vehicle is held while one DoF is excited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rig {
    /// The thesis's rig (§5.1): the vehicle restrained to the one DoF ξ. An ideal frictionless
    /// restraint takes every other component of the plant's equation as a reaction, so along ξ
    /// M_ξξ ν̇_ξ = τ_ξ − [C_RB(ν)ν + C_A(ν)ν + D(ν)ν + g(η)]_ξ with ν = ν_ξ e_ξ (the plant's own
    /// M, C, D and g; RK4 at 1 kHz).
    Restrained,
    /// Free-flying, the other five DoFs held at η0 by the linear PID (no rig needed; coupling
    /// through M_RB's m·z_g terms and the held DoFs biases the estimates by a few %).
    Held,
}

/// Error of [`Rig::from_str`](std::str::FromStr).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown rig {0:?} (expected restrained or held)")]
pub struct UnknownRig(pub String);

impl std::str::FromStr for Rig {
    type Err = UnknownRig;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "restrained" => Ok(Rig::Restrained),
            "held" => Ok(Rig::Held),
            _ => Err(UnknownRig(s.to_owned())),
        }
    }
}

/// Identification on estimates: the held rig flies on the navigation filter of `spec` (its
/// process model the a priori `model`), and the experiments measure the filter's ν̂ instead of
/// the truth — what the thesis proposes (§7.3.1) for a vehicle without a rig.
#[derive(Debug, Clone)]
pub struct SysidNavigation {
    /// The filter and its sensors (`--sensors`).
    pub spec: crate::navigation::NavigationSpec,
    /// The a priori model the filter predicts with.
    pub model: Params,
    /// Seed of the sensors' noise.
    pub seed: u64,
}

/// The filter's tuning for identification: the a priori model is what is being corrected, so
/// the filter must not lean on it. Its unexplained linear acceleration is raised from the
/// navigation tuning's 5·10⁻⁵ to 0.05 m/s² per √Hz and its hydrodynamic error to 20 %: v̂ then
/// follows the DVL (ω̂ is the gyro's in any tuning), and the model only bridges the pings. With the
/// navigation tuning, a 10 % damping error of the model showed as a velocity bias the current
/// estimate takes tens of seconds to absorb (X_u 50 % off at the slow static levels).
pub fn identification_tuning(t: crate::navigation::EkfTuning) -> crate::navigation::EkfTuning {
    crate::navigation::EkfTuning {
        linear_accel_noise: 0.05,
        hydrodynamic_error_fraction: 0.2,
        ..t
    }
}

/// Start depth of the held rig on estimates, m.
pub const ESTIMATE_START_DEPTH_M: f64 = 22.0;
/// The seabed under the held rig on estimates, m (NED z).
pub const ESTIMATE_SEABED_DEPTH_M: f64 = 45.0;

pub(crate) fn rig_run(
    rig: Rig,
    plant: &Params,
    dof: Dof,
    seconds: f64,
    nav: Option<&SysidNavigation>,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    match (rig, nav) {
        (Rig::Held, _) => held_run(plant, dof, seconds, nav, force, sample),
        (Rig::Restrained, None) => restrained_run(plant, dof, seconds, force, sample),
        (Rig::Restrained, Some(_)) => Err(SysidError::RigWithoutNavigation),
    }
}

/// ν̇_ξ on the restrained rig at (x_ξ, ν_ξ) under τ_ξ = `applied` + g_ξ(η) (the a priori
/// compensation of 5.8, so the net excitation is `applied`).
fn restrained_accel(plant: &Params, i: usize, x: f64, v: f64, applied: f64) -> f64 {
    use tether_plant::model::{coriolis_force, damping_force};
    let mut eta = thesis_eta0();
    eta[i] += x;
    let mut nu = Vector6::zeros();
    nu[i] = v;
    let g = plant.hydrostatics().restoring_euler(eta[3], eta[4]);
    let rest = coriolis_force(plant.m_rb(), &nu)
        + coriolis_force(plant.m_a(), &nu)
        + damping_force(plant.linear_damping(), plant.quadratic_damping(), &nu)
        + g;
    let tau = applied + g[i];
    (tau - rest[i]) / plant.m()[(i, i)]
}

fn restrained_run(
    plant: &Params,
    dof: Dof,
    seconds: f64,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    let i = dof.index();
    let cfg = LoopConfig::default();
    let substeps = cfg.substeps()?;
    let h = cfg.plant_dt_s;
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    // (x_ξ, ν_ξ): the rig's one degree of freedom, integrated by the plant's RK4.
    let mut xv = Vector2::new(0.0_f64, 0.0_f64);
    for k in 0..ticks {
        let t = k as f64 * cfg.controller_dt_s();
        let f = force(t);
        for _ in 0..substeps {
            xv = rk4(xv, h, |s| {
                Vector2::new(s[1], restrained_accel(plant, i, s[0], s[1], f))
            });
        }
        let (x, v) = (xv[0], xv[1]);
        if !(x.is_finite() && v.is_finite()) {
            return Err(SysidError::Sim(tether_plant::SimError::NonFinite(
                "restrained rig",
            )));
        }
        let mut eta = thesis_eta0();
        eta[i] += x;
        let mut nu = Vector6::zeros();
        nu[i] = v;
        sample(
            (k + 1) as f64 * cfg.controller_dt_s(),
            &State::from_eta(&eta, &nu),
            f,
        );
    }
    Ok(())
}

/// A known force τ_ξ applied in one DoF while the linear PID holds the others at η0, gravity and
/// buoyancy compensated with the a priori W, B, r_g (so y = τ − g of 5.8 is the applied force).
fn held_run(
    plant: &Params,
    dof: Dof,
    seconds: f64,
    nav: Option<&SysidNavigation>,
    force: &mut dyn FnMut(f64) -> f64,
    sample: &mut dyn FnMut(f64, &State, f64),
) -> Result<(), SysidError> {
    let i = dof.index();
    let mut mask = [true; 6];
    mask[i] = false;
    let mask = HoldMask(mask);
    let spec = ControllerSpec {
        model: plant.clone(),
        // On estimates the thesis's linear PID lets the held pitch limit-cycle at the fast
        // surge levels (the Munk moment against the estimate's noise: 0.80 ± 0.09 m/s at
        // 20 N instead of 0.97); sliding mode holds them (0.970 ± 0.00002).
        ..ControllerSpec::thesis(if nav.is_some() {
            ControllerKind::SlidingMode
        } else {
            ControllerKind::Linear
        })
    };
    let cfg = LoopConfig::default();
    // On estimates the rig starts mid-water (the DVL keeps its lock over the static levels'
    // travel: ±16 m in heave, between 6 m and 38 m depth over the 45 m seabed).
    let mut eta0 = thesis_eta0();
    if nav.is_some() {
        eta0[2] = ESTIMATE_START_DEPTH_M;
    }
    let mut lp = ClosedLoop::new(
        plant.clone(),
        Environment::still(),
        State::at_rest(&eta0),
        &spec,
        &cfg,
        Vector3::zeros(),
    )?;
    if let Some(n) = nav {
        lp.navigate(&n.spec, &n.model, n.seed ^ ((i as u64 + 1) << 40));
    }
    let hold = Reference::hold(eta0);
    let ticks = (seconds * cfg.controller_rate_hz).round() as usize;
    for _ in 0..ticks {
        let t = lp.t_s();
        let rot = lp.state().ned_from_body.to_rotation_matrix();
        let g = plant.hydrostatics().restoring(&rot);
        let f = force(t);
        let mut extra = Vector6::zeros();
        extra[i] = f + g[i];
        lp.tick(&hold, &mask, &extra)?;
        match lp.navigator() {
            Some(n) => sample(lp.t_s(), &n.ekf().state(), f),
            None => sample(lp.t_s(), lp.state(), f),
        }
    }
    Ok(())
}
