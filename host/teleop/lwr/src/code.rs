//! The values that cross from the camera PC to the robot PC: the five flexion bits, the phase of
//! the command logic, the selected workspace quadrant and grasp (arm-and-hand paper, Sec. III-C
//! and III-D; `docs/teleop/lwr.md` section 1). The command logic that produces them and the
//! datagram that carries them live in their own modules; this one only defines the vocabulary,
//! so that both sides speak it.

use serde::{Deserialize, Serialize};

/// The fingers in the order of the flexion code: thumb, index, middle, ring, little.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Finger {
    Thumb,
    Index,
    Middle,
    Ring,
    Little,
}

impl Finger {
    /// The five fingers in code order.
    pub const ALL: [Finger; 5] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Ring,
        Finger::Little,
    ];

    /// Position of the finger in the code (thumb 0 .. little 4).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The paper's "binary string of five elements": bit `f` set means finger `f` is flexed.
/// Bit 0 is the thumb, bit 4 the little finger; the upper three bits are always clear.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FlexBits(u8);

impl FlexBits {
    /// All fingers extended (the open hand, `00000`).
    pub const OPEN: FlexBits = FlexBits(0);

    /// From one flag per finger, thumb first.
    pub fn from_flags(flexed: [bool; 5]) -> Self {
        FlexBits(
            flexed
                .iter()
                .enumerate()
                .fold(0, |bits, (i, &f)| bits | (u8::from(f) << i)),
        )
    }

    /// From the wire byte; `None` when a bit above the little finger is set.
    pub fn from_byte(byte: u8) -> Option<Self> {
        (byte & !0x1f == 0).then_some(FlexBits(byte))
    }

    /// The wire byte (bit 0 = thumb).
    pub fn byte(self) -> u8 {
        self.0
    }

    /// Whether `finger` is flexed.
    pub fn flexed(self, finger: Finger) -> bool {
        self.0 & (1 << finger.index()) != 0
    }

    /// One flag per finger, thumb first.
    pub fn flags(self) -> [bool; 5] {
        Finger::ALL.map(|f| self.flexed(f))
    }

    /// The code as the paper writes it, thumb first: `"11000"` is thumb and index flexed.
    pub fn code(self) -> String {
        self.flags()
            .iter()
            .map(|&f| if f { '1' } else { '0' })
            .collect()
    }
}

/// One of the four workspace sectors the first joint's +-170 deg range is divided into, selected
/// by flexing a single finger (index 1, middle 2, ring 3, little 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Quadrant(u8);

impl Quadrant {
    /// Quadrant `n` in 1..=4, `None` otherwise.
    pub fn new(n: u8) -> Option<Self> {
        (1..=4).contains(&n).then_some(Quadrant(n))
    }

    /// The quadrant number, 1..=4.
    pub fn number(self) -> u8 {
        self.0
    }

    /// The quadrant a single-finger code selects, if the code is one.
    pub fn from_code(bits: FlexBits) -> Option<Self> {
        match bits.byte() {
            0b00010 => Some(Quadrant(1)),
            0b00100 => Some(Quadrant(2)),
            0b01000 => Some(Quadrant(3)),
            0b10000 => Some(Quadrant(4)),
            _ => None,
        }
    }
}

/// The three grasps of the grasp database.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspType {
    /// Thumb and index flexed (`11000`).
    Pinch,
    /// Thumb, index and middle flexed (`11100`).
    Tripod,
    /// All five flexed (`11111`).
    Power,
}

impl GraspType {
    /// The three grasps.
    pub const ALL: [GraspType; 3] = [GraspType::Pinch, GraspType::Tripod, GraspType::Power];

    /// The grasp a code selects, if the code is one.
    pub fn from_code(bits: FlexBits) -> Option<Self> {
        match bits.byte() {
            0b00011 => Some(GraspType::Pinch),
            0b00111 => Some(GraspType::Tripod),
            0b11111 => Some(GraspType::Power),
            _ => None,
        }
    }

    /// The wire byte (1 pinch, 2 tripod, 3 power; 0 is "no grasp").
    pub fn byte(self) -> u8 {
        match self {
            GraspType::Pinch => 1,
            GraspType::Tripod => 2,
            GraspType::Power => 3,
        }
    }

    /// From the wire byte: `Ok(None)` for 0, `Err(byte)` for an unknown value.
    pub fn from_byte(byte: u8) -> Result<Option<Self>, u8> {
        match byte {
            0 => Ok(None),
            1 => Ok(Some(GraspType::Pinch)),
            2 => Ok(Some(GraspType::Tripod)),
            3 => Ok(Some(GraspType::Power)),
            other => Err(other),
        }
    }

    /// Lower-case name (`pinch`, `tripod`, `power`).
    pub fn name(self) -> &'static str {
        match self {
            GraspType::Pinch => "pinch",
            GraspType::Tripod => "tripod",
            GraspType::Power => "power",
        }
    }
}

/// The phases of the command logic: calibration, waiting for a quadrant, reaching in a quadrant,
/// closing a grasp, holding it, and releasing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Calib,
    Idle,
    Reach,
    Grasp,
    Hold,
    Release,
}

impl Phase {
    /// Every phase, in wire order.
    pub const ALL: [Phase; 6] = [
        Phase::Calib,
        Phase::Idle,
        Phase::Reach,
        Phase::Grasp,
        Phase::Hold,
        Phase::Release,
    ];

    /// The wire byte (0 calib .. 5 release).
    pub fn byte(self) -> u8 {
        self as u8
    }

    /// From the wire byte; `None` for an unknown value.
    pub fn from_byte(byte: u8) -> Option<Self> {
        Phase::ALL.get(usize::from(byte)).copied()
    }
}

/// What the camera PC tells the robot PC once per camera frame: the plain content of the
/// datagram, without its framing (sequence, timestamp, checksum).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraCommand {
    pub phase: Phase,
    /// Set from the moment a quadrant is confirmed until the return to idle.
    pub quadrant: Option<Quadrant>,
    /// Set from the moment a grasp is confirmed until its release ends.
    pub grasp: Option<GraspType>,
    pub flex: FlexBits,
    /// The wrist marker in the camera frame (metres); `None` when it is not seen this frame
    /// (the robot holds its last target).
    pub wrist_m: Option<[f32; 3]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_select_quadrants_and_grasps_as_the_paper_lists_them() {
        let code = |s: &str| {
            let flags: Vec<bool> = s.chars().map(|c| c == '1').collect();
            FlexBits::from_flags(flags.try_into().unwrap())
        };
        assert_eq!(
            Quadrant::from_code(code("01000")).map(Quadrant::number),
            Some(1)
        );
        assert_eq!(
            Quadrant::from_code(code("00100")).map(Quadrant::number),
            Some(2)
        );
        assert_eq!(
            Quadrant::from_code(code("00010")).map(Quadrant::number),
            Some(3)
        );
        assert_eq!(
            Quadrant::from_code(code("00001")).map(Quadrant::number),
            Some(4)
        );
        assert_eq!(Quadrant::from_code(code("10000")), None);
        assert_eq!(GraspType::from_code(code("11000")), Some(GraspType::Pinch));
        assert_eq!(GraspType::from_code(code("11100")), Some(GraspType::Tripod));
        assert_eq!(GraspType::from_code(code("11111")), Some(GraspType::Power));
        assert_eq!(GraspType::from_code(code("11110")), None);
        assert_eq!(code("11010").code(), "11010");
    }

    #[test]
    fn wire_bytes_round_trip_and_reject_unknown_values() {
        for byte in 0..=u8::MAX {
            match FlexBits::from_byte(byte) {
                Some(bits) => assert_eq!(bits.byte(), byte),
                None => assert!(byte > 0x1f),
            }
            match Phase::from_byte(byte) {
                Some(phase) => assert_eq!(phase.byte(), byte),
                None => assert!(byte >= 6),
            }
            match GraspType::from_byte(byte) {
                Ok(Some(grasp)) => assert_eq!(grasp.byte(), byte),
                Ok(None) => assert_eq!(byte, 0),
                Err(b) => assert!(b >= 4),
            }
        }
    }
}
