//! The kinematic hand: joint angles, their limits, bone lengths and the forward kinematics that
//! turn a pose into the 21 keypoints of MediaPipe's hand model (docs/teleop/core.md section 1.1).
//!
//! Frames. The *hand frame* has its origin at the wrist keypoint, +y along the middle
//! metacarpal toward the fingers, +z out of the palm (palmar) and +x toward the thumb for a
//! right hand. Flexion turns a bone toward +z, positive abduction turns a finger toward the
//! thumb side. The *forearm frame* is the hand frame at zero wrist angles; the wrist rotates the
//! hand about the forearm's long axis (+y, right-hand rule: pronation of a right hand) and then
//! flexes it about the rotated x axis (positive = palmar flexion). A left hand is the mirror
//! image of the right one (x negated in the forearm frame).

use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// The number of keypoints of MediaPipe's hand model.
pub const KEYPOINTS: usize = 21;

/// Which hand the operator uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// The other hand.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// The five digits in MediaPipe's order (thumb first).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Digit {
    Thumb,
    Index,
    Middle,
    Ring,
    Little,
}

impl Digit {
    pub const ALL: [Digit; 5] = [
        Digit::Thumb,
        Digit::Index,
        Digit::Middle,
        Digit::Ring,
        Digit::Little,
    ];

    /// The keypoint indices of this digit from base to tip (thumb: CMC, MCP, IP, TIP; fingers:
    /// MCP, PIP, DIP, TIP).
    pub fn keypoints(self) -> [usize; 4] {
        let b = 1 + 4 * self as usize;
        [b, b + 1, b + 2, b + 3]
    }
}

/// One long finger's joints, radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FingerJoints {
    /// Metacarpophalangeal flexion.
    pub mcp_flex: f64,
    /// Metacarpophalangeal abduction, positive toward the thumb.
    pub mcp_abd: f64,
    /// Proximal interphalangeal flexion.
    pub pip: f64,
    /// Distal interphalangeal flexion.
    pub dip: f64,
}

/// The thumb's joints, radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ThumbJoints {
    /// Carpometacarpal flexion: the metacarpal turns across the palm toward the little finger.
    pub cmc_flex: f64,
    /// Carpometacarpal (palmar) abduction: the metacarpal leaves the palm plane.
    pub cmc_abd: f64,
    /// Metacarpophalangeal flexion.
    pub mcp: f64,
    /// Interphalangeal flexion.
    pub ip: f64,
}

/// The wrist's joints, radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WristJoints {
    /// Pronation (+) and supination (-) about the forearm axis; 0 = palm facing the camera.
    pub rotation: f64,
    /// Palmar flexion (+) and extension (-).
    pub flexion: f64,
}

/// Every joint angle of the hand, radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointAngles {
    pub thumb: ThumbJoints,
    pub index: FingerJoints,
    pub middle: FingerJoints,
    pub ring: FingerJoints,
    pub little: FingerJoints,
    pub wrist: WristJoints,
}

/// The number of joint angles of [`JointAngles`] (4 thumb, 4 x 4 fingers, 2 wrist).
pub const JOINTS: usize = 22;

/// The motion group of each entry of [`JointAngles::to_array`]: 0 thumb, 1-4 index to little,
/// 5 wrist. Each group has its own onset offset.
pub const JOINT_GROUP: [usize; JOINTS] = [
    0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5,
];

impl JointAngles {
    /// The angles as a flat array: thumb (cmc_flex, cmc_abd, mcp, ip), then index, middle, ring
    /// and little (mcp_flex, mcp_abd, pip, dip), then wrist (rotation, flexion).
    pub fn to_array(&self) -> [f64; JOINTS] {
        let t = &self.thumb;
        let mut a = [0.0; JOINTS];
        a[..4].copy_from_slice(&[t.cmc_flex, t.cmc_abd, t.mcp, t.ip]);
        for (i, f) in self.fingers().iter().enumerate() {
            a[4 + 4 * i..8 + 4 * i].copy_from_slice(&[f.mcp_flex, f.mcp_abd, f.pip, f.dip]);
        }
        a[20] = self.wrist.rotation;
        a[21] = self.wrist.flexion;
        a
    }

    /// The inverse of [`JointAngles::to_array`].
    pub fn from_array(a: &[f64; JOINTS]) -> JointAngles {
        let finger = |i: usize| FingerJoints {
            mcp_flex: a[4 + 4 * i],
            mcp_abd: a[5 + 4 * i],
            pip: a[6 + 4 * i],
            dip: a[7 + 4 * i],
        };
        JointAngles {
            thumb: ThumbJoints {
                cmc_flex: a[0],
                cmc_abd: a[1],
                mcp: a[2],
                ip: a[3],
            },
            index: finger(0),
            middle: finger(1),
            ring: finger(2),
            little: finger(3),
            wrist: WristJoints {
                rotation: a[20],
                flexion: a[21],
            },
        }
    }

    /// The four long fingers, index to little.
    pub fn fingers(&self) -> [FingerJoints; 4] {
        [self.index, self.middle, self.ring, self.little]
    }

    /// The same pose with every angle clamped into [`LIMITS_DEG`].
    pub fn clamped(&self) -> JointAngles {
        let mut a = self.to_array();
        for (v, [lo, hi]) in a.iter_mut().zip(LIMITS_DEG) {
            *v = v.clamp(lo.to_radians(), hi.to_radians());
        }
        JointAngles::from_array(&a)
    }
}

/// The name of each entry of [`JointAngles::to_array`] as written in scripts.
pub const JOINT_NAMES: [&str; JOINTS] = [
    "thumb.cmc_flex",
    "thumb.cmc_abd",
    "thumb.mcp",
    "thumb.ip",
    "index.mcp",
    "index.abd",
    "index.pip",
    "index.dip",
    "middle.mcp",
    "middle.abd",
    "middle.pip",
    "middle.dip",
    "ring.mcp",
    "ring.abd",
    "ring.pip",
    "ring.dip",
    "little.mcp",
    "little.abd",
    "little.pip",
    "little.dip",
    "wrist.rotation",
    "wrist.flexion",
];

const FINGER_LIMITS: [[f64; 2]; 4] = [
    // MCP flexion: the human index finger's 78 deg range of the MediaPipe-to-uHand paper,
    // Table 1, for all four long fingers (the paper treats them as alike).
    [0.0, 78.0],
    [-15.0, 15.0],
    // PIP and DIP: Table 1 of the same paper.
    [0.0, 105.0],
    [0.0, 98.0],
];

/// The range of each entry of [`JointAngles::to_array`], degrees (docs/teleop/core.md
/// section 1.1; the thumb's ranges are an assumption from common goniometry).
pub const LIMITS_DEG: [[f64; 2]; JOINTS] = [
    [0.0, 45.0],
    [0.0, 60.0],
    [0.0, 55.0],
    [0.0, 80.0],
    FINGER_LIMITS[0],
    FINGER_LIMITS[1],
    FINGER_LIMITS[2],
    FINGER_LIMITS[3],
    FINGER_LIMITS[0],
    FINGER_LIMITS[1],
    FINGER_LIMITS[2],
    FINGER_LIMITS[3],
    FINGER_LIMITS[0],
    FINGER_LIMITS[1],
    FINGER_LIMITS[2],
    FINGER_LIMITS[3],
    FINGER_LIMITS[0],
    FINGER_LIMITS[1],
    FINGER_LIMITS[2],
    FINGER_LIMITS[3],
    [-90.0, 90.0],
    [-60.0, 60.0],
];

/// Phalanx lengths of the index finger, proximal, middle, distal, mm (the MediaPipe-to-uHand
/// paper, Table 1, human index finger).
pub const INDEX_PHALANGES_MM: [f64; 3] = [43.0, 26.0, 23.0];

/// Length of each long finger relative to the index finger (index, middle, ring, little).
pub const FINGER_SCALE: [f64; 4] = [1.0, 1.07, 1.0, 0.80];

/// Thumb metacarpal, proximal and distal phalanx, mm.
pub const THUMB_BONES_MM: [f64; 3] = [46.0, 32.0, 27.0];

/// The MCP joints of index, middle, ring and little finger in the hand frame at scale 1, mm
/// (palm flat: z = 0).
pub const MCP_MM: [[f64; 3]; 4] = [
    [24.0, 88.0, 0.0],
    [4.0, 92.0, 0.0],
    [-14.0, 87.0, 0.0],
    [-30.0, 79.0, 0.0],
];

/// The direction of each long finger at zero abduction, degrees from +y toward the thumb.
pub const RAY_DEG: [f64; 4] = [6.0, 0.0, -5.0, -11.0];

/// The thumb's CMC joint in the hand frame at scale 1, mm.
pub const THUMB_CMC_MM: [f64; 3] = [22.0, 28.0, 8.0];

/// The thumb metacarpal's rest direction, degrees from +y toward the thumb side.
pub const THUMB_SPREAD_DEG: f64 = 40.0;
/// The thumb metacarpal's rest tilt out of the palm plane, degrees.
pub const THUMB_TILT_DEG: f64 = 10.0;
/// The thumb's axial rotation: its flexion plane turned from the palm normal toward the little
/// finger, degrees (the thumb opposes the fingers rather than folding flat).
pub const THUMB_TWIST_DEG: f64 = 50.0;

/// The fingertip pad centre: along the distal phalanx (fraction of its length) and palmar of
/// its axis (fraction of its length).
pub const PAD_ALONG: f64 = 0.6;
pub const PAD_PALMAR: f64 = 0.22;

/// The bones of the hand as keypoint pairs (MediaPipe's connections without the palm's).
pub const BONES: [[usize; 2]; 20] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 4],
    [0, 5],
    [5, 6],
    [6, 7],
    [7, 8],
    [0, 9],
    [9, 10],
    [10, 11],
    [11, 12],
    [0, 13],
    [13, 14],
    [14, 15],
    [15, 16],
    [0, 17],
    [17, 18],
    [18, 19],
    [19, 20],
];

/// A subject's hand: size and side. The pose-to-keypoint map of the operator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandGeometry {
    scale: f64,
    side: Side,
}

/// The points of one hand pose in the forearm frame, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct HandPoints {
    /// The 21 keypoints in MediaPipe's order.
    pub keypoints: [Vector3<f64>; KEYPOINTS],
    /// The fingertip pad centres, thumb to little.
    pub pads: [Vector3<f64>; 5],
    /// The palm's outward normal (unit).
    pub palm_normal: Vector3<f64>,
}

impl HandGeometry {
    /// `scale` multiplies every length; the caller ([`crate::operator::Profile`]) has checked it.
    pub(crate) fn new(scale: f64, side: Side) -> HandGeometry {
        HandGeometry { scale, side }
    }

    pub fn scale(&self) -> f64 {
        self.scale
    }

    pub fn side(&self) -> Side {
        self.side
    }

    /// Length of each bone of [`BONES`] in metres: fixed by the subject, whatever the pose.
    pub fn bone_lengths(&self) -> [f64; 20] {
        let s = self.scale / 1000.0;
        let mut out = [0.0; 20];
        let cmc = Vector3::from(THUMB_CMC_MM);
        out[0] = cmc.norm() * s;
        out[1..4].copy_from_slice(&THUMB_BONES_MM.map(|l| l * s));
        for f in 0..4 {
            let k = 4 + 4 * f;
            out[k] = Vector3::from(MCP_MM[f]).norm() * s;
            for (j, l) in INDEX_PHALANGES_MM.iter().enumerate() {
                out[k + 1 + j] = l * FINGER_SCALE[f] * s;
            }
        }
        out
    }

    /// The keypoints, pads and palm normal of `joints` in the forearm frame, metres.
    pub fn points(&self, joints: &JointAngles) -> HandPoints {
        let s = self.scale / 1000.0;
        let rx = |a: f64| Rotation3::from_axis_angle(&Vector3::x_axis(), a);
        let ry = |a: f64| Rotation3::from_axis_angle(&Vector3::y_axis(), a);
        let rz = |a: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), a);
        let along = |r: &Rotation3<f64>, len: f64| r * Vector3::new(0.0, len, 0.0);
        let pad =
            |r: &Rotation3<f64>, len: f64| r * Vector3::new(0.0, PAD_ALONG * len, PAD_PALMAR * len);

        let mut kp = [Vector3::zeros(); KEYPOINTS];
        let mut pads = [Vector3::zeros(); 5];

        let t = &joints.thumb;
        let r1 = rz((-THUMB_SPREAD_DEG).to_radians() + t.cmc_flex)
            * rx(THUMB_TILT_DEG.to_radians() + t.cmc_abd)
            * ry((-THUMB_TWIST_DEG).to_radians());
        let [mc, pp, dp] = THUMB_BONES_MM.map(|l| l * s);
        kp[1] = Vector3::from(THUMB_CMC_MM) * s;
        kp[2] = kp[1] + along(&r1, mc);
        let r2 = r1 * rx(t.mcp);
        kp[3] = kp[2] + along(&r2, pp);
        let r3 = r2 * rx(t.ip);
        kp[4] = kp[3] + along(&r3, dp);
        pads[0] = kp[3] + pad(&r3, dp);

        for (f, fj) in joints.fingers().iter().enumerate() {
            let [pp, mp, dp] = INDEX_PHALANGES_MM.map(|l| l * FINGER_SCALE[f] * s);
            let b = 5 + 4 * f;
            kp[b] = Vector3::from(MCP_MM[f]) * s;
            let r1 = rz(-(RAY_DEG[f].to_radians() + fj.mcp_abd)) * rx(fj.mcp_flex);
            kp[b + 1] = kp[b] + along(&r1, pp);
            let r2 = r1 * rx(fj.pip);
            kp[b + 2] = kp[b + 1] + along(&r2, mp);
            let r3 = r2 * rx(fj.dip);
            kp[b + 3] = kp[b + 2] + along(&r3, dp);
            pads[f + 1] = kp[b + 2] + pad(&r3, dp);
        }

        let wrist = ry(joints.wrist.rotation) * rx(joints.wrist.flexion);
        let mirror = |v: Vector3<f64>| match self.side {
            Side::Right => v,
            Side::Left => Vector3::new(-v.x, v.y, v.z),
        };
        HandPoints {
            keypoints: kp.map(|p| mirror(wrist * p)),
            pads: pads.map(|p| mirror(wrist * p)),
            palm_normal: mirror(wrist * Vector3::z()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_round_trip_and_names_line_up() {
        let a: [f64; JOINTS] = std::array::from_fn(|i| i as f64 * 0.01);
        assert_eq!(JointAngles::from_array(&a).to_array(), a);
        let j = JointAngles::from_array(&a);
        assert_eq!(j.ring.pip, a[14]);
        assert_eq!(JOINT_NAMES[14], "ring.pip");
        assert_eq!(JOINT_GROUP[14], 3);
        assert_eq!(j.wrist.flexion, a[21]);
    }

    #[test]
    fn open_right_hand_points_up_with_thumb_radial() {
        let g = HandGeometry::new(1.0, Side::Right);
        let p = g.points(&JointAngles::default());
        // Middle fingertip straight up the y axis: 92 mm palm plus 1.07 x 92 mm of finger.
        let tip = p.keypoints[12];
        assert!((tip.y - (0.092 + 1.07 * 0.092)).abs() < 1e-12, "{tip}");
        assert!(tip.z.abs() < 1e-12);
        assert!(p.keypoints[4].x > 0.05, "thumb tip on the radial side");
        assert!((p.palm_normal - Vector3::z()).norm() < 1e-12);
        let left = HandGeometry::new(1.0, Side::Left).points(&JointAngles::default());
        assert!((left.keypoints[4].x + p.keypoints[4].x).abs() < 1e-12);
    }

    #[test]
    fn flexion_moves_toward_the_palm_side() {
        let g = HandGeometry::new(1.0, Side::Right);
        let mut j = JointAngles::default();
        j.index.mcp_flex = 90f64.to_radians();
        let p = g.points(&j);
        // A right-angle MCP: the proximal phalanx points palmar (+z), 43 mm long.
        let d = p.keypoints[6] - p.keypoints[5];
        assert!((d - Vector3::new(0.0, 0.0, 0.043)).norm() < 1e-9, "{d}");
        // Fingertip pad is palmar of the tip's bone axis and proximal of the tip.
        let open = g.points(&JointAngles::default());
        assert!(open.pads[1].z > 0.0 && open.pads[1].y < open.keypoints[8].y);
    }

    proptest::proptest! {
        /// The middle finger (ray 0 deg) without abduction is a planar chain in the y-z plane:
        /// tip = MCP + sum of L_k (0, cos phi_k, sin phi_k) with phi_k the summed flexions.
        #[test]
        fn middle_finger_matches_the_planar_closed_form(
            mcp in 0.0f64..1.36, pip in 0.0f64..1.83, dip in 0.0f64..1.71, scale in 0.85f64..1.15,
        ) {
            let g = HandGeometry::new(scale, Side::Right);
            let j = JointAngles {
                middle: FingerJoints { mcp_flex: mcp, mcp_abd: 0.0, pip, dip },
                ..Default::default()
            };
            let p = g.points(&j);
            let l = INDEX_PHALANGES_MM.map(|x| x * FINGER_SCALE[1] * scale / 1000.0);
            let base = Vector3::from(MCP_MM[1]) * scale / 1000.0;
            let (p1, p2, p3) = (mcp, mcp + pip, mcp + pip + dip);
            let want = base
                + Vector3::new(0.0, l[0] * p1.cos(), l[0] * p1.sin())
                + Vector3::new(0.0, l[1] * p2.cos(), l[1] * p2.sin())
                + Vector3::new(0.0, l[2] * p3.cos(), l[2] * p3.sin());
            proptest::prop_assert!((p.keypoints[12] - want).norm() < 1e-12);
        }
    }

    #[test]
    fn pronation_turns_the_palm_about_the_forearm_axis() {
        let g = HandGeometry::new(1.0, Side::Right);
        let mut j = JointAngles::default();
        j.wrist.rotation = 90f64.to_radians();
        let p = g.points(&j);
        // Ry(+90 deg) takes +z to +x.
        assert!((p.palm_normal - Vector3::x()).norm() < 1e-12);
    }
}
