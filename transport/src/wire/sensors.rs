//! Schema v1 addition: the instruments' samples, `tether/<id>/sensors` (vehicle → topside), and
//! the `sensor_outage` simulator control. A vehicle that publishes none (an older `tether sim`,
//! a real vehicle without them) says `capabilities.sensors = false` and is flown on its
//! telemetry as before; a console that does not know the key ignores it.

use serde::{Deserialize, Serialize};
use tether_plant::sensors::{Reading, Sample, SensorKind};

use super::{SCHEMA_VERSION, WireError, check_version};

/// `tether/<id>/sensors`: vehicle → topside, [`SensorsMsg`], once per telemetry period with
/// the samples delivered in it (none: not sent).
pub fn sensors_key(id: &str) -> String {
    format!("tether/{id}/sensors")
}

/// The samples one telemetry period delivered, each stamped with the vehicle time it was
/// taken (a USBL fix arrives about 0.5 s after it was taken).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsMsg {
    /// Schema version ([`SCHEMA_VERSION`]).
    pub v: u32,
    /// The vehicle id.
    pub vehicle: String,
    /// Increments by one per message (gaps are losses).
    pub seq: u64,
    /// The samples, oldest first per sensor.
    pub samples: Vec<SampleMsg>,
}

/// One sample; `sensor` names the instrument. Frames and units are in the field names.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "sensor", rename_all = "lowercase", deny_unknown_fields)]
pub enum SampleMsg {
    /// Pressure depth.
    Depth {
        /// When it was taken, vehicle time, s.
        taken_s: f64,
        /// NED z, m.
        depth_m: f64,
    },
    /// Gyro and accelerometer.
    Imu {
        /// When it was taken, vehicle time, s.
        taken_s: f64,
        /// Body rates, BODY, rad/s.
        gyro_rad_s: [f64; 3],
        /// Specific force, BODY, m/s².
        specific_force_m_s2: [f64; 3],
    },
    /// Magnetic heading.
    Compass {
        /// When it was taken, vehicle time, s.
        taken_s: f64,
        /// rad, (−π, π].
        heading_rad: f64,
    },
    /// DVL velocity over ground with bottom lock.
    Dvl {
        /// When it was taken, vehicle time, s.
        taken_s: f64,
        /// BODY, m/s.
        velocity_body_m_s: [f64; 3],
        /// Altitude above the seabed, m.
        altitude_m: f64,
    },
    /// Acoustic position fix.
    Usbl {
        /// When it was taken, vehicle time, s.
        taken_s: f64,
        /// NED, m.
        position_ned_m: [f64; 3],
        /// σ per axis, m.
        sigma_m: f64,
    },
}

/// `sensor_outage` of a [`super::SimMsg`]: one instrument silent for `s` seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorOutageMsg {
    /// `depth`, `imu`, `compass`, `dvl` or `usbl`.
    pub sensor: String,
    /// Seconds.
    pub s: f64,
}

impl SensorOutageMsg {
    /// The instrument it names.
    pub fn kind(&self) -> Result<SensorKind, WireError> {
        SensorKind::parse(&self.sensor).ok_or_else(|| {
            WireError::OutOfRange(format!(
                "sensor_outage.sensor = {:?}: expected depth, imu, compass, dvl or usbl",
                self.sensor
            ))
        })
    }
}

impl SampleMsg {
    /// The message of a sample.
    pub fn of(s: &Sample) -> SampleMsg {
        let taken_s = s.taken_s;
        match s.reading {
            Reading::Depth { depth_m } => SampleMsg::Depth { taken_s, depth_m },
            Reading::Imu {
                gyro_rad_s,
                specific_force_m_s2,
            } => SampleMsg::Imu {
                taken_s,
                gyro_rad_s: gyro_rad_s.into(),
                specific_force_m_s2: specific_force_m_s2.into(),
            },
            Reading::Compass { heading_rad } => SampleMsg::Compass {
                taken_s,
                heading_rad,
            },
            Reading::Dvl {
                velocity_body_m_s,
                altitude_m,
            } => SampleMsg::Dvl {
                taken_s,
                velocity_body_m_s: velocity_body_m_s.into(),
                altitude_m,
            },
            Reading::Usbl {
                position_ned_m,
                sigma_m,
            } => SampleMsg::Usbl {
                taken_s,
                position_ned_m: position_ned_m.into(),
                sigma_m,
            },
        }
    }

    /// The sample it carries.
    pub fn sample(&self) -> Sample {
        match *self {
            SampleMsg::Depth { taken_s, depth_m } => Sample {
                taken_s,
                reading: Reading::Depth { depth_m },
            },
            SampleMsg::Imu {
                taken_s,
                gyro_rad_s,
                specific_force_m_s2,
            } => Sample {
                taken_s,
                reading: Reading::Imu {
                    gyro_rad_s: gyro_rad_s.into(),
                    specific_force_m_s2: specific_force_m_s2.into(),
                },
            },
            SampleMsg::Compass {
                taken_s,
                heading_rad,
            } => Sample {
                taken_s,
                reading: Reading::Compass { heading_rad },
            },
            SampleMsg::Dvl {
                taken_s,
                velocity_body_m_s,
                altitude_m,
            } => Sample {
                taken_s,
                reading: Reading::Dvl {
                    velocity_body_m_s: velocity_body_m_s.into(),
                    altitude_m,
                },
            },
            SampleMsg::Usbl {
                taken_s,
                position_ned_m,
                sigma_m,
            } => Sample {
                taken_s,
                reading: Reading::Usbl {
                    position_ned_m: position_ned_m.into(),
                    sigma_m,
                },
            },
        }
    }

    fn values(&self) -> ([f64; 7], usize) {
        let mut v = [0.0; 7];
        let n = match *self {
            SampleMsg::Depth { taken_s, depth_m } => {
                v[..2].copy_from_slice(&[taken_s, depth_m]);
                2
            }
            SampleMsg::Imu {
                taken_s,
                gyro_rad_s: g,
                specific_force_m_s2: f,
            } => {
                v = [taken_s, g[0], g[1], g[2], f[0], f[1], f[2]];
                7
            }
            SampleMsg::Compass {
                taken_s,
                heading_rad,
            } => {
                v[..2].copy_from_slice(&[taken_s, heading_rad]);
                2
            }
            SampleMsg::Dvl {
                taken_s,
                velocity_body_m_s: d,
                altitude_m,
            } => {
                v[..5].copy_from_slice(&[taken_s, d[0], d[1], d[2], altitude_m]);
                5
            }
            SampleMsg::Usbl {
                taken_s,
                position_ned_m: p,
                sigma_m,
            } => {
                v[..5].copy_from_slice(&[taken_s, p[0], p[1], p[2], sigma_m]);
                5
            }
        };
        (v, n)
    }
}

/// Samples per message at most: a period delivers one of each instrument, a few late ones.
pub const MAX_SAMPLES_PER_MSG: usize = 64;

impl SensorsMsg {
    /// The message of a period's samples.
    pub fn of(samples: &[Sample], vehicle: &str, seq: u64) -> SensorsMsg {
        SensorsMsg {
            v: SCHEMA_VERSION,
            vehicle: vehicle.to_owned(),
            seq,
            samples: samples.iter().map(SampleMsg::of).collect(),
        }
    }

    /// Parses and validates samples of vehicle `id`: finite values, at most
    /// [`MAX_SAMPLES_PER_MSG`], σ > 0.
    pub fn parse(bytes: &[u8], id: &str) -> Result<SensorsMsg, WireError> {
        check_version(bytes)?;
        let m: SensorsMsg =
            serde_json::from_slice(bytes).map_err(|e| WireError::Malformed(e.to_string()))?;
        if m.vehicle != id {
            return Err(WireError::WrongVehicle(m.vehicle));
        }
        if m.samples.len() > MAX_SAMPLES_PER_MSG {
            return Err(WireError::OutOfRange(format!(
                "{} samples in one message (at most {MAX_SAMPLES_PER_MSG})",
                m.samples.len()
            )));
        }
        for s in &m.samples {
            let (v, n) = s.values();
            if let Some(x) = v[..n].iter().find(|x| !x.is_finite()) {
                return Err(WireError::OutOfRange(format!(
                    "sensor sample values must be finite, got {x}"
                )));
            }
            if let SampleMsg::Usbl { sigma_m, .. } = s
                && *sigma_m <= 0.0
            {
                return Err(WireError::OutOfRange(format!(
                    "usbl sigma_m = {sigma_m} must be > 0"
                )));
            }
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn every_sample_kind_round_trips_through_json() {
        let samples = [
            Sample {
                taken_s: 1.25,
                reading: Reading::Depth { depth_m: 10.5 },
            },
            Sample {
                taken_s: 1.25,
                reading: Reading::Imu {
                    gyro_rad_s: Vector3::new(0.01, -0.02, 0.03),
                    specific_force_m_s2: Vector3::new(0.1, 0.2, -9.81),
                },
            },
            Sample {
                taken_s: 1.2,
                reading: Reading::Compass { heading_rad: -3.0 },
            },
            Sample {
                taken_s: 1.2,
                reading: Reading::Dvl {
                    velocity_body_m_s: Vector3::new(0.5, 0.0, -0.1),
                    altitude_m: 19.5,
                },
            },
            Sample {
                taken_s: 0.75,
                reading: Reading::Usbl {
                    position_ned_m: Vector3::new(1.0, -2.0, 10.0),
                    sigma_m: 0.1,
                },
            },
        ];
        let m = SensorsMsg::of(&samples, "rov1", 9);
        let bytes = serde_json::to_vec(&m).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.contains(r#""sensor":"usbl""#), "{text}");
        let back = SensorsMsg::parse(&bytes, "rov1").unwrap();
        assert_eq!(back.seq, 9);
        let got: Vec<Sample> = back.samples.iter().map(SampleMsg::sample).collect();
        assert_eq!(got, samples);
    }

    #[test]
    fn bad_sensor_messages_are_rejected_with_the_reason() {
        let ok = r#"{"v":1,"vehicle":"rov1","seq":1,"samples":[{"sensor":"depth","taken_s":1.0,"depth_m":3.0}]}"#;
        assert_eq!(
            SensorsMsg::parse(ok.as_bytes(), "rov1")
                .unwrap()
                .samples
                .len(),
            1
        );
        let unknown = ok.replace("\"depth_m\":3.0", "\"depth_m\":3.0,\"x\":1");
        assert!(matches!(
            SensorsMsg::parse(unknown.as_bytes(), "rov1"),
            Err(WireError::Malformed(_))
        ));
        let sonar = ok.replace("\"depth\"", "\"sonar\"");
        assert!(matches!(
            SensorsMsg::parse(sonar.as_bytes(), "rov1"),
            Err(WireError::Malformed(_))
        ));
        let other = ok.replace("rov1", "rov2");
        assert!(matches!(
            SensorsMsg::parse(other.as_bytes(), "rov1"),
            Err(WireError::WrongVehicle(_))
        ));
        let sigma = r#"{"v":1,"vehicle":"rov1","seq":1,"samples":[{"sensor":"usbl","taken_s":1.0,"position_ned_m":[0,0,1],"sigma_m":0.0}]}"#;
        let e = SensorsMsg::parse(sigma.as_bytes(), "rov1").unwrap_err();
        assert!(e.to_string().contains("sigma_m = 0"), "{e}");
        let v2 = ok.replace("\"v\":1", "\"v\":2");
        assert!(matches!(
            SensorsMsg::parse(v2.as_bytes(), "rov1"),
            Err(WireError::Version { got: 2 })
        ));
    }

    #[test]
    fn a_sensor_outage_names_a_known_instrument() {
        let m = SensorOutageMsg {
            sensor: "dvl".into(),
            s: 20.0,
        };
        assert_eq!(m.kind().unwrap(), SensorKind::Dvl);
        let bad = SensorOutageMsg {
            sensor: "sonar".into(),
            s: 1.0,
        };
        assert!(bad.kind().unwrap_err().to_string().contains("\"sonar\""));
    }
}
