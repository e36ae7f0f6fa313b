//! The end-to-end timeline of one grasp (high-speed hand paper, Sec. 4.3, Fig. 15 and the
//! 40 ms budget: 1 ms from the end of imaging to the end of transmission, 2-3 ms to the control
//! output, 36 ms until the slowest joint is within +-10 %; `docs/teleop/highspeed.md` section
//! 6.4).
//!
//! Each 1 ms frame's six points go through the image PC (polar features, the tree, the
//! debounce, the 80-byte datagram, sent one frame after the exposure ended), the injected
//! network onto a real socket on 127.0.0.1, the 1 kHz controller and the simulated hand. The
//! input is a plain per-frame [`HandPoints`] ([`Teleop::tick`]), so any tracker can feed it;
//! [`closure_frames`] gives the points of the synthetic operator closing the hand along a
//! minimum-jerk path, seen by the 400x300 camera, with the CNN-like error of the training set
//! (ground truth plus noise, not the tracker). [`run`] measures the events and segments.

use std::time::Duration;

use inhand_rng::{Rng, mix};
use inhand_teleop::clock::Time;
use inhand_teleop::operator::hand::JOINTS as HUMAN_JOINTS;
use inhand_teleop::operator::motion::min_jerk;
use inhand_teleop::operator::{JointAngles, Profile};
use serde::Serialize;
use thiserror::Error;

use crate::controller::{
    ControlOutput, Controller, ControllerConfig, ControllerError, ControllerSpec, settling_samples,
};
use crate::debounce::{Debounce, DebounceConfig, DebounceError};
use crate::features::{FeatureError, PolarFeatures};
use crate::link::{
    Flags, NetworkPath, NetworkSpec, Outgoing, PathError, PathStats, ReceiverStats, Sender,
};
use crate::plant::{HandPlant, JOINTS, Joint, PlantConfig, PlantError};
use crate::points::{GraspLabel, HandPoints};
use crate::tree::Cart;
use crate::tree::dataset::{DatasetError, OracleNoise, Scene};
use crate::tree::poses::{self, open_hand};

#[derive(Debug, Error)]
pub enum TimelineError {
    #[error("calibration: {0}")]
    Calibration(#[from] FeatureError),
    #[error("debounce: {0}")]
    Debounce(#[from] DebounceError),
    #[error("link: {0}")]
    Path(#[from] PathError),
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("operator: {0}")]
    Dataset(#[from] DatasetError),
    #[error("the grasp must be power or precision, not {0}")]
    NotAGrasp(&'static str),
    #[error("closure_ms = {0}: must be finite and in [10, 2000]")]
    Closure(f64),
    #[error("onset_ms = {0}: must be finite and not negative")]
    Onset(f64),
}

/// One run's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimelineSpec {
    pub grasp: GraspLabel,
    /// The human's minimum-jerk closure from the open hand to the grasp, ms (the paper: 150).
    pub closure_ms: f64,
    /// Frames of debounce (0: none).
    pub debounce_frames: u16,
    /// Frames from the end of an exposure to the datagram leaving (the paper: 1 ms).
    pub result_frames: u64,
    pub network: NetworkSpec,
    /// Frames simulated from the start of the human motion.
    pub frames: u64,
    pub seed: u64,
}

impl TimelineSpec {
    /// The paper's power grasp: 150 ms closure, 1 ms to the result, 2-3 ms to the controller,
    /// 300 frames.
    pub fn paper(debounce_frames: u16) -> Self {
        TimelineSpec {
            grasp: GraspLabel::Power,
            closure_ms: 150.0,
            debounce_frames,
            result_frames: 1,
            network: NetworkSpec::paper(),
            frames: 300,
            seed: 15,
        }
    }
}

/// What happened in one frame / tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub frame: u64,
    /// The tree's label of this frame (`None` when the features were refused).
    pub raw: Option<GraspLabel>,
    /// The debounced label sent.
    pub decided: Option<GraspLabel>,
    /// The pipeline is armed for a grasp trigger: the debounced label is non-grasp.
    pub armed: bool,
    pub control: ControlOutput,
    /// Joint angles after this tick, rad.
    pub theta: [f64; JOINTS],
}

/// The image PC and the robot side, on one 1 kHz clock (frame k's exposure ends at k ms;
/// the controller ticks at every ms).
pub struct Teleop {
    features: PolarFeatures,
    tree: Cart,
    debounce: Debounce,
    sender: Sender,
    result_delay: Duration,
    outbox: std::collections::VecDeque<(Time, [u8; crate::link::DATAGRAM_LEN])>,
    path: NetworkPath,
    controller: Controller,
    plant: HandPlant,
    frame: u64,
    decided: Option<GraspLabel>,
}

impl Teleop {
    /// Calibrated on `open_hand` (the operator's extended fingers).
    pub fn new(
        spec: &TimelineSpec,
        tree: Cart,
        open_hand: &HandPoints,
        plant: PlantConfig,
        controller: ControllerSpec,
    ) -> Result<Self, TimelineError> {
        let mut features = PolarFeatures::new();
        features.calibrate(open_hand)?;
        Ok(Teleop {
            features,
            tree,
            debounce: Debounce::new(DebounceConfig::new(spec.debounce_frames)?),
            sender: Sender::new(),
            result_delay: Duration::from_millis(spec.result_frames),
            outbox: std::collections::VecDeque::new(),
            path: NetworkPath::loopback(spec.network)?,
            controller: Controller::new(ControllerConfig::new(controller)?, Time::ZERO),
            plant: HandPlant::new(plant, [0.0; JOINTS])?,
            frame: 0,
            decided: None,
        })
    }

    /// One frame: the points of the frame whose exposure ends now, then one controller tick.
    pub fn tick(&mut self, points: &HandPoints) -> Result<TickRecord, TimelineError> {
        let now = Time::from_millis(self.frame);
        let raw = self
            .features
            .process(points)
            .ok()
            .map(|f| self.tree.predict(&f));
        let decision = self.debounce.process(raw);
        self.decided = decision.label;
        let out = Outgoing {
            t_exposure_end_ns: now.as_nanos(),
            label: decision.label,
            flags: Flags::CALIBRATED.with(Flags::STABLE, decision.label.is_some()),
            cnn_age_frames: 0,
            points: *points,
        };
        let send_at = now.saturating_add(self.result_delay);
        self.outbox
            .push_back((send_at, self.sender.process(&out, send_at.as_nanos())));
        while let Some((at, _)) = self.outbox.front() {
            if *at > now {
                break;
            }
            let (at, bytes) = self.outbox.pop_front().expect("front exists");
            self.path.send(at, bytes);
        }
        let arrived = self.path.pump(now, Duration::from_millis(50))?;
        let encoders = self.plant.read();
        let control = self.controller.tick(now, &arrived, &encoders);
        self.plant.step(control.torque);
        self.frame += 1;
        Ok(TickRecord {
            frame: self.frame - 1,
            raw,
            decided: decision.label,
            armed: armed(decision.label),
            control,
            theta: self.plant.angles(),
        })
    }

    /// The pipeline's arming rule for a grasp trigger: the debounced label of the last frame
    /// is non-grasp (the operator's open hand, stable for the debounce's N + 1 frames).
    pub fn armed(&self) -> bool {
        armed(self.decided)
    }

    /// A posture commanded from outside the image pipeline (the grasp trigger), taken by the
    /// controller at once ([`Controller::command_posture`]); `false` when refused.
    pub fn command(&mut self, label: GraspLabel) -> bool {
        self.controller.command_posture(label)
    }

    /// The hand's joint angles now, rad.
    pub fn angles(&self) -> [f64; JOINTS] {
        self.plant.angles()
    }

    /// Frames run so far (the next frame's exposure ends at this many ms).
    pub fn frames(&self) -> u64 {
        self.frame
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn path(&self) -> &NetworkPath {
        &self.path
    }
}

/// The synthetic operator (profile `adult_m`, hand upright) holding the hand open until
/// `onset_ms`, then closing to the grasp's nominal pose along a minimum-jerk path of
/// `closure_ms` and holding it: frame by frame, the joint angles' closure fraction and the
/// six points as the CNN would give them (ground truth plus the training set's CNN-like
/// error, drawn in frame order from the seed).
pub struct Gesture {
    scene: Scene,
    noise: OracleNoise,
    rng: Rng,
    open: [f64; HUMAN_JOINTS],
    target: [f64; HUMAN_JOINTS],
    onset_ms: f64,
    closure_ms: f64,
    calibration: HandPoints,
}

impl Gesture {
    /// `onset_ms` must be finite and not negative, `closure_ms` in [10, 2000], the grasp
    /// power or precision.
    pub fn new(
        grasp: GraspLabel,
        onset_ms: f64,
        closure_ms: f64,
        seed: u64,
    ) -> Result<Self, TimelineError> {
        if grasp == GraspLabel::NonGrasp {
            return Err(TimelineError::NotAGrasp(grasp.name()));
        }
        if !(closure_ms.is_finite() && (10.0..=2000.0).contains(&closure_ms)) {
            return Err(TimelineError::Closure(closure_ms));
        }
        if !(onset_ms.is_finite() && onset_ms >= 0.0) {
            return Err(TimelineError::Onset(onset_ms));
        }
        let scene = Scene::new(
            Profile::builtin("adult_m").map_err(DatasetError::from)?,
            0.0,
        )?;
        let noise = OracleNoise::new(seed);
        let mut rng = Rng::new(mix(seed, 0x71e));
        let calibration = noise.apply(&scene.truth_points(&open_hand()), &open_hand(), &mut rng);
        Ok(Gesture {
            open: open_hand().to_array(),
            target: poses::model(grasp).at(1.0).to_array(),
            scene,
            noise,
            rng,
            onset_ms,
            closure_ms,
            calibration,
        })
    }

    /// The open hand's points, for the features' calibration.
    pub fn calibration(&self) -> HandPoints {
        self.calibration
    }

    /// The closure fraction (0 open, 1 the grasp) at `t_ms` from the start.
    pub fn closure_at(&self, t_ms: f64) -> f64 {
        min_jerk(((t_ms - self.onset_ms) / self.closure_ms).clamp(0.0, 1.0))
    }

    /// The frame whose exposure ends at `t_ms`: its closure fraction and points. Call it
    /// once per frame, in order (the CNN-like noise is drawn in frame order).
    pub fn frame(&mut self, t_ms: f64) -> (f64, HandPoints) {
        let s = self.closure_at(t_ms);
        let mut q = [0.0; HUMAN_JOINTS];
        for (i, q) in q.iter_mut().enumerate() {
            *q = self.open[i] + (self.target[i] - self.open[i]) * s;
        }
        let joints = JointAngles::from_array(&q);
        let truth = self.scene.truth_points(&joints);
        (s, self.noise.apply(&truth, &joints, &mut self.rng))
    }
}

/// The operator closing from the first frame on ([`Gesture`] with onset 0): the open hand's
/// points for calibration and every frame of `spec`.
pub fn closure_frames(
    spec: &TimelineSpec,
) -> Result<(HandPoints, Vec<(f64, HandPoints)>), TimelineError> {
    let mut gesture = Gesture::new(spec.grasp, 0.0, spec.closure_ms, spec.seed)?;
    let frames = (0..spec.frames).map(|k| gesture.frame(k as f64)).collect();
    Ok((gesture.calibration(), frames))
}

/// The measured timeline, ms from the start of the human motion unless said otherwise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineReport {
    pub spec: TimelineSpec,
    /// The first frame the tree labels with the grasp (its exposure end).
    pub recognised_ms: Option<f64>,
    /// The debounced decision (exposure end of the frame that completed it).
    pub decided_ms: Option<f64>,
    /// The decision's datagram leaves the image PC.
    pub sent_ms: Option<f64>,
    /// The controller's first tick with the grasp's posture (the control output).
    pub control_ms: Option<f64>,
    /// Every joint the posture moves is within +-10 % of its step from here on.
    pub in_band_ms: Option<f64>,
    /// The slowest joint.
    pub slowest_joint: Option<Joint>,
    /// The human's closure ends.
    pub human_done_ms: f64,
    /// Segments: exposure end to sending, sending to control output, control output to in
    /// band, and the total from the recognised frame's exposure end to in band.
    pub result_ms: Option<f64>,
    pub link_ms: Option<f64>,
    pub robot_ms: Option<f64>,
    pub total_ms: Option<f64>,
    /// Frames with a label other than non-grasp and the grasp (cross-class), and label
    /// changes after the debounce.
    pub cross_class_raw: usize,
    pub cross_class_decided: usize,
    pub decided_changes: usize,
    /// The controller's link counters and the network's.
    pub receiver: ReceiverStats,
    pub network: PathStats,
    /// Per frame: human closure (0-1), the slowest joint's progress (0-1), raw, decided and
    /// controller labels (255 = none).
    pub human: Vec<f64>,
    pub robot: Vec<f64>,
    pub raw: Vec<u8>,
    pub decided: Vec<u8>,
    pub controller: Vec<u8>,
}

/// The arming rule: a debounced non-grasp label.
pub fn armed(decided: Option<GraspLabel>) -> bool {
    decided == Some(GraspLabel::NonGrasp)
}

fn label_number(l: Option<GraspLabel>) -> u8 {
    l.map_or(crate::link::LABEL_UNKNOWN, GraspLabel::number)
}

/// Runs the operator's closure through the whole chain and measures it.
pub fn run(
    spec: &TimelineSpec,
    tree: &Cart,
    plant: PlantConfig,
    controller: ControllerSpec,
) -> Result<TimelineReport, TimelineError> {
    let (calib, frames) = closure_frames(spec)?;
    let mut teleop = Teleop::new(spec, tree.clone(), &calib, plant, controller)?;
    let mut records = Vec::with_capacity(frames.len());
    for (_, points) in &frames {
        records.push(teleop.tick(points)?);
    }
    let ms = |k: usize| k as f64;
    let recognised = records.iter().position(|r| r.raw == Some(spec.grasp));
    let decided = records.iter().position(|r| r.decided == Some(spec.grasp));
    let control = records
        .iter()
        .position(|r| r.control.label == Some(spec.grasp) && r.control.switched);
    let posture = controller.postures[usize::from(spec.grasp.number())];
    let start = controller.postures[0];
    let mut in_band: Option<usize> = None;
    let mut slowest = None;
    if let Some(c) = control {
        for j in Joint::ALL {
            let i = j.index();
            if posture[i] == start[i] {
                continue;
            }
            // The angle at the start of each tick from the control output on (a tick's record
            // holds the angle at its end).
            let trace: Vec<f64> = records[c.saturating_sub(1)..]
                .iter()
                .map(|r| r.theta[i])
                .collect();
            let Some(k) = settling_samples(&trace, start[i], posture[i], 0.1) else {
                in_band = None;
                slowest = Some(j);
                break;
            };
            let t = c + k;
            if in_band.is_none_or(|b| t > b) {
                in_band = Some(t);
                slowest = Some(j);
            }
        }
    }
    let slow_i = slowest.map(Joint::index);
    let robot: Vec<f64> = records
        .iter()
        .map(|r| slow_i.map_or(0.0, |i| (r.theta[i] - start[i]) / (posture[i] - start[i])))
        .collect();
    let cross =
        |l: Option<GraspLabel>| l.is_some_and(|l| l != spec.grasp && l != GraspLabel::NonGrasp);
    let result_ms = decided.map(|_| spec.result_frames as f64);
    let sent = decided.map(|d| ms(d) + spec.result_frames as f64);
    Ok(TimelineReport {
        spec: *spec,
        recognised_ms: recognised.map(ms),
        decided_ms: decided.map(ms),
        sent_ms: sent,
        control_ms: control.map(ms),
        in_band_ms: in_band.map(ms),
        slowest_joint: slowest,
        human_done_ms: spec.closure_ms,
        result_ms,
        link_ms: sent.zip(control).map(|(s, c)| ms(c) - s),
        robot_ms: control.zip(in_band).map(|(c, b)| ms(b - c)),
        total_ms: recognised.zip(in_band).map(|(r, b)| ms(b - r)),
        cross_class_raw: records.iter().filter(|r| cross(r.raw)).count(),
        cross_class_decided: records.iter().filter(|r| cross(r.decided)).count(),
        decided_changes: records
            .windows(2)
            .filter(|w| w[0].decided != w[1].decided)
            .count(),
        receiver: teleop.controller().stats().link,
        network: teleop.path().stats(),
        human: frames.iter().map(|(s, _)| *s).collect(),
        robot,
        raw: records.iter().map(|r| label_number(r.raw)).collect(),
        decided: records.iter().map(|r| label_number(r.decided)).collect(),
        controller: records
            .iter()
            .map(|r| label_number(r.control.label))
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Cart {
        Cart::from_json(include_str!("../../../../weights/highspeed_tree.json")).unwrap()
    }

    fn go(debounce: u16) -> TimelineReport {
        let plant = PlantConfig::default();
        let spec = ControllerSpec::for_plant(&plant);
        run(&TimelineSpec::paper(debounce), &shipped(), plant, spec).unwrap()
    }

    #[test]
    fn forty_ms_without_debounce_and_done_before_the_human() {
        let r = go(0);
        let total = r.total_ms.unwrap();
        assert!((37.0..=43.0).contains(&total), "{r:?}");
        assert!(r.in_band_ms.unwrap() < 150.0);
        assert_eq!(r.result_ms, Some(1.0));
        assert!((2.0..=3.0).contains(&r.link_ms.unwrap()));
        assert_eq!(r.slowest_joint, Some(Joint::LeftThumbTip));
        assert_eq!(r.decided_ms, r.recognised_ms);
        // Without a debounce the half-closed hand passes through the precision region for a
        // few frames on its way to the power grasp: the paper's reason for the debounce.
        assert_eq!(r.cross_class_decided, r.cross_class_raw);
    }

    #[test]
    fn debounce_adds_its_frames() {
        let (a, b) = (go(0), go(10));
        assert_eq!(b.decided_ms.unwrap() - b.recognised_ms.unwrap(), 10.0);
        let extra = b.total_ms.unwrap() - a.total_ms.unwrap();
        assert!((9.0..=11.0).contains(&extra), "{extra}");
        assert!(b.in_band_ms.unwrap() < 150.0);
        assert!(b.cross_class_raw > 0);
        assert_eq!(b.cross_class_decided, 0);
        assert_eq!(b.decided_changes, 2, "{:?}", b.decided);
    }

    /// The whole chain over a faulty network: the decision still reaches the controller, a
    /// few frames late at most, and nothing but the grasp and the open hand is ever applied.
    #[test]
    fn survives_loss_reordering_duplication_and_corruption() {
        let plant = PlantConfig::default();
        let cs = ControllerSpec::for_plant(&plant);
        let clean = go(10);
        let spec = TimelineSpec {
            network: NetworkSpec {
                loss: 0.1,
                reorder: 0.05,
                duplicate: 0.05,
                corrupt: 0.05,
                seed: 4,
                ..NetworkSpec::paper()
            },
            ..TimelineSpec::paper(10)
        };
        let r = run(&spec, &shipped(), plant, cs).unwrap();
        let late = r.control_ms.unwrap() - clean.control_ms.unwrap();
        assert!((0.0..=5.0).contains(&late), "{late}");
        assert!(r.in_band_ms.unwrap() < 150.0);
        assert!(
            r.controller.iter().all(|l| [0, 1, 255].contains(l)),
            "{:?}",
            r.controller
        );
        let (f, l) = (r.network.faults, r.receiver);
        assert!(
            f.lost > 10 && f.duplicated > 5 && f.corrupted > 5 && f.reordered > 5,
            "{f:?}"
        );
        assert!(
            l.duplicate > 0 && l.stale > 0 && l.bad_crc + l.malformed + l.bad_magic > 5,
            "{l:?}"
        );
    }
}
