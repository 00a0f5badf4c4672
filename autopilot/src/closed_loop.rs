//! Lock-step closed loop on simulated time: controller at its rate, the plant in whole RK4 steps
//! of each held command, in one thread, so the same inputs always give the same bits.

use nalgebra::{Vector3, Vector6};
use tether_plant::cable::TetherSpec;
use tether_plant::{Actuation, Environment, Params, SimError, Simulator, State};

use crate::allocation::{Allocation, AllocationMethod, Allocator};
use crate::controller::{ControlInput, Controller, DisturbanceEstimate};
use crate::controller_spec::ControllerSpec;
use crate::navigation::{NavigationSpec, Navigator};
use crate::reference::{HoldMask, Reference};

/// The default plant step of lock-step runs, s: the 100 Hz controller period, which
/// [`tether_plant::simulator::accurate_dt_s`] picks for the thesis vehicle at
/// [`tether_plant::simulator::PLANT_STEP_TOLERANCE`] (step doubling on probe runs: 2.9·10⁻⁵ at 10 ms
/// against the 10⁻⁴ tolerance; a test holds it). The thesis figures move by less than 0.01 s /
/// 0.01 points from the 1 ms step (tested); the real-time simulator keeps 1 kHz.
pub const LOOP_PLANT_DT_S: f64 = 0.01;

/// Rates and allocation of a closed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    /// Plant step, s (default [`LOOP_PLANT_DT_S`]).
    pub plant_dt_s: f64,
    /// Controller rate, Hz (default 100); must divide the plant rate.
    pub controller_rate_hz: f64,
    /// Allocation method (default: the thesis pseudo-inverse).
    pub allocation: AllocationMethod,
    /// The umbilical on the plant, laid from where each run starts (default none: the thesis
    /// experiments have no cable). The controllers are not told of it: to them it is a
    /// disturbance.
    pub tether: Option<TetherSpec>,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            plant_dt_s: LOOP_PLANT_DT_S,
            controller_rate_hz: 100.0,
            allocation: AllocationMethod::Pinv,
            tether: None,
        }
    }
}

/// Invalid loop configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// The plant refused the set-up (dt, initial state).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The umbilical cannot be laid from the start (out of reach, a bad figure).
    #[error("the umbilical: {0}")]
    Tether(#[from] tether_plant::cable::TetherError),
    /// The controller rate is not a whole fraction of the plant rate (or out of range).
    #[error(
        "controller rate {rate_hz} Hz: expected a rate that divides the plant rate {plant_hz} Hz (e.g. 10, 50, 100, 500)"
    )]
    Rate {
        /// Requested controller rate.
        rate_hz: f64,
        /// Plant rate.
        plant_hz: f64,
    },
}

impl LoopConfig {
    /// Plant steps per controller tick.
    pub fn substeps(&self) -> Result<usize, LoopError> {
        let plant_hz = 1.0 / self.plant_dt_s;
        let err = LoopError::Rate {
            rate_hz: self.controller_rate_hz,
            plant_hz,
        };
        if !(self.controller_rate_hz.is_finite()
            && self.controller_rate_hz > 0.0
            && self.plant_dt_s > 0.0)
        {
            return Err(err);
        }
        let n = (plant_hz / self.controller_rate_hz).round();
        if n < 1.0 || (n * self.controller_rate_hz - plant_hz).abs() > 1e-6 * plant_hz {
            return Err(err);
        }
        Ok(n as usize)
    }

    /// Controller period, s.
    pub fn controller_dt_s(&self) -> f64 {
        1.0 / self.controller_rate_hz
    }
}

/// The plant, a controller and the allocator, stepped together.
#[derive(Debug)]
pub struct ClosedLoop {
    sim: Simulator,
    controller: Box<dyn Controller>,
    allocator: Allocator,
    substeps: usize,
    controller_dt_s: f64,
    ticks: u64,
    current_estimate_ned_m_s: Vector3<f64>,
    last: Allocation,
    /// η of the plant state now (Euler angles from its quaternion), kept so a tick and its
    /// observer convert the attitude once.
    eta: Vector6<f64>,
    /// The plant has the allocator's thrusters, so an allocation's τ_achieved is what the plant
    /// would compute from its commands (the plant step is then given the wrench, not F(u) again).
    same_thrusters: bool,
    /// The sensors and the EKF when the loop flies on estimates (`None`: on the truth).
    navigator: Option<Box<Navigator>>,
    /// Ticks whose optimal allocation fell back to redistribution (its solver failed).
    solver_fallbacks: u64,
}

impl ClosedLoop {
    /// A loop around `plant` in `env`, starting at `state`, with a fresh controller from `spec`.
    /// The controller is told the current `current_estimate_ned_m_s` (the thesis feeds the true
    /// nominal current to the model-based PID).
    pub fn new(
        plant: Params,
        env: Environment,
        state: State,
        spec: &ControllerSpec,
        cfg: &LoopConfig,
        current_estimate_ned_m_s: Vector3<f64>,
    ) -> Result<ClosedLoop, LoopError> {
        Self::with_navigator(plant, env, state, spec, cfg, current_estimate_ned_m_s, None)
    }

    /// [`ClosedLoop::new`] flying on (a copy of) `navigator` when one is given, instead of a
    /// new, freshly aligned one: the loops of a study that start from one pose in one water with one seed would
    /// each align the same filter the same way (the six Monte Carlo steps: a third of their
    /// filter ticks), so the first loop's navigator serves them all. `navigator` must be one
    /// built for this start (`spec.navigation`, `state`, `env`); a truth-fed `spec` ignores it.
    pub fn with_navigator(
        plant: Params,
        env: Environment,
        state: State,
        spec: &ControllerSpec,
        cfg: &LoopConfig,
        current_estimate_ned_m_s: Vector3<f64>,
        navigator: Option<&Navigator>,
    ) -> Result<ClosedLoop, LoopError> {
        let mut lp =
            Self::without_navigation(plant, env, state, spec, cfg, current_estimate_ned_m_s)?;
        if spec.navigation.is_ekf() {
            match navigator {
                Some(n) => lp.navigator = Some(Box::new(n.clone())),
                None => lp.navigate(&spec.navigation, &spec.model, spec.navigation.seed),
            }
        }
        Ok(lp)
    }

    fn without_navigation(
        plant: Params,
        env: Environment,
        state: State,
        spec: &ControllerSpec,
        cfg: &LoopConfig,
        current_estimate_ned_m_s: Vector3<f64>,
    ) -> Result<ClosedLoop, LoopError> {
        let substeps = cfg.substeps()?;
        let allocator = Allocator::new(&spec.model, cfg.allocation);
        let last = allocator.allocate(&Vector6::zeros());
        let mut sim = Simulator::new(plant, env, state, cfg.plant_dt_s)?;
        if let Some(t) = &cfg.tether {
            sim.set_tether(Some(t.lay(&state, &env)?));
        }
        Ok(ClosedLoop {
            eta: state.eta(),
            same_thrusters: allocator.actuates_like(sim.params()),
            sim,
            controller: spec.build(),
            allocator,
            substeps,
            controller_dt_s: cfg.controller_dt_s(),
            ticks: 0,
            current_estimate_ned_m_s,
            last,
            navigator: None,
            solver_fallbacks: 0,
        })
    }

    /// Draws the instruments' noise and the filter's initial error again from `seed` (a Monte
    /// Carlo trial's own seed), when the loop flies on estimates; nothing otherwise.
    pub fn reseed_navigation(&mut self, spec: &ControllerSpec, seed: u64) {
        if self.navigator.is_some() {
            self.navigate(&spec.navigation, &spec.model, seed);
        }
    }

    /// From now on the controller flies on what `spec` gives: the truth (nothing changes), or
    /// the EKF's η̂, ν̂ and current estimate from the instruments of `spec.suite`, the filter
    /// predicting with `model` (the controller's copy) and every noise drawn from `seed`.
    pub fn navigate(&mut self, spec: &NavigationSpec, model: &Params, seed: u64) {
        if !spec.is_ekf() {
            self.navigator = None;
            return;
        }
        let t_s = self.t_s();
        let state = *self.sim.state();
        // A vehicle at rest is aligned on first: the filter runs `align_s` on it held there.
        let align = if state.nu == Vector6::zeros() {
            spec.align_s.max(0.0)
        } else {
            0.0
        };
        let start_s = t_s - align;
        let mut nav = Navigator::new(spec, self.sim.params(), model, &state, start_s, seed);
        nav.start(start_s, &state, self.sim.env());
        if align > 0.0 {
            let hold = tether_plant::hold_wrench(
                self.sim.params(),
                &state.eta(),
                &self.sim.env().current_ned_m_s,
            );
            nav.align(t_s, self.controller_dt_s, &hold, &state, self.sim.env());
        }
        self.navigator = Some(Box::new(nav));
    }

    /// The navigator, when the loop flies on estimates.
    pub fn navigator(&self) -> Option<&Navigator> {
        self.navigator.as_deref()
    }
    /// The navigator, to inject outages.
    pub fn navigator_mut(&mut self) -> Option<&mut Navigator> {
        self.navigator.as_deref_mut()
    }

    /// One controller tick: measure, compute τ (+ `extra_tau` in BODY, e.g. the pilot's wrench in
    /// free DoFs), allocate, then hold the commands for the tick's plant steps.
    pub fn tick(
        &mut self,
        reference: &Reference,
        mask: &HoldMask,
        extra_tau: &Vector6<f64>,
    ) -> Result<&Allocation, SimError> {
        let (eta, nu, current_ned_m_s) = match &self.navigator {
            Some(nav) => {
                let ekf = nav.ekf();
                (ekf.eta(), *ekf.nu(), ekf.current_for_control())
            }
            None => (self.eta, self.sim.state().nu, self.current_estimate_ned_m_s),
        };
        let input = ControlInput {
            eta,
            nu,
            reference: *reference,
            current_ned_m_s,
            mask: *mask,
            tau_achieved: (self.ticks > 0).then_some(self.last.tau_achieved),
        };
        let tau = self.controller.update(self.controller_dt_s, &input) + extra_tau;
        if !tau.iter().all(|x| x.is_finite()) {
            return Err(SimError::NonFinite("controller output"));
        }
        self.last = self.allocator.allocate(&tau);
        self.solver_fallbacks += u64::from(self.last.solver_fallback);
        let actuation = if self.same_thrusters {
            Actuation::BodyWrench(self.last.tau_achieved)
        } else {
            Actuation::Thrusters(self.last.u)
        };
        self.sim.advance(&actuation, self.substeps)?;
        self.eta = self.sim.state().eta();
        self.ticks += 1;
        if let Some(nav) = self.navigator.as_deref_mut() {
            let t_s = self.ticks as f64 * self.controller_dt_s;
            nav.tick(
                self.controller_dt_s,
                &self.last.tau_achieved,
                t_s,
                self.sim.state(),
                self.sim.env(),
            );
        }
        Ok(&self.last)
    }

    /// Ticks whose optimal allocation fell back to redistribution because its solver reported
    /// no solution (0 in every run measured; see [`Allocation::solver_fallback`]).
    pub fn solver_fallbacks(&self) -> u64 {
        self.solver_fallbacks
    }

    /// Plant state now.
    pub fn state(&self) -> &State {
        self.sim.state()
    }
    /// η = [x y z φ θ ψ] of the plant state now (NED, rad; ZYX Euler angles, 4.17) — the same
    /// as `state().eta()`, computed once per tick.
    pub fn eta(&self) -> &Vector6<f64> {
        &self.eta
    }
    /// The plant runner.
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }
    /// The plant's umbilical, when it has one.
    pub fn tether(&self) -> Option<&tether_plant::cable::Tether> {
        self.sim.tether()
    }

    /// The water.
    pub fn env(&self) -> &Environment {
        self.sim.env()
    }
    /// Simulated time, s.
    pub fn t_s(&self) -> f64 {
        self.ticks as f64 * self.controller_dt_s
    }
    /// Controller ticks done.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// Controller period, s.
    pub fn controller_dt_s(&self) -> f64 {
        self.controller_dt_s
    }
    /// The last allocation.
    pub fn last_allocation(&self) -> &Allocation {
        &self.last
    }
    /// Changes the water current (NED, m/s) from the next tick on, and what the controller is
    /// told of it.
    pub fn set_current(
        &mut self,
        current_ned_m_s: Vector3<f64>,
        estimate_ned_m_s: Vector3<f64>,
    ) -> Result<(), SimError> {
        self.sim.set_current(current_ned_m_s)?;
        self.current_estimate_ned_m_s = estimate_ned_m_s;
        Ok(())
    }
    /// The controller's disturbance estimate, if it keeps one (model-based-dob).
    pub fn disturbance_estimate(&self) -> Option<DisturbanceEstimate> {
        self.controller.disturbance_estimate()
    }
    /// The controller's last tick from the inside (integrators, feedforward, feedback).
    pub fn controller_internals(&self) -> crate::controller::ControllerInternals {
        self.controller.internals()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_must_divide_the_plant_rate() {
        let mut c = LoopConfig {
            plant_dt_s: 0.001,
            ..LoopConfig::default()
        };
        assert_eq!(c.substeps(), Ok(10));
        c.controller_rate_hz = 1000.0;
        assert_eq!(c.substeps(), Ok(1));
        c.controller_rate_hz = 300.0;
        assert!(c.substeps().is_err());
        c.controller_rate_hz = 2000.0;
        assert!(c.substeps().is_err());
        c.controller_rate_hz = f64::NAN;
        assert!(c.substeps().is_err());
        // The default: one 10 ms step per 100 Hz tick.
        assert_eq!(LoopConfig::default().substeps(), Ok(1));
    }
}
