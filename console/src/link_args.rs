//! Command-line options of the remote links (Zenoh, MAVLink), shared by every command that
//! opens one.

use std::path::PathBuf;

use clap::Args;
use tether_transport::zenoh::DEFAULT_ENDPOINT;
use tether_transport::{ConnectOptions, SigningKey, ZenohOptions};

/// Where the Zenoh session connects (used with `--link zenoh:<vehicle-id>`).
#[derive(Debug, Clone, Args)]
pub struct ZenohArgs {
    /// Zenoh endpoint to connect to (repeatable): the vehicle's, or a router's.
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT", default_value = DEFAULT_ENDPOINT)]
    pub connect: Vec<String>,
    /// A zenoh json5 configuration file (mode peer/client/router, TLS, user/password, access
    /// control); --zenoh-connect applies on top of it.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Zenoh session mode: peer (default) or client.
    #[arg(long = "zenoh-mode", value_name = "MODE", value_parser = ["peer", "client"])]
    pub mode: Option<String>,
    /// This console's id on the network (default: console-<pid>).
    #[arg(long, value_name = "ID")]
    pub console_id: Option<String>,
}

impl ZenohArgs {
    /// The session options.
    pub fn options(&self) -> ZenohOptions {
        ZenohOptions {
            config_file: self.config.clone(),
            listen: Vec::new(),
            connect: self.connect.clone(),
            mode: self.mode.clone(),
            scouting: false,
        }
    }

    /// Applies these options to `opts`.
    pub fn apply(&self, mut opts: ConnectOptions) -> anyhow::Result<ConnectOptions> {
        opts.zenoh = self.options();
        if let Some(id) = &self.console_id {
            tether_transport::vehicle_id::validate_vehicle_id(id)
                .map_err(|e| anyhow::anyhow!("--console-id: {e}"))?;
            opts.console_id = id.clone();
        }
        Ok(opts)
    }
}

/// How the console speaks MAVLink (used with `--link mavlink:<address>`).
#[derive(Debug, Clone, Args)]
pub struct MavlinkArgs {
    /// MAVLink 2 signing key file: 32 bytes are the key, anything else is a passphrase hashed
    /// with SHA-256 (as MAVProxy's `signing setup`). Frames sent are signed; only validly
    /// signed frames are read.
    #[arg(long = "mavlink-key", value_name = "FILE")]
    pub key: Option<PathBuf>,
    /// This ground station's MAVLink system id (ArduSub takes piloting only from its
    /// MAV_GCS_SYSID, 255 by default).
    #[arg(long = "mavlink-sysid", value_name = "ID", default_value_t = 255,
          value_parser = clap::value_parser!(u8).range(1..))]
    pub system_id: u8,
    /// The simulator control port of the physics behind ArduSub SITL (`tether sim
    /// --ardupilot-json` takes them on 127.0.0.1:9003 + 10 per instance): a mission's current
    /// and uncertainty steps go there. Outages work without it (the link drops telemetry).
    #[arg(long = "sim-control", value_name = "HOST:PORT")]
    pub sim_control: Option<std::net::SocketAddr>,
}

/// Loads a MAVLink signing key file, naming the file in errors.
pub fn load_key(path: &std::path::Path) -> anyhow::Result<SigningKey> {
    use tether_plant::input_file::{cap, read_bytes};
    let bytes = read_bytes(path, "signing key file", cap::KEY)
        .map_err(|e| anyhow::anyhow!("--mavlink-key: {e}"))?;
    SigningKey::from_file_bytes(&bytes)
        .map_err(|e| anyhow::anyhow!("--mavlink-key {}: {e}", path.display()))
}

impl MavlinkArgs {
    /// Applies these options to `opts`.
    pub fn apply(&self, mut opts: ConnectOptions) -> anyhow::Result<ConnectOptions> {
        opts.mavlink.system_id = self.system_id;
        opts.mavlink.sim_control = self.sim_control;
        opts.mavlink.key = self.key.as_deref().map(load_key).transpose()?;
        Ok(opts)
    }
}

/// The options of every remote link.
#[derive(Debug, Clone, Args)]
pub struct LinkArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(flatten)]
    mavlink: MavlinkArgs,
    /// How long to wait for a remote vehicle to answer when connecting, s.
    #[arg(long = "link-timeout", value_name = "S", default_value_t = 5.0)]
    timeout_s: f64,
}

impl LinkArgs {
    /// The options' own bounds (a command checks them even when it opens no remote link).
    pub fn check(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.timeout_s.is_finite() && (0.05..=600.0).contains(&self.timeout_s),
            "--link-timeout {}: expected 0.05..600 s",
            self.timeout_s
        );
        Ok(())
    }

    /// The Zenoh session settings (for `zenoh:` cameras too).
    pub fn zenoh_options(&self) -> ZenohOptions {
        self.zenoh.options()
    }

    /// Applies these options to `opts`.
    pub fn apply(&self, opts: ConnectOptions) -> anyhow::Result<ConnectOptions> {
        self.check()?;
        let mut opts = self.mavlink.apply(self.zenoh.apply(opts)?)?;
        opts.timeout = std::time::Duration::from_secs_f64(self.timeout_s);
        Ok(opts)
    }
}
