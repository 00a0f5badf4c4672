//! MAVLink endpoints by rust-mavlink's address forms (`udpin:`, `udpout:`, `udpbcast:`,
//! `tcpin:`, `tcpout:`), owned here rather than by rust-mavlink's connections so that receive
//! waits have timeouts (clean shutdown, a control tick never blocked), several peers can be
//! served and every bad byte is counted by [`super::frame::Parser`].
//!
//! Each endpoint has named reader threads (`tether-mav-rx`, one per TCP client) that push what
//! they read into a bounded channel; the owner waits on it with a timeout.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};

use crate::link::LinkError;

/// A remote end of an endpoint (a UDP address or a TCP client), numbered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PeerId(pub u32);

/// Bytes read from a peer.
#[derive(Debug)]
pub(crate) struct Inbound {
    pub(crate) peer: PeerId,
    pub(crate) bytes: Vec<u8>,
    /// From a byte stream (TCP): frames may span reads.
    pub(crate) stream: bool,
}

pub use crate::address::Address;

const UDP_PEER_TTL: Duration = Duration::from_secs(10);
const MAX_UDP_PEERS: usize = 8;
const MAX_TCP_CLIENTS: usize = 8;
const POLL: Duration = Duration::from_millis(50);

#[derive(Debug)]
enum Out {
    Udp {
        sock: UdpSocket,
        /// Fixed destination (udpout/udpbcast).
        fixed: Option<SocketAddr>,
        /// Who sent to us lately (udpin): id, address, last heard.
        peers: Mutex<Vec<(PeerId, SocketAddr, Instant)>>,
    },
    Tcp {
        clients: Mutex<Vec<(PeerId, TcpStream)>>,
    },
}

/// An open endpoint.
#[derive(Debug)]
pub(crate) struct Endpoint {
    out: Arc<Out>,
    inbound: Receiver<Inbound>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    local: Option<SocketAddr>,
}

fn resolve(a: &str) -> Result<SocketAddr, LinkError> {
    // The resolver's error is replaced by ours, which names the address.
    a.to_socket_addrs()
        .ok()
        .and_then(|mut it| it.next())
        .ok_or(LinkError::Invalid {
            what: "MAVLink address",
            why: format!("{a:?} does not resolve to a socket address"),
        })
}

fn io_err(what: &'static str, addr: &str, e: std::io::Error) -> LinkError {
    LinkError::Mavlink {
        what,
        why: format!("{addr}: {e}"),
    }
}

fn spawn(
    name: &'static str,
    f: impl FnOnce() + Send + 'static,
) -> Result<JoinHandle<()>, LinkError> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|source| LinkError::Spawn {
            thread: name,
            source,
        })
}

/// Receive buffer asked for UDP sockets, bytes.
const UDP_RECV_BUFFER: usize = 4 << 20;

impl Endpoint {
    /// Opens `addr`. Inbound bytes queue up to `queue` reads (newer reads are dropped when the
    /// owner falls behind, counted by the caller as lost).
    pub(crate) fn open(addr: &Address, queue: usize) -> Result<Endpoint, LinkError> {
        let (tx, rx) = bounded::<Inbound>(queue);
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        let (out, local) = match addr {
            Address::UdpIn(a) | Address::UdpOut(a) | Address::UdpBcast(a) => {
                let target = resolve(a)?;
                let (sock, fixed) = match addr {
                    Address::UdpIn(_) => (
                        UdpSocket::bind(target).map_err(|e| io_err("bind", a, e))?,
                        None,
                    ),
                    _ => {
                        let any: SocketAddr = if target.is_ipv4() {
                            ([0, 0, 0, 0], 0).into()
                        } else {
                            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
                        };
                        let s = UdpSocket::bind(any).map_err(|e| io_err("bind", a, e))?;
                        if matches!(addr, Address::UdpBcast(_)) {
                            s.set_broadcast(true)
                                .map_err(|e| io_err("broadcast", a, e))?;
                        }
                        (s, Some(target))
                    }
                };
                sock.set_read_timeout(Some(POLL))
                    .map_err(|e| io_err("timeout", a, e))?;
                // A stalled ground station (a frozen process, a suspended laptop) must find the
                // vehicle's messages of the stall when it wakes — its failsafe's STATUSTEXT
                // above all. The default 208 KiB holds about 2 s of ArduSub's streams (each
                // small datagram costs ~1 KiB of buffer); ask for 4 MiB (the kernel caps it at
                // net.core.rmem_max; less is no error).
                let _ = socket2::SockRef::from(&sock).set_recv_buffer_size(UDP_RECV_BUFFER);
                // The local address is for reporting (port 0 resolved); None if the OS won't say.
                let local = sock.local_addr().ok();
                let out = Arc::new(Out::Udp {
                    sock: sock.try_clone().map_err(|e| io_err("clone", a, e))?,
                    fixed,
                    peers: Mutex::new(Vec::new()),
                });
                let (o, st) = (out.clone(), stop.clone());
                threads.push(spawn("tether-mav-rx", move || {
                    udp_reader(sock, &o, &tx, &st)
                })?);
                (out, local)
            }
            Address::TcpOut(a) => {
                let target = resolve(a)?;
                let s = TcpStream::connect_timeout(&target, Duration::from_secs(3))
                    .map_err(|e| io_err("connect", a, e))?;
                // Nagle off for latency only: a failure leaves it on and the link works.
                let _ = s.set_nodelay(true);
                // For reporting only, as above.
                let local = s.local_addr().ok();
                let out = Arc::new(Out::Tcp {
                    clients: Mutex::new(vec![(
                        PeerId(0),
                        s.try_clone().map_err(|e| io_err("clone", a, e))?,
                    )]),
                });
                let st = stop.clone();
                threads.push(spawn("tether-mav-rx", move || {
                    tcp_reader(s, PeerId(0), &tx, &st)
                })?);
                (out, local)
            }
            Address::TcpIn(a) => {
                let l = TcpListener::bind(resolve(a)?).map_err(|e| io_err("listen", a, e))?;
                l.set_nonblocking(true)
                    .map_err(|e| io_err("listen", a, e))?;
                // For reporting only, as above.
                let local = l.local_addr().ok();
                let out = Arc::new(Out::Tcp {
                    clients: Mutex::new(Vec::new()),
                });
                let (o, st) = (out.clone(), stop.clone());
                threads.push(spawn("tether-mav-accept", move || {
                    tcp_acceptor(l, &o, &tx, &st)
                })?);
                (out, local)
            }
        };
        Ok(Endpoint {
            out,
            inbound: rx,
            stop,
            threads,
            local,
        })
    }

    /// The local address (a port chosen by the OS shows here).
    pub(crate) fn local_addr(&self) -> Option<SocketAddr> {
        self.local
    }

    /// The next read, waiting up to `timeout`.
    pub(crate) fn recv(&self, timeout: Duration) -> Option<Inbound> {
        // Timeout and a closed channel (the readers ended) both mean nothing to read.
        self.inbound.recv_timeout(timeout).ok()
    }

    /// A read already waiting.
    pub(crate) fn try_recv(&self) -> Option<Inbound> {
        // Empty and closed both mean nothing to read.
        self.inbound.try_recv().ok()
    }

    /// Sends `bytes` to every peer (udpin: those heard within 10 s; tcpin: every client).
    /// Returns how many got it.
    pub(crate) fn send_all(&self, bytes: &[u8]) -> usize {
        if bytes.is_empty() {
            return 0;
        }
        match &*self.out {
            Out::Udp { sock, fixed, peers } => {
                if let Some(to) = fixed {
                    return usize::from(sock.send_to(bytes, to).is_ok());
                }
                let now = Instant::now();
                let mut peers = peers.lock().unwrap_or_else(|p| p.into_inner());
                peers.retain(|(_, _, t)| now.duration_since(*t) < UDP_PEER_TTL);
                peers
                    .iter()
                    .filter(|(_, a, _)| sock.send_to(bytes, a).is_ok())
                    .count()
            }
            Out::Tcp { clients } => {
                let mut clients = clients.lock().unwrap_or_else(|p| p.into_inner());
                clients.retain_mut(|(_, s)| s.write_all(bytes).is_ok());
                clients.len()
            }
        }
    }

    /// Sends `bytes` to one peer only (a reply).
    pub(crate) fn send_to(&self, peer: PeerId, bytes: &[u8]) -> bool {
        match &*self.out {
            Out::Udp { sock, fixed, peers } => {
                if let Some(to) = fixed {
                    return sock.send_to(bytes, to).is_ok();
                }
                let peers = peers.lock().unwrap_or_else(|p| p.into_inner());
                peers
                    .iter()
                    .find(|(id, _, _)| *id == peer)
                    .is_some_and(|(_, a, _)| sock.send_to(bytes, a).is_ok())
            }
            Out::Tcp { clients } => {
                let mut clients = clients.lock().unwrap_or_else(|p| p.into_inner());
                clients
                    .iter_mut()
                    .find(|(id, _)| *id == peer)
                    .is_some_and(|(_, s)| s.write_all(bytes).is_ok())
            }
        }
    }
}

impl Drop for Endpoint {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Out::Tcp { clients } = &*self.out {
            let clients = clients.lock().unwrap_or_else(|p| p.into_inner());
            for (_, s) in clients.iter() {
                // Ends the readers' blocking reads; a client already gone has nothing to end.
                let _ = s.shutdown(std::net::Shutdown::Both);
            }
        }
        for t in self.threads.drain(..) {
            report_panic(t);
        }
    }
}

/// Joins a socket thread; a panic (its message already on stderr through the panic hook) is
/// said with the thread's name, not swallowed.
pub(crate) fn report_panic(t: JoinHandle<()>) {
    let name = t
        .thread()
        .name()
        .unwrap_or("a MAVLink socket thread")
        .to_owned();
    if t.join().is_err() {
        eprintln!("{name}: the thread panicked");
    }
}

fn push(tx: &Sender<Inbound>, m: Inbound) {
    // A full queue drops the newest read: the owner is behind, telemetry is a stream.
    if let Err(TrySendError::Full(_)) = tx.try_send(m) {}
}

fn udp_reader(sock: UdpSocket, out: &Out, tx: &Sender<Inbound>, stop: &AtomicBool) {
    let mut buf = vec![0u8; 65_536];
    let mut next_id = 0u32;
    while !stop.load(Ordering::Relaxed) {
        match sock.recv_from(&mut buf) {
            Ok((n, from)) => {
                let peer = match out {
                    Out::Udp {
                        fixed: None, peers, ..
                    } => {
                        let now = Instant::now();
                        let mut peers = peers.lock().unwrap_or_else(|p| p.into_inner());
                        match peers.iter_mut().find(|(_, a, _)| *a == from) {
                            Some(p) => {
                                p.2 = now;
                                p.0
                            }
                            None => {
                                peers.retain(|(_, _, t)| now.duration_since(*t) < UDP_PEER_TTL);
                                if peers.len() >= MAX_UDP_PEERS {
                                    peers.remove(0);
                                }
                                let id = PeerId(next_id);
                                next_id = next_id.wrapping_add(1);
                                peers.push((id, from, now));
                                id
                            }
                        }
                    }
                    _ => PeerId(0),
                };
                push(
                    tx,
                    Inbound {
                        peer,
                        bytes: buf[..n].to_vec(),
                        stream: false,
                    },
                );
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
                // udpout to a port nobody listens on yet: ICMP says so; keep trying.
            }
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

fn tcp_reader(mut s: TcpStream, peer: PeerId, tx: &Sender<Inbound>, stop: &AtomicBool) {
    // Without the timeout the read blocks until the peer sends, and `stop` is not seen until
    // then (or the socket is shut down by `Endpoint::drop`, which ends the read anyway).
    if s.set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let mut buf = vec![0u8; 4096];
    while !stop.load(Ordering::Relaxed) {
        match s.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => push(
                tx,
                Inbound {
                    peer,
                    bytes: buf[..n].to_vec(),
                    stream: true,
                },
            ),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
    }
}

fn tcp_acceptor(l: TcpListener, out: &Out, tx: &Sender<Inbound>, stop: &Arc<AtomicBool>) {
    let Out::Tcp { clients } = out else {
        return;
    };
    let mut readers: Vec<JoinHandle<()>> = Vec::new();
    let mut next_id = 0u32;
    while !stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((s, _)) => {
                if s.set_nonblocking(false).is_err() {
                    // A client socket that cannot block is dropped (closed) at once.
                    continue;
                }
                // Nagle off for latency only: a failure leaves it on and the link works.
                let _ = s.set_nodelay(true);
                let mut c = clients.lock().unwrap_or_else(|p| p.into_inner());
                c.retain(|(_, s)| s.peer_addr().is_ok());
                if c.len() >= MAX_TCP_CLIENTS {
                    // Refused: closing it is all there is to do (it closes on drop anyway).
                    let _ = s.shutdown(std::net::Shutdown::Both);
                    continue;
                }
                let id = PeerId(next_id);
                next_id = next_id.wrapping_add(1);
                let Ok(w) = s.try_clone() else { continue };
                c.push((id, w));
                drop(c);
                let (tx, st) = (tx.clone(), stop.clone());
                if let Ok(h) = std::thread::Builder::new()
                    .name("tether-mav-rx".into())
                    .spawn(move || tcp_reader(s, id, &tx, &st))
                {
                    readers.push(h);
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL / 5),
            Err(_) => std::thread::sleep(POLL),
        }
        readers.retain(|h| !h.is_finished());
    }
    for h in readers {
        report_panic(h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn udp_endpoints_answer_the_last_sender() {
        let vehicle = Endpoint::open(&Address::UdpIn("127.0.0.1:0".into()), 16).unwrap();
        let port = vehicle.local_addr().unwrap().port();
        let gcs = Endpoint::open(&Address::UdpOut(format!("127.0.0.1:{port}")), 16).unwrap();
        // Nobody has spoken to the vehicle: it has nobody to send to.
        assert_eq!(vehicle.send_all(b"x"), 0);
        assert_eq!(gcs.send_all(b"hello"), 1);
        let got = vehicle.recv(Duration::from_secs(2)).unwrap();
        assert_eq!(got.bytes, b"hello");
        assert!(vehicle.send_to(got.peer, b"back"));
        assert_eq!(gcs.recv(Duration::from_secs(2)).unwrap().bytes, b"back");
        assert_eq!(vehicle.send_all(b"all"), 1);
        assert_eq!(gcs.recv(Duration::from_secs(2)).unwrap().bytes, b"all");
    }

    #[test]
    fn tcp_endpoints_carry_bytes_both_ways() {
        let vehicle = Endpoint::open(&Address::TcpIn("127.0.0.1:0".into()), 16).unwrap();
        let port = vehicle.local_addr().unwrap().port();
        let gcs = Endpoint::open(&Address::TcpOut(format!("127.0.0.1:{port}")), 16).unwrap();
        assert_eq!(gcs.send_all(b"ping"), 1);
        let got = vehicle.recv(Duration::from_secs(2)).unwrap();
        assert!(got.stream);
        assert_eq!(got.bytes, b"ping");
        assert_eq!(vehicle.send_all(b"pong"), 1);
        assert_eq!(gcs.recv(Duration::from_secs(2)).unwrap().bytes, b"pong");
    }
}
