//! MAVLink (ArduSub dialect, `ardupilotmega`) on both sides: the console as a ground station
//! of an ArduSub vehicle ([`MavlinkLink`]) and `tether sim --mavlink`, an ArduSub-like simulated
//! BlueROV2 Heavy ([`serve_mavlink`]). ArduSub's conventions are in [`crate::ardusub`]; the protocol
//! as tether speaks it is in `transport/MAVLINK.md`. rust-mavlink types stay in this module and in
//! [`crate::blueos`], which carries the same ground station over BlueOS's Zenoh topics.

pub(crate) mod carrier;
pub(crate) mod frame;
// ArduSub still speaks SET_MODE and REQUEST_DATA_STREAM (deprecated in the MAVLink XML since
// 2015, and what QGroundControl, MAVProxy and pymavlink send to ArduPilot today).
#[allow(deprecated)]
mod gcs;
#[allow(deprecated)]
mod sim_vehicle;
pub(crate) mod socket;

pub use frame::{RxCounters, SigningKey};
pub use gcs::{MavlinkLink, MavlinkOptions};
pub use sim_vehicle::{Ignored, MavSimConfig, MavSimStats, serve_mavlink};
pub use socket::Address;

/// Fuzzing and property tests: feeds `bytes` to the vehicle's frame parser as one datagram and
/// as a byte stream (signed and unsigned), returning the frames accepted. Never panics.
pub fn parse_for_fuzzing(bytes: &[u8]) -> usize {
    let mut n = 0;
    let key = SigningKey([7; 32]);
    for signing in [None, Some(&key)] {
        let mut p = frame::Parser::new(signing);
        let mut out = Vec::new();
        p.push(socket::PeerId(0), bytes, false, &mut out);
        let half = bytes.len() / 2;
        p.push(socket::PeerId(1), &bytes[..half], true, &mut out);
        p.push(socket::PeerId(1), &bytes[half..], true, &mut out);
        n += out.len();
    }
    n
}
