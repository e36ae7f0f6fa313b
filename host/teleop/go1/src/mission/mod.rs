//! The pick-and-place mission of the quadruped-with-arm paper ("Human-Robot Interaction Using
//! Dynamic Hand Gesture for Teleoperation of Quadruped Robots with a Robotic Arm", Sec. 4.3,
//! Table 4: 13 of 15 trials completed, 57.69 s on average), docs/teleop/go1.md
//! section 8.
//!
//! One trial, on a 30 Hz simulated clock: the operator walks the dog to target 1 with a palm,
//! stops it with a fist, switches to the arm, tracks with a palm until the gripper is over the
//! object, pinches (closes), switches back, walks to target 2, switches and pinches again
//! (releases). The real [`StateMachine`] takes the gestures, the real `HighCmd` bytes drive the
//! simulated Go1's plant ([`Go1Robot`]), and the real [`Arm`] (virtual box and DLS IK on the
//! myCobot 280) places the gripper, read back through the forward kinematics. What the
//! operator model assumes (every number is in [`OperatorModel`]):
//!
//! - each gesture is performed after a reaction time (normal, mean 0.6 s, sd 0.15 s, clamped
//!   to 0.3-1.2 s); the hand is rendered and classified ([`hand`]): the shipped GRU through the
//!   online recogniser decides when (and whether) it fires, and any other gesture it fires on
//!   the way acts on the state machine too; a gesture not recognised within 2.5 s of its start
//!   is repeated, the hand dropped to rest in between;
//! - walking: the palm at 30 deg tilt straight toward the goal (translate-only, the joystick's
//!   0.4 m/s at 45 deg: 0.23 m/s); the operator sees the dog's position with a 3 cm error and
//!   gives the fist when the remaining distance is what the dog covers in the expected
//!   reaction and recognition time (0.6 s, learned from practice); out of the arm's reach,
//!   another short walk follows;
//! - reaching: the operator moves the palm so the gripper approaches the object it sees, as a
//!   first-order response (time constant 0.6 s); the seen object position has an error of
//!   3 mm per axis, growing to 6 mm when the gripper is within 5 cm of the object (the arm
//!   occludes it from the operator's view), drawn again every 1.0 s; once the seen error stays
//!   under 6 mm for 0.3 s the operator pinches; the grasp holds when the true gripper-object
//!   distance at the pinch is under 15 mm (the open jaws' margin), else the trial fails
//!   ("grasp missed"), as the paper's two failed trials did not retry;
//! - a trial longer than 150 s fails ("timeout").

pub mod hand;
#[cfg(test)]
mod tests;

use inhand_rng::{Rng, mix};
use std::time::Duration;

use inhand_teleop::clock::Time;
use serde::Serialize;

use crate::arm::{Arm, ArmConfig, ArmError, ArmMap};
use crate::gesture::{Gesture, GestureError, GruNet};
use crate::go1::highcmd::{HighCmd, HighCmdSpec};
use crate::go1::sim::{Go1Faults, Go1Params, Go1Robot, Go1SimConfig};
use crate::state::{ArmOut, DogOut, Mode, StateConfig, StateInput, StateMachine};
use hand::OperatorHand;

/// Frame period of the mission's clock.
const DT: f64 = 1.0 / 30.0;

/// The operator's assumed abilities (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OperatorModel {
    pub reaction_mean_s: f64,
    pub reaction_sd_s: f64,
    pub reaction_range_s: [f64; 2],
    /// The recognition time the operator expects (to time the fist that stops the dog).
    pub expected_recognition_s: f64,
    /// How long the operator holds a gesture that does not fire before repeating it.
    pub give_up_s: f64,
    pub walk_speed_mps: f64,
    pub position_error_m: f64,
    pub track_tau_s: f64,
    pub seen_sigma_m: f64,
    pub occluded_sigma_m: f64,
    pub occlusion_radius_m: f64,
    pub redraw_s: f64,
    pub settle_m: f64,
    pub settle_s: f64,
    pub grasp_m: f64,
    pub timeout_s: f64,
}

impl Default for OperatorModel {
    fn default() -> Self {
        OperatorModel {
            reaction_mean_s: 0.6,
            reaction_sd_s: 0.15,
            reaction_range_s: [0.3, 1.2],
            expected_recognition_s: 0.6,
            give_up_s: 2.5,
            walk_speed_mps: 0.4 * (30.0 - 10.0) / (45.0 - 10.0),
            position_error_m: 0.03,
            track_tau_s: 0.6,
            seen_sigma_m: 0.003,
            occluded_sigma_m: 0.006,
            occlusion_radius_m: 0.05,
            redraw_s: 1.0,
            settle_m: 0.006,
            settle_s: 0.3,
            grasp_m: 0.015,
            timeout_s: 150.0,
        }
    }
}

/// The course: the dog starts at the origin facing +x.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Course {
    /// The object at target 1 and the drop point at target 2, world x, y (m).
    pub targets: [[f64; 2]; 2],
    /// Their height in the arm's base frame (m).
    pub height_m: f64,
    /// Where the operator parks the dog: the target this far ahead of the arm's base (m).
    pub standoff_m: f64,
}

impl Default for Course {
    /// Target 1 3 m ahead and 0.5 m to the left, target 2 2 m further and 1.5 m to the right.
    fn default() -> Self {
        Course {
            targets: [[3.0, 0.5], [5.0, -1.0]],
            height_m: 0.12,
            standoff_m: 0.185,
        }
    }
}

/// One trial's result (Table 4's columns).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trial {
    pub trial: u32,
    pub success: bool,
    pub time_s: f64,
    pub failure: Option<String>,
    /// Gripper-object distance at the pinch (m), when it came to one.
    pub grasp_error_m: Option<f64>,
    /// Walks the operator needed (two without a correction).
    pub walks: u32,
    /// Gestures that did not fire within the give-up time and were repeated.
    pub repeats: u32,
    /// Gestures recognised as meant, and their mean recognition time (from the start of the
    /// hand's transition to the recogniser's event), seconds.
    pub recognised: u32,
    pub mean_recognition_s: Option<f64>,
    /// Events of another gesture than the one meant (each acted on the state machine).
    pub false_events: u32,
    /// Frames the network classified.
    pub classified_frames: u32,
}

/// Over the trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub trials: u32,
    pub completed: u32,
    pub mean_time_s: Option<f64>,
    pub sd_time_s: Option<f64>,
    /// Over all trials: gestures recognised as meant, their mean recognition time, the
    /// repeats (misses) and the events of another gesture.
    pub recognised: u32,
    pub mean_recognition_s: Option<f64>,
    pub repeats: u32,
    pub false_events: u32,
    pub paper_completed: u32,
    pub paper_trials: u32,
    pub paper_mean_time_s: f64,
}

/// Every trial and the summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MissionReport {
    pub trials: Vec<Trial>,
    pub summary: Summary,
    pub operator: OperatorModel,
    pub course: Course,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Walk { leg: usize, stopping: bool },
    Settle { leg: usize },
    ToArm { leg: usize },
    Reach { leg: usize, settled_for: f64 },
    Pinch { leg: usize },
    ToDog,
}

struct Run<'a> {
    m: &'a OperatorModel,
    rng: Rng,
    repeats: u32,
    recognition: Vec<f64>,
    false_events: u32,
    classified: u32,
}

impl Run<'_> {
    fn reaction(&mut self) -> f64 {
        let [lo, hi] = self.m.reaction_range_s;
        (self.m.reaction_mean_s + self.m.reaction_sd_s * self.rng.normal_f64()).clamp(lo, hi)
    }

    fn gauss3(&mut self, sigma: f64) -> [f64; 3] {
        std::array::from_fn(|_| sigma * self.rng.normal_f64())
    }
}

/// A gesture the operator means to make: which, when the hand starts it, whether it repeats a
/// missed one.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Intent {
    gesture: Gesture,
    at_s: f64,
    retry: bool,
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// What can stop the mission from being set up.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error("mission arm: {0}")]
    Arm(#[from] ArmError),
    #[error("mission robot model: {0}")]
    Kin(#[from] inhand_teleop::kin::KinError),
    #[error("mission Go1: {0}")]
    Go1(#[from] crate::go1::Go1Error),
    #[error("mission gestures: {0}")]
    Gesture(#[from] GestureError),
    #[error("mission state machine: {0}")]
    State(#[from] crate::state::StateError),
}

/// The mission's machinery, checked once.
pub struct Mission {
    model: OperatorModel,
    course: Course,
    map: ArmMap,
    go1: Go1SimConfig,
    net: GruNet,
}

impl Mission {
    pub fn new(model: OperatorModel, course: Course) -> Result<Mission, MissionError> {
        let robot = inhand_teleop::kin::Robot::by_name("mycobot280")?;
        let map = ArmConfig::default().validate(robot)?;
        let go1 = Go1SimConfig::new(Go1Params::default())?;
        Ok(Mission {
            model,
            course,
            map,
            go1,
            net: GruNet::shipped()?,
        })
    }

    /// `trials` trials, trial `k` seeded from `mix(seed, k)`, on two threads.
    pub fn run(&self, trials: u32, seed: u64) -> Result<MissionReport, MissionError> {
        let run_one = |k: u32| self.trial(k, mix(seed, u64::from(k)));
        let mut list: Vec<Trial> = std::thread::scope(|s| {
            let odd = s.spawn(|| {
                (1..=trials)
                    .step_by(2)
                    .map(run_one)
                    .collect::<Result<Vec<_>, _>>()
            });
            let even = (2..=trials)
                .step_by(2)
                .map(run_one)
                .collect::<Result<Vec<_>, _>>();
            let odd = odd.join().expect("a trial thread does not panic");
            odd.and_then(|mut o| {
                o.extend(even?);
                Ok(o)
            })
        })?;
        list.sort_by_key(|t| t.trial);
        let times: Vec<f64> = list
            .iter()
            .filter(|t| t.success)
            .map(|t| t.time_s)
            .collect();
        let n = times.len();
        let mean = (n > 0).then(|| times.iter().sum::<f64>() / n as f64);
        let sd = mean
            .filter(|_| n > 1)
            .map(|m| (times.iter().map(|t| (t - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        let recognised: u32 = list.iter().map(|t| t.recognised).sum();
        let rec_sum: f64 = list
            .iter()
            .filter_map(|t| t.mean_recognition_s.map(|m| m * f64::from(t.recognised)))
            .sum();
        Ok(MissionReport {
            summary: Summary {
                trials,
                completed: n as u32,
                mean_time_s: mean,
                sd_time_s: sd,
                recognised,
                mean_recognition_s: (recognised > 0).then(|| rec_sum / f64::from(recognised)),
                repeats: list.iter().map(|t| t.repeats).sum(),
                false_events: list.iter().map(|t| t.false_events).sum(),
                paper_completed: 13,
                paper_trials: 15,
                paper_mean_time_s: 57.69,
            },
            trials: list,
            operator: self.model,
            course: self.course,
        })
    }

    /// The object (or drop point) of `leg` in the arm's base frame, with the dog at `pose`.
    fn in_arm_frame(&self, leg: usize, dog: [f64; 3]) -> [f64; 3] {
        let [tx, ty] = self.course.targets[leg];
        let (dx, dy) = (tx - dog[0], ty - dog[1]);
        let (s, c) = dog[2].sin_cos();
        [c * dx + s * dy, -s * dx + c * dy, self.course.height_m]
    }

    fn in_reach(&self, p: [f64; 3]) -> bool {
        let b = self.map.config().robot_box;
        (0..3).all(|k| p[k] >= b.min[k] + 0.01 && p[k] <= b.max[k] - 0.01)
    }

    /// The palm position (lifting frame) whose mapped target is `p` (Eqs. 9-11 inverted).
    fn palm_for(&self, p: [f64; 3]) -> [f64; 3] {
        let (scale, offset) = self.map.affine();
        std::array::from_fn(|k| (p[k] - offset[k]) / scale[k])
    }

    fn gripper(&self, arm_joints: &[f64; 6]) -> [f64; 3] {
        self.map
            .robot()
            .fk(arm_joints)
            .map(|p| [p.position.x, p.position.y, p.position.z])
            .unwrap_or([f64::NAN; 3])
    }

    /// One trial.
    pub fn trial(&self, trial: u32, seed: u64) -> Result<Trial, MissionError> {
        let m = &self.model;
        let mut run = Run {
            m,
            rng: Rng::new(seed),
            repeats: 0,
            recognition: Vec::new(),
            false_events: 0,
            classified: 0,
        };
        let mut hand = OperatorHand::new(&self.net, mix(seed, 0x4a4e), m.give_up_s)?;
        let mut sm = StateMachine::new(StateConfig::default().validate()?);
        let mut dog = Go1Robot::new(self.go1, Go1Faults::default());
        let mut arm = Arm::new(self.map.clone());
        let mut palm = self.palm_for(self.map.config().robot_box.centre());
        let mut phase = Phase::Walk {
            leg: 0,
            stopping: false,
        };
        let mut intent: Option<Intent> = None;
        let mut seen_err = [0.0; 3];
        let mut next_redraw = 0.0;
        let mut last_v = [0.0; 3];
        let mut walks = 0;
        let mut grasp_error_m = None;
        let mut t = 0.0;
        let done = |success: bool, t: f64, failure: Option<&str>, g, walks, run: &Run| {
            let n = run.recognition.len();
            Ok(Trial {
                trial,
                success,
                time_s: t,
                failure: failure.map(str::to_string),
                grasp_error_m: g,
                walks,
                repeats: run.repeats,
                recognised: n as u32,
                mean_recognition_s: (n > 0).then(|| run.recognition.iter().sum::<f64>() / n as f64),
                false_events: run.false_events,
                classified_frames: run.classified,
            })
        };
        loop {
            if t > m.timeout_s {
                return done(false, t, Some("timeout"), grasp_error_m, walks, &run);
            }
            let now = Time::ZERO.saturating_add(Duration::from_secs_f64(t));
            // The hand: start the meant gesture when its time comes, then the recogniser.
            if let Some(i) = intent
                && !hand.busy()
                && t >= i.at_s
            {
                let flexion = if i.gesture == Gesture::Palm && matches!(phase, Phase::Walk { .. }) {
                    WALK_TILT_DEG
                } else {
                    0.0
                };
                hand.perform(i.gesture, t, flexion, i.retry)?;
            }
            let hf = hand.frame(t);
            if hf.classified {
                run.classified += 1;
            }
            if let Some((_, dt)) = hf.recognised {
                run.recognition.push(dt);
                intent = None;
            } else if let Some(g) = hf.missed {
                run.repeats += 1;
                intent = Some(Intent {
                    gesture: g,
                    at_s: t + run.reaction(),
                    retry: true,
                });
            }
            if hf.event.is_some() && hf.recognised.is_none() {
                run.false_events += 1;
            }
            let out = sm.process(
                StateInput {
                    event: hf.event,
                    hand: true,
                },
                t,
            );
            let perform = |g: Gesture, run: &mut Run| {
                Some(Intent {
                    gesture: g,
                    at_s: t + run.reaction(),
                    retry: false,
                })
            };
            let pose = dog.pose();
            let dog_xy = [pose.x, pose.y, pose.yaw];
            // The operator.
            let mut palm_v = [0.0; 3];
            match phase {
                Phase::Walk { leg, stopping } => {
                    let [tx, ty] = self.course.targets[leg];
                    let goal = [tx - self.course.standoff_m, ty];
                    let seen = [
                        pose.x + m.position_error_m * run.rng.normal_f64(),
                        pose.y + m.position_error_m * run.rng.normal_f64(),
                    ];
                    let (dx, dy) = (goal[0] - seen[0], goal[1] - seen[1]);
                    let d = dx.hypot(dy);
                    if !out.mode.is_dog() && intent.is_none() {
                        // Another event switched to the arm: back to the dog first.
                        intent = perform(Gesture::Switch, &mut run);
                    } else if out.mode == Mode::DogStop && !stopping && intent.is_none() {
                        walks += 1;
                        intent = perform(Gesture::Palm, &mut run);
                    }
                    if d > 1e-6 {
                        let (s, c) = pose.yaw.sin_cos();
                        let (wx, wy) = (dx / d * m.walk_speed_mps, dy / d * m.walk_speed_mps);
                        palm_v = [c * wx + s * wy, -s * wx + c * wy, 0.0];
                    }
                    let lead = m.walk_speed_mps * (m.reaction_mean_s + m.expected_recognition_s);
                    if out.mode == Mode::DogMove && !stopping && intent.is_none() && d <= lead {
                        intent = perform(Gesture::Fist, &mut run);
                        phase = Phase::Walk {
                            leg,
                            stopping: true,
                        };
                    }
                    if stopping && out.mode == Mode::DogMove && intent.is_none() {
                        // The fist fired but the dog walks on (another event undid it): again.
                        intent = perform(Gesture::Fist, &mut run);
                    }
                    if stopping && out.mode == Mode::DogStop && intent.is_none() {
                        phase = Phase::Settle { leg };
                    }
                }
                Phase::Settle { leg } => {
                    if pose.forward.hypot(pose.side) < 0.01 {
                        phase = if self.in_reach(self.in_arm_frame(leg, dog_xy)) {
                            Phase::ToArm { leg }
                        } else {
                            Phase::Walk {
                                leg,
                                stopping: false,
                            }
                        };
                    }
                }
                Phase::ToArm { leg } => {
                    if intent.is_none() {
                        match out.mode {
                            Mode::DogStop | Mode::DogMove => {
                                intent = perform(Gesture::Switch, &mut run)
                            }
                            Mode::ArmHold => intent = perform(Gesture::Palm, &mut run),
                            Mode::ArmTrack => {
                                phase = Phase::Reach {
                                    leg,
                                    settled_for: 0.0,
                                }
                            }
                        }
                    }
                }
                Phase::Reach { leg, settled_for } => {
                    let object = self.in_arm_frame(leg, dog_xy);
                    let ee = self.gripper(&arm.process(None).joints);
                    if t >= next_redraw {
                        let occluded = dist(ee, object) < m.occlusion_radius_m;
                        let sigma = if occluded {
                            m.occluded_sigma_m
                        } else {
                            m.seen_sigma_m
                        };
                        seen_err = run.gauss3(sigma);
                        next_redraw = t + m.redraw_s;
                    }
                    let seen: [f64; 3] = std::array::from_fn(|k| object[k] + seen_err[k]);
                    let want = self.palm_for(seen);
                    for k in 0..3 {
                        palm[k] += (want[k] - palm[k]) * (DT / m.track_tau_s).min(1.0);
                    }
                    let seen_gap = dist(ee, seen);
                    let settled_for = if seen_gap < m.settle_m {
                        settled_for + DT
                    } else {
                        0.0
                    };
                    phase = if out.mode != Mode::ArmTrack {
                        // Another event left the tracking state: back to it.
                        Phase::ToArm { leg }
                    } else if settled_for >= m.settle_s {
                        intent = perform(Gesture::Pinch, &mut run);
                        Phase::Pinch { leg }
                    } else {
                        Phase::Reach { leg, settled_for }
                    };
                }
                Phase::Pinch { leg } => {
                    if out.gripper_changed {
                        let object = self.in_arm_frame(leg, dog_xy);
                        let ee = self.gripper(&arm.process(None).joints);
                        let e = dist(ee, object);
                        if leg == 0 {
                            grasp_error_m = Some(e);
                            if e.is_nan() || e >= m.grasp_m || !out.gripper_closed {
                                return done(
                                    false,
                                    t,
                                    Some("grasp missed"),
                                    grasp_error_m,
                                    walks,
                                    &run,
                                );
                            }
                            phase = Phase::ToDog;
                        } else {
                            return done(true, t, None, grasp_error_m, walks, &run);
                        }
                    }
                }
                Phase::ToDog => {
                    if intent.is_none() {
                        if out.mode.is_dog() {
                            phase = Phase::Walk {
                                leg: 1,
                                stopping: false,
                            };
                        } else {
                            intent = perform(Gesture::Switch, &mut run);
                        }
                    }
                }
            }
            // The robots.
            let v = match out.dog {
                DogOut::Stream => palm_v,
                DogOut::KeepLast => last_v,
                DogOut::Zero => [0.0; 3],
            };
            last_v = v;
            let cmd = if v == [0.0; 3] {
                HighCmd::idle()
            } else {
                HighCmd::new(HighCmdSpec::walk(v[0] as f32, v[1] as f32, 0.0))
                    .unwrap_or_else(|_| HighCmd::idle())
            };
            dog.receive(now, &cmd.encode());
            dog.step(now);
            match out.arm {
                ArmOut::Track => {
                    arm.process(Some(palm));
                }
                ArmOut::Hold => {
                    arm.process(None);
                }
            }
            t += DT;
        }
    }
}

/// The wrist's flexion of the steering palm while walking, degrees (the 30 deg tilt).
const WALK_TILT_DEG: f64 = 30.0;
