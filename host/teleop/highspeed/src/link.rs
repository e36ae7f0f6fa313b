//! The image-PC-to-controller link: one 80-byte UDP datagram per camera frame (high-speed hand
//! paper, Sec. 2 and 4.3: "Ethernet", 2-3 ms from sending to the control output, the protocol
//! not given; the layout is ours, `docs/teleop/highspeed.md` section 6.1).
//!
//! Little-endian: magic "HS", version 1, type 1 (fingers and grasp), the frame's sequence
//! number, the exposure-end and send times (ns, sender's monotonic clock), the grasp label (0,
//! 1, 2; 255 unknown), flags, the CNN result's age in frames, the six points as f32 pairs, and a
//! CRC-32 (IEEE) over bytes 0..76. A NaN never reaches the wire: [`encode`] refuses one, and
//! [`Sender`] substitutes the last valid point and sets [`Flags::FINGER_LOST`]. [`Receiver`]
//! keeps the newest datagram only, through the core's sequence filter, and counts every refusal.
//! [`NetworkPath`] is the wire: a fixed propagation delay, then the core's fault injector, then
//! a real UDP socket on 127.0.0.1.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::time::Duration;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::envelope::{SeqFilter, Verdict};
use inhand_teleop::transport::fault::{FaultConfig, FaultStats, FaultyLink};
use inhand_teleop::transport::udp::{self, DatagramLimit, UdpError, UdpReceiver, UdpSender};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::points::{GraspLabel, HandPoints, Px, Site};

/// Bytes in a datagram.
pub const DATAGRAM_LEN: usize = 80;
pub const MAGIC: [u8; 2] = *b"HS";
pub const VERSION: u8 = 1;
/// Type 1: fingers and grasp.
pub const TYPE_FINGERS: u8 = 1;
/// The label byte of an unknown grasp.
pub const LABEL_UNKNOWN: u8 = 255;
/// Offset of the CRC (it covers every byte before).
pub const CRC_OFFSET: usize = 76;

/// The flags byte.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Flags(u8);

impl Flags {
    /// b0: the label passed the debounce.
    pub const STABLE: Flags = Flags(1);
    /// b1: the CNN result is older than 3 T frames.
    pub const CNN_STALE: Flags = Flags(2);
    /// b2: a point was lost (empty ROI or non-finite) and holds its last valid value.
    pub const FINGER_LOST: Flags = Flags(4);
    /// b3: high-accuracy tracking mode.
    pub const HIGH_ACCURACY: Flags = Flags(8);
    /// b4: the hand size is calibrated.
    pub const CALIBRATED: Flags = Flags(16);
    const DEFINED: u8 = 0x1f;

    pub const fn empty() -> Flags {
        Flags(0)
    }

    pub fn bits(self) -> u8 {
        self.0
    }

    /// Refuses undefined bits (b5-b7).
    pub fn from_bits(bits: u8) -> Option<Flags> {
        (bits & !Self::DEFINED == 0).then_some(Flags(bits))
    }

    pub fn contains(self, other: Flags) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn with(self, other: Flags, on: bool) -> Flags {
        if on {
            Flags(self.0 | other.0)
        } else {
            Flags(self.0 & !other.0)
        }
    }
}

/// One datagram's content.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datagram {
    pub seq: u32,
    pub t_exposure_end_ns: u64,
    pub t_send_ns: u64,
    pub label: Option<GraspLabel>,
    pub flags: Flags,
    pub cnn_age_frames: u16,
    pub points: HandPoints,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum LinkError {
    #[error("datagram of {len} bytes, expected {DATAGRAM_LEN}")]
    Length { len: usize },
    #[error("bad magic {found:02x?}, expected \"HS\"")]
    Magic { found: [u8; 2] },
    #[error("version {found}, expected {VERSION}")]
    Version { found: u8 },
    #[error("type {found}, expected {TYPE_FINGERS}")]
    Type { found: u8 },
    #[error("CRC {found:#010x} does not match {computed:#010x}")]
    Crc { found: u32, computed: u32 },
    #[error("grasp label {found} is not 0, 1, 2 or 255")]
    Label { found: u8 },
    #[error("flags {found:#04x} set undefined bits")]
    Flags { found: u8 },
    #[error("{site} {axis} = {value} is not finite")]
    NotFinite {
        site: &'static str,
        axis: &'static str,
        value: f32,
    },
}

/// The datagram's bytes; refuses a non-finite coordinate.
pub fn encode(d: &Datagram) -> Result<[u8; DATAGRAM_LEN], LinkError> {
    let mut b = [0u8; DATAGRAM_LEN];
    b[0..2].copy_from_slice(&MAGIC);
    b[2] = VERSION;
    b[3] = TYPE_FINGERS;
    b[4..8].copy_from_slice(&d.seq.to_le_bytes());
    b[8..16].copy_from_slice(&d.t_exposure_end_ns.to_le_bytes());
    b[16..24].copy_from_slice(&d.t_send_ns.to_le_bytes());
    b[24] = d.label.map_or(LABEL_UNKNOWN, GraspLabel::number);
    b[25] = d.flags.bits();
    b[26..28].copy_from_slice(&d.cnn_age_frames.to_le_bytes());
    for (i, site) in Site::ALL.iter().enumerate() {
        let p = d.points.get(*site);
        for (k, (axis, v)) in [("x", p.x), ("y", p.y)].into_iter().enumerate() {
            if !v.is_finite() {
                return Err(LinkError::NotFinite {
                    site: site.name(),
                    axis,
                    value: v,
                });
            }
            let at = 28 + 8 * i + 4 * k;
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
    }
    let crc = crc32fast::hash(&b[..CRC_OFFSET]);
    b[CRC_OFFSET..].copy_from_slice(&crc.to_le_bytes());
    Ok(b)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Checks, in order: length, magic, version, type, CRC, label, flags, finite points.
pub fn decode(b: &[u8]) -> Result<Datagram, LinkError> {
    if b.len() != DATAGRAM_LEN {
        return Err(LinkError::Length { len: b.len() });
    }
    if b[0..2] != MAGIC {
        return Err(LinkError::Magic {
            found: [b[0], b[1]],
        });
    }
    if b[2] != VERSION {
        return Err(LinkError::Version { found: b[2] });
    }
    if b[3] != TYPE_FINGERS {
        return Err(LinkError::Type { found: b[3] });
    }
    let found = u32_at(b, CRC_OFFSET);
    let computed = crc32fast::hash(&b[..CRC_OFFSET]);
    if found != computed {
        return Err(LinkError::Crc { found, computed });
    }
    let label = match b[24] {
        LABEL_UNKNOWN => None,
        n => Some(GraspLabel::from_number(n).ok_or(LinkError::Label { found: n })?),
    };
    let flags = Flags::from_bits(b[25]).ok_or(LinkError::Flags { found: b[25] })?;
    let mut pts = [Px::default(); 6];
    for (i, site) in Site::ALL.iter().enumerate() {
        let x = f32::from_bits(u32_at(b, 28 + 8 * i));
        let y = f32::from_bits(u32_at(b, 32 + 8 * i));
        for (axis, value) in [("x", x), ("y", y)] {
            if !value.is_finite() {
                return Err(LinkError::NotFinite {
                    site: site.name(),
                    axis,
                    value,
                });
            }
        }
        pts[i] = Px::new(x, y);
    }
    Ok(Datagram {
        seq: u32_at(b, 4),
        t_exposure_end_ns: u64_at(b, 8),
        t_send_ns: u64_at(b, 16),
        label,
        flags,
        cnn_age_frames: u16::from_le_bytes([b[26], b[27]]),
        points: HandPoints(pts),
    })
}

/// What the image PC hands the sender per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outgoing {
    pub t_exposure_end_ns: u64,
    pub label: Option<GraspLabel>,
    pub flags: Flags,
    pub cnn_age_frames: u16,
    pub points: HandPoints,
}

/// Sender counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SenderStats {
    pub sent: u64,
    /// Coordinates replaced by the last valid value.
    pub substituted: u64,
}

/// Numbers the frames and keeps NaN off the wire.
#[derive(Debug, Clone, Default)]
pub struct Sender {
    seq: u32,
    last_valid: HandPoints,
    stats: SenderStats,
}

impl Sender {
    pub fn new() -> Self {
        Self::default()
    }

    /// The datagram of one frame, sent at `t_send_ns`. A non-finite point is replaced by its
    /// last valid value ((0, 0) before any) and [`Flags::FINGER_LOST`] is set.
    pub fn process(&mut self, out: &Outgoing, t_send_ns: u64) -> [u8; DATAGRAM_LEN] {
        let mut points = out.points;
        let mut lost = false;
        for (p, last) in points.0.iter_mut().zip(self.last_valid.0.iter_mut()) {
            if p.is_finite() {
                *last = *p;
            } else {
                *p = *last;
                lost = true;
                self.stats.substituted += 1;
            }
        }
        let d = Datagram {
            seq: self.seq,
            t_exposure_end_ns: out.t_exposure_end_ns,
            t_send_ns,
            label: out.label,
            flags: out.flags.with(
                Flags::FINGER_LOST,
                lost || out.flags.contains(Flags::FINGER_LOST),
            ),
            cnn_age_frames: out.cnn_age_frames,
            points,
        };
        self.seq = self.seq.wrapping_add(1);
        self.stats.sent += 1;
        encode(&d).expect("every point is finite after substitution")
    }

    pub fn stats(&self) -> SenderStats {
        self.stats
    }
}

/// Receiver counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReceiverStats {
    pub accepted: u64,
    pub stale: u64,
    pub duplicate: u64,
    /// Sequence numbers jumped over (lost, or late and dropped).
    pub skipped: u64,
    pub bad_length: u64,
    pub bad_magic: u64,
    pub bad_crc: u64,
    /// Wrong version, type, label, flags or a non-finite point behind a good CRC.
    pub malformed: u64,
}

/// Newest-wins receiver: decodes, refuses and counts bad datagrams, drops older and repeated
/// sequence numbers.
#[derive(Debug, Clone, Default)]
pub struct Receiver {
    filter: SeqFilter,
    stats: ReceiverStats,
}

impl Receiver {
    pub fn new() -> Self {
        Self::default()
    }

    /// The datagram if it is valid and newer than every accepted one.
    pub fn process(&mut self, bytes: &[u8]) -> Option<Datagram> {
        let d = match decode(bytes) {
            Ok(d) => d,
            Err(e) => {
                match e {
                    LinkError::Length { .. } => self.stats.bad_length += 1,
                    LinkError::Magic { .. } => self.stats.bad_magic += 1,
                    LinkError::Crc { .. } => self.stats.bad_crc += 1,
                    _ => self.stats.malformed += 1,
                }
                return None;
            }
        };
        match self.filter.check(u64::from(d.seq)) {
            Verdict::Fresh { skipped } => {
                self.stats.accepted += 1;
                self.stats.skipped += skipped;
                Some(d)
            }
            Verdict::Stale => {
                self.stats.stale += 1;
                None
            }
            Verdict::Duplicate => {
                self.stats.duplicate += 1;
                None
            }
        }
    }

    /// Accepts a restarted sender (sequence from 0 again); called after a watchdog timeout.
    pub fn restart(&mut self) {
        self.filter.restart();
    }

    pub fn stats(&self) -> ReceiverStats {
        self.stats
    }
}

#[derive(Debug, Error)]
pub enum PathError {
    #[error("udp: {0}")]
    Udp(#[from] UdpError),
    #[error("network delay {min_us}..{max_us} us: the minimum must not be above the maximum")]
    Delay { min_us: u64, max_us: u64 },
    #[error("faults: {0}")]
    Faults(#[from] inhand_teleop::transport::fault::FaultConfigError),
}

/// The injected network: a fixed propagation delay plus a uniform extra delay, and the rates
/// of loss, reordering, duplication and corruption of the core's fault injector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    /// The delay is uniform in (min_us, max_us].
    pub min_us: u64,
    pub max_us: u64,
    pub loss: f32,
    pub reorder: f32,
    pub duplicate: f32,
    pub corrupt: f32,
    pub seed: u64,
}

impl NetworkSpec {
    /// The paper's 2-3 ms from sending to the control output, no faults.
    pub fn paper() -> Self {
        NetworkSpec {
            min_us: 2_000,
            max_us: 3_000,
            loss: 0.0,
            reorder: 0.0,
            duplicate: 0.0,
            corrupt: 0.0,
            seed: 1,
        }
    }
}

/// Path counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PathStats {
    pub offered: u64,
    pub sent_udp: u64,
    pub received_udp: u64,
    /// Sent on the socket but not delivered within the wait (the kernel dropped them).
    pub kernel_lost: u64,
    pub faults: FaultStats,
}

/// Datagrams from the sender to a loopback socket through the injected network. `send` and
/// `pump` take simulated times; the socket is real, so what `pump` returns has crossed the
/// kernel's loopback.
pub struct NetworkPath {
    base: Duration,
    queue: VecDeque<(Time, [u8; DATAGRAM_LEN])>,
    link: FaultyLink<UdpSender>,
    socket: UdpReceiver,
    buf: Vec<u8>,
    stats: PathStats,
}

impl NetworkPath {
    /// Binds a receiving socket on 127.0.0.1 (any free port) and a sender to it.
    pub fn loopback(spec: NetworkSpec) -> Result<Self, PathError> {
        if spec.min_us > spec.max_us {
            return Err(PathError::Delay {
                min_us: spec.min_us,
                max_us: spec.max_us,
            });
        }
        let limit = DatagramLimit::new(DATAGRAM_LEN * 2)?;
        let bind: SocketAddr = ([127, 0, 0, 1], 0).into();
        let socket = UdpReceiver::bind(bind, limit)?;
        let sender = UdpSender::new(socket.local_addr(), limit)?;
        let jitter = spec.max_us - spec.min_us;
        let faults = FaultConfig::new(inhand_teleop::transport::fault::FaultSpec {
            seed: spec.seed,
            loss: spec.loss,
            duplicate: spec.duplicate,
            reorder: spec.reorder,
            reorder_hold_max_us: 2_000,
            delay: if jitter > 0 { 1.0 } else { 0.0 },
            delay_max_us: jitter,
            corrupt: spec.corrupt,
        })?;
        Ok(NetworkPath {
            base: Duration::from_micros(spec.min_us),
            queue: VecDeque::new(),
            link: FaultyLink::new(faults, sender),
            socket,
            buf: Vec::with_capacity(DATAGRAM_LEN * 2),
            stats: PathStats::default(),
        })
    }

    /// Offers one datagram at `now`.
    pub fn send(&mut self, now: Time, bytes: [u8; DATAGRAM_LEN]) {
        self.stats.offered += 1;
        self.queue.push_back((now.saturating_add(self.base), bytes));
    }

    /// Moves everything due by `now` through the injector onto the socket and returns, in
    /// arrival order, what the socket delivers (waiting up to `wait` of real time for datagrams
    /// that were sent but are still in the kernel).
    pub fn pump(&mut self, now: Time, wait: Duration) -> Result<Vec<Vec<u8>>, PathError> {
        self.pump_with(now, wait, &mut |_, _| ())
    }

    /// [`NetworkPath::pump`], handing each datagram the socket delivers to `tap` with `now`
    /// (for a packet capture).
    pub fn pump_with(
        &mut self,
        now: Time,
        wait: Duration,
        tap: &mut dyn FnMut(Time, udp::Datagram<'_>),
    ) -> Result<Vec<Vec<u8>>, PathError> {
        while let Some((at, _)) = self.queue.front() {
            if *at > now {
                break;
            }
            let (at, bytes) = self.queue.pop_front().expect("front exists");
            self.stats.sent_udp += self.link.send(at, &bytes)? as u64;
        }
        self.stats.sent_udp += self.link.pump(now)? as u64;
        let mut out = Vec::new();
        let deadline = std::time::Instant::now() + wait;
        while self.stats.received_udp < self.stats.sent_udp {
            if let Some(from) = self.socket.try_recv_from(&mut self.buf)? {
                self.stats.received_udp += 1;
                let d = udp::Datagram {
                    from,
                    to: self.socket.local_addr(),
                    bytes: &self.buf,
                };
                tap(now, d);
                out.push(self.buf.clone());
            } else if std::time::Instant::now() >= deadline {
                self.stats.kernel_lost += self.stats.sent_udp - self.stats.received_udp;
                self.stats.received_udp = self.stats.sent_udp;
                break;
            } else {
                std::thread::yield_now();
            }
        }
        Ok(out)
    }

    pub fn stats(&self) -> PathStats {
        PathStats {
            faults: self.link.injector().stats(),
            ..self.stats
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(seq: u32) -> Datagram {
        Datagram {
            seq,
            t_exposure_end_ns: 1_000_000 * u64::from(seq),
            t_send_ns: 1_000_000 * u64::from(seq) + 1_000_000,
            label: Some(GraspLabel::Precision),
            flags: Flags::STABLE.with(Flags::CALIBRATED, true),
            cnn_age_frames: 7,
            points: HandPoints(std::array::from_fn(|i| {
                Px::new(10.0 * i as f32, 300.0 - i as f32)
            })),
        }
    }

    #[test]
    fn layout_is_the_documented_one() {
        let b = encode(&sample(0x0102_0304)).unwrap();
        assert_eq!(&b[0..4], &[b'H', b'S', 1, 1]);
        assert_eq!(&b[4..8], &[4, 3, 2, 1]);
        assert_eq!(b[24], 2);
        assert_eq!(b[25], 0x11);
        assert_eq!(&b[26..28], &[7, 0]);
        assert_eq!(&b[28..32], &0.0f32.to_le_bytes());
        assert_eq!(&b[36..40], &10.0f32.to_le_bytes());
        assert_eq!(u32_at(&b, 76), crc32fast::hash(&b[..76]));
        assert_eq!(
            u32_at(&b, 76),
            inhand_teleop::transport::envelope::crc32_reference(&b[..76])
        );
    }

    #[test]
    fn every_refusal_is_named() {
        let good = encode(&sample(5)).unwrap();
        assert_eq!(decode(&good[..79]), Err(LinkError::Length { len: 79 }));
        let mut b = good;
        b[0] = b'X';
        assert!(matches!(decode(&b), Err(LinkError::Magic { .. })));
        let mut b = good;
        b[40] ^= 1;
        assert!(matches!(decode(&b), Err(LinkError::Crc { .. })));
        let fix = |mut b: [u8; 80]| {
            let crc = crc32fast::hash(&b[..76]);
            b[76..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        let mut b = good;
        b[2] = 2;
        assert_eq!(decode(&fix(b)), Err(LinkError::Version { found: 2 }));
        let mut b = good;
        b[3] = 9;
        assert_eq!(decode(&fix(b)), Err(LinkError::Type { found: 9 }));
        let mut b = good;
        b[24] = 3;
        assert_eq!(decode(&fix(b)), Err(LinkError::Label { found: 3 }));
        let mut b = good;
        b[25] = 0x20;
        assert_eq!(decode(&fix(b)), Err(LinkError::Flags { found: 0x20 }));
        let mut b = good;
        b[28..32].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            decode(&fix(b)),
            Err(LinkError::NotFinite {
                site: "thumb",
                axis: "x",
                ..
            })
        ));
        let mut d = sample(1);
        d.points.0[3].y = f32::INFINITY;
        assert!(matches!(
            encode(&d),
            Err(LinkError::NotFinite {
                site: "ring",
                axis: "y",
                ..
            })
        ));
    }

    #[test]
    fn receiver_keeps_the_newest_and_counts_the_rest() {
        let mut r = Receiver::new();
        let d = |s| encode(&sample(s)).unwrap();
        assert!(r.process(&d(1)).is_some());
        assert!(r.process(&d(4)).is_some());
        assert!(r.process(&d(4)).is_none()); // duplicate
        assert!(r.process(&d(3)).is_none()); // reordered
        let mut bad = d(5);
        bad[10] ^= 0x40;
        assert!(r.process(&bad).is_none()); // corrupted
        assert!(r.process(&[0u8; 12]).is_none());
        assert!(r.process(&d(6)).is_some());
        let s = r.stats();
        assert_eq!(
            (
                s.accepted,
                s.duplicate,
                s.stale,
                s.bad_crc,
                s.bad_length,
                s.skipped
            ),
            (3, 1, 1, 1, 1, 3)
        );
    }

    proptest! {
        #[test]
        fn finite_datagrams_round_trip(
            seq in any::<u32>(), t in any::<u64>(), label in 0u8..4, flags in 0u8..32,
            age in any::<u16>(), xs in prop::array::uniform12(-1e6f32..1e6),
        ) {
            let d = Datagram {
                seq, t_exposure_end_ns: t, t_send_ns: t ^ 0xff,
                label: GraspLabel::from_number(label),
                flags: Flags::from_bits(flags).unwrap(),
                cnn_age_frames: age,
                points: HandPoints(std::array::from_fn(|i| Px::new(xs[2 * i], xs[2 * i + 1]))),
            };
            prop_assert_eq!(decode(&encode(&d).unwrap()), Ok(d));
        }

        #[test]
        fn nan_never_reaches_the_wire(
            frames in prop::collection::vec(prop::array::uniform12(prop_oneof![
                3 => -500f32..500.0, 1 => Just(f32::NAN), 1 => Just(f32::INFINITY),
            ]), 1..20),
        ) {
            let mut s = Sender::new();
            let mut last = HandPoints::default();
            for (k, xs) in frames.iter().enumerate() {
                let points = HandPoints(std::array::from_fn(|i| Px::new(xs[2 * i], xs[2 * i + 1])));
                let out = Outgoing {
                    t_exposure_end_ns: k as u64, label: None, flags: Flags::empty(),
                    cnn_age_frames: 0, points,
                };
                let d = decode(&s.process(&out, k as u64)).unwrap();
                prop_assert!(d.points.is_finite());
                prop_assert_eq!(d.flags.contains(Flags::FINGER_LOST), !points.is_finite());
                for i in 0..6 {
                    let p = points.0[i];
                    let want = if p.is_finite() { p } else { last.0[i] };
                    prop_assert_eq!(d.points.0[i], want);
                    last.0[i] = want;
                }
                prop_assert_eq!(d.seq, k as u32);
            }
        }

        #[test]
        fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..100)) {
            let mut r = Receiver::new();
            let _ = r.process(&bytes);
        }
    }

    /// Runs 1000 frames at 1 kHz through the path (arrivals resolved to 100 us) and returns
    /// the receiver's counters, the path's counters and the send-to-arrival delays of the
    /// accepted datagrams, in ns.
    fn run_1khz(spec: NetworkSpec) -> (ReceiverStats, PathStats, Vec<u64>) {
        let mut path = NetworkPath::loopback(spec).unwrap();
        let mut sender = Sender::new();
        let mut receiver = Receiver::new();
        let mut last_seq = None;
        let mut delays = Vec::new();
        for k in 0..1005u64 {
            let now = Time::from_millis(k);
            for sub in 0..10u64 {
                let t = now.saturating_add(Duration::from_micros(100 * sub));
                for bytes in path.pump(t, Duration::from_millis(50)).unwrap() {
                    if let Some(d) = receiver.process(&bytes) {
                        assert!(last_seq.is_none_or(|s| d.seq > s));
                        assert_eq!(d.points, sample(0).points);
                        last_seq = Some(d.seq);
                        delays.push(t.as_nanos() - d.t_send_ns);
                    }
                }
                if sub == 0 && k < 1000 {
                    send_frame(&mut path, &mut sender, now);
                }
            }
        }
        assert_eq!(path.stats().kernel_lost, 0);
        (receiver.stats(), path.stats(), delays)
    }

    fn send_frame(path: &mut NetworkPath, sender: &mut Sender, now: Time) {
        let out = Outgoing {
            t_exposure_end_ns: now.as_nanos(),
            label: Some(GraspLabel::Power),
            flags: Flags::CALIBRATED,
            cnn_age_frames: 0,
            points: sample(0).points,
        };
        path.send(now, sender.process(&out, now.as_nanos()));
    }

    /// The clean path: every frame arrives, 2-3 ms after sending (to the 100 us step).
    #[test]
    fn one_kilohertz_on_loopback_takes_two_to_three_ms() {
        let (s, _, delays) = run_1khz(NetworkSpec::paper());
        assert_eq!(s.accepted, 1000, "{s:?}");
        let (lo, hi) = (*delays.iter().min().unwrap(), *delays.iter().max().unwrap());
        assert!(lo >= 2_000_000 && hi <= 3_100_000, "{lo} {hi}");
    }

    /// Every fault of the injector: what arrives is newest-first, uncorrupted, never
    /// duplicated, and each fault shows in its counter.
    #[test]
    fn one_kilohertz_on_loopback_with_faults() {
        let spec = NetworkSpec {
            loss: 0.05,
            reorder: 0.05,
            duplicate: 0.05,
            corrupt: 0.05,
            seed: 9,
            ..NetworkSpec::paper()
        };
        let (s, p, _) = run_1khz(spec);
        let f = p.faults;
        assert!(
            f.lost > 20 && f.duplicated > 20 && f.corrupted > 20 && f.reordered > 20,
            "{f:?}"
        );
        assert!(
            s.duplicate >= 1 && s.stale >= 1 && s.bad_crc + s.malformed + s.bad_magic >= 20,
            "{s:?}"
        );
        assert!(s.accepted > 800 && s.skipped > 50, "{s:?}");
    }
}
