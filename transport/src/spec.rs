//! Naming and opening links: [`LinkSpec`] parsed from `sim`, `zenoh:<vehicle-id>`,
//! `mavlink:<address>` or `blueos[-raw]:<zenoh-endpoint>`, and [`connect`], so the console and mission files never parse link
//! strings themselves (as rust-mavlink's `connect("udpin:…")`).

use std::fmt;
use std::str::FromStr;

use crate::address::Address;
use crate::blueos::{self, Encoding, RouterEndpoint};
use crate::embedded::{EmbeddedSim, SimConfig};
use crate::link::{Link, LinkClock, LinkError};
use crate::mavlink::{MavlinkLink, MavlinkOptions};
use crate::vehicle_id::validate_vehicle_id;
use crate::zenoh::{ZenohLink, ZenohOptions};

/// Which vehicle a link reaches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSpec {
    /// The embedded simulator in this process.
    Sim,
    /// A vehicle (or `tether sim --zenoh`) on a Zenoh network, by its vehicle id.
    Zenoh {
        /// The vehicle id: one key chunk (no `/ * $ ? # @`).
        vehicle_id: String,
    },
    /// A MAVLink (ArduSub) vehicle at a rust-mavlink address (`udpin:0.0.0.0:14550`, ...).
    Mavlink {
        /// The address, as rust-mavlink's `connect` takes it.
        address: Address,
    },
    /// A BlueOS vehicle's MAVLink over its Zenoh router (`blueos:tcp/192.168.2.2:7447`,
    /// `blueos-raw:…` for mavlink-server's raw frames; `blueos` alone: BlueOS's default address).
    BlueOs {
        /// The router.
        endpoint: RouterEndpoint,
        /// JSON (`blueos:`) or raw frames (`blueos-raw:`).
        encoding: Encoding,
    },
}

impl FromStr for LinkSpec {
    type Err = LinkError;

    fn from_str(s: &str) -> Result<LinkSpec, LinkError> {
        let bad = |why: String| LinkError::BadSpec {
            spec: s.to_owned(),
            why,
        };
        if s == "sim" {
            return Ok(LinkSpec::Sim);
        }
        for encoding in [Encoding::Raw, Encoding::Json] {
            let Some(rest) = s.strip_prefix(encoding.prefix()) else {
                continue;
            };
            let endpoint = match rest.strip_prefix(':') {
                None if rest.is_empty() => RouterEndpoint::default(),
                None => continue,
                Some(e) => RouterEndpoint::parse(e).map_err(|e| bad(e.to_string()))?,
            };
            return Ok(LinkSpec::BlueOs { endpoint, encoding });
        }
        if let Some(id) = s.strip_prefix("zenoh:") {
            validate_vehicle_id(id).map_err(|e| bad(e.to_string()))?;
            return Ok(LinkSpec::Zenoh {
                vehicle_id: id.to_owned(),
            });
        }
        if let Some(addr) = s.strip_prefix("mavlink:") {
            let address = Address::parse(addr).map_err(|e| {
                bad(format!(
                    "{e}; expected <{}>:<host>:<port>",
                    crate::address::MAVLINK_SCHEMES.join("|")
                ))
            })?;
            return Ok(LinkSpec::Mavlink { address });
        }
        Err(bad("unknown link kind".into()))
    }
}

impl fmt::Display for LinkSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkSpec::Sim => write!(f, "sim"),
            LinkSpec::Zenoh { vehicle_id } => write!(f, "zenoh:{vehicle_id}"),
            LinkSpec::Mavlink { address } => write!(f, "mavlink:{address}"),
            LinkSpec::BlueOs { endpoint, encoding } => {
                write!(f, "{}:{endpoint}", encoding.prefix())
            }
        }
    }
}

impl LinkSpec {
    /// True for links to a simulator whose [`crate::SimControl`]s are known to work.
    pub fn is_embedded(&self) -> bool {
        matches!(self, LinkSpec::Sim)
    }

    /// True for links to a MAVLink vehicle (a socket or BlueOS's Zenoh topics): the console is
    /// its ground station.
    pub fn is_mavlink(&self) -> bool {
        matches!(self, LinkSpec::Mavlink { .. } | LinkSpec::BlueOs { .. })
    }
}

/// How to open a link.
#[derive(Debug, Clone)]
pub struct ConnectOptions {
    /// The embedded simulator's set-up (`sim` only).
    pub sim: SimConfig,
    /// Lock-step (headless, deterministic) or real time (`sim` only; remote links are real
    /// time).
    pub clock: LinkClock,
    /// The Zenoh session (`zenoh:`; for `blueos:` its configuration file only).
    pub zenoh: ZenohOptions,
    /// The ground station's MAVLink settings (`mavlink:` and `blueos:`).
    pub mavlink: MavlinkOptions,
    /// This console's id on the network (its liveliness token, the commands' sender).
    pub console_id: String,
    /// How long to wait for a remote vehicle to answer.
    pub timeout: std::time::Duration,
}

impl ConnectOptions {
    /// The embedded simulator `sim` on `clock`; Zenoh on its default endpoint as a console
    /// named after this process.
    pub fn new(sim: SimConfig, clock: LinkClock) -> ConnectOptions {
        ConnectOptions {
            sim,
            clock,
            zenoh: ZenohOptions {
                connect: vec![crate::zenoh::DEFAULT_ENDPOINT.to_owned()],
                ..ZenohOptions::default()
            },
            mavlink: MavlinkOptions::default(),
            console_id: format!("console-{}", std::process::id()),
            timeout: std::time::Duration::from_secs(5),
        }
    }
}

/// Opens the link named by `spec`.
pub fn connect(spec: &LinkSpec, opts: &ConnectOptions) -> Result<Box<dyn Link>, LinkError> {
    match spec {
        LinkSpec::Sim => Ok(match opts.clock {
            LinkClock::Lockstep => Box::new(EmbeddedSim::lockstep(&opts.sim)?),
            LinkClock::Realtime => Box::new(EmbeddedSim::realtime(&opts.sim)?),
        }),
        LinkSpec::Zenoh { vehicle_id } => Ok(Box::new(ZenohLink::connect(
            vehicle_id,
            &opts.console_id,
            &opts.zenoh,
            opts.timeout,
        )?)),
        LinkSpec::Mavlink { .. } | LinkSpec::BlueOs { .. } => {
            Ok(Box::new(connect_ground_station(spec, opts)?))
        }
    }
}

/// The console's MAVLink ground station on `spec` (`mavlink:` or `blueos:`), for what needs
/// more of it than the [`Link`] trait (`tether bench link`'s command round trips).
pub fn connect_ground_station(
    spec: &LinkSpec,
    opts: &ConnectOptions,
) -> Result<MavlinkLink, LinkError> {
    match spec {
        LinkSpec::Mavlink { address } => {
            MavlinkLink::connect(address, &opts.mavlink, &opts.sim.plant, opts.timeout)
        }
        LinkSpec::BlueOs { endpoint, encoding } => blueos::connect(
            endpoint,
            *encoding,
            &opts.zenoh,
            &opts.mavlink,
            &opts.sim.plant,
            opts.timeout,
        ),
        LinkSpec::Sim | LinkSpec::Zenoh { .. } => Err(LinkError::BadSpec {
            spec: spec.to_string(),
            why: "not a MAVLink vehicle".into(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_strings_parse_into_specs_and_print_back() {
        for s in [
            "sim",
            "zenoh:rov1",
            "mavlink:udpin:0.0.0.0:14550",
            "mavlink:tcpout:127.0.0.1:5760",
            // One address parser (socket's and the spec's disagreed on IPv6 before #28).
            "mavlink:udpin:[::1]:14550",
            "blueos:tcp/192.168.2.2:7447",
            "blueos-raw:udp/[::1]:7448",
        ] {
            let spec: LinkSpec = s.parse().unwrap();
            assert_eq!(spec.to_string(), s);
        }
        for (given, shown) in [
            ("blueos", "blueos:tcp/192.168.2.2:7447"),
            ("blueos-raw", "blueos-raw:tcp/192.168.2.2:7447"),
            ("blueos:10.0.0.7", "blueos:tcp/10.0.0.7:7447"),
            ("blueos:127.0.0.1:7450", "blueos:tcp/127.0.0.1:7450"),
        ] {
            assert_eq!(given.parse::<LinkSpec>().unwrap().to_string(), shown);
        }
        assert_eq!(
            "zenoh:rov-7".parse::<LinkSpec>().unwrap(),
            LinkSpec::Zenoh {
                vehicle_id: "rov-7".into()
            }
        );
    }

    #[test]
    fn bad_link_strings_name_the_accepted_forms() {
        for (s, needle) in [
            ("serial:/dev/ttyUSB0", "unknown link kind"),
            ("zenoh:", "empty"),
            ("zenoh:a/b", "'/'"),
            ("zenoh:r*", "'*'"),
            ("zenoh:@admin", "'@'"),
            ("mavlink:udp:1.2.3.4:5", "expected <udpin|udpout"),
            ("mavlink:udpin:14550", "expected <udpin|udpout"),
            ("blueos:quic/1.2.3.4", "protocol \"quic\""),
            ("blueos:1.2.3.4:0", "port \"0\""),
            ("blueosx:1.2.3.4", "unknown link kind"),
        ] {
            let e = s.parse::<LinkSpec>().unwrap_err().to_string();
            assert!(e.contains(needle), "{s}: {e}");
            assert!(
                e.contains(
                    "expected sim, zenoh:<vehicle-id>, mavlink:<address> or blueos[-raw]:<zenoh-endpoint>"
                ),
                "{e}"
            );
        }
    }

    #[test]
    fn a_mavlink_link_with_nobody_there_says_so_and_the_sim_link_opens() {
        let opts = ConnectOptions::new(
            SimConfig::new(
                tether_plant::Params::bluerov2_heavy(),
                tether_plant::State::at_rest(&nalgebra::Vector6::zeros()),
            ),
            LinkClock::Lockstep,
        );
        let mut opts = opts;
        opts.timeout = std::time::Duration::from_millis(200);
        let e = connect(&"mavlink:udpin:127.0.0.1:0".parse().unwrap(), &opts)
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("no vehicle answered within 0.2 s"),
            "{e}"
        );
        let l = connect(&LinkSpec::Sim, &opts).unwrap();
        assert_eq!(
            (l.describe(), l.clock()),
            ("sim".to_owned(), LinkClock::Lockstep)
        );
    }
}
