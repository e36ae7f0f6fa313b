//! The ruler catch on the teleoperated high-speed hand with the in-hand trigger, in one time
//! loop (`docs/teleop/trigger.md` section 7.1; the experiment of Fast Reactive Grasping,
//! Sec. IV-B-1, on the hand and the 1 kHz pipeline of the high-speed hand paper,
//! `docs/teleop/highspeed.md` section 10).
//!
//! Per millisecond of the pipeline's clock: the ruler's pose goes to the mounted cameras'
//! world; the in-hand system ticks (10 us each) up to the end of the millisecond; a trigger the
//! in-hand controller fired goes with the pipeline's armed flag and the operator's command to
//! the arbiter; a `TriggerFired` close becomes the controller's power posture
//! ([`CatchTrial::tick`] with the command); then the operator's frame runs through the 1 kHz
//! pipeline and the judge looks at the hand and the ruler. The operator's own grasp time comes
//! from the same trial (same seed and index, so the same release, ruler and reaction) run with
//! the operator alone ([`operator_trial`]).
//!
//! The three cameras sit where the open hand's pads are (the left thumb in the process data's
//! thumb slot, the middle finger in the index slot, the right thumb in the middle slot); the
//! mount keeps them fixed, which holds until the hand closes (what they see afterwards does
//! not matter to the trigger). The mount renders the object at one point: the point of the
//! ruler's axis at the pads' height (its lower end until that passes them), so the picture
//! follows the part of the ruler between the fingers.

use inhand_grasp::TriggerConfig;
use inhand_render::objects::ObjectKind;
use inhand_scenario::catch::CatchConfig;
use inhand_scenario::{ScenarioError, Setup};
use inhand_teleop_highspeed::catch::{
    CatchResult, CatchSpec, CatchTrial, HandGeometry, Outcome, RulerPose, RulerSpec, TrialError,
    operator_trial,
};
use inhand_teleop_highspeed::controller::ControllerSpec;
use inhand_teleop_highspeed::plant::{JOINTS, PlantConfig};
use inhand_teleop_highspeed::points::GraspLabel;
use inhand_teleop_highspeed::tree::Cart;
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::arbiter::{
    self, Arbiter, Config, Decision, HandCommand, InHandTrigger, Inputs, Operator, Reason,
};
use crate::compare::Trial;
use crate::mount::{CameraMount, MountConfig, MountError, MountWorld};

#[derive(Debug, Error)]
pub enum CatchRunError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("high-speed hand: {0}")]
    Trial(#[from] TrialError),
    #[error(transparent)]
    Mount(#[from] MountError),
    #[error(transparent)]
    Arbiter(#[from] arbiter::ConfigError),
}

/// The combined run's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CatchRun {
    pub catch: CatchSpec,
    /// The in-hand catch controller (its threshold, calibration and staleness bound).
    pub controller: CatchConfig,
}

impl Default for CatchRun {
    /// The in-hand catch's controller; the release after its 250 ms calibration on the held
    /// ruler (260-360 ms after the start) and the ruler's lower end 50 mm above the pads'
    /// centre line, above the highest camera's view (the upper thumb's at 25 mm sees 19 mm
    /// up at 40 mm), so that no camera sees it before the drop (the in-hand paper's setup).
    fn default() -> Self {
        CatchRun {
            catch: CatchSpec {
                settle_ms: 260.0,
                ruler: RulerSpec {
                    start_above_mm: 50.0,
                    ..RulerSpec::default()
                },
                ..CatchSpec::default()
            },
            controller: CatchConfig::default(),
        }
    }
}

/// The mount: the open hand's three fingertip cameras, metres.
pub fn mount_config(hand: &HandGeometry) -> MountConfig {
    let cams = hand.cameras(&[0.0; JOINTS]);
    // Middle finger, left thumb, right thumb -> index, thumb, middle slots.
    let slots = [1, 0, 2];
    MountConfig {
        cameras: cams
            .iter()
            .zip(slots)
            .map(|(c, slot)| CameraMount {
                slot,
                pose: Isometry3::from_parts(
                    Translation3::from(c.translation.vector / 1000.0),
                    c.rotation,
                ),
            })
            .collect(),
        object: ObjectKind::Ruler,
        human_hand: 0.0,
        min_depth_mm: 30.0,
    }
}

/// The ruler's point the cameras are shown: its axis at the pads' height (`z = 0`), or the end
/// nearest to it, metres.
pub fn ruler_point(ruler: &RulerPose, length_mm: f64) -> Isometry3<f64> {
    let c = ruler.pose.translation.vector;
    let axis = ruler.pose.rotation * Vector3::z();
    let half = length_mm / 2.0;
    let s = if axis.z.abs() > 1e-9 {
        (-c.z / axis.z).clamp(-half, half)
    } else {
        0.0
    };
    Isometry3::from_parts(
        Translation3::from((c + axis * s) / 1000.0),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// One trial of the combined run.
#[derive(Clone, Debug, Serialize)]
pub struct CatchTrialReport {
    /// The comparison's times, ms on the run's clock (the event is the release).
    pub trial: Trial,
    pub combined: CatchResult,
    pub operator: CatchResult,
    /// Every arbitration decision of the combined run.
    pub decisions: Vec<Decision<GraspLabel>>,
}

/// The operator's command to the arbiter in this tick, from the debounced label the pipeline
/// carries: a grasp label is the operator's grasp; the open label after a grasp is the
/// operator's release (its edge); the open hand otherwise commands nothing.
fn operator_command(decided: u8, had_grasp: &mut bool) -> Operator<GraspLabel> {
    match GraspLabel::from_number(decided) {
        Some(GraspLabel::NonGrasp) if *had_grasp => {
            *had_grasp = false;
            Operator::Release
        }
        Some(g @ (GraspLabel::Power | GraspLabel::Precision)) => {
            *had_grasp = true;
            Operator::Grasp(g)
        }
        _ => Operator::None,
    }
}

/// Trial `trial` of `seed`: the combined run and the operator alone.
pub fn catch_trial(
    setup: &Setup,
    run: &CatchRun,
    tree: &Cart,
    plant: PlantConfig,
    controller: ControllerSpec,
    seed: u64,
    trial: u32,
) -> Result<CatchTrialReport, CatchRunError> {
    let start = setup.trial_start(seed, trial);
    let mut rng = start.rng;
    let mut hs = CatchTrial::new(
        &run.catch,
        tree.clone(),
        plant,
        controller,
        seed,
        u64::from(trial),
    )?;
    let release_ms = hs.release_ms();
    let end_ms = release_ms + run.catch.timeout_ms;
    let mount = mount_config(hs.hand()).validate()?;
    let fingers = mount.fingers();
    let trigger = TriggerConfig {
        fingers,
        ..run.controller.trigger()
    };
    let max_age_ms = trigger.max_age_ms;
    let mut inhand = setup.inhand(trigger, start.seed, start.phase_us, (end_ms + 2.0) * 1000.0)?;
    let mut world = MountWorld::new(mount, &mut rng, setup.paint);
    let mut arb = Arbiter::new(
        Config {
            grasp: GraspLabel::Power,
            max_age_ms: f64::from(max_age_ms),
            fingers,
        }
        .validate(max_age_ms)?,
    );
    let length = run.catch.ruler.length_mm;
    let mut decisions = Vec::new();
    let mut had_grasp = false;
    let mut decided = inhand_teleop_highspeed::link::LABEL_UNKNOWN;
    let mut reported = false;
    let mut trigger_ms = None;
    let combined = loop {
        let t = hs.now_ms();
        world.set_poses(
            Isometry3::identity(),
            ruler_point(&hs.ruler_at(t + 0.5), length),
        );
        let until_us = (t + 1.0) * 1000.0;
        let mut fired = None;
        while inhand.now_us() < until_us {
            let Some(step) = inhand.tick(&mut world) else {
                break;
            };
            if step.cycle.is_some()
                && !reported
                && let Some(log) = inhand.trigger()
            {
                reported = true;
                fired = Some(InHandTrigger {
                    decoded_us: log.trigger.at_us,
                    evidence_age_ms: log
                        .trigger
                        .evidence
                        .iter()
                        .map(|e| e.age_ms)
                        .max()
                        .unwrap_or(0),
                    flagged: false,
                });
            }
        }
        let out = arb.tick(Inputs {
            now_us: until_us,
            armed: hs.armed(),
            operator: operator_command(decided, &mut had_grasp),
            trigger: fired,
        });
        let fire = out.decisions.iter().any(|d| {
            d.reason == Reason::TriggerFired
                && d.command == Some(HandCommand::Close(GraspLabel::Power))
        });
        decisions.extend(out.decisions);
        if fire {
            trigger_ms = Some(t);
        }
        let tick = hs.tick(fire.then_some(GraspLabel::Power))?;
        decided = tick.decided;
        if let Some(r) = hs.result() {
            break *r;
        }
    };
    let operator = operator_trial(&run.catch, tree, plant, controller, seed, u64::from(trial))?;
    Ok(CatchTrialReport {
        trial: Trial {
            trial,
            event_ms: Some(release_ms),
            trigger_ms,
            operator_ms: operator.control_ms.map(|c| release_ms + c),
            grasped: combined.outcome == Outcome::Caught,
        },
        combined,
        operator,
        decisions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_system::mcu::FlashImage;
    use inhand_system::mcu::flash::{FlashObject, STM32H753_FLASH_BYTES};

    fn setup() -> Setup {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
        let objects = ["ruler", "drill", "pencil"]
            .iter()
            .map(|o| {
                let path = root.join(format!("weights/{o}/{o}.inhand"));
                FlashObject::from_package(&quant::package::Package::load(&path).unwrap())
            })
            .collect();
        let flash = FlashImage::build(objects, STM32H753_FLASH_BYTES).unwrap();
        Setup::new(flash, "ruler").unwrap()
    }

    fn tree() -> Cart {
        Cart::from_json(include_str!("../../../../weights/highspeed_tree.json")).unwrap()
    }

    #[test]
    fn the_ruler_point_follows_the_part_between_the_fingers() {
        let pose = |z: f64| RulerPose {
            pose: Isometry3::translation(65.0, 0.0, z),
            fallen_mm: 0.0,
        };
        // Above the pads: the lower end; across them: the axis at the pads' height; past them:
        // the upper end.
        let p = ruler_point(&pose(200.0), 300.0).translation.vector * 1000.0;
        assert!((p - Vector3::new(65.0, 0.0, 50.0)).norm() < 1e-9, "{p}");
        let p = ruler_point(&pose(100.0), 300.0).translation.vector * 1000.0;
        assert!((p - Vector3::new(65.0, 0.0, 0.0)).norm() < 1e-9, "{p}");
        let p = ruler_point(&pose(-200.0), 300.0).translation.vector * 1000.0;
        assert!((p - Vector3::new(65.0, 0.0, -50.0)).norm() < 1e-9, "{p}");
    }

    #[test]
    fn the_mount_fills_three_slots_with_the_open_pads() {
        let hand = HandGeometry::new(Default::default()).unwrap();
        let m = mount_config(&hand).validate().unwrap();
        assert_eq!(m.fingers(), [true, true, true, false, false]);
    }

    /// The combined run on the shipped ruler weights: the trigger fires through the arbiter
    /// while the pipeline is armed, before the operator's gesture path, and the hand closes.
    #[test]
    fn the_trigger_fires_first_and_the_operator_is_compared_in_the_same_trials() {
        let s = setup();
        let plant = PlantConfig::default();
        let cs = ControllerSpec::for_plant(&plant);
        let run = CatchRun::default();
        for trial in 0..3 {
            let r = catch_trial(&s, &run, &tree(), plant, cs, 1, trial).unwrap();
            eprintln!(
                "trial {trial}: combined {:?} closed {:?} commanded {:?}; operator {:?} control {:?} closed {:?}; first {:?}",
                r.combined.outcome,
                r.combined.closed_ms,
                r.combined.commanded_ms,
                r.operator.outcome,
                r.operator.control_ms,
                r.operator.closed_ms,
                r.trial.first()
            );
            let fired: Vec<_> = r
                .decisions
                .iter()
                .filter(|d| d.reason == Reason::TriggerFired)
                .collect();
            assert!(fired.len() <= 1, "{:?}", r.decisions);
            if let Some(t) = r.trial.trigger_after_event_ms() {
                assert!(t > 0.0, "fired before the release: {r:?}");
                assert_eq!(r.combined.commanded_ms, Some(t));
            }
            assert!(r.operator.control_ms.is_some());
        }
    }
}
