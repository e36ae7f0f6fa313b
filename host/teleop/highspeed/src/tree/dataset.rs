//! The synthetic grasp-type training set (high-speed hand paper, Sec. 4.2: 49 power, 63
//! precision and 52 non-grasp images, hand positions from the trained CNN; `docs/teleop/
//! highspeed.md` section 5.3).
//!
//! Each sample is a pose drawn from its class model ([`super::poses`]) on one of the core's four
//! subject profiles, seen by a pinhole at 0.7 mm per pixel at the wrist's depth in the 400x300
//! frame (the paper's camera geometry) with a small in-plane turn of the hand, the six points
//! (five fingertips, the centres of the fingers' rounded ends, and the palm centre) projected and disturbed like the CNN's output: a smooth,
//! fixed function of the pose of 3-6 px plus white noise of 0.3 px per coordinate (the CNN
//! oracle's model). Every subject is calibrated once on its own open hand, seen the same way.
//! The whole set is a pure function of the seed.

use std::f64::consts::PI;

use inhand_rng::{Rng, mix};
use inhand_teleop::operator::hand::JOINTS;
use inhand_teleop::operator::{Camera, JointAngles, Operator, OperatorError, Profile, Script};
use nalgebra::{Rotation3, Vector3};
use thiserror::Error;

use super::poses::{self, open_hand};
use super::{TrainingSet, TreeError};
use crate::camera::fingertips;
use crate::features::{Calibration, FeatureError};
use crate::points::{FRAME_HEIGHT, FRAME_WIDTH, GraspLabel, HandPoints, Px, Site};

/// Millimetres per pixel at the hand (the paper: 1 px is about 0.7 mm).
pub const MM_PER_PX: f64 = 0.7;

/// The paper's class counts: non-grasp, power, precision (label-number order).
pub const PAPER_COUNTS: [usize; 3] = [52, 49, 63];

/// The seed of the shipped tree's training set.
pub const SHIPPED_SEED: u64 = 3777;

/// Where the extended middle fingertip is put in the frame (pixels from the top), and the
/// palm centre's column: the open hand fills the frame from top to bottom as in the paper's
/// Fig. 9.
const TIP_ROW_PX: f64 = 30.0;

#[derive(Debug, Error)]
pub enum DatasetError {
    #[error("operator: {0}")]
    Operator(#[from] OperatorError),
    #[error("calibration of subject {subject}: {source}")]
    Calibration {
        subject: String,
        source: FeatureError,
    },
    #[error("sample {sample}: {source}")]
    Features { sample: usize, source: FeatureError },
    #[error(transparent)]
    Tree(#[from] TreeError),
}

/// One subject in front of the high-speed camera: the core operator with a 400x300 pinhole of
/// 0.7 mm per pixel at the wrist's depth, the hand turned in the image plane by `roll_rad` and
/// placed so that the open hand's middle tip is near the top and its palm centre on the
/// vertical centre line.
#[derive(Debug, Clone)]
pub struct Scene {
    operator: Operator,
}

impl Scene {
    pub fn new(profile: Profile, roll_rad: f64) -> Result<Scene, DatasetError> {
        let depth = profile.distance_m();
        let camera = Camera::from_focal(
            FRAME_WIDTH,
            FRAME_HEIGHT,
            depth / (MM_PER_PX / 1000.0),
            false,
        )?;
        let script = Script::builtin("calibration")?;
        let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), roll_rad);
        let centred = Operator::with_camera(profile, &script, 0, camera)
            .with_attitude(roll)
            .with_wrist_m([0.0, 0.0, depth])?;
        let open = Scene {
            operator: centred.clone(),
        }
        .truth_points(&open_hand());
        let (palm, tip) = (open.get(Site::Palm), open.get(Site::Middle));
        let m_per_px = MM_PER_PX / 1000.0;
        let dx = (f64::from(FRAME_WIDTH) / 2.0 - f64::from(palm.x)) * m_per_px;
        let dy = (TIP_ROW_PX - f64::from(tip.y)) * m_per_px;
        let operator = centred.with_wrist_m([dx, dy, depth])?;
        Ok(Scene { operator })
    }

    pub fn operator(&self) -> &Operator {
        &self.operator
    }

    /// The six true points of a pose, pixels of the 400x300 frame.
    pub fn truth_points(&self, joints: &JointAngles) -> HandPoints {
        let truth = self.operator.truth_of(0.0, joints);
        let cam = self.operator.camera();
        let mut out = [Px::default(); 6];
        for (i, tip) in fingertips(&truth).iter().enumerate() {
            let [u, v] = cam.project(&Vector3::from(*tip));
            out[i] = Px::new(u as f32, v as f32);
        }
        let [u, v] = cam.project(&Vector3::from(truth.palm));
        out[Site::Palm.index()] = Px::new(u as f32, v as f32);
        HandPoints(out)
    }
}

/// The CNN-like error of a point: a smooth, fixed function of the pose (two sinusoids of random
/// linear combinations of the joint angles per coordinate, amplitudes 3-6 px together) plus
/// white noise.
#[derive(Debug, Clone)]
pub struct OracleNoise {
    /// Per point and axis: two terms.
    terms: [[[BiasTerm; 2]; 2]; 6],
    white_px: f64,
}

/// One sinusoid of the bias: amplitude (px), phase, weight of each joint angle (per rad).
type BiasTerm = (f64, f64, [f64; JOINTS]);

/// White noise of the oracle, px per coordinate.
pub const WHITE_PX: f64 = 0.3;

impl OracleNoise {
    pub fn new(seed: u64) -> Self {
        let mut rng = Rng::new(mix(seed, 0x0a11));
        let terms = std::array::from_fn(|_| {
            std::array::from_fn(|_| {
                std::array::from_fn(|_| {
                    let amp = rng.range_f64(3.0, 6.0) / 2f64.sqrt();
                    let phase = rng.range_f64(-PI, PI);
                    // About one radian of phase per radian of a typical joint.
                    let w = std::array::from_fn(|_| rng.normal_f64() * 0.5);
                    (amp, phase, w)
                })
            })
        });
        OracleNoise {
            terms,
            white_px: WHITE_PX,
        }
    }

    /// The smooth bias of each point for a pose, pixels.
    pub fn bias(&self, joints: &JointAngles) -> [[f64; 2]; 6] {
        let q = joints.to_array();
        self.terms.map(|axes| {
            axes.map(|terms| {
                terms
                    .iter()
                    .map(|(amp, phase, w)| {
                        let arg: f64 = w.iter().zip(&q).map(|(a, b)| a * b).sum();
                        amp * (arg + phase).sin()
                    })
                    .sum()
            })
        })
    }

    /// The true points of a pose with the bias and fresh white noise added.
    pub fn apply(&self, truth: &HandPoints, joints: &JointAngles, rng: &mut Rng) -> HandPoints {
        let b = self.bias(joints);
        let mut out = truth.0;
        for (p, b) in out.iter_mut().zip(b) {
            p.x += (b[0] + self.white_px * rng.normal_f64()) as f32;
            p.y += (b[1] + self.white_px * rng.normal_f64()) as f32;
        }
        HandPoints(out)
    }
}

/// The four built-in subject profiles.
pub fn subjects() -> Result<Vec<Profile>, DatasetError> {
    ["adult_m", "adult_f", "young_a", "young_b"]
        .iter()
        .map(|n| Ok(Profile::builtin(n)?))
        .collect()
}

/// Largest in-plane turn of the hand, degrees (uniform, +-): the operator does not hold the
/// hand exactly upright.
pub const ROLL_DEG: f64 = 15.0;

/// The training set: `counts` samples per label (label-number order), each on a subject
/// taken in turn, calibrated on that subject's open hand. A pure function of `seed`.
pub fn generate(counts: [usize; 3], seed: u64) -> Result<TrainingSet, DatasetError> {
    let noise = OracleNoise::new(seed);
    let mut rng = Rng::new(mix(seed, 0xda7a));
    let mut scenes = Vec::new();
    for profile in subjects()? {
        let name = profile.name().to_string();
        let scene = Scene::new(profile, rng.range_f64(-ROLL_DEG, ROLL_DEG).to_radians())?;
        let open = open_hand();
        let pts = noise.apply(&scene.truth_points(&open), &open, &mut rng);
        let cal =
            Calibration::from_open_hand(&pts).map_err(|source| DatasetError::Calibration {
                subject: name,
                source,
            })?;
        scenes.push((scene, cal));
    }
    let mut x = Vec::new();
    let mut y = Vec::new();
    for label in GraspLabel::ALL {
        let model = poses::model(label);
        for _ in 0..counts[usize::from(label.number())] {
            let (scene, cal) = &scenes[x.len() % scenes.len()];
            let joints = model.sample(&mut rng);
            let pts = noise.apply(&scene.truth_points(&joints), &joints, &mut rng);
            let f = cal
                .features(&pts)
                .map_err(|source| DatasetError::Features {
                    sample: x.len(),
                    source,
                })?;
            x.push(f);
            y.push(label);
        }
    }
    Ok(TrainingSet::new(x, y)?)
}

/// The paper-sized set ([`PAPER_COUNTS`]) of the shipped tree's seed.
pub fn paper_set() -> Result<TrainingSet, DatasetError> {
    generate(PAPER_COUNTS, SHIPPED_SEED)
}
