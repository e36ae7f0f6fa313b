//! UDP datagrams on the loopback interface: the path by which a MediaPipe process on the same
//! machine hands its landmarks to a pipeline (MediaPipe-to-uHand paper, Sec. 3.1: capture,
//! MediaPipe and control run on one PC). Only loopback addresses are accepted, receiving never
//! blocks, and datagrams over the configured size are counted and dropped. Nothing a peer
//! sends can make this code panic. See `docs/teleop/core.md`, section 5.4.

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::clock::Clock;

/// The largest UDP payload over IPv4 (65535 - 8 - 20).
pub const UDP_MAX_PAYLOAD: usize = 65_507;

#[derive(Debug, Error)]
pub enum UdpError {
    #[error("address {addr} is not a loopback address (only 127.0.0.0/8 and ::1 are used)")]
    NotLoopback { addr: SocketAddr },
    #[error("datagram limit {max} is outside 1..={UDP_MAX_PAYLOAD} bytes")]
    BadLimit { max: usize },
    #[error("cannot bind UDP socket to {addr}: {source}")]
    Bind { addr: SocketAddr, source: io::Error },
    #[error("cannot set up UDP socket on {addr}: {source}")]
    Setup { addr: SocketAddr, source: io::Error },
    #[error("datagram of {len} bytes is over the {max}-byte limit")]
    Oversize { len: usize, max: usize },
    #[error("sending to {peer} failed: {source}")]
    Send { peer: SocketAddr, source: io::Error },
    #[error("sending to {peer} sent {sent} of {len} bytes")]
    Partial {
        peer: SocketAddr,
        sent: usize,
        len: usize,
    },
    #[error("receiving on {addr} failed: {source}")]
    Recv { addr: SocketAddr, source: io::Error },
}

/// A validated datagram size limit, in 1..=65507 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DatagramLimit(usize);

impl DatagramLimit {
    pub fn new(max: usize) -> Result<Self, UdpError> {
        if (1..=UDP_MAX_PAYLOAD).contains(&max) {
            Ok(DatagramLimit(max))
        } else {
            Err(UdpError::BadLimit { max })
        }
    }

    pub fn get(self) -> usize {
        self.0
    }
}

fn loopback(addr: SocketAddr) -> Result<SocketAddr, UdpError> {
    if addr.ip().is_loopback() {
        Ok(addr)
    } else {
        Err(UdpError::NotLoopback { addr })
    }
}

/// One datagram as it crossed a loopback socket: who sent it, where to, and its payload. The
/// plain value a run hands to a packet capture (`docs/teleop/core.md`, section 6.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Datagram<'a> {
    pub from: SocketAddr,
    pub to: SocketAddr,
    pub bytes: &'a [u8],
}

/// Where datagrams go: a socket, a fault injector, or a test's buffer.
pub trait DatagramSink {
    fn send_datagram(&mut self, bytes: &[u8]) -> Result<(), UdpError>;
}

/// Counters of a sender.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SendStats {
    pub sent: u64,
    pub bytes: u64,
    pub refused_oversize: u64,
    pub errors: u64,
}

/// Sends datagrams from an ephemeral loopback port to one loopback peer.
#[derive(Debug)]
pub struct UdpSender {
    socket: UdpSocket,
    local: SocketAddr,
    peer: SocketAddr,
    limit: DatagramLimit,
    stats: SendStats,
}

impl UdpSender {
    pub fn new(peer: SocketAddr, limit: DatagramLimit) -> Result<Self, UdpError> {
        let peer = loopback(peer)?;
        let local: SocketAddr = if peer.is_ipv4() {
            ([127, 0, 0, 1], 0).into()
        } else {
            (std::net::Ipv6Addr::LOCALHOST, 0).into()
        };
        let socket = UdpSocket::bind(local).map_err(|source| UdpError::Bind {
            addr: local,
            source,
        })?;
        socket
            .connect(peer)
            .map_err(|source| UdpError::Setup { addr: peer, source })?;
        let local = socket.local_addr().map_err(|source| UdpError::Setup {
            addr: local,
            source,
        })?;
        Ok(UdpSender {
            socket,
            local,
            peer,
            limit,
            stats: SendStats::default(),
        })
    }

    /// The ephemeral port datagrams leave from.
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    pub fn stats(&self) -> SendStats {
        self.stats
    }
}

impl DatagramSink for UdpSender {
    fn send_datagram(&mut self, bytes: &[u8]) -> Result<(), UdpError> {
        if bytes.len() > self.limit.get() {
            self.stats.refused_oversize += 1;
            return Err(UdpError::Oversize {
                len: bytes.len(),
                max: self.limit.get(),
            });
        }
        match self.socket.send(bytes) {
            Ok(n) if n == bytes.len() => {
                self.stats.sent += 1;
                self.stats.bytes += n as u64;
                Ok(())
            }
            Ok(sent) => {
                self.stats.errors += 1;
                Err(UdpError::Partial {
                    peer: self.peer,
                    sent,
                    len: bytes.len(),
                })
            }
            Err(source) => {
                self.stats.errors += 1;
                Err(UdpError::Send {
                    peer: self.peer,
                    source,
                })
            }
        }
    }
}

/// Counters of a receiver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UdpStats {
    /// Datagrams within the limit handed out.
    pub datagrams: u64,
    pub bytes: u64,
    /// Datagrams over the limit dropped.
    pub oversize: u64,
    /// Receive errors (ICMP-reported refusals, interrupted calls) skipped.
    pub errors: u64,
}

/// A non-blocking receiver bound to a loopback address.
#[derive(Debug)]
pub struct UdpReceiver {
    socket: UdpSocket,
    addr: SocketAddr,
    limit: DatagramLimit,
    buf: Vec<u8>,
    stats: UdpStats,
}

impl UdpReceiver {
    /// Binds `addr` (port 0 picks a free port; see [`UdpReceiver::local_addr`]).
    pub fn bind(addr: SocketAddr, limit: DatagramLimit) -> Result<Self, UdpError> {
        let addr = loopback(addr)?;
        let socket = UdpSocket::bind(addr).map_err(|source| UdpError::Bind { addr, source })?;
        socket
            .set_nonblocking(true)
            .map_err(|source| UdpError::Setup { addr, source })?;
        let addr = socket
            .local_addr()
            .map_err(|source| UdpError::Setup { addr, source })?;
        // One byte more than the limit: a datagram that fills it is over the limit.
        Ok(UdpReceiver {
            socket,
            addr,
            limit,
            buf: vec![0; limit.get() + 1],
            stats: UdpStats::default(),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Moves the next datagram within the limit into `out` (replacing its contents) and returns
    /// true, or returns false when none is waiting. Oversize datagrams and transient errors
    /// on the way are counted and skipped.
    pub fn try_recv(&mut self, out: &mut Vec<u8>) -> Result<bool, UdpError> {
        Ok(self.try_recv_from(out)?.is_some())
    }

    /// Like [`UdpReceiver::try_recv`], returning the sender's address of the datagram moved
    /// into `out` (`None`: none is waiting).
    pub fn try_recv_from(&mut self, out: &mut Vec<u8>) -> Result<Option<SocketAddr>, UdpError> {
        loop {
            match self.socket.recv_from(&mut self.buf) {
                Ok((n, _)) if n > self.limit.get() => self.stats.oversize += 1,
                Ok((n, from)) => {
                    self.stats.datagrams += 1;
                    self.stats.bytes += n as u64;
                    out.clear();
                    out.extend_from_slice(&self.buf[..n]);
                    return Ok(Some(from));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::Interrupted
                            | io::ErrorKind::ConnectionRefused
                            | io::ErrorKind::ConnectionReset
                    ) =>
                {
                    self.stats.errors += 1
                }
                Err(source) => {
                    self.stats.errors += 1;
                    return Err(UdpError::Recv {
                        addr: self.addr,
                        source,
                    });
                }
            }
        }
    }

    /// Like [`UdpReceiver::try_recv`], polling every `poll` on `clock` until a datagram comes
    /// or `timeout` has passed on that clock.
    pub fn recv_timeout(
        &mut self,
        clock: &dyn Clock,
        timeout: Duration,
        poll: Duration,
        out: &mut Vec<u8>,
    ) -> Result<bool, UdpError> {
        let deadline = clock.now().saturating_add(timeout);
        loop {
            if self.try_recv(out)? {
                return Ok(true);
            }
            if clock.now() >= deadline {
                return Ok(false);
            }
            clock.sleep(poll);
        }
    }

    pub fn stats(&self) -> UdpStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::MonotonicClock;
    use crate::transport::envelope::{self, EnvelopeReceiver};

    fn any_port() -> SocketAddr {
        ([127, 0, 0, 1], 0).into()
    }

    #[test]
    fn only_loopback_and_sane_limits() {
        let limit = DatagramLimit::new(512).unwrap();
        assert!(matches!(
            UdpReceiver::bind(([0, 0, 0, 0], 0).into(), limit),
            Err(UdpError::NotLoopback { .. })
        ));
        assert!(matches!(
            UdpSender::new(([192, 0, 2, 1], 9).into(), limit),
            Err(UdpError::NotLoopback { .. })
        ));
        assert!(matches!(
            DatagramLimit::new(0),
            Err(UdpError::BadLimit { max: 0 })
        ));
        assert!(matches!(
            DatagramLimit::new(UDP_MAX_PAYLOAD + 1),
            Err(UdpError::BadLimit { .. })
        ));
    }

    #[test]
    fn round_trip_nonblocking_and_oversize_and_garbage_counted() {
        let clock = MonotonicClock::new();
        let limit = DatagramLimit::new(64).unwrap();
        let mut rx = UdpReceiver::bind(any_port(), limit).unwrap();
        let mut out = Vec::new();
        // Nothing waiting: returns at once.
        assert!(!rx.try_recv(&mut out).unwrap());

        // A raw socket that ignores our limit, as a misbehaving peer would.
        let raw = UdpSocket::bind(any_port()).unwrap();
        raw.send_to(&[7u8; 65], rx.local_addr()).unwrap();
        raw.send_to(&[1u8; 4000], rx.local_addr()).unwrap();
        raw.send_to(b"garbage", rx.local_addr()).unwrap();
        let mut tx = UdpSender::new(rx.local_addr(), limit).unwrap();
        let env = envelope::encode(5, clock.now(), b"landmarks", 36).unwrap();
        tx.send_datagram(&env).unwrap();
        assert!(matches!(
            tx.send_datagram(&[0; 65]),
            Err(UdpError::Oversize { len: 65, max: 64 })
        ));

        let mut decoder = EnvelopeReceiver::new(36);
        let mut got = Vec::new();
        let t = Duration::from_millis(500);
        let p = Duration::from_millis(1);
        while got.len() < 2 && rx.recv_timeout(&clock, t, p, &mut out).unwrap() {
            got.push(out.clone());
        }
        assert_eq!(got[0], b"garbage");
        assert!(decoder.receive(&got[0]).is_none());
        assert_eq!(
            decoder.receive(&got[1]).map(|f| (f.seq, f.payload)),
            Some((5, &b"landmarks"[..]))
        );
        assert_eq!(rx.stats().oversize, 2);
        assert_eq!(rx.stats().datagrams, 2);
        assert_eq!(decoder.stats().malformed, 1);
        assert_eq!(
            tx.stats(),
            SendStats {
                sent: 1,
                bytes: env.len() as u64,
                refused_oversize: 1,
                errors: 0
            }
        );
    }

    #[test]
    fn try_recv_from_names_each_sender() {
        let limit = DatagramLimit::new(16).unwrap();
        let mut rx = UdpReceiver::bind(any_port(), limit).unwrap();
        let mut a = UdpSender::new(rx.local_addr(), limit).unwrap();
        let mut b = UdpSender::new(rx.local_addr(), limit).unwrap();
        assert_ne!(a.local_addr(), b.local_addr());
        assert_eq!(a.peer(), rx.local_addr());
        a.send_datagram(b"a").unwrap();
        b.send_datagram(b"bb").unwrap();
        let mut out = Vec::new();
        let mut got = Vec::new();
        let deadline = std::time::Instant::now() + Duration::from_secs(2);
        while got.len() < 2 && std::time::Instant::now() < deadline {
            if let Some(from) = rx.try_recv_from(&mut out).unwrap() {
                got.push((from, out.clone()));
            }
        }
        assert_eq!(
            got,
            vec![
                (a.local_addr(), b"a".to_vec()),
                (b.local_addr(), b"bb".to_vec())
            ]
        );
        assert_eq!(rx.try_recv_from(&mut out).unwrap(), None);
    }

    #[test]
    fn recv_timeout_gives_up_on_the_clock() {
        let clock = crate::clock::SimClock::new(crate::clock::Time::ZERO);
        let mut rx = UdpReceiver::bind(any_port(), DatagramLimit::new(16).unwrap()).unwrap();
        let mut out = Vec::new();
        assert!(
            !rx.recv_timeout(
                &clock,
                Duration::from_secs(3),
                Duration::from_millis(100),
                &mut out
            )
            .unwrap()
        );
        assert_eq!(clock.now(), crate::clock::Time::from_millis(3000));
    }
}
