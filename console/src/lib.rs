//! The `tether` console: command line, experiment runners (parallel Monte Carlo), reports.
//! The binary (`src/main.rs`) is a thin wrapper around [`cli::main`].

pub mod args;
pub mod bench;
pub mod cli;
pub mod experiment;
pub mod link_args;
pub mod mission;
pub mod parallel;
pub mod pilot;
pub mod record;
pub mod review;
pub mod sim;
pub mod simulate;
pub mod svg;
pub mod sysid;
pub mod vehicle;
pub mod vehicles;
