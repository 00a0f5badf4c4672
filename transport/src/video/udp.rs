//! RTP over UDP: the receive thread of `--video udp:…` and the simulated camera's sender.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tether_video::Codec;
use tether_video::rtp::{CLOCK_HZ, Packetizer, RtpReceiver};

use super::{Outbox, VideoError, VideoSample, VideoSink};

/// The socket's receive buffer asked for: a 1080p keyframe is ~300 datagrams arriving at once.
const RECV_BUFFER: usize = 4 << 20;

fn bind(addr: SocketAddr) -> std::io::Result<UdpSocket> {
    let domain = socket2::Domain::for_address(addr);
    let s = socket2::Socket::new(domain, socket2::Type::DGRAM, Some(socket2::Protocol::UDP))?;
    s.set_reuse_address(true)?;
    // A smaller buffer than asked is what the OS allows (net.core.rmem_max); it still works.
    let _ = s.set_recv_buffer_size(RECV_BUFFER);
    s.bind(&addr.into())?;
    let s: UdpSocket = s.into();
    s.set_read_timeout(Some(Duration::from_millis(50)))?;
    Ok(s)
}

/// Starts `tether-video-udp<PORT>`: datagrams → [`RtpReceiver`] → samples.
pub(super) fn spawn(
    addr: SocketAddr,
    outbox: Outbox,
    stop: Arc<AtomicBool>,
) -> Result<JoinHandle<()>, VideoError> {
    let socket = bind(addr).map_err(|source| VideoError::Socket {
        what: "listening for RTP video on",
        addr,
        source,
    })?;
    std::thread::Builder::new()
        .name(format!("tether-video-udp{}", addr.port()))
        .spawn(move || receive(&socket, &outbox, &stop))
        .map_err(VideoError::Spawn)
}

fn receive(socket: &UdpSocket, outbox: &Outbox, stop: &AtomicBool) {
    let mut rx = RtpReceiver::new(Codec::H264);
    let start = Instant::now();
    let mut buf = vec![0u8; 65_536];
    let mut published = rx.stats();
    while !stop.load(Ordering::Relaxed) {
        let now_ns = start.elapsed().as_nanos() as u64;
        match socket.recv(&mut buf) {
            Ok(n) => rx.push(&buf[..n], now_ns),
            // Timeouts let the stop flag be seen; other errors (ICMP-caused) are transient.
            Err(_) => rx.release(now_ns),
        }
        while let Some(f) = rx.pop() {
            outbox.put(VideoSample {
                codec: Codec::H264,
                keyframe: f.keyframe,
                data: f.data,
                arrival: Instant::now(),
                sender_time_s: f.rtp_timestamp as f64 / f64::from(CLOCK_HZ),
            });
        }
        let s = rx.stats();
        if s != published {
            let c = &outbox.counters;
            c.lost_packets.store(s.lost_packets, Ordering::Relaxed);
            c.broken_frames.store(s.dropped_frames, Ordering::Relaxed);
            c.unreadable
                .store(s.ignored + s.depacketize_errors, Ordering::Relaxed);
            published = s;
        }
    }
}

/// Sends access units as RTP/H.264 to one address (payload type 96, 90 kHz, FU-A).
#[derive(Debug)]
pub struct RtpSink {
    socket: UdpSocket,
    to: SocketAddr,
    packetizer: Packetizer,
}

impl RtpSink {
    /// A sender to `to` from an ephemeral port.
    pub fn connect(to: SocketAddr) -> Result<RtpSink, VideoError> {
        let any: SocketAddr = if to.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(any).map_err(|source| VideoError::Socket {
            what: "sending RTP video to",
            addr: to,
            source,
        })?;
        // SSRC: random enough per process and start (RFC 3550 8.1 asks for a random one).
        let ssrc = std::process::id().rotate_left(16)
            ^ (Instant::now().elapsed().subsec_nanos())
            ^ 0x5eed_cafe;
        Ok(RtpSink {
            socket,
            to,
            packetizer: Packetizer::new(ssrc),
        })
    }
}

impl VideoSink for RtpSink {
    fn send(&mut self, data: &[u8], _keyframe: bool, capture_s: f64) -> Result<(), VideoError> {
        let ts = (capture_s * f64::from(CLOCK_HZ)).round() as i64 as u32;
        for p in self.packetizer.packetize(data, ts) {
            // A receiver that is not there yet (ICMP port unreachable) is not an error of the
            // sender: the next picture goes out the same.
            let _ = self.socket.send_to(&p, self.to);
        }
        Ok(())
    }

    fn describe(&self) -> String {
        format!("udp:{} (RTP/H.264, PT 96)", self.to)
    }
}
