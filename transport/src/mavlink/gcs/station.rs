//! The ground station's thread: heartbeats, MANUAL_CONTROL at 25 Hz, arming and mode requests
//! retried until the vehicle agrees, stream requests, and what the vehicle sends turned into
//! tether's telemetry.

use super::*;

/// The ground station's thread state.
pub(super) struct Station {
    pub(super) ep: Endpoint,
    pub(super) parser: Parser,
    pub(super) writer: Writer,
    pub(super) shared: Arc<(Mutex<Shared>, Condvar)>,
    pub(super) map: MotorMap,
    pub(super) mixer: WrenchMixer,
    pub(super) quantizer: StickQuantizer,
    pub(super) telemetry_hz: f64,
    pub(super) started: Instant,
    pub(super) next_heartbeat: Instant,
    pub(super) next_manual: Instant,
    pub(super) next_timesync: Instant,
    pub(super) last_arm_try: Option<Instant>,
    pub(super) last_mode_try: Option<Instant>,
    pub(super) last_disarm_try: Option<Instant>,
    pub(super) streams_asked: Option<Instant>,
    pub(super) last_attitude: Option<Instant>,
    pub(super) last_refusal: Option<(String, Instant)>,
    pub(super) signing: bool,
    pub(super) told_signed: bool,
    pub(super) arm_unanswered: u32,
    pub(super) last_wish_armed: Option<bool>,
    pub(super) arm_goal: Option<bool>,
    /// The console's last [`VehicleMode`] wish, and the mode number still to be set for it.
    pub(super) last_mode_wish: Option<VehicleMode>,
    pub(super) mode_goal: Option<u32>,
    pub(super) mode_tries: u32,
}

impl Station {
    pub(super) fn run(&mut self, stop: &AtomicBool) {
        let mut frames = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            self.periodic(now);
            let probing = lock(&self.shared.0).probes_left > 0;
            let due = self
                .next_heartbeat
                .min(self.next_manual)
                .min(self.next_timesync)
                .min(now + Duration::from_millis(if probing { 1 } else { 20 }));
            let wait = due.saturating_duration_since(Instant::now());
            if let Some(first) = self.ep.recv(wait) {
                let mut reads = vec![first];
                while let Some(r) = self.ep.try_recv() {
                    reads.push(r);
                }
                for r in reads {
                    frames.clear();
                    self.parser.push(r.peer, &r.bytes, r.stream, &mut frames);
                    for f in frames.drain(..) {
                        if f.signed && !self.signing && !self.told_signed {
                            self.told_signed = true;
                            lock(&self.shared.0).notices.push(
                                "the vehicle signs its frames and ignores unsigned commands: give --mavlink-key".into(),
                            );
                        }
                        self.handle(&f.header, f.msg);
                    }
                }
                let mut g = lock(&self.shared.0);
                let c = self.parser.counters();
                g.malformed = c.dropped();
            }
        }
        // Leaving: disarm if the console's last word was disarmed and the vehicle is armed.
        let armed = lock(&self.shared.0).vehicle.is_some_and(|v| v.armed);
        if armed {
            self.command_long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
        }
    }

    pub(super) fn send(&mut self, msg: &MavMessage) {
        let b = self.writer.encode(msg);
        self.ep.send_all(&b);
    }

    pub(super) fn target(&self) -> Option<Seen> {
        lock(&self.shared.0).vehicle
    }

    pub(super) fn command_long(&mut self, command: apm::MavCmd, p: [f32; 7]) {
        let Some(v) = self.target() else { return };
        self.send(&MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: v.system_id,
            target_component: v.component_id,
            confirmation: 0,
        }));
    }

    pub(super) fn periodic(&mut self, now: Instant) {
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + Duration::from_secs(1);
            self.send(&MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: apm::MavType::MAV_TYPE_GCS,
                autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: apm::MavModeFlag::empty(),
                system_status: apm::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        let Some(v) = self.target() else { return };
        let probe = {
            let g = lock(&self.shared.0);
            g.probes_left > 0 && g.probe_sent.is_none()
        };
        if probe {
            lock(&self.shared.0).probe_sent = Some(Instant::now());
            self.command_long(
                apm::MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        // Ask for the streams once the vehicle is heard, and again while ATTITUDE stays away
        // (a vehicle that rebooted, or a lost request).
        let stale =
            |t: Option<Instant>| t.is_none_or(|t| now.duration_since(t) > Duration::from_secs(2));
        if self.streams_asked.is_none() || (stale(self.streams_asked) && stale(self.last_attitude))
        {
            self.streams_asked = Some(now);
            self.ask_streams(v);
        }
        if now >= self.next_timesync {
            self.next_timesync = now + Duration::from_secs(1);
            let ts1 = self.started.elapsed().as_nanos() as i64;
            self.send(&MavMessage::TIMESYNC(apm::TIMESYNC_DATA {
                tc1: 0,
                ts1,
                target_system: v.system_id,
                target_component: v.component_id,
            }));
        }
        let (wish, self_disarmed) = {
            let g = lock(&self.shared.0);
            (g.wish, g.self_disarmed)
        };
        let fresh = wish.filter(|(_, at)| now.duration_since(*at) <= STALE_COMMAND);
        // Arming follows the console's wish on change only: the vehicle may be armed or
        // disarmed on its own side (its buttons, its failsafes, another ground station) and is
        // not fought; the console follows it (it reports the vehicle's arming).
        let wish_armed = wish.map(|(c, _)| c.armed);
        if wish_armed != self.last_wish_armed {
            if wish_armed.is_some() {
                self.arm_goal = wish_armed;
            }
            self.last_wish_armed = wish_armed;
        }
        if self.arm_goal == Some(v.armed) {
            self.arm_goal = None;
        }
        let retry =
            |t: Option<Instant>, after: Duration| t.is_none_or(|t| now.duration_since(t) > after);
        let in_manual = v.mode == SubMode::Manual.number();
        // The autopilot holding DoFs needs MANUAL (its wrench through the inverted mixer);
        // pilot sticks fly whatever mode the pilot chose on the vehicle.
        let closed_loop = wish.is_some_and(|(c, _)| c.armed && c.closed_loop);
        // The console's stabilise and depth hold are the vehicle's own STABILIZE and ALT_HOLD:
        // asked for when the console's wish changes, then left to the vehicle (its buttons may
        // change it again, as they may change the arming).
        let mode_wish = wish.and_then(|(c, _)| c.vehicle_mode);
        if mode_wish != self.last_mode_wish {
            self.mode_goal = mode_wish.map(|m| sub_mode_of(m).number());
            self.mode_tries = 0;
            self.last_mode_wish = mode_wish;
        }
        if self.mode_goal == Some(v.mode) {
            self.mode_goal = None;
        }
        if closed_loop && !in_manual {
            if retry(self.last_mode_try, RETRY) {
                self.last_mode_try = Some(now);
                self.set_mode(SubMode::Manual.number());
            }
        } else {
            if let Some(goal) = self.mode_goal
                && !closed_loop
                && retry(self.last_mode_try, RETRY)
            {
                if self.mode_tries == 3 {
                    let name = SubMode::from_number(goal).map_or("?", SubMode::name);
                    lock(&self.shared.0)
                        .notices
                        .push(format!("the vehicle does not take {name} (3 tries)"));
                    self.mode_goal = None;
                } else {
                    self.mode_tries += 1;
                    self.last_mode_try = Some(now);
                    self.set_mode(goal);
                }
            }
            match self.arm_goal {
                Some(true) if !v.armed && !self_disarmed && retry(self.last_arm_try, RETRY) => {
                    self.last_arm_try = Some(now);
                    self.arm_unanswered += 1;
                    if self.arm_unanswered == 4 {
                        let me = self.writer.system_id();
                        lock(&self.shared.0).notices.push(format!(
                            "the vehicle does not answer arming (3 tries): is its MAV_GCS_SYSID {me} (--mavlink-sysid), and signing (--mavlink-key) the same?"
                        ));
                    }
                    self.command_long(
                        apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    );
                }
                Some(false)
                    if v.armed && retry(self.last_disarm_try, Duration::from_millis(300)) =>
                {
                    self.last_disarm_try = Some(now);
                    lock(&self.shared.0).we_disarmed = true;
                    self.command_long(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
                }
                _ => {}
            }
        }
        if now >= self.next_manual {
            self.next_manual = now + MANUAL_CONTROL_PERIOD;
            if let Some((c, _)) = fresh {
                let gain = lock(&self.shared.0).gain.unwrap_or(0.5);
                let mut sticks = match c.setpoint {
                    Setpoint::Wrench(w) if c.armed && v.armed && c.closed_loop => {
                        let (inputs, _) = self.mixer.inputs(&w, gain);
                        self.quantizer.sticks(&inputs, gain)
                    }
                    Setpoint::Wrench(w) if c.armed && v.armed => {
                        self.quantizer.reset();
                        pilot_sticks(&w)
                    }
                    _ => {
                        self.quantizer.reset();
                        Sticks::NEUTRAL
                    }
                };
                sticks.buttons = (c.buttons & 0xFFFF) as u16;
                let buttons2 = (c.buttons >> 16) as u16;
                self.send(&MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
                    x: sticks.x,
                    y: sticks.y,
                    z: sticks.z,
                    r: sticks.r,
                    buttons: sticks.buttons,
                    buttons2,
                    target: v.system_id,
                    enabled_extensions: 0b11,
                    s: sticks.s,
                    t: sticks.t,
                    ..Default::default()
                }));
            }
        }
    }

    /// Asks the vehicle for mode number `mode` (DO_SET_MODE, custom mode), remembered for the
    /// COMMAND_ACK that accepts it.
    pub(super) fn set_mode(&mut self, mode: u32) {
        lock(&self.shared.0).mode_asked = Some(mode);
        self.command_long(
            apm::MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    pub(super) fn ask_streams(&mut self, v: Seen) {
        use apm::MavDataStream as S;
        let hz = self.telemetry_hz.round() as u16;
        for (stream, rate) in [
            (S::MAV_DATA_STREAM_EXTRA1, hz),
            (S::MAV_DATA_STREAM_POSITION, hz),
            (S::MAV_DATA_STREAM_RC_CHANNELS, 10),
            (S::MAV_DATA_STREAM_EXTENDED_STATUS, 2),
            (S::MAV_DATA_STREAM_RAW_SENSORS, 5),
            (S::MAV_DATA_STREAM_EXTRA2, 4),
        ] {
            self.send(&MavMessage::REQUEST_DATA_STREAM(
                apm::REQUEST_DATA_STREAM_DATA {
                    req_message_rate: rate,
                    target_system: v.system_id,
                    target_component: v.component_id,
                    req_stream_id: stream,
                    start_stop: 1,
                },
            ));
        }
        let us = (1e6 / self.telemetry_hz) as f32;
        for id in [30.0, 32.0] {
            self.command_long(
                apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [id, us, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        let mut id = [0u8; 16];
        id[..15].copy_from_slice(b"JS_GAIN_DEFAULT");
        self.send(&MavMessage::PARAM_REQUEST_READ(
            apm::PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: v.system_id,
                target_component: v.component_id,
                param_id: mavlink::types::CharArray::from(id),
            },
        ));
    }

    pub(super) fn handle(&mut self, h: &mavlink::MavHeader, msg: MavMessage) {
        let now = Instant::now();
        let shared = self.shared.clone();
        let (m, cv) = &*shared;
        let mut g = lock(m);
        // Frames lost: gaps in the vehicle's sequence numbers (its autopilot component).
        if let Some(v) = g.vehicle
            && h.system_id == u32::from(v.system_id)
            && h.component_id == v.component_id
        {
            if let Some(last) = g.last_seq {
                let gap = h.sequence.wrapping_sub(last).wrapping_sub(1);
                if gap < 128 {
                    g.lost += u64::from(gap);
                }
            }
            g.last_seq = Some(h.sequence);
        }
        // Only the vehicle we talk to (the first autopilot heard) counts.
        if let MavMessage::HEARTBEAT(hb) = &msg {
            if hb.autopilot == apm::MavAutopilot::MAV_AUTOPILOT_INVALID
                || hb.mavtype == apm::MavType::MAV_TYPE_GCS
            {
                return;
            }
            if g.vehicle
                .is_some_and(|v| u32::from(v.system_id) != h.system_id)
            {
                return;
            }
            let armed = hb
                .base_mode
                .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            let old = g.vehicle;
            if let Some(o) = old {
                if o.armed && !armed {
                    let commanded_armed = g.wish.is_some_and(|(c, _)| c.armed);
                    if commanded_armed && !g.we_disarmed {
                        // Its failsafe (it says so in a STATUSTEXT) is the console's failsafe
                        // too; anything else (its buttons, another ground station) is followed.
                        let why = g
                            .statustext
                            .iter()
                            .rev()
                            .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(2))
                            .find(|(_, s)| is_failsafe_text(s))
                            .map(|(_, s)| s.clone());
                        match why {
                            Some(why) => {
                                g.self_disarmed = true;
                                g.notices
                                    .push(format!("the vehicle disarmed itself: {why}"));
                            }
                            None => {
                                // ArduSub may say why just after (its GCS failsafe disarms,
                                // then warns): a failsafe text soon after names it.
                                g.unexplained_disarm = Some(now);
                                g.notices
                                    .push("the vehicle was disarmed on its side".into());
                            }
                        }
                    }
                }
                if o.mode != hb.custom_mode || o.armed != armed {
                    g.notices.push(describe_vehicle(hb.custom_mode, armed));
                }
            }
            if armed {
                g.we_disarmed = false;
            }
            if g.wish.is_none_or(|(c, _)| !c.armed) {
                g.self_disarmed = false;
            }
            g.vehicle = Some(Seen {
                system_id: h.system_id as u8,
                component_id: h.component_id,
                mode: hb.custom_mode,
                armed,
            });
            cv.notify_all();
            return;
        }
        let Some(v) = g.vehicle else { return };
        if h.system_id != u32::from(v.system_id) {
            return;
        }
        match msg {
            MavMessage::ATTITUDE(a) => {
                self.last_attitude = Some(now);
                g.attitude = Some(a.clone());
                g.seq += 1;
                g.received += 1;
                let t = telemetry(&g, &a, &self.map, now);
                g.newest = Some(t);
                cv.notify_all();
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                g.local = Some((now, p));
                cv.notify_all();
            }
            MavMessage::GLOBAL_POSITION_INT(p) => g.global = Some(p),
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                g.servo = Some([
                    s.servo1_raw,
                    s.servo2_raw,
                    s.servo3_raw,
                    s.servo4_raw,
                    s.servo5_raw,
                    s.servo6_raw,
                    s.servo7_raw,
                    s.servo8_raw,
                ]);
            }
            MavMessage::PARAM_VALUE(p)
                if param_name(&p.param_id) == "JS_GAIN_DEFAULT"
                    && p.param_value.is_finite()
                    && (0.1..=1.0).contains(&p.param_value) =>
            {
                g.gain = Some(f64::from(p.param_value));
                cv.notify_all();
            }
            MavMessage::STATUSTEXT(s) => {
                let b: &[u8] = &s.text[..];
                let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
                let text = String::from_utf8_lossy(&b[..end]).into_owned();
                if let Some(gain) = gain_of_statustext(&text) {
                    g.gain = Some(gain);
                }
                if g.statustext.len() >= 16 {
                    g.statustext.pop_front();
                }
                g.statustext.push_back((now, text.clone()));
                if let Some(t) = g.unexplained_disarm
                    && is_failsafe_text(&text)
                {
                    g.unexplained_disarm = None;
                    if now.duration_since(t) < Duration::from_secs(3) {
                        g.notices
                            .push(format!("the vehicle disarmed itself: {text}"));
                        if g.wish.is_some_and(|(c, _)| c.armed) {
                            g.self_disarmed = true;
                        }
                    }
                }
                // Warnings and worse are the pilot's to see, as a ground station shows them
                // (MAV_SEVERITY 0..4); the same text at most once per 10 s.
                if (s.severity as u8) <= apm::MavSeverity::MAV_SEVERITY_WARNING as u8 {
                    g.warned
                        .retain(|(t, _)| now.duration_since(*t) < Duration::from_secs(10));
                    if !g.warned.iter().any(|(_, w)| *w == text) {
                        g.warned.push_back((now, text.clone()));
                        g.notices.push(format!("vehicle says: {text}"));
                    }
                }
            }
            MavMessage::COMMAND_ACK(a) => {
                if a.command == apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM {
                    self.arm_unanswered = 0;
                }
                if a.command == apm::MavCmd::MAV_CMD_REQUEST_MESSAGE
                    && let Some(t0) = g.probe_sent.take()
                {
                    g.probe_samples.push(now.duration_since(t0).as_secs_f64());
                    g.probes_left = g.probes_left.saturating_sub(1);
                }
                // An accepted arm/disarm or mode change holds at once (the next HEARTBEAT,
                // up to a second later, confirms it).
                if a.result == apm::MavResult::MAV_RESULT_ACCEPTED {
                    let wish_armed = g.wish.is_some_and(|(c, _)| c.armed);
                    let asked = g.mode_asked.unwrap_or(SubMode::Manual.number());
                    if let Some(v) = g.vehicle.as_mut() {
                        let before = (v.mode, v.armed);
                        match a.command {
                            apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => v.armed = wish_armed,
                            apm::MavCmd::MAV_CMD_DO_SET_MODE => v.mode = asked,
                            _ => {}
                        }
                        if before != (v.mode, v.armed) {
                            let text = describe_vehicle(v.mode, v.armed);
                            g.notices.push(text);
                        }
                    }
                }
                if a.result != apm::MavResult::MAV_RESULT_ACCEPTED
                    && matches!(
                        a.command,
                        apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                            | apm::MavCmd::MAV_CMD_DO_SET_MODE
                    )
                {
                    let what = if a.command == apm::MavCmd::MAV_CMD_DO_SET_MODE {
                        "setting MANUAL"
                    } else {
                        "arming"
                    };
                    let why = g
                        .statustext
                        .back()
                        .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(1))
                        .map_or_else(|| format!("{:?}", a.result), |(_, s)| s.clone());
                    let text = format!("the vehicle refused {what}: {why}");
                    let repeat = self.last_refusal.as_ref().is_some_and(|(s, t)| {
                        *s == text && now.duration_since(*t) < Duration::from_secs(10)
                    });
                    if !repeat {
                        g.notices.push(text.clone());
                        self.last_refusal = Some((text, now));
                    }
                }
            }
            MavMessage::TIMESYNC(ts)
                if ts.tc1 != 0 && ts.target_system == self.writer.system_id() =>
            {
                let now_ns = self.started.elapsed().as_nanos() as i64;
                let rtt = (now_ns - ts.ts1) as f64 * 1e-9;
                if (0.0..10.0).contains(&rtt) {
                    g.rtt_s = Some(rtt);
                }
            }
            _ => {}
        }
    }
}

/// The pilot gain of ArduSub's "#Gain is 75%" (gain buttons) or "#Gain: 50%" (gain toggle).
/// ArduSub's failsafe texts ("GCS Failsafe", "MYGCS: 255, heartbeat lost" — ArduSub's GCS
/// failsafe, failsafe.cpp, at most every 30 s and not in the first 30 s after boot — "Lost
/// manual control").
/// Not "… Failsafe Cleared", which ends one.
pub(super) fn is_failsafe_text(s: &str) -> bool {
    (s.contains("ailsafe") || s.contains("Lost manual control") || s.contains("heartbeat lost"))
        && !s.contains("Cleared")
}

pub(super) fn gain_of_statustext(text: &str) -> Option<f64> {
    let rest = text
        .strip_prefix("#Gain is ")
        .or_else(|| text.strip_prefix("#Gain: "))?;
    let pct: f64 = rest.trim().trim_end_matches('%').trim().parse().ok()?;
    (10.0..=100.0).contains(&pct).then_some(pct / 100.0)
}

/// ArduSub's mode for the console's pilot mode.
pub(super) fn sub_mode_of(m: VehicleMode) -> SubMode {
    match m {
        VehicleMode::Manual => SubMode::Manual,
        VehicleMode::Stabilise => SubMode::Stabilize,
        VehicleMode::DepthHold => SubMode::AltHold,
    }
}

/// "vehicle MANUAL, armed".
pub(super) fn describe_vehicle(mode: u32, armed: bool) -> String {
    let mode = SubMode::from_number(mode).map_or("?", SubMode::name);
    format!(
        "vehicle {mode}, {}",
        if armed { "armed" } else { "disarmed" }
    )
}

/// The telemetry of the newest ATTITUDE with what else is known.
pub(super) fn telemetry(
    g: &Shared,
    a: &apm::ATTITUDE_DATA,
    map: &MotorMap,
    now: Instant,
) -> Telemetry {
    let (roll, pitch, yaw) = (f64::from(a.roll), f64::from(a.pitch), f64::from(a.yaw));
    let local = g
        .local
        .as_ref()
        .filter(|(t, _)| now.duration_since(*t) < Duration::from_secs(1))
        .map(|(_, p)| p);
    let (xyz, v_ned) = match (local, &g.global) {
        (Some(p), _) => (
            Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)),
            Vector3::new(f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)),
        ),
        (None, Some(gp)) => (
            Vector3::new(0.0, 0.0, -f64::from(gp.relative_alt) / 1000.0),
            Vector3::new(
                f64::from(gp.vx) / 100.0,
                f64::from(gp.vy) / 100.0,
                f64::from(gp.vz) / 100.0,
            ),
        ),
        (None, None) => (Vector3::zeros(), Vector3::zeros()),
    };
    let eta: Eta = Vector6::new(xyz.x, xyz.y, xyz.z, roll, pitch, yaw);
    let pqr = Vector3::new(
        f64::from(a.rollspeed),
        f64::from(a.pitchspeed),
        f64::from(a.yawspeed),
    );
    let u = g.servo.map_or_else(Vector8::zeros, |pwm| {
        map.thruster_commands(&pwm.map(motor_out_of_pwm))
    });
    Telemetry {
        t_s: f64::from(a.time_boot_ms) / 1000.0,
        seq: g.seq,
        eta,
        quaternion_xyzw: quaternion_xyzw(roll, pitch, yaw),
        nu: nu_from(roll, pitch, yaw, v_ned, pqr),
        armed: g.vehicle.is_some_and(|v| v.armed),
        u,
        command_timeout: g.self_disarmed,
        current_ned_m_s: None,
    }
}
