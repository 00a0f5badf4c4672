//! `tether bench video`: the simulated camera's cost and its pictures' latency. Render and
//! encode time per picture at 720p and 1080p (p50/p99), the process's CPU per camera while it
//! does that at its frame rate, and glass-to-glass latency — from the end of rendering to the
//! picture's arrival at a console's receiver on this machine — over RTP/UDP and over Zenoh
//! (`foxglove.CompressedVideo`) on loopback. And the two H.264 encoders side by side on the
//! same 720p pictures: openh264 (the camera's) and the pure-Rust rusty_h264 — encode time,
//! bitrate, keyframes and luma PSNR (both streams decoded by openh264's decoder).

use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde_json::json;
use tether_transport::video::{VideoInput, VideoSinkSpec, VideoSource, open_sink};
use tether_transport::{CancelToken, ZenohOptions};
use tether_video::encoder::{EncodedFrame, EncoderSettings, H264Encoder};
use tether_video::pure_rust::{LumaPsnr, PureRustEncoder};
use tether_video::render::{Image, render_into};
use tether_video::scene::{Camera, Scene};

use crate::pilot::live::Percentiles;

/// `tether bench video`.
#[derive(Debug, Args)]
pub struct VideoBench {
    /// Pictures per measurement (1–10000).
    #[arg(long, default_value_t = 150)]
    pub(super) frames: usize,
    /// Print JSON: {"sizes": [{"width", "height", "render_ms", "encode_ms", "cpu_cores"}],
    /// "glass_to_glass": {"udp": {"p50_us", "p99_us", "max_us", "n"}, "zenoh": {..}},
    /// "encoders": [{"name", "encode_ms", "mbit_s", "keyframes", "luma_psnr_db"}]}.
    #[arg(long)]
    json: bool,
}

/// CPU time of this process so far, s.
fn cpu_s() -> f64 {
    let mut u = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    #[allow(unsafe_code)]
    // SAFETY: `u` is a valid, writable rusage; RUSAGE_SELF is a valid `who`.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, u.as_mut_ptr()) } == 0;
    if !ok {
        return 0.0;
    }
    #[allow(unsafe_code)]
    // SAFETY: getrusage succeeded and filled it.
    let u = unsafe { u.assume_init() };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// The pose of picture `k`: gliding north 1.5 m above the seabed, turning slowly.
fn pose(k: usize) -> [f64; 6] {
    let t = k as f64 / 30.0;
    [t * 0.3, 0.2 * (t * 0.5).sin(), 28.5, 0.0, -0.1, 0.05 * t]
}

struct SizeFigures {
    width: u32,
    height: u32,
    render_ms: Percentiles,
    encode_ms: Percentiles,
    cpu_cores: f64,
}

/// Renders and encodes `n` pictures at 30 fps pace.
fn size(width: u32, height: u32, n: usize, cancel: &CancelToken) -> anyhow::Result<SizeFigures> {
    let scene = Scene::site(30.0);
    let mut cam = Camera::bluerov2(width, height, 80.0);
    cam.tilt_rad = -15f64.to_radians();
    cam.lights = 0.5;
    let mut enc = H264Encoder::new(EncoderSettings {
        width,
        height,
        ..EncoderSettings::HD720
    })?;
    let mut img = Image::new(width, height);
    let (mut render, mut encode) = (Vec::new(), Vec::new());
    let (wall0, cpu0) = (Instant::now(), cpu_s());
    let period = Duration::from_secs_f64(1.0 / 30.0);
    for k in 0..n {
        if cancel.is_cancelled() {
            break;
        }
        let t0 = Instant::now();
        render_into(&pose(k), &scene, &cam, &mut img);
        let t1 = Instant::now();
        enc.encode_rgb(&img.rgb)?;
        let t2 = Instant::now();
        render.push((t1 - t0).as_secs_f64() * 1e6);
        encode.push((t2 - t1).as_secs_f64() * 1e6);
        if let Some(rest) = (wall0 + period * (k as u32 + 1)).checked_duration_since(Instant::now())
        {
            std::thread::sleep(rest);
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    Ok(SizeFigures {
        width,
        height,
        render_ms: Percentiles::of(render),
        encode_ms: Percentiles::of(encode),
        cpu_cores: (cpu_s() - cpu0) / wall,
    })
}

/// One encoder's figures on the comparison's pictures.
struct EncoderFigures {
    name: &'static str,
    encode_ms: Percentiles,
    bytes: usize,
    keyframes: usize,
    psnr: LumaPsnr,
}

impl EncoderFigures {
    fn new(name: &'static str, w: u32, h: u32) -> anyhow::Result<EncoderFigures> {
        Ok(EncoderFigures {
            name,
            encode_ms: Percentiles::of(Vec::new()),
            bytes: 0,
            keyframes: 0,
            psnr: LumaPsnr::new(w, h)?,
        })
    }

    /// Bitrate at 30 fps over `n` pictures, Mbit/s.
    fn mbit_s(&self, n: usize) -> f64 {
        self.bytes as f64 * 8.0 * 30.0 / n.max(1) as f64 / 1e6
    }
}

/// openh264 and rusty_h264 on the same `n` 720p pictures at the camera's settings (4 Mbit/s,
/// a keyframe a second), unpaced: each picture is rendered once and coded by both.
fn encoders(n: usize, cancel: &CancelToken) -> anyhow::Result<[EncoderFigures; 2]> {
    let (w, h) = (1280, 720);
    let scene = Scene::site(30.0);
    let mut cam = Camera::bluerov2(w, h, 80.0);
    cam.tilt_rad = -15f64.to_radians();
    cam.lights = 0.5;
    let mut img = Image::new(w, h);
    let mut open = H264Encoder::new(EncoderSettings::HD720)?;
    let mut pure = PureRustEncoder::new(EncoderSettings::HD720)?;
    let mut figs = [
        EncoderFigures::new("openh264", w, h)?,
        EncoderFigures::new("rusty_h264 (pure Rust)", w, h)?,
    ];
    let mut times: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for k in 0..n {
        if cancel.is_cancelled() {
            break;
        }
        render_into(&pose(k), &scene, &cam, &mut img);
        for (i, f) in figs.iter_mut().enumerate() {
            let t0 = Instant::now();
            let out: EncodedFrame = if i == 0 {
                open.encode_rgb(&img.rgb)?
            } else {
                pure.encode_rgb(&img.rgb)?
            };
            times[i].push(t0.elapsed().as_secs_f64() * 1e6);
            f.bytes += out.data.len();
            f.keyframes += usize::from(out.keyframe);
            f.psnr.add(&out.data, &img.rgb)?;
        }
    }
    for (f, t) in figs.iter_mut().zip(times) {
        f.encode_ms = Percentiles::of(t);
    }
    Ok(figs)
}

/// Glass to glass over `sink` → `source` on loopback: each picture's render end to its arrival
/// in the receiver's queue (pictures arrive in order here: matched by count).
fn glass_to_glass(
    (sink, sink_zenoh): (&VideoSinkSpec, &ZenohOptions),
    (source, source_zenoh): (&VideoSource, &ZenohOptions),
    n: usize,
) -> anyhow::Result<Percentiles> {
    let input =
        VideoInput::open(source, source_zenoh).with_context(|| format!("receiving {source}"))?;
    let mut out = open_sink(sink, sink_zenoh).with_context(|| format!("sending {sink}"))?;
    // A Zenoh subscription takes a moment to be matched.
    std::thread::sleep(Duration::from_millis(800));
    let (w, h) = (1280, 720);
    let scene = Scene::site(30.0);
    let cam = Camera::bluerov2(w, h, 80.0);
    let mut enc = H264Encoder::new(EncoderSettings::HD720)?;
    let mut img = Image::new(w, h);
    let start = Instant::now();
    let mut rendered = Vec::with_capacity(n);
    let mut latency = Vec::with_capacity(n);
    for k in 0..n {
        render_into(&pose(k), &scene, &cam, &mut img);
        let glass = Instant::now();
        let f = enc.encode_rgb(&img.rgb)?;
        rendered.push(glass);
        out.send(
            &f.data,
            f.keyframe,
            glass.duration_since(start).as_secs_f64(),
        )?;
        while let Ok(s) = input.samples().try_recv() {
            if let Some(r) = rendered.get(latency.len()) {
                latency.push(s.arrival.duration_since(*r).as_secs_f64() * 1e6);
            }
        }
        std::thread::sleep(Duration::from_millis(33));
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    while latency.len() < n && Instant::now() < deadline {
        if let Ok(s) = input.samples().recv_timeout(Duration::from_millis(100))
            && let Some(r) = rendered.get(latency.len())
        {
            latency.push(s.arrival.duration_since(*r).as_secs_f64() * 1e6);
        }
    }
    drop(out);
    input.shutdown();
    Ok(Percentiles::of(latency))
}

/// Runs `tether bench video`.
pub(super) fn run(b: &VideoBench, cancel: &CancelToken) -> anyhow::Result<()> {
    let sizes = [
        size(1280, 720, b.frames, cancel)?,
        size(1920, 1080, b.frames, cancel)?,
    ];
    let port = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").context("a free UDP port")?;
        s.local_addr().context("a free UDP port")?.port()
    };
    let udp_addr: std::net::SocketAddr = ([127, 0, 0, 1], port).into();
    let none = ZenohOptions::default();
    let udp = glass_to_glass(
        (&VideoSinkSpec::Udp(udp_addr), &none),
        (&VideoSource::Udp(udp_addr), &none),
        b.frames,
    )?;
    // Zenoh: a peer publisher and a peer subscriber in this process, on a listening endpoint.
    let zport = {
        let s = std::net::TcpListener::bind("127.0.0.1:0").context("a free TCP port")?;
        s.local_addr().context("a free TCP port")?.port()
    };
    let endpoint = format!("tcp/127.0.0.1:{zport}");
    let listen = ZenohOptions {
        listen: vec![endpoint.clone()],
        mode: Some("peer".into()),
        ..ZenohOptions::default()
    };
    let connect = ZenohOptions {
        connect: vec![endpoint],
        mode: Some("peer".into()),
        ..ZenohOptions::default()
    };
    let key = "video/bench/stream".to_owned();
    let z = glass_to_glass(
        (&VideoSinkSpec::Zenoh(key.clone()), &connect),
        (&VideoSource::Zenoh(key), &listen),
        b.frames,
    )?;
    let coders = encoders(b.frames, cancel)?;
    let ms = |p: &Percentiles| json!({"p50": p.p50_us / 1e3, "p99": p.p99_us / 1e3, "max": p.max_us / 1e3});
    if b.json {
        let j = json!({
            "frames": b.frames,
            "sizes": sizes.iter().map(|s| json!({
                "width": s.width, "height": s.height,
                "render_ms": ms(&s.render_ms), "encode_ms": ms(&s.encode_ms),
                "cpu_cores": s.cpu_cores,
            })).collect::<Vec<_>>(),
            "glass_to_glass": {"udp": udp, "zenoh": z},
            "encoders": coders.iter().map(|c| json!({
                "name": c.name, "width": 1280, "height": 720,
                "encode_ms": ms(&c.encode_ms), "mbit_s": c.mbit_s(b.frames),
                "keyframes": c.keyframes, "luma_psnr_db": c.psnr.db(),
                "undecoded": c.psnr.undecoded,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    for s in &sizes {
        println!(
            "{}×{}: render p50 {:.1} ms p99 {:.1} ms, encode p50 {:.1} ms p99 {:.1} ms; {:.2} cores at 30 fps",
            s.width,
            s.height,
            s.render_ms.p50_us / 1e3,
            s.render_ms.p99_us / 1e3,
            s.encode_ms.p50_us / 1e3,
            s.encode_ms.p99_us / 1e3,
            s.cpu_cores
        );
    }
    for (name, p) in [("RTP/UDP", &udp), ("Zenoh", &z)] {
        println!(
            "glass to glass over {name} (720p, loopback): p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms ({} pictures)",
            p.p50_us / 1e3,
            p.p99_us / 1e3,
            p.max_us / 1e3,
            p.n
        );
    }
    for c in &coders {
        println!(
            "encoder {} (720p, 4 Mbit/s asked, a keyframe a second): encode p50 {:.1} ms p99 {:.1} ms, {:.2} Mbit/s at 30 fps, {} keyframes, luma PSNR {} ({} undecoded)",
            c.name,
            c.encode_ms.p50_us / 1e3,
            c.encode_ms.p99_us / 1e3,
            c.mbit_s(b.frames),
            c.keyframes,
            c.psnr.db().map_or("–".into(), |d| format!("{d:.1} dB")),
            c.psnr.undecoded
        );
    }
    Ok(())
}
