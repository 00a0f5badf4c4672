use super::*;
use nalgebra::UnitQuaternion;

fn at(eta: [f64; 6], nu: [f64; 6]) -> State {
    State::from_eta(&Vector6::from(eta), &Vector6::from(nu))
}

const G: f64 = 112.8 / 11.5;

/// Runs a bank for `seconds` at 100 Hz on a fixed state; returns every delivered sample.
fn run(bank: &mut SensorBank, state: &State, env: &Environment, seconds: f64) -> Vec<Sample> {
    let mut out = Vec::new();
    let n = (seconds * 100.0).round() as usize;
    for k in 0..=n {
        out.extend_from_slice(bank.sample(k as f64 * 0.01, state, env).as_slice());
    }
    out
}

#[test]
fn the_same_seed_gives_the_same_samples_bit_for_bit() {
    let s = at(
        [1.0, 2.0, 10.0, 0.1, -0.05, 0.7],
        [0.2, 0.0, 0.0, 0.0, 0.0, 0.1],
    );
    let env = Environment::default();
    let a = run(
        &mut SensorBank::new(SensorSuite::full(), G, 7),
        &s,
        &env,
        5.0,
    );
    let b = run(
        &mut SensorBank::new(SensorSuite::full(), G, 7),
        &s,
        &env,
        5.0,
    );
    let c = run(
        &mut SensorBank::new(SensorSuite::full(), G, 8),
        &s,
        &env,
        5.0,
    );
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn each_sensor_delivers_at_its_rate() {
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let env = Environment::default(); // seabed 30 m: altitude 20 m, the A50's 7.5 Hz mode
    let samples = run(
        &mut SensorBank::new(SensorSuite::full(), G, 1),
        &s,
        &env,
        10.0,
    );
    let count = |k: SensorKind| samples.iter().filter(|x| x.reading.kind() == k).count();
    assert_eq!(count(SensorKind::Imu), 1001);
    assert_eq!(count(SensorKind::Depth), 201);
    assert_eq!(count(SensorKind::Compass), 101);
    // USBL: taken at 0, 1, …, 9 s, delivered 0.5 s later; the one taken at 10 s is in flight.
    assert_eq!(count(SensorKind::Usbl), 10);
    // 7.5 Hz on a 100 Hz grid: a ping every 14 ticks (0.14 s) at most, 71–76 in 10 s.
    let dvl = count(SensorKind::Dvl);
    assert!((71..=76).contains(&dvl), "{dvl}");
}

#[test]
fn the_usbl_fix_arrives_late_stamped_with_the_time_it_was_taken() {
    let s = at([3.0, 4.0, 12.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let mut bank = SensorBank::new(SensorSuite::full(), G, 3);
    let env = Environment::default();
    let first = (0..100)
        .find_map(|k| {
            let t = k as f64 * 0.01;
            bank.sample(t, &s, &env)
                .as_slice()
                .iter()
                .find(|x| x.reading.kind() == SensorKind::Usbl)
                .map(|x| (t, *x))
        })
        .unwrap();
    assert!((first.0 - 0.5).abs() < 1e-9, "delivered at {}", first.0);
    assert_eq!(first.1.taken_s, 0.0);
    let Reading::Usbl { sigma_m, .. } = first.1.reading else {
        panic!()
    };
    // Slant range 13 m: 1 % is 0.13 m, above the 0.1 m floor.
    assert!((sigma_m - 0.13).abs() < 1e-12, "{sigma_m}");
}

#[test]
fn noise_and_bias_have_their_datasheet_sizes() {
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.3], [0.0; 6]);
    let env = Environment::default();
    let mut bank = SensorBank::new(SensorSuite::full(), G, 11);
    let b = *bank.biases();
    let samples = run(&mut bank, &s, &env, 60.0);
    let mut depth = Vec::new();
    let mut gyro_x = Vec::new();
    let mut acc_z = Vec::new();
    for x in &samples {
        match x.reading {
            Reading::Depth { depth_m } => depth.push(depth_m - 10.0),
            Reading::Imu {
                gyro_rad_s,
                specific_force_m_s2,
            } => {
                gyro_x.push(gyro_rad_s.x - b.gyro_rad_s.x);
                acc_z.push(specific_force_m_s2.z - b.accel_m_s2.z);
            }
            _ => {}
        }
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        (m, sd)
    };
    let (m, sd) = stats(&depth);
    assert!(
        m.abs() < 3e-4 && (sd / 0.002 - 1.0).abs() < 0.1,
        "depth {m} {sd}"
    );
    let (m, sd) = stats(&gyro_x);
    assert!(
        m.abs() < 3e-5 && (sd / 4.9e-4 - 1.0).abs() < 0.05,
        "gyro {m} {sd}"
    );
    // At rest the accelerometer reads the reaction to gravity: −g on the z (down) axis.
    let (m, sd) = stats(&acc_z);
    assert!(
        (m + G).abs() < 5e-4 && (sd / 6.9e-3 - 1.0).abs() < 0.05,
        "acc {m} {sd}"
    );
    assert!(b.gyro_rad_s.norm() > 0.0 && b.gyro_rad_s.norm() < 1.7e-3 * 5.0);
    assert!((b.hard_iron_ut.norm() - 0.05).abs() < 1e-12);
}

#[test]
fn specific_force_tilts_with_the_vehicle_and_sees_centripetal_acceleration() {
    let mut suite = SensorSuite::full();
    let imu = suite.imu.as_mut().unwrap();
    imu.accel_noise_m_s2 = 0.0;
    imu.accel_bias_m_s2 = 0.0;
    // Rolled 0.3 rad, surging at 0.5 m/s and turning at 0.2 rad/s: f = ω × v − Rᵀ g.
    let s = at(
        [0.0, 0.0, 10.0, 0.3, 0.0, 0.0],
        [0.5, 0.0, 0.0, 0.0, 0.0, 0.2],
    );
    let mut bank = SensorBank::new(suite, G, 2);
    let env = Environment::default();
    bank.sample(0.0, &s, &env);
    let got = bank.sample(0.01, &s, &env);
    let f = got
        .as_slice()
        .iter()
        .find_map(|x| match x.reading {
            Reading::Imu {
                specific_force_m_s2,
                ..
            } => Some(specific_force_m_s2),
            _ => None,
        })
        .unwrap();
    let r = UnitQuaternion::from_euler_angles(0.3, 0.0, 0.0);
    let want = Vector3::new(0.0, 0.1, 0.0) - r.inverse_transform_vector(&Vector3::new(0.0, 0.0, G));
    assert!((f - want).norm() < 1e-12, "{f} vs {want}");
    // Rolled starboard down, "up" leans to port: f_y = ω_z u − g sin φ.
    assert!((f.y - (0.1 - G * 0.3f64.sin())).abs() < 1e-12);
}

#[test]
fn the_compass_errs_by_its_hard_iron_residual_and_no_more() {
    let mut suite = SensorSuite::full();
    suite.compass.as_mut().unwrap().noise_rad = 0.0;
    for psi in [-3.0, -1.0, 0.0, 0.5, 2.5] {
        let s = at([0.0, 0.0, 10.0, 0.0, 0.0, psi], [0.0; 6]);
        let mut bank = SensorBank::new(suite.clone(), G, 5);
        let got = bank.sample(0.0, &s, &Environment::default());
        let h = got
            .as_slice()
            .iter()
            .find_map(|x| match x.reading {
                Reading::Compass { heading_rad } => Some(heading_rad),
                _ => None,
            })
            .unwrap();
        let err = wrap_pi(h - psi).abs();
        // |δψ| ≤ asin(b/H) = asin(0.05/18) = 2.8 mrad.
        assert!(err <= (0.05f64 / 18.0).asin() + 1e-12, "ψ {psi}: {err}");
    }
}

#[test]
fn the_dvl_has_bottom_lock_only_within_its_altitude_range() {
    let suite = SensorSuite::full();
    let env = Environment {
        seabed_depth_m: Some(60.0),
        ..Environment::default()
    };
    // 55 m above the seabed: beyond the A50's 50 m.
    let high = at([0.0, 0.0, 5.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let mut bank = SensorBank::new(suite.clone(), G, 4);
    let got = run(&mut bank, &high, &env, 2.0);
    assert!(got.iter().all(|x| x.reading.kind() != SensorKind::Dvl));
    assert_eq!(bank.health()[SensorKind::Dvl].bottom_lock, Some(false));
    // 10 m above it: locks, reports the altitude.
    let low = at(
        [0.0, 0.0, 50.0, 0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let mut bank = SensorBank::new(suite, G, 4);
    let got = run(&mut bank, &low, &env, 2.0);
    let alt: Vec<f64> = got
        .iter()
        .filter_map(|x| match x.reading {
            Reading::Dvl { altitude_m, .. } => Some(altitude_m),
            _ => None,
        })
        .collect();
    assert!(!alt.is_empty() && alt.iter().all(|a| (a - 10.0).abs() < 1e-12));
    assert_eq!(bank.health()[SensorKind::Dvl].bottom_lock, Some(true));
}

#[test]
fn an_outage_silences_a_sensor_for_its_duration() {
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let env = Environment::default();
    let mut bank = SensorBank::new(SensorSuite::full(), G, 9);
    bank.set_outage(SensorKind::Usbl, 2.0, 10.0);
    bank.set_outage(SensorKind::Depth, 1.0, 0.5);
    let got = run(&mut bank, &s, &env, 20.0);
    let usbl: Vec<f64> = got
        .iter()
        .filter(|x| x.reading.kind() == SensorKind::Usbl)
        .map(|x| x.taken_s)
        .collect();
    // Fixes taken at 0 and 1 s, then none until 12 s (the last one taken at 19 s arrives at 19.5).
    let want: Vec<f64> = [0.0, 1.0]
        .into_iter()
        .chain((12..=19).map(f64::from))
        .collect();
    assert_eq!(usbl.len(), want.len());
    assert!(
        usbl.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-9),
        "{usbl:?}"
    );
    let depth_in = got
        .iter()
        .filter(|x| x.reading.kind() == SensorKind::Depth && (1.0..1.5).contains(&x.taken_s))
        .count();
    assert_eq!(depth_in, 0);
    assert_eq!(bank.health()[SensorKind::Usbl].lost, 10);
}

#[test]
fn dropouts_lose_about_their_fraction() {
    let mut suite = SensorSuite::full();
    suite.imu.as_mut().unwrap().dropout = 0.2;
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let mut bank = SensorBank::new(suite, G, 12);
    run(&mut bank, &s, &Environment::default(), 100.0);
    let h = bank.health()[SensorKind::Imu];
    let frac = h.lost as f64 / (h.lost + h.delivered) as f64;
    assert!((frac - 0.2).abs() < 0.015, "{frac}");
}

#[test]
fn the_truth_suite_samples_nothing() {
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let got = run(
        &mut SensorBank::new(SensorSuite::truth(), G, 1),
        &s,
        &Environment::default(),
        1.0,
    );
    assert!(got.is_empty());
}

#[test]
fn sensor_names_round_trip() {
    for k in SensorKind::ALL {
        assert_eq!(SensorKind::parse(k.name()), Some(k));
    }
    assert_eq!(SensorKind::parse("gps"), None);
    assert!((wrap_pi(3.5) - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
}

#[test]
fn the_default_seabed_can_be_moved_out_of_the_dvls_reach() {
    let s = at([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let env = Environment::default();
    let mut bank = SensorBank::new(SensorSuite::full(), G, 4);
    bank.set_default_seabed_depth(100.0);
    let got = run(&mut bank, &s, &env, 2.0);
    assert!(got.iter().all(|x| x.reading.kind() != SensorKind::Dvl));
    assert_eq!(bank.health()[SensorKind::Dvl].bottom_lock, Some(false));
    // The environment's own seabed wins over the default.
    let env = Environment {
        seabed_depth_m: Some(20.0),
        ..Environment::default()
    };
    let mut bank = SensorBank::new(SensorSuite::full(), G, 4);
    bank.set_default_seabed_depth(100.0);
    let got = run(&mut bank, &s, &env, 2.0);
    assert!(got.iter().any(|x| matches!(x.reading, Reading::Dvl { altitude_m, .. } if (altitude_m - 10.0).abs() < 1e-12)));
}

/// The position fixes of `suite` at `state` over `seconds`: (σ reported, spread of the errors
/// per axis).
fn fixes(suite: &SensorSuite, state: &State, seconds: f64, seed: u64) -> (f64, f64) {
    let mut bank = SensorBank::new(suite.clone(), G, seed);
    let env = Environment::default();
    let p = state.position_ned_m;
    let mut sigma = 0.0;
    let mut sq = 0.0;
    let mut n = 0.0;
    for x in run(&mut bank, state, &env, seconds) {
        if let Reading::Usbl {
            position_ned_m,
            sigma_m,
        } = x.reading
        {
            sigma = sigma_m;
            sq += (position_ned_m - p).norm_squared();
            n += 3.0;
        }
    }
    (sigma, (sq / n).sqrt())
}

#[test]
fn the_g2_is_a_short_baseline_fix_whose_error_grows_with_the_range() {
    let suite = SensorSuite::datasheets();
    let fix = suite.position_fix().unwrap();
    assert_eq!(fix.system(), "SBL");
    assert_eq!(SensorSuite::full().position_fix().unwrap().system(), "USBL");
    assert!(suite.has(SensorKind::Usbl) && suite.usbl.is_none());
    // σ = r √(0.002² + sin² 1°): 1.7465 m at 100 m slant range, 0.17465 m at 10 m, the 0.1 m
    // floor at 5 m.
    let far = at([60.0, 0.0, 80.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let near = at([6.0, 0.0, 8.0, 0.0, 0.0, 0.0], [0.0; 6]);
    let (s_far, spread_far) = fixes(&suite, &far, 400.0, 7);
    let (s_near, spread_near) = fixes(&suite, &near, 400.0, 8);
    let expect = 100.0 * (0.002f64.powi(2) + 1f64.to_radians().sin().powi(2)).sqrt();
    assert!((s_far - expect).abs() < 1e-9, "{s_far} vs {expect}");
    assert!((s_near - expect / 10.0).abs() < 1e-9, "{s_near}");
    assert!((fix.sigma_m(&Vector3::new(3.0, 0.0, 4.0)) - 0.1).abs() < 1e-12);
    // The fixes scatter as they say (400 fixes, 1200 axis samples: within 8 %).
    assert!(
        (spread_far / s_far - 1.0).abs() < 0.08,
        "{spread_far} vs {s_far}"
    );
    assert!(
        (spread_near / s_near - 1.0).abs() < 0.08,
        "{spread_near} vs {s_near}"
    );
}

#[test]
fn the_datasheet_dvl_is_4_ms_late_and_pings_by_altitude() {
    let suite = SensorSuite::datasheets();
    assert_eq!(suite.dvl.unwrap().latency_s, 0.004);
    // 10 m over the seabed: 5.5 Hz; 0.5 m: 15 Hz (the A50's range modes).
    assert_eq!(dvl_ping_rate_hz(10.0), 5.5);
    assert_eq!(dvl_ping_rate_hz(0.5), 15.0);
    let env = Environment {
        seabed_depth_m: Some(20.0),
        ..Environment::default()
    };
    let s = at(
        [0.0, 0.0, 10.0, 0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let mut bank = SensorBank::new(suite, G, 5);
    let n = run(&mut bank, &s, &env, 20.0)
        .iter()
        .filter(|x| x.reading.kind() == SensorKind::Dvl)
        .count();
    // 5.5 Hz on the 100 Hz tick: a ping every 19 ticks (0.19 s) → 106 in 20 s.
    assert!((100..=112).contains(&n), "{n} pings in 20 s");
}

#[test]
fn a_suite_has_one_acoustic_fix_and_old_usbl_files_still_load() {
    let old = "name = \"old\"\n[usbl]\nrate_hz = 1.0\nlatency_s = 0.5\nnoise_floor_m = 0.1\nnoise_per_range = 0.01\ntopside_ned_m = [0.0, 0.0, 0.0]\ndropout = 0.0\n";
    let s = SensorSuite::from_toml_str(old, "old.toml").unwrap();
    assert_eq!(s.position_fix().unwrap().system(), "USBL");
    let both = format!(
        "{old}[sbl]\nrate_hz = 1.0\nlatency_s = 0.5\nnoise_floor_m = 0.1\nrange_error = 0.002\nangle_error_deg = 1.0\ntopside_ned_m = [0.0, 0.0, 0.0]\ndropout = 0.0\n"
    );
    let e = SensorSuite::from_toml_str(&both, "both.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("both.toml: sbl") && e.contains("give [usbl] or [sbl], not both"),
        "{e}"
    );
    // An SBL has no per-range USBL figure: the key is named and the ones it takes listed.
    let wrong = "name = \"w\"\n[sbl]\nrate_hz = 1.0\nlatency_s = 0.5\nnoise_floor_m = 0.1\nnoise_per_range = 0.01\ntopside_ned_m = [0.0, 0.0, 0.0]\ndropout = 0.0\n";
    let e = SensorSuite::from_toml_str(wrong, "w.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("w.toml") && e.contains("noise_per_range") && e.contains("range_error"),
        "{e}"
    );
}
