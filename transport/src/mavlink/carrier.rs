//! What carries the ground station's MAVLink to the vehicle: [`Carrier`], one trait for the two
//! ways tether reaches an ArduSub vehicle — a socket (UDP/TCP bytes, framed by
//! [`super::frame::Parser`]: [`SocketCarrier`]) or BlueOS's Zenoh topics (`crate::blueos`:
//! mavlink-server's JSON or its raw frames). The ground station's logic
//! ([`super::gcs`]) is written once, against this trait.

use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;

use super::frame::{Parser, Received, Writer};
use super::json::JsonFault;
use super::socket::Endpoint;

/// Where the ground station's messages go and the vehicle's come from.
pub(crate) trait Carrier: Send {
    /// Waits up to `timeout` for what the vehicle's side sent and appends every message read
    /// (checked, in the order they came) to `out`. False when nothing came.
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Received>) -> bool;

    /// Sends `msg` as this ground station (system and component id, the next sequence number,
    /// signed where the carrier can and a key is set).
    fn send(&mut self, msg: &MavMessage);

    /// This ground station's MAVLink system id.
    fn system_id(&self) -> u8;

    /// Everything received and dropped so far (bad frames, unreadable JSON, a full queue).
    fn dropped(&self) -> u64;

    /// What the carrier has to tell the pilot since the last call (the first unreadable
    /// message of each kind, named), as words made at this edge.
    fn notices(&mut self) -> Vec<String> {
        Vec::new()
    }

    /// Messages that did not read, by kind (BlueOS's JSON; a socket's bad frames are in
    /// [`Carrier::dropped`] and the parser's counters).
    fn faults(&self) -> Vec<(JsonFault, u64)> {
        Vec::new()
    }
}

/// MAVLink bytes over a UDP or TCP endpoint.
pub(crate) struct SocketCarrier {
    ep: Endpoint,
    parser: Parser,
    writer: Writer,
}

impl SocketCarrier {
    /// The carrier over `ep`, reading with `parser` and writing with `writer`.
    pub(crate) fn new(ep: Endpoint, parser: Parser, writer: Writer) -> SocketCarrier {
        SocketCarrier { ep, parser, writer }
    }
}

impl Carrier for SocketCarrier {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Received>) -> bool {
        let Some(first) = self.ep.recv(timeout) else {
            return false;
        };
        self.parser
            .push(first.peer, &first.bytes, first.stream, out);
        while let Some(r) = self.ep.try_recv() {
            self.parser.push(r.peer, &r.bytes, r.stream, out);
        }
        true
    }

    fn send(&mut self, msg: &MavMessage) {
        let b = self.writer.encode(msg);
        // How many peers got it is not the station's concern: a lost datagram is MAVLink's
        // normal weather (retries and the 25 Hz stream cover it).
        let _ = self.ep.send_all(&b);
    }

    fn system_id(&self) -> u8 {
        self.writer.system_id()
    }

    fn dropped(&self) -> u64 {
        self.parser.counters().dropped()
    }
}
