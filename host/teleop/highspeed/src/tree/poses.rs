//! The operator's hand poses of the three grasp classes (high-speed hand paper, Sec. 4.2:
//! power = "all four fingers, and not the thumb, move in the same way and tend to face the
//! thumb"; precision = "the positions of the thumb and index finger tend to separate from those
//! of the little finger and ring finger"; non-grasp = fingers extended), as distributions over
//! the core operator's joint angles (`docs/teleop/highspeed.md` section 5.3).
//!
//! Each class has a nominal pose (degrees, the operator's joint conventions) that a closure
//! factor scales, and a per-joint jitter; every number here is an *assumption* chosen once so
//! that the three classes overlap about as much as the paper's 0.94 accuracy implies.

use inhand_rng::Rng;
use inhand_teleop::operator::JointAngles;
use inhand_teleop::operator::hand::{FingerJoints, JOINTS, ThumbJoints, WristJoints};

use crate::points::GraspLabel;

/// A class's pose distribution: `nominal * c + jitter`, c uniform in `closure`, the jitter
/// normal with `jitter_deg` per joint; the wrist gets its own uniform jitter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseModel {
    /// Degrees: thumb cmc_flex, cmc_abd, mcp, ip; then index, middle, ring, little as mcp,
    /// abd, pip, dip (the flat order of the operator's joint array, without the wrist).
    pub nominal_deg: [f64; 20],
    pub closure: [f64; 2],
    pub jitter_deg: f64,
}

/// Wrist rotation and flexion jitter, degrees (uniform, +-).
pub const WRIST_JITTER_DEG: f64 = 10.0;

const fn finger(mcp: f64, abd: f64, pip: f64, dip: f64) -> [f64; 4] {
    [mcp, abd, pip, dip]
}

const fn pose(thumb: [f64; 4], f: [[f64; 4]; 4]) -> [f64; 20] {
    [
        thumb[0], thumb[1], thumb[2], thumb[3], f[0][0], f[0][1], f[0][2], f[0][3], f[1][0],
        f[1][1], f[1][2], f[1][3], f[2][0], f[2][1], f[2][2], f[2][3], f[3][0], f[3][1], f[3][2],
        f[3][3],
    ]
}

/// The class models.
pub fn model(label: GraspLabel) -> PoseModel {
    match label {
        // Extended, loosely relaxed, fingers a little spread.
        GraspLabel::NonGrasp => PoseModel {
            nominal_deg: pose(
                [10.0, 15.0, 10.0, 10.0],
                [
                    finger(15.0, 6.0, 15.0, 10.0),
                    finger(15.0, 0.0, 15.0, 10.0),
                    finger(15.0, -5.0, 15.0, 10.0),
                    finger(15.0, -8.0, 15.0, 10.0),
                ],
            ),
            closure: [0.0, 1.6],
            jitter_deg: 6.0,
        },
        // The four fingers flex together toward the thumb, which closes across them.
        GraspLabel::Power => PoseModel {
            nominal_deg: pose(
                [35.0, 35.0, 35.0, 35.0],
                [
                    finger(55.0, -3.0, 75.0, 45.0),
                    finger(55.0, 0.0, 75.0, 45.0),
                    finger(55.0, 3.0, 75.0, 45.0),
                    finger(55.0, 5.0, 75.0, 45.0),
                ],
            ),
            closure: [0.45, 1.25],
            jitter_deg: 8.0,
        },
        // Thumb and index (with the middle) pinch; ring and little stay out.
        GraspLabel::Precision => PoseModel {
            nominal_deg: pose(
                [30.0, 50.0, 25.0, 20.0],
                [
                    finger(45.0, 3.0, 50.0, 30.0),
                    finger(30.0, 0.0, 35.0, 20.0),
                    finger(12.0, -6.0, 12.0, 8.0),
                    finger(8.0, -10.0, 8.0, 5.0),
                ],
            ),
            closure: [0.5, 1.3],
            jitter_deg: 8.0,
        },
    }
}

impl PoseModel {
    /// The pose at closure `c` without jitter (c = 1: the nominal pose), wrist straight.
    pub fn at(&self, c: f64) -> JointAngles {
        let mut a = [0.0; JOINTS];
        for (i, v) in self.nominal_deg.iter().enumerate() {
            a[i] = (v * c).to_radians();
        }
        JointAngles::from_array(&a).clamped()
    }

    /// One random pose of the class.
    pub fn sample(&self, rng: &mut Rng) -> JointAngles {
        let c = rng.range_f64(self.closure[0], self.closure[1]);
        let mut a = [0.0; JOINTS];
        for (i, v) in self.nominal_deg.iter().enumerate() {
            a[i] = (v * c + self.jitter_deg * rng.normal_f64()).to_radians();
        }
        a[20] = rng
            .range_f64(-WRIST_JITTER_DEG, WRIST_JITTER_DEG)
            .to_radians();
        a[21] = rng
            .range_f64(-WRIST_JITTER_DEG, WRIST_JITTER_DEG)
            .to_radians();
        JointAngles::from_array(&a).clamped()
    }
}

/// The fully open hand (every joint 0): the calibration pose.
pub fn open_hand() -> JointAngles {
    JointAngles {
        thumb: ThumbJoints::default(),
        index: FingerJoints::default(),
        middle: FingerJoints::default(),
        ring: FingerJoints::default(),
        little: FingerJoints::default(),
        wrist: WristJoints::default(),
    }
}
