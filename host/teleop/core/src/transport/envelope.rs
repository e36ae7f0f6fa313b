//! The message envelope every pipeline message travels in, and the receiver that keeps only
//! fresh messages.
//!
//! Layout (little-endian, 28 bytes around the payload; `docs/teleop/core.md`, section 5.2):
//!
//! | bytes | field |
//! |---|---|
//! | 0..2 | magic `b"IH"` |
//! | 2 | version, 1 |
//! | 3 | flags, 0 (reserved; any other value is refused) |
//! | 4..12 | sequence number, u64 |
//! | 12..20 | send time, u64 nanoseconds on the sender's clock |
//! | 20..24 | payload length, u32 |
//! | 24..24+n | payload |
//! | last 4 | CRC-32 (IEEE 802.3) of everything before it |
//!
//! The receiver ([`SeqFilter`], [`EnvelopeReceiver`]) keeps the newest message only: a
//! sequence number that is not newer than the newest accepted one is dropped, as a duplicate
//! when that number was already seen and as stale (late, reordered) otherwise. A landmark
//! stream that is late is useless to a servo (MediaPipe-to-uHand paper, Sec. 3.2: the webcam
//! runs at about 24 frames per second and each frame supersedes the last).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::clock::Time;

/// The first two bytes of every envelope.
pub const MAGIC: [u8; 2] = *b"IH";
/// The envelope version this code writes and reads.
pub const VERSION: u8 = 1;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 24;
/// Bytes around the payload (header and CRC).
pub const OVERHEAD: usize = HEADER_LEN + 4;

/// Why bytes are not a valid envelope.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum EnvelopeError {
    #[error("envelope of {len} bytes is shorter than the {OVERHEAD}-byte minimum")]
    TooShort { len: usize },
    #[error("envelope magic {found:02x?} is not {MAGIC:02x?}")]
    BadMagic { found: [u8; 2] },
    #[error("envelope version {found} is not {VERSION}")]
    BadVersion { found: u8 },
    #[error("envelope flags {found:#04x} are not 0")]
    BadFlags { found: u8 },
    #[error("envelope declares a {declared}-byte payload but carries {actual} bytes")]
    LengthMismatch { declared: u64, actual: usize },
    #[error("envelope payload of {len} bytes is over the {max}-byte limit")]
    Oversize { len: usize, max: usize },
    #[error("envelope CRC-32 {found:#010x} does not match the computed {computed:#010x}")]
    Crc { found: u32, computed: u32 },
}

/// A decoded envelope borrowing its payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    pub seq: u64,
    pub stamp: Time,
    pub payload: &'a [u8],
}

/// Appends the envelope of `payload` to `out`. Refuses payloads over `max_payload` bytes (and
/// over `u32::MAX`, which the length field cannot hold).
pub fn encode_into(
    seq: u64,
    stamp: Time,
    payload: &[u8],
    max_payload: usize,
    out: &mut Vec<u8>,
) -> Result<(), EnvelopeError> {
    let len = u32::try_from(payload.len())
        .ok()
        .filter(|_| payload.len() <= max_payload)
        .ok_or(EnvelopeError::Oversize {
            len: payload.len(),
            max: max_payload.min(u32::MAX as usize),
        })?;
    let start = out.len();
    out.reserve(OVERHEAD + payload.len());
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(0);
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&stamp.as_nanos().to_le_bytes());
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// The envelope of `payload` as a new buffer.
pub fn encode(
    seq: u64,
    stamp: Time,
    payload: &[u8],
    max_payload: usize,
) -> Result<Vec<u8>, EnvelopeError> {
    let mut out = Vec::new();
    encode_into(seq, stamp, payload, max_payload, &mut out)?;
    Ok(out)
}

fn le_u64(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

fn le_u32(b: &[u8]) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[..4]);
    u32::from_le_bytes(a)
}

/// Decodes one envelope that fills `bytes` exactly. Any byte string is accepted as input:
/// every malformation is an error, none panics.
pub fn decode(bytes: &[u8], max_payload: usize) -> Result<Frame<'_>, EnvelopeError> {
    if bytes.len() < OVERHEAD {
        return Err(EnvelopeError::TooShort { len: bytes.len() });
    }
    let body_len = bytes.len() - OVERHEAD;
    if body_len > max_payload {
        return Err(EnvelopeError::Oversize {
            len: body_len,
            max: max_payload,
        });
    }
    let (data, crc) = bytes.split_at(bytes.len() - 4);
    let magic = [data[0], data[1]];
    if magic != MAGIC {
        return Err(EnvelopeError::BadMagic { found: magic });
    }
    if data[2] != VERSION {
        return Err(EnvelopeError::BadVersion { found: data[2] });
    }
    if data[3] != 0 {
        return Err(EnvelopeError::BadFlags { found: data[3] });
    }
    let declared = u64::from(le_u32(&data[20..24]));
    if declared != body_len as u64 {
        return Err(EnvelopeError::LengthMismatch {
            declared,
            actual: body_len,
        });
    }
    let found = le_u32(crc);
    let computed = crc32fast::hash(data);
    if found != computed {
        return Err(EnvelopeError::Crc { found, computed });
    }
    Ok(Frame {
        seq: le_u64(&data[4..12]),
        stamp: Time::from_nanos(le_u64(&data[12..20])),
        payload: &data[HEADER_LEN..],
    })
}

/// Bit-at-a-time CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320): the plain reference
/// that the table/SIMD implementation of `crc32fast` is checked against.
pub fn crc32_reference(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

/// What a receiver decided about one sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Newer than every accepted one; `skipped` numbers between the previous newest and this
    /// one have not arrived (lost, or late and to be dropped as stale).
    Fresh { skipped: u64 },
    /// Not newer than the newest and never seen: late (reordered or delayed).
    Stale,
    /// Seen before.
    Duplicate,
}

/// Counters of a receiver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReceiveStats {
    /// Fresh messages passed on.
    pub accepted: u64,
    /// Late messages dropped.
    pub stale: u64,
    /// Repeated messages dropped.
    pub duplicate: u64,
    /// Sequence numbers jumped over by fresh messages.
    pub skipped: u64,
    /// Envelopes whose CRC did not match.
    pub corrupt: u64,
    /// Inputs over the size limit.
    pub oversize: u64,
    /// Inputs that are not envelopes (short, bad magic, version, flags or length).
    pub malformed: u64,
    /// Times the sequence was restarted ([`SeqFilter::restart`]).
    pub restarts: u64,
}

/// Newest-wins filter on sequence numbers, with a 64-number memory below the newest one to
/// tell duplicates from late messages.
#[derive(Debug, Clone, Default)]
pub struct SeqFilter {
    newest: Option<u64>,
    /// Bit `i` set: number `newest - 1 - i` was seen.
    below: u64,
    stats: ReceiveStats,
}

/// Numbers below the newest that a [`SeqFilter`] remembers.
pub const SEQ_MEMORY: u64 = 64;

impl SeqFilter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Classifies `seq` and counts it; only [`Verdict::Fresh`] is to be used.
    pub fn check(&mut self, seq: u64) -> Verdict {
        let verdict = match self.newest {
            None => {
                self.newest = Some(seq);
                self.below = 0;
                Verdict::Fresh { skipped: 0 }
            }
            Some(newest) if seq > newest => {
                let shift = seq - newest;
                // The old newest becomes bit shift-1; older bits move up by `shift`.
                self.below = if shift > SEQ_MEMORY {
                    0
                } else {
                    let moved = if shift == SEQ_MEMORY {
                        0
                    } else {
                        self.below << shift
                    };
                    moved | (1u64 << (shift - 1))
                };
                self.newest = Some(seq);
                Verdict::Fresh { skipped: shift - 1 }
            }
            Some(newest) if seq == newest => Verdict::Duplicate,
            Some(newest) => {
                let back = newest - seq;
                if back <= SEQ_MEMORY {
                    let bit = 1u64 << (back - 1);
                    let seen = self.below & bit != 0;
                    self.below |= bit;
                    if seen {
                        Verdict::Duplicate
                    } else {
                        Verdict::Stale
                    }
                } else {
                    Verdict::Stale
                }
            }
        };
        match verdict {
            Verdict::Fresh { skipped } => {
                self.stats.accepted += 1;
                self.stats.skipped = self.stats.skipped.saturating_add(skipped);
            }
            Verdict::Stale => self.stats.stale += 1,
            Verdict::Duplicate => self.stats.duplicate += 1,
        }
        verdict
    }

    /// Forgets the newest number, so that a restarted sender (numbers from zero again) is
    /// accepted; the pipeline calls it when the link's watchdog has timed out.
    pub fn restart(&mut self) {
        self.newest = None;
        self.below = 0;
        self.stats.restarts += 1;
    }

    /// The newest accepted sequence number.
    pub fn newest(&self) -> Option<u64> {
        self.newest
    }

    pub fn stats(&self) -> ReceiveStats {
        self.stats
    }
}

/// Decodes envelopes and passes on only fresh ones, counting every kind of drop.
#[derive(Debug, Clone)]
pub struct EnvelopeReceiver {
    max_payload: usize,
    filter: SeqFilter,
}

impl EnvelopeReceiver {
    /// A receiver that refuses payloads over `max_payload` bytes.
    pub fn new(max_payload: usize) -> Self {
        EnvelopeReceiver {
            max_payload,
            filter: SeqFilter::new(),
        }
    }

    /// The fresh message in `bytes`, or `None` when it is dropped (and counted).
    pub fn receive<'a>(&mut self, bytes: &'a [u8]) -> Option<Frame<'a>> {
        match decode(bytes, self.max_payload) {
            Ok(frame) => match self.filter.check(frame.seq) {
                Verdict::Fresh { .. } => Some(frame),
                Verdict::Stale | Verdict::Duplicate => None,
            },
            Err(e) => {
                self.count_error(&e);
                None
            }
        }
    }

    /// Counts an input refused before decoding (an oversize datagram cut by the socket).
    pub fn count_error(&mut self, e: &EnvelopeError) {
        let s = &mut self.filter.stats;
        match e {
            EnvelopeError::Crc { .. } => s.corrupt += 1,
            EnvelopeError::Oversize { .. } => s.oversize += 1,
            EnvelopeError::TooShort { .. }
            | EnvelopeError::BadMagic { .. }
            | EnvelopeError::BadVersion { .. }
            | EnvelopeError::BadFlags { .. }
            | EnvelopeError::LengthMismatch { .. } => s.malformed += 1,
        }
    }

    /// See [`SeqFilter::restart`].
    pub fn restart(&mut self) {
        self.filter.restart();
    }

    pub fn stats(&self) -> ReceiveStats {
        self.filter.stats()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MAX: usize = 1024;

    #[test]
    fn round_trip_and_layout() {
        let b = encode(0x0102_0304_0506_0708, Time::from_nanos(42), b"abc", MAX).unwrap();
        assert_eq!(b.len(), OVERHEAD + 3);
        assert_eq!(&b[..4], &[b'I', b'H', 1, 0]);
        assert_eq!(&b[4..12], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&b[20..24], &[3, 0, 0, 0]);
        let f = decode(&b, MAX).unwrap();
        assert_eq!(
            (f.seq, f.stamp, f.payload),
            (0x0102_0304_0506_0708, Time::from_nanos(42), &b"abc"[..])
        );
    }

    #[test]
    fn crc_of_check_string() {
        // The standard CRC-32 check value.
        assert_eq!(crc32_reference(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn each_malformation_is_named() {
        let good = encode(1, Time::ZERO, b"hello", MAX).unwrap();
        assert_eq!(
            decode(&good[..10], MAX),
            Err(EnvelopeError::TooShort { len: 10 })
        );
        let mut bad = good.clone();
        bad[7] ^= 0x10;
        assert!(matches!(decode(&bad, MAX), Err(EnvelopeError::Crc { .. })));
        let reseal = |mut b: Vec<u8>| {
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        let mut m = good.clone();
        m[0] = b'X';
        assert_eq!(
            decode(&reseal(m), MAX),
            Err(EnvelopeError::BadMagic {
                found: [b'X', b'H']
            })
        );
        let mut v = good.clone();
        v[2] = 9;
        assert_eq!(
            decode(&reseal(v), MAX),
            Err(EnvelopeError::BadVersion { found: 9 })
        );
        let mut fl = good.clone();
        fl[3] = 1;
        assert_eq!(
            decode(&reseal(fl), MAX),
            Err(EnvelopeError::BadFlags { found: 1 })
        );
        let mut l = good.clone();
        l[20] = 4;
        assert_eq!(
            decode(&reseal(l), MAX),
            Err(EnvelopeError::LengthMismatch {
                declared: 4,
                actual: 5
            })
        );
        assert_eq!(
            decode(&good, 4),
            Err(EnvelopeError::Oversize { len: 5, max: 4 })
        );
        assert_eq!(
            encode(1, Time::ZERO, b"hello", 4),
            Err(EnvelopeError::Oversize { len: 5, max: 4 })
        );
    }

    #[test]
    fn filter_drops_stale_and_duplicates_newest_wins() {
        let mut f = SeqFilter::new();
        assert_eq!(f.check(10), Verdict::Fresh { skipped: 0 });
        assert_eq!(f.check(10), Verdict::Duplicate);
        assert_eq!(f.check(13), Verdict::Fresh { skipped: 2 });
        assert_eq!(f.check(11), Verdict::Stale);
        assert_eq!(f.check(11), Verdict::Duplicate);
        assert_eq!(f.check(10), Verdict::Duplicate);
        assert_eq!(f.check(12), Verdict::Stale);
        assert_eq!(f.check(14), Verdict::Fresh { skipped: 0 });
        // Beyond the memory everything old is stale.
        assert_eq!(f.check(14 + 200), Verdict::Fresh { skipped: 199 });
        assert_eq!(f.check(14), Verdict::Stale);
        let s = f.stats();
        assert_eq!(
            (s.accepted, s.stale, s.duplicate, s.skipped),
            (4, 3, 3, 201)
        );
        f.restart();
        assert_eq!(f.check(0), Verdict::Fresh { skipped: 0 });
        assert_eq!(f.stats().restarts, 1);
    }

    #[test]
    fn receiver_counts_each_kind() {
        let mut r = EnvelopeReceiver::new(16);
        let a = encode(1, Time::ZERO, b"a", 16).unwrap();
        let b = encode(2, Time::ZERO, b"b", 16).unwrap();
        assert_eq!(r.receive(&b).map(|f| f.payload), Some(&b"b"[..]));
        assert!(r.receive(&a).is_none());
        assert!(r.receive(&b).is_none());
        let mut c = encode(3, Time::ZERO, b"c", 16).unwrap();
        c[24] ^= 1;
        assert!(r.receive(&c).is_none());
        assert!(
            r.receive(b"garbage that is not an envelope at all")
                .is_none()
        );
        assert!(
            r.receive(&encode(4, Time::ZERO, &[0; 17], 32).unwrap())
                .is_none()
        );
        let s = r.stats();
        assert_eq!(
            (
                s.accepted,
                s.stale,
                s.duplicate,
                s.corrupt,
                s.malformed,
                s.oversize
            ),
            (1, 1, 1, 1, 1, 1)
        );
    }

    /// The reference classification: a set of everything seen, newest wins.
    fn reference_verdicts(seqs: &[u64]) -> Vec<Verdict> {
        let mut seen = std::collections::BTreeSet::new();
        let mut newest: Option<u64> = None;
        seqs.iter()
            .map(|&s| {
                let v = match newest {
                    None => Verdict::Fresh { skipped: 0 },
                    Some(n) if s > n => Verdict::Fresh { skipped: s - n - 1 },
                    Some(_) if seen.contains(&s) => Verdict::Duplicate,
                    Some(_) => Verdict::Stale,
                };
                seen.insert(s);
                if let Verdict::Fresh { .. } = v {
                    newest = Some(s);
                }
                v
            })
            .collect()
    }

    proptest! {
        #[test]
        fn crc32fast_matches_reference(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            prop_assert_eq!(crc32fast::hash(&bytes), crc32_reference(&bytes));
        }

        #[test]
        fn decode_never_panics_and_round_trips(
            seq in any::<u64>(), t in any::<u64>(),
            payload in proptest::collection::vec(any::<u8>(), 0..200),
            garbage in proptest::collection::vec(any::<u8>(), 0..300),
        ) {
            let b = encode(seq, Time::from_nanos(t), &payload, MAX).unwrap();
            let f = decode(&b, MAX).unwrap();
            prop_assert_eq!((f.seq, f.stamp.as_nanos(), f.payload), (seq, t, &payload[..]));
            let _ = decode(&garbage, MAX);
        }

        #[test]
        fn single_bit_flips_are_caught(payload in proptest::collection::vec(any::<u8>(), 0..64), bit in any::<usize>()) {
            let mut b = encode(7, Time::from_nanos(9), &payload, MAX).unwrap();
            let bit = bit % (b.len() * 8);
            b[bit / 8] ^= 1 << (bit % 8);
            prop_assert!(decode(&b, MAX).is_err());
        }

        #[test]
        fn filter_matches_reference_within_memory(start in 0u64..1000, steps in proptest::collection::vec(-20i64..20, 1..200)) {
            // Walks stay within 20 of the newest, inside the 64-number memory.
            let mut seqs = vec![start + 100];
            for d in steps {
                let newest = *seqs.iter().max().unwrap_or(&0);
                seqs.push(newest.saturating_add_signed(d));
            }
            let mut f = SeqFilter::new();
            let got: Vec<_> = seqs.iter().map(|&s| f.check(s)).collect();
            prop_assert_eq!(got, reference_verdicts(&seqs));
        }
    }
}
