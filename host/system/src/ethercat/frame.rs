//! EtherCAT frames on the wire (Fast Reactive Grasping section III-A: "a 100 Mbit real-time EtherCAT
//! connected to the processor allows communication with the robot's main control PC at a
//! control frequency of 1000 Hz"; IEC 61158-4-12 framing).
//!
//! A frame is an Ethernet II frame with EtherType 0x88A4, a 2-byte EtherCAT header (11-bit
//! length of the datagrams, 1 reserved bit, 4-bit type = 1 for datagrams), then datagrams:
//! a 10-byte header (command, index, 32-bit logical address, 11-bit length with the
//! "more datagrams follow" bit, IRQ), the data and a 16-bit working counter. Frames shorter
//! than the Ethernet minimum are padded to 60 bytes; the 4-byte FCS (CRC-32, IEEE 802.3)
//! follows. On the wire each frame also costs the 8-byte preamble with start delimiter and the
//! 12-byte inter-frame gap.
//!
//! [`decode`] never panics on any input: every length, type and checksum is checked and a
//! refusal names what is wrong ([`FrameError`]).

use thiserror::Error;

/// EtherType of EtherCAT.
pub const ETHERTYPE: u16 = 0x88A4;
/// Ethernet II header: destination, source, EtherType.
pub const ETH_HEADER: usize = 14;
/// EtherCAT header.
pub const ECAT_HEADER: usize = 2;
/// Datagram header.
pub const DATAGRAM_HEADER: usize = 10;
/// Working counter after each datagram's data.
pub const WKC_BYTES: usize = 2;
/// Frame check sequence.
pub const FCS_BYTES: usize = 4;
/// Smallest Ethernet frame without the FCS (padding up to it).
pub const MIN_FRAME: usize = 60;
/// Largest Ethernet payload.
pub const MTU: usize = 1500;
/// Preamble + start-of-frame delimiter, and the inter-frame gap, in bytes.
pub const PREAMBLE: usize = 8;
pub const IFG: usize = 12;

/// The master's MAC (locally administered) and the broadcast destination EtherCAT uses.
pub const MASTER_MAC: [u8; 6] = [0x02, 0x00, 0x00, 0x00, 0x00, 0x01];
pub const BROADCAST: [u8; 6] = [0xff; 6];

/// Datagram commands used here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Command {
    /// Logical memory read (inputs: hand -> PC).
    Lrd,
    /// Logical memory write (outputs: PC -> hand).
    Lwr,
}

impl Command {
    pub fn code(self) -> u8 {
        match self {
            Command::Lrd => 10,
            Command::Lwr => 11,
        }
    }

    fn from_code(c: u8) -> Option<Self> {
        match c {
            10 => Some(Command::Lrd),
            11 => Some(Command::Lwr),
            _ => None,
        }
    }
}

/// One datagram.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Datagram {
    pub command: Command,
    /// The master's index (sequence) of this datagram.
    pub index: u8,
    /// Logical address.
    pub address: u32,
    pub data: Vec<u8>,
    pub wkc: u16,
}

/// Why received bytes are not a valid EtherCAT frame.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum FrameError {
    #[error("frame is {len} bytes, shorter than the {min}-byte minimum")]
    Short { len: usize, min: usize },
    #[error("frame is {len} bytes, longer than the {max}-byte maximum")]
    Long { len: usize, max: usize },
    #[error("FCS is {stored:#010x} but the frame gives {computed:#010x}")]
    Fcs { stored: u32, computed: u32 },
    #[error("EtherType is {found:#06x}, not EtherCAT ({ETHERTYPE:#06x})")]
    EtherType { found: u16 },
    #[error("EtherCAT header type is {found}, expected 1 (datagrams)")]
    HeaderType { found: u8 },
    #[error("EtherCAT header length {header} does not fit the {available} bytes of the frame")]
    HeaderLength { header: usize, available: usize },
    #[error("datagram {index}: {detail}")]
    Datagram { index: usize, detail: String },
}

/// Build the bytes of a frame (FCS included, without preamble and gap).
pub fn encode(datagrams: &[Datagram]) -> Vec<u8> {
    let body: usize = datagrams
        .iter()
        .map(|d| DATAGRAM_HEADER + d.data.len() + WKC_BYTES)
        .sum();
    assert!(body < 1 << 11, "datagrams fit the 11-bit EtherCAT length");
    let mut f = Vec::with_capacity(ETH_HEADER + ECAT_HEADER + body + FCS_BYTES + MIN_FRAME);
    f.extend_from_slice(&BROADCAST);
    f.extend_from_slice(&MASTER_MAC);
    f.extend_from_slice(&ETHERTYPE.to_be_bytes());
    f.extend_from_slice(&((body as u16) | (1 << 12)).to_le_bytes());
    for (i, d) in datagrams.iter().enumerate() {
        assert!(d.data.len() < 1 << 11);
        f.push(d.command.code());
        f.push(d.index);
        f.extend_from_slice(&d.address.to_le_bytes());
        let more = if i + 1 < datagrams.len() { 1 << 15 } else { 0 };
        f.extend_from_slice(&((d.data.len() as u16) | more).to_le_bytes());
        f.extend_from_slice(&0u16.to_le_bytes());
        f.extend_from_slice(&d.data);
        f.extend_from_slice(&d.wkc.to_le_bytes());
    }
    if f.len() < MIN_FRAME {
        f.resize(MIN_FRAME, 0);
    }
    let fcs = crc32fast::hash(&f);
    f.extend_from_slice(&fcs.to_le_bytes());
    f
}

/// Recompute the FCS after the frame was modified in flight (what a slave controller does).
pub fn refresh_fcs(frame: &mut [u8]) {
    let n = frame.len() - FCS_BYTES;
    let fcs = crc32fast::hash(&frame[..n]);
    frame[n..].copy_from_slice(&fcs.to_le_bytes());
}

/// Byte range of datagram `k`'s data and the offset of its working counter in `frame`.
pub fn datagram_span(frame: &[u8], k: usize) -> Option<(std::ops::Range<usize>, usize)> {
    let mut at = ETH_HEADER + ECAT_HEADER;
    for i in 0..=k {
        let len_flags = u16::from_le_bytes([*frame.get(at + 6)?, *frame.get(at + 7)?]);
        let len = (len_flags & 0x7ff) as usize;
        let data = at + DATAGRAM_HEADER..at + DATAGRAM_HEADER + len;
        if i == k {
            let wkc = data.end;
            frame.get(wkc + 1)?;
            return Some((data, wkc));
        }
        at = data.end + WKC_BYTES;
    }
    None
}

/// Check and parse a received frame.
pub fn decode(frame: &[u8]) -> Result<Vec<Datagram>, FrameError> {
    let min = MIN_FRAME + FCS_BYTES;
    if frame.len() < min {
        return Err(FrameError::Short {
            len: frame.len(),
            min,
        });
    }
    let max = ETH_HEADER + MTU + FCS_BYTES;
    if frame.len() > max {
        return Err(FrameError::Long {
            len: frame.len(),
            max,
        });
    }
    let n = frame.len() - FCS_BYTES;
    let stored = u32::from_le_bytes([frame[n], frame[n + 1], frame[n + 2], frame[n + 3]]);
    let computed = crc32fast::hash(&frame[..n]);
    if stored != computed {
        return Err(FrameError::Fcs { stored, computed });
    }
    let ethertype = u16::from_be_bytes([frame[12], frame[13]]);
    if ethertype != ETHERTYPE {
        return Err(FrameError::EtherType { found: ethertype });
    }
    let h = u16::from_le_bytes([frame[14], frame[15]]);
    let ty = (h >> 12) as u8;
    if ty != 1 {
        return Err(FrameError::HeaderType { found: ty });
    }
    let body = (h & 0x7ff) as usize;
    let start = ETH_HEADER + ECAT_HEADER;
    if start + body > n {
        return Err(FrameError::HeaderLength {
            header: body,
            available: n - start,
        });
    }
    let mut out = Vec::new();
    let mut at = start;
    let end = start + body;
    loop {
        let index = out.len();
        let bad = |detail: String| FrameError::Datagram { index, detail };
        if at + DATAGRAM_HEADER > end {
            return Err(bad(format!(
                "header needs bytes {at}..{} but the datagrams end at {end}",
                at + DATAGRAM_HEADER
            )));
        }
        let command = Command::from_code(frame[at])
            .ok_or_else(|| bad(format!("unknown command {}", frame[at])))?;
        let idx = frame[at + 1];
        let address =
            u32::from_le_bytes([frame[at + 2], frame[at + 3], frame[at + 4], frame[at + 5]]);
        let len_flags = u16::from_le_bytes([frame[at + 6], frame[at + 7]]);
        let len = (len_flags & 0x7ff) as usize;
        let more = len_flags & (1 << 15) != 0;
        let data = at + DATAGRAM_HEADER;
        if data + len + WKC_BYTES > end {
            return Err(bad(format!(
                "length {len} runs past the end of the datagrams ({} bytes left)",
                end.saturating_sub(data)
            )));
        }
        let wkc = u16::from_le_bytes([frame[data + len], frame[data + len + 1]]);
        out.push(Datagram {
            command,
            index: idx,
            address,
            data: frame[data..data + len].to_vec(),
            wkc,
        });
        at = data + len + WKC_BYTES;
        if !more {
            break;
        }
    }
    if at != end {
        return Err(FrameError::HeaderLength {
            header: body,
            available: at - start,
        });
    }
    Ok(out)
}

/// Bytes a frame of `len` bytes (FCS included) occupies on the wire.
pub fn wire_bytes(len: usize) -> usize {
    PREAMBLE + len + IFG
}

/// Wire time of a frame of `len` bytes at `mbit_s`, in microseconds.
pub fn wire_us(len: usize, mbit_s: f64) -> f64 {
    wire_bytes(len) as f64 * 8.0 / mbit_s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<Datagram> {
        vec![
            Datagram {
                command: Command::Lrd,
                index: 7,
                address: 0x1000,
                data: (0..70).collect(),
                wkc: 1,
            },
            Datagram {
                command: Command::Lwr,
                index: 8,
                address: 0x2000,
                data: vec![1, 2, 3, 4],
                wkc: 1,
            },
        ]
    }

    #[test]
    fn layout_round_trip_and_fcs() {
        let f = encode(&sample());
        assert_eq!(f.len(), 14 + 2 + (10 + 70 + 2) + (10 + 4 + 2) + 4);
        assert_eq!(&f[12..14], &[0x88, 0xA4]);
        assert_eq!(u16::from_le_bytes([f[14], f[15]]), 98 | 0x1000);
        assert_eq!(decode(&f).unwrap(), sample());
        // The FCS is the IEEE CRC-32: the residue of a frame with its FCS is the constant.
        let mut h = crc32fast::Hasher::new();
        h.update(&f);
        assert_eq!(h.finalize(), 0x2144_DF1C);
        let (data, wkc) = datagram_span(&f, 1).unwrap();
        assert_eq!(&f[data], &[1, 2, 3, 4]);
        assert_eq!(wkc, 14 + 2 + 82 + 14);
        // 138 bytes on the wire: 11.04 us at 100 Mbit/s.
        assert!((wire_us(f.len(), 100.0) - 11.04).abs() < 1e-9);
    }

    #[test]
    fn small_frames_are_padded() {
        let f = encode(&sample()[1..]);
        assert_eq!(f.len(), 64);
        assert_eq!(decode(&f).unwrap(), sample()[1..].to_vec());
    }

    #[test]
    fn every_corruption_is_refused_without_panicking() {
        let good = encode(&sample());
        for i in 0..good.len() {
            for bit in [0, 3, 7] {
                let mut f = good.clone();
                f[i] ^= 1 << bit;
                assert!(decode(&f).is_err(), "flip of byte {i} bit {bit} accepted");
            }
        }
        for cut in 0..good.len() {
            let _ = decode(&good[..cut]);
        }
        // Garbage with a valid FCS: every header field is checked.
        let mut state = 1u64;
        for len in [64usize, 100, 200, 1518] {
            for _ in 0..200 {
                let mut f: Vec<u8> = (0..len - 4)
                    .map(|_| {
                        state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                        (state >> 33) as u8
                    })
                    .collect();
                f[12] = 0x88;
                f[13] = 0xA4;
                let fcs = crc32fast::hash(&f);
                f.extend_from_slice(&fcs.to_le_bytes());
                let _ = decode(&f);
            }
        }
        let mut f = good.clone();
        f[12] = 0x08;
        f[13] = 0x00;
        refresh_fcs(&mut f);
        assert_eq!(decode(&f), Err(FrameError::EtherType { found: 0x0800 }));
    }
}
