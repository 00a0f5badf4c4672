//! The topside autopilot of the console and the mission runner: the mode (see [`crate::modes`]),
//! the targets it captured, a set of controllers to switch between bumplessly, and the
//! allocation. It never sees the plant: it is fed measurements (from a link's telemetry) and a
//! normalised pilot wrench, and returns thruster commands.

use nalgebra::{Vector3, Vector6};
use tether_plant::Params;

use crate::allocation::{Allocation, AllocationMethod, Allocator};
use crate::controller::{ControlInput, Controller, ControllerKind};
use crate::controller_spec::ControllerSpec;
use crate::modes::{Mode, ModeEvent, Refusal, transition};
use crate::reference::{HoldMask, PathReference, Reference};
use crate::sticks::{PilotLimits, PilotStatus, StickTargets};

/// What the autopilot measures each tick (from telemetry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Vehicle time, s.
    pub t_s: f64,
    /// Pose η (NED, m, rad).
    pub eta: Vector6<f64>,
    /// Body velocity ν (m/s, rad/s).
    pub nu: Vector6<f64>,
}

/// A goal for `Goal` mode.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// Step to this pose (as the thesis's step responses).
    Pose(Vector6<f64>),
    /// Follow straight legs from the pose on entry through these waypoints at `speed_m_s`
    /// (thesis path 6.13 style), then hold the last one.
    Waypoints {
        /// Waypoints η (NED, m, rad).
        waypoints: Vec<Vector6<f64>>,
        /// Speed along the legs, m/s.
        speed_m_s: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
enum Target {
    None,
    Hold(Vector6<f64>),
    Path {
        path: PathReference,
        t0_s: f64,
    },
    /// The pilot's holds: targets the sticks move ([`crate::sticks`]).
    Sticks(StickTargets),
}

/// How long a DoF handed back from the controller to the pilot's stick (leaving or switching the
/// pilot's holds) blends from the last commanded wrench to the stick's, s.
pub const BLEND_S: f64 = 0.25;

/// A bumpless hand-over in progress: τ_i = τ_from,i + s (τ_new,i − τ_from,i), s = t / BLEND_S.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Blend {
    from: Vector6<f64>,
    dofs: HoldMask,
    elapsed_s: f64,
}

/// Why the autopilot refused a request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AutopilotError {
    /// The mode transition was refused.
    #[error(transparent)]
    Refused(#[from] Refusal),
    /// A hold or goal needs the vehicle's pose and there is no telemetry.
    #[error("{0} needs telemetry (the vehicle's pose) and there is none")]
    NoTelemetry(Mode),
    /// `Select(Goal)` without a goal: use [`Autopilot::set_goal`].
    #[error("goal mode needs a goal (a pose or waypoints)")]
    NoGoal,
    /// A goal or speed that is not finite (or a non-positive speed).
    #[error("invalid goal: {0}")]
    InvalidGoal(&'static str),
    /// No controller with that index.
    #[error("no controller number {0}")]
    NoController(usize),
}

/// Mode, targets, controllers and allocation.
#[derive(Debug)]
pub struct Autopilot {
    controllers: Vec<Box<dyn Controller>>,
    active: usize,
    /// Rights the vehicle in the pilot's holds while it is upset (the thesis model-based PID,
    /// on the active controller's model): the sliding mode keeps a spinning vehicle rolled
    /// over in a coning motion (tests/pilot_modes.rs), the thesis PID levels it.
    recovery: Box<dyn Controller>,
    recovering: bool,
    allocator: Allocator,
    mode: Mode,
    target: Target,
    /// Largest pure wrench per DoF the thrusters can give (full stick in Manual), N / N·m.
    wrench_max: Vector6<f64>,
    current_estimate_ned_m_s: Vector3<f64>,
    last_input: Option<ControlInput>,
    /// The controller's last output (held between ticks for the pilot's fast path).
    controller_tau: Vector6<f64>,
    pilot_tau: Vector6<f64>,
    last: Allocation,
    blend: Option<Blend>,
    /// The vehicle flies stabilise and depth hold itself (ArduSub's STABILIZE and ALT_HOLD over
    /// MAVLink): this side then passes the sticks through as in manual.
    vehicle_flies_holds: bool,
}

impl Autopilot {
    /// An autopilot for the vehicle `model` (T, T⁺, thrust curve) with `specs` to switch between
    /// (the first is active; at least one is required).
    pub fn new(
        model: &Params,
        specs: &[ControllerSpec],
        method: AllocationMethod,
    ) -> Result<Autopilot, AutopilotError> {
        if specs.is_empty() {
            return Err(AutopilotError::NoController(0));
        }
        let allocator = Allocator::new(model, method);
        let last = allocator.allocate(&Vector6::zeros());
        let recovery = ControllerSpec {
            kind: ControllerKind::ModelBased,
            gains: crate::controller::PidGains::THESIS_MODEL_BASED,
            anti_windup: crate::controller::AntiWindup::None,
            ..specs[0].clone()
        }
        .build();
        Ok(Autopilot {
            controllers: specs.iter().map(ControllerSpec::build).collect(),
            active: 0,
            recovery,
            recovering: false,
            allocator,
            mode: Mode::Disarmed,
            target: Target::None,
            wrench_max: max_pure_wrench(model),
            current_estimate_ned_m_s: Vector3::zeros(),
            last_input: None,
            controller_tau: Vector6::zeros(),
            pilot_tau: Vector6::zeros(),
            last,
            blend: None,
            vehicle_flies_holds: false,
        })
    }

    /// Says that the vehicle flies stabilise and depth hold itself (ArduSub over MAVLink): in
    /// those modes this autopilot then passes the pilot's sticks through as in manual, and the
    /// link asks the vehicle for its own mode. Station keeping and goals stay topside.
    pub fn set_vehicle_flies_holds(&mut self, on: bool) {
        self.vehicle_flies_holds = on;
    }

    /// True when the vehicle flies this mode itself (see [`Self::set_vehicle_flies_holds`]).
    pub fn vehicle_flies(&self, mode: Mode) -> bool {
        self.vehicle_flies_holds && matches!(mode, Mode::Stabilise | Mode::DepthHold)
    }

    /// True when this autopilot's controller holds some DoF now (a hold, station keeping, a
    /// goal flown here; not manual, not a hold the vehicle flies itself): the command is then
    /// the controller's exact wrench, not the pilot's sticks.
    pub fn closed_loop(&self) -> bool {
        self.mode.mask() != HoldMask::NONE && !self.vehicle_flies(self.mode)
    }

    /// What the pilot's holds hold now (stabilise, depth hold, station keeping flown here).
    pub fn pilot_status(&self) -> Option<PilotStatus> {
        match &self.target {
            Target::Sticks(t) if !self.vehicle_flies(self.mode) => Some(t.status()),
            _ => None,
        }
    }

    /// True while an upset vehicle is being righted ([`crate::sticks::UPSET_RAD`]) by the
    /// recovery controller.
    pub fn recovering(&self) -> bool {
        self.recovering
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Name of the active controller.
    pub fn controller_name(&self) -> &'static str {
        self.controllers[self.active].name()
    }

    /// The active controller's disturbance estimate, if it keeps one (model-based-dob).
    pub fn disturbance_estimate(&self) -> Option<crate::controller::DisturbanceEstimate> {
        self.controllers[self.active].disturbance_estimate()
    }

    /// The active controller's last tick from the inside (integrators, feedforward, feedback).
    pub fn controller_internals(&self) -> crate::controller::ControllerInternals {
        self.controllers[self.active].internals()
    }

    /// Index of the active controller.
    pub fn active_controller(&self) -> usize {
        self.active
    }

    /// Number of controllers to choose from.
    pub fn controller_count(&self) -> usize {
        self.controllers.len()
    }

    /// The wrench of full stick per DoF (N, N·m): the largest pure wrench in that DoF whose
    /// pseudo-inverse allocation keeps every thruster within its limits.
    pub fn wrench_max(&self) -> &Vector6<f64> {
        &self.wrench_max
    }

    /// The current estimate given to the model-based PID (NED, m/s).
    pub fn set_current_estimate(&mut self, current_ned_m_s: Vector3<f64>) {
        self.current_estimate_ned_m_s = current_ned_m_s;
    }

    /// Applies a mode event: the pure [`transition`], then the effects of entering the new mode.
    /// The pilot's holds (stabilise, depth hold, station keeping) start their targets at the
    /// measured pose and rates, or carry the targets they share over from the pilot's hold they
    /// come from (keeping the controller's state); a mission's per-DoF hold captures the
    /// measured position and heading with level roll and pitch ([`level`]) and starts its
    /// controller afresh. DoFs handed back to the pilot's sticks blend over [`BLEND_S`].
    /// Returns (old, new) mode.
    pub fn handle(
        &mut self,
        event: ModeEvent,
        m: Option<&Measurement>,
    ) -> Result<(Mode, Mode), AutopilotError> {
        if event == ModeEvent::Select(Mode::Goal) {
            return Err(AutopilotError::NoGoal);
        }
        let old = self.mode;
        let new = transition(old, event)?;
        if new == old {
            return Ok((old, new));
        }
        let carried = old.flown_by_sticks() && new.flown_by_sticks();
        match new {
            Mode::Stabilise | Mode::DepthHold | Mode::StationKeep => {
                let m = m.ok_or(AutopilotError::NoTelemetry(new))?;
                match &mut self.target {
                    Target::Sticks(t) if carried => t.take_over(&m.eta, &m.nu, new.mask()),
                    _ => {
                        self.target =
                            Target::Sticks(StickTargets::capture(&m.eta, &m.nu, new.mask()));
                    }
                }
            }
            Mode::Hold(_) => {
                let m = m.ok_or(AutopilotError::NoTelemetry(new))?;
                self.target = Target::Hold(level(&m.eta));
            }
            Mode::Goal => {}
            Mode::Disarmed | Mode::Manual => self.target = Target::None,
        }
        let blend = (old.flown_by_sticks() || new.flown_by_sticks()) && new.armed();
        let from = self.last.tau_commanded;
        let before = self.pilot_dofs();
        if carried {
            self.mode = new;
        } else {
            self.enter(new);
        }
        let after = self.pilot_dofs();
        self.blend = blend.then(|| Blend {
            from,
            // Handed back to the pilot: the stick's wrench takes over from the controller's
            // gradually. Handed to the controller: its targets start at the measured pose and
            // rates, so it takes over where the vehicle is (blending it in would weaken a hold
            // entered against a sudden current).
            dofs: HoldMask(std::array::from_fn(|i| !before.0[i] && after.0[i])),
            elapsed_s: 0.0,
        });
        Ok((old, new))
    }

    /// Sets a goal and enters `Goal` mode (armed only). The path of `Goal::Waypoints` starts at
    /// the measured pose.
    pub fn set_goal(
        &mut self,
        goal: Goal,
        m: &Measurement,
    ) -> Result<(Mode, Mode), AutopilotError> {
        let old = self.mode;
        let new = transition(old, ModeEvent::Select(Mode::Goal))?;
        self.blend = None;
        self.target = match goal {
            Goal::Pose(eta) => {
                if !eta.iter().all(|x| x.is_finite()) {
                    return Err(AutopilotError::InvalidGoal("pose is not finite"));
                }
                Target::Hold(eta)
            }
            Goal::Waypoints {
                waypoints,
                speed_m_s,
            } => {
                if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
                    return Err(AutopilotError::InvalidGoal("speed must be > 0 m/s"));
                }
                if waypoints.is_empty() || waypoints.iter().flatten().any(|x| !x.is_finite()) {
                    return Err(AutopilotError::InvalidGoal(
                        "waypoints must be finite and at least one",
                    ));
                }
                let mut all = vec![m.eta];
                all.extend(waypoints);
                Target::Path {
                    path: PathReference::new(all, speed_m_s),
                    t0_s: m.t_s,
                }
            }
        };
        self.enter(new);
        Ok((old, new))
    }

    /// Moves the held setpoint by `delta` (NED m, rad) in station keeping or a hold — a depth
    /// step in depth hold, as ArduSub's pilot does with the throttle stick. The controller keeps
    /// its state (a step of the reference, not a new mode). Refused outside those modes.
    pub fn shift_hold(&mut self, delta: &Vector6<f64>) -> Result<Vector6<f64>, AutopilotError> {
        if !delta.iter().all(|x| x.is_finite()) {
            return Err(AutopilotError::InvalidGoal("hold shift is not finite"));
        }
        let flown_here = !self.vehicle_flies(self.mode);
        match (&mut self.target, self.mode) {
            (Target::Hold(eta), Mode::Hold(_)) => {
                *eta += delta;
                Ok(*eta)
            }
            (Target::Sticks(t), m) if m.flown_by_sticks() && flown_here => {
                t.shift(delta).map_err(AutopilotError::InvalidGoal)?;
                Ok(t.reference().eta_d)
            }
            _ => Err(AutopilotError::InvalidGoal(
                "a hold shift needs station keeping or a hold flown by tether",
            )),
        }
    }

    fn enter(&mut self, new: Mode) {
        self.mode = new;
        for c in &mut self.controllers {
            c.reset();
        }
        self.recovery.reset();
        self.recovering = false;
        self.controller_tau = Vector6::zeros();
        self.last_input = None;
    }

    /// Switches to controller `index`. Bumpless: the new controller is preloaded so that its
    /// output at the last measurement equals the old controller's last output.
    pub fn select_controller(&mut self, index: usize) -> Result<(), AutopilotError> {
        if index >= self.controllers.len() {
            return Err(AutopilotError::NoController(index));
        }
        if index == self.active {
            return Ok(());
        }
        let c = &mut self.controllers[index];
        c.reset();
        if let Some(input) = &self.last_input {
            c.preload(input, &self.controller_tau);
        }
        self.active = index;
        Ok(())
    }

    /// The reference at vehicle time `t_s`, if the mode has one (none for a hold the vehicle
    /// flies itself).
    pub fn reference(&self, t_s: f64) -> Option<Reference> {
        match &self.target {
            Target::None => None,
            Target::Hold(eta) => Some(Reference::hold(*eta)),
            Target::Path { path, t0_s } => Some(path.at(t_s - t0_s)),
            Target::Sticks(_) if self.vehicle_flies(self.mode) => None,
            Target::Sticks(t) => Some(t.reference()),
        }
    }

    /// One control tick of length `dt_s` at measurement `m`, with the pilot's normalised wrench
    /// `pilot` (each entry in −1..1, already scaled by the pilot gain): τ = controller output in
    /// the held DoFs + pilot wrench × [`Self::wrench_max`] in the free ones; then allocation.
    /// In the pilot's holds the sticks of the held DoFs first move their targets
    /// ([`StickTargets::step`]).
    pub fn update(&mut self, dt_s: f64, m: &Measurement, pilot: &Vector6<f64>) -> &Allocation {
        // A hold the vehicle flies itself has no reference here (see `reference`): no controller.
        let mask = self.mode.mask();
        let flown_here = !self.vehicle_flies(self.mode);
        if let Some(b) = &mut self.blend {
            b.elapsed_s += dt_s;
        }
        if let Target::Sticks(t) = &mut self.target
            && flown_here
        {
            t.step(dt_s, &m.eta, &m.nu, pilot, &PilotLimits::ARDUSUB);
        }
        self.controller_tau = match self.reference(m.t_s) {
            Some(reference) if self.mode.armed() && mask != HoldMask::NONE => {
                let input = ControlInput {
                    eta: m.eta,
                    nu: m.nu,
                    reference,
                    current_ned_m_s: self.current_estimate_ned_m_s,
                    mask,
                    tau_achieved: self.last_input.is_some().then_some(self.last.tau_achieved),
                };
                let upset = matches!(&self.target, Target::Sticks(t) if t.upset());
                let tau = if upset {
                    if !self.recovering {
                        self.recovery.reset();
                        self.recovering = true;
                    }
                    self.recovery.update(dt_s, &input)
                } else {
                    if self.recovering {
                        // Level again: the pilot's controller takes over bumplessly.
                        self.recovering = false;
                        let c = &mut self.controllers[self.active];
                        c.reset();
                        c.preload(&input, &self.controller_tau);
                    }
                    self.controllers[self.active].update(dt_s, &input)
                };
                self.last_input = Some(input);
                if tau.iter().all(|x| x.is_finite()) {
                    tau
                } else {
                    Vector6::zeros()
                }
            }
            _ => Vector6::zeros(),
        };
        self.reallocate(pilot)
    }

    /// The pilot's fast path between ticks: the controller's last output held, the new pilot
    /// wrench added, allocated again. Non-finite pilot entries count as zero.
    pub fn reallocate(&mut self, pilot: &Vector6<f64>) -> &Allocation {
        let free = self.pilot_dofs();
        self.pilot_tau = Vector6::from_fn(|i, _| {
            let p = pilot[i];
            if free.0[i] && p.is_finite() {
                p.clamp(-1.0, 1.0) * self.wrench_max[i]
            } else {
                0.0
            }
        });
        let mut tau = self.controller_tau + self.pilot_tau;
        if let Some(b) = self.blend {
            let s = (b.elapsed_s / BLEND_S).clamp(0.0, 1.0);
            for i in 0..6 {
                if b.dofs.0[i] {
                    tau[i] = b.from[i] + s * (tau[i] - b.from[i]);
                }
            }
            if s >= 1.0 {
                self.blend = None;
            }
        }
        self.last = if self.mode.armed() {
            self.allocator.allocate(&tau)
        } else {
            self.allocator.allocate(&Vector6::zeros())
        };
        &self.last
    }

    /// DoFs whose sticks add a wrench in this mode (the complement of the held ones): all in
    /// manual and in a hold the vehicle flies itself; none when disarmed, station keeping (its
    /// sticks move its targets) or going to a goal.
    pub fn pilot_dofs(&self) -> HoldMask {
        match self.mode {
            Mode::Manual => HoldMask::ALL,
            m if self.vehicle_flies(m) => HoldMask::ALL,
            m @ (Mode::Hold(_) | Mode::Stabilise | Mode::DepthHold) => {
                HoldMask(std::array::from_fn(|i| !m.mask().0[i]))
            }
            Mode::Disarmed | Mode::StationKeep | Mode::Goal => HoldMask::NONE,
        }
    }

    /// The last allocation (neutral when disarmed).
    pub fn last_allocation(&self) -> &Allocation {
        &self.last
    }

    /// The pilot's part of the last commanded wrench (BODY, N, N·m).
    pub fn pilot_tau(&self) -> &Vector6<f64> {
        &self.pilot_tau
    }
}

/// The pose a hold captures: position and heading as measured, roll and pitch level (as
/// ArduSub's stabilised modes: a hold entered while pitched over rights the vehicle).
pub fn level(eta: &Vector6<f64>) -> Vector6<f64> {
    Vector6::new(eta[0], eta[1], eta[2], 0.0, 0.0, eta[5])
}

/// Per DoF i, the largest s with |T⁺ s eᵢ| within each thruster's force limits (the smaller of
/// forward and reverse, so full stick never saturates in one DoF alone).
pub fn max_pure_wrench(model: &Params) -> Vector6<f64> {
    let curve = model.thrust_curve();
    let f_max = curve.max_positive_n().min(curve.max_negative_n());
    let t_pinv = model.t_pinv();
    Vector6::from_fn(|i, _| {
        let worst = (0..8).map(|j| t_pinv[(j, i)].abs()).fold(0.0, f64::max);
        if worst > 0.0 { f_max / worst } else { 0.0 }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControllerKind;

    fn autopilot() -> Autopilot {
        Autopilot::new(
            &Params::bluerov2_heavy(),
            &[
                ControllerSpec::thesis(ControllerKind::Linear),
                ControllerSpec::thesis(ControllerKind::ModelBased),
            ],
            AllocationMethod::Pinv,
        )
        .unwrap()
    }

    fn at(eta: [f64; 6]) -> Measurement {
        Measurement {
            t_s: 0.0,
            eta: Vector6::from(eta),
            nu: Vector6::zeros(),
        }
    }

    #[test]
    fn full_stick_surge_uses_the_thrusters_to_their_limit_without_saturating() {
        let mut ap = autopilot();
        ap.handle(ModeEvent::Arm, None).unwrap();
        let w = *ap.wrench_max();
        // Four horizontal thrusters at 45°: 4 · 40 N · cos 45° = 113.1 N in surge.
        assert!(
            (w[0] - 160.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 0.5,
            "{w}"
        );
        // Four vertical thrusters: 160 N in heave.
        assert!((w[2] - 160.0).abs() < 0.5, "{w}");
        let a = *ap.reallocate(&Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        assert!((a.tau_achieved[0] - w[0]).abs() < 1e-6);
        let top = a.u.iter().fold(0.0_f64, |m, u| m.max(u.abs()));
        assert!(
            (top - 1.0).abs() < 1e-9,
            "the worst thruster is at its limit: {top}"
        );
        assert_eq!(
            a.saturated as usize,
            a.u.iter().filter(|u| u.abs() >= 1.0 - 1e-9).count()
        );
    }

    #[test]
    fn disarmed_is_neutral_whatever_the_sticks() {
        let mut ap = autopilot();
        let a = ap.reallocate(&Vector6::repeat(1.0));
        assert!(a.u.iter().all(|u| *u == 0.0));
        let a = ap.update(0.01, &at([0.0; 6]), &Vector6::repeat(1.0));
        assert!(a.u.iter().all(|u| *u == 0.0));
    }

    #[test]
    fn a_missions_depth_hold_lets_the_pilot_fly_surge_and_yaw_only() {
        let mut ap = autopilot();
        ap.handle(ModeEvent::Arm, None).unwrap();
        let m = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]);
        let mask = HoldMask::of(&[
            tether_plant::Dof::Heave,
            tether_plant::Dof::Roll,
            tether_plant::Dof::Pitch,
        ]);
        ap.handle(ModeEvent::Select(Mode::Hold(mask)), Some(&m))
            .unwrap();
        ap.update(0.01, &m, &Vector6::new(0.5, 0.0, 1.0, 1.0, 1.0, -0.5));
        let p = ap.pilot_tau();
        assert!(p[0] > 0.0 && p[5] < 0.0);
        assert_eq!([p[2], p[3], p[4]], [0.0; 3], "held DoFs ignore the sticks");
    }

    #[test]
    fn hold_without_telemetry_is_refused_and_keeps_the_mode() {
        let mut ap = autopilot();
        ap.handle(ModeEvent::Arm, None).unwrap();
        assert_eq!(
            ap.handle(ModeEvent::Select(Mode::StationKeep), None),
            Err(AutopilotError::NoTelemetry(Mode::StationKeep))
        );
        assert_eq!(ap.mode(), Mode::Manual);
    }

    #[test]
    fn switching_controllers_while_holding_is_bumpless() {
        let mut ap = autopilot();
        ap.handle(ModeEvent::Arm, None).unwrap();
        let m0 = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0]);
        ap.handle(ModeEvent::Select(Mode::StationKeep), Some(&m0))
            .unwrap();
        // Displaced from the captured pose: the linear PID pushes back.
        let mut m = at([0.3, -0.2, 10.1, 0.02, -0.01, 0.1]);
        m.nu = Vector6::new(0.05, 0.0, 0.02, 0.0, 0.0, 0.01);
        let mut before = Vector6::zeros();
        for _ in 0..50 {
            before = ap.update(0.01, &m, &Vector6::zeros()).tau_commanded;
        }
        ap.select_controller(1).unwrap();
        assert_eq!(ap.controller_name(), "model-based");
        let after = ap.update(0.01, &m, &Vector6::zeros()).tau_commanded;
        // Only one tick of integration of the new controller's own K_I·e·dt may differ.
        assert!((after - before).norm() < 0.05, "{before} → {after}");
    }

    #[test]
    fn waypoints_start_at_the_measured_pose() {
        let mut ap = autopilot();
        ap.handle(ModeEvent::Arm, None).unwrap();
        let m = at([1.0, 2.0, 10.0, 0.0, 0.0, 0.0]);
        ap.set_goal(
            Goal::Waypoints {
                waypoints: vec![Vector6::new(3.0, 2.0, 10.0, 0.0, 0.0, 0.0)],
                speed_m_s: 0.5,
            },
            &m,
        )
        .unwrap();
        assert_eq!(ap.mode(), Mode::Goal);
        let r = ap.reference(2.0).unwrap();
        assert!((r.eta_d[0] - 2.0).abs() < 1e-12 && (r.nu_d[0] - 0.5).abs() < 1e-12);
        assert_eq!(ap.reference(10.0).unwrap().eta_d[0], 3.0);
        assert_eq!(
            ap.handle(ModeEvent::Select(Mode::Goal), Some(&m)),
            Err(AutopilotError::NoGoal)
        );
    }
}
