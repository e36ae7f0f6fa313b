//! The PC <-> uHand serial protocol at 115200 8N1: the frame encoder (integers only, so no NaN
//! can reach the wire), the byte-wise decoder with header resync (the plain reference of the
//! firmware's C parser, and the host's reply decoder), the replies, and the ASCII debug line.
//!
//! The MediaPipe-to-uHand paper (MDPI *Technologies* 2025, Sec. 3) gives only the baud rate;
//! the framing follows the public uHand packet format and is described in
//! `docs/teleop/uhand.md`, section 2 ("Serial protocol").

use thiserror::Error;

use crate::CHANNELS;

/// The two header bytes of every binary frame.
pub const HEADER: [u8; 2] = [0xAA, 0x77];
/// Line rate, baud.
pub const BAUD: u32 = 115_200;
/// Longest data field of a command frame the firmware accepts (`UH_MAX_DATA`).
pub const MAX_COMMAND_DATA: usize = 16;
/// Longest ASCII line after `$`, up to and excluding `\n` (`UH_ASCII_MAX`).
pub const MAX_ASCII_LINE: usize = 48;
/// A silence this long ends a partial frame or line at the firmware (`UH_RX_GAP_US`).
pub const RX_GAP_US: u64 = 5000;
/// Data length of the STATUS reply.
pub const STATUS_LEN: usize = 30;

/// Function codes.
pub mod func {
    /// 6 x u8 degrees.
    pub const SET_ANGLES: u8 = 0x01;
    /// 6 x u16 little-endian microseconds.
    pub const SET_PULSES: u8 = 0x02;
    /// Request: no data; reply: 6 x u8 degrees.
    pub const READ_ANGLE: u8 = 0x11;
    /// Request: no data; reply: version (major, minor, patch).
    pub const PING: u8 = 0x20;
    /// Request: no data; reply: [`super::STATUS_LEN`] bytes.
    pub const STATUS: u8 = 0x21;
}

/// Time one byte (start, 8 data, stop bits) takes on the wire, microseconds.
pub fn byte_time_us() -> f64 {
    10.0e6 / f64::from(BAUD)
}

/// Time `bytes` back-to-back bytes take on the wire, microseconds.
pub fn wire_time_us(bytes: usize) -> f64 {
    bytes as f64 * byte_time_us()
}

/// Errors of the protocol layer.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum ProtocolError {
    #[error("frame data of {len} bytes is longer than the 255 a length byte can say")]
    DataTooLong { len: usize },
    #[error("reply of function 0x{func:02X} has {len} data bytes, expected {expected}")]
    ReplyLength {
        func: u8,
        len: usize,
        expected: usize,
    },
    #[error("function 0x{func:02X} is not a reply")]
    NotAReply { func: u8 },
    #[error("STATUS reply: watchdog state {value} is not 0..=3")]
    WatchdogState { value: u8 },
}

/// `(~(func + len + sum(data))) & 0xFF`.
pub fn checksum(func: u8, data: &[u8]) -> u8 {
    let sum = data
        .iter()
        .fold(func.wrapping_add(data.len() as u8), |s, &b| {
            s.wrapping_add(b)
        });
    !sum
}

/// A whole frame: header, function, length, data, checksum.
pub fn encode_frame(func: u8, data: &[u8]) -> Result<Vec<u8>, ProtocolError> {
    let len =
        u8::try_from(data.len()).map_err(|_| ProtocolError::DataTooLong { len: data.len() })?;
    let mut out = Vec::with_capacity(5 + data.len());
    out.extend_from_slice(&HEADER);
    out.push(func);
    out.push(len);
    out.extend_from_slice(data);
    out.push(checksum(func, data));
    Ok(out)
}

/// A command from the PC. Values are integers: a non-finite angle cannot be expressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// Pulse widths in microseconds (thumb, index, middle, ring, little, wrist).
    SetPulses([u16; CHANNELS]),
    /// Angles in degrees (same order); the firmware maps 0..180 to 500..2500 us.
    SetAngles([u8; CHANNELS]),
    ReadAngle,
    Ping,
    Status,
}

impl Command {
    pub fn func(&self) -> u8 {
        match self {
            Command::SetPulses(_) => func::SET_PULSES,
            Command::SetAngles(_) => func::SET_ANGLES,
            Command::ReadAngle => func::READ_ANGLE,
            Command::Ping => func::PING,
            Command::Status => func::STATUS,
        }
    }

    /// The data field.
    pub fn data(&self) -> Vec<u8> {
        match self {
            Command::SetPulses(p) => p.iter().flat_map(|v| v.to_le_bytes()).collect(),
            Command::SetAngles(a) => a.to_vec(),
            Command::ReadAngle | Command::Ping | Command::Status => Vec::new(),
        }
    }

    /// The frame on the wire (at most 17 bytes).
    pub fn encode(&self) -> Vec<u8> {
        let data = self.data();
        let mut out = Vec::with_capacity(5 + data.len());
        out.extend_from_slice(&HEADER);
        out.push(self.func());
        out.push(data.len() as u8);
        out.extend_from_slice(&data);
        out.push(checksum(self.func(), &data));
        out
    }
}

/// The ASCII debug line `$P,p1,...,p6*HH\r\n` (NMEA-style XOR checksum of the characters
/// between `$` and `*`), which the firmware takes as SET_PULSES.
pub fn encode_ascii(pulses: &[u16; CHANNELS]) -> String {
    let body = format!(
        "P,{}",
        pulses
            .iter()
            .map(u16::to_string)
            .collect::<Vec<_>>()
            .join(",")
    );
    let x = body.bytes().fold(0u8, |x, b| x ^ b);
    format!("${body}*{x:02X}\r\n")
}

/// A frame that passed the length and checksum checks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub func: u8,
    pub data: Vec<u8>,
}

/// Receive counters, wrapping at 2^16 like the firmware's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RxCounters {
    /// Valid frames of a known function (binary and ASCII).
    pub frames: u16,
    /// Candidates whose checksum did not match.
    pub bad_checksum: u16,
    /// Candidates whose length does not fit their function (or exceeds the maximum).
    pub bad_length: u16,
    /// Well-formed frames of an unknown function (dropped).
    pub unknown_func: u16,
    /// Bytes skipped while hunting for the header.
    pub noise: u16,
    /// Malformed, over-long or mis-checksummed ASCII lines.
    pub ascii_errors: u16,
    /// Partial candidates given up after a silence ([`Decoder::flush`]).
    pub truncated: u16,
}

/// Which side's framing rules a [`Decoder`] applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The firmware's: command lengths, at most [`MAX_COMMAND_DATA`] data bytes, ASCII lines.
    Firmware,
    /// The PC's: reply lengths, binary only.
    Host,
}

impl Side {
    fn expected_len(self, f: u8) -> Option<usize> {
        match (self, f) {
            (Side::Firmware, func::SET_ANGLES) => Some(CHANNELS),
            (Side::Firmware, func::SET_PULSES) => Some(2 * CHANNELS),
            (Side::Firmware, func::READ_ANGLE | func::PING | func::STATUS) => Some(0),
            (Side::Host, func::READ_ANGLE) => Some(CHANNELS),
            (Side::Host, func::PING) => Some(3),
            (Side::Host, func::STATUS) => Some(STATUS_LEN),
            _ => None,
        }
    }

    fn max_data(self) -> usize {
        match self {
            Side::Firmware => MAX_COMMAND_DATA,
            Side::Host => STATUS_LEN,
        }
    }
}

/// Byte-wise frame decoder. A candidate with a bad length or checksum costs only its first
/// header byte: the bytes after it are scanned again, so a frame that starts inside a truncated
/// or corrupted one is still found. With [`Side::Firmware`] it is the plain reference of the
/// firmware's C parser (same frames, same counters).
#[derive(Clone, Debug)]
pub struct Decoder {
    side: Side,
    q: Vec<u8>,
    ascii: Option<Vec<u8>>,
    counters: RxCounters,
}

impl Decoder {
    pub fn new(side: Side) -> Self {
        Decoder {
            side,
            q: Vec::new(),
            ascii: None,
            counters: RxCounters::default(),
        }
    }

    pub fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Feeds one byte; returns the frames it completed.
    pub fn push(&mut self, byte: u8) -> Vec<Frame> {
        let mut frames = Vec::new();
        if self.side == Side::Firmware {
            if let Some(line) = self.ascii.as_mut() {
                if byte != HEADER[0] {
                    if byte == b'\n' {
                        let parsed = parse_ascii(line);
                        self.ascii = None;
                        match parsed {
                            Some(pulses) => {
                                self.counters.frames = self.counters.frames.wrapping_add(1);
                                frames.push(Frame {
                                    func: func::SET_PULSES,
                                    data: Command::SetPulses(pulses).data(),
                                });
                            }
                            None => bump(&mut self.counters.ascii_errors),
                        }
                    } else if line.len() >= MAX_ASCII_LINE {
                        self.ascii = None;
                        bump(&mut self.counters.ascii_errors);
                    } else {
                        line.push(byte);
                    }
                    return frames;
                }
                self.ascii = None;
                bump(&mut self.counters.ascii_errors);
            } else if self.q.is_empty() && byte == b'$' {
                self.ascii = Some(Vec::new());
                return frames;
            }
        }
        self.q.push(byte);
        self.scan(&mut frames);
        frames
    }

    /// Gives up what is pending, as the firmware does after [`RX_GAP_US`] of silence: a
    /// partial ASCII line (an ASCII error) and partial frame candidates (each costs its first
    /// header byte and counts as truncated; the bytes after it are scanned again).
    pub fn flush(&mut self) -> Vec<Frame> {
        let mut frames = Vec::new();
        if self.ascii.take().is_some() {
            bump(&mut self.counters.ascii_errors);
        }
        while !self.q.is_empty() {
            bump(&mut self.counters.truncated);
            self.q.remove(0);
            self.scan(&mut frames);
        }
        frames
    }

    /// Feeds every byte of `bytes`.
    pub fn push_all(&mut self, bytes: &[u8]) -> Vec<Frame> {
        bytes.iter().flat_map(|&b| self.push(b)).collect()
    }

    fn scan(&mut self, frames: &mut Vec<Frame>) {
        while let Some(&first) = self.q.first() {
            if first != HEADER[0] {
                bump(&mut self.counters.noise);
                self.q.remove(0);
                continue;
            }
            let Some(&second) = self.q.get(1) else { return };
            if second != HEADER[1] {
                bump(&mut self.counters.noise);
                self.q.remove(0);
                continue;
            }
            if self.q.len() < 4 {
                return;
            }
            let (f, len) = (self.q[2], usize::from(self.q[3]));
            let expected = self.side.expected_len(f);
            if len > self.side.max_data() || expected.is_some_and(|e| e != len) {
                bump(&mut self.counters.bad_length);
                self.q.remove(0);
                continue;
            }
            if self.q.len() < 5 + len {
                return;
            }
            let data = &self.q[4..4 + len];
            if self.q[4 + len] != checksum(f, data) {
                bump(&mut self.counters.bad_checksum);
                self.q.remove(0);
                continue;
            }
            if expected.is_some() {
                bump(&mut self.counters.frames);
                frames.push(Frame {
                    func: f,
                    data: data.to_vec(),
                });
            } else {
                bump(&mut self.counters.unknown_func);
            }
            self.q.drain(..5 + len);
        }
    }
}

fn bump(c: &mut u16) {
    *c = c.wrapping_add(1);
}

/// `P,p1,...,p6*HH` with an optional trailing `\r`.
fn parse_ascii(line: &[u8]) -> Option<[u16; CHANNELS]> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let star = line.iter().position(|&b| b == b'*')?;
    let (body, tail) = (&line[..star], &line[star + 1..]);
    if !body.starts_with(b"P,") || tail.len() != 2 {
        return None;
    }
    let hex = std::str::from_utf8(tail).ok()?;
    if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let want = u8::from_str_radix(hex, 16).ok()?;
    if body.iter().fold(0u8, |x, b| x ^ b) != want {
        return None;
    }
    let fields: Vec<&[u8]> = body[2..].split(|&b| b == b',').collect();
    if fields.len() != CHANNELS {
        return None;
    }
    let mut out = [0u16; CHANNELS];
    for (slot, field) in out.iter_mut().zip(fields) {
        if field.is_empty() || field.len() > 5 || !field.iter().all(u8::is_ascii_digit) {
            return None;
        }
        let v: u32 = std::str::from_utf8(field).ok()?.parse().ok()?;
        *slot = u16::try_from(v).ok()?;
    }
    Some(out)
}

/// Firmware version.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Version {
    pub major: u8,
    pub minor: u8,
    pub patch: u8,
}

/// The firmware's serial watchdog.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchdogState {
    /// No motion command since reset: outputs off.
    Idle,
    /// Valid frames keep arriving.
    Active,
    /// Timed out: holding the last pulses.
    Hold,
    /// Timed out: outputs off.
    Detached,
}

/// The STATUS reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status {
    pub version: Version,
    pub watchdog: WatchdogState,
    /// The watchdog detaches (rather than holds) on timeout.
    pub detach_on_timeout: bool,
    /// The PCA9685 init sequence went through.
    pub pca_ready: bool,
    /// Bit n: the last write to channel n failed after all retries.
    pub faulted: u8,
    pub rx: RxCounters,
    /// Bytes dropped because the receive ring was full.
    pub overflows: u16,
    /// Bytes with UART framing or overrun errors.
    pub line_errors: u16,
    /// Failed TWI transactions (every try counts).
    pub twi_nacks: u16,
    pub watchdog_expiries: u16,
    /// Channel values changed by clamping.
    pub clamped: u16,
}

/// A decoded reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    Angles([u8; CHANNELS]),
    Pong(Version),
    Status(Status),
}

impl Reply {
    pub fn from_frame(frame: &Frame) -> Result<Reply, ProtocolError> {
        let d = &frame.data;
        let expected = Side::Host
            .expected_len(frame.func)
            .ok_or(ProtocolError::NotAReply { func: frame.func })?;
        if d.len() != expected {
            return Err(ProtocolError::ReplyLength {
                func: frame.func,
                len: d.len(),
                expected,
            });
        }
        let u16_at = |i: usize| u16::from_le_bytes([d[i], d[i + 1]]);
        let version = Version {
            major: d[0],
            minor: d[1],
            patch: d[2],
        };
        Ok(match frame.func {
            func::READ_ANGLE => {
                let mut a = [0u8; CHANNELS];
                a.copy_from_slice(d);
                Reply::Angles(a)
            }
            func::PING => Reply::Pong(version),
            _ => Reply::Status(Status {
                version,
                watchdog: match d[3] {
                    0 => WatchdogState::Idle,
                    1 => WatchdogState::Active,
                    2 => WatchdogState::Hold,
                    3 => WatchdogState::Detached,
                    value => return Err(ProtocolError::WatchdogState { value }),
                },
                detach_on_timeout: d[4] & 1 != 0,
                pca_ready: d[4] & 2 != 0,
                faulted: d[5],
                rx: RxCounters {
                    frames: u16_at(6),
                    bad_checksum: u16_at(8),
                    bad_length: u16_at(10),
                    unknown_func: u16_at(12),
                    noise: u16_at(14),
                    ascii_errors: u16_at(16),
                    truncated: u16_at(18),
                },
                overflows: u16_at(20),
                line_errors: u16_at(22),
                twi_nacks: u16_at(24),
                watchdog_expiries: u16_at(26),
                clamped: u16_at(28),
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksum_matches_the_formula_by_hand() {
        // PING: func 0x20, len 0 -> ~0x20 = 0xDF.
        assert_eq!(Command::Ping.encode(), vec![0xAA, 0x77, 0x20, 0x00, 0xDF]);
        // SET_ANGLES 90 x 6: 0x01 + 6 + 6 * 90 = 547 = 0x223 -> 0x23 -> ~ = 0xDC.
        let f = Command::SetAngles([90; 6]).encode();
        assert_eq!(f.len(), 11);
        assert_eq!(f[10], 0xDC);
        assert_eq!(Command::SetPulses([1500; 6]).encode().len(), 17);
    }

    #[test]
    fn ascii_line_by_hand() {
        let line = encode_ascii(&[1500; 6]);
        let body = "P,1500,1500,1500,1500,1500,1500";
        let x = body.bytes().fold(0, |x, b| x ^ b);
        assert_eq!(line, format!("${body}*{x:02X}\r\n"));
        let mut d = Decoder::new(Side::Firmware);
        let frames = d.push_all(line.as_bytes());
        assert_eq!(
            frames,
            vec![Frame {
                func: func::SET_PULSES,
                data: Command::SetPulses([1500; 6]).data()
            }]
        );
        let bad = line.replace("*", "0*");
        assert!(d.push_all(bad.as_bytes()).is_empty());
        assert_eq!(d.counters().ascii_errors, 1);
    }

    #[test]
    fn encode_frame_refuses_long_data() {
        assert_eq!(
            encode_frame(0x40, &[0; 256]),
            Err(ProtocolError::DataTooLong { len: 256 })
        );
        assert_eq!(
            encode_frame(func::PING, &[]).unwrap(),
            Command::Ping.encode()
        );
    }

    #[test]
    fn wire_times_at_115200() {
        assert!((byte_time_us() - 86.805_555).abs() < 1e-3);
        assert!((wire_time_us(17) - 1475.69).abs() < 0.01);
    }
}
