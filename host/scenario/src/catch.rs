//! Catching a falling ruler (Fast Reactive Grasping section IV-B-1, Fig. 6 a and Fig. 7): the ruler is
//! dropped from a few millimetres above the cameras' view between thumb and index; the PC
//! closes thumb and index as soon as the positive pixels of all fingers reach the threshold;
//! the response time is `t = sqrt(2 d / g)` from the distance `d` the ruler fell until the
//! fingers held it.
//!
//! Geometry (mm, z down from the cameras' optical axis, which is also the middle of the
//! finger pads): the ruler hangs in the plane between the thumb and index fingertips,
//! `ruler_distance_mm` from the thumb camera and `gap_mm - ruler_distance_mm` from the index
//! camera, its lower end `start_above_view_mm` above the top of the view; the drop lands off
//! the middle by a random lateral offset ("unsuitable finger position", one of the paper's
//! failure causes) and with a small tilt. The thumb and index cameras see it (the index
//! camera mirrored); the other three see the lab. A trial succeeds when the thumb and index
//! pads close on the ruler while at least `min_grip_mm` of it is still between them.

use serde::Serialize;

use super::scenes::{self, CX, CY};
use super::system::{HandState, World};
use inhand_render::geometry::{Pose, Rgb};
use inhand_render::objects::{ObjectKind, RulerStyle};
use inhand_render::scene::{Instance, Params, Scene};
use inhand_rng::Rng;
use inhand_system::camera::ImageFault;
use inhand_system::ethercat::pdo::FINGERS;
use inhand_system::plant::Ruler;

/// The experiment's geometry.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchGeometry {
    pub ruler_distance_mm: f64,
    pub gap_mm: f64,
    pub start_above_view_mm: f64,
    /// SD of the drop's lateral offset from the middle of the pads, mm.
    pub lateral_sd_mm: f64,
    pub tilt_sd_deg: f64,
    pub pad_width_mm: f64,
    pub pad_height_mm: f64,
    /// Lateral overlap of ruler and pads needed to hold it, mm.
    pub min_overlap_mm: f64,
    /// Length of ruler that must still be between the pads when they close, mm.
    pub min_grip_mm: f64,
    /// Half the ruler's thickness plus the pad's give: where the fingertip stops, mm short
    /// of the ruler plane.
    pub contact_clearance_mm: f64,
    /// The trial ends this long after the release, us.
    pub timeout_us: f64,
}

impl Default for CatchGeometry {
    fn default() -> Self {
        Self {
            ruler_distance_mm: 40.0,
            gap_mm: 80.0,
            start_above_view_mm: 5.0,
            lateral_sd_mm: 10.0,
            tilt_sd_deg: 3.0,
            pad_width_mm: 16.0,
            pad_height_mm: 16.0,
            min_overlap_mm: 6.0,
            min_grip_mm: 8.0,
            contact_clearance_mm: 1.5,
            timeout_us: 700_000.0,
        }
    }
}

/// How a trial ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CatchOutcome {
    Caught,
    /// The pads closed beside the ruler.
    ClosedBeside,
    /// The pads closed before the ruler was between them.
    ClosedEarly,
    /// The ruler fell out before the pads closed.
    FellThrough,
    /// Nothing happened before the timeout.
    Timeout,
}

impl CatchOutcome {
    /// The outcome's name in the text report.
    pub fn name(&self) -> &'static str {
        match self {
            CatchOutcome::Caught => "caught",
            CatchOutcome::ClosedBeside => "closedbeside",
            CatchOutcome::ClosedEarly => "closedearly",
            CatchOutcome::FellThrough => "fellthrough",
            CatchOutcome::Timeout => "timeout",
        }
    }
}

/// The falling ruler and the cameras' view of it.
pub struct CatchWorld {
    g: CatchGeometry,
    ruler: Ruler,
    style: RulerStyle,
    offset_mm: f64,
    tilt_deg: f64,
    /// Top of the view above the axis (mm), at the thumb camera's distance.
    view_top_mm: f64,
    scenes: [Scene; FINGERS],
    /// When the ruler is let go, us after the start of the run.
    release_us: f64,
    outcome: Option<(CatchOutcome, f64)>,
}

impl CatchWorld {
    pub fn new(g: CatchGeometry, rng: &mut Rng, paint: Option<Rgb>, release_us: f64) -> Self {
        let params = Params {
            object_absent: 0.0,
            ..Default::default()
        };
        let mut thumb = Scene::random(ObjectKind::Ruler, &params, rng);
        let mut style = match thumb.instances.first() {
            Some(Instance::Ruler { style, .. }) => style.clone(),
            _ => RulerStyle::random(rng),
        };
        if let Some(c) = paint {
            style.colour = c;
        }
        thumb.instances.clear();
        scenes::keep_rim_only(&mut thumb);
        let mut index = Scene::random(ObjectKind::Ruler, &params, rng);
        index.instances.clear();
        scenes::keep_rim_only(&mut index);
        let none = |rng: &mut Rng| Scene::random(ObjectKind::None, &params, rng);
        let scenes = [thumb, index, none(rng), none(rng), none(rng)];
        let offset_mm = g.lateral_sd_mm * rng.normal() as f64;
        let tilt_deg = g.tilt_sd_deg * rng.normal() as f64;
        Self {
            view_top_mm: CY as f64 / scenes::scale(g.ruler_distance_mm),
            g,
            ruler: Ruler::new(),
            style,
            offset_mm,
            tilt_deg,
            scenes,
            release_us,
            outcome: None,
        }
    }

    pub fn offset_mm(&self) -> f64 {
        self.offset_mm
    }

    pub fn ruler_length_mm(&self) -> f64 {
        self.style.length_mm as f64
    }

    pub fn outcome(&self) -> Option<&(CatchOutcome, f64)> {
        self.outcome.as_ref()
    }

    /// The ruler's lower end at `fallen_mm` (z down from the axis), mm.
    fn tip_z(&self, fallen_mm: f64) -> f64 {
        -(self.view_top_mm + self.g.start_above_view_mm) + fallen_mm
    }

    /// Length of ruler between the pads at `fallen_mm`, mm.
    fn between_pads(&self, fallen_mm: f64) -> f64 {
        let tip = self.tip_z(fallen_mm);
        let top = tip - self.ruler_length_mm();
        let h = self.g.pad_height_mm / 2.0;
        (tip.min(h) - top.max(-h)).max(0.0)
    }

    fn laterally_held(&self) -> bool {
        self.offset_mm.abs()
            < self.style.width_mm as f64 / 2.0 + self.g.pad_width_mm / 2.0 - self.g.min_overlap_mm
    }

    fn ruler_pose(&self, camera: usize, fallen_mm: f64) -> Pose {
        let (distance, side) = if camera == 0 {
            (self.g.ruler_distance_mm, 1.0)
        } else {
            (self.g.gap_mm - self.g.ruler_distance_mm, -1.0)
        };
        let s = scenes::scale(distance);
        // The index camera looks the other way: its view is mirrored left to right.
        let centre_z = self.tip_z(fallen_mm) - self.ruler_length_mm() / 2.0;
        Pose {
            x: CX + (side * self.offset_mm * s) as f32,
            y: CY + (centre_z * s) as f32,
            angle_deg: 90.0 + (side * self.tilt_deg) as f32,
            distance_mm: distance as f32,
            mirror: false,
        }
    }
}

impl World for CatchWorld {
    fn capture(
        &mut self,
        seq: u32,
        mid_us: f64,
        exposure_us: f64,
        faults: &[ImageFault; FINGERS],
    ) -> [Option<quant::Tensor3<u8>>; FINGERS] {
        let since = mid_us - self.release_us;
        let fallen = Ruler::fallen_at(since);
        let moving = !self.ruler.held() && since > 0.0;
        std::array::from_fn(|f| {
            let tear = match faults[f] {
                ImageFault::Dropped => return None,
                ImageFault::Torn(t) => Some(scenes::tear(t)),
                ImageFault::None => None,
            };
            let mut scene = self.scenes[f].clone();
            scene.camera.tear = tear;
            scene.camera.noise_seed = inhand_rng::mix(scene.camera.noise_seed, seq as u64);
            scene.camera.camera_motion = [0.0, 0.0];
            scene.camera.object_motion = [0.0, 0.0];
            if f < 2 {
                let held_at = self.ruler.fallen_mm();
                let fallen = if moving { fallen } else { held_at };
                let pose = self.ruler_pose(f, fallen);
                scene.instances.push(Instance::Ruler {
                    pose,
                    style: self.style.clone(),
                });
                if moving {
                    let blur_mm = Ruler::speed_at(since) * exposure_us / 1e6;
                    scene.camera.object_motion = [0.0, (blur_mm * pose.scale() as f64) as f32];
                }
            }
            Some(scenes::picture(&scene))
        })
    }

    fn obstacles(&self) -> [Option<f64>; 3] {
        let present = self.laterally_held() && self.between_pads(self.ruler.fallen_mm()) > 0.0;
        let thumb = self.g.ruler_distance_mm - self.g.contact_clearance_mm;
        let index = self.g.gap_mm - self.g.ruler_distance_mm - self.g.contact_clearance_mm;
        if present {
            [Some(thumb), Some(index), None]
        } else {
            [None, None, None]
        }
    }

    fn step(&mut self, now_us: f64, hand: &HandState, _halt_us: Option<f64>) -> bool {
        if self.outcome.is_some() {
            return true;
        }
        let closed = hand.thumb.contact && hand.index.contact;
        let fallen = self.ruler.tick(now_us - self.release_us, false);
        let outcome = if closed {
            let held = self.laterally_held() && self.between_pads(fallen) >= self.g.min_grip_mm;
            if held {
                self.ruler.tick(now_us - self.release_us, true);
                Some(CatchOutcome::Caught)
            } else if !self.laterally_held() {
                Some(CatchOutcome::ClosedBeside)
            } else if self.tip_z(fallen) < self.g.pad_height_mm / 2.0 {
                Some(CatchOutcome::ClosedEarly)
            } else {
                Some(CatchOutcome::FellThrough)
            }
        } else if self.tip_z(fallen) - self.ruler_length_mm() > self.g.pad_height_mm / 2.0 {
            Some(CatchOutcome::FellThrough)
        } else if now_us - self.release_us >= self.g.timeout_us {
            Some(CatchOutcome::Timeout)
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

// ---------------------------------------------------------------------------------------------
// Trials and the summary

use super::system::RunLog;
use super::{Experiment, ScenarioError, Setup, SystemSummary, TrialStart, mean_sd, median};
use inhand_grasp::{Mode, TriggerConfig};
use inhand_system::ethercat::pdo::GraspCommand;

/// The experiment: geometry and the controller's configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchConfig {
    pub geometry: CatchGeometry,
    /// Positive pixels summed over all five fingers, at least.
    pub threshold: u32,
    /// The controller calibrates on the held ruler (out of view) this long before the
    /// release, then needs the largest sum it saw plus `margin`.
    pub calibration_us: f64,
    pub margin: u32,
    /// Fingers whose counts are summed.
    pub fingers: [bool; FINGERS],
    pub max_age_ms: u8,
}

impl Default for CatchConfig {
    fn default() -> Self {
        Self {
            geometry: CatchGeometry::default(),
            threshold: 500,
            calibration_us: 250_000.0,
            margin: 300,
            fingers: [true; FINGERS],
            max_age_ms: 150,
        }
    }
}

impl CatchConfig {
    pub fn trigger(&self) -> TriggerConfig {
        TriggerConfig {
            threshold: self.threshold,
            fingers: self.fingers,
            mode: Mode::FirstCycle,
            max_age_ms: self.max_age_ms,
            min_fingers: 1,
            class: 0,
            command: GraspCommand::Catch,
            halt_arm: false,
            baseline: Some(inhand_grasp::Baseline {
                until_us: self.calibration_us,
                margin: self.margin,
            }),
        }
    }
}

/// Where the response time went, ms (sums to the response time).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Breakdown {
    /// Release -> exposure start of the frame that triggered (the ruler falling into view and
    /// the frame phase).
    pub wait_for_frame: f64,
    pub exposure_and_readout: f64,
    /// Image in its bank -> result of the finger that tipped the sum (earlier fingers first).
    pub five_camera_processing: f64,
    /// Result -> decoded on the PC (next EtherCAT cycle).
    pub ethercat_to_pc: f64,
    pub controller: f64,
    /// Decision -> command at the hand (next EtherCAT cycle).
    pub ethercat_to_hand: f64,
    pub finger_motion: f64,
}

impl Breakdown {
    pub fn total(&self) -> f64 {
        self.wait_for_frame
            + self.exposure_and_readout
            + self.five_camera_processing
            + self.ethercat_to_pc
            + self.controller
            + self.ethercat_to_hand
            + self.finger_motion
    }

    fn of(log: &RunLog, release_us: f64, end_us: f64) -> Option<Self> {
        let t = log.trigger.as_ref()?;
        let decisive = t
            .trigger
            .evidence
            .iter()
            .filter_map(|e| {
                log.results
                    .iter()
                    .find(|r| r.finger == e.finger && r.seq as u16 == e.seq)
            })
            .max_by(|a, b| a.done_us.total_cmp(&b.done_us))?;
        let exposure = *log.exposures.get(decisive.seq as usize)?;
        let delivered = t.delivered_us?;
        let ms = |a: f64, b: f64| (b - a) / 1e3;
        Some(Self {
            wait_for_frame: ms(release_us, exposure),
            exposure_and_readout: ms(exposure, decisive.ready_us),
            five_camera_processing: ms(decisive.ready_us, decisive.done_us),
            ethercat_to_pc: ms(decisive.done_us, t.trigger.at_us),
            controller: ms(t.trigger.at_us, t.decided_us),
            ethercat_to_hand: ms(t.decided_us, delivered),
            finger_motion: ms(delivered, end_us),
        })
    }
}

/// One trial.
#[derive(Clone, Debug, Serialize)]
pub struct CatchTrial {
    pub trial: u32,
    pub outcome: CatchOutcome,
    pub caught: bool,
    /// `sqrt(2 d / g)` from the fallen distance when the pads closed, ms.
    pub response_ms: Option<f64>,
    pub fallen_mm: f64,
    /// Release to the first exposure after it, ms (the frame phase).
    pub phase_ms: f64,
    pub lateral_offset_mm: f64,
    pub ruler_length_mm: f64,
    pub trigger_sum: Option<u32>,
    /// The finger whose result tipped the sum.
    pub trigger_finger: Option<String>,
    pub breakdown: Option<Breakdown>,
    pub failure: Option<String>,
    /// Every change of the summed fresh count the controller saw: (ms after the release,
    /// sum); negative times are the calibration.
    pub trace: Vec<(f64, u32)>,
    /// The threshold in force when the trigger fired.
    pub threshold: Option<u32>,
}

/// The experiment's summary.
#[derive(Clone, Debug, Serialize)]
pub struct CatchSummary {
    pub trials: u32,
    pub caught: u32,
    pub median_ms: Option<f64>,
    pub mean_ms: Option<f64>,
    pub sd_ms: Option<f64>,
    pub min_ms: Option<f64>,
    pub max_ms: Option<f64>,
    /// Medians over the caught trials, ms.
    pub breakdown_median: Option<Breakdown>,
    pub failures: Vec<(String, u32)>,
    pub paper: PaperCatch,
    pub system: SystemSummary,
}

/// The paper's figures (Fast Reactive Grasping section IV-B-1, Fig. 7).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PaperCatch {
    pub median_ms: f64,
    pub sd_ms: f64,
    pub trials: u32,
    pub caught: u32,
    pub humans_ms: [f64; 2],
}

pub const PAPER: PaperCatch = PaperCatch {
    median_ms: 154.0,
    sd_ms: 30.1,
    trials: 13,
    caught: 10,
    humans_ms: [168.0, 180.0],
};

/// The report of a run of the experiment.
#[derive(Clone, Debug, Serialize)]
pub struct CatchReport {
    pub seed: u64,
    pub config: CatchConfig,
    pub trials: Vec<CatchTrial>,
    pub summary: CatchSummary,
}

impl Experiment for CatchConfig {
    const NAME: &'static str = "catch";
    const OBJECT: &'static str = "ruler";
    const PAPER_TRIALS: u32 = 13;
    type Trial = CatchTrial;
    type Report = CatchReport;

    fn trial(
        &self,
        setup: &Setup,
        seed: u64,
        i: u32,
    ) -> Result<(CatchTrial, RunLog), ScenarioError> {
        let config = self;
        let TrialStart {
            seed: trial_seed,
            mut rng,
            phase_us,
        } = setup.trial_start(seed, i);
        let period = setup.system.camera.period_us();
        let release_us = config.calibration_us;
        let mut world = CatchWorld::new(config.geometry, &mut rng, setup.paint, release_us);
        let log = setup.run(
            &mut world,
            config.trigger(),
            trial_seed,
            phase_us,
            release_us + config.geometry.timeout_us,
        )?;
        let (outcome, end_us) = world
            .outcome()
            .cloned()
            .unwrap_or((CatchOutcome::Timeout, log.end_us));
        let fallen = Ruler::fallen_at(end_us - release_us);
        let caught = outcome == CatchOutcome::Caught;
        let breakdown = if caught {
            Breakdown::of(&log, release_us, end_us)
        } else {
            None
        };
        let trigger_finger = log.trigger.as_ref().and_then(|t| {
            t.trigger
                .evidence
                .iter()
                .filter_map(|e| {
                    log.results
                        .iter()
                        .find(|r| r.finger == e.finger && r.seq as u16 == e.seq)
                })
                .max_by(|a, b| a.done_us.total_cmp(&b.done_us))
                .map(|r| inhand_system::ethercat::pdo::FINGER_NAMES[r.finger].to_string())
        });
        let failure = match outcome {
            CatchOutcome::Caught => None,
            CatchOutcome::ClosedBeside => Some(format!(
                "unsuitable finger position: the ruler fell {:.1} mm off the pads' middle",
                world.offset_mm()
            )),
            CatchOutcome::ClosedEarly => {
                Some("fingers closed before the ruler was between them".into())
            }
            CatchOutcome::FellThrough => Some(format!(
                "the ruler fell through ({:.0} mm) before the fingers closed",
                fallen
            )),
            CatchOutcome::Timeout => Some("never detected".into()),
        };
        let t = CatchTrial {
            trial: i,
            outcome: outcome.clone(),
            caught,
            response_ms: caught.then(|| inhand_system::plant::response_ms(fallen)),
            fallen_mm: fallen,
            phase_ms: (phase_us - release_us).rem_euclid(period) / 1e3,
            lateral_offset_mm: world.offset_mm(),
            ruler_length_mm: world.ruler_length_mm(),
            trigger_sum: log.trigger.as_ref().map(|t| t.trigger.sum),
            trigger_finger,
            breakdown,
            failure,
            trace: log
                .trace
                .iter()
                .map(|p| ((p.t_us - release_us) / 1e3, p.sum))
                .collect(),
            threshold: log.trigger.as_ref().map(|t| t.trigger.threshold),
        };
        Ok((t, log))
    }

    fn report(
        &self,
        setup: &Setup,
        seed: u64,
        trials: Vec<CatchTrial>,
        logs: &[RunLog],
    ) -> CatchReport {
        let times: Vec<f64> = trials.iter().filter_map(|t| t.response_ms).collect();
        let ms = mean_sd(&times);
        let breakdowns: Vec<Breakdown> = trials.iter().filter_map(|t| t.breakdown).collect();
        let med = |f: fn(&Breakdown) -> f64| median(&breakdowns.iter().map(f).collect::<Vec<_>>());
        let breakdown_median = (!breakdowns.is_empty()).then(|| Breakdown {
            wait_for_frame: med(|b| b.wait_for_frame).unwrap_or(0.0),
            exposure_and_readout: med(|b| b.exposure_and_readout).unwrap_or(0.0),
            five_camera_processing: med(|b| b.five_camera_processing).unwrap_or(0.0),
            ethercat_to_pc: med(|b| b.ethercat_to_pc).unwrap_or(0.0),
            controller: med(|b| b.controller).unwrap_or(0.0),
            ethercat_to_hand: med(|b| b.ethercat_to_hand).unwrap_or(0.0),
            finger_motion: med(|b| b.finger_motion).unwrap_or(0.0),
        });
        let mut failures: Vec<(String, u32)> = Vec::new();
        for t in &trials {
            if !t.caught {
                let key = t.outcome.name().to_string();
                match failures.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, n)) => *n += 1,
                    None => failures.push((key, 1)),
                }
            }
        }
        let summary = CatchSummary {
            trials: trials.len() as u32,
            caught: trials.iter().filter(|t| t.caught).count() as u32,
            median_ms: median(&times),
            mean_ms: ms.map(|m| m.0),
            sd_ms: ms.map(|m| m.1),
            min_ms: times.iter().copied().reduce(f64::min),
            max_ms: times.iter().copied().reduce(f64::max),
            breakdown_median,
            failures,
            paper: PAPER,
            system: SystemSummary::of(logs, setup.system.budget_us),
        };
        CatchReport {
            seed,
            config: *self,
            trials,
            summary,
        }
    }
}
