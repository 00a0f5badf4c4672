//! The embedded simulator's tests: lock-step and real-time stepping, its failsafe, outages,
//! allocation of wrench commands, and its instruments' samples.
use super::*;
use nalgebra::{Vector3, Vector6};

fn cfg() -> SimConfig {
    SimConfig::new(
        Params::bluerov2_heavy(),
        State::at_rest(&Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)),
    )
}

fn vertical_down() -> Command {
    // T5..T8 are the vertical thrusters; the sign that pushes down is the one whose
    // column of T has Z > 0.
    let t = *Params::bluerov2_heavy().t();
    let mut u = Vector8::zeros();
    for j in 4..8 {
        u[j] = 0.5 * t[(2, j)].signum();
    }
    Command::thrusters(true, u)
}

#[test]
fn lockstep_advances_one_period_per_recv_and_follows_commands() {
    let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
    assert_eq!(link.clock(), LinkClock::Lockstep);
    let first = link.recv(Duration::ZERO).unwrap().unwrap();
    assert_eq!((first.t_s, first.seq), (0.0, 1), "the initial state first");
    assert_eq!(first.eta[2], 10.0);
    link.send(&vertical_down()).unwrap();
    let mut last = None;
    for _ in 0..100 {
        last = link.recv(Duration::ZERO).unwrap();
    }
    let t = last.unwrap();
    assert!((t.t_s - 1.0).abs() < 1e-9 && t.seq == 101);
    assert!(t.armed && t.nu[2] > 0.05, "diving: w = {}", t.nu[2]);
    assert!(t.eta[2] > 10.0);
}

#[test]
fn the_vehicle_disarms_itself_when_commands_stop() {
    let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
    link.recv(Duration::ZERO).unwrap().unwrap();
    link.send(&vertical_down()).unwrap();
    // 1 s timeout: still armed after 100 periods (1.00 s), disarmed on the 101st.
    let mut armed_until = 0.0;
    for _ in 0..150 {
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        if t.armed {
            armed_until = t.t_s;
        } else {
            assert!(t.command_timeout && t.u.iter().all(|x| *x == 0.0));
        }
    }
    assert!((armed_until - 1.0).abs() < 0.011, "{armed_until}");
    // A new armed command re-arms and clears the flag.
    link.send(&vertical_down()).unwrap();
    let t = link.recv(Duration::ZERO).unwrap().unwrap();
    assert!(t.armed && !t.command_timeout);
}

#[test]
fn a_disarmed_vehicle_floats_up_to_the_surface_and_stays_there() {
    let mut c = cfg();
    c.initial = State::at_rest(&Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0));
    let mut link = EmbeddedSim::lockstep(&c).unwrap();
    // Rising at 0.17 m/s: at the surface after ≈6 s; 20 s in all.
    let mut first_at_surface = None;
    for _ in 0..2000 {
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        assert!(
            t.eta[2] >= 0.0,
            "above the water at {} s: z = {}",
            t.t_s,
            t.eta[2]
        );
        if t.eta[2] == 0.0 && first_at_surface.is_none() {
            first_at_surface = Some(t.t_s);
        }
    }
    let t = first_at_surface.unwrap();
    assert!((5.0..8.0).contains(&t), "surfaced at {t} s");
    let last = link.recv(Duration::ZERO).unwrap().unwrap();
    assert_eq!(last.eta[2], 0.0);
    assert!(
        last.nu[2].abs() < 1e-9,
        "no vertical speed left: {}",
        last.nu[2]
    );
}

#[test]
fn outage_drops_telemetry_for_its_duration_only() {
    let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
    link.sim_control(&SimControl::Outage { duration_s: 0.5 })
        .unwrap();
    let silent = (0..100)
        .filter(|_| link.recv(Duration::ZERO).unwrap().is_none())
        .count();
    assert_eq!(silent, 50, "0.00..0.49 s silent, telemetry again at 0.50 s");
}

#[test]
fn invalid_commands_and_controls_are_errors() {
    let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
    let mut u = Vector8::zeros();
    u[3] = f64::NAN;
    let c = Command::thrusters(true, u);
    assert!(matches!(link.send(&c), Err(LinkError::Invalid { .. })));
    let w = Command::wrench(true, Vector6::new(0.1, f64::INFINITY, 0.0, 0.0, 0.0, 0.0));
    assert!(matches!(link.send(&w), Err(LinkError::Invalid { .. })));
    assert!(
        link.sim_control(&SimControl::SetCurrent(Vector3::new(
            f64::INFINITY,
            0.0,
            0.0
        )))
        .is_err()
    );
    assert!(
        link.sim_control(&SimControl::SetUncertainty {
            fraction: 1.5,
            seed: 1
        })
        .is_err()
    );
    let mut bad = cfg();
    bad.period_s = 0.0105;
    assert!(matches!(
        EmbeddedSim::lockstep(&bad),
        Err(LinkError::Vehicle(tether_plant::SimError::BadPeriod { .. }))
    ));
}

#[test]
fn a_wrench_command_is_allocated_by_the_vehicle_like_the_autopilot_does() {
    let plant = Params::bluerov2_heavy();
    let mut link = EmbeddedSim::lockstep(&cfg()).unwrap();
    link.recv(Duration::ZERO).unwrap().unwrap();
    // Half stick surge: τ = 0.5 · full stick in X through the pseudo-inverse.
    let w = Vector6::new(0.5, 0.0, 0.0, 0.0, 0.0, 0.0);
    link.send(&Command::wrench(true, w)).unwrap();
    let t = link.recv(Duration::ZERO).unwrap().unwrap();
    let full = max_pure_wrench(&plant);
    let expected = Allocator::new(&plant, AllocationMethod::Pinv)
        .allocate(&w.component_mul(&full))
        .u;
    assert_eq!(t.u, expected);
    let tau = plant.t() * plant.thrust_curve().forces_n(&t.u);
    assert!((tau[0] - 0.5 * full[0]).abs() < 1e-9, "X = {}", tau[0]);
    for k in 1..6 {
        assert!(tau[k].abs() < 1e-9, "pure surge: τ[{k}] = {}", tau[k]);
    }
    // Disarmed: neutral whatever the wrench.
    link.send(&Command::wrench(false, w)).unwrap();
    let t = link.recv(Duration::ZERO).unwrap().unwrap();
    assert!(!t.armed && t.u.iter().all(|x| *x == 0.0));
}

#[test]
fn realtime_thread_streams_the_newest_telemetry_and_stops_on_drop() {
    let mut link = EmbeddedSim::realtime(&cfg()).unwrap();
    link.send(&vertical_down()).unwrap();
    let first = link.recv(Duration::from_secs(1)).unwrap().unwrap();
    let mut newest = first;
    // Ten telemetry periods of wall time.
    let until = Instant::now() + Duration::from_millis(100);
    while Instant::now() < until {
        link.send(&vertical_down()).unwrap();
        if let Some(t) = link.recv(Duration::from_millis(20)).unwrap() {
            assert!(t.seq > newest.seq, "sequence grows");
            newest = t;
        }
    }
    assert!(
        newest.seq >= first.seq + 5,
        "{} → {}",
        first.seq,
        newest.seq
    );
    assert!(newest.armed);
    // Dropping joins the simulator thread (the test would hang if it did not end).
    drop(link);
}

fn with_sensors(suite: SensorSuite) -> SimConfig {
    SimConfig {
        sensors: Some(SensorSetup {
            suite,
            seed: 4,
            seabed_depth_m: 30.0,
            queue: SAMPLE_QUEUE,
        }),
        ..cfg()
    }
}

/// Issue #46: a console that stops draining its sensor queue loses samples, and the link says
/// which instrument's and how many, not just that telemetry is late.
#[test]
fn a_stalled_consumer_sees_its_dropped_samples_per_sensor_in_link_health() {
    use tether_plant::sensors::SensorKind;
    let mut small = with_sensors(SensorSuite::full());
    if let Some(s) = small.sensors.as_mut() {
        s.queue = 8;
    }
    let mut link = EmbeddedSim::realtime(&small).unwrap();
    assert_eq!(
        link.health().map(|h| h.samples_dropped_total()),
        Some(0),
        "nothing dropped at the start"
    );
    // Telemetry is taken, the samples are not: 8 fit, the rest of 0.3 s is dropped.
    let mut samples = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(300) {
        link.recv(Duration::from_millis(20)).unwrap();
    }
    let h = link.health().unwrap();
    let imu = h.samples_dropped[SensorKind::Imu];
    // 100 Hz for ≥ 0.3 s less the 8 the queue held (the thread may lag the wall clock a little).
    assert!(imu >= 15, "{h:?}");
    assert!(h.samples_dropped[SensorKind::Depth] >= 1, "{h:?}");
    assert_eq!(
        h.samples_dropped_total(),
        h.samples_dropped.iter().map(|(_, n)| n).sum::<u64>()
    );
    assert!(!h.has_wire());
    // Drained, the queue holds exactly its 8.
    link.sensor_samples(&mut samples);
    assert_eq!(samples.len(), 8);
    // Lock-step and sensorless simulators have no queue, so no health.
    assert!(EmbeddedSim::lockstep(&small).unwrap().health().is_none());
    assert!(EmbeddedSim::realtime(&cfg()).unwrap().health().is_none());
}

#[test]
fn a_simulator_with_sensors_delivers_stamped_samples_and_takes_sensor_outages() {
    use tether_plant::sensors::{Reading, SensorKind};
    let mut link = EmbeddedSim::lockstep(&with_sensors(SensorSuite::full())).unwrap();
    assert!(link.capabilities().sensors);
    assert!(
        !EmbeddedSim::lockstep(&cfg())
            .unwrap()
            .capabilities()
            .sensors
    );
    let mut samples = Vec::new();
    let mut per = PerSensor::splat(0usize);
    let mut newest_t = 0.0;
    for _ in 0..300 {
        let t = link.recv(Duration::ZERO).unwrap().unwrap();
        newest_t = t.t_s;
        link.sensor_samples(&mut samples);
        for s in samples.drain(..) {
            // Taken at or before the telemetry's time; the USBL's 0.5 s late.
            assert!(s.taken_s <= t.t_s + 1e-9, "{s:?} at {}", t.t_s);
            per[s.reading.kind()] += 1;
            // The disarmed vehicle rises slowly: the reading follows the true depth.
            if let Reading::Depth { depth_m } = s.reading {
                assert!(
                    (depth_m - t.eta[2]).abs() < 0.02,
                    "{depth_m} vs {}",
                    t.eta[2]
                );
            }
        }
    }
    // 3 s: the IMU at 100 Hz, the USBL at 1 Hz (its first fix arrives at 0.5 s).
    assert!((295..=301).contains(&per[SensorKind::Imu]), "{per:?}");
    assert!((2..=4).contains(&per[SensorKind::Usbl]), "{per:?}");
    assert!(per.iter().all(|(_, n)| *n > 0), "{per:?}");
    // A 1 s DVL outage: nothing from it, the others go on.
    link.sim_control(&SimControl::SensorOutage {
        sensor: SensorKind::Dvl,
        duration_s: 1.0,
    })
    .unwrap();
    let mut dvl = 0;
    for _ in 0..90 {
        link.recv(Duration::ZERO).unwrap();
        link.sensor_samples(&mut samples);
        dvl += samples
            .drain(..)
            .filter(|s| s.reading.kind() == SensorKind::Dvl && s.taken_s > newest_t)
            .count();
    }
    assert_eq!(dvl, 0);
    // An outage of a sensor the suite lacks, or on a simulator without sensors: refused.
    let mut np = EmbeddedSim::lockstep(&with_sensors(SensorSuite::no_position())).unwrap();
    let e = np
        .sim_control(&SimControl::SensorOutage {
            sensor: SensorKind::Usbl,
            duration_s: 1.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("`no-position` has none"), "{e}");
    let e = EmbeddedSim::lockstep(&cfg())
        .unwrap()
        .sim_control(&SimControl::SensorOutage {
            sensor: SensorKind::Depth,
            duration_s: 1.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("no sensors"), "{e}");
}

#[test]
fn a_realtime_simulator_queues_every_sample_for_the_topside() {
    use tether_plant::sensors::SensorKind;
    let mut link = EmbeddedSim::realtime(&with_sensors(SensorSuite::full())).unwrap();
    let mut samples = Vec::new();
    let until = Instant::now() + Duration::from_millis(300);
    while Instant::now() < until {
        // Telemetry is newest-only; samples are all kept.
        let _newest = link.recv(Duration::from_millis(20)).unwrap();
        link.sensor_samples(&mut samples);
    }
    let imu: Vec<f64> = samples
        .iter()
        .filter(|s| s.reading.kind() == SensorKind::Imu)
        .map(|s| s.taken_s)
        .collect();
    assert!(imu.len() >= 20, "{} IMU samples in 0.3 s", imu.len());
    // None lost between two drains: consecutive 10 ms apart.
    for w in imu.windows(2) {
        assert!((w[1] - w[0] - 0.01).abs() < 1e-6, "{w:?}");
    }
}

#[test]
fn neutral_disarms_exactly_as_the_neutral_command_does() {
    // The Zenoh server's console-lost and stop paths call `neutral` (it cannot fail); it must
    // leave the vehicle as `apply(&Command::NEUTRAL)` would.
    let driven = || {
        let mut v = Vehicle::new(&cfg()).unwrap();
        v.apply(&vertical_down()).unwrap();
        for _ in 0..10 {
            v.advance().unwrap();
        }
        assert!(v.armed() && v.u != Vector8::zeros());
        v
    };
    let (mut a, mut b) = (driven(), driven());
    a.neutral();
    b.apply(&Command::NEUTRAL).unwrap();
    assert!(!a.armed());
    assert_eq!(a.u, b.u);
    assert_eq!(a.u, Vector8::zeros());
    assert_eq!(a.last_command_t_s, b.last_command_t_s);
    assert_eq!(a.armed(), b.armed());
}

#[test]
fn a_tethered_simulator_reports_the_cable_in_its_telemetry() {
    use tether_plant::cable::{CableParams, TetherSpec};
    // 12 m of Fathom from 10 m down to the surface above, in a 0.3 m/s current: the cable
    // streams down-current and drags the vehicle with it.
    let mut c = cfg();
    c.env = Environment::with_current(Vector3::new(0.3, 0.0, 0.0));
    c.tether = Some(TetherSpec::to_surface(
        CableParams::fathom(12.0),
        Vector3::new(-0.2, 0.0, 0.0),
    ));
    let mut link = EmbeddedSim::lockstep(&c).unwrap();
    let first = link.recv(Duration::ZERO).unwrap().unwrap();
    let cable = first.tether.unwrap();
    // 10 segments of 1.2 m (the default is at least 10): 11 nodes, the last on the boat.
    assert_eq!((cable.points, cable.payout_m), (11, 12.0));
    assert_eq!(cable.nodes()[10], [0.0, 0.0, 0.0]);
    let mut last = first;
    for _ in 0..6000 {
        last = link.recv(Duration::ZERO).unwrap().unwrap();
    }
    let cable = last.tether.unwrap();
    eprintln!(
        "after 60 s: pull {:?} N, vehicle at {:?}",
        cable.pull_ned_n, last.eta
    );
    // Free, the (buoyant) vehicle drifts with the water: 16 m in 60 s. On 12 m of cable it is
    // held within the cable's reach of the boat (and a little stretch), the cable pulling it
    // back up-current.
    let mut free = EmbeddedSim::lockstep(&SimConfig {
        tether: None,
        ..c.clone()
    })
    .unwrap();
    let mut drift = free.recv(Duration::ZERO).unwrap().unwrap();
    for _ in 0..6000 {
        drift = free.recv(Duration::ZERO).unwrap().unwrap();
    }
    assert!(drift.eta[0] > 15.0, "{:?}", drift.eta);
    let reach = Vector3::new(last.eta[0], last.eta[1], last.eta[2]).norm();
    assert!(reach < 12.0 * 1.01 + 0.2, "{:?}", last.eta);
    assert!(
        cable.pull_ned_n[0] < -0.5,
        "held back up-current: {:?}",
        cable.pull_ned_n
    );
    // Out of reach: named.
    c.tether = Some(TetherSpec::to_surface(
        CableParams::fathom(5.0),
        Vector3::zeros(),
    ));
    let e = EmbeddedSim::lockstep(&c).unwrap_err().to_string();
    assert!(e.contains("10.0 m from the attachment point"), "{e}");
}
