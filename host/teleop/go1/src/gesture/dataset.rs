//! The synthetic HG5 dataset (docs/teleop/go1.md section 5.1): the quadruped-with-arm paper's
//! custom gesture set (Sec. 4.2, Table 2: 1,420 sequences of 30 frames, labels fist, palm,
//! pinch, switch and empty) rebuilt with the core's synthetic operator and MediaPipe error
//! models, since the paper's recordings are not public.
//!
//! Every sample is a script of the core's operator (`inhand_teleop::operator`) played through
//! its synthetic landmark stream (`inhand_teleop::landmarks::SyntheticSource`) at 30 fps:
//! transitions into each gesture, held gestures while the wrist steers (heading and tilt
//! varying), and for `empty` random poses, stopped transitions, rest poses, a hand entering or
//! leaving the picture and the other (left) hand. Each frame becomes the 63 features of
//! [`super::features`]. Same configuration, same bytes: every sample draws from its own stream
//! of the seed.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use inhand_rng::{Rng, mix};
use inhand_teleop::landmarks::{NoiseConfig, SyntheticSource};
use inhand_teleop::operator::hand::JOINT_NAMES;
use inhand_teleop::operator::{Operator, ProfileConfig, Script, Side};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::Gesture;
use super::error::GestureError;
use super::features::{FEATURES, WINDOW, hand_features, rotate_about_z};

/// Image size of the synthetic camera (the core's 640x480 C920 model).
pub(crate) const IMAGE_W: f64 = 640.0;
pub(crate) const IMAGE_H: f64 = 480.0;
/// Joint angles per pose (the core's `JointAngles::to_array`).
const JOINTS: usize = 22;

/// How a sample was made (stored per sample as `kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleKind {
    /// From another gesture (or the rest pose) into the labelled one, then held.
    Transition = 0,
    /// The gesture held while the wrist turns and tilts (the palm steering the base).
    SteeringHold = 1,
    /// `empty`: a random hand shape away from every gesture, moving to another one.
    RandomPose = 2,
    /// `empty`: a transition between gestures stopped a quarter to a half of the way.
    PartialTransition = 3,
    /// `empty`: the relaxed, half-curled hand.
    Rest = 4,
    /// `empty`: the hand in the picture for at most a third of the window (entering or leaving).
    EnterLeave = 5,
    /// `empty`: the operator's left hand making any gesture.
    OtherHand = 6,
}

impl SampleKind {
    pub const ALL: [SampleKind; 7] = [
        SampleKind::Transition,
        SampleKind::SteeringHold,
        SampleKind::RandomPose,
        SampleKind::PartialTransition,
        SampleKind::Rest,
        SampleKind::EnterLeave,
        SampleKind::OtherHand,
    ];

    pub fn from_index(i: u8) -> Option<SampleKind> {
        SampleKind::ALL.get(i as usize).copied()
    }
}

/// The generator's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    pub seed: u64,
    /// Samples per class in the training, validation and out-of-distribution splits.
    pub train_per_class: usize,
    pub val_per_class: usize,
    pub ood_per_class: usize,
    /// Hand scale range of the training and validation subjects (the core allows 0.85-1.15).
    pub scale: [f64; 2],
    /// Pixel-noise and dropout multipliers of the out-of-distribution split.
    pub ood_noise_factor: f64,
    /// Dropout-burst entry probability per frame of the out-of-distribution split.
    pub ood_dropout_enter: f64,
}

impl Default for SynthConfig {
    /// The paper's 1,420 sequences split 1,150/270 (230 and 54 per class), plus 500
    /// out-of-distribution sequences.
    fn default() -> Self {
        SynthConfig {
            seed: 7,
            train_per_class: 230,
            val_per_class: 54,
            ood_per_class: 100,
            scale: [0.9, 1.1],
            ood_noise_factor: 1.5,
            ood_dropout_enter: 0.05,
        }
    }
}

/// A checked [`SynthConfig`].
#[derive(Clone, Debug, PartialEq)]
pub struct Synth {
    config: SynthConfig,
}

impl SynthConfig {
    pub fn validate(self) -> Result<Synth, GestureError> {
        let bad = |field, value: String, reason| {
            Err(GestureError::Config {
                field,
                value,
                reason,
            })
        };
        for (field, n) in [
            ("train_per_class", self.train_per_class),
            ("val_per_class", self.val_per_class),
            ("ood_per_class", self.ood_per_class),
        ] {
            if n == 0 || n > 100_000 {
                return bad(field, n.to_string(), "must be 1 to 100000");
            }
        }
        let [lo, hi] = self.scale;
        if !(lo.is_finite() && hi.is_finite() && 0.9 <= lo && lo <= hi && hi <= 1.1) {
            return bad(
                "scale",
                format!("[{lo}, {hi}]"),
                "must lie in [0.9, 1.1] (0.85-0.9 and 1.1-1.15 are kept for the OOD split)",
            );
        }
        if !(self.ood_noise_factor.is_finite() && (1.0..=4.0).contains(&self.ood_noise_factor)) {
            return bad(
                "ood_noise_factor",
                self.ood_noise_factor.to_string(),
                "must be in [1, 4]",
            );
        }
        if !(self.ood_dropout_enter.is_finite() && (0.0..=0.3).contains(&self.ood_dropout_enter)) {
            return bad(
                "ood_dropout_enter",
                self.ood_dropout_enter.to_string(),
                "must be in [0, 0.3]",
            );
        }
        Ok(Synth { config: self })
    }
}

/// Which split a sample belongs to; each has its own seed stream and noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitName {
    Train,
    Val,
    Ood,
}

impl SplitName {
    pub const ALL: [SplitName; 3] = [SplitName::Train, SplitName::Val, SplitName::Ood];

    pub fn name(self) -> &'static str {
        match self {
            SplitName::Train => "train",
            SplitName::Val => "val",
            SplitName::Ood => "ood",
        }
    }

    fn file(self) -> String {
        format!("hg5_{}.safetensors", self.name())
    }
}

/// One split: `x` is `[n, 30, 63]` row-major, `y` the class index, `kind` the [`SampleKind`].
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    pub x: Vec<f32>,
    pub y: Vec<u8>,
    pub kind: Vec<u8>,
}

impl Split {
    pub fn len(&self) -> usize {
        self.y.len()
    }

    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// Sample `i`'s window, 30 x 63 values.
    pub fn window(&self, i: usize) -> &[f32] {
        &self.x[i * WINDOW * FEATURES..(i + 1) * WINDOW * FEATURES]
    }

    /// Samples per class, in [`Gesture::ALL`] order.
    pub fn per_class(&self) -> [usize; 5] {
        let mut n = [0; 5];
        for &y in &self.y {
            n[y as usize] += 1;
        }
        n
    }
}

/// The manifest written beside the splits (`manifest.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    /// The function that made the files.
    pub generator: String,
    pub config: SynthConfig,
    pub classes: Vec<String>,
    pub kinds: Vec<SampleKind>,
    pub window: usize,
    pub features_per_frame: usize,
    pub features: String,
    pub splits: BTreeMap<String, SplitInfo>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitInfo {
    pub file: String,
    pub samples: usize,
    pub per_class: [usize; 5],
}

/// The three splits.
#[derive(Clone, Debug, PartialEq)]
pub struct Hg5 {
    pub config: SynthConfig,
    pub train: Split,
    pub val: Split,
    pub ood: Split,
}

const FORMAT: &str = "inhand-hg5/1";
const FEATURE_TEXT: &str = "MediaPipe landmarks in pixels (x*640, y*480, z*640), minus the wrist, divided by |p9 - p0|; a frame without a hand is 63 zeros";

/// Joint angles in degrees, in the core's `JointAngles::to_array` order.
pub(crate) type Pose = [f64; JOINTS];

fn finger(p: &mut Pose, digit: usize, mcp: f64, abd: f64, pip: f64, dip: f64) {
    let b = 4 + 4 * digit;
    p[b] = mcp;
    p[b + 1] = abd;
    p[b + 2] = pip;
    p[b + 3] = dip;
}

fn thumb(p: &mut Pose, cmc_flex: f64, cmc_abd: f64, mcp: f64, ip: f64) {
    p[0] = cmc_flex;
    p[1] = cmc_abd;
    p[2] = mcp;
    p[3] = ip;
}

/// The hand shapes (wrist angles left at zero), degrees, with per-sample variation drawn from
/// `r`. The poses are *assumptions* (docs/teleop/go1.md section 5.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shape {
    Fist,
    Palm,
    Pinch,
    Switch,
    Rest,
}

impl Shape {
    pub(crate) fn of(g: Gesture) -> Shape {
        match g {
            Gesture::Fist => Shape::Fist,
            Gesture::Palm => Shape::Palm,
            Gesture::Pinch => Shape::Pinch,
            Gesture::Switch => Shape::Switch,
            Gesture::Empty => Shape::Rest,
        }
    }

    pub(crate) fn pose(self, r: &mut Rng) -> Pose {
        let mut p = [0.0; JOINTS];
        let mut u = |lo: f64, hi: f64| r.range_f64(lo, hi);
        match self {
            Shape::Fist => {
                thumb(
                    &mut p,
                    u(35.0, 45.0),
                    u(25.0, 35.0),
                    u(40.0, 55.0),
                    u(50.0, 70.0),
                );
                for d in 0..4 {
                    finger(
                        &mut p,
                        d,
                        u(68.0, 78.0),
                        u(-3.0, 3.0),
                        u(90.0, 105.0),
                        u(60.0, 80.0),
                    );
                }
            }
            Shape::Palm => {
                thumb(
                    &mut p,
                    u(0.0, 10.0),
                    u(0.0, 25.0),
                    u(0.0, 10.0),
                    u(0.0, 10.0),
                );
                let abd = [u(-2.0, 10.0), u(-3.0, 3.0), u(-8.0, 2.0), u(-12.0, 0.0)];
                for (d, a) in abd.into_iter().enumerate() {
                    finger(&mut p, d, u(0.0, 10.0), a, u(0.0, 10.0), u(0.0, 8.0));
                }
            }
            Shape::Pinch => {
                // Thumb tip on the index tip (within 10 mm at every scale, tested); the other
                // fingers semi-extended.
                thumb(
                    &mut p,
                    u(29.0, 31.0),
                    u(19.0, 21.0),
                    u(0.0, 2.0),
                    u(28.0, 32.0),
                );
                finger(&mut p, 0, u(29.0, 31.0), 0.0, u(58.0, 62.0), u(34.0, 38.0));
                for d in 1..4 {
                    finger(
                        &mut p,
                        d,
                        u(10.0, 35.0),
                        u(-3.0, 3.0),
                        u(15.0, 40.0),
                        u(5.0, 25.0),
                    );
                }
            }
            Shape::Switch => {
                // "V": index and middle extended and spread, ring and little folded, the thumb
                // over them.
                thumb(
                    &mut p,
                    u(35.0, 45.0),
                    u(25.0, 35.0),
                    u(40.0, 55.0),
                    u(50.0, 70.0),
                );
                finger(
                    &mut p,
                    0,
                    u(0.0, 8.0),
                    u(6.0, 14.0),
                    u(0.0, 8.0),
                    u(0.0, 6.0),
                );
                finger(
                    &mut p,
                    1,
                    u(0.0, 8.0),
                    u(-12.0, -5.0),
                    u(0.0, 8.0),
                    u(0.0, 6.0),
                );
                for d in 2..4 {
                    finger(
                        &mut p,
                        d,
                        u(68.0, 78.0),
                        u(-3.0, 3.0),
                        u(90.0, 105.0),
                        u(60.0, 80.0),
                    );
                }
            }
            Shape::Rest => {
                thumb(
                    &mut p,
                    u(5.0, 20.0),
                    u(5.0, 20.0),
                    u(5.0, 25.0),
                    u(5.0, 30.0),
                );
                for d in 0..4 {
                    finger(
                        &mut p,
                        d,
                        u(15.0, 45.0),
                        u(-5.0, 5.0),
                        u(15.0, 50.0),
                        u(10.0, 35.0),
                    );
                }
            }
        }
        p
    }
}

/// Per-digit curl in [0, 1] (thumb, index .. little): the mean of the digit's flexions over
/// their ranges.
fn curls(p: &Pose) -> [f64; 5] {
    let mut c = [(p[0] / 45.0 + p[2] / 55.0 + p[3] / 80.0) / 3.0; 5];
    for d in 0..4 {
        let b = 4 + 4 * d;
        c[d + 1] = (p[b] / 78.0 + p[b + 2] / 105.0 + p[b + 3] / 98.0) / 3.0;
    }
    c
}

/// The curls of the four gestures' middle poses.
const PROTOTYPE_CURLS: [[f64; 5]; 4] = [
    // fist, palm, pinch, switch
    [0.83, 0.86, 0.86, 0.86, 0.86],
    [0.09, 0.05, 0.05, 0.05, 0.05],
    [0.35, 0.44, 0.23, 0.24, 0.23],
    [0.83, 0.04, 0.04, 0.86, 0.86],
];

/// A random hand shape at least 0.3 of curl from every gesture in some digit.
fn random_pose(r: &mut Rng) -> Pose {
    let limits = inhand_teleop::operator::hand::LIMITS_DEG;
    loop {
        let mut p = [0.0; JOINTS];
        for (j, v) in p.iter_mut().enumerate().take(20) {
            let [lo, hi] = limits[j];
            *v = r.range_f64(lo, hi);
        }
        let c = curls(&p);
        let far = PROTOTYPE_CURLS.iter().all(|proto| {
            proto
                .iter()
                .zip(c.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                >= 0.3
        });
        if far {
            return p;
        }
    }
}

pub(crate) fn with_wrist(mut p: Pose, rotation: f64, flexion: f64) -> Pose {
    p[20] = rotation.clamp(-90.0, 90.0);
    p[21] = flexion.clamp(-60.0, 60.0);
    p
}

fn lerp(a: &Pose, b: &Pose, f: f64) -> Pose {
    std::array::from_fn(|j| a[j] + (b[j] - a[j]) * f)
}

/// One step of a generated script: the pose, its move time and hold time (seconds).
pub(crate) struct PlanStep {
    pub(crate) pose: Pose,
    pub(crate) move_s: f64,
    pub(crate) hold_s: f64,
}

/// What one sample plays: the script, which hand, the in-image yaw, and which frames show the
/// hand.
struct Plan {
    steps: Vec<PlanStep>,
    side: Side,
    yaw_deg: f64,
    visible: std::ops::Range<usize>,
}

/// The script TOML of `steps` (the core's script format, docs/teleop/core.md section 1.5).
pub(crate) fn script_toml(name: &str, steps: &[PlanStep]) -> String {
    let mut s = format!("name = \"{name}\"\n");
    for (i, st) in steps.iter().enumerate() {
        let _ = writeln!(s, "[poses.g{i}]");
        for (j, v) in st.pose.iter().enumerate() {
            let _ = writeln!(s, "{} = {:.4}", JOINT_NAMES[j], v);
        }
    }
    for (i, st) in steps.iter().enumerate() {
        let _ = writeln!(
            s,
            "[[step]]\npose = \"g{i}\"\nmove_s = {:.4}\nhold_s = {:.4}",
            st.move_s.max(0.01),
            st.hold_s
        );
    }
    s
}

const FPS: f64 = 30.0;

fn frames(n: f64) -> f64 {
    n / FPS
}

/// The gesture a transition into `to` starts from: another gesture or the rest pose.
fn other_shape(r: &mut Rng, to: Shape) -> Shape {
    let all = [
        Shape::Fist,
        Shape::Palm,
        Shape::Pinch,
        Shape::Switch,
        Shape::Rest,
    ];
    loop {
        let s = r.pick(&all);
        if s != to {
            return s;
        }
    }
}

/// A transition from `from` into `to` starting at frame U(0, 10), lasting U(8, 20) frames, then
/// held; the wrist at a fixed random heading and tilt.
fn transition(r: &mut Rng, from: Pose, to: Pose, wrist: (f64, f64)) -> Vec<PlanStep> {
    let start = r.range_f64(0.0, 10.0);
    let len = r.range_f64(8.0, 20.0);
    vec![
        PlanStep {
            pose: with_wrist(from, wrist.0, wrist.1),
            move_s: 0.01,
            hold_s: frames(start),
        },
        PlanStep {
            pose: with_wrist(to, wrist.0, wrist.1),
            move_s: frames(len),
            hold_s: 2.0,
        },
    ]
}

/// `pose` held while the wrist moves through three random headings and tilts (+-30 deg).
fn steering(r: &mut Rng, pose: Pose) -> Vec<PlanStep> {
    (0..4)
        .map(|i| PlanStep {
            pose: with_wrist(pose, r.range_f64(-30.0, 30.0), r.range_f64(-30.0, 30.0)),
            move_s: r.range_f64(0.25, 0.6),
            hold_s: if i == 3 { 2.0 } else { r.range_f64(0.0, 0.15) },
        })
        .collect()
}

fn random_wrist(r: &mut Rng) -> (f64, f64) {
    (r.range_f64(-30.0, 30.0), r.range_f64(-30.0, 30.0))
}

/// The plan of one sample of class `g`.
fn plan(r: &mut Rng, g: Gesture) -> (SampleKind, Plan) {
    let yaw = r.range_f64(-20.0, 20.0);
    let all = 0..WINDOW;
    let right = |steps, kind, yaw_deg| {
        (
            kind,
            Plan {
                steps,
                side: Side::Right,
                yaw_deg,
                visible: 0..WINDOW,
            },
        )
    };
    if g != Gesture::Empty {
        let to = Shape::of(g);
        let hold_share = if g == Gesture::Palm { 0.5 } else { 0.2 };
        if r.chance_f64(hold_share) {
            let pose = to.pose(r);
            let yaw = r.range_f64(-45.0, 45.0);
            return right(steering(r, pose), SampleKind::SteeringHold, yaw);
        }
        let from = other_shape(r, to).pose(r);
        let to = to.pose(r);
        let w = random_wrist(r);
        return right(transition(r, from, to, w), SampleKind::Transition, yaw);
    }
    let u = r.f64();
    if u < 0.25 {
        let (a, b) = (random_pose(r), random_pose(r));
        let w = random_wrist(r);
        right(transition(r, a, b, w), SampleKind::RandomPose, yaw)
    } else if u < 0.45 {
        let to = r.pick(&[Shape::Fist, Shape::Palm, Shape::Pinch, Shape::Switch]);
        let from = other_shape(r, to).pose(r);
        let target = to.pose(r);
        let stop = lerp(&from, &target, r.range_f64(0.25, 0.5));
        let w = random_wrist(r);
        right(
            transition(r, from, stop, w),
            SampleKind::PartialTransition,
            yaw,
        )
    } else if u < 0.65 {
        let pose = Shape::Rest.pose(r);
        let steps = if r.chance_f64(0.5) {
            steering(r, pose)
        } else {
            let other = Shape::Rest.pose(r);
            let w = random_wrist(r);
            transition(r, pose, other, w)
        };
        right(steps, SampleKind::Rest, yaw)
    } else if u < 0.8 {
        let g = r.pick(&[
            Shape::Fist,
            Shape::Palm,
            Shape::Pinch,
            Shape::Switch,
            Shape::Rest,
        ]);
        let pose = g.pose(r);
        let shown = 1 + r.below(WINDOW / 3);
        let visible = if r.chance_f64(0.5) {
            0..shown
        } else {
            WINDOW - shown..WINDOW
        };
        let (_, p) = right(steering(r, pose), SampleKind::EnterLeave, yaw);
        (SampleKind::EnterLeave, Plan { visible, ..p })
    } else {
        let to = r.pick(&[Shape::Fist, Shape::Palm, Shape::Pinch, Shape::Switch]);
        let from = other_shape(r, to).pose(r);
        let target = to.pose(r);
        let w = random_wrist(r);
        (
            SampleKind::OtherHand,
            Plan {
                steps: transition(r, from, target, w),
                side: Side::Left,
                yaw_deg: yaw,
                visible: all,
            },
        )
    }
}

/// The MediaPipe error models of a split: the core's `standard` models at 30 fps (capture
/// jitter +-3 ms, no processing latency); the out-of-distribution split with more pixel noise,
/// more dropouts, more flips and outliers.
pub(crate) fn noise(split: SplitName, c: &SynthConfig) -> NoiseConfig {
    let mut n = NoiseConfig::standard();
    n.fps = FPS;
    n.jitter_ms = Some(3.0);
    n.latency_ms = None;
    if split == SplitName::Ood {
        if let Some(p) = n.pixel.as_mut() {
            p.sigma_px = p.sigma_px.map(|s| s * c.ood_noise_factor);
        }
        n.dropout = n
            .dropout
            .map(|d| inhand_teleop::landmarks::synthetic::Dropout {
                p_enter: c.ood_dropout_enter,
                ..d
            });
        n.flip_p = Some(0.005);
        n.outlier = n
            .outlier
            .map(|o| inhand_teleop::landmarks::synthetic::Outlier { p: 0.01, ..o });
    }
    n
}

/// Draws the subject: its scale from `scale` (or, out of distribution, from 0.85-0.9 or
/// 1.1-1.15), distance 0.3-0.55 m, tremor 0.2-0.5 deg at 8-12 Hz, onsets up to 20 ms.
pub(crate) fn profile(r: &mut Rng, side: Side, scale: f64) -> ProfileConfig {
    ProfileConfig {
        name: "hg5".into(),
        scale,
        side,
        distance_m: r.range_f64(0.3, 0.55),
        transition_s: [0.5, 1.0],
        hold_s: [1.0, 1.5],
        tremor_deg: r.range_f64(0.2, 0.5),
        tremor_hz: r.range_f64(8.0, 12.0),
        onset_ms: r.range_f64(0.0, 20.0),
    }
}

fn draw_scale(r: &mut Rng, split: SplitName, c: &SynthConfig) -> f64 {
    match split {
        SplitName::Ood if r.chance_f64(0.5) => r.range_f64(0.85, 0.9),
        SplitName::Ood => r.range_f64(1.1, 1.15),
        _ => r.range_f64(c.scale[0], c.scale[1]),
    }
}

/// One sample: its window (30 x 63) and kind.
pub fn sample(
    config: &SynthConfig,
    split: SplitName,
    g: Gesture,
    index: u64,
) -> Result<(Vec<f32>, SampleKind), GestureError> {
    let tag = match split {
        SplitName::Train => 1,
        SplitName::Val => 2,
        SplitName::Ood => 3,
    };
    let seed = mix(mix(config.seed, tag), mix(g as u64, index));
    let mut r = Rng::new(seed);
    let (kind, plan) = plan(&mut r, g);
    let scale = draw_scale(&mut r, split, config);
    let prof = profile(&mut r, plan.side, scale)
        .validate()
        .map_err(|e| GestureError::Operator(e.to_string()))?;
    let script = Script::from_toml(&script_toml("hg5", &plan.steps), "<hg5 sample>")
        .map_err(|e| GestureError::Operator(e.to_string()))?;
    let operator = Operator::new(prof, &script, mix(seed, 0x0b));
    let model = noise(split, config)
        .validate()
        .map_err(|e| GestureError::Operator(e.to_string()))?;
    let mut source = SyntheticSource::new(operator, model, mix(seed, 0x0c), Some(2.0));
    let yaw = plan.yaw_deg.to_radians();
    let mut x = vec![0.0f32; WINDOW * FEATURES];
    for k in 0..WINDOW {
        let Some(f) = source.next_frame() else {
            break;
        };
        if !plan.visible.contains(&k) {
            continue;
        }
        if let Some(feat) = f
            .frame
            .hands()
            .first()
            .and_then(|h| hand_features(h, IMAGE_W, IMAGE_H))
        {
            x[k * FEATURES..(k + 1) * FEATURES].copy_from_slice(&rotate_about_z(&feat, yaw));
        }
    }
    Ok((x, kind))
}

impl Synth {
    pub fn config(&self) -> &SynthConfig {
        &self.config
    }

    /// Samples in all three splits.
    pub fn total(&self) -> usize {
        let c = &self.config;
        5 * (c.train_per_class + c.val_per_class + c.ood_per_class)
    }

    fn split(
        &self,
        split: SplitName,
        per_class: usize,
        progress: &mut dyn FnMut(usize),
    ) -> Result<Split, GestureError> {
        let mut out = Split {
            x: Vec::with_capacity(5 * per_class * WINDOW * FEATURES),
            y: Vec::with_capacity(5 * per_class),
            kind: Vec::with_capacity(5 * per_class),
        };
        // Classes interleaved, so any prefix of a split is balanced.
        for i in 0..per_class {
            for g in Gesture::ALL {
                let (x, kind) = sample(&self.config, split, g, i as u64)?;
                out.x.extend_from_slice(&x);
                out.y.push(g as u8);
                out.kind.push(kind as u8);
                progress(1);
            }
        }
        Ok(out)
    }

    /// All three splits; `progress(n)` is told each time `n` more samples are done.
    pub fn generate(&self, progress: &mut dyn FnMut(usize)) -> Result<Hg5, GestureError> {
        let c = &self.config;
        Ok(Hg5 {
            config: c.clone(),
            train: self.split(SplitName::Train, c.train_per_class, progress)?,
            val: self.split(SplitName::Val, c.val_per_class, progress)?,
            ood: self.split(SplitName::Ood, c.ood_per_class, progress)?,
        })
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> GestureError + '_ {
    move |source| GestureError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn bytes_f32(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Write `bytes` to `path` through a temporary file beside it, renamed into place.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), GestureError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

impl Hg5 {
    pub fn split(&self, s: SplitName) -> &Split {
        match s {
            SplitName::Train => &self.train,
            SplitName::Val => &self.val,
            SplitName::Ood => &self.ood,
        }
    }

    pub fn manifest(&self) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            generator: "inhand_teleop_go1::gesture::dataset::SynthConfig::validate()?.generate()"
                .into(),
            config: self.config.clone(),
            classes: Gesture::ALL.iter().map(|g| g.name().to_string()).collect(),
            kinds: SampleKind::ALL.to_vec(),
            window: WINDOW,
            features_per_frame: FEATURES,
            features: FEATURE_TEXT.into(),
            splits: SplitName::ALL
                .iter()
                .map(|&s| {
                    let sp = self.split(s);
                    (
                        s.name().to_string(),
                        SplitInfo {
                            file: s.file(),
                            samples: sp.len(),
                            per_class: sp.per_class(),
                        },
                    )
                })
                .collect(),
        }
    }

    /// Write `dir/hg5_{train,val,ood}.safetensors` (tensors `x` f32 `[n, 30, 63]`, `y` u8
    /// `[n]`, `kind` u8 `[n]`) and `dir/manifest.json`.
    pub fn save(&self, dir: &Path) -> Result<Vec<PathBuf>, GestureError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut written = Vec::new();
        for s in SplitName::ALL {
            let sp = self.split(s);
            let path = dir.join(s.file());
            let x = bytes_f32(&sp.x);
            let n = sp.len();
            let st = |e: safetensors::SafeTensorError| GestureError::Safetensors {
                path: path.clone(),
                reason: e.to_string(),
            };
            let views = vec![
                (
                    "x",
                    TensorView::new(Dtype::F32, vec![n, WINDOW, FEATURES], &x).map_err(st)?,
                ),
                ("y", TensorView::new(Dtype::U8, vec![n], &sp.y).map_err(st)?),
                (
                    "kind",
                    TensorView::new(Dtype::U8, vec![n], &sp.kind).map_err(st)?,
                ),
            ];
            let meta = BTreeMap::from([
                ("format".to_string(), FORMAT.to_string()),
                ("split".to_string(), s.name().to_string()),
                ("seed".to_string(), self.config.seed.to_string()),
            ]);
            let bytes =
                safetensors::serialize(views, Some(meta.into_iter().collect())).map_err(st)?;
            write_atomic(&path, &bytes)?;
            written.push(path);
        }
        let path = dir.join("manifest.json");
        let mut json = serde_json::to_vec_pretty(&self.manifest()).expect("manifest serializes");
        json.push(b'\n');
        write_atomic(&path, &json)?;
        written.push(path);
        Ok(written)
    }

    /// Read what [`Hg5::save`] wrote, checking every shape, label and value.
    pub fn load(dir: &Path) -> Result<Hg5, GestureError> {
        let mpath = dir.join("manifest.json");
        let text = std::fs::read(&mpath).map_err(io(&mpath))?;
        let manifest: Manifest =
            serde_json::from_slice(&text).map_err(|e| GestureError::Manifest {
                path: mpath.clone(),
                reason: e.to_string(),
            })?;
        if manifest.format != FORMAT {
            return Err(GestureError::Manifest {
                path: mpath,
                reason: format!("format {:?}, expected {FORMAT:?}", manifest.format),
            });
        }
        let mut splits = Vec::new();
        for s in SplitName::ALL {
            let path = dir.join(s.file());
            let sp = read_split(&path)?;
            let expected = manifest.splits.get(s.name()).map(|i| i.samples);
            if expected != Some(sp.len()) {
                return Err(GestureError::Manifest {
                    path: mpath,
                    reason: format!(
                        "split {} has {} samples, the manifest says {expected:?}",
                        s.name(),
                        sp.len()
                    ),
                });
            }
            splits.push(sp);
        }
        let [train, val, ood]: [Split; 3] = splits.try_into().expect("three splits");
        Ok(Hg5 {
            config: manifest.config,
            train,
            val,
            ood,
        })
    }
}

fn read_split(path: &Path) -> Result<Split, GestureError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| GestureError::Safetensors {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let get = |name: &str| {
        st.tensor(name).map_err(|_| GestureError::MissingTensor {
            path: path.to_path_buf(),
            tensor: name.into(),
        })
    };
    let (x, y, kind) = (get("x")?, get("y")?, get("kind")?);
    let n = y.shape().first().copied().unwrap_or(0);
    let check = |name: &str, v: &TensorView, shape: Vec<usize>, dtype: Dtype, dname| {
        if v.shape() != shape.as_slice() || v.dtype() != dtype {
            Err(GestureError::Shape {
                path: path.to_path_buf(),
                tensor: name.into(),
                found: format!("{:?} {:?}", v.shape(), v.dtype()),
                expected: format!("{shape:?} {dname}"),
            })
        } else {
            Ok(())
        }
    };
    check("y", &y, vec![n], Dtype::U8, "U8")?;
    check("kind", &kind, vec![n], Dtype::U8, "U8")?;
    check("x", &x, vec![n, WINDOW, FEATURES], Dtype::F32, "F32")?;
    let xs: Vec<f32> = x
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(index) = xs.iter().position(|v| !v.is_finite()) {
        return Err(GestureError::NonFinite {
            path: path.to_path_buf(),
            tensor: "x".into(),
            index,
        });
    }
    let ys = y.data().to_vec();
    if let Some((index, &label)) = ys.iter().enumerate().find(|(_, l)| **l >= 5) {
        return Err(GestureError::Label {
            path: path.to_path_buf(),
            index,
            label,
        });
    }
    let kinds = kind.data().to_vec();
    if let Some((index, &label)) = kinds
        .iter()
        .enumerate()
        .find(|(_, k)| SampleKind::from_index(**k).is_none())
    {
        return Err(GestureError::Label {
            path: path.to_path_buf(),
            index,
            label,
        });
    }
    Ok(Split {
        x: xs,
        y: ys,
        kind: kinds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Synth {
        SynthConfig {
            train_per_class: 4,
            val_per_class: 2,
            ood_per_class: 2,
            ..SynthConfig::default()
        }
        .validate()
        .unwrap()
    }

    #[test]
    fn deterministic_balanced_and_round_trips_through_files() {
        let s = small();
        let a = s.generate(&mut |_| {}).unwrap();
        let b = s.generate(&mut |_| {}).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.train.per_class(), [4; 5]);
        assert_eq!(a.val.per_class(), [2; 5]);
        assert_ne!(a.train.window(0), a.val.window(0));
        let dir = tempfile::tempdir().unwrap();
        a.save(dir.path()).unwrap();
        let back = Hg5::load(dir.path()).unwrap();
        assert_eq!(back, a);
        let m: Manifest =
            serde_json::from_slice(&std::fs::read(dir.path().join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(m.config.seed, 7);
        assert_eq!(m.splits["train"].samples, 20);
    }

    #[test]
    fn default_split_is_the_papers_1150_270() {
        let c = SynthConfig::default();
        assert_eq!(5 * c.train_per_class, 1150);
        assert_eq!(5 * c.val_per_class, 270);
        assert_eq!(c.validate().unwrap().total(), 1920);
    }

    #[test]
    fn bad_files_are_named_errors() {
        let s = small();
        let a = s.generate(&mut |_| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        a.save(dir.path()).unwrap();
        let p = dir.path().join("hg5_val.safetensors");
        let mut bad = a.val.clone();
        bad.y[3] = 9;
        let xb = bytes_f32(&bad.x);
        let views = vec![
            (
                "x",
                TensorView::new(Dtype::F32, vec![10, 30, 63], &xb).unwrap(),
            ),
            ("y", TensorView::new(Dtype::U8, vec![10], &bad.y).unwrap()),
            (
                "kind",
                TensorView::new(Dtype::U8, vec![10], &bad.kind).unwrap(),
            ),
        ];
        std::fs::write(&p, safetensors::serialize(views, None).unwrap()).unwrap();
        let e = Hg5::load(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("hg5_val.safetensors") && e.contains("label 9"),
            "{e}"
        );
        std::fs::write(&p, b"nonsense").unwrap();
        let e = Hg5::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("not a safetensors"), "{e}");
    }

    #[test]
    fn the_pinch_closes_thumb_and_index_at_every_scale() {
        let mut r = Rng::new(3);
        for i in 0..200 {
            let scale = 0.85 + 0.3 * (i as f64 / 199.0);
            let prof = profile(&mut r, Side::Right, scale).validate().unwrap();
            let pose = with_wrist(Shape::Pinch.pose(&mut r), 20.0, -20.0);
            let script = Script::from_toml(
                &script_toml(
                    "p",
                    &[PlanStep {
                        pose,
                        move_s: 0.1,
                        hold_s: 1.0,
                    }],
                ),
                "p",
            )
            .unwrap();
            let t = Operator::new(prof, &script, 1).sample(0.5);
            let d = (0..3)
                .map(|k| (t.keypoints[4][k] - t.keypoints[8][k]).powi(2))
                .sum::<f64>();
            assert!(d.sqrt() <= 0.010, "scale {scale}: {} mm", d.sqrt() * 1e3);
        }
    }

    #[test]
    fn random_empty_poses_stay_away_from_the_gestures() {
        let mut r = Rng::new(5);
        for _ in 0..500 {
            let c = curls(&random_pose(&mut r));
            for proto in PROTOTYPE_CURLS {
                let d = proto
                    .iter()
                    .zip(c.iter())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(d >= 0.3);
            }
        }
        // The prototypes are the curls of the middle of each gesture's ranges.
        let mid = |s: Shape| {
            let mut acc = [0.0; 5];
            let mut r = Rng::new(9);
            for _ in 0..2000 {
                let c = curls(&s.pose(&mut r));
                for k in 0..5 {
                    acc[k] += c[k] / 2000.0;
                }
            }
            acc
        };
        for (s, proto) in [Shape::Fist, Shape::Palm, Shape::Pinch, Shape::Switch]
            .into_iter()
            .zip(PROTOTYPE_CURLS)
        {
            let m = mid(s);
            for k in 0..5 {
                assert!(
                    (m[k] - proto[k]).abs() < 0.02,
                    "{s:?} digit {k}: {} vs {}",
                    m[k],
                    proto[k]
                );
            }
        }
    }

    #[test]
    fn left_hands_enter_leave_and_missing_frames_are_as_planned() {
        let c = SynthConfig::default();
        let mut seen = [0usize; 7];
        for i in 0..200 {
            let (x, kind) = sample(&c, SplitName::Train, Gesture::Empty, i).unwrap();
            seen[kind as usize] += 1;
            let zero_frames = (0..WINDOW)
                .filter(|k| {
                    x[k * FEATURES..(k + 1) * FEATURES]
                        .iter()
                        .all(|v| *v == 0.0)
                })
                .count();
            if kind == SampleKind::EnterLeave {
                assert!(zero_frames >= WINDOW - WINDOW / 3, "{zero_frames}");
            }
        }
        for k in [2, 3, 4, 5, 6] {
            assert!(seen[k] > 10, "kind {k}: {seen:?}");
        }
        assert_eq!(seen[0] + seen[1], 0);
    }

    #[test]
    fn bad_configs_are_refused() {
        for c in [
            SynthConfig {
                train_per_class: 0,
                ..SynthConfig::default()
            },
            SynthConfig {
                scale: [0.85, 1.0],
                ..SynthConfig::default()
            },
            SynthConfig {
                ood_noise_factor: f64::NAN,
                ..SynthConfig::default()
            },
        ] {
            assert!(c.validate().is_err());
        }
    }
}
