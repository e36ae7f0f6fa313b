//! The scene the Xtion sees: the core's synthetic operator hand with eleven blue paper markers,
//! moved by the arm-and-hand paper's task (calibration with the open hand, the quadrant code,
//! the reach along the camera's x axis, the grasp code, the hold and the release), in front of a
//! textured wall with blue distractors; ground truth at the motion-capture rate of 60 Hz
//! (arm-and-hand paper, Sec. II and IV; `docs/teleop/lwr.md` section 2).
//!
//! The markers sit on the back of the hand (the camera sees the dorsal side, the fingers tilted
//! toward it by [`HAND_TILT_DEG`]): the wrist, the five MCP knuckles and the five nails. A marker
//! is visible when its normal faces the camera (`n . (-ray) > 0.2`) and no nearer surface covers
//! its centre. The hand geometry and its placement (the attitude about the wrist) are the core's
//! [`Operator`]; the motion script here is the paper's task, interpolated by the core's
//! minimum-jerk profile.

pub mod render;

use inhand_rng::{Rng, mix};
use inhand_teleop::operator::motion::min_jerk;
use inhand_teleop::operator::{Camera, JointAngles, Operator, Profile, Script};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{Frame, Intrinsics, MARKERS};
use crate::code::{FlexBits, GraspType};

pub use render::Renderer;

/// The camera frame rate (the paper's Xtion: 30 fps).
pub const FPS: f64 = 30.0;
/// The motion-capture reference rate (the paper's BTS Smart-D: 60 Hz).
pub const GT_HZ: f64 = 60.0;
/// Frames of one task (30 s at 30 fps; the paper's Fig. 4 spans about 900 frames).
pub const TASK_FRAMES: u32 = 900;
/// The fingers lean toward the camera by this angle, so that the nails stay in view while the
/// PIP joints lead the flexion (*assumption*: the paper does not give the hand's attitude).
pub const HAND_TILT_DEG: f64 = 45.0;
/// Where the wrist starts (camera frame, metres): 0.97 m away, left of the optical axis (the
/// fingertips, leaning toward the camera, are at about 0.85 m).
pub const WRIST_START_M: [f64; 3] = [-0.15, 0.09, 0.97];
/// The reach: a planar move along the camera's x axis (the paper's Sec. IV), metres.
pub const REACH_M: f64 = 0.30;
/// The largest clutter count.
pub const MAX_CLUTTER: u32 = 10;

/// The three tasks; each ends with its grasp code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    Power,
    Pinch,
    Tripod,
}

impl Scenario {
    pub const ALL: [Scenario; 3] = [Scenario::Power, Scenario::Pinch, Scenario::Tripod];

    pub fn grasp(self) -> GraspType {
        match self {
            Scenario::Power => GraspType::Power,
            Scenario::Pinch => GraspType::Pinch,
            Scenario::Tripod => GraspType::Tripod,
        }
    }

    pub fn name(self) -> &'static str {
        self.grasp().name()
    }

    /// `power`, `pinch` or `tripod`.
    pub fn parse(name: &str) -> Option<Scenario> {
        Scenario::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// What the scene is made of.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneConfig {
    pub scenario: Scenario,
    /// Blue distractors besides the hand (static, moving and flickering in turn); with at least
    /// one, a blue ball also crosses in front of the hand twice.
    pub clutter: u32,
    pub seed: u64,
    /// The subject (its size scales the hand); default `adult_m`.
    pub profile: Profile,
}

/// Errors of building a scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("clutter = {0}: at most {MAX_CLUTTER} distractors")]
    Clutter(u32),
    #[error("the operator: {0}")]
    Operator(#[from] inhand_teleop::operator::OperatorError),
}

/// A segment of the motion script: from the previous key to this one.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Key {
    t_s: f64,
    pose: JointAngles,
    wrist_x: f64,
}

/// The task as keys of pose and wrist position, minimum-jerk between consecutive keys; each
/// finger starts its moves late by its own onset offset (so that a grasp passes through
/// transitional codes as a real hand does).
#[derive(Clone, Debug, PartialEq)]
pub struct MotionScript {
    keys: Vec<Key>,
    onset_s: [f64; 5],
}

/// The MCP, PIP, DIP angles (deg) of a long finger at the end of a flexion and on the way (the
/// PIP and DIP lead, the MCP follows).
const FINGER_FLEX_DEG: [f64; 3] = [75.0, 95.0, 65.0];
const FINGER_HOOK_DEG: [f64; 3] = [0.0, 100.0, 80.0];
/// The thumb's CMC flexion, CMC abduction, MCP and IP at the end of a flexion.
const THUMB_FLEX_DEG: [f64; 4] = [20.0, 10.0, 50.0, 78.0];

fn flexed_pose(fingers: [bool; 5], hook: bool) -> JointAngles {
    let mut j = JointAngles::default();
    let r = |d: f64| d.to_radians();
    if fingers[0] {
        let [cf, ca, m, i] = THUMB_FLEX_DEG;
        j.thumb.cmc_flex = r(cf);
        j.thumb.cmc_abd = r(ca);
        j.thumb.mcp = r(m);
        j.thumb.ip = r(i);
    }
    let [m, p, d] = if hook {
        FINGER_HOOK_DEG
    } else {
        FINGER_FLEX_DEG
    };
    for (f, finger) in [&mut j.index, &mut j.middle, &mut j.ring, &mut j.little]
        .into_iter()
        .enumerate()
    {
        if fingers[f + 1] {
            finger.mcp_flex = r(m);
            finger.pip = r(p);
            finger.dip = r(d);
        }
    }
    j
}

/// The ground-truth phase of the task at a time, for `gt_labels.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskPhase {
    Calibration,
    QuadrantCode,
    Wait,
    Reach,
    GraspCode,
    Hold,
    Release,
    Rest,
}

impl TaskPhase {
    pub fn name(self) -> &'static str {
        match self {
            TaskPhase::Calibration => "calibration",
            TaskPhase::QuadrantCode => "quadrant_code",
            TaskPhase::Wait => "wait",
            TaskPhase::Reach => "reach",
            TaskPhase::GraspCode => "grasp_code",
            TaskPhase::Hold => "hold",
            TaskPhase::Release => "release",
            TaskPhase::Rest => "rest",
        }
    }
}

/// The task's times (s): calibration hold, quadrant code (index), wait, reach, grasp code, hold,
/// release, rest.
const T_QUAD: [f64; 4] = [3.0, 4.0, 4.4, 5.6];
const T_QUAD_OPEN: f64 = 6.2;
const T_REACH: [f64; 2] = [10.0, 15.0];
const T_GRASP: [f64; 3] = [15.0, 16.0, 16.5];
const T_HOLD_END: f64 = 20.0;
const T_RELEASE_END: f64 = 20.6;
const T_END: f64 = 30.0;

impl MotionScript {
    /// The paper's task ending in `scenario`'s grasp; onset offsets (0-120 ms) from `seed`.
    pub fn task(scenario: Scenario, seed: u64) -> MotionScript {
        let open = JointAngles::default();
        let quad = [false, true, false, false, false];
        let grasp = match scenario {
            Scenario::Power => [true; 5],
            Scenario::Pinch => [true, true, false, false, false],
            Scenario::Tripod => [true, true, true, false, false],
        };
        let (x0, x1) = (WRIST_START_M[0], WRIST_START_M[0] + REACH_M);
        let k = |t_s, pose, wrist_x| Key { t_s, pose, wrist_x };
        let keys = vec![
            k(0.0, open, x0),
            k(T_QUAD[0], open, x0),
            k(T_QUAD[1], flexed_pose(quad, true), x0),
            k(T_QUAD[2], flexed_pose(quad, false), x0),
            k(T_QUAD[3], flexed_pose(quad, false), x0),
            k(T_QUAD_OPEN, open, x0),
            k(T_REACH[0], open, x0),
            k(T_REACH[1], open, x1),
            k(T_GRASP[1], flexed_pose(grasp, true), x1),
            k(T_GRASP[2], flexed_pose(grasp, false), x1),
            k(T_HOLD_END, flexed_pose(grasp, false), x1),
            k(T_RELEASE_END, open, x1),
            k(T_END, open, x1),
        ];
        let mut rng = Rng::new(mix(seed, 0x0e5e7));
        MotionScript {
            keys,
            onset_s: std::array::from_fn(|_| rng.range_f64(0.0, 0.12)),
        }
    }

    pub fn duration(&self) -> f64 {
        self.keys.last().map_or(0.0, |k| k.t_s)
    }

    /// Interpolation weight of the segment ending at key `i` at time `t`, and that key.
    fn blend(&self, t: f64) -> (usize, f64) {
        let i = self
            .keys
            .iter()
            .position(|k| k.t_s > t)
            .unwrap_or(self.keys.len() - 1)
            .max(1);
        let (a, b) = (&self.keys[i - 1], &self.keys[i]);
        let x = ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
        (i, min_jerk(x))
    }

    /// The joint angles at `t`: each digit follows the script late by its onset offset.
    pub fn joints(&self, t: f64) -> JointAngles {
        let mut out = [0.0; inhand_teleop::operator::hand::JOINTS];
        for (j, v) in out.iter_mut().enumerate() {
            let group = inhand_teleop::operator::hand::JOINT_GROUP[j];
            let delay = self.onset_s.get(group).copied().unwrap_or(0.0);
            let (i, s) = self.blend(t - delay);
            let a = self.keys[i - 1].pose.to_array()[j];
            let b = self.keys[i].pose.to_array()[j];
            *v = a + s * (b - a);
        }
        JointAngles::from_array(&out)
    }

    /// The wrist's x position (camera frame, metres) at `t`.
    pub fn wrist_x(&self, t: f64) -> f64 {
        let (i, s) = self.blend(t);
        let (a, b) = (self.keys[i - 1].wrist_x, self.keys[i].wrist_x);
        a + s * (b - a)
    }

    /// The phase of the task at `t`.
    pub fn phase(&self, t: f64) -> TaskPhase {
        if t < T_QUAD[0] {
            TaskPhase::Calibration
        } else if t < T_QUAD_OPEN {
            TaskPhase::QuadrantCode
        } else if t < T_REACH[0] {
            TaskPhase::Wait
        } else if t < T_REACH[1] {
            TaskPhase::Reach
        } else if t < T_GRASP[2] {
            TaskPhase::GraspCode
        } else if t < T_HOLD_END {
            TaskPhase::Hold
        } else if t < T_RELEASE_END {
            TaskPhase::Release
        } else {
            TaskPhase::Rest
        }
    }
}

/// The true flexion bits of a pose: a digit counts as flexed past half of its scripted
/// flexion (the PIP for a long finger, the IP for the thumb).
pub fn true_flex(joints: &JointAngles) -> FlexBits {
    let half = |v: f64, full_deg: f64| v > 0.5 * full_deg.to_radians();
    let f = joints.fingers();
    FlexBits::from_flags([
        half(joints.thumb.ip, THUMB_FLEX_DEG[3]),
        half(f[0].pip, FINGER_FLEX_DEG[1]),
        half(f[1].pip, FINGER_FLEX_DEG[1]),
        half(f[2].pip, FINGER_FLEX_DEG[1]),
        half(f[3].pip, FINGER_FLEX_DEG[1]),
    ])
}

/// One marker's truth: centre on the skin and outward normal (camera frame, metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkerPose {
    pub centre: [f64; 3],
    pub normal: [f64; 3],
}

/// The hand's surfaces at one instant, for the renderer: bone capsules and the palm.
#[derive(Clone, Debug, PartialEq)]
pub struct HandShape {
    /// (a, b, radius) of each capsule, camera frame, metres.
    pub capsules: Vec<([f64; 3], [f64; 3], f64)>,
    /// The dorsal palm face: a convex polygon (camera frame) and its outward normal.
    pub palm: Vec<[f64; 3]>,
    pub palm_normal: [f64; 3],
}

/// Everything true at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneTruth {
    pub t_s: f64,
    pub markers: [MarkerPose; MARKERS],
    /// Facing the camera (before occlusion, which the renderer decides).
    pub facing: [bool; MARKERS],
    pub shape: HandShape,
    pub flex: FlexBits,
    pub phase: TaskPhase,
}

/// Finger capsule radii (mm, before the subject's scale), thumb to little; palm half thickness.
const FINGER_RADIUS_MM: [f64; 5] = [9.5, 8.5, 8.5, 8.0, 7.0];
const PALM_HALF_MM: f64 = 12.0;
const FOREARM_RADIUS_MM: f64 = 26.0;
/// A marker faces the camera when the cosine between its normal and the direction to the camera
/// exceeds this (the spec's 0.2).
pub const FACING_COS: f64 = 0.2;
/// Marker disc radius (10 mm blue paper discs).
pub const MARKER_RADIUS_M: f64 = 0.005;
/// The motion-capture reference's noise (BTS Smart-D class), metres.
pub const GT_NOISE_M: f64 = 0.0002;

/// The moving hand: operator, task and tremor; a pure function of the config and time.
#[derive(Clone, Debug)]
pub struct Hand {
    operator: Operator,
    script: MotionScript,
    /// The tremor's phases and frequencies per axis.
    tremor: [(f64, f64); 3],
}

/// The scene: the hand, the distractors and the sensor.
#[derive(Clone, Debug)]
pub struct Scene {
    config: SceneConfig,
    hand: Hand,
    intrinsics: Intrinsics,
    renderer: Renderer,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

impl Scene {
    pub fn new(config: SceneConfig) -> Result<Scene, SceneError> {
        if config.clutter > MAX_CLUTTER {
            return Err(SceneError::Clutter(config.clutter));
        }
        let intrinsics = Intrinsics::xtion();
        let camera = Camera::from_focal(intrinsics.width, intrinsics.height, intrinsics.fx, false)?;
        // Show the back of the hand (Ry 180 deg), then lean the fingers toward the camera.
        let attitude = Rotation3::from_axis_angle(&Vector3::x_axis(), HAND_TILT_DEG.to_radians())
            * Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
        let operator = Operator::with_camera(
            config.profile.clone(),
            &Script::default_script()?,
            config.seed,
            camera,
        )
        .with_attitude(attitude);
        let script = MotionScript::task(config.scenario, config.seed);
        let mut rng = Rng::new(mix(config.seed, 0x7e30));
        let tremor = std::array::from_fn(|_| {
            (
                rng.range_f64(0.0, std::f64::consts::TAU),
                rng.range_f64(8.0, 12.0),
            )
        });
        let hand = Hand {
            operator,
            script,
            tremor,
        };
        let renderer = Renderer::new(&hand, &intrinsics, config.clutter, config.seed);
        Ok(Scene {
            config,
            hand,
            intrinsics,
            renderer,
        })
    }

    pub fn config(&self) -> &SceneConfig {
        &self.config
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    pub fn script(&self) -> &MotionScript {
        &self.hand.script
    }

    pub fn hand(&self) -> &Hand {
        &self.hand
    }

    /// Frames of the task.
    pub fn frames(&self) -> u32 {
        TASK_FRAMES
    }

    /// The capture time of frame `k`.
    pub fn frame_time(k: u32) -> f64 {
        f64::from(k) / FPS
    }

    /// The truth at `t`.
    pub fn truth(&self, t: f64) -> SceneTruth {
        self.hand.truth(t)
    }

    /// The 60 Hz reference: the marker centres at sample `i` with the reference's 0.2 mm noise.
    pub fn reference(&self, i: u32) -> (f64, [[f64; 3]; MARKERS]) {
        let t = f64::from(i) / GT_HZ;
        let truth = self.hand.truth(t);
        let mut rng = Rng::new(mix(mix(self.config.seed, 0x6e7), u64::from(i)));
        (
            t,
            truth
                .markers
                .map(|m| m.centre.map(|c| c + GT_NOISE_M * rng.normal_f64())),
        )
    }

    /// Render frame `k` (a pure function of the config and `k`) with each marker's visibility.
    pub fn frame(&self, k: u32) -> (Frame, [bool; MARKERS]) {
        self.renderer.render(&self.hand, k)
    }
}

impl Hand {
    /// The wrist position at `t` (the script's reach plus a 0.2 mm physiological tremor).
    fn wrist_at(&self, t: f64) -> Vector3<f64> {
        let tremor = self
            .tremor
            .map(|(ph, hz)| 0.0002 * (std::f64::consts::TAU * hz * t + ph).sin());
        Vector3::new(
            self.script.wrist_x(t) + tremor[0],
            WRIST_START_M[1] + tremor[1],
            WRIST_START_M[2] + tremor[2],
        )
    }

    /// The truth at `t`.
    pub fn truth(&self, t: f64) -> SceneTruth {
        let joints = self.script.joints(t);
        let h = self.operator.truth_of(t, &joints);
        let shift = self.wrist_at(t) - v3(h.keypoints[0]);
        let kp: Vec<Vector3<f64>> = h.keypoints.iter().map(|&p| v3(p) + shift).collect();
        let pads: Vec<Vector3<f64>> = h.pads.iter().map(|&p| v3(p) + shift).collect();
        // The palm's outward normal: the forearm frame's z through the attitude and the fixed
        // forearm-to-camera flip (fingers up, palm toward the camera before the attitude).
        let r = self.operator.attitude().matrix()
            * Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        let palm_n = r * self
            .operator
            .geometry()
            .points(&joints.clamped())
            .palm_normal;
        let dorsal = -palm_n;
        let s = self.operator.geometry().scale() / 1000.0;
        let half = PALM_HALF_MM * s;
        let radius = FINGER_RADIUS_MM.map(|x| x * s);
        let mut markers = [MarkerPose {
            centre: [0.0; 3],
            normal: [0.0; 3],
        }; MARKERS];
        markers[0] = MarkerPose {
            centre: (kp[0] + dorsal * half).into(),
            normal: dorsal.into(),
        };
        let mcp_kp = [2, 5, 9, 13, 17];
        for f in 0..5 {
            markers[1 + f] = MarkerPose {
                centre: (kp[mcp_kp[f]] + dorsal * half).into(),
                normal: dorsal.into(),
            };
            let (dip, tip) = (
                kp[mcp_kp[f] + 1 + usize::from(f > 0)],
                kp[mcp_kp[f] + 2 + usize::from(f > 0)],
            );
            let axis = dip + (tip - dip) * inhand_teleop::operator::hand::PAD_ALONG;
            let nail = -(pads[f] - axis).normalize();
            // The thumb's nail faces sideways when the hand is flat: its marker is stuck on the
            // nail's dorsal edge, half way round to the back of the hand.
            let n = if f == 0 {
                (nail + dorsal).normalize()
            } else {
                nail
            };
            markers[6 + f] = MarkerPose {
                centre: (axis + n * radius[f]).into(),
                normal: n.into(),
            };
        }
        let facing = markers.map(|m| {
            let c = v3(m.centre);
            v3(m.normal).dot(&(-c.normalize())) > FACING_COS
        });
        let mut capsules = Vec::with_capacity(21);
        for (b, [i, j]) in inhand_teleop::operator::hand::BONES.iter().enumerate() {
            let digit = b / 4;
            if b == 0 {
                continue; // the thumb's CMC bone lies inside the palm
            }
            capsules.push((kp[*i].into(), kp[*j].into(), radius[digit]));
        }
        let along = (kp[9] - kp[0]).normalize();
        let fa = kp[0] - dorsal * (FOREARM_RADIUS_MM * s - half);
        capsules.push((fa.into(), (fa - along * 0.25).into(), FOREARM_RADIUS_MM * s));
        let outline = [0usize, 1, 5, 9, 13, 17];
        let centre = outline.iter().map(|&i| kp[i]).sum::<Vector3<f64>>() / outline.len() as f64;
        let palm = outline
            .iter()
            .map(|&i| {
                let p = kp[i] + dorsal * half;
                let out = p - (centre + dorsal * half);
                (p + out.normalize() * 0.006).into()
            })
            .collect();
        SceneTruth {
            t_s: t,
            markers,
            facing,
            shape: HandShape {
                capsules,
                palm,
                palm_normal: dorsal.into(),
            },
            flex: true_flex(&joints),
            phase: self.script.phase(t),
        }
    }
}
