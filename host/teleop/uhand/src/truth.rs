//! Ground truth for the pipeline's errors (`docs/teleop/uhand.md` section 7.3). The
//! MediaPipe-to-uHand paper (Sec. 5, Table 3) compares the servo angle the robot reaches with the
//! angle computed from the human hand, in servo space (0-180 degrees). Here the human's angle is
//! the same mapping (features, the user's calibration, the channels) applied to the synthetic
//! operator's noise-free keypoints, with no filter: `s_truth`. The operator's joint angles give a
//! second, joint-space reference the paper could not measure.

use inhand_teleop::operator::hand::LIMITS_DEG;
use inhand_teleop::operator::{HandTruth, JointAngles};

use crate::CHANNELS;
use crate::calibration::Calibration;
use crate::features::{FeatureError, Features, Points};
use crate::mapping::{Channels, MapMode, ServoAngle, pose, servo_angles};

/// The noise-free landmarks of a truth in the pixel scale of [`crate::features::to_pixels`]:
/// the projected keypoints and MediaPipe's wrist-relative depth `(z - z_wrist) f / z_wrist`,
/// `f` the camera's focal length in pixels (as the synthetic source makes them).
pub fn truth_points(truth: &HandTruth, focal_px: f64) -> Points {
    let z0 = truth.keypoints[0][2];
    std::array::from_fn(|i| {
        let [u, v] = truth.pixels[i];
        [u, v, (truth.keypoints[i][2] - z0) * focal_px / z0]
    })
}

/// The mapping on noise-free landmarks: the human's servo angles.
#[derive(Clone, Debug)]
pub struct TruthMap {
    calibration: Calibration,
    channels: Channels,
    map: MapMode,
    focal_px: f64,
}

impl TruthMap {
    pub fn new(calibration: Calibration, channels: Channels, map: MapMode, focal_px: f64) -> Self {
        Self {
            calibration,
            channels,
            map,
            focal_px,
        }
    }

    /// `s_truth` of one instant, degrees.
    pub fn angles(&self, truth: &HandTruth) -> Result<[f64; CHANNELS], FeatureError> {
        let f = Features::measure(&truth_points(truth, self.focal_px))?;
        Ok(
            servo_angles(&pose(&f, &self.calibration, self.map), &self.channels)
                .map(ServoAngle::deg),
        )
    }
}

/// The summed upper limits of each finger's flexion joints in the operator's model (thumb CMC +
/// MCP + IP, the fingers' MCP + PIP + DIP), degrees: the human's full fist.
fn fist_deg(k: usize) -> f64 {
    let joints: [usize; 3] = if k == 0 {
        [0, 2, 3]
    } else {
        [4 * k, 4 * k + 2, 4 * k + 3]
    };
    joints.iter().map(|&j| LIMITS_DEG[j][1]).sum()
}

/// The human's joint-space value of each channel, degrees: each finger's summed flexion (0 =
/// straight) and the wrist's rotation.
pub fn joint_space_human(j: &JointAngles) -> [f64; CHANNELS] {
    let f = j.fingers();
    let flex = |a: f64, b: f64, c: f64| (a + b + c).to_degrees();
    [
        flex(j.thumb.cmc_flex, j.thumb.mcp, j.thumb.ip),
        flex(f[0].mcp_flex, f[0].pip, f[0].dip),
        flex(f[1].mcp_flex, f[1].pip, f[1].dip),
        flex(f[2].mcp_flex, f[2].pip, f[2].dip),
        flex(f[3].mcp_flex, f[3].pip, f[3].dip),
        j.wrist.rotation.to_degrees(),
    ]
}

/// The robot's servo angles in the same joint space: a finger's flexion `1 - n` (n the servo's
/// place in its channel range, 1 = extended) times the human's full fist, and the wrist servo's
/// offset from 90 degrees.
pub fn joint_space_robot(servo_deg: &[f64; CHANNELS], channels: &Channels) -> [f64; CHANNELS] {
    std::array::from_fn(|k| {
        let c = channels.get(k);
        if k == 5 {
            let d = servo_deg[5] - 90.0;
            if c.invert { -d } else { d }
        } else {
            let n = ((servo_deg[k] - c.min_deg) / (c.max_deg - c.min_deg)).clamp(0.0, 1.0);
            let n = if c.invert { 1.0 - n } else { n };
            (1.0 - n) * fist_deg(k)
        }
    })
}
