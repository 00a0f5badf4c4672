//! Video in and out: the cameras a console shows (`--video SOURCE`) and the simulated camera's
//! stream (`tether sim --camera SINK`). The codecs, RTP and BlueOS's message live in
//! `tether_video`; this module moves their bytes over UDP and Zenoh on threads of its own, and
//! hands the console [`VideoSample`]s on a bounded channel (the oldest dropped and counted when
//! the reader falls behind: video never waits for anyone).
//!
//! Sources: `udp:PORT` / `udp:ADDR:PORT` (RTP/H.264, payload type 96: QGroundControl's port
//! 5600 and mavlink-camera-manager's UDP streams), `rtsp://…` (retina's client) and `zenoh:KEY` (BlueOS's
//! `video/<name>/stream`, `foxglove.CompressedVideo`). Sinks: `udp:HOST:PORT` and `zenoh:KEY`.

use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender, TrySendError};
use tether_video::Codec;

mod bus;
mod rtsp;
mod udp;

pub use bus::ZenohVideoSink;
pub use udp::RtpSink;

/// Where a camera's video comes from (`--video`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoSource {
    /// RTP/H.264 datagrams arriving on this address (`udp:5600` listens on 0.0.0.0:5600).
    Udp(SocketAddr),
    /// `foxglove.CompressedVideo` samples on this Zenoh key (`video/<name>/stream`).
    Zenoh(String),
    /// An RTSP camera (`rtsp://HOST[:PORT]/PATH`), its first H.264/H.265 stream over TCP.
    Rtsp(String),
    /// Pictures made in this process (the simulated camera), under this name; not a
    /// command-line form.
    Local(String),
}

/// Where the simulated camera's stream goes (`--camera`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoSinkSpec {
    /// RTP/H.264 to this address (a topside's port 5600, as the BlueROV preset sends).
    Udp(SocketAddr),
    /// `foxglove.CompressedVideo` on this Zenoh key, as BlueOS publishes a camera.
    Zenoh(String),
}

/// A bad `--video` / `--camera` value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VideoSpecError {
    /// Not one of the forms.
    #[error(
        "{0:?}: expected udp:PORT, udp:ADDR:PORT or zenoh:KEY (e.g. zenoh:video/camera0/stream)"
    )]
    Form(String),
    /// The port or address does not parse.
    #[error("{spec:?}: {why}")]
    Address {
        /// What was given.
        spec: String,
        /// Why.
        why: String,
    },
    /// A Zenoh key that is not a key expression.
    #[error(
        "{spec:?}: the Zenoh key must be non-empty, without spaces, '#', '?' or '$' and not start or end with '/'"
    )]
    Key {
        /// What was given.
        spec: String,
    },
}

fn parse_udp(spec: &str, rest: &str, default_ip: &str) -> Result<SocketAddr, VideoSpecError> {
    let bad = |why: String| VideoSpecError::Address {
        spec: spec.to_owned(),
        why,
    };
    let text = if rest.contains(':') && !rest.starts_with('[') || rest.starts_with('[') {
        rest.to_owned()
    } else {
        format!("{default_ip}:{rest}")
    };
    let addr = SocketAddr::from_str(&text)
        .map_err(|e| bad(format!("{text}: {e} (expected PORT or ADDR:PORT)")))?;
    if addr.port() == 0 {
        return Err(bad(
            "port 0: give the port the stream is on (5600 by default)".into(),
        ));
    }
    Ok(addr)
}

fn parse_key(spec: &str, key: &str) -> Result<String, VideoSpecError> {
    let ok = !key.is_empty()
        && !key.starts_with('/')
        && !key.ends_with('/')
        && !key.contains(['#', '?', '$', ' ']);
    if ok {
        Ok(key.to_owned())
    } else {
        Err(VideoSpecError::Key {
            spec: spec.to_owned(),
        })
    }
}

impl FromStr for VideoSource {
    type Err = VideoSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(rest) = s.strip_prefix("udp:") {
            return Ok(VideoSource::Udp(parse_udp(s, rest, "0.0.0.0")?));
        }
        if let Some(key) = s.strip_prefix("zenoh:") {
            return Ok(VideoSource::Zenoh(parse_key(s, key)?));
        }
        if s.starts_with("rtsp://") {
            let u = url::Url::parse(s).map_err(|e| VideoSpecError::Address {
                spec: s.to_owned(),
                why: format!("not a URL: {e}"),
            })?;
            if u.host_str().is_none_or(str::is_empty) {
                return Err(VideoSpecError::Address {
                    spec: s.to_owned(),
                    why: "no host (rtsp://HOST[:PORT]/PATH)".into(),
                });
            }
            return Ok(VideoSource::Rtsp(s.to_owned()));
        }
        Err(VideoSpecError::Form(s.to_owned()))
    }
}

impl FromStr for VideoSinkSpec {
    type Err = VideoSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(rest) = s.strip_prefix("udp:") {
            if !rest.contains(':') {
                return Err(VideoSpecError::Address {
                    spec: s.to_owned(),
                    why: "a sender needs the receiver's HOST:PORT (e.g. udp:192.168.2.1:5600)"
                        .into(),
                });
            }
            return Ok(VideoSinkSpec::Udp(parse_udp(s, rest, "127.0.0.1")?));
        }
        if let Some(key) = s.strip_prefix("zenoh:") {
            return Ok(VideoSinkSpec::Zenoh(parse_key(s, key)?));
        }
        Err(VideoSpecError::Form(s.to_owned()))
    }
}

impl std::fmt::Display for VideoSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VideoSource::Udp(a) => write!(f, "udp:{a}"),
            VideoSource::Zenoh(k) => write!(f, "zenoh:{k}"),
            VideoSource::Rtsp(u) => f.write_str(u),
            VideoSource::Local(n) => write!(f, "simulated camera {n}"),
        }
    }
}

impl std::fmt::Display for VideoSinkSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VideoSinkSpec::Udp(a) => write!(f, "udp:{a}"),
            VideoSinkSpec::Zenoh(k) => write!(f, "zenoh:{k}"),
        }
    }
}

impl VideoSource {
    /// The camera's name in a recording: the Zenoh key's camera (`video/<name>/stream` →
    /// `<name>`) or `udp<PORT>`.
    pub fn camera_name(&self) -> String {
        match self {
            VideoSource::Udp(a) => format!("udp{}", a.port()),
            VideoSource::Local(n) => n.clone(),
            VideoSource::Rtsp(u) => {
                // rtsp://host:8554/video_1 → video_1 (the path's last part), else the host.
                let tail = u.trim_end_matches('/').rsplit('/').next().unwrap_or(u);
                tail.replace([':', '.'], "_")
            }
            VideoSource::Zenoh(k) => {
                let parts: Vec<&str> = k.split('/').collect();
                match parts.as_slice() {
                    ["video", name, "stream"] => (*name).to_owned(),
                    _ => k.replace('/', "_"),
                }
            }
        }
    }
}

/// One encoded picture as it arrived.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoSample {
    /// H.264 or H.265.
    pub codec: Codec,
    /// One access unit, Annex B.
    pub data: Vec<u8>,
    /// A random-access picture (with its parameter sets).
    pub keyframe: bool,
    /// When it was complete at the console.
    pub arrival: Instant,
    /// The sender's time of the picture, s: the RTP timestamp / 90 kHz (from an arbitrary
    /// start), or BlueOS's timestamp (Unix time).
    pub sender_time_s: f64,
}

/// What a source has counted, shared with its thread.
#[derive(Debug, Default)]
struct Counters {
    frames: AtomicU64,
    bytes: AtomicU64,
    lost_packets: AtomicU64,
    broken_frames: AtomicU64,
    queue_dropped: AtomicU64,
    unreadable: AtomicU64,
}

/// A copy of a source's counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct VideoCounts {
    /// Pictures delivered to the channel.
    pub frames: u64,
    /// Their bytes.
    pub bytes: u64,
    /// RTP packets never received.
    pub lost_packets: u64,
    /// Pictures not delivered because they (or one they depend on) were incomplete.
    pub broken_frames: u64,
    /// Pictures dropped because the reader fell behind (the channel was full).
    pub queue_dropped: u64,
    /// Samples or datagrams that did not read.
    pub unreadable: u64,
}

impl Counters {
    fn snapshot(&self) -> VideoCounts {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        VideoCounts {
            frames: l(&self.frames),
            bytes: l(&self.bytes),
            lost_packets: l(&self.lost_packets),
            broken_frames: l(&self.broken_frames),
            queue_dropped: l(&self.queue_dropped),
            unreadable: l(&self.unreadable),
        }
    }
}

/// Why a video source or sink could not start.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// The socket could not be opened.
    #[error("{what} {addr}: {source}")]
    Socket {
        /// What the socket was for.
        what: &'static str,
        /// Its address.
        addr: SocketAddr,
        /// The OS's reason.
        source: std::io::Error,
    },
    /// Zenoh refused.
    #[error("zenoh:{key}: {why}")]
    Zenoh {
        /// The key.
        key: String,
        /// Zenoh's reason.
        why: String,
    },
    /// The thread could not be started.
    #[error("starting the video thread: {0}")]
    Spawn(std::io::Error),
    /// The RTSP session failed.
    #[error("{url}: {why}")]
    Rtsp {
        /// The camera's URL.
        url: String,
        /// Why.
        why: String,
    },
    /// A local source is made with [`VideoInput::local`], not opened.
    #[error("{0}: a camera of this process is not opened from the network")]
    Local(String),
}

/// The newest samples of a source, for whoever reads them; the oldest are dropped (and
/// counted) when nobody keeps up.
#[derive(Debug, Clone)]
struct Outbox {
    tx: Sender<VideoSample>,
    oldest: Receiver<VideoSample>,
    counters: Arc<Counters>,
}

impl Outbox {
    fn put(&self, mut s: VideoSample) {
        self.counters.frames.fetch_add(1, Ordering::Relaxed);
        self.counters
            .bytes
            .fetch_add(s.data.len() as u64, Ordering::Relaxed);
        loop {
            match self.tx.try_send(s) {
                Ok(()) => return,
                Err(TrySendError::Full(back)) => {
                    if self.oldest.try_recv().is_ok() {
                        self.counters.queue_dropped.fetch_add(1, Ordering::Relaxed);
                    }
                    s = back;
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }
}

/// A running video source: its samples, its counters, its thread.
#[derive(Debug)]
pub struct VideoInput {
    source: VideoSource,
    rx: Receiver<VideoSample>,
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
    /// Keeps a Zenoh subscription alive (dropped at shutdown).
    _subscription: Option<bus::Subscription>,
}

/// How many pictures a source holds for its reader (a second at 30 fps, ~2 MB at 720p).
pub const VIDEO_QUEUE: usize = 32;

impl VideoInput {
    /// Starts receiving `source` (Zenoh sources use `zenoh`'s session settings).
    pub fn open(
        source: &VideoSource,
        zenoh: &crate::ZenohOptions,
    ) -> Result<VideoInput, VideoError> {
        let (tx, rx) = crossbeam_channel::bounded(VIDEO_QUEUE);
        let counters = Arc::new(Counters::default());
        let outbox = Outbox {
            tx,
            oldest: rx.clone(),
            counters: counters.clone(),
        };
        let stop = Arc::new(AtomicBool::new(false));
        let (handle, subscription) = match source {
            VideoSource::Udp(addr) => (Some(udp::spawn(*addr, outbox, stop.clone())?), None),
            VideoSource::Zenoh(key) => (None, Some(bus::subscribe(key, zenoh, outbox)?)),
            VideoSource::Rtsp(url) => (Some(rtsp::spawn(url, outbox, stop.clone())?), None),
            VideoSource::Local(name) => {
                return Err(VideoError::Local(name.clone()));
            }
        };
        Ok(VideoInput {
            source: source.clone(),
            rx,
            counters,
            stop,
            handle,
            _subscription: subscription,
        })
    }

    /// A source fed by this process (the simulated camera): the input, and the feed its
    /// pictures go into (bounded, the oldest dropped like any source's).
    pub fn local(name: &str) -> (VideoInput, LocalFeed) {
        let (tx, rx) = crossbeam_channel::bounded(VIDEO_QUEUE);
        let counters = Arc::new(Counters::default());
        let feed = LocalFeed(Outbox {
            tx,
            oldest: rx.clone(),
            counters: counters.clone(),
        });
        let input = VideoInput {
            source: VideoSource::Local(name.to_owned()),
            rx,
            counters,
            stop: Arc::new(AtomicBool::new(false)),
            handle: None,
            _subscription: None,
        };
        (input, feed)
    }

    /// What it receives.
    pub fn source(&self) -> &VideoSource {
        &self.source
    }

    /// The channel of samples (bounded; read it, or the oldest go).
    pub fn samples(&self) -> &Receiver<VideoSample> {
        &self.rx
    }

    /// Counters so far.
    pub fn counts(&self) -> VideoCounts {
        self.counters.snapshot()
    }

    /// Stops the thread (or the subscription) and waits for it.
    pub fn shutdown(mut self) -> VideoCounts {
        self.stop.store(true, Ordering::Relaxed);
        self._subscription = None;
        if let Some(h) = self.handle.take() {
            // A panic in the receive thread has already ended the stream; the counters say
            // how far it got.
            let _ = h.join();
        }
        self.counters.snapshot()
    }
}

impl Drop for VideoInput {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The producer's end of a [`VideoInput::local`] source.
#[derive(Debug, Clone)]
pub struct LocalFeed(Outbox);

impl LocalFeed {
    /// Hands over one picture; never waits.
    pub fn put(&self, sample: VideoSample) {
        self.0.put(sample);
    }
}

/// Where encoded pictures go (the simulated camera's stream).
pub trait VideoSink: Send {
    /// Sends one access unit taken at `capture_s` (seconds on the sender's clock).
    fn send(&mut self, data: &[u8], keyframe: bool, capture_s: f64) -> Result<(), VideoError>;
    /// Where it goes.
    fn describe(&self) -> String;
}

/// Opens a sink.
pub fn open_sink(
    spec: &VideoSinkSpec,
    zenoh: &crate::ZenohOptions,
) -> Result<Box<dyn VideoSink>, VideoError> {
    Ok(match spec {
        VideoSinkSpec::Udp(addr) => Box::new(RtpSink::connect(*addr)?),
        VideoSinkSpec::Zenoh(key) => Box::new(ZenohVideoSink::open(key, zenoh)?),
    })
}

#[cfg(test)]
mod tests;
