//! The camera PC's datagram to the robot PC, `T2CMD` (arm-and-hand paper, Sec. III: "the
//! wrist motion has been transmitted via UDP to the KUKA controller"; the layout is ours,
//! `docs/teleop/lwr.md` section 7.1), sent once per camera frame (30 Hz) over the core's UDP
//! transport, and the robot PC's newest-wins receiver with its hold-then-stop watchdog.
//!
//! Layout, 36 bytes, little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 0..2 | magic `b"T2"` |
//! | 2 | version, 1 |
//! | 3 | flags, 0 (reserved; others refused) |
//! | 4..8 | sequence number, u32 |
//! | 8..16 | send time, u64 ns on the camera PC's clock |
//! | 16 | phase (0 calib .. 5 release) |
//! | 17 | quadrant (0 none, 1..4) |
//! | 18 | grasp (0 none, 1 pinch, 2 tripod, 3 power) |
//! | 19 | flexion bits (bit 0 thumb .. bit 4 little) |
//! | 20..32 | wrist x, y, z, f32, camera frame, metres |
//! | 32 | wrist valid, 0 or 1 (0: not seen, the wrist bytes are zero) |
//! | 33 | reserved, 0 |
//! | 34..36 | CRC-16/CCITT-FALSE of bytes 0..34 |
//!
//! UDP "guarantees" nothing the paper says it does: the receiver drops old and repeated
//! numbers ([`SeqFilter`]), optionally datagrams older than a bound on the shared clock, holds
//! the last command for the hold time and then stops (no command) until a fresh datagram
//! comes, and after a stop accepts a restarted sender's numbers.

use std::time::Duration;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::envelope::{SeqFilter, Verdict};
use inhand_teleop::transport::fault::FaultyLink;
use inhand_teleop::transport::udp::{DatagramSink, UdpError, UdpSender};
use inhand_teleop::transport::watchdog::{Health, Watchdog, WatchdogConfig, WatchdogError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::code::{CameraCommand, FlexBits, GraspType, Phase, Quadrant};

/// The datagram's length.
pub const T2CMD_LEN: usize = 36;
pub const MAGIC: [u8; 2] = *b"T2";
pub const VERSION: u8 = 1;
/// The largest wrist coordinate accepted (metres): the camera sees up to 3.5 m.
pub const MAX_WRIST_M: f32 = 10.0;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum T2Error {
    #[error("T2CMD of {len} bytes is not {T2CMD_LEN} bytes long")]
    Length { len: usize },
    #[error("T2CMD magic {found:02x?} is not \"T2\"")]
    Magic { found: [u8; 2] },
    #[error("T2CMD version {found} is not {VERSION}")]
    Version { found: u8 },
    #[error("T2CMD byte {field} = {value:#04x} must be 0")]
    Reserved { field: &'static str, value: u8 },
    #[error("T2CMD CRC {found:#06x} does not match the computed {computed:#06x}")]
    Crc { found: u16, computed: u16 },
    #[error("T2CMD field {field} = {value} has no meaning")]
    BadValue { field: &'static str, value: u8 },
    #[error("T2CMD wrist {axis} = {value} is not finite")]
    NonFinite { axis: &'static str, value: f32 },
    #[error("T2CMD wrist {axis} = {value} m is outside +-{MAX_WRIST_M} m")]
    OutOfRange { axis: &'static str, value: f32 },
    #[error("T2CMD wrist is not valid but its bytes are not zero")]
    StrayWrist,
    #[error("T2 link setting: {0}")]
    Watchdog(#[from] WatchdogError),
    #[error("T2 link: {0}")]
    Udp(String),
}

impl From<UdpError> for T2Error {
    fn from(e: UdpError) -> Self {
        T2Error::Udp(e.to_string())
    }
}

/// One datagram: the framing and the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct T2Cmd {
    pub seq: u32,
    /// Nanoseconds on the sender's clock.
    pub t_ns: u64,
    pub command: CameraCommand,
}

/// CRC-16/CCITT-FALSE (polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR), bit
/// by bit.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |mut crc: u16, &b| {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
        crc
    })
}

const AXES: [&str; 3] = ["x", "y", "z"];

fn check_wrist(w: &[f32; 3]) -> Result<(), T2Error> {
    for (axis, &value) in AXES.iter().zip(w) {
        if !value.is_finite() {
            return Err(T2Error::NonFinite { axis, value });
        }
        if value.abs() > MAX_WRIST_M {
            return Err(T2Error::OutOfRange { axis, value });
        }
    }
    Ok(())
}

impl T2Cmd {
    /// The 36 bytes; refuses a wrist that is not finite or out of range, so no NaN is sent.
    pub fn encode(&self) -> Result<[u8; T2CMD_LEN], T2Error> {
        let c = &self.command;
        let mut b = [0u8; T2CMD_LEN];
        b[0..2].copy_from_slice(&MAGIC);
        b[2] = VERSION;
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..16].copy_from_slice(&self.t_ns.to_le_bytes());
        b[16] = c.phase.byte();
        b[17] = c.quadrant.map_or(0, Quadrant::number);
        b[18] = c.grasp.map_or(0, GraspType::byte);
        b[19] = c.flex.byte();
        if let Some(w) = c.wrist_m {
            check_wrist(&w)?;
            for (i, v) in w.iter().enumerate() {
                b[20 + 4 * i..24 + 4 * i].copy_from_slice(&v.to_le_bytes());
            }
            b[32] = 1;
        }
        let crc = crc16(&b[..34]);
        b[34..36].copy_from_slice(&crc.to_le_bytes());
        Ok(b)
    }

    /// Decodes and checks every field; never panics on any input.
    pub fn decode(bytes: &[u8]) -> Result<T2Cmd, T2Error> {
        let b: &[u8; T2CMD_LEN] = bytes
            .try_into()
            .map_err(|_| T2Error::Length { len: bytes.len() })?;
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        if b[0..2] != MAGIC {
            return Err(T2Error::Magic {
                found: [b[0], b[1]],
            });
        }
        let found = u16::from_le_bytes([b[34], b[35]]);
        let computed = crc16(&b[..34]);
        if found != computed {
            return Err(T2Error::Crc { found, computed });
        }
        if b[2] != VERSION {
            return Err(T2Error::Version { found: b[2] });
        }
        for (field, at) in [("flags", 3), ("reserved", 33)] {
            if b[at] != 0 {
                return Err(T2Error::Reserved {
                    field,
                    value: b[at],
                });
            }
        }
        let phase = Phase::from_byte(b[16]).ok_or(T2Error::BadValue {
            field: "phase",
            value: b[16],
        })?;
        let quadrant = match b[17] {
            0 => None,
            n => Some(Quadrant::new(n).ok_or(T2Error::BadValue {
                field: "quadrant",
                value: n,
            })?),
        };
        let grasp = GraspType::from_byte(b[18]).map_err(|value| T2Error::BadValue {
            field: "grasp",
            value,
        })?;
        let flex = FlexBits::from_byte(b[19]).ok_or(T2Error::BadValue {
            field: "flex_bits",
            value: b[19],
        })?;
        let w = [
            f32::from_bits(u32_at(20)),
            f32::from_bits(u32_at(24)),
            f32::from_bits(u32_at(28)),
        ];
        let wrist_m = match b[32] {
            0 if b[20..32].iter().all(|&x| x == 0) => None,
            0 => return Err(T2Error::StrayWrist),
            1 => {
                check_wrist(&w)?;
                Some(w)
            }
            value => {
                return Err(T2Error::BadValue {
                    field: "valid",
                    value,
                });
            }
        };
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[8..16]);
        Ok(T2Cmd {
            seq: u32_at(4),
            t_ns: u64::from_le_bytes(t),
            command: CameraCommand {
                phase,
                quadrant,
                grasp,
                flex,
                wrist_m,
            },
        })
    }
}

/// Where the pipeline's datagrams (T2CMD, the FRI-like packets) go: the core's UDP sender, or
/// its fault injector in front of one.
pub trait DatagramOut {
    fn send_at(&mut self, now: Time, bytes: &[u8]) -> Result<(), UdpError>;
}

impl DatagramOut for UdpSender {
    fn send_at(&mut self, _now: Time, bytes: &[u8]) -> Result<(), UdpError> {
        self.send_datagram(bytes)
    }
}

impl<S: DatagramSink> DatagramOut for FaultyLink<S> {
    fn send_at(&mut self, now: Time, bytes: &[u8]) -> Result<(), UdpError> {
        self.send(now, bytes).map(|_| ())
    }
}

/// The camera PC's sender: numbers and stamps each command.
#[derive(Debug)]
pub struct T2Sender<O> {
    out: O,
    seq: u32,
    sent: u64,
}

impl<O: DatagramOut> T2Sender<O> {
    pub fn new(out: O) -> Self {
        T2Sender {
            out,
            seq: 0,
            sent: 0,
        }
    }

    /// Sends `command` stamped `now`; returns the datagram's number.
    pub fn send(&mut self, now: Time, command: CameraCommand) -> Result<u32, T2Error> {
        let seq = self.seq;
        let bytes = T2Cmd {
            seq,
            t_ns: now.as_nanos(),
            command,
        }
        .encode()?;
        self.out.send_at(now, &bytes)?;
        self.seq = self.seq.wrapping_add(1);
        self.sent += 1;
        Ok(seq)
    }

    pub fn sent(&self) -> u64 {
        self.sent
    }

    pub fn out(&self) -> &O {
        &self.out
    }

    pub fn out_mut(&mut self) -> &mut O {
        &mut self.out
    }
}

/// The receiver's settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct T2LinkConfig {
    /// The last command is held this long after the last fresh datagram (ms)...
    pub hold_ms: u64,
    /// ...and with nothing fresh for this long the robot stops (ms).
    pub stop_ms: u64,
    /// Datagrams stamped longer ago than this on a clock shared with the sender are dropped
    /// (ms); `None` when the clocks are not shared.
    pub max_age_ms: Option<u64>,
}

impl Default for T2LinkConfig {
    /// Fresh up to 50 ms (1.5 camera periods), held up to 100 ms, then stop; no age bound.
    fn default() -> Self {
        T2LinkConfig {
            hold_ms: 50,
            stop_ms: 100,
            max_age_ms: None,
        }
    }
}

/// What the receiver hands to the robot side now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkCommand {
    /// Nothing accepted yet.
    Waiting,
    /// The newest command, fresh.
    Fresh(CameraCommand),
    /// The newest command, held (no fresh datagram for the hold time).
    Held(CameraCommand),
    /// Nothing fresh for the stop time: stop (zero joint velocity) until a fresh datagram.
    Stopped,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct T2Stats {
    pub datagrams: u64,
    pub accepted: u64,
    pub stale: u64,
    pub duplicate: u64,
    /// Datagrams older than the age bound.
    pub too_old: u64,
    pub malformed: u64,
    pub corrupt: u64,
    pub stops: u64,
    pub resumes: u64,
}

/// The robot PC's newest-wins receiver.
#[derive(Debug, Clone)]
pub struct T2Receiver {
    max_age: Option<Duration>,
    filter: SeqFilter,
    watchdog: Watchdog,
    newest: Option<T2Cmd>,
    stopped: bool,
    stats: T2Stats,
}

impl T2Receiver {
    pub fn new(config: T2LinkConfig, now: Time) -> Result<Self, T2Error> {
        let wd = WatchdogConfig::new(
            Duration::from_millis(config.hold_ms),
            Duration::from_millis(config.stop_ms),
        )?;
        Ok(T2Receiver {
            max_age: config.max_age_ms.map(Duration::from_millis),
            filter: SeqFilter::new(),
            watchdog: Watchdog::new(wd, now),
            newest: None,
            stopped: false,
            stats: T2Stats::default(),
        })
    }

    /// One datagram as it arrived at `now`; returns whether it was accepted.
    pub fn receive(&mut self, now: Time, bytes: &[u8]) -> bool {
        self.stats.datagrams += 1;
        let cmd = match T2Cmd::decode(bytes) {
            Ok(c) => c,
            Err(T2Error::Crc { .. }) => {
                self.stats.corrupt += 1;
                return false;
            }
            Err(_) => {
                self.stats.malformed += 1;
                return false;
            }
        };
        if let Some(max) = self.max_age
            && now.saturating_since(Time::from_nanos(cmd.t_ns)) > max
        {
            self.stats.too_old += 1;
            return false;
        }
        if self.stopped {
            // After a stop a restarted sender's numbers start anew.
            self.filter.restart();
        }
        match self.filter.check(u64::from(cmd.seq)) {
            Verdict::Fresh { .. } => {
                self.stats.accepted += 1;
                if self.stopped {
                    self.stats.resumes += 1;
                    self.stopped = false;
                }
                self.newest = Some(cmd);
                self.watchdog.feed(now);
                true
            }
            Verdict::Stale => {
                self.stats.stale += 1;
                false
            }
            Verdict::Duplicate => {
                self.stats.duplicate += 1;
                false
            }
        }
    }

    /// The command for the robot side at `now`.
    pub fn poll(&mut self, now: Time) -> LinkCommand {
        match (self.watchdog.poll(now), self.newest) {
            (Health::Fresh, Some(c)) => LinkCommand::Fresh(c.command),
            (Health::Hold, Some(c)) => LinkCommand::Held(c.command),
            (Health::TimedOut, Some(_)) => {
                if !self.stopped {
                    self.stopped = true;
                    self.stats.stops += 1;
                }
                LinkCommand::Stopped
            }
            _ => LinkCommand::Waiting,
        }
    }

    /// The newest accepted datagram.
    pub fn newest(&self) -> Option<&T2Cmd> {
        self.newest.as_ref()
    }

    pub fn stats(&self) -> T2Stats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_teleop::clock::{Clock, SimClock};
    use inhand_teleop::transport::fault::{FaultConfig, FaultSpec};
    use inhand_teleop::transport::udp::{DatagramLimit, UdpReceiver};
    use proptest::prelude::*;

    fn command(k: u32) -> CameraCommand {
        CameraCommand {
            phase: Phase::Reach,
            quadrant: Quadrant::new(1),
            grasp: None,
            flex: FlexBits::OPEN,
            wrist_m: Some([0.01 * k as f32, -0.02, 0.9]),
        }
    }

    #[test]
    fn golden_bytes() {
        let c = T2Cmd {
            seq: 0x0102_0304,
            t_ns: 0x1122_3344_5566_7788,
            command: CameraCommand {
                phase: Phase::Grasp,
                quadrant: Quadrant::new(2),
                grasp: Some(GraspType::Tripod),
                flex: FlexBits::from_byte(0b00111).unwrap(),
                wrist_m: Some([1.0, -0.5, 0.25]),
            },
        };
        let b = c.encode().unwrap();
        assert_eq!(&b[0..4], &[b'T', b'2', 1, 0]);
        assert_eq!(&b[4..8], &[4, 3, 2, 1]);
        assert_eq!(&b[8..16], &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]);
        assert_eq!(&b[16..20], &[3, 2, 2, 0b00111]);
        assert_eq!(&b[20..24], &[0, 0, 0x80, 0x3f]);
        assert_eq!(&b[24..28], &[0, 0, 0, 0xbf]);
        assert_eq!(&b[28..32], &[0, 0, 0x80, 0x3e]);
        assert_eq!(&b[32..34], &[1, 0]);
        assert_eq!(T2Cmd::decode(&b).unwrap(), c);
        // The CRC-16/CCITT-FALSE check value.
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn every_bad_field_is_refused_by_name() {
        let good = T2Cmd {
            seq: 7,
            t_ns: 1,
            command: command(1),
        }
        .encode()
        .unwrap();
        let with = |i: usize, v: u8| {
            let mut b = good;
            b[i] = v;
            let crc = crc16(&b[..34]);
            b[34..36].copy_from_slice(&crc.to_le_bytes());
            T2Cmd::decode(&b)
        };
        assert!(matches!(
            T2Cmd::decode(&good[..35]),
            Err(T2Error::Length { len: 35 })
        ));
        assert!(matches!(with(0, b'X'), Err(T2Error::Magic { .. })));
        assert!(matches!(with(2, 2), Err(T2Error::Version { found: 2 })));
        assert!(matches!(
            with(3, 1),
            Err(T2Error::Reserved { field: "flags", .. })
        ));
        assert!(matches!(
            with(16, 6),
            Err(T2Error::BadValue { field: "phase", .. })
        ));
        assert!(matches!(
            with(17, 5),
            Err(T2Error::BadValue {
                field: "quadrant",
                ..
            })
        ));
        assert!(matches!(
            with(18, 4),
            Err(T2Error::BadValue { field: "grasp", .. })
        ));
        assert!(matches!(
            with(19, 0x20),
            Err(T2Error::BadValue {
                field: "flex_bits",
                ..
            })
        ));
        assert!(matches!(
            with(32, 2),
            Err(T2Error::BadValue { field: "valid", .. })
        ));
        assert!(matches!(with(32, 0), Err(T2Error::StrayWrist)));
        // A NaN written by a foreign sender is refused.
        let mut b = good;
        b[20..24].copy_from_slice(&f32::NAN.to_le_bytes());
        let crc = crc16(&b[..34]);
        b[34..36].copy_from_slice(&crc.to_le_bytes());
        assert!(matches!(
            T2Cmd::decode(&b),
            Err(T2Error::NonFinite { axis: "x", .. })
        ));
        let mut b = good;
        b[21] ^= 1;
        assert!(matches!(T2Cmd::decode(&b), Err(T2Error::Crc { .. })));
        // And our encoder never writes one.
        let mut c = command(1);
        c.wrist_m = Some([0.0, f32::INFINITY, 0.0]);
        assert!(matches!(
            T2Cmd {
                seq: 0,
                t_ns: 0,
                command: c
            }
            .encode(),
            Err(T2Error::NonFinite { axis: "y", .. })
        ));
    }

    fn any_command() -> impl Strategy<Value = CameraCommand> {
        (
            0u8..6,
            0u8..5,
            0u8..4,
            0u8..32,
            proptest::option::of(proptest::array::uniform3(any::<f32>())),
        )
            .prop_map(|(p, q, g, f, w)| CameraCommand {
                phase: Phase::from_byte(p).unwrap(),
                quadrant: Quadrant::new(q),
                grasp: GraspType::from_byte(g).unwrap(),
                flex: FlexBits::from_byte(f).unwrap(),
                wrist_m: w,
            })
    }

    proptest! {
        #[test]
        fn round_trip_or_refusal_and_never_a_nan_on_the_wire(
            seq in any::<u32>(), t_ns in any::<u64>(), c in any_command()
        ) {
            let msg = T2Cmd { seq, t_ns, command: c };
            match msg.encode() {
                Ok(b) => {
                    for k in 0..3 {
                        let v = f32::from_le_bytes(b[20 + 4 * k..24 + 4 * k].try_into().unwrap());
                        prop_assert!(v.is_finite());
                    }
                    // -0.0 and 0.0 compare equal; bit patterns round-trip exactly.
                    let back = T2Cmd::decode(&b).unwrap();
                    prop_assert_eq!(back.seq, seq);
                    prop_assert_eq!(back.t_ns, t_ns);
                    prop_assert_eq!(back.command.phase, c.phase);
                    prop_assert_eq!(
                        back.command.wrist_m.map(|w| w.map(f32::to_bits)),
                        c.wrist_m.map(|w| w.map(f32::to_bits))
                    );
                }
                Err(_) => {
                    let w = c.wrist_m.unwrap();
                    prop_assert!(w.iter().any(|v| !v.is_finite() || v.abs() > MAX_WRIST_M));
                }
            }
        }

        #[test]
        fn decode_never_panics_and_never_yields_a_nan(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
            if let Ok(c) = T2Cmd::decode(&bytes) {
                prop_assert!(c.command.wrist_m.is_none_or(|w| w.iter().all(|v| v.is_finite())));
            }
        }
    }

    /// Sends `n` commands at 30 Hz through a fault injector with `spec` into a UDP socket on
    /// loopback, receiving at each frame on the same simulated clock; returns the receiver and
    /// the sequence of accepted numbers.
    fn over_udp(spec: FaultSpec, n: u32) -> (T2Receiver, Vec<u32>) {
        let clock = SimClock::new(Time::ZERO);
        let limit = DatagramLimit::new(T2CMD_LEN * 2).unwrap();
        let mut rx = UdpReceiver::bind(([127, 0, 0, 1], 0).into(), limit).unwrap();
        let tx = UdpSender::new(rx.local_addr(), limit).unwrap();
        let mut sender = T2Sender::new(FaultyLink::new(FaultConfig::new(spec).unwrap(), tx));
        let mut receiver = T2Receiver::new(T2LinkConfig::default(), clock.now()).unwrap();
        let mut accepted = Vec::new();
        let mut buf = Vec::new();
        let period = Duration::from_nanos(33_333_333);
        let mut take = |receiver: &mut T2Receiver, rx: &mut UdpReceiver, now: Time| {
            // Loopback delivery is quick but not instant: wait briefly for what was sent.
            let deadline = std::time::Instant::now() + Duration::from_millis(200);
            let mut got = 0;
            loop {
                while rx.try_recv(&mut buf).unwrap() {
                    got += 1;
                    if receiver.receive(now, &buf) {
                        accepted.push(receiver.newest().unwrap().seq);
                    }
                }
                if got > 0 || std::time::Instant::now() > deadline {
                    break;
                }
                std::thread::sleep(Duration::from_micros(200));
            }
        };
        for k in 0..n {
            let before = sender.out().sink().stats().sent;
            sender.send(clock.now(), command(k)).unwrap();
            let delivered = sender.out().sink().stats().sent - before;
            if delivered > 0 {
                take(&mut receiver, &mut rx, clock.now());
            }
            receiver.poll(clock.now());
            clock.advance(period);
            let pumped = sender.out_mut().pump(clock.now()).unwrap();
            if pumped > 0 {
                take(&mut receiver, &mut rx, clock.now());
            }
        }
        (receiver, accepted)
    }

    #[test]
    fn nominal_link_accepts_every_datagram_in_order() {
        let (r, seqs) = over_udp(FaultSpec::default(), 60);
        assert_eq!(seqs, (0..60).collect::<Vec<_>>());
        assert_eq!(r.stats().accepted, 60);
        assert_eq!(r.stats().stops, 0);
    }

    #[test]
    fn loss_duplicates_reorder_and_delay_keep_the_accepted_numbers_increasing() {
        let spec = FaultSpec {
            seed: 5,
            loss: 0.1,
            duplicate: 0.2,
            reorder: 0.2,
            reorder_hold_max_us: 80_000,
            delay: 0.2,
            delay_max_us: 60_000,
            corrupt: 0.05,
        };
        let (r, seqs) = over_udp(spec, 300);
        assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
        let s = r.stats();
        assert!(s.duplicate > 0 && s.stale > 0 && s.corrupt > 0, "{s:?}");
        assert!(s.accepted > 200, "{s:?}");
    }

    #[test]
    fn hold_then_stop_then_resume_only_on_a_fresh_datagram() {
        let t = Time::from_millis;
        let mut r = T2Receiver::new(T2LinkConfig::default(), t(0)).unwrap();
        assert_eq!(r.poll(t(0)), LinkCommand::Waiting);
        let b = |seq: u32| {
            T2Cmd {
                seq,
                t_ns: 0,
                command: command(seq),
            }
            .encode()
            .unwrap()
        };
        assert!(r.receive(t(0), &b(10)));
        assert!(matches!(r.poll(t(40)), LinkCommand::Fresh(_)));
        assert!(matches!(r.poll(t(60)), LinkCommand::Held(_)));
        assert_eq!(r.poll(t(100)), LinkCommand::Stopped);
        // A late old datagram does not count as fresh... but after a stop a restarted sender
        // is taken.
        assert!(r.receive(t(120), &b(3)));
        assert_eq!(r.stats().resumes, 1);
        assert!(matches!(r.poll(t(121)), LinkCommand::Fresh(_)));
        assert!(!r.receive(t(125), &b(3)));
        assert!(!r.receive(t(126), &b(2)));
        assert_eq!((r.stats().duplicate, r.stats().stale), (1, 1));
    }

    #[test]
    fn datagrams_older_than_the_bound_are_dropped() {
        let cfg = T2LinkConfig {
            max_age_ms: Some(100),
            ..T2LinkConfig::default()
        };
        let mut r = T2Receiver::new(cfg, Time::ZERO).unwrap();
        let b = T2Cmd {
            seq: 1,
            t_ns: Time::from_millis(10).as_nanos(),
            command: command(1),
        }
        .encode()
        .unwrap();
        assert!(!r.receive(Time::from_millis(150), &b));
        assert_eq!(r.stats().too_old, 1);
        assert!(r.receive(Time::from_millis(100), &b));
        let bad = T2LinkConfig {
            hold_ms: 100,
            stop_ms: 50,
            max_age_ms: None,
        };
        assert!(matches!(
            T2Receiver::new(bad, Time::ZERO),
            Err(T2Error::Watchdog(_))
        ));
    }
}
