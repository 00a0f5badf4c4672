//! The Zenoh link, both sides, on the wire schema of [`crate::wire`] (documented in
//! `transport/ZENOH.md`): [`serve`] runs the simulated vehicle as a Zenoh vehicle server
//! (`tether sim --zenoh`), [`ZenohLink`] is the console's [`Link`] to a vehicle by id, and
//! [`list_vehicles`] finds the vehicles alive on the network. zenoh types never leave this module
//! and [`crate::blueos`] (mavlink-server's topics, on sessions opened here).

use std::collections::{BTreeSet, VecDeque};
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

use crate::embedded::{SimConfig, Vehicle};
use crate::link::{
    CancelToken, Capabilities, Command, Link, LinkClock, LinkError, LinkHealth, SimControl,
    Telemetry,
};
use crate::vehicle_id::validate_vehicle_id;
use crate::wire::{
    self, CommandMsg, FailsafeFlags, Rejected, SCHEMA_VERSION, SensorsMsg, SimMsg, StatusMsg,
    TelemetryMsg, WireError, unix_now_s,
};
use tether_plant::sensors::Sample;

pub use console::ZenohLink;
pub use server::{ServeConfig, serve};

mod console;
mod server;

/// Where and how to open the Zenoh session.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohOptions {
    /// A zenoh json5 configuration file (mode, TLS, user/password, access control); the
    /// options below are applied on top of it.
    pub config_file: Option<PathBuf>,
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// `peer` (default), `client` or `router`.
    pub mode: Option<String>,
    /// Multicast scouting (off unless asked for).
    pub scouting: bool,
}

/// Default vehicle endpoint.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

pub(crate) fn zerr(what: &'static str) -> impl Fn(zenoh::Error) -> LinkError {
    move |e| LinkError::Zenoh {
        what,
        why: e.to_string(),
    }
}

/// A wire message as JSON bytes (`what` names it in the error).
fn encode<T: serde::Serialize>(what: &'static str, msg: &T) -> Result<Vec<u8>, LinkError> {
    serde_json::to_vec(msg).map_err(|e| LinkError::Invalid {
        what,
        why: e.to_string(),
    })
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

/// Opens a session with `opts`. The lease is shortened to 2 s so a crashed peer's liveliness
/// token goes within seconds rather than the default 10 s. Crate-private: zenoh types never leave
/// `transport` (a peer that wants its own session opens one with the zenoh crate).
pub(crate) fn open_session(opts: &ZenohOptions) -> Result<zenoh::Session, LinkError> {
    open_session_with(opts, &[])
}

/// [`open_session`] with `extra` configuration keys (json5 values) set last.
pub(crate) fn open_session_with(
    opts: &ZenohOptions,
    extra: &[(&str, String)],
) -> Result<zenoh::Session, LinkError> {
    let mut cfg = match &opts.config_file {
        Some(p) => {
            use tether_plant::input_file::{cap, read_text};
            let text =
                read_text(p, "zenoh configuration", cap::CONFIG).map_err(|e| LinkError::Zenoh {
                    what: "reading the zenoh configuration",
                    why: e.to_string(),
                })?;
            zenoh::Config::from_json5(&text).map_err(|e| LinkError::Zenoh {
                what: "reading the zenoh configuration",
                why: format!("{}: {e}", p.display()),
            })?
        }
        None => zenoh::Config::default(),
    };
    let set = |cfg: &mut zenoh::Config, key: &str, value: String| {
        cfg.insert_json5(key, &value).map_err(|e| LinkError::Zenoh {
            what: "configuring zenoh",
            why: format!("{key} = {value}: {e}"),
        })
    };
    if let Some(m) = &opts.mode {
        set(&mut cfg, "mode", format!("{m:?}"))?;
    }
    if !opts.listen.is_empty() {
        set(&mut cfg, "listen/endpoints", json_list(&opts.listen))?;
    }
    if !opts.connect.is_empty() {
        set(&mut cfg, "connect/endpoints", json_list(&opts.connect))?;
    }
    set(
        &mut cfg,
        "scouting/multicast/enabled",
        opts.scouting.to_string(),
    )?;
    if opts.config_file.is_none() {
        set(&mut cfg, "transport/link/tx/lease", "2000".into())?;
        set(&mut cfg, "transport/link/tx/keep_alive", "4".into())?;
    }
    for (key, value) in extra {
        set(&mut cfg, key, value.clone())?;
    }
    zenoh::open(cfg)
        .wait()
        .map_err(zerr("opening the zenoh session"))
}

/// A vehicle seen on the network.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VehicleInfo {
    /// Its id.
    pub vehicle: String,
    /// Its status (None when it did not answer the status query in time).
    pub status: Option<StatusMsg>,
}

/// The vehicles whose liveliness token `tether/*/alive` is on the network, with their status.
pub fn list_vehicles(
    opts: &ZenohOptions,
    timeout: Duration,
) -> Result<Vec<VehicleInfo>, LinkError> {
    let session = open_session(opts)?;
    let replies = session
        .liveliness()
        .get("tether/*/alive")
        .timeout(timeout)
        .wait()
        .map_err(zerr("querying liveliness"))?;
    let mut ids = BTreeSet::new();
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            let k = s.key_expr().as_str();
            if let Some(id) = k
                .strip_prefix("tether/")
                .and_then(|r| r.strip_suffix("/alive"))
            {
                ids.insert(id.to_owned());
            }
        }
    }
    let mut out = Vec::new();
    for id in ids {
        let replies = session
            .get(wire::status_key(&id))
            .timeout(timeout)
            .wait()
            .map_err(zerr("querying a status"))?;
        let mut status = None;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                // A reply that does not parse is a vehicle without a status (listed as such).
                status = StatusMsg::parse(&s.payload().to_bytes()).ok();
            }
        }
        out.push(VehicleInfo {
            vehicle: id,
            status,
        });
    }
    session
        .close()
        .wait()
        .map_err(zerr("closing the session"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_or_missing_zenoh_configuration_is_refused_by_name_at_once() {
        let t = Instant::now();
        let opts = ZenohOptions {
            config_file: Some(PathBuf::from("/dev/zero")),
            ..ZenohOptions::default()
        };
        let e = match open_session(&opts) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a session opened"),
        };
        assert!(
            e.contains("/dev/zero is larger than the 1 MiB a zenoh configuration may be"),
            "{e}"
        );
        assert!(t.elapsed() < Duration::from_secs(1));
        let opts = ZenohOptions {
            config_file: Some(PathBuf::from("/no/such/zenoh.json5")),
            ..ZenohOptions::default()
        };
        let e = match open_session(&opts) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a session opened"),
        };
        assert!(
            e.contains("/no/such/zenoh.json5: cannot read zenoh configuration"),
            "{e}"
        );
    }
}
