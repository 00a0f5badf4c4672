//! RTSP cameras (`--video rtsp://HOST[:PORT]/PATH`, as BlueOS's mavlink-camera-manager serves
//! `rtsp://<vehicle>:8554/video_<i>`): retina's client (DESCRIBE, SETUP over TCP interleaved,
//! PLAY) on a current-thread tokio runtime of its own thread, its frames in Annex B with the
//! parameter sets before each keyframe; a frame retina reports loss before is dropped with
//! what follows until a keyframe, as on RTP over UDP.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use futures::StreamExt;
use retina::client::{PlayOptions, Session, SessionOptions, SetupOptions, Transport};
use retina::codec::{CodecItem, FrameFormat};
use tether_video::{Codec, annexb};

use super::{Outbox, VideoError, VideoSample};

/// How long the session may take to DESCRIBE, SETUP and PLAY.
const START_TIMEOUT: Duration = Duration::from_secs(10);

/// Starts `tether-video-rtsp`: connects to `url` and receives its first video stream.
pub(super) fn spawn(
    url: &str,
    outbox: Outbox,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, VideoError> {
    let parsed = url::Url::parse(url).map_err(|e| VideoError::Rtsp {
        url: url.to_owned(),
        why: e.to_string(),
    })?;
    let name = url.to_owned();
    std::thread::Builder::new()
        .name("tether-video-rtsp".into())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(_) => return,
            };
            // A session that fails (refused, no video stream, the camera gone) ends this
            // camera's pictures; the console shows it as stalled.
            let _ = rt.block_on(receive(parsed, &outbox, &stop, &name));
        })
        .map_err(VideoError::Spawn)
}

async fn receive(
    url: url::Url,
    outbox: &Outbox,
    stop: &AtomicBool,
    name: &str,
) -> Result<(), VideoError> {
    let fail = |e: retina::Error| VideoError::Rtsp {
        url: name.to_owned(),
        why: e.to_string(),
    };
    let start = async {
        let mut session = Session::describe(url, SessionOptions::default())
            .await
            .map_err(fail)?;
        let Some((i, codec)) = session.streams().iter().enumerate().find_map(|(i, s)| {
            (s.media() == "video")
                .then(|| Codec::from_name(s.encoding_name()).map(|c| (i, c)))
                .flatten()
        }) else {
            return Err(VideoError::Rtsp {
                url: name.to_owned(),
                why: "no H.264 or H.265 video stream in its description".into(),
            });
        };
        session
            .setup(
                i,
                SetupOptions::default()
                    .transport(Transport::Tcp(Default::default()))
                    .frame_format(FrameFormat::SIMPLE),
            )
            .await
            .map_err(fail)?;
        let playing = session.play(PlayOptions::default()).await.map_err(fail)?;
        Ok((playing.demuxed().map_err(fail)?, codec))
    };
    let (mut demuxed, codec) =
        tokio::time::timeout(START_TIMEOUT, start)
            .await
            .map_err(|_| VideoError::Rtsp {
                url: name.to_owned(),
                why: format!("no answer within {} s", START_TIMEOUT.as_secs()),
            })??;
    let mut need_keyframe = true;
    while !stop.load(Ordering::Relaxed) {
        let item = match tokio::time::timeout(Duration::from_millis(100), demuxed.next()).await {
            Err(_) => continue,
            Ok(None) => return Ok(()),
            Ok(Some(item)) => item,
        };
        let Ok(CodecItem::VideoFrame(f)) = item else {
            if item.is_err() {
                outbox.counters.unreadable.fetch_add(1, Ordering::Relaxed);
            }
            continue;
        };
        let keyframe = f.is_random_access_point() || annexb::is_keyframe(codec, f.data());
        if f.loss() > 0 {
            outbox
                .counters
                .lost_packets
                .fetch_add(u64::from(f.loss()), Ordering::Relaxed);
            need_keyframe = true;
        }
        if need_keyframe && !keyframe {
            outbox
                .counters
                .broken_frames
                .fetch_add(1, Ordering::Relaxed);
            continue;
        }
        need_keyframe = false;
        let ts = f.timestamp();
        outbox.put(VideoSample {
            codec,
            keyframe,
            sender_time_s: ts.elapsed_secs(),
            data: f.into_data(),
            arrival: Instant::now(),
        });
    }
    Ok(())
}
