//! BlueOS's camera topics on Zenoh: `foxglove.CompressedVideo` (CDR) samples in and out.

use std::time::{Instant, SystemTime, UNIX_EPOCH};

use tether_video::compressed::{CompressedVideo, Time};
use tether_video::{Codec, annexb};
use zenoh::Wait;
use zenoh::pubsub::{Publisher, Subscriber};

use super::{Outbox, VideoError, VideoSample, VideoSink};
use crate::ZenohOptions;

/// A live subscription (its session and subscriber; dropping it undeclares both).
pub(super) struct Subscription {
    _subscriber: Subscriber<()>,
    _session: zenoh::Session,
}

impl std::fmt::Debug for Subscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Subscription")
    }
}

fn zerr(key: &str) -> impl Fn(zenoh::Error) -> VideoError + '_ {
    move |e| VideoError::Zenoh {
        key: key.to_owned(),
        why: e.to_string(),
    }
}

fn open(key: &str, opts: &ZenohOptions) -> Result<zenoh::Session, VideoError> {
    crate::zenoh::open_session(opts).map_err(|e| VideoError::Zenoh {
        key: key.to_owned(),
        why: e.to_string(),
    })
}

/// Subscribes to `key`; each sample is decoded on zenoh's callback thread and put in the
/// outbox (never blocking: the outbox drops the oldest).
pub(super) fn subscribe(
    key: &str,
    opts: &ZenohOptions,
    outbox: Outbox,
) -> Result<Subscription, VideoError> {
    let session = open(key, opts)?;
    let subscriber = session
        .declare_subscriber(key.to_owned())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            match CompressedVideo::decode(&bytes) {
                Ok(m) => {
                    let keyframe = annexb::is_keyframe(m.codec, &m.data);
                    outbox.put(VideoSample {
                        codec: m.codec,
                        keyframe,
                        data: m.data,
                        arrival: Instant::now(),
                        sender_time_s: m.timestamp.as_nanos() as f64 * 1e-9,
                    });
                }
                Err(_) => {
                    outbox
                        .counters
                        .unreadable
                        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            }
        })
        .wait()
        .map_err(zerr(key))?;
    Ok(Subscription {
        _subscriber: subscriber,
        _session: session,
    })
}

/// Publishes access units as BlueOS's camera manager does.
pub struct ZenohVideoSink {
    key: String,
    frame_id: String,
    publisher: Publisher<'static>,
    _session: zenoh::Session,
}

impl std::fmt::Debug for ZenohVideoSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohVideoSink")
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

impl ZenohVideoSink {
    /// A publisher on `key` over a session with `opts`.
    pub fn open(key: &str, opts: &ZenohOptions) -> Result<ZenohVideoSink, VideoError> {
        let session = open(key, opts)?;
        let publisher = session
            .declare_publisher(key.to_owned())
            .wait()
            .map_err(zerr(key))?;
        Ok(ZenohVideoSink {
            key: key.to_owned(),
            frame_id: key.split('/').nth(1).unwrap_or("camera").to_owned(),
            publisher,
            _session: session,
        })
    }
}

impl VideoSink for ZenohVideoSink {
    fn send(&mut self, data: &[u8], _keyframe: bool, _capture_s: f64) -> Result<(), VideoError> {
        // BlueOS stamps with the wall clock (Unix time).
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        let msg = CompressedVideo {
            timestamp: Time::from_nanos(now),
            frame_id: self.frame_id.clone(),
            codec: Codec::H264,
            data: data.to_vec(),
        };
        self.publisher
            .put(msg.encode())
            .wait()
            .map_err(zerr(&self.key))
    }

    fn describe(&self) -> String {
        format!("zenoh:{} (foxglove.CompressedVideo, CDR)", self.key)
    }
}
