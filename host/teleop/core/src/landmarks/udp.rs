//! Landmark frames as UDP datagrams, one frame each, as `tools/mediapipe_bridge.py` sends them
//! (docs/teleop/core.md section 2.4). The receiver is non-blocking (or waits up to a timeout),
//! refuses datagrams over the size limit and counts bad ones by kind.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use crate::landmarks::LandmarkError;
use crate::landmarks::format::{Frame, FrameError, MAX_FRAME_BYTES};
use crate::landmarks::source::{Freshness, LandmarkSource, SourceStats};

/// Most datagrams read in one `poll` (so a flood of bad datagrams cannot hold the caller).
pub const MAX_DATAGRAMS_PER_POLL: usize = 1024;

/// A UDP landmark receiver.
pub struct UdpSource {
    socket: UdpSocket,
    buf: Vec<u8>,
    fresh: Freshness,
    stats: SourceStats,
    last_error: Option<(SocketAddr, FrameError)>,
}

impl UdpSource {
    /// Bind `addr` (e.g. `127.0.0.1:5005`; port 0 picks a free one); `poll` never blocks.
    pub fn bind(addr: SocketAddr) -> Result<UdpSource, LandmarkError> {
        UdpSource::open(addr, None)
    }

    /// Bind `addr`; `poll` waits up to `timeout` for each datagram.
    pub fn bind_with_timeout(
        addr: SocketAddr,
        timeout: Duration,
    ) -> Result<UdpSource, LandmarkError> {
        UdpSource::open(addr, Some(timeout))
    }

    fn open(addr: SocketAddr, timeout: Option<Duration>) -> Result<UdpSource, LandmarkError> {
        let err = |source| LandmarkError::Socket {
            addr: addr.to_string(),
            source,
        };
        let socket = UdpSocket::bind(addr).map_err(err)?;
        match timeout {
            None => socket.set_nonblocking(true).map_err(err)?,
            Some(t) => socket
                .set_read_timeout(Some(t.max(Duration::from_millis(1))))
                .map_err(err)?,
        }
        Ok(UdpSource {
            socket,
            // One byte more than the limit: a datagram that fills it is over the limit.
            buf: vec![0; MAX_FRAME_BYTES + 1],
            fresh: Freshness::default(),
            stats: SourceStats::default(),
            last_error: None,
        })
    }

    /// The bound address (the port chosen when binding port 0).
    pub fn local_addr(&self) -> Result<SocketAddr, LandmarkError> {
        self.socket
            .local_addr()
            .map_err(|source| LandmarkError::Socket {
                addr: "udp".into(),
                source,
            })
    }

    /// The last refused datagram's sender and reason.
    pub fn last_error(&self) -> Option<&(SocketAddr, FrameError)> {
        self.last_error.as_ref()
    }
}

impl LandmarkSource for UdpSource {
    fn poll(&mut self) -> Option<Frame> {
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            let (n, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return None;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => {
                    self.stats.io_errors = self.stats.io_errors.saturating_add(1);
                    return None;
                }
            };
            self.stats.received = self.stats.received.saturating_add(1);
            let parsed = if n > MAX_FRAME_BYTES {
                Err(FrameError::Oversize {
                    len: n,
                    limit: MAX_FRAME_BYTES,
                })
            } else {
                Frame::parse(&self.buf[..n])
            };
            match parsed {
                Ok(f) => {
                    if self.fresh.admit(f.frame(), &mut self.stats) {
                        self.stats.delivered = self.stats.delivered.saturating_add(1);
                        return Some(f);
                    }
                }
                Err(e) => {
                    self.stats.dropped.add(e.kind());
                    self.last_error = Some((from, e));
                }
            }
        }
        None
    }

    fn ended(&self) -> bool {
        false
    }

    fn stats(&self) -> &SourceStats {
        &self.stats
    }
}
