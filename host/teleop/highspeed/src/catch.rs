//! The ruler catch on the teleoperated high-speed hand (`docs/teleop/highspeed.md` section 10):
//! the operator holds the hand open, a ruler is released between its middle finger and its
//! two thumbs and falls through it; whoever commands the power posture first, the operator's
//! own gesture through the 1 kHz pipeline or a grasp trigger from outside it, closes the hand.
//! The experiment is the Fast Reactive Grasping paper's (Sec. IV-B-1, Fig. 7: the response
//! time `t = sqrt(2 d / g)` from the distance the ruler fell until the fingers held it) on the
//! hand of the high-speed hand paper (Sec. 2.2: 10 DoF, the middle finger opposing two
//! thumbs).
//!
//! - [`HandGeometry`]: the hand's forward kinematics, joint angles to the three fingertip pads
//!   and the fingertip cameras' poses in the hand frame;
//! - [`RulerDrop`]: the ruler's pose over time (at rest, then free fall);
//! - [`Operator`]: the operator model, the reaction time after the release and the power
//!   gesture ([`crate::timeline::Gesture`]) through the pipeline;
//! - [`CatchTrial`]: one trial on one 1 kHz clock (gesture, [`Teleop`], the plant, the ruler,
//!   the judge), steppable one millisecond at a time, with an optional posture command from
//!   outside per tick; [`operator_trial`] runs it with the operator alone.
//!
//! Frames, in mm: the hand frame has its origin at the middle of the palm plate, `x` along
//! the extended fingers, `y` from the thumbs toward the middle finger, `z` up (gravity is
//! `-z`). The cameras use the pinhole convention: `z` the optical axis (out of the pad), `x`
//! image right, `y` image down; with the hand open every camera's image down is `-z`, so the
//! falling ruler enters its view at the top.

use inhand_rng::{Rng, mix};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use thiserror::Error;

use inhand_teleop::clock::Time;

use crate::controller::{Controller, ControllerConfig, ControllerSpec};
use crate::plant::{HandPlant, JOINTS, Joint, PlantConfig};
use crate::points::GraspLabel;
use crate::timeline::{Gesture, Teleop, TimelineError, TimelineSpec};
use crate::tree::Cart;

/// Gravity, m/s^2 (the in-hand paper's `g`).
pub const G: f64 = 9.81;

/// The three fingers of the hand, in the order of the cameras.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Finger {
    Middle,
    LeftThumb,
    RightThumb,
}

impl Finger {
    pub const ALL: [Finger; 3] = [Finger::Middle, Finger::LeftThumb, Finger::RightThumb];

    pub fn name(self) -> &'static str {
        match self {
            Finger::Middle => "middle",
            Finger::LeftThumb => "left_thumb",
            Finger::RightThumb => "right_thumb",
        }
    }

    /// The finger's (root, tip, rotation) joints; the middle finger has no rotation.
    fn joints(self) -> (Joint, Joint, Option<Joint>) {
        match self {
            Finger::Middle => (Joint::MiddleRoot, Joint::MiddleTip, None),
            Finger::LeftThumb => (
                Joint::LeftThumbRoot,
                Joint::LeftThumbTip,
                Some(Joint::LeftThumbRotation),
            ),
            Finger::RightThumb => (
                Joint::RightThumbRoot,
                Joint::RightThumbTip,
                Some(Joint::RightThumbRotation),
            ),
        }
    }
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum CatchError {
    #[error("{field} = {value}: {reason}")]
    Field {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("the ruler's {field} = {value} mm: must be finite and positive")]
    Ruler { field: &'static str, value: f64 },
}

fn positive(field: &'static str, value: f64) -> Result<f64, CatchError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CatchError::Field {
            field,
            value,
            reason: "must be finite and positive",
        })
    }
}

fn not_negative(field: &'static str, value: f64) -> Result<f64, CatchError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CatchError::Field {
            field,
            value,
            reason: "must be finite and not negative",
        })
    }
}

/// The hand's dimensions as written, mm (*assumption*: the high-speed hand paper gives no
/// dimensions; these make the open pads 80 mm apart, the in-hand experiment's finger gap, with
/// links of a human finger's size).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HandSpec {
    /// Root link, joint to joint.
    pub root_mm: f64,
    /// Tip link, joint to the fingertip's end.
    pub tip_mm: f64,
    /// Where the pad and its camera sit along the tip link (0 at the tip joint, 1 at the end).
    pub pad_at: f64,
    /// Half the finger's thickness: the pad's surface lies this far from the link's axis.
    pub half_thickness_mm: f64,
    /// Distance between the middle finger's and the thumbs' link axes, open.
    pub gap_axes_mm: f64,
    /// The thumbs' bases above and below the middle finger's.
    pub thumb_spread_mm: f64,
    /// The wrist's centre behind the palm plate.
    pub wrist_mm: f64,
}

impl Default for HandSpec {
    fn default() -> Self {
        HandSpec {
            root_mm: 60.0,
            tip_mm: 40.0,
            pad_at: 0.6,
            half_thickness_mm: 8.0,
            gap_axes_mm: 96.0,
            thumb_spread_mm: 25.0,
            wrist_mm: 40.0,
        }
    }
}

/// A fingertip pad: its centre and its outward normal (toward the opposing fingers when the
/// hand is open), in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pad {
    pub centre: Vector3<f64>,
    pub normal: Vector3<f64>,
}

/// The hand's forward kinematics (a checked [`HandSpec`]).
///
/// Each finger flexes in its own plane: the root joint at the palm plate turns the root link
/// from `+x` toward the opposing side, the tip joint the tip link further. The thumbs'
/// rotation joints turn their flexion plane about the finger's own `x` axis toward the middle
/// finger (the paper's "rotation around the palm"). The wrist's flexion turns the hand about
/// `y`, its rotation about `x`, both about the wrist's centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandGeometry {
    spec: HandSpec,
}

impl HandGeometry {
    pub fn new(spec: HandSpec) -> Result<Self, CatchError> {
        for (field, v) in [
            ("root_mm", spec.root_mm),
            ("tip_mm", spec.tip_mm),
            ("half_thickness_mm", spec.half_thickness_mm),
            ("gap_axes_mm", spec.gap_axes_mm),
            ("wrist_mm", spec.wrist_mm),
        ] {
            positive(field, v)?;
        }
        not_negative("thumb_spread_mm", spec.thumb_spread_mm)?;
        if !(spec.pad_at.is_finite() && (0.0..=1.0).contains(&spec.pad_at)) {
            return Err(CatchError::Field {
                field: "pad_at",
                value: spec.pad_at,
                reason: "must lie in [0, 1]",
            });
        }
        if spec.gap_axes_mm <= 2.0 * spec.half_thickness_mm {
            return Err(CatchError::Field {
                field: "gap_axes_mm",
                value: spec.gap_axes_mm,
                reason: "must exceed the two fingers' thickness",
            });
        }
        Ok(HandGeometry { spec })
    }

    pub fn spec(&self) -> &HandSpec {
        &self.spec
    }

    /// The gap between opposing pads with the hand open, mm.
    pub fn open_gap_mm(&self) -> f64 {
        self.spec.gap_axes_mm - 2.0 * self.spec.half_thickness_mm
    }

    /// The base of a finger on the palm plate and the side it closes toward (`-1`: toward
    /// `-y`, the middle finger; `+1`: the thumbs).
    fn base(&self, finger: Finger) -> (Vector3<f64>, f64, f64) {
        let half = self.spec.gap_axes_mm / 2.0;
        match finger {
            Finger::Middle => (Vector3::new(0.0, half, 0.0), -1.0, 0.0),
            Finger::LeftThumb => (
                Vector3::new(0.0, -half, self.spec.thumb_spread_mm),
                1.0,
                -1.0,
            ),
            Finger::RightThumb => (
                Vector3::new(0.0, -half, -self.spec.thumb_spread_mm),
                1.0,
                1.0,
            ),
        }
    }

    /// The wrist's motion of the whole hand.
    fn wrist(&self, theta: &[f64; JOINTS]) -> Isometry3<f64> {
        let centre = Translation3::new(-self.spec.wrist_mm, 0.0, 0.0);
        let r = UnitQuaternion::from_axis_angle(
            &Vector3::x_axis(),
            theta[Joint::WristRotation.index()],
        ) * UnitQuaternion::from_axis_angle(
            &Vector3::y_axis(),
            theta[Joint::WristFlexion.index()],
        );
        centre * Isometry3::from_parts(Translation3::identity(), r) * centre.inverse()
    }

    /// The pad of `finger` at the joint angles `theta`, in the hand frame.
    pub fn pad(&self, finger: Finger, theta: &[f64; JOINTS]) -> Pad {
        let (base, side, tilt) = self.base(finger);
        let (root, tip, rotation) = finger.joints();
        let (q1, q2) = (theta[root.index()], theta[tip.index()]);
        // In the flexion plane: x along the finger, `side` y toward the opposing fingers.
        let dir = |a: f64| Vector3::new(a.cos(), side * a.sin(), 0.0);
        let s = &self.spec;
        let along = dir(q1) * s.root_mm + dir(q1 + q2) * (s.tip_mm * s.pad_at);
        let normal = Vector3::new(-(q1 + q2).sin(), side * (q1 + q2).cos(), 0.0);
        // The rotation joint turns the flexion plane about the finger's x axis: a positive
        // angle tilts the closing direction toward the middle finger's height.
        let rho = rotation.map_or(0.0, |j| theta[j.index()]);
        let turn = Rotation3::from_axis_angle(&Vector3::x_axis(), side * tilt * rho);
        let wrist = self.wrist(theta);
        let centre = base + turn * (along + normal * s.half_thickness_mm);
        Pad {
            centre: wrist.transform_point(&centre.into()).coords,
            normal: wrist.rotation * (turn * normal),
        }
    }

    /// The fingertip camera of `finger`: at the pad's centre, looking along its normal, image
    /// down toward `-z` of the hand when open (camera frame: `z` optical axis, `x` right,
    /// `y` down).
    pub fn camera(&self, finger: Finger, theta: &[f64; JOINTS]) -> Isometry3<f64> {
        let pad = self.pad(finger, theta);
        let z = pad.normal.normalize();
        let down = self.wrist(theta).rotation * -Vector3::z();
        let y = (down - z * z.dot(&down)).normalize();
        let x = y.cross(&z);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Isometry3::from_parts(
            Translation3::from(pad.centre),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// The three cameras, in [`Finger::ALL`] order.
    pub fn cameras(&self, theta: &[f64; JOINTS]) -> [Isometry3<f64>; 3] {
        Finger::ALL.map(|f| self.camera(f, theta))
    }
}

/// The ruler and its drop as written (mm, ms, degrees).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RulerSpec {
    /// A 30 cm ruler (*assumption*; the in-hand paper does not give its size).
    pub length_mm: f64,
    pub width_mm: f64,
    pub thickness_mm: f64,
    /// The lower end's height above the pads' centre line at the release: just above the
    /// fingertip cameras' view (the in-hand paper: "dropped from above a few millimeters").
    pub start_above_mm: f64,
    /// Where along `x` the ruler's middle falls, mm from the palm plate (`None`: where the
    /// pads meet the ruler plane on the power closure, [`RulerDrop::aim_x_mm`]).
    pub x_mm: Option<f64>,
    /// SD of the drop's offset along `x` ("unsuitable finger position", one of the paper's
    /// failure causes) and of its tilt in its own plane.
    pub offset_sd_mm: f64,
    pub tilt_sd_deg: f64,
}

impl Default for RulerSpec {
    fn default() -> Self {
        RulerSpec {
            length_mm: 300.0,
            width_mm: 30.0,
            thickness_mm: 2.0,
            start_above_mm: 25.0,
            x_mm: None,
            offset_sd_mm: 10.0,
            tilt_sd_deg: 3.0,
        }
    }
}

/// The ruler's state at one instant, in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RulerPose {
    /// The ruler's centre and orientation: its long axis along the pose's `z`, its width along
    /// `x`, its thickness along `y` (the flat faces toward the fingers).
    pub pose: Isometry3<f64>,
    /// How far it has fallen since the release, mm.
    pub fallen_mm: f64,
}

/// One drop: the ruler at rest until `release_ms`, then falling freely (no air resistance,
/// the in-hand paper's model), in the plane `y = 0` midway between the opposing pads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RulerDrop {
    spec: RulerSpec,
    release_ms: f64,
    centre: Vector3<f64>,
    tilt_rad: f64,
}

impl RulerDrop {
    /// The drop with its offset and tilt drawn from `rng`.
    pub fn new(
        spec: RulerSpec,
        hand: &HandGeometry,
        release_ms: f64,
        rng: &mut Rng,
    ) -> Result<Self, CatchError> {
        for (field, v) in [
            ("length_mm", spec.length_mm),
            ("width_mm", spec.width_mm),
            ("thickness_mm", spec.thickness_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CatchError::Ruler { field, value: v });
            }
        }
        not_negative("start_above_mm", spec.start_above_mm)?;
        not_negative("offset_sd_mm", spec.offset_sd_mm)?;
        not_negative("tilt_sd_deg", spec.tilt_sd_deg)?;
        not_negative("release_ms", release_ms)?;
        if spec.thickness_mm >= hand.open_gap_mm() {
            return Err(CatchError::Ruler {
                field: "thickness_mm (wider than the open hand)",
                value: spec.thickness_mm,
            });
        }
        let x = match spec.x_mm {
            Some(x) => not_negative("x_mm", x)?,
            None => Self::aim_x_mm(hand, spec.thickness_mm),
        };
        let offset = spec.offset_sd_mm * rng.normal() as f64;
        let tilt = (spec.tilt_sd_deg * rng.normal() as f64).to_radians();
        // The lower end `start_above_mm` above the pads' centre line (z = 0).
        let centre = Vector3::new(x + offset, 0.0, spec.start_above_mm + spec.length_mm / 2.0);
        Ok(RulerDrop {
            spec,
            release_ms,
            centre,
            tilt_rad: tilt,
        })
    }

    /// Where along `x` the middle finger's pad reaches the ruler plane when the root and tip
    /// joints close together (the power posture moves both by the same angle): the operator
    /// holds the hand so that the ruler falls where the fingers will pinch it. Found by
    /// bisection on the closing angle.
    pub fn aim_x_mm(hand: &HandGeometry, thickness_mm: f64) -> f64 {
        let at = |q: f64| {
            let mut theta = [0.0; JOINTS];
            theta[Joint::MiddleRoot.index()] = q;
            theta[Joint::MiddleTip.index()] = q;
            hand.pad(Finger::Middle, &theta).centre
        };
        let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if at(mid).y > thickness_mm / 2.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        at(0.5 * (lo + hi)).x
    }

    pub fn spec(&self) -> &RulerSpec {
        &self.spec
    }

    pub fn release_ms(&self) -> f64 {
        self.release_ms
    }

    /// The ruler's centre before the release, in the hand frame, mm.
    pub fn centre_at_release(&self) -> Vector3<f64> {
        self.centre
    }

    /// The ruler's tilt in its own plane (about `y`), rad.
    pub fn tilt_rad(&self) -> f64 {
        self.tilt_rad
    }

    /// The fall at `t_ms` from the start: `g t^2 / 2` after the release.
    pub fn fallen_mm(&self, t_ms: f64) -> f64 {
        let t = ((t_ms - self.release_ms) / 1000.0).max(0.0);
        0.5 * G * t * t * 1000.0
    }

    /// The ruler at `t_ms` from the start.
    pub fn at(&self, t_ms: f64) -> RulerPose {
        let fallen = self.fallen_mm(t_ms);
        let centre = self.centre - Vector3::z() * fallen;
        RulerPose {
            pose: Isometry3::from_parts(
                Translation3::from(centre),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.tilt_rad),
            ),
            fallen_mm: fallen,
        }
    }
}

/// The judge's limits as written, mm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JudgeSpec {
    /// Half a pad's height and width: the pad holds the ruler over this square.
    pub pad_half_mm: f64,
    /// Overlap of pad and ruler across the ruler's width needed to hold it.
    pub min_overlap_mm: f64,
    /// Length of ruler that must lie over a pad when it closes.
    pub min_grip_mm: f64,
    /// The pad's give: a pad is closed on the ruler plane this far short of it.
    pub clearance_mm: f64,
}

impl Default for JudgeSpec {
    /// The in-hand experiment's (`host/scenario`'s catch geometry): 16 mm pads, 6 mm overlap,
    /// 8 mm grip, 1.5 mm give.
    fn default() -> Self {
        JudgeSpec {
            pad_half_mm: 8.0,
            min_overlap_mm: 6.0,
            min_grip_mm: 8.0,
            clearance_mm: 1.5,
        }
    }
}

/// How a trial ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Caught,
    /// The pads closed beside the ruler (the drop's offset).
    ClosedBeside,
    /// The pads closed before the ruler reached them.
    ClosedEarly,
    /// The ruler had passed the pads when they closed.
    FellThrough,
    /// The pads never closed before the trial's end.
    Timeout,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Caught => "caught",
            Outcome::ClosedBeside => "closed_beside",
            Outcome::ClosedEarly => "closed_early",
            Outcome::FellThrough => "fell_through",
            Outcome::Timeout => "timeout",
        }
    }
}

/// The catch's judge: the hand has *closed* when the middle finger's pad and at least one
/// thumb's pad have reached the ruler's faces (a pad's surface within the give of the ruler
/// plane); the ruler is *caught* when, at that instant, it lies over the middle pad and over a
/// closed thumb pad, each by at least the grip length along it and the overlap across it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judge {
    spec: JudgeSpec,
}

impl Judge {
    pub fn new(spec: JudgeSpec) -> Result<Self, CatchError> {
        positive("pad_half_mm", spec.pad_half_mm)?;
        not_negative("min_overlap_mm", spec.min_overlap_mm)?;
        not_negative("min_grip_mm", spec.min_grip_mm)?;
        not_negative("clearance_mm", spec.clearance_mm)?;
        Ok(Judge { spec })
    }

    /// A pad has reached the ruler plane (`y` = +-thickness / 2 plus the give).
    fn at_plane(&self, pad: &Pad, thickness_mm: f64) -> bool {
        pad.centre.y.abs() <= thickness_mm / 2.0 + self.spec.clearance_mm
    }

    /// How the pad square overlaps the ruler (in the ruler's own frame): along its length,
    /// across its width, mm.
    fn overlap(&self, pad: &Pad, ruler: &RulerPose, spec: &RulerSpec) -> (f64, f64) {
        let local = ruler.pose.inverse_transform_point(&pad.centre.into());
        let h = self.spec.pad_half_mm;
        let span = |c: f64, half: f64| ((c + h).min(half) - (c - h).max(-half)).max(0.0);
        (
            span(local.z, spec.length_mm / 2.0),
            span(local.x, spec.width_mm / 2.0),
        )
    }

    /// The outcome if the hand has closed now, `None` while it is still open.
    pub fn judge(
        &self,
        hand: &HandGeometry,
        theta: &[f64; JOINTS],
        ruler: &RulerPose,
        spec: &RulerSpec,
    ) -> Option<Outcome> {
        let pads = Finger::ALL.map(|f| hand.pad(f, theta));
        let closed = pads.map(|p| self.at_plane(&p, spec.thickness_mm));
        if !(closed[0] && (closed[1] || closed[2])) {
            return None;
        }
        let holds = |p: &Pad| {
            let (along, across) = self.overlap(p, ruler, spec);
            (
                along >= self.spec.min_grip_mm,
                across >= self.spec.min_overlap_mm,
            )
        };
        let middle = holds(&pads[0]);
        let thumbs: Vec<(bool, bool)> = (1..3)
            .filter(|&i| closed[i])
            .map(|i| holds(&pads[i]))
            .collect();
        if middle.0 && middle.1 && thumbs.iter().any(|&(a, b)| a && b) {
            return Some(Outcome::Caught);
        }
        let lengthwise = middle.0 && thumbs.iter().any(|t| t.0);
        if lengthwise {
            return Some(Outcome::ClosedBeside);
        }
        // Not over the pads along its length: above them (early) or already past.
        let local = ruler.pose.inverse_transform_point(&pads[0].centre.into());
        if local.z < 0.0 {
            Some(Outcome::ClosedEarly)
        } else {
            Some(Outcome::FellThrough)
        }
    }
}

/// The operator model of the comparison, as written (ms).
///
/// *Reaction*: the Fast Reactive Grasping paper's four persons caught the same falling ruler
/// with their own fingers in 168-180 ms (medians, Sec. IV-B-1); the operator here sees the
/// ruler fall and starts the power gesture after a reaction drawn uniformly from that range
/// (*assumption*: the persons' times end with their fingers on the ruler, so they hold a
/// short finger travel beside the reaction; taking them as the onset makes the operator that
/// travel slower). *Gesture*: the high-speed hand paper's human closure, 150 ms from motion
/// start to the grasp form, minimum jerk (Sec. 4.3, Fig. 15), through the 1 kHz pipeline
/// (features, tree, debounce, link, controller).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorSpec {
    pub reaction_min_ms: f64,
    pub reaction_max_ms: f64,
    pub closure_ms: f64,
}

impl Default for OperatorSpec {
    fn default() -> Self {
        OperatorSpec {
            reaction_min_ms: 168.0,
            reaction_max_ms: 180.0,
            closure_ms: 150.0,
        }
    }
}

/// One trial's settings as written.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchSpec {
    pub hand: HandSpec,
    pub ruler: RulerSpec,
    pub judge: JudgeSpec,
    pub operator: OperatorSpec,
    /// The earliest release, ms from the start: the operator's open hand is then armed (the
    /// debounce has accepted non-grasp).
    pub settle_ms: f64,
    /// The release falls uniformly in `settle_ms .. settle_ms + release_spread_ms` (so a
    /// trigger's camera period is met at a random phase).
    pub release_spread_ms: f64,
    /// The trial ends this long after the release, ms.
    pub timeout_ms: f64,
    /// The pipeline's debounce and network (the paper's).
    pub debounce_frames: u16,
    pub network: crate::link::NetworkSpec,
}

impl Default for CatchSpec {
    /// Release 100-200 ms after the start (over one in-hand camera period of 96 ms), the
    /// trial 700 ms after it (the in-hand catch's), the paper's debounce of 10 frames and
    /// 2-3 ms network.
    fn default() -> Self {
        CatchSpec {
            hand: HandSpec::default(),
            ruler: RulerSpec::default(),
            judge: JudgeSpec::default(),
            operator: OperatorSpec::default(),
            settle_ms: 100.0,
            release_spread_ms: 100.0,
            timeout_ms: 700.0,
            debounce_frames: crate::debounce::DEFAULT_FRAMES,
            network: crate::link::NetworkSpec::paper(),
        }
    }
}

/// The operator: when they start the gesture.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Operator {
    pub reaction_ms: f64,
    pub onset_ms: f64,
}

/// Errors of a trial.
#[derive(Debug, Error)]
pub enum TrialError {
    #[error("catch: {0}")]
    Catch(#[from] CatchError),
    #[error("pipeline: {0}")]
    Timeline(#[from] TimelineError),
}

/// What one millisecond of a trial produced.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchTick {
    /// The tick's time, ms from the start (the frame's exposure end and the controller's tick).
    pub t_ms: f64,
    /// The pipeline was armed (debounced non-grasp) in this tick.
    pub armed: bool,
    /// The operator's closure fraction (0 open, 1 the power form).
    pub operator_closure: f64,
    /// The tree's and the debounce's labels of this frame (255 none).
    pub raw: u8,
    pub decided: u8,
    /// The controller's applied posture (255 none).
    pub posture: u8,
    /// A command from outside was taken in this tick.
    pub commanded: bool,
    /// The ruler's fall so far, mm.
    pub fallen_mm: f64,
}

/// How a trial ended, with its times (ms after the release unless said otherwise).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchResult {
    pub outcome: Outcome,
    pub release_ms: f64,
    pub operator: Operator,
    /// The pads closed on the ruler plane (`None`: timeout); the in-hand paper's response
    /// time `sqrt(2 d / g)` with `d` the fall then.
    pub closed_ms: Option<f64>,
    pub fallen_mm: Option<f64>,
    /// The tree first labelled the power grasp; the debounce accepted it; the controller
    /// switched to its posture on the operator's datagram.
    pub recognised_ms: Option<f64>,
    pub decided_ms: Option<f64>,
    pub control_ms: Option<f64>,
    /// A command from outside was first taken.
    pub commanded_ms: Option<f64>,
    /// The drop's offset along `x` from its aim, mm.
    pub offset_mm: f64,
}

/// One trial on one 1 kHz clock.
pub struct CatchTrial {
    hand: HandGeometry,
    judge: Judge,
    drop: RulerDrop,
    gesture: Gesture,
    teleop: Teleop,
    operator: Operator,
    aim_x_mm: f64,
    timeout_ms: f64,
    result: Option<CatchResult>,
    recognised: Option<f64>,
    decided: Option<f64>,
    control: Option<f64>,
    commanded: Option<f64>,
}

impl CatchTrial {
    /// Trial `trial` of `seed`: its release time, the ruler's offset and tilt, the operator's
    /// reaction, the CNN-like noise and the network's faults depend only on `(seed, trial)`.
    pub fn new(
        spec: &CatchSpec,
        tree: Cart,
        plant: PlantConfig,
        controller: ControllerSpec,
        seed: u64,
        trial: u64,
    ) -> Result<Self, TrialError> {
        let hand = HandGeometry::new(spec.hand)?;
        let judge = Judge::new(spec.judge)?;
        not_negative("settle_ms", spec.settle_ms)?;
        not_negative("release_spread_ms", spec.release_spread_ms)?;
        positive("timeout_ms", spec.timeout_ms)?;
        let op = spec.operator;
        not_negative("reaction_min_ms", op.reaction_min_ms)?;
        if !(op.reaction_max_ms.is_finite() && op.reaction_max_ms >= op.reaction_min_ms) {
            return Err(CatchError::Field {
                field: "reaction_max_ms",
                value: op.reaction_max_ms,
                reason: "must be finite and not below reaction_min_ms",
            }
            .into());
        }
        let trial_seed = mix(seed, trial);
        let mut rng = Rng::new(mix(trial_seed, 0xca7c));
        let release_ms = spec.settle_ms + spec.release_spread_ms * rng.f32() as f64;
        let drop = RulerDrop::new(spec.ruler, &hand, release_ms, &mut rng)?;
        let reaction_ms =
            op.reaction_min_ms + (op.reaction_max_ms - op.reaction_min_ms) * rng.f32() as f64;
        let operator = Operator {
            reaction_ms,
            onset_ms: release_ms + reaction_ms,
        };
        let gesture = Gesture::new(
            GraspLabel::Power,
            operator.onset_ms,
            op.closure_ms,
            mix(trial_seed, 0x9e5),
        )?;
        let timeline = TimelineSpec {
            grasp: GraspLabel::Power,
            closure_ms: op.closure_ms,
            debounce_frames: spec.debounce_frames,
            result_frames: 1,
            network: crate::link::NetworkSpec {
                seed: mix(trial_seed, spec.network.seed),
                ..spec.network
            },
            frames: 0,
            seed: trial_seed,
        };
        let teleop = Teleop::new(&timeline, tree, &gesture.calibration(), plant, controller)?;
        Ok(CatchTrial {
            aim_x_mm: spec
                .ruler
                .x_mm
                .unwrap_or_else(|| RulerDrop::aim_x_mm(&hand, spec.ruler.thickness_mm)),
            hand,
            judge,
            drop,
            gesture,
            teleop,
            operator,
            timeout_ms: release_ms + spec.timeout_ms,
            result: None,
            recognised: None,
            decided: None,
            control: None,
            commanded: None,
        })
    }

    /// The time of the next tick, ms from the start.
    pub fn now_ms(&self) -> f64 {
        self.teleop.frames() as f64
    }

    pub fn release_ms(&self) -> f64 {
        self.drop.release_ms()
    }

    pub fn operator(&self) -> Operator {
        self.operator
    }

    pub fn hand(&self) -> &HandGeometry {
        &self.hand
    }

    /// The pipeline's arming rule now.
    pub fn armed(&self) -> bool {
        self.teleop.armed()
    }

    /// The hand's joint angles now, rad.
    pub fn angles(&self) -> [f64; JOINTS] {
        self.teleop.angles()
    }

    /// The three fingertip cameras' poses now, in the hand frame ([`Finger::ALL`] order).
    pub fn cameras(&self) -> [Isometry3<f64>; 3] {
        self.hand.cameras(&self.teleop.angles())
    }

    /// The ruler at `t_ms` (any time: the in-hand cameras expose between the ticks).
    pub fn ruler_at(&self, t_ms: f64) -> RulerPose {
        self.drop.at(t_ms)
    }

    pub fn ruler(&self) -> &RulerDrop {
        &self.drop
    }

    /// The result once the hand closed or the trial timed out.
    pub fn result(&self) -> Option<&CatchResult> {
        self.result.as_ref()
    }

    /// One millisecond: `command` (a posture from outside the pipeline, e.g. the grasp
    /// trigger's power posture) is handed to the controller before the frame's tick; then the
    /// operator's frame runs through the pipeline and the hand moves, and the judge looks at
    /// the hand and the ruler at the tick's end. After the result, ticks change nothing but
    /// the time.
    pub fn tick(&mut self, command: Option<GraspLabel>) -> Result<CatchTick, TrialError> {
        let t = self.now_ms();
        let commanded = match command {
            Some(label) if self.result.is_none() => self.teleop.command(label),
            _ => false,
        };
        if commanded && self.commanded.is_none() {
            self.commanded = Some(t);
        }
        let (closure, points) = self.gesture.frame(t);
        let rec = self.teleop.tick(&points)?;
        let release = self.drop.release_ms();
        let after = |at: &mut Option<f64>, hit: bool| {
            if hit && at.is_none() && t >= release {
                *at = Some(t);
            }
        };
        after(&mut self.recognised, rec.raw == Some(GraspLabel::Power));
        after(&mut self.decided, rec.decided == Some(GraspLabel::Power));
        after(
            &mut self.control,
            rec.control.switched && rec.control.label == Some(GraspLabel::Power),
        );
        // The judge at the tick's end (the plant's angles after it).
        let t_end = t + 1.0;
        let ruler = self.drop.at(t_end);
        if self.result.is_none() {
            let theta = self.teleop.angles();
            let outcome = self
                .judge
                .judge(&self.hand, &theta, &ruler, self.drop.spec())
                .map(|o| (o, Some(t_end)));
            let outcome =
                outcome.or((t_end >= self.timeout_ms).then_some((Outcome::Timeout, None)));
            if let Some((outcome, closed)) = outcome {
                let rel = |v: Option<f64>| v.map(|v| v - release);
                self.result = Some(CatchResult {
                    outcome,
                    release_ms: release,
                    operator: self.operator,
                    closed_ms: rel(closed),
                    fallen_mm: closed.map(|_| ruler.fallen_mm),
                    recognised_ms: rel(self.recognised),
                    decided_ms: rel(self.decided),
                    control_ms: rel(self.control),
                    commanded_ms: rel(self.commanded),
                    offset_mm: self.drop.centre_at_release().x - self.aim_x_mm,
                });
            }
        }
        let n = |l: Option<GraspLabel>| l.map_or(crate::link::LABEL_UNKNOWN, GraspLabel::number);
        Ok(CatchTick {
            t_ms: t,
            armed: rec.armed,
            operator_closure: closure,
            raw: n(rec.raw),
            decided: n(rec.decided),
            posture: n(rec.control.label),
            commanded,
            fallen_mm: ruler.fallen_mm,
        })
    }
}

/// Runs trial `trial` of `seed` with the operator alone (no command from outside) until the
/// hand closes or the trial times out.
pub fn operator_trial(
    spec: &CatchSpec,
    tree: &Cart,
    plant: PlantConfig,
    controller: ControllerSpec,
    seed: u64,
    trial: u64,
) -> Result<CatchResult, TrialError> {
    let mut t = CatchTrial::new(spec, tree.clone(), plant, controller, seed, trial)?;
    loop {
        t.tick(None)?;
        if let Some(r) = t.result() {
            return Ok(*r);
        }
    }
}

/// The time for the power posture's step from the open hand to bring the middle finger's pad
/// onto the ruler plane, ms (the robot's share of a response), through the controller and the
/// plant with no ruler in the way; `None` if it does not get there within `ticks`.
pub fn closing_ms(
    hand: &HandGeometry,
    thickness_mm: f64,
    judge: &JudgeSpec,
    plant: PlantConfig,
    controller: ControllerSpec,
    ticks: usize,
) -> Result<Option<f64>, TrialError> {
    let posture = controller.postures[usize::from(GraspLabel::Power.number())];
    let mut hp = HandPlant::new(plant, [0.0; JOINTS]).map_err(TimelineError::from)?;
    let config = ControllerConfig::new(controller).map_err(TimelineError::from)?;
    let mut c = Controller::new(config, Time::ZERO);
    c.set_reference(posture).map_err(TimelineError::from)?;
    let reach = thickness_mm / 2.0 + judge.clearance_mm;
    for k in 0..ticks {
        let enc = hp.read();
        let out = c.tick(Time::from_millis(k as u64), &[], &enc);
        hp.step(out.torque);
        if hand.pad(Finger::Middle, &hp.angles()).centre.y <= reach {
            return Ok(Some((k + 1) as f64));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_rng::Rng;
    use proptest::prelude::*;

    fn shipped() -> Cart {
        Cart::from_json(include_str!("../../../../weights/highspeed_tree.json")).unwrap()
    }

    fn hand() -> HandGeometry {
        HandGeometry::new(HandSpec::default()).unwrap()
    }

    fn setup() -> (PlantConfig, ControllerSpec) {
        let plant = PlantConfig::default();
        (plant, ControllerSpec::for_plant(&plant))
    }

    /// The plain reference: the finger as a chain of rigid transforms (wrist, base, rotation
    /// joint, root joint, root link, tip joint, along the tip link, out to the pad's surface).
    fn pad_by_chain(
        h: &HandSpec,
        finger: Finger,
        theta: &[f64; JOINTS],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let half = h.gap_axes_mm / 2.0;
        let (base, side, tilt) = match finger {
            Finger::Middle => (Vector3::new(0.0, half, 0.0), -1.0, 0.0),
            Finger::LeftThumb => (Vector3::new(0.0, -half, h.thumb_spread_mm), 1.0, -1.0),
            Finger::RightThumb => (Vector3::new(0.0, -half, -h.thumb_spread_mm), 1.0, 1.0),
        };
        let (root, tip, rotation) = finger.joints();
        let rho = rotation.map_or(0.0, |j| theta[j.index()]);
        let rz = |a: f64| Isometry3::rotation(Vector3::z() * (side * a));
        let tx = |d: f64| Isometry3::translation(d, 0.0, 0.0);
        let wc = Isometry3::translation(-h.wrist_mm, 0.0, 0.0);
        let wrist = wc
            * Isometry3::rotation(Vector3::x() * theta[Joint::WristRotation.index()])
            * Isometry3::rotation(Vector3::y() * theta[Joint::WristFlexion.index()])
            * wc.inverse();
        let chain = wrist
            * Isometry3::translation(base.x, base.y, base.z)
            * Isometry3::rotation(Vector3::x() * (side * tilt * rho))
            * rz(theta[root.index()])
            * tx(h.root_mm)
            * rz(theta[tip.index()])
            * tx(h.tip_mm * h.pad_at);
        let normal = chain.rotation * Vector3::new(0.0, side, 0.0);
        let centre =
            chain.transform_point(&Vector3::new(0.0, side * h.half_thickness_mm, 0.0).into());
        (centre.coords, normal)
    }

    #[test]
    fn open_hand_pads_face_each_other_80_mm_apart() {
        let h = hand();
        let open = [0.0; JOINTS];
        let m = h.pad(Finger::Middle, &open);
        let l = h.pad(Finger::LeftThumb, &open);
        assert!(
            (m.centre - Vector3::new(84.0, 40.0, 0.0)).norm() < 1e-12,
            "{m:?}"
        );
        assert!(
            (l.centre - Vector3::new(84.0, -40.0, 25.0)).norm() < 1e-12,
            "{l:?}"
        );
        assert!((m.normal + Vector3::y()).norm() < 1e-12);
        assert!((l.normal - Vector3::y()).norm() < 1e-12);
        assert_eq!(h.open_gap_mm(), 80.0);
        // Each camera looks across the gap with the image's down toward -z: a point below the
        // middle finger's camera, across the gap, lies below the image centre.
        let cam = h.camera(Finger::Middle, &open);
        let p = cam.inverse_transform_point(&Vector3::new(84.0, 0.0, -10.0).into());
        assert!(
            (p.z - 40.0).abs() < 1e-9 && p.y > 9.9 && p.x.abs() < 1e-9,
            "{p:?}"
        );
        let cam = h.camera(Finger::RightThumb, &open);
        let p = cam.inverse_transform_point(&Vector3::new(94.0, 0.0, -25.0).into());
        assert!((p.z - 40.0).abs() < 1e-9 && p.y.abs() < 1e-9, "{p:?}");
        // The views are mirrored: +x of the hand is image right for the thumbs only.
        assert!(p.x > 9.9, "{p:?}");
    }

    proptest! {
        /// The closed-form kinematics against the chain of rigid transforms, and every camera
        /// frame a proper rotation whose optical axis is the pad's normal.
        #[test]
        fn kinematics_match_the_chain(
            q in proptest::collection::vec(-1.0f64..1.8, JOINTS),
        ) {
            let h = hand();
            let mut theta = [0.0; JOINTS];
            theta.copy_from_slice(&q);
            for f in Finger::ALL {
                let pad = h.pad(f, &theta);
                let (c, n) = pad_by_chain(h.spec(), f, &theta);
                prop_assert!((pad.centre - c).norm() < 1e-9, "{:?} {} {}", f, pad.centre, c);
                prop_assert!((pad.normal - n).norm() < 1e-12);
                let cam = h.camera(f, &theta);
                let r = cam.rotation.to_rotation_matrix();
                prop_assert!((r.matrix().determinant() - 1.0).abs() < 1e-9);
                prop_assert!((r * Vector3::z() - n).norm() < 1e-9);
                prop_assert!((cam.translation.vector - c).norm() < 1e-9);
            }
        }

        /// Free fall from rest after the release, at rest before it.
        #[test]
        fn the_ruler_falls_freely(release in 0.0f64..300.0, dt in 0.0f64..500.0, seed in 0u64..1000) {
            let h = hand();
            let d = RulerDrop::new(RulerSpec::default(), &h, release, &mut Rng::new(seed)).unwrap();
            let before = d.at(release * 0.5);
            prop_assert_eq!(before.fallen_mm, 0.0);
            prop_assert_eq!(before.pose.translation.vector, d.centre_at_release());
            let p = d.at(release + dt);
            let want = 0.5 * G * (dt / 1000.0).powi(2) * 1000.0;
            prop_assert!((p.fallen_mm - want).abs() < 1e-9 * want.max(1.0));
            prop_assert!(((d.centre_at_release().z - p.pose.translation.z) - want).abs() < 1e-9 * want.max(1.0));
            // The response time of the in-hand paper inverts the fall.
            let t = (2.0 * p.fallen_mm / 1000.0 / G).sqrt() * 1000.0;
            prop_assert!((t - dt).abs() < 1e-6);
        }
    }

    /// The judge on hand-placed rulers: over the pads, above them, past them, beside them, and
    /// the open hand not closed at all.
    #[test]
    fn the_judge_on_placed_rulers() {
        let h = hand();
        let j = Judge::new(JudgeSpec::default()).unwrap();
        let spec = RulerSpec::default();
        let aim = RulerDrop::aim_x_mm(&h, spec.thickness_mm);
        // The pads closed: both joints of every finger at the angle that brings the middle pad
        // onto the plane.
        let mut closed = [0.0; JOINTS];
        let (mut lo, mut hi) = (0.0, 1.5);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            closed[0] = mid;
            closed[1] = mid;
            if h.pad(Finger::Middle, &closed).centre.y > 1.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        for (r, t) in [(2, 3), (5, 6)] {
            closed[r] = closed[0];
            closed[t] = closed[0];
        }
        assert!((h.pad(Finger::Middle, &closed).centre.x - aim).abs() < 1e-6);
        let ruler = |x: f64, centre_z: f64| RulerPose {
            pose: Isometry3::translation(x, 0.0, centre_z),
            fallen_mm: 0.0,
        };
        let at = |p: &RulerPose, theta: &[f64; JOINTS]| j.judge(&h, theta, p, &spec);
        assert_eq!(at(&ruler(aim, 0.0), &[0.0; JOINTS]), None);
        assert_eq!(at(&ruler(aim, 100.0), &closed), Some(Outcome::Caught));
        assert_eq!(at(&ruler(aim, 200.0), &closed), Some(Outcome::ClosedEarly));
        assert_eq!(at(&ruler(aim, -200.0), &closed), Some(Outcome::FellThrough));
        assert_eq!(
            at(&ruler(aim + 25.0, 100.0), &closed),
            Some(Outcome::ClosedBeside)
        );
        // The thumbs' pads are 25 mm above and below the middle's: a ruler whose lower end is
        // just below the middle pad is held by the middle and the upper thumb only.
        let low = ruler(aim, 150.0 - 9.0);
        assert_eq!(at(&low, &closed), Some(Outcome::Caught));
    }

    #[test]
    fn the_power_posture_reaches_the_ruler_plane_within_the_robot_budget() {
        let (plant, cs) = setup();
        let t = closing_ms(&hand(), 2.0, &JudgeSpec::default(), plant, cs, 100)
            .unwrap()
            .unwrap();
        // The paper's 36 ms is to +-10 % of the whole 0.8 rad step; the pads meet the ruler
        // partway through it.
        assert!((5.0..36.0).contains(&t), "{t}");
    }

    #[test]
    fn the_operator_alone_is_armed_before_the_release_and_closes_after_reaction_and_gesture() {
        let (plant, cs) = setup();
        let spec = CatchSpec::default();
        let mut t = CatchTrial::new(&spec, shipped(), plant, cs, 1, 0).unwrap();
        let release = t.release_ms();
        assert!((100.0..200.0).contains(&release));
        let mut armed_at = None;
        while t.result().is_none() {
            let tick = t.tick(None).unwrap();
            if tick.armed && armed_at.is_none() {
                armed_at = Some(tick.t_ms);
            }
            assert!(!tick.commanded);
        }
        // Armed once the debounce accepted the open hand (N + 1 = 11 frames).
        assert_eq!(armed_at, Some(10.0));
        let r = *t.result().unwrap();
        let op = r.operator;
        assert!((168.0..=180.0).contains(&op.reaction_ms), "{op:?}");
        let rec = r.recognised_ms.unwrap() - op.reaction_ms;
        // The gesture becomes recognisable about halfway into the 150 ms closure (the paper:
        // about 80 ms), the debounce adds its 10 frames.
        assert!((50.0..100.0).contains(&rec), "{r:?}");
        assert_eq!(r.decided_ms.unwrap() - r.recognised_ms.unwrap(), 10.0);
        let closed = r.closed_ms.unwrap();
        assert!(
            closed > r.control_ms.unwrap() && closed < r.control_ms.unwrap() + 36.0,
            "{r:?}"
        );
        assert_eq!(r.commanded_ms, None);
        // The fall then is the in-hand paper's response time read backwards.
        let d = r.fallen_mm.unwrap();
        assert!(((2.0 * d / 1000.0 / G).sqrt() * 1000.0 - closed).abs() < 1e-6);
        // A 30 cm ruler is past the pads after about 260 ms: the operator's path is too slow.
        assert_eq!(r.outcome, Outcome::FellThrough, "{r:?}");
        // The same trial again is the same.
        let again = operator_trial(&spec, &shipped(), plant, cs, 1, 0).unwrap();
        assert_eq!(again, r);
    }

    #[test]
    fn a_command_from_outside_closes_the_hand_and_catches() {
        let (plant, cs) = setup();
        let spec = CatchSpec {
            ruler: RulerSpec {
                offset_sd_mm: 0.0,
                tilt_sd_deg: 0.0,
                ..RulerSpec::default()
            },
            ..CatchSpec::default()
        };
        let mut t = CatchTrial::new(&spec, shipped(), plant, cs, 3, 1).unwrap();
        let fire = t.release_ms().ceil() + 100.0;
        while t.result().is_none() {
            let cmd = (t.now_ms() >= fire).then_some(GraspLabel::Power);
            t.tick(cmd).unwrap();
        }
        let r = *t.result().unwrap();
        assert_eq!(r.outcome, Outcome::Caught, "{r:?}");
        let robot = closing_ms(&hand(), 2.0, &JudgeSpec::default(), plant, cs, 100)
            .unwrap()
            .unwrap();
        let commanded = r.commanded_ms.unwrap();
        assert!((commanded - (fire - r.release_ms)).abs() < 1e-9);
        assert!(
            (r.closed_ms.unwrap() - (commanded + robot)).abs() <= 1.0,
            "{r:?} {robot}"
        );
        // Before the operator's own gesture.
        assert!(r.recognised_ms.is_none());
        // A command at the start, before the ruler falls, closes early.
        let mut t = CatchTrial::new(&spec, shipped(), plant, cs, 3, 1).unwrap();
        while t.result().is_none() {
            t.tick(Some(GraspLabel::Power)).unwrap();
        }
        assert_eq!(t.result().unwrap().outcome, Outcome::ClosedEarly);
    }

    #[test]
    fn bad_settings_are_refused_by_name() {
        let bad = HandSpec {
            gap_axes_mm: 10.0,
            ..HandSpec::default()
        };
        assert!(matches!(
            HandGeometry::new(bad),
            Err(CatchError::Field {
                field: "gap_axes_mm",
                ..
            })
        ));
        let bad = RulerSpec {
            length_mm: f64::NAN,
            ..RulerSpec::default()
        };
        assert!(matches!(
            RulerDrop::new(bad, &hand(), 0.0, &mut Rng::new(1)),
            Err(CatchError::Ruler {
                field: "length_mm",
                ..
            })
        ));
        let (plant, cs) = setup();
        let spec = CatchSpec {
            operator: OperatorSpec {
                reaction_max_ms: 100.0,
                ..OperatorSpec::default()
            },
            ..CatchSpec::default()
        };
        assert!(matches!(
            CatchTrial::new(&spec, shipped(), plant, cs, 1, 0),
            Err(TrialError::Catch(CatchError::Field {
                field: "reaction_max_ms",
                ..
            }))
        ));
    }
}
