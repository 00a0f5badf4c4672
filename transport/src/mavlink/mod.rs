//! MAVLink (ArduSub dialect, `ardupilotmega`) on both sides: the console as a ground station
//! of an ArduSub vehicle ([`MavlinkLink`]) and `tether sim --mavlink`, an ArduSub-like simulated
//! BlueROV2 Heavy ([`serve_mavlink`]). ArduSub's conventions are in [`crate::ardusub`]; the protocol
//! as tether speaks it is in `transport/MAVLINK.md`. rust-mavlink types stay in this module and in
//! [`crate::blueos`], which carries the same ground station over BlueOS's Zenoh topics.

pub(crate) mod carrier;
pub(crate) mod frame;
pub(crate) mod json;
// ArduSub still speaks SET_MODE and REQUEST_DATA_STREAM (deprecated in the MAVLink XML since
// 2015, and what QGroundControl, MAVProxy and pymavlink send to ArduPilot today).
#[allow(deprecated)]
mod gcs;
#[allow(deprecated)]
mod sim_vehicle;
pub(crate) mod socket;

pub use frame::{RxCounters, SigningKey};
pub use gcs::{MavlinkLink, MavlinkOptions};
pub use json::JsonFault;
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

/// Fuzzing and property tests: reads `bytes` as a message mavlink-server published and, when it
/// reads, writes it back and reads that again (which must write the same JSON).
/// Returns the message id, or the fault. Panics only where a message that reads does not write
/// back to itself (the oracle a fuzzer is to trip).
pub fn decode_json_for_fuzzing(bytes: &[u8]) -> Result<u32, JsonFault> {
    use mavlink::Message as _;
    let (header, msg) = json::decode(bytes)?;
    let written = json::encode(header, &msg);
    // A message that reads must write back to JSON that reads to the same writing (compared
    // written, not as structs: a char[N] keeps bytes after its NUL that mean nothing); a
    // difference is a bug, and a bug the fuzzer is to find.
    let again = json::decode(&written).map(|(h, m)| json::encode(h, &m));
    assert!(
        again.as_ref().is_ok_and(|w| *w == written),
        "{msg:?} did not read back: {again:?}"
    );
    Ok(msg.message_id())
}

/// Benchmarks: reads `bytes` as one JSON message of mavlink-server's (the BlueOS link's receive
/// path); its message id.
pub fn read_json_for_bench(bytes: &[u8]) -> Result<u32, JsonFault> {
    use mavlink::Message as _;
    json::decode(bytes).map(|(_, m)| m.message_id())
}

/// Benchmarks: reads `bytes` as MAVLink frames in one datagram (the raw and socket links'
/// receive path); the frames accepted.
pub fn read_frames_for_bench(bytes: &[u8]) -> usize {
    let mut p = frame::Parser::new(None);
    let mut out = Vec::new();
    p.push(socket::PeerId(0), bytes, false, &mut out);
    out.len()
}
