//! What the simulated vehicle does with what it receives: MANUAL_CONTROL, buttons, parameters,
//! mode requests and COMMAND_LONG, each answered as ArduSub answers it.

use super::*;
use tether_autopilot::joystick::PilotGain;

impl Sub<'_> {
    /// A message for this vehicle: addressed to its system id, or to all (0).
    fn for_us(&self, target: u8) -> bool {
        target == 0 || target == self.sysid()
    }

    // ---------------------------------------------------------------- receiving

    pub(super) fn handle(&mut self, f: Received) {
        let from_gcs = f.header.system_id == self.gcs_sysid();
        if from_gcs {
            self.writer.set_version(f.version);
        }
        match f.msg {
            MavMessage::HEARTBEAT(h) => {
                if from_gcs && h.mavtype == apm::MavType::MAV_TYPE_GCS {
                    self.gcs_contact();
                }
            }
            MavMessage::MANUAL_CONTROL(mc) => self.manual_control(f.peer, from_gcs, &mc),
            MavMessage::COMMAND_LONG(c) => {
                if !self.for_us(c.target_system) {
                    self.ignored(|i| &mut i.not_for_us, "COMMAND_LONG for another system");
                    return;
                }
                self.command(f.peer, &f.header, from_gcs, &c);
            }
            MavMessage::SET_MODE(m) => {
                if m.target_system != self.sysid() {
                    self.ignored(|i| &mut i.not_for_us, "SET_MODE for another system");
                    return;
                }
                if !from_gcs {
                    self.ignored(|i| &mut i.not_from_gcs, "SET_MODE from a non-GCS system id");
                    return;
                }
                self.mode_request(m.custom_mode, None);
            }
            MavMessage::PARAM_REQUEST_LIST(r) => {
                if self.for_us(r.target_system) {
                    for i in 0..PARAMS.len() {
                        self.param_value(f.peer, i);
                    }
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => self.param_request_read(f.peer, &r),
            MavMessage::PARAM_SET(p) => self.param_set(f.peer, from_gcs, &p),
            MavMessage::REQUEST_DATA_STREAM(r) => self.request_data_stream(&r),
            MavMessage::TIMESYNC(ts) => {
                if ts.tc1 == 0 {
                    let now_ns = self.started.elapsed().as_nanos() as i64;
                    self.reply(
                        f.peer,
                        &MavMessage::TIMESYNC(apm::TIMESYNC_DATA {
                            tc1: now_ns,
                            ts1: ts.ts1,
                            target_system: f.header.system_id as u8,
                            target_component: f.header.component_id,
                        }),
                    );
                }
            }
            MavMessage::RADIO_STATUS(_) | MavMessage::SYSTEM_TIME(_) => {}
            _ => self.stats.ignored.unhandled += 1,
        }
    }

    /// MANUAL_CONTROL from the ground station: checked (from a GCS, for us, in range, from the
    /// one ground station), its buttons through ArduSub's layout, its sticks as RC channels.
    fn manual_control(&mut self, peer: PeerId, from_gcs: bool, mc: &apm::MANUAL_CONTROL_DATA) {
        if !from_gcs {
            self.ignored(
                |i| &mut i.not_from_gcs,
                "MANUAL_CONTROL from a non-GCS system id",
            );
            return;
        }
        if mc.target != self.sysid() {
            self.ignored(|i| &mut i.not_for_us, "MANUAL_CONTROL for another system");
            return;
        }
        let s = (mc.enabled_extensions & 1 != 0).then_some(mc.s);
        let tt = (mc.enabled_extensions & 2 != 0).then_some(mc.t);
        let st = match Sticks::from_message(mc.x, mc.y, mc.z, mc.r, s, tt, mc.buttons) {
            Ok(st) => st,
            Err(why) => {
                self.ignored(
                    |i| &mut i.out_of_range,
                    &format!("MANUAL_CONTROL refused: {why}"),
                );
                return;
            }
        };
        let t = self.t_s();
        let fs_timeout = f64::from(self.params.get("FS_GCS_TIMEOUT"));
        if let Some(p) = self.gcs_peer
            && p != peer
            && t - self.last_gcs_s < fs_timeout
        {
            self.ignored(
                |i| &mut i.second_gcs,
                "MANUAL_CONTROL from a second ground station",
            );
            return;
        }
        self.gcs_peer = Some(peer);
        let all = u32::from(mc.buttons) | (u32::from(mc.buttons2) << 16);
        if all != 0 || self.js.buttons_prev != 0 {
            self.buttons(all);
        }
        self.rc = self.js.rc_channels(&st, self.gain);
        self.stats.manual_control += 1;
        if self.armed {
            self.stats.max_surge_stick = self.stats.max_surge_stick.max(mc.x);
        }
        self.last_pilot_s = t;
        self.pilot_failsafe = false;
        self.gcs_contact();
    }

    /// PARAM_SET from a ground station: the parameter set (or refused, said in a STATUSTEXT)
    /// and its PARAM_VALUE sent back.
    fn param_set(&mut self, peer: PeerId, from_gcs: bool, p: &apm::PARAM_SET_DATA) {
        if !self.for_us(p.target_system) {
            self.ignored(|i| &mut i.not_for_us, "PARAM_SET for another system");
            return;
        }
        if !from_gcs {
            self.ignored(
                |i| &mut i.not_from_gcs,
                "PARAM_SET from a non-GCS system id",
            );
            return;
        }
        let name = param_name(&p.param_id);
        match self.params.set(&name, p.param_value) {
            Ok(i) => {
                self.stats.commands_accepted += 1;
                if name == "SYSID_THISMAV" {
                    self.writer.set_system_id(self.sysid());
                }
                (self.log)(&format!("parameter {name} = {}", p.param_value));
                self.param_value(peer, i);
            }
            Err(why) => {
                self.stats.ignored.refused += 1;
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Param: {why}"),
                );
                if let Some((i, _)) = ardusub::param(&name) {
                    self.param_value(peer, i);
                }
            }
        }
    }

    /// PARAM_REQUEST_READ by index or name.
    fn param_request_read(&mut self, peer: PeerId, r: &apm::PARAM_REQUEST_READ_DATA) {
        if !self.for_us(r.target_system) {
            return;
        }
        let index = if r.param_index >= 0 {
            Some(r.param_index as usize).filter(|&i| i < PARAMS.len())
        } else {
            ardusub::param(&param_name(&r.param_id)).map(|(i, _)| i)
        };
        match index {
            Some(i) => self.param_value(peer, i),
            None => self.ignored(
                |i| &mut i.refused,
                "PARAM_REQUEST_READ of an unknown parameter",
            ),
        }
    }

    /// REQUEST_DATA_STREAM: the stream's messages at the rate asked (capped at 100 Hz), or off.
    fn request_data_stream(&mut self, r: &apm::REQUEST_DATA_STREAM_DATA) {
        if !self.for_us(r.target_system) {
            return;
        }
        let Some(groups) = Group::of_stream_id(r.req_stream_id) else {
            self.ignored(
                |i| &mut i.unhandled,
                "REQUEST_DATA_STREAM of an unknown stream",
            );
            return;
        };
        let rate = if r.start_stop == 0 {
            0.0
        } else {
            f64::from(r.req_message_rate)
        };
        for (id, g) in STREAMED {
            if g.is_some_and(|g| groups.contains(&g)) {
                self.set_interval(id, (rate > 0.0).then(|| 1.0 / rate.min(100.0)));
            }
        }
        self.stats.commands_accepted += 1;
    }

    /// MANUAL_CONTROL's buttons through ArduSub's default layout.
    pub(super) fn buttons(&mut self, all: u32) {
        let gains = PilotGain {
            default: f64::from(self.params.get("JS_GAIN_DEFAULT")),
            min: f64::from(self.params.get("JS_GAIN_MIN")),
            max: f64::from(self.params.get("JS_GAIN_MAX")),
            steps: self.params.get("JS_GAIN_STEPS") as u32,
        };
        let mut gain = self.gain;
        let effects = self.js.buttons(all, &mut gain, &gains, self.armed);
        self.gain = gain;
        self.mount.drive = self.js.tilt_drive();
        for (i, f, e) in effects {
            self.stats.button_presses += 1;
            (self.log)(&format!("button {i}: {}", f.ardusub_name()));
            match e {
                JsEffect::None => {}
                JsEffect::Arm if !self.armed => {
                    if let Err(why) = self.arm() {
                        self.status(
                            apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                            &format!("Arm: {why}"),
                        );
                    }
                }
                JsEffect::Arm => {}
                JsEffect::Disarm if self.armed => self.disarm("Disarming motors"),
                JsEffect::Disarm => {}
                JsEffect::Mode(m) => {
                    if let Err(why) = self.set_mode(m) {
                        self.status(
                            apm::MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mode change failed: {why}"),
                        );
                    }
                }
                JsEffect::Gain(g) => self.status(
                    apm::MavSeverity::MAV_SEVERITY_INFO,
                    &format!("#Gain is {:.0}%", g * 100.0),
                ),
                JsEffect::Say(text) => self.status(apm::MavSeverity::MAV_SEVERITY_INFO, text),
                JsEffect::MountCenter => self.mount.center(),
                JsEffect::Lights1(up) => self.mount.step_lights(up, &self.params),
                JsEffect::NoHardware(f) => {
                    (self.log)(&format!(
                        "{}: no such hardware on the simulator",
                        f.ardusub_name()
                    ));
                }
            }
        }
    }

    pub(super) fn ignored(&mut self, which: impl Fn(&mut Ignored) -> &mut u64, why: &str) {
        let n = which(&mut self.stats.ignored);
        *n += 1;
        if *n == 1 || (*n).is_power_of_two() {
            let n = *n;
            (self.log)(&format!("ignored: {why} ({n} so far)"));
        }
    }

    pub(super) fn gcs_contact(&mut self) {
        self.last_gcs_s = self.t_s();
        if self.gcs_failsafe {
            self.gcs_failsafe = false;
            (self.log)("GCS contact again");
        }
    }

    pub(super) fn set_interval(&mut self, id: u32, interval_s: Option<f64>) -> bool {
        let t = self.t_s();
        match self.streams.iter_mut().find(|s| s.id == id) {
            Some(s) if id != 0 && id != 148 => {
                s.interval_s = interval_s;
                s.next_s = t;
                true
            }
            _ => false,
        }
    }

    pub(super) fn param_value(&mut self, peer: PeerId, i: usize) {
        let def = PARAMS[i];
        let value = self.params.at(i).unwrap_or(def.default);
        self.reply(
            peer,
            &MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                param_value: value,
                param_count: PARAMS.len() as u16,
                param_index: i as u16,
                param_id: text16(def.name),
                param_type: param_type(def.kind),
            }),
        );
    }

    pub(super) fn mode_request(
        &mut self,
        custom_mode: u32,
        ack: Option<(PeerId, &mavlink::MavHeader, apm::MavCmd)>,
    ) {
        let result = match SubMode::from_number(custom_mode) {
            None => Err(VehicleRefusal::NoSuchMode(custom_mode)),
            Some(m) => self.set_mode(m),
        };
        let r = match result {
            Ok(()) => {
                if ack.is_none() {
                    self.stats.commands_accepted += 1;
                }
                apm::MavResult::MAV_RESULT_ACCEPTED
            }
            Err(why) => {
                if ack.is_none() {
                    self.stats.ignored.refused += 1;
                }
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Mode change failed: {why}"),
                );
                apm::MavResult::MAV_RESULT_FAILED
            }
        };
        if let Some((peer, from, cmd)) = ack {
            self.ack(peer, from, cmd, r);
        }
    }

    pub(super) fn command(
        &mut self,
        peer: PeerId,
        from: &mavlink::MavHeader,
        from_gcs: bool,
        c: &apm::COMMAND_LONG_DATA,
    ) {
        use apm::MavCmd as C;
        use apm::MavResult as R;
        let needs_gcs = matches!(
            c.command,
            C::MAV_CMD_COMPONENT_ARM_DISARM | C::MAV_CMD_DO_SET_MODE
        );
        if needs_gcs && !from_gcs {
            self.ignored(
                |i| &mut i.not_from_gcs,
                "a command from a non-GCS system id",
            );
            self.ack(peer, from, c.command, R::MAV_RESULT_DENIED);
            return;
        }
        match c.command {
            C::MAV_CMD_COMPONENT_ARM_DISARM => {
                if c.param1 == 1.0 {
                    if self.armed {
                        self.ack(peer, from, c.command, R::MAV_RESULT_ACCEPTED);
                        return;
                    }
                    match self.arm() {
                        Ok(()) => self.ack(peer, from, c.command, R::MAV_RESULT_ACCEPTED),
                        Err(why) => {
                            self.status(
                                apm::MavSeverity::MAV_SEVERITY_CRITICAL,
                                &format!("Arm: {why}"),
                            );
                            self.ack(peer, from, c.command, R::MAV_RESULT_FAILED);
                        }
                    }
                } else if c.param1 == 0.0 {
                    if self.armed {
                        self.disarm("Disarming motors");
                    }
                    self.ack(peer, from, c.command, R::MAV_RESULT_ACCEPTED);
                } else {
                    self.ack(peer, from, c.command, R::MAV_RESULT_DENIED);
                }
            }
            C::MAV_CMD_DO_SET_MODE => {
                let custom = c.param2;
                if !(custom.is_finite() && custom >= 0.0 && custom.fract() == 0.0) {
                    self.ack(peer, from, c.command, R::MAV_RESULT_DENIED);
                    return;
                }
                self.mode_request(custom as u32, Some((peer, from, c.command)));
            }
            C::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = c.param1;
                let us = c.param2;
                let ok = id.is_finite() && id >= 0.0 && us.is_finite() && {
                    let interval = if us < 0.0 {
                        None
                    } else if us == 0.0 {
                        STREAMED
                            .iter()
                            .find(|(i, _)| f64::from(*i) == f64::from(id))
                            .and_then(|(_, g)| g.map(|g| 1.0 / f64::from(g.default_hz())))
                    } else {
                        Some(f64::from(us.max(MIN_INTERVAL_US)) / 1e6)
                    };
                    self.set_interval(id as u32, interval)
                };
                self.ack(
                    peer,
                    from,
                    c.command,
                    if ok {
                        R::MAV_RESULT_ACCEPTED
                    } else {
                        R::MAV_RESULT_FAILED
                    },
                );
            }
            C::MAV_CMD_REQUEST_MESSAGE | C::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                let id = if c.command == C::MAV_CMD_REQUEST_MESSAGE {
                    c.param1
                } else {
                    148.0
                };
                let msg = (id.is_finite() && id >= 0.0)
                    .then(|| self.message(id as u32))
                    .flatten();
                match msg {
                    Some(m) => {
                        self.ack(peer, from, c.command, R::MAV_RESULT_ACCEPTED);
                        self.reply(peer, &m);
                    }
                    None => self.ack(peer, from, c.command, R::MAV_RESULT_FAILED),
                }
            }
            _ => self.ack(peer, from, c.command, R::MAV_RESULT_UNSUPPORTED),
        }
    }
}
