//! Command-line options of the Zenoh link, shared by every command that opens one.

use std::path::PathBuf;

use clap::Args;
use tether_transport::zenoh_link::DEFAULT_ENDPOINT;
use tether_transport::{ConnectOptions, ZenohOptions};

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
            tether_transport::spec::validate_vehicle_id(id)
                .map_err(|e| anyhow::anyhow!("--console-id: {e}"))?;
            opts.console_id = id.clone();
        }
        Ok(opts)
    }
}
