//! The console side: [`ZenohLink`], the console's [`Link`] to a Zenoh vehicle by id.

use super::*;

/// Samples the console holds for its filter before it drops the newest (4 s of every
/// instrument at its rate; the console drains them every tick).
const SAMPLE_INBOX: usize = 1024;

#[derive(Debug, Default)]
pub(super) struct Inbox {
    newest: Option<TelemetryMsg>,
    status: Option<StatusMsg>,
    health: LinkHealth,
    last_seq: Option<u64>,
    /// Sent commands awaiting their echo: seq → send instant (bounded).
    in_flight: VecDeque<(u64, Instant)>,
    rtts_s: Vec<f64>,
}

/// The console's link to a Zenoh vehicle (`zenoh:<vehicle-id>`).
pub struct ZenohLink {
    id: String,
    console: String,
    session: zenoh::Session,
    command: zenoh::pubsub::Publisher<'static>,
    _token: zenoh::liveliness::LivelinessToken,
    _telemetry: zenoh::pubsub::Subscriber<()>,
    _status: zenoh::pubsub::Subscriber<()>,
    _sensors: zenoh::pubsub::Subscriber<()>,
    samples: crossbeam_channel::Receiver<Sample>,
    inbox: Arc<(Mutex<Inbox>, std::sync::Condvar)>,
    seq: u64,
    simulator: bool,
    capabilities: Capabilities,
}

impl std::fmt::Debug for ZenohLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohLink")
            .field("vehicle", &self.id)
            .field("console", &self.console)
            .finish()
    }
}

pub(super) fn inbox_lock(i: &Mutex<Inbox>) -> MutexGuard<'_, Inbox> {
    i.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Inbox {
    /// A telemetry message: counted, sequence gaps counted as lost, and the round trip of every
    /// command it acknowledges (`command_seq`) measured from when it was sent.
    pub(super) fn on_telemetry(&mut self, t: TelemetryMsg, now: Instant) {
        self.health.received += 1;
        if let Some(prev) = self.last_seq
            && t.seq > prev + 1
        {
            self.health.lost += t.seq - prev - 1;
        }
        self.last_seq = Some(t.seq);
        if let Some(cs) = t.command_seq {
            while let Some(&(seq, at)) = self.in_flight.front() {
                if seq > cs {
                    break;
                }
                self.in_flight.pop_front();
                if seq == cs {
                    let rtt = now.saturating_duration_since(at).as_secs_f64();
                    self.health.last_rtt_s = Some(rtt);
                    if self.rtts_s.len() < 1_000_000 {
                        self.rtts_s.push(rtt);
                    }
                }
            }
        }
        self.newest = Some(t);
    }
}

/// The vehicle's status, queried until it answers or `timeout` passes.
fn query_status(
    session: &zenoh::Session,
    id: &str,
    timeout: Duration,
) -> Result<StatusMsg, LinkError> {
    let mut st = None;
    let deadline = Instant::now() + timeout;
    while st.is_none() && Instant::now() < deadline {
        let replies = session
            .get(wire::status_key(id))
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(zerr("querying the vehicle's status"))?;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                // A reply that does not parse counts as none (the error below says so).
                st = StatusMsg::parse(&s.payload().to_bytes()).ok();
            }
        }
        if st.is_none() {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    st.ok_or_else(|| LinkError::NoVehicle {
        link: format!("zenoh:{id}"),
        waited_s: timeout.as_secs_f64(),
    })
}

impl ZenohLink {
    /// Connects to vehicle `id` as console `console` and waits up to `timeout` for its first
    /// telemetry (an error naming the vehicle when it is not on the network).
    pub fn connect(
        id: &str,
        console: &str,
        opts: &ZenohOptions,
        timeout: Duration,
    ) -> Result<ZenohLink, LinkError> {
        validate_vehicle_id(id).map_err(|e| LinkError::BadSpec {
            spec: format!("zenoh:{id}"),
            why: e.to_string(),
        })?;
        let session = open_session(opts)?;
        let inbox: Arc<(Mutex<Inbox>, std::sync::Condvar)> = Arc::default();
        let telemetry = {
            let inbox = inbox.clone();
            session
                .declare_subscriber(wire::telemetry_key(id))
                .callback(move |s| {
                    let (m, cv) = &*inbox;
                    let mut g = inbox_lock(m);
                    match TelemetryMsg::parse(&s.payload().to_bytes()) {
                        Ok(t) => {
                            g.on_telemetry(t, Instant::now());
                            cv.notify_all();
                        }
                        Err(_) => g.health.malformed += 1,
                    }
                })
                .wait()
                .map_err(zerr("subscribing to telemetry"))?
        };
        let status = {
            let inbox = inbox.clone();
            session
                .declare_subscriber(wire::status_key(id))
                .callback(move |s| {
                    if let Ok(st) = StatusMsg::parse(&s.payload().to_bytes()) {
                        inbox_lock(&inbox.0).status = Some(st);
                    }
                })
                .wait()
                .map_err(zerr("subscribing to status"))?
        };
        let (sample_tx, samples) = crossbeam_channel::bounded::<Sample>(SAMPLE_INBOX);
        let sensors = {
            let inbox = inbox.clone();
            let id = id.to_owned();
            session
                .declare_subscriber(wire::sensors_key(&id))
                .callback(
                    move |s| match SensorsMsg::parse(&s.payload().to_bytes(), &id) {
                        Ok(m) => {
                            for x in &m.samples {
                                let sample = x.sample();
                                if sample_tx.try_send(sample).is_err() {
                                    // The console stopped draining: counted per instrument.
                                    inbox_lock(&inbox.0).health.samples_dropped
                                        [sample.reading.kind()] += 1;
                                }
                            }
                        }
                        Err(_) => inbox_lock(&inbox.0).health.malformed += 1,
                    },
                )
                .wait()
                .map_err(zerr("subscribing to sensor samples"))?
        };
        let token = session
            .liveliness()
            .declare_token(wire::console_key(id, console))
            .wait()
            .map_err(zerr("declaring the console's liveliness token"))?;
        let command = session
            .declare_publisher(wire::command_key(id))
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr("declaring the command publisher"))?;
        // The vehicle's status says what it is (a simulator takes `sim` controls).
        let st = query_status(&session, id, timeout)?;
        Ok(ZenohLink {
            id: id.to_owned(),
            console: console.to_owned(),
            session,
            command,
            _token: token,
            _telemetry: telemetry,
            _status: status,
            _sensors: sensors,
            samples,
            inbox,
            seq: 0,
            simulator: st.kind == "simulator",
            capabilities: st.capabilities,
        })
    }

    /// Link health now.
    pub fn health(&self) -> LinkHealth {
        inbox_lock(&self.inbox.0).health
    }

    /// Every command → telemetry round trip measured so far, s.
    pub fn round_trips_s(&self) -> Vec<f64> {
        inbox_lock(&self.inbox.0).rtts_s.clone()
    }

    /// The vehicle's newest status.
    pub fn status(&self) -> Option<StatusMsg> {
        inbox_lock(&self.inbox.0).status.clone()
    }

    /// One command → telemetry round trip: sends a disarmed, neutral command and waits up to
    /// `timeout` for the telemetry that echoes it. Returns the round trip, s (None: no echo).
    pub fn exchange(&mut self, timeout: Duration) -> Result<Option<f64>, LinkError> {
        let before = inbox_lock(&self.inbox.0).rtts_s.len();
        self.send(&Command::NEUTRAL)?;
        let (m, cv) = &*self.inbox;
        let g = inbox_lock(m);
        let (g, _) = cv
            .wait_timeout_while(g, timeout, |i| i.rtts_s.len() == before)
            .unwrap_or_else(|e| e.into_inner());
        Ok((g.rtts_s.len() > before).then(|| g.rtts_s[g.rtts_s.len() - 1]))
    }

    /// Gives up command of the vehicle (another console may take it).
    pub fn release(&mut self) -> Result<(), LinkError> {
        self.seq += 1;
        let mut m = CommandMsg::of(
            &Command::NEUTRAL,
            &self.id,
            &self.console,
            self.seq,
            unix_now_s(),
        );
        m.release = true;
        let bytes = encode("command", &m)?;
        self.command
            .put(bytes)
            .wait()
            .map_err(zerr("publishing a command"))
    }
}

pub(super) fn telemetry_of(m: &TelemetryMsg) -> Telemetry {
    Telemetry {
        t_s: m.t_s,
        seq: m.seq,
        eta: Vector6::from(m.eta),
        quaternion_xyzw: m.quaternion_xyzw,
        nu: Vector6::from(m.nu),
        armed: m.armed,
        u: m.u.into(),
        command_timeout: m.failsafe.command_timeout || m.failsafe.console_lost,
        current_ned_m_s: m.current_ned_m_s.map(Into::into),
        tether: m
            .tether_pull_ned_n
            .map(|pull| tether_plant::cable::CableSnapshot {
                pull_ned_n: pull,
                payout_m: m.tether_payout_m.unwrap_or(f64::NAN),
                ..Default::default()
            }),
        // tether's Zenoh telemetry has no camera mount.
        camera_mount: None,
        battery: m.battery.map(|b| b.battery()),
    }
}

impl Link for ZenohLink {
    fn describe(&self) -> String {
        format!("zenoh:{}", self.id)
    }

    fn clock(&self) -> LinkClock {
        LinkClock::Realtime
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            sim_control: self.simulator && self.capabilities.sim_control,
            ..self.capabilities
        }
    }

    fn send(&mut self, cmd: &Command) -> Result<(), LinkError> {
        cmd.validate()?;
        self.seq += 1;
        let m = CommandMsg::of(cmd, &self.id, &self.console, self.seq, unix_now_s());
        let bytes = encode("command", &m)?;
        {
            let mut g = inbox_lock(&self.inbox.0);
            if g.in_flight.len() >= 256 {
                g.in_flight.pop_front();
            }
            g.in_flight.push_back((self.seq, Instant::now()));
        }
        self.command
            .put(bytes)
            .wait()
            .map_err(zerr("publishing a command"))
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<Telemetry>, LinkError> {
        let (m, cv) = &*self.inbox;
        let mut g = inbox_lock(m);
        if g.newest.is_none() && !timeout.is_zero() {
            g = cv
                .wait_timeout_while(g, timeout, |i| i.newest.is_none())
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
        Ok(g.newest.take().map(|t| telemetry_of(&t)))
    }

    fn health(&self) -> Option<LinkHealth> {
        Some(ZenohLink::health(self))
    }

    fn sensor_samples(&mut self, out: &mut Vec<Sample>) {
        out.extend(self.samples.try_iter());
    }

    fn sim_control(&mut self, ctl: &SimControl) -> Result<(), LinkError> {
        if !self.simulator {
            return Err(LinkError::NotASimulator {
                what: ctl.describe(),
                link: self.describe(),
            });
        }
        let m = SimMsg::of(ctl, &self.id, &self.console);
        let bytes = encode("simulator control", &m)?;
        self.session
            .put(wire::sim_key(&self.id), bytes)
            .wait()
            .map_err(zerr("publishing a simulator control"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry(seq: u64, command_seq: Option<u64>) -> TelemetryMsg {
        TelemetryMsg {
            v: SCHEMA_VERSION,
            vehicle: "rov1".into(),
            seq,
            t_s: seq as f64 * 0.02,
            sent_unix_s: 0.0,
            eta: [0.0; 6],
            quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
            nu: [0.0; 6],
            u: [0.0; 8],
            depth_m: 0.0,
            armed: true,
            mode: "armed".into(),
            failsafe: FailsafeFlags::default(),
            capabilities: Capabilities::SIMULATOR,
            commander: None,
            command_seq,
            current_ned_m_s: None,
            tether_pull_ned_n: None,
            tether_payout_m: None,
            battery: None,
        }
    }

    #[test]
    fn telemetry_counts_gaps_as_lost_and_measures_each_acknowledged_command() {
        let mut inbox = Inbox::default();
        let t0 = Instant::now();
        let ms = Duration::from_millis;
        inbox
            .in_flight
            .extend([(1, t0), (2, t0 + ms(5)), (3, t0 + ms(10))]);
        inbox.on_telemetry(telemetry(10, None), t0);
        inbox.on_telemetry(telemetry(13, Some(2)), t0 + ms(25));
        // 11 and 12 lost; command 2 acknowledged 20 ms after it went, 1 (never echoed) dropped.
        assert_eq!((inbox.health.received, inbox.health.lost), (2, 2));
        assert_eq!(inbox.rtts_s.len(), 1);
        assert!((inbox.rtts_s[0] - 0.020).abs() < 1e-9, "{:?}", inbox.rtts_s);
        assert_eq!(inbox.in_flight.len(), 1);
        assert_eq!(inbox.newest.as_ref().map(|t| t.seq), Some(13));
        // An older message does not count as lost (no negative gap).
        inbox.on_telemetry(telemetry(12, None), t0 + ms(30));
        assert_eq!(inbox.health.lost, 2);
    }

    #[test]
    fn a_cable_rides_on_zenoh_telemetry_and_an_untethered_message_is_as_before() {
        let plain = telemetry(1, None);
        let text = String::from_utf8(serde_json::to_vec(&plain).unwrap()).unwrap();
        assert!(!text.contains("tether"), "{text}");
        assert_eq!(telemetry_of(&plain).tether, None);
        let mut m = telemetry(2, None);
        m.tether_pull_ned_n = Some([1.5, -0.5, 0.25]);
        m.tether_payout_m = Some(50.0);
        let back = TelemetryMsg::parse(&serde_json::to_vec(&m).unwrap()).unwrap();
        assert_eq!(back, m);
        let cable = telemetry_of(&back).tether.unwrap();
        assert_eq!(
            (cable.pull_ned_n, cable.payout_m),
            ([1.5, -0.5, 0.25], 50.0)
        );
        // The shape stays on the simulator's side.
        assert_eq!(cable.points, 0);
    }
}
