//! A BlueOS vehicle over Zenoh (`blueos:<zenoh-endpoint>`): the console's MAVLink ground
//! station ([`MavlinkLink`], written once) carried over the Zenoh topics of BlueOS's MAVLink
//! router, mavlink-server, instead of a socket; and what is on a BlueOS network
//! ([`discover`]: MAVLink vehicles on `mavlink/out`, cameras on `video/*/stream`).
//!
//! BlueOS runs a Zenoh router (port 7447) and mavlink-server with a `zenoh` endpoint (every
//! routed message as JSON on `mavlink/out`, JSON put on `mavlink/in` injected) and, in newer
//! releases, a `zenohraw` endpoint (raw frames on `mavlink_raw/out` / `mavlink_raw/in`).
//! The console is a Zenoh client of that router. [`Encoding::Json`] (`blueos:`) is the default
//! since every BlueOS with mavlink-server has it; [`Encoding::Raw`] (`blueos-raw:`) carries
//! signed frames too. zenoh and mavlink types stay in this crate.

use std::fmt;
use std::time::{Duration, Instant};

use tether_plant::Params;

use crate::link::{Heard, LinkError};
use crate::mavlink::frame::{Parser, Writer};
use crate::mavlink::{MavlinkLink, MavlinkOptions};
use crate::zenoh::ZenohOptions;
use carrier::ZenohCarrier;

pub use crate::mavlink::JsonFault;
pub use discover::{BlueOsNetwork, CameraTopic, MavlinkNode, discover};

mod carrier;
mod discover;

/// BlueOS's Zenoh router port.
pub const DEFAULT_PORT: u16 = 7447;

/// A BlueROV2's address on its tether network (BlueOS's default).
pub const DEFAULT_HOST: &str = "192.168.2.2";

/// How MAVLink is carried over mavlink-server's Zenoh topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// JSON on `mavlink/out` and `mavlink/in` (mavlink-server's `zenoh` endpoint).
    Json,
    /// Raw MAVLink frames on `mavlink_raw/out` and `mavlink_raw/in` (its `zenohraw` endpoint).
    Raw,
}

impl Encoding {
    /// The link prefix: `blueos` or `blueos-raw`.
    pub fn prefix(self) -> &'static str {
        match self {
            Encoding::Json => "blueos",
            Encoding::Raw => "blueos-raw",
        }
    }

    /// The topic mavlink-server publishes the vehicle's messages on.
    pub fn out_topic(self) -> &'static str {
        carrier::topics(self).0
    }
}

/// A Zenoh endpoint of a BlueOS router: `tcp/HOST:PORT` or `udp/HOST:PORT` (IPv6 hosts in
/// brackets), parsed from `HOST`, `HOST:PORT` or `PROTO/HOST[:PORT]` (port 7447 when omitted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RouterEndpoint(String);

/// Why a string is not a BlueOS router endpoint.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EndpointError {
    /// A Zenoh protocol tether does not speak.
    #[error("protocol {protocol:?}: tether reaches a Zenoh router over tcp/ or udp/")]
    Protocol {
        /// The protocol given.
        protocol: String,
    },
    /// No host.
    #[error("no host: expected [tcp/]HOST[:PORT], e.g. tcp/192.168.2.2:7447")]
    NoHost,
    /// A port that is not 1..65535.
    #[error("port {port:?}: expected 1..65535")]
    Port {
        /// The port given.
        port: String,
    },
}

impl RouterEndpoint {
    /// Parses `[PROTO/]HOST[:PORT]`.
    pub fn parse(s: &str) -> Result<RouterEndpoint, EndpointError> {
        let (proto, rest) = match s.split_once('/') {
            Some((p, rest)) => (p, rest),
            None => ("tcp", s),
        };
        if !matches!(proto, "tcp" | "udp") {
            return Err(EndpointError::Protocol {
                protocol: proto.to_owned(),
            });
        }
        // An IPv6 host is bracketed; the port is what follows the last ':' after it.
        let (host, port) = if let Some(v6) = rest.strip_prefix('[') {
            let (h, after) = v6.split_once(']').ok_or(EndpointError::NoHost)?;
            (format!("[{h}]"), after.strip_prefix(':'))
        } else {
            match rest.rsplit_once(':') {
                Some((h, p)) => (h.to_owned(), Some(p)),
                None => (rest.to_owned(), None),
            }
        };
        if host.is_empty() || host == "[]" {
            return Err(EndpointError::NoHost);
        }
        let port = match port {
            None => DEFAULT_PORT,
            Some(p) => p
                .parse::<u16>()
                .ok()
                .filter(|p| *p != 0)
                .ok_or_else(|| EndpointError::Port { port: p.to_owned() })?,
        };
        Ok(RouterEndpoint(format!("{proto}/{host}:{port}")))
    }

    /// The endpoint as Zenoh writes it.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl Default for RouterEndpoint {
    /// `tcp/192.168.2.2:7447`: BlueOS on a BlueROV2's tether network.
    fn default() -> RouterEndpoint {
        RouterEndpoint(format!("tcp/{DEFAULT_HOST}:{DEFAULT_PORT}"))
    }
}

impl fmt::Display for RouterEndpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The Zenoh settings of a console on a BlueOS router: a client of `endpoint` (over `base`'s
/// configuration file, if any), trying for up to `timeout` to reach it.
pub(crate) fn session_options(
    endpoint: &RouterEndpoint,
    base: &ZenohOptions,
    timeout: Duration,
) -> (ZenohOptions, Vec<(&'static str, String)>) {
    let opts = ZenohOptions {
        config_file: base.config_file.clone(),
        listen: Vec::new(),
        connect: vec![endpoint.to_string()],
        mode: Some("client".into()),
        scouting: false,
    };
    let ms = timeout.as_millis().max(1);
    let extra = vec![
        (
            "connect/timeout_ms",
            format!("{{router: -1, peer: {ms}, client: {ms}}}"),
        ),
        (
            "connect/retry",
            "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}".into(),
        ),
    ];
    (opts, extra)
}

/// Opens a Zenoh session on a BlueOS router, the wait and zenoh's reason named on failure.
pub(crate) fn open_router_session(
    link: &str,
    endpoint: &RouterEndpoint,
    base: &ZenohOptions,
    timeout: Duration,
) -> Result<zenoh::Session, LinkError> {
    let (opts, extra) = session_options(endpoint, base, timeout);
    let t0 = Instant::now();
    crate::zenoh::open_session_with(&opts, &extra).map_err(|e| match e {
        LinkError::Zenoh { why, .. } => LinkError::NoRouter {
            link: link.to_owned(),
            endpoint: endpoint.to_string(),
            waited_s: (t0.elapsed().as_secs_f64() * 10.0).round() / 10.0,
            why: without_source_location(&why).to_owned(),
        },
        other => other,
    })
}

/// zenoh's message without the source location it ends with (`… Timeout! at /…/orchestrator.rs:388.`).
fn without_source_location(why: &str) -> &str {
    match why.rfind(" at ") {
        Some(i) if why[i..].contains(".rs:") => why[..i].trim_end_matches('.'),
        _ => why,
    }
}

/// Where to look when no vehicle's heartbeat came, from what did.
fn hint(heard: &Heard, encoding: Encoding) -> &'static str {
    if heard.messages == 0 {
        match encoding {
            Encoding::Json => {
                "is mavlink-server's Zenoh endpoint on (BlueOS: the autopilot's MAVLink endpoints, type Zenoh) and connected to this router?"
            }
            Encoding::Raw => {
                "is mavlink-server's ZenohRaw endpoint on (older BlueOS has only the JSON one: use blueos:)?"
            }
        }
    } else {
        "mavlink-server runs but no autopilot talks through it: is ArduSub running (BlueOS: Autopilot Firmware)?"
    }
}

/// The console's ground station on the BlueOS vehicle behind the router at `endpoint`: the
/// Zenoh session (client; `zenoh`'s configuration file applies), mavlink-server's topics in
/// `encoding`, then the ground station of [`MavlinkLink::connect`] waiting up to `timeout` in
/// all for the vehicle's heartbeat and first ATTITUDE.
pub fn connect(
    endpoint: &RouterEndpoint,
    encoding: Encoding,
    zenoh: &ZenohOptions,
    opts: &MavlinkOptions,
    plant: &Params,
    timeout: Duration,
) -> Result<MavlinkLink, LinkError> {
    let describe = format!("{}:{endpoint}", encoding.prefix());
    if encoding == Encoding::Json && opts.key.is_some() {
        return Err(LinkError::Invalid {
            what: "MAVLink signing",
            why: format!(
                "{describe}: mavlink-server re-encodes JSON messages unsigned; signed frames go over its raw topics (blueos-raw:{endpoint})"
            ),
        });
    }
    let t0 = Instant::now();
    let session = open_router_session(&describe, endpoint, zenoh, timeout)?;
    let carrier = ZenohCarrier::new(
        session,
        encoding,
        Parser::new(opts.key.as_ref()),
        Writer::new(opts.system_id, opts.component_id, opts.key.as_ref()),
    )?;
    let left = timeout.saturating_sub(t0.elapsed());
    MavlinkLink::start(
        Box::new(carrier),
        describe,
        opts,
        plant,
        left.max(Duration::from_millis(500)),
        |link, _, heard| LinkError::NoHeartbeat {
            link,
            topic: encoding.out_topic(),
            waited_s: timeout.as_secs_f64(),
            hint: hint(&heard, encoding),
            heard,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn router_endpoints_take_the_default_protocol_and_port() {
        for (given, parsed) in [
            ("192.168.2.2", "tcp/192.168.2.2:7447"),
            ("tcp/192.168.2.2", "tcp/192.168.2.2:7447"),
            ("127.0.0.1:7448", "tcp/127.0.0.1:7448"),
            ("udp/blueos.local:7447", "udp/blueos.local:7447"),
            ("tcp/[::1]:7500", "tcp/[::1]:7500"),
            ("[fe80::1]", "tcp/[fe80::1]:7447"),
        ] {
            assert_eq!(RouterEndpoint::parse(given).unwrap().as_str(), parsed);
        }
        assert_eq!(RouterEndpoint::default().as_str(), "tcp/192.168.2.2:7447");
        for (given, e) in [
            ("quic/1.2.3.4:7447", "protocol \"quic\""),
            ("tcp/:7447", "no host"),
            ("1.2.3.4:0", "port \"0\""),
            ("1.2.3.4:99999", "port \"99999\""),
            ("tcp/[::1", "no host"),
        ] {
            let got = RouterEndpoint::parse(given).unwrap_err().to_string();
            assert!(got.contains(e), "{given}: {got}");
        }
    }

    #[test]
    fn json_refuses_a_signing_key_and_names_the_raw_link() {
        let opts = MavlinkOptions {
            key: Some(crate::SigningKey([1; 32])),
            ..MavlinkOptions::default()
        };
        let e = connect(
            &RouterEndpoint::parse("127.0.0.1:1").unwrap(),
            Encoding::Json,
            &ZenohOptions::default(),
            &opts,
            &Params::bluerov2_heavy(),
            Duration::from_millis(100),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("blueos-raw:tcp/127.0.0.1:1"), "{e}");
    }

    #[test]
    fn no_router_says_where_and_how_long_it_waited() {
        // A port nobody listens on (bound, then closed).
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let endpoint = RouterEndpoint::parse(&format!("127.0.0.1:{port}")).unwrap();
        let t0 = Instant::now();
        let e = connect(
            &endpoint,
            Encoding::Json,
            &ZenohOptions::default(),
            &MavlinkOptions::default(),
            &Params::bluerov2_heavy(),
            Duration::from_millis(800),
        )
        .unwrap_err();
        let waited = t0.elapsed().as_secs_f64();
        let LinkError::NoRouter { waited_s, .. } = &e else {
            panic!("{e}")
        };
        // It tried for the time it was given, and not much longer.
        assert!((0.7..2.5).contains(&waited), "{waited} s");
        assert!((0.7..2.5).contains(waited_s), "{e}");
        let text = e.to_string();
        assert!(
            text.contains(&format!("no Zenoh router answered at tcp/127.0.0.1:{port}")),
            "{text}"
        );
        assert!(
            !text.contains(".rs:"),
            "zenoh's source location left in: {text}"
        );
    }
}
