//! The LWR handover end to end (`docs/teleop/trigger.md` section 5): the arm-and-hand paper's
//! pipeline (`inhand_teleop_lwr::pipeline::Pipeline`, one 5 ms FRI cycle per step) and the in-hand
//! system of Fast Reactive Grasping (Sec. III, the handover of Sec. IV-B-2) in one time loop. A
//! person holds the YCB drill out at the place the operator's reach brings the hand to; five
//! fingertip cameras on the DLR/HIT hand see it as the hand approaches; the in-hand controller's
//! handover trigger goes through the [`Arbiter`] (armed in REACH) to the robot PC, which closes
//! the grasp database's power grasp. Without the trigger, or when it loses, the operator's
//! power gesture closes the hand as in the pipeline's own run.
//!
//! Per pipeline step at time `t`: the pipeline ticks (camera PC, T2CMD, robot PC); the flange's
//! pose comes from the LWR's forward kinematics of the measured joints; the mounted cameras'
//! world is given the flange's and the drill's poses; the in-hand system ticks at its 10 us
//! tick up to `t` plus one step; the arbiter takes the pipeline's phase (armed = REACH), the
//! operator's command (the robot PC's GRASP or HOLD with the camera PC's grasp, RELEASE) and the
//! trigger the in-hand controller fired, and its close goes to the robot PC
//! (`RobotPc::close_hand`).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use thiserror::Error;

use inhand_grasp::TriggerConfig;
use inhand_render::objects::ObjectKind;
use inhand_rng::Rng;
use inhand_scenario::handover::HandoverConfig;
use inhand_scenario::system::{InHand, RunLog};
use inhand_scenario::{ScenarioError, Setup};
use inhand_teleop::kin::Robot;
use inhand_teleop_lwr::code::{GraspType, Phase, Quadrant};
use inhand_teleop_lwr::ik::{IkError, LwrIk};
use inhand_teleop_lwr::mapping::reach_orientation;
use inhand_teleop_lwr::pipeline::{Pipeline, PipelineConfig, PipelineError, PipelineTick};
use inhand_teleop_lwr::scene::{REACH_M, TaskPhase, WRIST_START_M};

use crate::arbiter::{
    self, Arbiter, Config as ArbiterConfig, Decision, HandCommand, InHandTrigger, Operator, Reason,
};
use crate::compare::Trial;
use crate::mount::{MountConfig, MountError, MountWorld};

/// Refusals and failures of the combined run, by layer.
#[derive(Debug, Error)]
pub enum HandoverError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    InHand(#[from] ScenarioError),
    #[error(transparent)]
    Mount(#[from] MountError),
    #[error(transparent)]
    Arbiter(#[from] arbiter::ConfigError),
    #[error("LWR kinematics: {0}")]
    Ik(#[from] IkError),
    #[error("robot model: {0}")]
    Robot(String),
    #[error("handover setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

/// Where the person holds the drill and when the hand can close on it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DrillConfig {
    /// The drill's centre ahead of the fingertip cameras at the end of the reach, along the
    /// approach axis, m.
    pub depth_m: f64,
    /// Each trial moves the drill by up to this much across the approach axis, m (the person
    /// holds it out a little differently every time).
    pub spread_m: f64,
    /// The person's sway: amplitude (m) and frequency (Hz), across the approach axis.
    pub sway_m: f64,
    pub sway_hz: f64,
    /// The grasp volume: the drill within this depth ahead of the fingertip plane ...
    pub reach_depth_m: f64,
    /// ... and this far off the approach axis is "within reach", m.
    pub reach_radius_m: f64,
    /// From the close command to the fingers around the drill, s: the hand closes on the drill
    /// when it is within reach then.
    pub close_s: f64,
}

impl Default for DrillConfig {
    fn default() -> Self {
        Self {
            depth_m: 0.12,
            spread_m: 0.02,
            sway_m: 0.005,
            sway_hz: 0.4,
            reach_depth_m: 0.18,
            reach_radius_m: 0.06,
            close_s: 0.3,
        }
    }
}

/// The combined run's configuration.
#[derive(Clone, Debug)]
pub struct HandoverRun {
    pub pipeline: PipelineConfig,
    /// The in-hand system (flash, class, engine, faults).
    pub setup: Setup,
    pub mount: MountConfig,
    /// The in-hand controller's handover trigger (threshold, periods, staleness bound).
    pub handover: HandoverConfig,
    pub drill: DrillConfig,
    /// The in-hand system runs from this pipeline time on, s (before, the hand is at home far
    /// from the drill, and the arbiter is not armed before the reach).
    pub inhand_from_s: f64,
    /// The operator's reaction time from the event to the start of the grasp gesture, s
    /// (the teleoperation core's operator model has none: assumption, section 5).
    pub reaction_s: f64,
    /// The trigger is used (false: the operator's gesture path alone).
    pub trigger: bool,
    /// Keep the pipeline's steps in the trial (for recordings and checks).
    pub keep_steps: bool,
}

/// Everything a trial recorded.
#[derive(Clone, Debug, Serialize)]
pub struct HandoverTrial {
    /// The comparison's times; the operator's is the event + the reaction time + the
    /// recognition time measured in this run.
    pub times: Trial,
    /// The scripted grasp gesture's start and the robot PC's GRASP (the operator's command as
    /// the pipeline delivered it), ms: their difference is the gesture path's recognition time.
    pub gesture_ms: Option<f64>,
    pub operator_command_ms: Option<f64>,
    /// The trigger's grasp closed the hand (not the operator's).
    pub by_trigger: bool,
    /// The arbiter's decisions with their reasons.
    pub decisions: Vec<Decision<GraspType>>,
    pub arbiter: arbiter::Stats,
    /// The in-hand system's log (results, drops, counters).
    #[serde(skip)]
    pub inhand: RunLog,
    /// The pipeline's steps (when kept).
    #[serde(skip)]
    pub ticks: Vec<PipelineTick>,
}

/// The drill's pose at `t_s`: at the reach's end point, `depth` ahead of the fingertip plane
/// along the approach axis, moved across by the trial's offset and the person's sway.
#[derive(Clone, Copy, Debug)]
struct Drill {
    centre: Vector3<f64>,
    across: Vector3<f64>,
    sway_m: f64,
    sway_hz: f64,
    phase: f64,
}

impl Drill {
    fn at(&self, t_s: f64) -> Isometry3<f64> {
        let s = self.sway_m * (std::f64::consts::TAU * self.sway_hz * t_s + self.phase).sin();
        Isometry3::from_parts(
            Translation3::from(self.centre + self.across * s),
            UnitQuaternion::identity(),
        )
    }
}

impl HandoverRun {
    /// Run trial `i` of `seed`.
    pub fn trial(&self, seed: u64, i: u32) -> Result<HandoverTrial, HandoverError> {
        let mount = self.mount.validate()?;
        let d = self.drill;
        for (field, v) in [
            ("drill.depth_m", d.depth_m),
            ("drill.reach_depth_m", d.reach_depth_m),
            ("drill.reach_radius_m", d.reach_radius_m),
            ("drill.close_s", d.close_s),
            ("inhand_from_s", self.inhand_from_s),
            ("reaction_s", self.reaction_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(HandoverError::Setting {
                    field,
                    value: v,
                    reason: "must be finite and not negative",
                });
            }
        }
        let trial_seed = inhand_rng::mix(seed, i as u64);
        let mut rng = Rng::new(trial_seed);
        let mut pc = self.pipeline.clone();
        pc.scene.seed = seed.wrapping_add(i as u64);
        let mut pipeline = Pipeline::new(pc)?;
        let robot = Robot::by_name("kuka-lwr4").map_err(|e| HandoverError::Robot(e.to_string()))?;
        let ik = LwrIk::for_robot(&robot)?;
        // The reach's end point and orientation in the base frame (the mapping of the
        // scripted wrist move; the scene's quadrant code is quadrant 1).
        let q = Quadrant::new(1).expect("quadrant 1 exists");
        let mapping = pipeline.robot().mapping();
        let w0 = Vector3::from(WRIST_START_M);
        let w1 = w0 + Vector3::new(REACH_M, 0.0, 0.0);
        let end = mapping.position(q, &w1, &w0);
        let rot: Matrix3<f64> = mapping.orientation(q, &reach_orientation());
        let approach = rot.column(2).into_owned();
        let tip = mount
            .config()
            .cameras
            .iter()
            .map(|c| c.pose.translation.vector.z)
            .fold(0.0, f64::max);
        let across = rot.column(0).into_owned();
        let side = rot.column(1).into_owned();
        let offset = across * rng.range_f64(-d.spread_m, d.spread_m)
            + side * rng.range_f64(-d.spread_m, d.spread_m);
        let drill = Drill {
            centre: end + approach * (tip + d.depth_m) + offset,
            across,
            sway_m: d.sway_m,
            sway_hz: d.sway_hz,
            phase: rng.range_f64(0.0, std::f64::consts::TAU),
        };
        let mut world = MountWorld::new(mount.clone(), &mut rng, self.setup.paint);
        let trigger = TriggerConfig {
            fingers: mount.fingers(),
            ..self.handover.trigger()
        };
        let arbiter_config = ArbiterConfig {
            grasp: GraspType::Power,
            max_age_ms: trigger.max_age_ms as f64,
            fingers: mount.fingers(),
        }
        .validate(trigger.max_age_ms)?;
        let mut arbiter = Arbiter::new(arbiter_config);
        let end_s = pipeline.frames() as f64 / inhand_teleop_lwr::scene::FPS
            + inhand_teleop_lwr::pipeline::TAIL_S;
        let offset_us = self.inhand_from_s * 1e6;
        let phase_us = rng.f32() as f64 * self.setup.system.camera.period_us();
        let mut inhand: InHand = self.setup.inhand(
            trigger.clone(),
            trial_seed,
            phase_us,
            ((end_s - self.inhand_from_s).max(0.0) + 0.01) * 1e6,
        )?;
        let mut log = RunLog::empty();
        let mut fired: Option<InHandTrigger> = None;
        let mut reported = false;
        let mut last_grasp: Option<GraspType> = None;
        let mut decisions = Vec::new();
        let mut ticks = Vec::new();
        let (mut event_s, mut trigger_s, mut operator_s) = (None, None, None);
        let mut by_trigger = false;
        let within = |hand: &Isometry3<f64>, o: &Isometry3<f64>| {
            let p = hand.inverse_transform_point(&Point3::from(o.translation.vector));
            let ahead = p.z - tip;
            (0.0..=d.reach_depth_m).contains(&ahead) && p.x.hypot(p.y) <= d.reach_radius_m
        };
        let mut hands: Vec<(f64, Isometry3<f64>)> = Vec::new();
        let mut gesture_s = None;
        while !pipeline.done() {
            let t_s = pipeline.now().as_nanos() as f64 * 1e-9;
            if gesture_s.is_none() && pipeline.scene().script().phase(t_s) == TaskPhase::GraspCode {
                gesture_s = Some(t_s);
            }
            let tick = pipeline.tick()?;
            if let Some(g) = tick.frame.as_ref().and_then(|f| f.command.grasp) {
                last_grasp = Some(g);
            }
            let (p, r) = ik.fk(&tick.robot.joints);
            let hand =
                Isometry3::from_parts(Translation3::from(p), UnitQuaternion::from_matrix(&r));
            let object = drill.at(t_s);
            hands.push((t_s, hand));
            if event_s.is_none() && within(&hand, &object) {
                event_s = Some(t_s);
            }
            world.set_poses(hand, object);
            // The in-hand system up to the next step.
            let step_s = t_s + self.pipeline.robot.fri.cycle_ms * 1e-3;
            while t_s >= self.inhand_from_s && inhand.now_us() + offset_us < step_s * 1e6 {
                let Some(step) = inhand.tick(&mut world) else {
                    break;
                };
                if let Some(c) = &step.cycle
                    && c.decision.command.is_some()
                    && !reported
                    && let Some(t) = inhand.controller().trigger()
                {
                    reported = true;
                    let flagged = c.inputs.is_none_or(|d| {
                        d.errors != 0 || t.evidence.iter().any(|e| !d.fingers[e.finger].usable())
                    });
                    fired = Some(InHandTrigger {
                        decoded_us: c.decoded_us + offset_us,
                        evidence_age_ms: t.evidence.iter().map(|e| e.age_ms).max().unwrap_or(0),
                        flagged,
                    });
                }
                log.push(step);
            }
            let armed = tick.robot.phase == Some(Phase::Reach);
            let operator = match tick.robot.phase {
                Some(Phase::Grasp | Phase::Hold) => {
                    last_grasp.map_or(Operator::None, Operator::Grasp)
                }
                Some(Phase::Release) => Operator::Release,
                _ => Operator::None,
            };
            if operator_s.is_none() && matches!(operator, Operator::Grasp(_)) {
                operator_s = Some(t_s);
            }
            let out = arbiter.tick(arbiter::Inputs {
                now_us: t_s * 1e6,
                armed,
                operator,
                trigger: if self.trigger { fired.take() } else { None },
            });
            for dcs in &out.decisions {
                if dcs.reason == Reason::TriggerFired
                    && let Some(HandCommand::Close(g)) = dcs.command
                {
                    pipeline.robot_mut().close_hand(g);
                    trigger_s = Some(t_s);
                    by_trigger = operator_s.is_none();
                }
            }
            decisions.extend(out.decisions);
            if self.keep_steps {
                ticks.push(tick);
            }
        }
        inhand.finish(&mut log);
        // Closed on the drill: within reach when the fingers arrive.
        let closed_on_drill = |at_s: f64| {
            let t = at_s + d.close_s;
            hands
                .iter()
                .find(|(ts, _)| *ts >= t)
                .or(hands.last())
                .is_some_and(|(ts, h)| within(h, &drill.at(*ts)))
        };
        // The operator's grasp from the event: reaction, then the gesture path's recognition.
        let operator_model_s = match (event_s, gesture_s, operator_s) {
            (Some(e), Some(g), Some(o)) => Some(e + self.reaction_s + (o - g)),
            _ => None,
        };
        let first_s = match (trigger_s, operator_model_s) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Ok(HandoverTrial {
            times: Trial {
                trial: i,
                event_ms: event_s.map(|t| t * 1e3),
                trigger_ms: trigger_s.map(|t| t * 1e3),
                operator_ms: operator_model_s.map(|t| t * 1e3),
                grasped: first_s.is_some_and(closed_on_drill),
            },
            gesture_ms: gesture_s.map(|t| t * 1e3),
            operator_command_ms: operator_s.map(|t| t * 1e3),
            by_trigger,
            decisions,
            arbiter: arbiter.stats(),
            inhand: log,
            ticks,
        })
    }
}

/// The default combined run: the LWR power task, the built-in drill package's setup, five
/// cameras on the DLR/HIT hand, the handover experiment's trigger.
pub fn default_run(pipeline: PipelineConfig, setup: Setup) -> HandoverRun {
    HandoverRun {
        pipeline,
        setup,
        mount: MountConfig::dlr_hit(ObjectKind::Drill),
        handover: HandoverConfig::default(),
        drill: DrillConfig::default(),
        inhand_from_s: 8.0,
        reaction_s: 0.25,
        trigger: true,
        keep_steps: false,
    }
}
