//! What the core gives out besides commands: the recording's frame and the UI's snapshot.

use nalgebra::Vector6;
use tether_autopilot::controller::pose_error;
use tether_plant::Eta;
use tether_recordings::Frame;

use super::{PilotCore, Snapshot};

impl PilotCore {
    /// The recording frame of the newest telemetry and the last allocation.
    pub fn frame(&self) -> Option<Frame> {
        let t = self.telemetry?;
        let a = self.autopilot.last_allocation();
        let c = t.current_ned_m_s.unwrap_or_default();
        // A vehicle that allocates itself says what its thrusters do (SERVO_OUTPUT_RAW).
        let own = !self.caps.thruster_commands;
        let u = if own { t.u } else { a.u };
        let closed = self.autopilot.closed_loop();
        let internals = self.autopilot.controller_internals();
        Some(Frame {
            tick: self.stats.ticks,
            t_s: t.t_s,
            eta: t.eta,
            nu: t.nu,
            quaternion_xyzw: t.quaternion_xyzw,
            goal: self.autopilot.reference(t.t_s).map(|r| r.eta_d),
            tau_commanded: a.tau_commanded.into(),
            tau_achieved: a.tau_achieved.into(),
            thrust_n: if own {
                std::array::from_fn(|k| self.curve.force_n(u[k]))
            } else {
                a.forces_n.into()
            },
            pwm_us: std::array::from_fn(|k| self.curve.pwm_us(u[k])),
            saturated: a.saturated,
            saturated_mask: a.saturated_mask,
            current_ned_m_s: [c.x, c.y, c.z],
            link_rtt_s: self.link_health.and_then(|h| h.last_rtt_s),
            link_lost: self.link_health.map(|h| h.lost),
            disturbance_body: self
                .autopilot
                .disturbance_estimate()
                .map(|d| d.wrench_body.into()),
            current_estimate_ned_m_s: self.autopilot.disturbance_estimate().map(|d| {
                let c = d.current_ned_m_s;
                [c.x, c.y, c.z]
            }),
            // The controller's view only while it holds something (manual: no controller).
            integral_body: closed.then(|| internals.integral.into()),
            tau_feedforward: closed.then(|| internals.feedforward.into()),
            tau_feedback: closed.then(|| internals.feedback.into()),
            navigation: self.nav_frame(),
            tether: t.tether,
        })
    }

    /// What the UI shows now.
    pub fn snapshot(&self) -> Snapshot {
        let t = self.telemetry;
        let a = self.autopilot.last_allocation();
        let mode = self.autopilot.mode();
        // On estimates the pilot sees what the topside believes (the truth is recorded).
        let flown = self.nav_measurement();
        let error = flown.as_ref().and_then(|m| {
            let r = self.autopilot.reference(m.t_s)?;
            Some(pose_error(&r.eta_d, &m.eta, &mode.mask()))
        });
        Snapshot {
            mode: mode.name(),
            armed: mode.armed(),
            controller: self.autopilot.controller_name().into(),
            link: self.link_name.clone(),
            link_lost: self.link_lost,
            telemetry_age_s: self.last_telemetry_s.map(|s| self.now_s - s),
            link_health: self.link_health,
            t_s: t.map_or(0.0, |t| t.t_s),
            eta: flown.as_ref().map_or(Eta::zeros(), |m| m.eta),
            nu: flown.as_ref().map_or(Vector6::zeros(), |m| m.nu),
            navigation: self.nav_view(),
            error,
            // A vehicle that allocates itself says what its thrusters do.
            u: match t {
                Some(t) if !self.caps.thruster_commands => t.u.into(),
                _ => a.u.into(),
            },
            saturated: a.saturated,
            disturbance: self.autopilot.disturbance_estimate(),
            holds: self.autopilot.pilot_status(),
            vehicle_flies: self.autopilot.vehicle_flies(mode),
            gain: self.input.gain(),
            pilot: self.input.wrench(),
            pads: self.input.pads(),
            events: self.recent.iter().cloned().collect(),
            stats: self.stats(),
            tether: t.and_then(|t| t.tether),
        }
    }
}
