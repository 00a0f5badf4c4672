//! Cameras into the console and its recording, against independent peers: GStreamer's
//! `x264enc ! rtph264pay` as the sender, a UDP relay that loses packets, a Python Zenoh peer
//! publishing BlueOS's `foxglove.CompressedVideo`, and rerun-sdk + PyAV (FFmpeg) reading the
//! `.rrd` back and decoding what tether recorded.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Proc, free_port, peer_script, python, run_peer, temp_dir, tether_cmd};

/// The tests run one at a time: each is a real-time stream, and the simulated camera's frame
/// rate is part of what is measured.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// `gst-launch-1.0` with the plugins the tests use, or None (skipped; a failure under CI).
fn gstreamer(test: &str) -> Option<&'static str> {
    let ok = Command::new("gst-inspect-1.0")
        .args(["x264enc"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
        && Command::new("gst-inspect-1.0")
            .args(["rtph264pay"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
    if ok {
        Some("gst-launch-1.0")
    } else {
        common::skip_unless_ci(&format!(
            "{test}: GStreamer with x264enc and rtph264pay (gstreamer1.0-tools, -plugins-good, -plugins-ugly)"
        ));
        None
    }
}

/// A live 30 fps test pattern of `n` frames, W×H, x264 (zerolatency: no B-frames, a keyframe
/// every 30), payloaded by rtph264pay to 127.0.0.1:`port`.
fn gst_sender(gst: &str, n: u32, w: u32, h: u32, port: u16) -> Proc {
    Proc::spawn(
        Command::new(gst)
            .args([
                "-q",
                "videotestsrc",
                &format!("num-buffers={n}"),
                "is-live=true",
                "pattern=ball",
                "!",
            ])
            .arg(format!("video/x-raw,width={w},height={h},framerate=30/1"))
            .args([
                "!",
                "x264enc",
                "tune=zerolatency",
                "key-int-max=30",
                "speed-preset=ultrafast",
                "!",
            ])
            .args([
                "rtph264pay",
                "config-interval=-1",
                "!",
                "udpsink",
                "host=127.0.0.1",
            ])
            .arg(format!("port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "gst-launch-1.0",
    )
}

/// `tether pilot --headless --realtime --no-camera --duration S --video SOURCE --rrd X --json`
/// plus `extra`.
fn pilot_with(source: &str, seconds: f64, rrd: &Path, extra: &[&str]) -> Proc {
    Proc::spawn(
        tether_cmd()
            .args([
                "pilot",
                "--headless",
                "--realtime",
                "--no-gamepad",
                "--json",
            ])
            .args(["--no-camera", "--duration", &seconds.to_string()])
            .args(["--video", source])
            .args(extra)
            .arg("--rrd")
            .arg(rrd)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        "tether pilot --video",
    )
}

/// [`pilot_with`] on `udp:127.0.0.1:PORT`.
fn pilot_with_video(port: u16, seconds: f64, rrd: &Path) -> Proc {
    pilot_with(&format!("udp:127.0.0.1:{port}"), seconds, rrd, &[])
}

fn report(p: &mut Proc) -> serde_json::Value {
    let status = p
        .wait_timeout(Duration::from_secs(60))
        .expect("tether pilot ended");
    let mut out = String::new();
    let mut err = String::new();
    use std::io::Read;
    p.child()
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    p.child()
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "tether pilot: {status:?}\n{err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

#[test]
fn gstreamer_rtp_h264_is_recorded_whole_and_decodes_to_every_frame_at_its_size() {
    let _serial = serial();
    let Some(gst) = gstreamer("gstreamer_rtp_h264_is_recorded") else {
        return;
    };
    let dir = temp_dir("video-gst");
    let rrd = dir.join("video.rrd");
    let port = free_port();
    let n = 150;
    let mut pilot = pilot_with_video(port, 8.0, &rrd);
    // The console listens before the sender starts.
    std::thread::sleep(Duration::from_millis(1500));
    let mut sender = gst_sender(gst, n, 640, 360, port);
    sender
        .wait_timeout(Duration::from_secs(20))
        .expect("gst-launch ended");
    let r = report(&mut pilot);
    let cam = &r["cameras"][0];
    assert_eq!(cam["name"], "udp".to_owned() + &port.to_string());
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), &format!("/camera/udp{port}")],
    );
    let samples = got["samples"].as_u64().unwrap();
    // N ± 2 %: on loopback nothing is lost, so all N.
    assert!(
        samples.abs_diff(u64::from(n)) <= u64::from(n) / 50,
        "{got} {cam}"
    );
    assert_eq!(cam["frames"].as_u64(), Some(samples), "{cam}");
    // H.264 ('avc1'), every sample decodes (FFmpeg's decoder via PyAV) at the size sent.
    assert_eq!(got["codec"].as_u64(), Some(0x6176_6331), "{got}");
    assert_eq!(got["decoded"].as_u64(), Some(samples), "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(640), Some(360))
    );
    // 30 fps on the sender's clock: N frames span (N − 1)/30 s of camera_time.
    let ct = got["camera_time"].as_array().unwrap();
    let span = ct[1].as_f64().unwrap() - ct[0].as_f64().unwrap();
    assert!(
        (span - f64::from(n - 1) / 30.0).abs() < 0.01,
        "camera_time span {span}"
    );
    // And the arrivals on sim_time span about as long (live at 30 fps).
    let st = got["sim_time"].as_array().unwrap();
    let arrivals = st[1].as_f64().unwrap() - st[0].as_f64().unwrap();
    assert!(
        (arrivals - span).abs() < 0.5,
        "sim_time span {arrivals}, camera {span}"
    );
    assert_eq!(cam["counts"]["lost_packets"], 0);
    // tether review: the camera's figures, and the clip as an MP4 ffprobe reads.
    let mp4 = dir.join("clip.mp4");
    let review = common::ok_json(&common::tether(&[
        "review",
        "--json",
        rrd.to_str().unwrap(),
        "--export-video",
        mp4.to_str().unwrap(),
    ]));
    let rc = &review["cameras"][0];
    assert_eq!(rc["frames"].as_u64(), Some(samples), "{rc}");
    assert!((rc["fps"].as_f64().unwrap() - 30.0).abs() < 3.0, "{rc}");
    // x264's key-int-max=30: a keyframe a second at most.
    assert!(rc["keyframe_interval_s"].as_f64().unwrap() <= 1.05, "{rc}");
    assert!(rc["kbit_s"].as_f64().unwrap() > 10.0, "{rc}");
    assert_eq!(rc["gaps"].as_array().unwrap().len(), 0, "{rc}");
    let seg_video: u64 = review["segments"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["video"].as_array().cloned().unwrap_or_default())
        .map(|v| v["frames"].as_u64().unwrap())
        .sum();
    assert_eq!(seg_video, samples, "the segments cover every picture once");
    let exported = &review["export_video"]["summary"];
    let probe = ffprobe(&mp4);
    assert_eq!(
        probe["nb_read_frames"]
            .as_str()
            .map(|n| n.parse::<u64>().unwrap()),
        exported["frames"].as_u64(),
        "{probe} {exported}"
    );
    assert_eq!(exported["frames"].as_u64(), Some(samples), "{exported}");
    assert_eq!(
        (probe["width"].as_u64(), probe["height"].as_u64()),
        (Some(640), Some(360))
    );
    let d: f64 = probe["duration"].as_str().unwrap().parse().unwrap();
    assert!(
        (d - exported["duration_s"].as_f64().unwrap()).abs() < 0.05,
        "{probe} {exported}"
    );
    assert!(
        (d - f64::from(n) / 30.0).abs() < 0.5,
        "{d} s for {n} frames at 30 fps"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// ffprobe's view of a video file's first stream (frames counted by decoding).
fn ffprobe(file: &Path) -> serde_json::Value {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=nb_read_frames,width,height,duration,codec_name",
        ])
        .args(["-of", "json"])
        .arg(file)
        .output()
        .expect("ffprobe (Debian's ffmpeg; the setup step installs it)");
    assert!(
        out.status.success(),
        "ffprobe: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["streams"][0].clone()
}

#[test]
fn every_50th_packet_lost_is_counted_and_what_is_recorded_still_decodes() {
    let _serial = serial();
    let Some(gst) = gstreamer("every_50th_packet_lost") else {
        return;
    };
    let dir = temp_dir("video-loss");
    let rrd = dir.join("loss.rrd");
    let (relay_port, port) = (free_port(), free_port());
    let n = 150;
    let mut pilot = pilot_with_video(port, 9.0, &rrd);
    let mut relay = Proc::spawn(
        Command::new(python())
            .arg(peer_script("video_peer.py"))
            .args([
                "relay",
                &relay_port.to_string(),
                &port.to_string(),
                "50",
                "8",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
        "video_peer.py relay",
    );
    std::thread::sleep(Duration::from_millis(1500));
    // 1280×720 so a keyframe is many packets and losses land inside pictures.
    let mut sender = gst_sender(gst, n, 1280, 720, relay_port);
    sender
        .wait_timeout(Duration::from_secs(20))
        .expect("gst-launch ended");
    relay
        .wait_timeout(Duration::from_secs(20))
        .expect("relay ended");
    let mut out = String::new();
    use std::io::Read;
    relay
        .child()
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let relayed: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    let dropped = relayed["dropped"].as_u64().unwrap();
    assert!(dropped > 5, "{relayed}");
    let r = report(&mut pilot);
    let cam = &r["cameras"][0]["counts"];
    // Loopback does not reorder or lose: the relay's drops are the losses, one for one.
    assert_eq!(cam["lost_packets"].as_u64(), Some(dropped), "{cam}");
    assert!(cam["broken_frames"].as_u64().unwrap() >= 1, "{cam}");
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), &format!("/camera/udp{port}")],
    );
    let samples = got["samples"].as_u64().unwrap();
    assert!(samples < u64::from(n) && samples > 30, "{got}");
    // Nothing broken reached the recording: FFmpeg decodes every sample (the stream is
    // whole again from the keyframe after each loss).
    assert_eq!(got["decoded"].as_u64(), Some(samples), "{got}");
    assert_eq!(
        samples + cam["broken_frames"].as_u64().unwrap(),
        u64::from(n),
        "{got} {cam}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_blueos_camera_on_zenoh_is_recorded_and_decodes() {
    let _serial = serial();
    let dir = temp_dir("video-zenoh");
    let rrd = dir.join("zenoh.rrd");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let n: u32 = 60;
    // The peer listens; tether connects to it.
    let mut peer = Proc::spawn(
        Command::new(python())
            .arg(peer_script("video_peer.py"))
            .args([
                "publish",
                &format!("listen:{endpoint}"),
                "video/camera0/stream",
                &n.to_string(),
                "320",
                "240",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        "video_peer.py publish",
    );
    let mut pilot = pilot_with(
        "zenoh:video/camera0/stream",
        6.0,
        &rrd,
        &["--zenoh-connect", &endpoint],
    );
    let r = report(&mut pilot);
    peer.wait_timeout(Duration::from_secs(20))
        .expect("publisher ended");
    let cam = &r["cameras"][0];
    assert_eq!(cam["name"], "camera0");
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), "/camera/camera0"],
    );
    let samples = got["samples"].as_u64().unwrap();
    // The publisher waits 1 s for the subscription; the console may join a little later: it
    // records from the first keyframe it sees (every 15 frames) on.
    assert!(
        samples >= u64::from(n) - 16 && samples <= u64::from(n),
        "{got} {cam}"
    );
    assert_eq!(got["decoded"].as_u64(), Some(samples), "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(320), Some(240))
    );
    // BlueOS stamps with Unix time: camera_time is today.
    let ct = got["camera_time"].as_array().unwrap()[0].as_f64().unwrap();
    assert!(ct > 1.7e9, "{ct}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `tether sim --mavlink … --camera udp:127.0.0.1:PORT --camera-size 640x360 --eta0 0,0,Z,0,0,0`
/// received by FFmpeg (PyAV, from an SDP) for `seconds`.
fn sim_camera_seen_by_ffmpeg(z_m: f64, seconds: f64) -> serde_json::Value {
    let (mav, port) = (free_port(), free_port());
    let mut rx = Proc::spawn(
        Command::new(python())
            .arg(peer_script("video_peer.py"))
            .args(["rtp", &port.to_string(), &seconds.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        "video_peer.py rtp",
    );
    let mut sim = Proc::spawn(
        tether_cmd()
            .args(["sim", "--mavlink", &format!("udpin:127.0.0.1:{mav}")])
            .args([
                "--camera",
                &format!("udp:127.0.0.1:{port}"),
                "--camera-size",
                "640x360",
            ])
            .args(["--eta0", &format!("0,0,{z_m},0,0,0")])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
        "tether sim --camera",
    );
    let status = rx
        .wait_timeout(Duration::from_secs_f64(seconds + 30.0))
        .expect("the receiver ended");
    sim.stop();
    let mut out = String::new();
    use std::io::Read;
    rx.child()
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    assert!(status.success(), "video_peer.py rtp: {status:?} {out}");
    serde_json::from_str(out.lines().last().unwrap()).unwrap()
}

#[test]
fn the_simulated_camera_sends_30_fps_ffmpeg_decodes_and_the_picture_follows_the_pose() {
    let _serial = serial();
    // 1 m above the seabed (30 m): 10 s of pictures counted by FFmpeg's decoder.
    let near = sim_camera_seen_by_ffmpeg(29.0, 10.0);
    let frames = near["frames"].as_f64().unwrap();
    assert!((frames - 300.0).abs() <= 6.0, "{near}");
    assert_eq!(
        (near["width"].as_u64(), near["height"].as_u64()),
        (Some(640), Some(360))
    );
    // 25 m above it the lower half is the water's veil near the surface, not the lit sand.
    let far = sim_camera_seen_by_ffmpeg(5.0, 2.0);
    let (ln, lf) = (
        near["lower_luma"].as_f64().unwrap(),
        far["lower_luma"].as_f64().unwrap(),
    );
    assert!(
        (ln - lf).abs() > 15.0,
        "lower-half luma near {ln:.1}, far {lf:.1}"
    );
}

#[test]
fn an_rtsp_camera_is_recorded_and_decodes() {
    let _serial = serial();
    let has_gi = Command::new("/usr/bin/python3")
        .args(["-c", "import gi; gi.require_version('GstRtspServer', '1.0'); from gi.repository import GstRtspServer"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !has_gi || gstreamer("an_rtsp_camera").is_none() {
        common::skip_unless_ci(
            "an_rtsp_camera: GStreamer's RTSP server for Python (python3-gi, gir1.2-gst-rtsp-server-1.0)",
        );
        return;
    }
    let dir = temp_dir("video-rtsp");
    let rrd = dir.join("rtsp.rrd");
    let port = free_port();
    let n: u32 = 90;
    let mut server = Proc::spawn(
        Command::new("/usr/bin/python3")
            .arg(peer_script("rtsp_server.py"))
            .args([&port.to_string(), &n.to_string(), "640", "360"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
        "rtsp_server.py",
    );
    {
        use std::io::BufRead;
        let mut line = String::new();
        std::io::BufReader::new(server.child().stdout.as_mut().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert_eq!(line.trim(), "ready");
    }
    let mut pilot = pilot_with(&format!("rtsp://127.0.0.1:{port}/video_1"), 6.0, &rrd, &[]);
    let r = report(&mut pilot);
    server.stop();
    let cam = &r["cameras"][0];
    assert_eq!(cam["name"], "video_1");
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), "/camera/video_1"],
    );
    let samples = got["samples"].as_u64().unwrap();
    // All N of the stream the server plays to this client (3 s of 30 fps), whole.
    assert!(
        samples.abs_diff(u64::from(n)) <= u64::from(n) / 50,
        "{got} {cam}"
    );
    assert_eq!(got["decoded"].as_u64(), Some(samples), "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(640), Some(360))
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mission_records_the_simulated_camera_stepped_with_the_plant() {
    let _serial = serial();
    let dir = temp_dir("video-mission");
    let rrd = dir.join("mission.rrd");
    let mission =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/failsafe-commands-stop.toml");
    let out = tether_cmd()
        .arg("run")
        .arg(&mission)
        .args(["--camera", "--camera-size", "320x180", "--camera-fps", "10"])
        .arg("--rrd")
        .arg(&rrd)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cam = &report["cameras"][0];
    assert_eq!(cam["name"], "front", "{report}");
    // 15 s of simulated time at 10 fps: a picture at 0 s and every 0.1 s after.
    let frames = cam["frames"].as_u64().unwrap();
    assert!((150..=151).contains(&frames), "{cam}");
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), "/camera/front"],
    );
    assert_eq!(got["samples"].as_u64(), Some(frames), "{got}");
    assert_eq!(got["decoded"].as_u64(), Some(frames), "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(320), Some(180))
    );
    // On the run's sim_time, from its start to its end; a keyframe a second.
    let span = got["sim_time"].as_array().unwrap();
    assert!(span[0].as_f64().unwrap() < 0.05, "{got}");
    assert!((span[1].as_f64().unwrap() - 15.0).abs() < 0.11, "{got}");
    let keys = got["keyframes"].as_u64().unwrap();
    assert!((15..=16).contains(&keys), "{got}");
    // Without a recording there is nowhere to put the pictures: refused, by name.
    let bare = tether_cmd()
        .arg("run")
        .arg(&mission)
        .arg("--camera")
        .output()
        .unwrap();
    assert_eq!(bare.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bare.stderr).contains("--camera records into the run's recording"),
        "{}",
        String::from_utf8_lossy(&bare.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_realtime_mission_records_a_received_stream_beside_its_run() {
    let _serial = serial();
    let Some(gst) = gstreamer("a_realtime_mission_records_a_received_stream") else {
        return;
    };
    let dir = temp_dir("video-mission-udp");
    let rrd = dir.join("mission.rrd");
    let port = free_port();
    let mission =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/failsafe-commands-stop.toml");
    let mut run = Proc::spawn(
        tether_cmd()
            .arg("run")
            .arg(&mission)
            .args(["--realtime", "--video", &format!("udp:{port}"), "--rrd"])
            .arg(&rrd)
            .arg("--json")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        "tether run --realtime --video",
    );
    // The mission listens before the sender starts; 90 pictures (3 s) well inside its 15 s.
    std::thread::sleep(Duration::from_millis(1500));
    let n = 90;
    let mut sender = gst_sender(gst, n, 320, 240, port);
    sender
        .wait_timeout(Duration::from_secs(30))
        .expect("gst-launch ended");
    let status = run
        .wait_timeout(Duration::from_secs(60))
        .expect("the mission ended");
    let mut out = String::new();
    use std::io::Read;
    run.child()
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    assert!(status.success(), "tether run: {status:?} {out}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    let cam = &report["cameras"][0];
    assert_eq!(cam["name"], format!("udp{port}"), "{report}");
    let frames = cam["frames"].as_u64().unwrap();
    // On loopback nothing is lost: every picture sent, recorded.
    assert!(frames.abs_diff(u64::from(n)) <= u64::from(n) / 50, "{cam}");
    let got = run_peer(
        "video_peer.py",
        &["rrd", rrd.to_str().unwrap(), &format!("/camera/udp{port}")],
    );
    assert_eq!(got["samples"].as_u64(), Some(frames), "{got}");
    assert_eq!(got["decoded"].as_u64(), Some(frames), "{got}");
    assert_eq!(
        (got["width"].as_u64(), got["height"].as_u64()),
        (Some(320), Some(240))
    );
    std::fs::remove_dir_all(&dir).ok();
}
