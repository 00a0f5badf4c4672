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
            link_lost: self.link_health.filter(|h| h.has_wire()).map(|h| h.lost),
            samples_dropped: self.link_health.map(|h| h.samples_dropped),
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
            pilot: Some(tether_recordings::PilotFrame {
                mode: self.autopilot.mode(),
                stick: self.pilot_wrench().into(),
                hold: self.autopilot.pilot_status(),
            }),
            battery: t.battery.map(|b| tether_recordings::BatteryFrame {
                voltage_v: b.voltage_v,
                current_a: b.current_a.unwrap_or(f64::NAN),
                charge_pct: b.remaining.map_or(f64::NAN, |r| 100.0 * r),
            }),
        })
    }

    /// What the UI shows now.
    pub fn snapshot(&self) -> Snapshot {
        let mut s = Snapshot::default();
        let mut seen = u64::MAX;
        self.snapshot_into(&mut s, &mut seen);
        s
    }

    /// Refreshes `s` to what [`PilotCore::snapshot`] would return, in place: the names are
    /// rewritten into their own buffers and the events and pads copied only when they changed
    /// (`seen`: the event serial `s` holds), so the tick that does it every 50 ms allocates
    /// nothing while only the numbers move.
    pub fn snapshot_into(&self, s: &mut Snapshot, seen: &mut u64) {
        let t = self.telemetry;
        let a = self.autopilot.last_allocation();
        let mode = self.autopilot.mode();
        // On estimates the pilot sees what the topside believes (the truth is recorded).
        let flown = self.nav_measurement();
        s.error = flown.as_ref().and_then(|m| {
            let r = self.autopilot.reference(m.t_s)?;
            Some(pose_error(&r.eta_d, &m.eta, &mode.mask()))
        });
        s.mode.clear();
        mode.write_name(&mut s.mode);
        s.armed = mode.armed();
        s.controller.clear();
        s.controller.push_str(self.autopilot.controller_name());
        s.link.clone_from(&self.link_name);
        s.link_lost = self.link_lost;
        s.telemetry_age_s = self.last_telemetry_s.map(|l| self.now_s - l);
        s.link_health = self.link_health;
        s.t_s = t.map_or(0.0, |t| t.t_s);
        s.eta = flown.as_ref().map_or(Eta::zeros(), |m| m.eta);
        s.nu = flown.as_ref().map_or(Vector6::zeros(), |m| m.nu);
        self.nav_view_into(&mut s.navigation);
        // A vehicle that allocates itself says what its thrusters do.
        s.u = match t {
            Some(t) if !self.caps.thruster_commands => t.u.into(),
            _ => a.u.into(),
        };
        s.saturated = a.saturated;
        s.disturbance = self.autopilot.disturbance_estimate();
        s.holds = self.autopilot.pilot_status();
        s.vehicle_flies = self.autopilot.vehicle_flies(mode);
        s.gain = self.input.gain();
        s.pilot = self.input.wrench();
        self.input.pads_into(&mut s.pads);
        if *seen != self.events_serial {
            *seen = self.events_serial;
            s.events.clear();
            s.events.extend(self.recent.iter().cloned());
        }
        s.stats = self.stats();
        s.tether = t.and_then(|t| t.tether);
        s.battery = t
            .and_then(|t| t.battery)
            .map(|b| (b, self.battery_failsafe()));
    }
}
