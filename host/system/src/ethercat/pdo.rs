//! The hand's process data (Fast Reactive Grasping section III-A: the MCU reports the in-hand results to the
//! control PC at 1 kHz instead of streaming images).
//!
//! Inputs (hand -> PC, the LRD datagram), 70 bytes, little-endian:
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 2 | hand cycle counter (+1 per EtherCAT cycle; the PC checks it for lost frames) |
//! | 2 | 4 | hand time, us (low 32 bits) |
//! | 6 | 1 | selected object class id (0xff: none) |
//! | 7 | 1 | status bits ([`status`]) |
//! | 8 | 2 | error bits ([`errors`]) |
//! | 10 + 12 f | 12 | finger `f` (thumb, index, middle, ring, little): positive pixels (u16), flags (u8, [`finger`]), age of the value in ms (u8, saturating), frame sequence number (u16), capture time in us (u32, low bits), inference latency in us (u16, saturating) |
//!
//! Outputs (PC -> hand, the LWR datagram), 4 bytes: object class to select (u8), grasp
//! command (u8, [`GraspCommand`]), PC cycle counter (u16).

use serde::Serialize;

pub const FINGERS: usize = 5;
pub const FINGER_NAMES: [&str; FINGERS] = ["thumb", "index", "middle", "ring", "little"];
pub const FINGER_BYTES: usize = 12;
pub const INPUT_HEADER: usize = 10;
pub const INPUT_BYTES: usize = INPUT_HEADER + FINGERS * FINGER_BYTES;
pub const OUTPUT_BYTES: usize = 4;

/// Status bits.
pub mod status {
    /// A class is selected and its weights verified.
    pub const WEIGHTS_READY: u8 = 1 << 0;
    /// The hand is executing a grasp command.
    pub const GRASPING: u8 = 1 << 1;
}

/// Error bits (sticky for one camera period after the event).
pub mod errors {
    /// A weight record failed its check and was retransmitted.
    pub const LINK_RETRANSMIT: u16 = 1 << 0;
    /// An inference was aborted (a record failed every retry).
    pub const LINK_ABORT: u16 = 1 << 1;
    /// The PC asked for an object class the flash does not hold.
    pub const UNKNOWN_OBJECT: u16 = 1 << 2;
    /// A camera frame was dropped.
    pub const FRAME_DROP: u16 = 1 << 3;
    /// An inference exceeded its 19.2 ms budget.
    pub const OVER_BUDGET: u16 = 1 << 4;
}

/// Per-finger flags.
pub mod finger {
    /// Positive pixels >= the hand's detection threshold.
    pub const DETECTED: u8 = 1 << 0;
    /// The value holds a result (cleared until the first inference of the finger).
    pub const VALID: u8 = 1 << 1;
    /// The frame `seq` never arrived (dropped): the count is not a result of that frame.
    pub const DROPPED: u8 = 1 << 2;
    /// The inference of frame `seq` was aborted (link error): no count.
    pub const ABORTED: u8 = 1 << 3;
}

/// One finger's entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FingerData {
    pub positive: u16,
    pub flags: u8,
    pub age_ms: u8,
    pub seq: u16,
    pub capture_us: u32,
    pub latency_us: u16,
}

impl FingerData {
    /// A result of frame `seq` that may be used: valid, not dropped, not aborted.
    pub fn usable(&self) -> bool {
        self.flags & finger::VALID != 0 && self.flags & (finger::DROPPED | finger::ABORTED) == 0
    }
}

/// The inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Inputs {
    pub cycle: u16,
    pub time_us: u32,
    pub class: u8,
    pub status: u8,
    pub errors: u16,
    pub fingers: [FingerData; FINGERS],
}

impl Inputs {
    pub fn to_bytes(&self) -> [u8; INPUT_BYTES] {
        let mut b = [0u8; INPUT_BYTES];
        b[0..2].copy_from_slice(&self.cycle.to_le_bytes());
        b[2..6].copy_from_slice(&self.time_us.to_le_bytes());
        b[6] = self.class;
        b[7] = self.status;
        b[8..10].copy_from_slice(&self.errors.to_le_bytes());
        for (f, d) in self.fingers.iter().enumerate() {
            let o = INPUT_HEADER + f * FINGER_BYTES;
            b[o..o + 2].copy_from_slice(&d.positive.to_le_bytes());
            b[o + 2] = d.flags;
            b[o + 3] = d.age_ms;
            b[o + 4..o + 6].copy_from_slice(&d.seq.to_le_bytes());
            b[o + 6..o + 10].copy_from_slice(&d.capture_us.to_le_bytes());
            b[o + 10..o + 12].copy_from_slice(&d.latency_us.to_le_bytes());
        }
        b
    }

    /// Parse exactly [`INPUT_BYTES`] bytes (`None` for any other length).
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != INPUT_BYTES {
            return None;
        }
        let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]);
        let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let mut fingers = [FingerData::default(); FINGERS];
        for (f, d) in fingers.iter_mut().enumerate() {
            let o = INPUT_HEADER + f * FINGER_BYTES;
            *d = FingerData {
                positive: u16_at(o),
                flags: b[o + 2],
                age_ms: b[o + 3],
                seq: u16_at(o + 4),
                capture_us: u32_at(o + 6),
                latency_us: u16_at(o + 10),
            };
        }
        Some(Self {
            cycle: u16_at(0),
            time_us: u32_at(2),
            class: b[6],
            status: b[7],
            errors: u16_at(8),
            fingers,
        })
    }
}

/// What the PC asks the hand to do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspCommand {
    #[default]
    Hold,
    /// Close thumb and index fast (ruler catch).
    Catch,
    /// Close all fingers (power grasp of the drill).
    Power,
    /// Thumb-index pinch, the other fingers open (pencil).
    Pinch,
    /// Open all fingers.
    Open,
}

impl GraspCommand {
    pub fn code(self) -> u8 {
        match self {
            GraspCommand::Hold => 0,
            GraspCommand::Catch => 1,
            GraspCommand::Power => 2,
            GraspCommand::Pinch => 3,
            GraspCommand::Open => 4,
        }
    }

    pub fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            0 => GraspCommand::Hold,
            1 => GraspCommand::Catch,
            2 => GraspCommand::Power,
            3 => GraspCommand::Pinch,
            4 => GraspCommand::Open,
            _ => return None,
        })
    }
}

/// The outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Outputs {
    pub class: u8,
    pub command: GraspCommand,
    pub cycle: u16,
}

impl Outputs {
    pub fn to_bytes(&self) -> [u8; OUTPUT_BYTES] {
        let c = self.cycle.to_le_bytes();
        [self.class, self.command.code(), c[0], c[1]]
    }

    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        if b.len() != OUTPUT_BYTES {
            return None;
        }
        Some(Self {
            class: b[0],
            command: GraspCommand::from_code(b[1])?,
            cycle: u16::from_le_bytes([b[2], b[3]]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let mut i = Inputs {
            cycle: 65_535,
            time_us: 123_456_789,
            class: 2,
            status: status::WEIGHTS_READY,
            errors: errors::FRAME_DROP | errors::LINK_ABORT,
            ..Default::default()
        };
        for (f, d) in i.fingers.iter_mut().enumerate() {
            *d = FingerData {
                positive: 1000 + f as u16,
                flags: finger::VALID | finger::DETECTED,
                age_ms: 40 + f as u8,
                seq: 9,
                capture_us: 77 + f as u32,
                latency_us: 5_464 * (f as u16 + 1),
            };
        }
        assert_eq!(Inputs::from_bytes(&i.to_bytes()), Some(i));
        assert_eq!(Inputs::from_bytes(&i.to_bytes()[1..]), None);
        let o = Outputs {
            class: 1,
            command: GraspCommand::Pinch,
            cycle: 300,
        };
        assert_eq!(Outputs::from_bytes(&o.to_bytes()), Some(o));
        assert_eq!(Outputs::from_bytes(&[0, 9, 0, 0]), None);
    }
}
