//! Handover of the YCB power drill (Fast Reactive Grasping section IV-B-2, Fig. 6 b): a person holds the
//! drill out and moves it toward the open hand; when the drill is detected in a set number of
//! consecutive camera periods the PC commands a power grasp (all three motors). The paper
//! reports 9 of 10 handovers, the failure being "the object not being detected".
//!
//! Every finger camera sees the drill from its own place on the hand (a lateral and vertical
//! offset), at the distance the person holds it, with the giver's hand around the handle; the
//! person sways a little. A trial succeeds when all fingers close on the drill while it is
//! within reach; it fails when the fingers close on air (triggered too early) or when the
//! person gives up (never detected).

use serde::Serialize;

use super::scenes::{self, CX, CY};
use super::system::{HandState, RunLog, World};
use super::{Experiment, ScenarioError, Setup, SystemSummary, TrialStart};
use inhand_grasp::{Mode, TriggerConfig};
use inhand_render::geometry::{Pose, Rgb};
use inhand_render::objects::ObjectKind;
use inhand_render::scene::{Instance, Params, Scene};
use inhand_rng::Rng;
use inhand_system::camera::ImageFault;
use inhand_system::ethercat::pdo::{FINGERS, GraspCommand};
use inhand_system::plant::{Person, PersonConfig};

/// The experiment's geometry and controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HandoverConfig {
    pub person: PersonConfig,
    /// The fingers can close around the drill when it is this close, mm.
    pub reach_mm: f64,
    /// Fingertip travel until contact with the drill: thumb, index, middle/ring/little, mm.
    pub contact_mm: [f64; 3],
    /// Where each finger camera sits relative to the drill's approach axis, mm (lateral,
    /// vertical).
    pub camera_offsets_mm: [[f64; 2]; FINGERS],
    /// Positive pixels summed over the five fingers, per camera period.
    pub threshold: u32,
    /// Consecutive periods at or above the threshold.
    pub periods: u32,
    pub min_fingers: usize,
    pub max_age_ms: u8,
}

impl Default for HandoverConfig {
    fn default() -> Self {
        Self {
            person: PersonConfig::default(),
            reach_mm: 180.0,
            contact_mm: [30.0, 30.0, 40.0],
            camera_offsets_mm: [
                [-45.0, 25.0],
                [-20.0, -10.0],
                [0.0, -15.0],
                [20.0, -10.0],
                [38.0, 0.0],
            ],
            threshold: 6_000,
            periods: 3,
            min_fingers: 3,
            max_age_ms: 150,
        }
    }
}

impl HandoverConfig {
    pub fn trigger(&self) -> TriggerConfig {
        TriggerConfig {
            threshold: self.threshold,
            fingers: [true; FINGERS],
            mode: Mode::ConsecutivePeriods(self.periods),
            max_age_ms: self.max_age_ms,
            min_fingers: self.min_fingers,
            class: 0,
            command: GraspCommand::Power,
            halt_arm: false,

            baseline: None,
        }
    }
}

/// How a trial ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HandoverOutcome {
    Grasped,
    /// The fingers closed with the drill out of reach.
    ClosedOnAir,
    /// The person gave up: never detected.
    NotDetected,
}

impl HandoverOutcome {
    /// The outcome's name in the text report.
    pub fn name(&self) -> &'static str {
        match self {
            HandoverOutcome::Grasped => "grasped",
            HandoverOutcome::ClosedOnAir => "closedonair",
            HandoverOutcome::NotDetected => "notdetected",
        }
    }
}

/// The person, the drill and the five views of it.
pub struct HandoverWorld {
    config: HandoverConfig,
    person: Person,
    scenes: [Scene; FINGERS],
    anchors: [Pose; FINGERS],
    distance_mm: f64,
    sway_mm: f64,
    outcome: Option<(HandoverOutcome, f64, f64)>,
}

impl HandoverWorld {
    pub fn new(config: HandoverConfig, rng: &mut Rng, paint: Option<Rgb>) -> Self {
        let params = Params {
            human_hand: 1.0,
            object_absent: 0.0,
            ..Default::default()
        };
        let mut scenes: [Scene; FINGERS] =
            std::array::from_fn(|_| Scene::random(ObjectKind::Drill, &params, rng));
        let style = match &scenes[0].instances[0] {
            Instance::Drill { style, .. } => style.clone(),
            _ => unreachable!("a drill scene with the object present"),
        };
        let mut anchors = [Pose {
            x: CX,
            y: CY,
            angle_deg: 0.0,
            distance_mm: 1.0,
            mirror: false,
        }; FINGERS];
        for (s, a) in scenes.iter_mut().zip(&mut anchors) {
            for i in &mut s.instances {
                if let Instance::Drill { style: st, .. } = i {
                    *st = style.clone();
                }
            }
            s.occluders
                .retain(|o| !matches!(o, inhand_render::objects::Occluder::Cup { .. }));
            s.camera.object_motion = [0.0, 0.0];
            s.camera.camera_motion = [0.0, 0.0];
            if let Some(c) = paint {
                scenes::paint(s, c);
            }
            *a = s.instances[0].pose();
        }
        let phase = rng.range(0.0, std::f32::consts::TAU) as f64;
        let mut person = config.person;
        person.speed_mm_s *= rng.range(0.8, 1.2) as f64;
        Self {
            config,
            person: Person::new(person, phase),
            scenes,
            anchors,
            distance_mm: person.start_mm,
            sway_mm: 0.0,
            outcome: None,
        }
    }

    pub fn outcome(&self) -> Option<&(HandoverOutcome, f64, f64)> {
        self.outcome.as_ref()
    }

    fn view(&self, f: usize, distance: f64, sway: f64) -> Scene {
        let mut s = self.scenes[f].clone();
        let [dx, dy] = self.config.camera_offsets_mm[f];
        let k = scenes::scale(distance);
        scenes::place(
            &mut s,
            self.anchors[f],
            CX + ((sway - dx) * k) as f32,
            CY + (-dy * k) as f32,
            distance as f32,
        );
        s
    }
}

impl World for HandoverWorld {
    fn capture(
        &mut self,
        seq: u32,
        mid_us: f64,
        exposure_us: f64,
        faults: &[ImageFault; FINGERS],
    ) -> [Option<quant::Tensor3<u8>>; FINGERS] {
        let mut probe = self.person;
        let now = probe.tick(mid_us, false);
        let later = probe.tick(mid_us + exposure_us, false);
        std::array::from_fn(|f| {
            let tear = match faults[f] {
                ImageFault::Dropped => return None,
                ImageFault::Torn(t) => Some(scenes::tear(t)),
                ImageFault::None => None,
            };
            let mut s = self.view(f, now.distance_mm, now.sway_mm);
            s.camera.tear = tear;
            s.camera.noise_seed = inhand_rng::mix(s.camera.noise_seed, seq as u64);
            let k = scenes::scale(now.distance_mm);
            s.camera.object_motion = [((later.sway_mm - now.sway_mm) * k) as f32, 0.0];
            Some(scenes::picture(&s))
        })
    }

    fn obstacles(&self) -> [Option<f64>; 3] {
        if self.distance_mm <= self.config.reach_mm {
            self.config.contact_mm.map(Some)
        } else {
            [None; 3]
        }
    }

    fn step(&mut self, now_us: f64, hand: &HandState, _halt_us: Option<f64>) -> bool {
        if self.outcome.is_some() {
            return true;
        }
        let closed = hand.thumb.contact && hand.index.contact && hand.mrl.contact;
        let p = self.person.tick(now_us, false);
        self.distance_mm = p.distance_mm;
        self.sway_mm = p.sway_mm;
        let outcome = if closed {
            if p.distance_mm <= self.config.reach_mm {
                self.person.tick(now_us, true);
                Some(HandoverOutcome::Grasped)
            } else {
                Some(HandoverOutcome::ClosedOnAir)
            }
        } else if p.gave_up {
            Some(HandoverOutcome::NotDetected)
        } else {
            None
        };
        if let Some(o) = outcome {
            self.outcome = Some((o, now_us, p.distance_mm));
            return true;
        }
        false
    }
}

/// One trial.
#[derive(Clone, Debug, Serialize)]
pub struct HandoverTrial {
    pub trial: u32,
    pub outcome: HandoverOutcome,
    pub success: bool,
    /// Release of the trigger (decision) and the drill's distance then.
    pub trigger_ms: Option<f64>,
    pub trigger_distance_mm: Option<f64>,
    /// When the fingers closed, ms.
    pub closed_ms: Option<f64>,
    /// Largest per-period sum of positive pixels the controller saw.
    pub max_sum: u32,
    /// Per camera period: decode time (ms) and the sum over the five fingers.
    pub trace: Vec<(f64, u32)>,
    pub failure: Option<String>,
}

/// The experiment's report.
#[derive(Clone, Debug, Serialize)]
pub struct HandoverReport {
    pub seed: u64,
    pub config: HandoverConfig,
    pub trials: Vec<HandoverTrial>,
    pub successes: u32,
    /// Paper: 9 of 10.
    pub paper_successes: [u32; 2],
    pub system: SystemSummary,
}

impl Experiment for HandoverConfig {
    const NAME: &'static str = "handover";
    const OBJECT: &'static str = "drill";
    const PAPER_TRIALS: u32 = 10;
    type Trial = HandoverTrial;
    type Report = HandoverReport;

    fn trial(
        &self,
        setup: &Setup,
        seed: u64,
        i: u32,
    ) -> Result<(HandoverTrial, RunLog), ScenarioError> {
        let config = self;
        let TrialStart {
            seed: trial_seed,
            mut rng,
            phase_us,
        } = setup.trial_start(seed, i);
        let mut world = HandoverWorld::new(*config, &mut rng, setup.paint);
        let max_us = world.person.arrival_us() + config.person.patience_us + 200_000.0;
        let log = setup.run(&mut world, config.trigger(), trial_seed, phase_us, max_us)?;
        let (outcome, end_us, distance) = world.outcome().cloned().unwrap_or((
            HandoverOutcome::NotDetected,
            log.end_us,
            world.distance_mm,
        ));
        let trigger_ms = log.trigger.as_ref().map(|t| t.decided_us / 1e3);
        let trigger_distance_mm = log.trigger.as_ref().map(|t| {
            let mut p = world.person;
            p.tick(t.decided_us, false).distance_mm
        });
        let max_sum = log.trace.iter().map(|p| p.sum).max().unwrap_or(0);
        let failure = match outcome {
            HandoverOutcome::Grasped => None,
            HandoverOutcome::ClosedOnAir => Some(format!(
                "closed on air: triggered with the drill at {:.0} mm, {:.0} mm at closing (reach {:.0} mm)",
                trigger_distance_mm.unwrap_or(f64::NAN),
                distance,
                config.reach_mm
            )),
            HandoverOutcome::NotDetected => Some(format!(
                "object not detected: the largest per-period sum was {max_sum} positive pixels (threshold {} for {} periods)",
                config.threshold, config.periods
            )),
        };
        let success = outcome == HandoverOutcome::Grasped;
        Ok((
            HandoverTrial {
                trial: i,
                outcome,
                success,
                trigger_ms,
                trigger_distance_mm,
                closed_ms: (log.trigger.is_some() && failure.is_none()).then_some(end_us / 1e3),
                max_sum,
                trace: log.trace.iter().map(|p| (p.t_us / 1e3, p.sum)).collect(),
                failure,
            },
            log,
        ))
    }

    fn report(
        &self,
        setup: &Setup,
        seed: u64,
        trials: Vec<HandoverTrial>,
        logs: &[RunLog],
    ) -> HandoverReport {
        HandoverReport {
            seed,
            config: *self,
            successes: trials.iter().filter(|t| t.success).count() as u32,
            trials,
            paper_successes: [9, 10],
            system: SystemSummary::of(logs, setup.system.budget_us),
        }
    }
}
