//! Packet captures of a run, for Wireshark and tshark: the libpcap file format with link type
//! Ethernet (`LINKTYPE_ETHERNET`, 1) and nanosecond time stamps on the run's clock.
//!
//! Two kinds of packet go in:
//!
//! - **Ethernet frames** as they are on the wire without the 4-byte frame check sequence (which
//!   a capture never holds): the EtherCAT frames between the robot PC and the hand
//!   (`docs/design.md`, the EtherCAT section), whose EtherType 0x88A4 Wireshark's EtherCAT
//!   dissector decodes down to each datagram's command, length and working counter.
//! - **UDP datagrams** of the teleoperation links (landmarks, `HighCmd`/`HighState`, T2CMD,
//!   the high-speed hand's 80-byte datagram, ...): every payload is wrapped in the Ethernet II,
//!   IPv4 and UDP headers a capture on the loopback interface shows (both MAC addresses zero,
//!   as Linux gives them on `lo`; TTL 64, the IPv4 and UDP checksums computed
//!   by `etherparse`), with the addresses and ports the run used.
//!
//! [`Capture::create`] opens the file and writes the file header at once, so a path that cannot
//! be written fails before a run starts. Each packet is written as it comes (a capture is a
//! stream: a run that is interrupted leaves every packet written so far readable) and
//! [`Capture::finish`] flushes the last ones. See `docs/teleop/core.md`, section 6.6.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::SocketAddrV4;
use std::path::{Path, PathBuf};
use std::time::Duration;

use etherparse::PacketBuilder;
use pcap_file::pcap::{PcapHeader, PcapPacket, PcapWriter};
use pcap_file::{DataLink, Endianness, TsResolution};

/// The largest packet a capture keeps whole (the file header's snapshot length): a UDP
/// datagram of 65,507 bytes inside its three headers.
pub const SNAPLEN: u32 = 65_535;
/// Ethernet II (14) + IPv4 without options (20) + UDP (8) header bytes around a datagram.
pub const UDP_OVERHEAD: usize = 14 + 20 + 8;
/// The largest UDP payload over IPv4.
pub const MAX_UDP_PAYLOAD: usize = 65_507;
/// The TTL of the IPv4 headers (Linux's default).
pub const TTL: u8 = 64;

/// Errors of writing a capture; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum PcapError {
    /// The file could not be created or written.
    #[error("{}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: pcap_file::PcapError,
    },
    #[error("{}: {source}", path.display())]
    Flush {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A packet that no capture of ours may hold.
    #[error("{}: packet {index}: {reason} ({len} bytes)", path.display())]
    Packet {
        path: PathBuf,
        index: u64,
        len: usize,
        reason: &'static str,
    },
}

/// What a finished capture holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CaptureStats {
    pub ethernet_frames: u64,
    pub udp_datagrams: u64,
    pub bytes: u64,
}

/// A capture being written.
pub struct Capture {
    path: PathBuf,
    writer: PcapWriter<BufWriter<File>>,
    stats: CaptureStats,
}

impl Capture {
    /// Create (or truncate) `path` and write the file header.
    pub fn create(path: &Path) -> Result<Capture, PcapError> {
        let path = path.to_path_buf();
        let write = |source| PcapError::Write {
            path: path.clone(),
            source,
        };
        let file = File::create(&path).map_err(|e| write(pcap_file::PcapError::IoError(e)))?;
        let header = PcapHeader {
            version_major: 2,
            version_minor: 4,
            ts_correction: 0,
            ts_accuracy: 0,
            snaplen: SNAPLEN,
            datalink: DataLink::ETHERNET,
            ts_resolution: TsResolution::NanoSecond,
            endianness: Endianness::Little,
        };
        let writer = PcapWriter::with_header(BufWriter::new(file), header).map_err(write)?;
        Ok(Capture {
            path,
            writer,
            stats: CaptureStats::default(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What has been written so far.
    pub fn stats(&self) -> CaptureStats {
        self.stats
    }

    fn index(&self) -> u64 {
        self.stats.ethernet_frames + self.stats.udp_datagrams
    }

    fn refuse(&self, len: usize, reason: &'static str) -> PcapError {
        PcapError::Packet {
            path: self.path.clone(),
            index: self.index(),
            len,
            reason,
        }
    }

    fn packet(&mut self, t: Duration, data: &[u8]) -> Result<(), PcapError> {
        // `data.len()` is at most SNAPLEN here (checked by both callers).
        let len = data.len() as u32;
        self.writer
            .write_packet(&PcapPacket::new(t, len, data))
            .map_err(|source| PcapError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.stats.bytes += u64::from(len);
        Ok(())
    }

    /// An Ethernet II frame at run time `t`, as on the wire without its FCS (destination,
    /// source, EtherType, payload; frames under 60 bytes padded as sent).
    pub fn ethernet(&mut self, t: Duration, frame: &[u8]) -> Result<(), PcapError> {
        if frame.len() < 14 {
            return Err(self.refuse(frame.len(), "shorter than an Ethernet II header"));
        }
        if frame.len() > SNAPLEN as usize {
            return Err(self.refuse(frame.len(), "longer than the snapshot length"));
        }
        self.packet(t, frame)?;
        self.stats.ethernet_frames += 1;
        Ok(())
    }

    /// A UDP datagram sent at run time `t` from `from` to `to`, wrapped in the headers of a
    /// loopback capture.
    pub fn udp(
        &mut self,
        t: Duration,
        from: SocketAddrV4,
        to: SocketAddrV4,
        payload: &[u8],
    ) -> Result<(), PcapError> {
        let packet = udp_packet(from, to, payload).ok_or_else(|| {
            self.refuse(
                payload.len(),
                "longer than the largest UDP payload over IPv4",
            )
        })?;
        self.packet(t, &packet)?;
        self.stats.udp_datagrams += 1;
        Ok(())
    }

    /// Flush every packet to the file and close it.
    pub fn finish(self) -> Result<CaptureStats, PcapError> {
        let Capture {
            path,
            writer,
            stats,
        } = self;
        let mut inner = writer.into_writer();
        inner
            .flush()
            .and_then(|()| inner.get_ref().sync_all())
            .map_err(|source| PcapError::Flush { path, source })?;
        Ok(stats)
    }
}

/// The bytes of `payload` inside Ethernet II (zero MACs, as on `lo`), IPv4 and UDP headers, or
/// `None` when it exceeds [`MAX_UDP_PAYLOAD`].
pub fn udp_packet(from: SocketAddrV4, to: SocketAddrV4, payload: &[u8]) -> Option<Vec<u8>> {
    if payload.len() > MAX_UDP_PAYLOAD {
        return None;
    }
    let builder = PacketBuilder::ethernet2([0; 6], [0; 6])
        .ipv4(from.ip().octets(), to.ip().octets(), TTL)
        .udp(from.port(), to.port());
    let mut out = Vec::with_capacity(builder.size(payload.len()));
    // Writing into a Vec only fails on a length that does not fit the headers, excluded above.
    builder.write(&mut out, payload).ok()?;
    Some(out)
}

#[cfg(test)]
mod tests;
