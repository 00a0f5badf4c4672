//! [`ControllerSpec`]: everything needed to build one of the four controllers — the thesis's
//! linear and model-based PIDs ([`crate::controller`]) and the robust sliding mode and
//! observer-aided PID ([`crate::robust`]). It sits beside both so that neither imports the other
//! for it.

use tether_plant::Params;

use crate::controller::{
    AntiWindup, Controller, ControllerKind, DEFAULT_LAMBDA, Derivative, LinearPid, ModelBasedPid,
    Pid, PidGains,
};

/// Everything needed to build a controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSpec {
    /// Which controller.
    pub kind: ControllerKind,
    /// PID gains.
    pub gains: PidGains,
    /// Derivative form.
    pub derivative: Derivative,
    /// λ of the model-based PID, 1/s (ignored by the linear PID).
    pub lambda: f64,
    /// The model-based controller's own copy of the vehicle model.
    pub model: Params,
    /// Integrator hygiene (the thesis: none; the robust controllers: conditional).
    pub anti_windup: AntiWindup,
    /// Gains and boundary layer of `sliding-mode`.
    pub smc: crate::robust::SmcGains,
    /// Observer gain L of `model-based-dob`, 1/s.
    pub observer_gain: f64,
    /// What the controller flies on: the truth (the thesis) or the EKF's estimate from a
    /// sensor suite. Every loop built from this spec navigates so.
    pub navigation: crate::navigation::NavigationSpec,
}

impl ControllerSpec {
    /// The thesis configuration of `kind`: its gain table, velocity derivative, λ = 1 and the
    /// nominal thesis vehicle as the model (the robust controllers: their defaults, with the
    /// model-based PID's gains where they use them, and conditional anti-windup).
    pub fn thesis(kind: ControllerKind) -> ControllerSpec {
        ControllerSpec {
            kind,
            gains: match kind {
                ControllerKind::Linear => PidGains::THESIS_LINEAR,
                _ => PidGains::THESIS_MODEL_BASED,
            },
            derivative: Derivative::Velocity,
            lambda: DEFAULT_LAMBDA,
            model: Params::bluerov2_heavy(),
            anti_windup: if kind.is_thesis() {
                AntiWindup::None
            } else {
                AntiWindup::Conditional
            },
            smc: crate::robust::SmcGains::DEFAULT,
            observer_gain: crate::robust::DEFAULT_OBSERVER_GAIN,
            navigation: crate::navigation::NavigationSpec::truth(),
        }
    }

    /// Builds the controller.
    pub fn build(&self) -> Box<dyn Controller> {
        let pid = Pid::new(self.gains, self.derivative);
        match self.kind {
            ControllerKind::Linear => Box::new(LinearPid::new(pid, self.anti_windup)),
            ControllerKind::ModelBased => Box::new(self.model_based_pid()),
            ControllerKind::SlidingMode => Box::new(crate::robust::SlidingMode::new(
                self.smc,
                self.model.clone(),
                self.anti_windup,
            )),
            ControllerKind::ModelBasedDob => Box::new(crate::robust::ModelBasedDob::new(
                self.model_based_pid(),
                self.observer_gain,
            )),
        }
    }

    /// The model-based PID of this spec (also the core of `model-based-dob`).
    pub fn model_based_pid(&self) -> ModelBasedPid {
        ModelBasedPid::new(
            Pid::new(self.gains, self.derivative),
            self.lambda,
            self.model.clone(),
            self.anti_windup,
        )
    }
}
