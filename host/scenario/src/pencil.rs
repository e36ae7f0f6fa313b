//! Grasping a pencil out of a cup (Fast Reactive Grasping section IV-B-3, Fig. 6 c and Fig. 8): with a
//! thumb-index pre-shape, the arm moves the hand linearly 20 cm across the cup; when the
//! positive pixels of the thumb and index cameras pass the threshold, the arm halts and a
//! thumb-index pinch closes with the other fingers open.
//!
//! The thumb camera looks across the pinch at the pencils in the cup, `pencil_distance_mm`
//! away; the index camera sees the same pencils mirrored, from the other side. The sweep moves
//! the scene through the view at the arm's speed (with the camera-motion blur of the
//! exposure). The pinch closes `pinch_offset_mm` ahead of the cameras' axis along the sweep
//! (the finger pose the paper says must be adjusted to the arm speed); a pencil within
//! `pinch_tolerance_mm` of that line is grasped.

use serde::Serialize;

use super::scenes::{self, CX};
use super::system::{HandState, RunLog, World};
use super::{Experiment, ScenarioError, Setup, SystemSummary, TrialStart};
use inhand_grasp::{Mode, TriggerConfig};
use inhand_render::geometry::{Pose, Rgb};
use inhand_render::objects::{ObjectKind, Occluder};
use inhand_render::scene::{Params, Scene};
use inhand_rng::Rng;
use inhand_system::camera::ImageFault;
use inhand_system::ethercat::pdo::{FINGERS, GraspCommand};
use inhand_system::plant::{Arm, ArmConfig};

/// The experiment's geometry and controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PencilConfig {
    pub arm: ArmConfig,
    pub pencil_distance_mm: f64,
    pub pinch_offset_mm: f64,
    pub pinch_tolerance_mm: f64,
    /// Fingertip travel of thumb and index until they touch a pencil, mm.
    pub contact_mm: f64,
    /// Positive pixels of thumb + index per camera period.
    pub threshold: u32,
    pub periods: u32,
    pub max_age_ms: u8,
}

impl Default for PencilConfig {
    fn default() -> Self {
        Self {
            arm: ArmConfig::default(),
            pencil_distance_mm: 60.0,
            pinch_offset_mm: 25.0,
            pinch_tolerance_mm: 10.0,
            contact_mm: 55.0,
            threshold: 600,
            periods: 1,
            max_age_ms: 150,
        }
    }
}

impl PencilConfig {
    pub fn trigger(&self) -> TriggerConfig {
        TriggerConfig {
            threshold: self.threshold,
            fingers: [true, true, false, false, false],
            mode: Mode::ConsecutivePeriods(self.periods),
            max_age_ms: self.max_age_ms,
            min_fingers: 1,
            class: 0,
            command: GraspCommand::Pinch,
            halt_arm: true,

            baseline: None,
        }
    }
}

/// How a trial ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PencilOutcome {
    /// Pencil `index` (from the left) is in the pinch.
    Grasped { pencil: usize },
    /// The pinch closed `miss_mm` from the nearest pencil.
    Missed { miss_mm: f64 },
    /// The sweep ended without a detection.
    NotDetected,
}

impl std::fmt::Display for PencilOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PencilOutcome::Grasped { pencil } => write!(f, "Grasped {{ pencil: {pencil} }}"),
            PencilOutcome::Missed { miss_mm } => write!(f, "Missed {{ miss_mm: {miss_mm:?} }}"),
            PencilOutcome::NotDetected => f.write_str("NotDetected"),
        }
    }
}

/// The cup, the pencils and the moving hand.
pub struct PencilWorld {
    config: PencilConfig,
    arm: Arm,
    thumb: Scene,
    index: Scene,
    cup: Pose,
    /// Pencil positions along the sweep relative to the cup's centre, mm.
    pencils_mm: Vec<f64>,
    /// Position of the cameras' axis relative to the cup centre, mm, and speed.
    axis_mm: f64,
    speed_mm_s: f64,
    stopped_at_us: Option<f64>,
    outcome: Option<(PencilOutcome, f64)>,
}

impl PencilWorld {
    pub fn new(config: PencilConfig, rng: &mut Rng, paint: Option<Rgb>) -> Self {
        let d = config.pencil_distance_mm as f32;
        let params = Params {
            pencil_cup: 1.0,
            object_absent: 0.0,
            pencil_distance_mm: [d, d],
            ..Default::default()
        };
        let mut thumb = Scene::random(ObjectKind::Pencil, &params, rng);
        thumb
            .occluders
            .retain(|o| matches!(o, Occluder::Cup { .. } | Occluder::FingerRim { .. }));
        if let Some(c) = paint {
            scenes::paint(&mut thumb, c);
        }
        let cup = thumb
            .occluders
            .iter()
            .find_map(|o| match o {
                Occluder::Cup { pose, .. } => Some(*pose),
                _ => None,
            })
            .expect("pencil_cup = 1 puts a cup in every scene");
        let s = scenes::scale(config.pencil_distance_mm);
        let mut pencils_mm: Vec<f64> = thumb
            .instances
            .iter()
            .map(|i| (i.pose().x - cup.x) as f64 / s)
            .collect();
        pencils_mm.sort_by(f64::total_cmp);
        thumb.camera.object_motion = [0.0, 0.0];
        // The index camera: the same pencils and cup, its own background and sensor.
        let mut other = Scene::random(ObjectKind::None, &params, rng);
        other.camera.object_motion = [0.0, 0.0];
        let index = Scene {
            instances: thumb.instances.clone(),
            occluders: thumb
                .occluders
                .iter()
                .filter(|o| matches!(o, Occluder::Cup { .. }))
                .cloned()
                .collect(),
            ..other
        };
        let arm = Arm::new(config.arm);
        Self {
            axis_mm: -config.arm.sweep_mm / 2.0,
            speed_mm_s: config.arm.speed_mm_s,
            config,
            arm,
            thumb,
            index,
            cup,
            pencils_mm,
            stopped_at_us: None,
            outcome: None,
        }
    }

    pub fn pencils_mm(&self) -> &[f64] {
        &self.pencils_mm
    }

    pub fn outcome(&self) -> Option<&(PencilOutcome, f64)> {
        self.outcome.as_ref()
    }

    /// The pencil in the pinch, or the distance to the nearest one.
    fn in_pinch(&self) -> Result<usize, f64> {
        let line = self.axis_mm + self.config.pinch_offset_mm;
        let (i, miss) = self
            .pencils_mm
            .iter()
            .map(|p| (p - line).abs())
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::INFINITY));
        if miss <= self.config.pinch_tolerance_mm {
            Ok(i)
        } else {
            Err(miss)
        }
    }

    fn view(&self, base: &Scene, axis_mm: f64, mirrored: bool) -> Scene {
        let mut s = base.clone();
        let k = scenes::scale(self.config.pencil_distance_mm);
        scenes::place(
            &mut s,
            self.cup,
            CX - (axis_mm * k) as f32,
            self.cup.y,
            self.cup.distance_mm,
        );
        if mirrored {
            scenes::mirror(&mut s);
        }
        s
    }
}

impl World for PencilWorld {
    fn capture(
        &mut self,
        seq: u32,
        _mid_us: f64,
        exposure_us: f64,
        faults: &[ImageFault; FINGERS],
    ) -> [Option<quant::Tensor3<u8>>; FINGERS] {
        let k = scenes::scale(self.config.pencil_distance_mm);
        let blur = (self.speed_mm_s * exposure_us / 1e6 * k) as f32;
        std::array::from_fn(|f| {
            let tear = match faults[f] {
                ImageFault::Dropped => return None,
                ImageFault::Torn(t) => Some(scenes::tear(t)),
                ImageFault::None => None,
            };
            let mut s = match f {
                0 => self.view(&self.thumb, self.axis_mm, false),
                1 => self.view(&self.index, self.axis_mm, true),
                _ => {
                    // The open middle, ring and little fingers look past the cup at the lab.
                    let mut s = self.index.clone();
                    s.instances.clear();
                    s.occluders.clear();
                    s.camera.noise_seed = inhand_rng::mix(s.camera.noise_seed, f as u64);
                    s
                }
            };
            s.camera.tear = tear;
            s.camera.noise_seed = inhand_rng::mix(s.camera.noise_seed, seq as u64);
            s.camera.camera_motion = match f {
                0 => [-blur, 0.0],
                1 => [blur, 0.0],
                _ => [0.0, 0.0],
            };
            Some(scenes::picture(&s))
        })
    }

    fn obstacles(&self) -> [Option<f64>; 3] {
        match self.in_pinch() {
            Ok(_) => [
                Some(self.config.contact_mm),
                Some(self.config.contact_mm),
                None,
            ],
            Err(_) => [None; 3],
        }
    }

    fn step(&mut self, now_us: f64, hand: &HandState, halt_us: Option<f64>) -> bool {
        if self.outcome.is_some() {
            return true;
        }
        let a = self.arm.tick(now_us, halt_us);
        self.axis_mm = -self.config.arm.sweep_mm / 2.0 + a.position_mm;
        self.speed_mm_s = a.speed_mm_s;
        let outcome = if hand.thumb.contact && hand.index.contact {
            Some(match self.in_pinch() {
                Ok(pencil) => PencilOutcome::Grasped { pencil },
                Err(miss_mm) => PencilOutcome::Missed { miss_mm },
            })
        } else if a.stopped && halt_us.is_none() {
            let at = *self.stopped_at_us.get_or_insert(now_us);
            // The last frames of the sweep still get their chance.
            (now_us - at > 300_000.0).then_some(PencilOutcome::NotDetected)
        } else {
            None
        };
        if let Some(o) = outcome {
            self.outcome = Some((o, now_us));
            return true;
        }
        false
    }
}

/// One trial.
#[derive(Clone, Debug, Serialize)]
pub struct PencilTrial {
    pub trial: u32,
    pub outcome: PencilOutcome,
    pub success: bool,
    pub pencils_mm: Vec<f64>,
    /// The halt decision, ms, and where the cameras' axis stopped, mm from the cup centre.
    pub halt_ms: Option<f64>,
    pub stop_mm: f64,
    pub end_ms: f64,
    /// Per camera period: decode time (ms) and thumb + index positive pixels.
    pub trace: Vec<(f64, u32)>,
    pub threshold: u32,
    pub failure: Option<String>,
}

/// The experiment's report.
#[derive(Clone, Debug, Serialize)]
pub struct PencilReport {
    pub seed: u64,
    pub config: PencilConfig,
    pub trials: Vec<PencilTrial>,
    pub successes: u32,
    pub system: SystemSummary,
}

impl Experiment for PencilConfig {
    const NAME: &'static str = "pencil";
    const OBJECT: &'static str = "pencil";
    const PAPER_TRIALS: u32 = 1;
    type Trial = PencilTrial;
    type Report = PencilReport;

    fn trial(
        &self,
        setup: &Setup,
        seed: u64,
        i: u32,
    ) -> Result<(PencilTrial, RunLog), ScenarioError> {
        let config = self;
        let TrialStart {
            seed: trial_seed,
            mut rng,
            phase_us,
        } = setup.trial_start(seed, i);
        let mut world = PencilWorld::new(*config, &mut rng, setup.paint);
        let max_us = config.arm.sweep_mm / config.arm.speed_mm_s * 1e6 + 1e6;
        let log = setup.run(&mut world, config.trigger(), trial_seed, phase_us, max_us)?;
        let (outcome, end_us) = world
            .outcome()
            .cloned()
            .unwrap_or((PencilOutcome::NotDetected, log.end_us));
        let success = matches!(outcome, PencilOutcome::Grasped { .. });
        let failure = match &outcome {
            PencilOutcome::Grasped { .. } => None,
            PencilOutcome::Missed { miss_mm } => Some(format!(
                "the pinch closed {miss_mm:.1} mm from the nearest pencil (tolerance {:.0} mm)",
                config.pinch_tolerance_mm
            )),
            PencilOutcome::NotDetected => Some("no detection during the 20 cm sweep".into()),
        };
        Ok((
            PencilTrial {
                trial: i,
                outcome,
                success,
                pencils_mm: world.pencils_mm().to_vec(),
                halt_ms: log.trigger.as_ref().map(|t| t.decided_us / 1e3),
                stop_mm: world.axis_mm,
                end_ms: end_us / 1e3,
                trace: log.trace.iter().map(|p| (p.t_us / 1e3, p.sum)).collect(),
                threshold: config.threshold,
                failure,
            },
            log,
        ))
    }

    fn report(
        &self,
        setup: &Setup,
        seed: u64,
        trials: Vec<PencilTrial>,
        logs: &[RunLog],
    ) -> PencilReport {
        PencilReport {
            seed,
            config: *self,
            successes: trials.iter().filter(|t| t.success).count() as u32,
            trials,
            system: SystemSummary::of(logs, setup.system.budget_us),
        }
    }
}
