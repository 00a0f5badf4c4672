//! The ground station's MAVLink over mavlink-server's Zenoh topics: [`ZenohCarrier`], a
//! [`Carrier`] like the socket one, so the ground station's logic is the same on both.
//!
//! - JSON ([`Encoding::Json`], BlueOS's `zenoh` endpoint): the vehicle's messages from
//!   `mavlink/out`, ours to `mavlink/in`, in the form of [`super::json`]; every unreadable
//!   message counted by kind ([`JsonFault`]) and the first of each kind told, by name.
//! - Raw ([`Encoding::Raw`], its `zenohraw` endpoint): MAVLink frames from `mavlink_raw/out`,
//!   ours to `mavlink_raw/in`, through the same frame parser and writer as a UDP socket
//!   (signing included).
//!
//! Other consoles: what another Zenoh client puts on `mavlink/in` (`mavlink_raw/in`) never comes
//! back on the out topic (mavlink-server does not loop it), so the carrier also reads the in
//! topic from *remote* publishers only; their heartbeats reach the station, which tells the pilot
//! another ground station is on the vehicle.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use mavlink::MavlinkVersion;
use mavlink::dialects::ardupilotmega::MavMessage;
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Locality;

use super::Encoding;
use crate::link::LinkError;
use crate::mavlink::carrier::Carrier;
use crate::mavlink::frame::{Parser, Received, Writer};
use crate::mavlink::json::{self, JsonFault};
use crate::mavlink::socket::PeerId;
use crate::zenoh::zerr;

/// Samples held for the station before the newest are dropped (≈ 30 s of ArduSub's streams,
/// as the UDP endpoint's queue).
const INBOX: usize = 8192;

/// Where a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum From {
    /// The vehicle's side: mavlink-server's out topic.
    Vehicle,
    /// Another console's publication on the in topic.
    OtherConsole,
}

/// The topics of an encoding: (what the vehicle says, what the ground stations say).
pub(crate) fn topics(encoding: Encoding) -> (&'static str, &'static str) {
    match encoding {
        Encoding::Json => ("mavlink/out", "mavlink/in"),
        Encoding::Raw => ("mavlink_raw/out", "mavlink_raw/in"),
    }
}

/// The ground station's carrier over a Zenoh session to BlueOS's router.
pub(crate) struct ZenohCarrier {
    encoding: Encoding,
    session: zenoh::Session,
    publisher: zenoh::pubsub::Publisher<'static>,
    _out: zenoh::pubsub::Subscriber<()>,
    _others: zenoh::pubsub::Subscriber<()>,
    inbound: Receiver<(From, Vec<u8>)>,
    /// Samples dropped because the station's queue was full.
    full: Arc<AtomicU64>,
    parser: Parser,
    /// Other consoles' raw frames: only their heartbeats matter, and their bad frames are not
    /// the vehicle link's.
    others: Parser,
    writer: Writer,
    /// Unreadable JSON messages from the vehicle's side, by kind.
    faults: BTreeMap<JsonFault, u64>,
    notices: Vec<String>,
}

fn queue(tx: &Sender<(From, Vec<u8>)>, full: &AtomicU64, item: (From, Vec<u8>)) {
    if let Err(TrySendError::Full(_)) = tx.try_send(item) {
        full.fetch_add(1, Ordering::Relaxed);
    }
    // Disconnected: the carrier is being dropped; nothing is waiting for it.
}

impl ZenohCarrier {
    /// Declares the topics of `encoding` on `session`; `parser` and `writer` frame raw MAVLink
    /// (and number the JSON headers).
    pub(crate) fn new(
        session: zenoh::Session,
        encoding: Encoding,
        parser: Parser,
        writer: Writer,
    ) -> Result<ZenohCarrier, LinkError> {
        let (out_topic, in_topic) = topics(encoding);
        let (tx, inbound) = bounded(INBOX);
        let full = Arc::new(AtomicU64::new(0));
        let subscribe = |topic: &'static str, from: From, origin: Locality| {
            let (tx, full) = (tx.clone(), full.clone());
            session
                .declare_subscriber(topic)
                .allowed_origin(origin)
                .callback(move |s| queue(&tx, &full, (from, s.payload().to_bytes().into_owned())))
                .wait()
                .map_err(zerr("subscribing to mavlink-server's topics"))
        };
        let out = subscribe(out_topic, From::Vehicle, Locality::Any)?;
        let others = subscribe(in_topic, From::OtherConsole, Locality::Remote)?;
        let publisher = session
            .declare_publisher(in_topic)
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr("declaring the publisher on mavlink-server's in topic"))?;
        Ok(ZenohCarrier {
            encoding,
            session,
            publisher,
            _out: out,
            _others: others,
            inbound,
            full,
            parser,
            others: Parser::new(None),
            writer,
            faults: BTreeMap::new(),
            notices: Vec::new(),
        })
    }

    /// One sample into `out`.
    fn read(&mut self, from: From, bytes: &[u8], out: &mut Vec<Received>) {
        let peer = PeerId(u32::from(from == From::OtherConsole));
        match self.encoding {
            Encoding::Raw if from == From::Vehicle => self.parser.push(peer, bytes, false, out),
            Encoding::Raw => {
                let first = out.len();
                self.others.push(peer, bytes, false, out);
                // Of what was just read, only another console's heartbeat matters to the
                // station.
                let mut k = 0;
                out.retain(|r| {
                    k += 1;
                    k <= first || matches!(r.msg, MavMessage::HEARTBEAT(_))
                });
            }
            Encoding::Json => match json::decode(bytes) {
                Ok((header, msg)) => {
                    if from == From::OtherConsole && !matches!(msg, MavMessage::HEARTBEAT(_)) {
                        return;
                    }
                    out.push(Received {
                        peer,
                        header,
                        version: MavlinkVersion::V2,
                        signed: false,
                        msg,
                    });
                }
                Err(_) if from == From::OtherConsole => {}
                Err(fault) => {
                    let n = self.faults.entry(fault.clone()).or_insert(0);
                    *n += 1;
                    if *n == 1 {
                        self.notices.push(format!(
                            "mavlink/out: {fault} (counted, ignored; more of this kind are counted only)"
                        ));
                    }
                }
            },
        }
    }
}

impl Carrier for ZenohCarrier {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Received>) -> bool {
        // Timeout and a closed channel (the session's callbacks gone) both mean nothing came.
        let Ok((from, bytes)) = self.inbound.recv_timeout(timeout) else {
            return false;
        };
        self.read(from, &bytes, out);
        while let Ok((from, bytes)) = self.inbound.try_recv() {
            self.read(from, &bytes, out);
        }
        true
    }

    fn send(&mut self, msg: &MavMessage) {
        let payload = match self.encoding {
            Encoding::Json => json::encode(self.writer.next_header(), msg),
            Encoding::Raw => self.writer.encode(msg),
        };
        // A put that fails (the session closing) loses one message of a stream that repeats
        // (heartbeat 1 Hz, MANUAL_CONTROL 25 Hz, commands retried until answered).
        let _ = self.publisher.put(payload).wait();
    }

    fn system_id(&self) -> u8 {
        self.writer.system_id()
    }

    fn dropped(&self) -> u64 {
        let json: u64 = self.faults.values().sum();
        self.parser.counters().dropped() + json + self.full.load(Ordering::Relaxed)
    }

    fn notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }

    fn faults(&self) -> Vec<(JsonFault, u64)> {
        self.faults.iter().map(|(k, n)| (k.clone(), *n)).collect()
    }
}

impl Drop for ZenohCarrier {
    fn drop(&mut self) {
        // Closing tells the router at once (rather than at the lease's end); a session that
        // fails to close is gone with the process anyway.
        let _ = self.session.close().wait();
    }
}
