//! What is on a BlueOS network: [`discover`] listens to mavlink-server's topics (both
//! encodings) and the camera topics of BlueOS's camera manager (`video/<name>/stream`,
//! `foxglove.CompressedVideo` in CDR) for a while and reports every MAVLink sender by its
//! heartbeat and every camera by its samples.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};
use zenoh::Wait;

use crate::ardusub::SubMode;
use crate::link::LinkError;
use crate::mavlink::frame::Parser;
use crate::mavlink::json;
use crate::mavlink::socket::PeerId;
use crate::zenoh::ZenohOptions;

/// A MAVLink sender seen by its heartbeat.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MavlinkNode {
    /// Its system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// MAV_TYPE, by name (`MAV_TYPE_SUBMARINE`).
    pub mav_type: String,
    /// MAV_AUTOPILOT, by name.
    pub autopilot: String,
    /// Armed (MAV_MODE_FLAG_SAFETY_ARMED).
    pub armed: bool,
    /// Its custom mode number.
    pub custom_mode: u32,
    /// ArduSub's name of that mode (a submarine on ArduPilot), else None.
    pub mode: Option<&'static str>,
    /// Heartbeats heard in the window (one per sequence number, whichever topic carried it).
    pub heartbeats: u64,
    /// How long before the end of the window its last heartbeat came, s.
    pub last_heartbeat_s: f64,
    /// Where it was heard: `json` (mavlink/out), `raw` (mavlink_raw/out) or both.
    pub carriers: Vec<&'static str>,
}

impl MavlinkNode {
    /// A vehicle (an autopilot that is not a ground station), not mavlink-server or a GCS.
    pub fn is_vehicle(&self) -> bool {
        self.autopilot != "MAV_AUTOPILOT_INVALID" && self.mav_type != "MAV_TYPE_GCS"
    }
}

/// A camera topic seen.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CameraTopic {
    /// Its key (`video/<name>/stream`), what `--video zenoh:KEY` takes.
    pub key: String,
    /// Samples (video access units) in the window.
    pub samples: u64,
    /// Bytes in the window.
    pub bytes: u64,
}

/// What a BlueOS network has on its Zenoh topics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BlueOsNetwork {
    /// How long it listened, s.
    pub listened_s: f64,
    /// MAVLink vehicles (autopilots).
    pub vehicles: Vec<MavlinkNode>,
    /// Other MAVLink senders (mavlink-server itself, ground stations, cameras).
    pub others: Vec<MavlinkNode>,
    /// JSON messages on `mavlink/out`.
    pub json_messages: u64,
    /// Raw frames on `mavlink_raw/out`.
    pub raw_frames: u64,
    /// JSON messages that did not read.
    pub unreadable: u64,
    /// Camera topics.
    pub cameras: Vec<CameraTopic>,
}

#[derive(Debug, Default)]
struct Tally {
    /// Each sender, when it was last heard and the sequence number of its last heartbeat.
    nodes: BTreeMap<(u8, u8), (MavlinkNode, Instant, Option<u8>)>,
    json_messages: u64,
    raw_frames: u64,
    unreadable: u64,
    cameras: BTreeMap<String, (u64, u64)>,
}

impl Tally {
    fn heartbeat(&mut self, h: mavlink::MavHeader, hb: &apm::HEARTBEAT_DATA, via: &'static str) {
        let Ok(system_id) = u8::try_from(h.system_id) else {
            return;
        };
        let armed = hb
            .base_mode
            .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        let ardusub = hb.mavtype == apm::MavType::MAV_TYPE_SUBMARINE
            && hb.autopilot == apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA;
        let now = Instant::now();
        let e = self
            .nodes
            .entry((system_id, h.component_id))
            .or_insert_with(|| {
                (
                    MavlinkNode {
                        system_id,
                        component_id: h.component_id,
                        mav_type: String::new(),
                        autopilot: String::new(),
                        armed,
                        custom_mode: 0,
                        mode: None,
                        heartbeats: 0,
                        last_heartbeat_s: 0.0,
                        carriers: Vec::new(),
                    },
                    now,
                    None,
                )
            });
        let n = &mut e.0;
        n.mav_type = format!("{:?}", hb.mavtype);
        n.autopilot = format!("{:?}", hb.autopilot);
        n.armed = armed;
        n.custom_mode = hb.custom_mode;
        n.mode = ardusub
            .then(|| SubMode::from_number(hb.custom_mode).map(SubMode::name))
            .flatten();
        // The same heartbeat on both topics counts once.
        if e.2 != Some(h.sequence) {
            n.heartbeats += 1;
        }
        if !n.carriers.contains(&via) {
            n.carriers.push(via);
            n.carriers.sort_unstable();
        }
        e.1 = now;
        e.2 = Some(h.sequence);
    }
}

fn lock(t: &Mutex<Tally>) -> std::sync::MutexGuard<'_, Tally> {
    t.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Listens on the network of `opts` for `window`: MAVLink heartbeats on `mavlink/out` (JSON)
/// and `mavlink_raw/out` (frames), camera samples on `video/*/stream`.
pub fn discover(opts: &ZenohOptions, window: Duration) -> Result<BlueOsNetwork, LinkError> {
    let session = crate::zenoh::open_session(opts)?;
    let tally: Arc<Mutex<Tally>> = Arc::default();
    let zerr = crate::zenoh::zerr("subscribing to BlueOS's topics");
    let t = tally.clone();
    let _json = session
        .declare_subscriber("mavlink/out")
        .callback(move |s| {
            let mut g = lock(&t);
            g.json_messages += 1;
            match json::decode(&s.payload().to_bytes()) {
                Ok((h, MavMessage::HEARTBEAT(hb))) => g.heartbeat(h, &hb, "json"),
                Ok(_) => {}
                Err(_) => g.unreadable += 1,
            }
        })
        .wait()
        .map_err(&zerr)?;
    let t = tally.clone();
    let parser = Mutex::new(Parser::new(None));
    let _raw = session
        .declare_subscriber("mavlink_raw/out")
        .callback(move |s| {
            let mut frames = Vec::new();
            parser.lock().unwrap_or_else(PoisonError::into_inner).push(
                PeerId(0),
                &s.payload().to_bytes(),
                false,
                &mut frames,
            );
            let mut g = lock(&t);
            g.raw_frames += 1;
            for f in frames {
                if let MavMessage::HEARTBEAT(hb) = &f.msg {
                    g.heartbeat(f.header, hb, "raw");
                }
            }
        })
        .wait()
        .map_err(&zerr)?;
    let t = tally.clone();
    let _video = session
        .declare_subscriber("video/*/stream")
        .callback(move |s| {
            let mut g = lock(&t);
            let e = g
                .cameras
                .entry(s.key_expr().as_str().to_owned())
                .or_insert((0, 0));
            e.0 += 1;
            e.1 += s.payload().len() as u64;
        })
        .wait()
        .map_err(&zerr)?;
    let t0 = Instant::now();
    std::thread::sleep(window);
    let end = Instant::now();
    let listened_s = t0.elapsed().as_secs_f64();
    let g = std::mem::take(&mut *lock(&tally));
    drop((_json, _raw, _video));
    session
        .close()
        .wait()
        .map_err(crate::zenoh::zerr("closing the session"))?;
    let (vehicles, others): (Vec<_>, Vec<_>) = g
        .nodes
        .into_values()
        .map(|(mut n, at, _)| {
            n.last_heartbeat_s = end.duration_since(at).as_secs_f64();
            n
        })
        .partition(MavlinkNode::is_vehicle);
    Ok(BlueOsNetwork {
        listened_s,
        vehicles,
        others,
        json_messages: g.json_messages,
        raw_frames: g.raw_frames,
        unreadable: g.unreadable,
        cameras: g
            .cameras
            .into_iter()
            .map(|(key, (samples, bytes))| CameraTopic {
                key,
                samples,
                bytes,
            })
            .collect(),
    })
}
