//! The whole chain of the arm-and-hand paper on one simulated clock (Sec. II-IV and Fig. 1:
//! the operator's hand in front of the RGB-D camera, the camera PC, UDP to the robot's remote
//! PC, the FRI loop to the KUKA LWR 4+, the DLR/HIT Hand II; `docs/teleop/lwr.md` section 10).
//!
//! [`Pipeline`] owns every unit by value: the scene (the synthetic operator performing a
//! scenario, and its renderer), the camera side ([`CameraSide`]), the command logic
//! ([`CommandLogic`]), the `T2CMD` sender on loopback UDP behind the core's fault injector,
//! and the robot PC ([`RobotPc`]: mapping, IK, the FRI-like loop, the simulated LWR and hand).
//! [`Pipeline::tick`] is one FRI cycle (5 ms by default) at simulated time `t`, in this order:
//!
//! 1. the camera PC, when a frame is due (frame `k` at `k / 30` s, taken by the first cycle at
//!    or after it): the frame is rendered (or, with [`MarkerSource::Truth`], the reference
//!    markers are read), the camera side turns it into markers and flexion bits, the command
//!    logic into a command, and the sender puts one datagram into the fault injector;
//! 2. the injector passes on whatever is due at `t` (delayed and reordered datagrams later);
//! 3. the robot PC runs one cycle: the datagrams that came, the mapping and IK on a fresh
//!    command, one FRI exchange with the simulated LWR, the hand for one cycle.
//!
//! The run ends one second after the last frame (the arm settles). [`Pipeline::run`] collects
//! the per-cycle outputs and scores them ([`RunReport`]): the marker error against the 60 Hz
//! reference (as `eval`), the grasp and quadrant the command logic confirmed, the end
//! effector against the mapped wrist during the scripted reach (Fig. 5/6, after the best
//! constant lag), the hand's joint torques at the end of the hold (Table 1) and the camera
//! PC's per-frame wall time.
//!
//! [`MarkerSource::Truth`] is a diagnostic: all eleven reference markers (the motion capture
//! sees around the hand, so a nail turned away is still measured) instead of the image, through the same features and command logic, to tell the camera
//! side's errors from the rest of the chain's.

use std::time::Instant;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::fault::{FaultConfig, FaultConfigError, FaultSpec, FaultyLink};
use inhand_teleop::transport::udp::{Datagram, DatagramLimit, UdpError, UdpSender};
use serde::Serialize;

use crate::camera::{
    CameraConfig, CameraError, CameraFrameOut, CameraSide, CameraStatus, Frame, MARKERS,
    MarkerEstimate, WRIST,
};
use crate::code::{CameraCommand, GraspType, Phase, Quadrant};
use crate::command::{CommandConfig, CommandError, CommandLogic, CommandStats};
use crate::eval::{Evaluation, MarkerStats, Scored, evaluate, quantile};
use crate::features::{CalibrationRefused, FeatureError, FlexFeatures};
use crate::fri::{FriRobotStats, FriState};
use crate::hand::HAND_JOINTS;
use crate::recording::Reference;
use crate::robot_pc::{
    RobotPc, RobotPcConfig, RobotPcError, RobotPcOutput, RobotPcStats, TrackingError,
    tracking_error,
};
use crate::scene::{FPS, GT_HZ, Scene, SceneConfig, SceneError, TaskPhase};
use crate::t2cmd::{T2CMD_LEN, T2Error, T2Sender, T2Stats};
use crate::track::MarkerState;

/// Errors of building or running the chain, by layer.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error(transparent)]
    Features(#[from] FeatureError),
    #[error(transparent)]
    Command(#[from] CommandError),
    #[error(transparent)]
    RobotPc(#[from] RobotPcError),
    #[error(transparent)]
    T2(#[from] T2Error),
    #[error("T2CMD link: {0}")]
    Udp(#[from] UdpError),
    #[error("faults.t2: {0}")]
    T2Faults(#[from] FaultConfigError),
    #[error("pipeline setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("frame {frame} at t = {t_s} s lies outside the reference")]
    NoReference { frame: u32, t_s: f64 },
}

/// Where the command logic's markers come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerSource {
    /// The rendered RGB-D frame through detection, tracking and lifting (the pipeline).
    #[default]
    Camera,
    /// The 60 Hz reference at the frame's time, all eleven markers (a
    /// diagnostic: no image is rendered and no marker error is scored).
    Truth,
    /// The scene's true flexion code and the reference wrist straight into the command logic
    /// (a diagnostic of the command logic and the robot side alone).
    TrueCode,
}

/// Faults the end-to-end loop injects (besides the FRI answers' faults in
/// [`RobotPcConfig::fri_faults`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InjectedFaults {
    /// Frames `[from, to)` in which the hand is out of view: the camera sees a grey image
    /// without depth (the truth source: no marker).
    pub out_of_view: Option<(u32, u32)>,
    /// The first N frames are bad calibration frames: the index fingertip 60 mm beyond its
    /// place, so its length is out of the calibration's range (the truth source only).
    pub bad_calibration_frames: u32,
    /// Loss, duplication, reordering, delay and corruption of the T2CMD datagrams.
    pub t2: FaultSpec,
}

/// How far the bad calibration frames push the index fingertip (m).
pub const BAD_CALIBRATION_OFFSET_M: f64 = 0.06;

/// How long the run goes on after the last frame (s), for the arm to settle.
pub const TAIL_S: f64 = 1.0;

/// Everything the chain is made of.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    pub scene: SceneConfig,
    pub camera: CameraConfig,
    pub command: CommandConfig,
    pub robot: RobotPcConfig,
    pub markers: MarkerSource,
    /// Only the first N frames of the task (default: all of it).
    pub frames: Option<u32>,
    pub faults: InjectedFaults,
}

impl PipelineConfig {
    /// The modules' defaults for `scene`.
    pub fn new(scene: SceneConfig) -> Self {
        PipelineConfig {
            scene,
            camera: CameraConfig::default(),
            command: CommandConfig::default(),
            robot: RobotPcConfig::default(),
            markers: MarkerSource::Camera,
            frames: None,
            faults: InjectedFaults::default(),
        }
    }
}

/// The camera PC's part of one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameOut {
    pub index: u32,
    pub t_s: f64,
    /// The camera side's output (with the truth source: the reference markers as estimates).
    pub camera: CameraFrameOut,
    pub command: CameraCommand,
    /// Which markers truly show in the frame (the renderer's; the truth source: all of them
    /// while the hand is in view).
    pub visible: [bool; MARKERS],
    /// Wall time of the camera side, the command logic and the send (s; not the rendering).
    pub wall_s: f64,
}

/// One FRI cycle of the chain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PipelineTick {
    /// The frame the camera PC processed in this cycle.
    pub frame: Option<FrameOut>,
    pub robot: RobotPcOutput,
}

/// The truth source's stand-in for the camera side: the reference markers into the same
/// features.
#[derive(Debug, Clone)]
struct TruthSide {
    features: FlexFeatures,
}

/// The chain, every unit owned by value.
pub struct Pipeline {
    scene: Scene,
    reference: Reference,
    markers: MarkerSource,
    camera: CameraSide,
    truth: TruthSide,
    logic: CommandLogic,
    sender: T2Sender<FaultyLink<UdpSender>>,
    robot: RobotPc,
    faults: InjectedFaults,
    frames: u32,
    next_frame: u32,
    cycle_ns: u64,
    end_ns: u64,
    t_ns: u64,
    delivered: u64,
}

impl Pipeline {
    pub fn new(config: PipelineConfig) -> Result<Self, PipelineError> {
        let scene = Scene::new(config.scene)?;
        let frames = match config.frames {
            None => scene.frames(),
            Some(n) if (1..=scene.frames()).contains(&n) => n,
            Some(n) => {
                return Err(PipelineError::Setting {
                    field: "frames",
                    value: n.to_string(),
                    reason: "must be within 1 and the task's frames",
                });
            }
        };
        if config.faults.bad_calibration_frames > 0 && config.markers == MarkerSource::Camera {
            return Err(PipelineError::Setting {
                field: "faults.bad_calibration_frames",
                value: config.faults.bad_calibration_frames.to_string(),
                reason: "is injected into the truth source's markers only",
            });
        }
        if let Some((a, b)) = config.faults.out_of_view
            && a >= b
        {
            return Err(PipelineError::Setting {
                field: "faults.out_of_view",
                value: format!("{a}..{b}"),
                reason: "must be a non-empty frame range",
            });
        }
        let cycle_ns = (config.robot.fri.cycle_ms * 1e6).round();
        if !(cycle_ns.is_finite() && cycle_ns >= 1e5) {
            return Err(PipelineError::Setting {
                field: "robot.fri.cycle_ms",
                value: config.robot.fri.cycle_ms.to_string(),
                reason: "must be at least 0.1 ms",
            });
        }
        let cycle_ns = cycle_ns as u64;
        let last_frame_ns = frame_ns(frames - 1);
        let end_ns = last_frame_ns + (TAIL_S * 1e9) as u64;
        let samples = ((end_ns as f64 * 1e-9) * GT_HZ).ceil() as u32 + 2;
        let reference = Reference::new((0..samples).map(|i| scene.reference(i)).collect());
        let camera = CameraSide::new(config.camera.clone(), *scene.intrinsics())?;
        let truth = TruthSide {
            features: FlexFeatures::new(config.camera.flex.validate()?),
        };
        let logic = CommandLogic::new(config.command.validate()?);
        let robot = RobotPc::new(config.robot, Time::ZERO)?;
        let sender = T2Sender::new(FaultyLink::new(
            FaultConfig::new(config.faults.t2)?,
            UdpSender::new(robot.t2_addr(), DatagramLimit::new(T2CMD_LEN)?)?,
        ));
        Ok(Pipeline {
            scene,
            reference,
            markers: config.markers,
            camera,
            truth,
            logic,
            sender,
            robot,
            faults: config.faults,
            frames,
            next_frame: 0,
            cycle_ns,
            end_ns,
            t_ns: 0,
            delivered: 0,
        })
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn robot(&self) -> &RobotPc {
        &self.robot
    }

    /// The robot PC, for a unit beside the chain that commands the hand (the in-hand grasp
    /// trigger: [`RobotPc::close_hand`]).
    pub fn robot_mut(&mut self) -> &mut RobotPc {
        &mut self.robot
    }

    pub fn logic(&self) -> &CommandLogic {
        &self.logic
    }

    /// Frames the run processes.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// The simulated time of the next cycle.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.t_ns)
    }

    /// Whether the run is over (the last frame sent and the tail run).
    pub fn done(&self) -> bool {
        self.t_ns > self.end_ns
    }

    fn out_of_view(&self, k: u32) -> bool {
        self.faults
            .out_of_view
            .is_some_and(|(a, b)| (a..b).contains(&k))
    }

    /// The truth source's markers at frame `k`: the reference at the frame's time.
    fn truth_frame(&mut self, k: u32, t_s: f64) -> Result<CameraFrameOut, PipelineError> {
        let reference = self
            .reference
            .at(t_s)
            .ok_or(PipelineError::NoReference { frame: k, t_s })?;
        let seen = !self.out_of_view(k);
        let mut points: [Option<[f64; 3]>; MARKERS] =
            std::array::from_fn(|m| seen.then_some(reference[m]));
        if k < self.faults.bad_calibration_frames
            && let (Some(mcp), Some(tip)) = (points[2], points[7])
        {
            let d: [f64; 3] = std::array::from_fn(|i| tip[i] - mcp[i]);
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
            points[7] = Some(std::array::from_fn(|i| {
                tip[i] + d[i] / n * BAD_CALIBRATION_OFFSET_M
            }));
        }
        let f = &mut self.truth.features;
        let refused: Option<CalibrationRefused> = if f.calibration().is_none() {
            f.calibrate(&points).err()
        } else {
            None
        };
        let flex = match self.markers {
            MarkerSource::TrueCode => seen.then(|| self.scene.truth(t_s).flex),
            _ => f.update(&points),
        };
        let intr = *self.scene.intrinsics();
        let markers = std::array::from_fn(|m| MarkerEstimate {
            state: if points[m].is_some() {
                MarkerState::Tracked
            } else {
                MarkerState::Lost
            },
            pixel: intr.project(reference[m]),
            position_m: points[m],
        });
        Ok(CameraFrameOut {
            index: k,
            t_s,
            status: if f.calibration().is_some() {
                CameraStatus::Calibrated
            } else {
                CameraStatus::Labelled
            },
            markers,
            flex,
            wrist_m: points[WRIST].map(|p| p.map(|c| c as f32)),
            blobs: points.iter().flatten().count(),
            refused,
        })
    }

    /// The camera PC's frame `k`: markers, command, one datagram.
    fn camera_pc(&mut self, k: u32, now: Time) -> Result<FrameOut, PipelineError> {
        let t_s = Scene::frame_time(k);
        let (camera, visible, start) = match self.markers {
            MarkerSource::Camera => {
                let (frame, visible) = if self.out_of_view(k) {
                    (blank_frame(&self.scene, k, t_s), [false; MARKERS])
                } else {
                    self.scene.frame(k)
                };
                let start = Instant::now();
                (self.camera.process(&frame)?, visible, start)
            }
            MarkerSource::Truth | MarkerSource::TrueCode => {
                let start = Instant::now();
                let out = self.truth_frame(k, t_s)?;
                let visible = out.markers.map(|m| m.position_m.is_some());
                (out, visible, start)
            }
        };
        let command = self.logic.tick(camera.flex, camera.wrist_m);
        self.sender.send(now, command)?;
        Ok(FrameOut {
            index: k,
            t_s,
            camera,
            command,
            visible,
            wall_s: start.elapsed().as_secs_f64(),
        })
    }

    /// One FRI cycle of the chain (module doc: camera PC, link, robot PC).
    pub fn tick(&mut self) -> Result<PipelineTick, PipelineError> {
        self.tick_with(&mut |_, _| ())
    }

    /// [`Pipeline::tick`], handing every datagram that crossed a loopback socket this cycle
    /// (T2CMD camera PC to robot PC, the FRI measurements and commands) to `tap` with the
    /// cycle's time (for a packet capture).
    pub fn tick_with(
        &mut self,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<PipelineTick, PipelineError> {
        let now = self.now();
        let frame = if self.next_frame < self.frames && self.t_ns >= frame_ns(self.next_frame) {
            let k = self.next_frame;
            self.next_frame += 1;
            Some(self.camera_pc(k, now)?)
        } else {
            None
        };
        self.sender.out_mut().pump(now)?;
        let sent = self.sender.out().sink().stats().sent;
        let expect = (sent - self.delivered) as usize;
        self.delivered = sent;
        let robot = self.robot.tick_with(now, expect, tap)?;
        self.t_ns += self.cycle_ns;
        Ok(PipelineTick { frame, robot })
    }

    /// Runs to the end and scores the run.
    pub fn run(self) -> Result<RunReport, PipelineError> {
        self.run_with(&mut |_, _| ())
    }

    /// [`Pipeline::run`], handing every datagram of the run to `tap` (see
    /// [`Pipeline::tick_with`]).
    pub fn run_with(
        mut self,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<RunReport, PipelineError> {
        let mut ticks = Vec::new();
        while !self.done() {
            ticks.push(self.tick_with(tap)?);
        }
        self.report(ticks)
    }

    fn report(&self, ticks: Vec<PipelineTick>) -> Result<RunReport, PipelineError> {
        let frames: Vec<&FrameOut> = ticks.iter().filter_map(|t| t.frame.as_ref()).collect();
        // The marker error against the reference (camera source only).
        let evaluation = match self.markers {
            MarkerSource::Truth | MarkerSource::TrueCode => None,
            MarkerSource::Camera => {
                let mut scored = Vec::with_capacity(frames.len());
                for f in &frames {
                    let truth_m = self.reference.at(f.t_s).ok_or(PipelineError::NoReference {
                        frame: f.index,
                        t_s: f.t_s,
                    })?;
                    scored.push(Scored {
                        out: f.camera.clone(),
                        truth_m,
                        visible: f.visible,
                    });
                }
                Some(evaluate(&scored, self.scene.intrinsics()))
            }
        };
        let commands: Vec<CameraCommand> = frames.iter().map(|f| f.command).collect();
        let selection = Selection::of(&commands);
        // Fig. 5/6: the flange against the mapped wrist while the operator's wrist moves.
        let script = self.scene.script();
        let reach: Vec<&RobotPcOutput> = ticks
            .iter()
            .map(|t| &t.robot)
            .filter(|o| {
                script.phase(o.t_s) == TaskPhase::Reach
                    && o.phase == Some(Phase::Reach)
                    && o.target_m.is_some()
            })
            .collect();
        let reference: Vec<[f64; 3]> = reach.iter().filter_map(|o| o.target_m).collect();
        let actual: Vec<[f64; 3]> = reach.iter().map(|o| o.flange_m).collect();
        let cycle_s = self.cycle_ns as f64 * 1e-9;
        let tracking = tracking_error(&reference, &actual, cycle_s, MAX_LAG_S);
        let held = ticks
            .iter()
            .rfind(|t| t.robot.phase == Some(Phase::Hold))
            .map(|t| HandAtHold::of(&t.robot));
        let mut wall: Vec<f64> = frames.iter().map(|f| f.wall_s * 1e3).collect();
        wall.sort_by(f64::total_cmp);
        let camera_pc_ms = FrameTiming {
            p50: quantile(&wall, 0.5),
            p99: quantile(&wall, 0.99),
            max: wall.last().copied().unwrap_or(0.0),
        };
        let calibrated_at = frames
            .iter()
            .find(|f| f.camera.flex.is_some())
            .map(|f| f.index);
        let refused_calibrations = frames.iter().filter(|f| f.camera.refused.is_some()).count();
        let hand_lost_frames = frames
            .iter()
            .filter(|f| f.camera.status == CameraStatus::HandLost)
            .count();
        let fri_states = ticks
            .iter()
            .filter(|t| t.robot.fri_state != Some(FriState::Command))
            .count();
        Ok(RunReport {
            scenario: self.scene.config().scenario.name(),
            markers_source: self.markers,
            frames: frames.len() as u32,
            markers: evaluation.as_ref().map(|e| e.markers.clone()),
            evaluation,
            expected_grasp: self.scene.config().scenario.grasp(),
            selection,
            tracking,
            hand: held,
            camera_pc_ms,
            calibrated_at,
            refused_calibrations,
            hand_lost_frames,
            cycles_not_commanding: fri_states,
            command: self.logic.stats(),
            robot: self.robot.stats(),
            fri: self.robot.fri_stats(),
            t2: self.robot.t2_stats(),
            ticks,
        })
    }
}

/// The largest constant lag removed before the Fig. 5/6 RMS (the target's bound, s).
pub const MAX_LAG_S: f64 = 0.1;

fn frame_ns(k: u32) -> u64 {
    (f64::from(k) / FPS * 1e9).round() as u64
}

/// What the camera sees with the hand out of view: a grey image, no depth.
fn blank_frame(scene: &Scene, k: u32, t_s: f64) -> Frame {
    let i = scene.intrinsics();
    let n = i.width as usize * i.height as usize;
    Frame {
        index: k,
        t_s,
        width: i.width,
        height: i.height,
        rgb: vec![128; n * 3],
        depth_mm: vec![0; n],
    }
}

/// The quadrant and grasp the command logic confirmed over a run, from the commands sent.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Selection {
    /// The quadrants in the order they were confirmed (a new entry when the quadrant sent
    /// changes to another value).
    pub quadrants: Vec<Quadrant>,
    /// The grasps in the order they were confirmed (each entry into GRASP).
    pub grasps: Vec<GraspType>,
    /// Changes of the confirmed quadrant to another one: all false in the scripted task,
    /// which shows one quadrant code.
    pub quadrant_switches: usize,
    /// Changes of the quadrant sent while the phase is past IDLE (REACH to RELEASE).
    pub switches_in_grasp: usize,
}

impl Selection {
    pub fn of(commands: &[CameraCommand]) -> Selection {
        let mut s = Selection::default();
        let mut prev: Option<&CameraCommand> = None;
        for c in commands {
            if let Some(q) = c.quadrant
                && s.quadrants.last() != Some(&q)
            {
                if !s.quadrants.is_empty() {
                    s.quadrant_switches += 1;
                }
                s.quadrants.push(q);
            }
            if let Some(p) = prev {
                let past_idle = !matches!(c.phase, Phase::Calib | Phase::Idle);
                if past_idle && p.quadrant.is_some() && c.quadrant != p.quadrant {
                    s.switches_in_grasp += 1;
                }
                if c.phase == Phase::Grasp
                    && p.phase != Phase::Grasp
                    && let Some(g) = c.grasp
                {
                    s.grasps.push(g);
                }
            }
            prev = Some(c);
        }
        s
    }

    /// The grasp of the run: the first one confirmed.
    pub fn grasp(&self) -> Option<GraspType> {
        self.grasps.first().copied()
    }
}

/// The hand's joints and torques at the end of the hold, per finger thumb..little (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandAtHold {
    pub t_s: f64,
    /// Flexion/extension of the MCP (mNm).
    pub fe_mcp_mnm: [f64; 5],
    /// Flexion/extension of the PIP (mNm; the distal joint is coupled 1:1).
    pub fe_pip_mnm: [f64; 5],
    /// Abduction/adduction of the MCP (mNm).
    pub aa_mcp_mnm: [f64; 5],
    pub contacts: [bool; 5],
}

impl HandAtHold {
    fn of(o: &RobotPcOutput) -> HandAtHold {
        let t = &o.hand.torques;
        debug_assert_eq!(t.len(), HAND_JOINTS);
        HandAtHold {
            t_s: o.t_s,
            aa_mcp_mnm: std::array::from_fn(|f| t[3 * f] * 1e3),
            fe_mcp_mnm: std::array::from_fn(|f| t[3 * f + 1] * 1e3),
            fe_pip_mnm: std::array::from_fn(|f| t[3 * f + 2] * 1e3),
            contacts: o.hand.contacts,
        }
    }
}

/// Percentiles of a per-frame wall time (ms).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FrameTiming {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// A scored run.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub scenario: &'static str,
    pub markers_source: MarkerSource,
    pub frames: u32,
    /// The marker error (camera source only).
    pub markers: Option<MarkerStats>,
    #[serde(skip)]
    pub evaluation: Option<Evaluation>,
    pub expected_grasp: GraspType,
    pub selection: Selection,
    /// Fig. 5/6 during the scripted reach.
    pub tracking: Option<TrackingError>,
    pub hand: Option<HandAtHold>,
    /// The camera side, the command logic and the send per frame (wall time, ms).
    pub camera_pc_ms: FrameTiming,
    /// The first frame with flexion bits.
    pub calibrated_at: Option<u32>,
    pub refused_calibrations: usize,
    pub hand_lost_frames: usize,
    /// FRI cycles in which the robot was not in COMMAND (arming, drops).
    pub cycles_not_commanding: usize,
    pub command: CommandStats,
    pub robot: RobotPcStats,
    pub fri: FriRobotStats,
    pub t2: T2Stats,
    #[serde(skip)]
    pub ticks: Vec<PipelineTick>,
}

impl RunReport {
    /// The scenario's grasp was the one (and only one) confirmed.
    pub fn grasp_right(&self) -> bool {
        self.selection.grasps == [self.expected_grasp]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::JointLimits;
    use crate::scene::Scenario;
    use inhand_teleop::operator::Profile;

    fn config(scenario: Scenario, seed: u64, markers: MarkerSource) -> PipelineConfig {
        let mut c = PipelineConfig::new(SceneConfig {
            scenario,
            clutter: 5,
            seed,
            profile: Profile::builtin("adult_m").unwrap(),
        });
        c.markers = markers;
        c
    }

    fn run(c: PipelineConfig) -> RunReport {
        Pipeline::new(c).unwrap().run().unwrap()
    }

    /// The targets every nominal run must meet, whatever the source of the code.
    fn assert_nominal(r: &RunReport) {
        assert!(r.grasp_right(), "{:?}", r.selection);
        assert_eq!(r.selection.quadrants, [Quadrant::new(1).unwrap()]);
        assert_eq!(r.selection.quadrant_switches, 0);
        assert_eq!(r.selection.switches_in_grasp, 0);
        assert_eq!(r.command.quadrant_switches, 0);
        let t = r.tracking.unwrap();
        assert!(t.rms_m <= 0.005 && t.lag_s <= MAX_LAG_S, "{t:?}");
        assert!(t.samples > 500, "{t:?}");
        let soft = JointLimits::lwr_soft();
        assert!(r.ticks.iter().all(|t| soft.contains(&t.robot.joints)));
        assert_eq!(r.fri.velocity_faults, 0);
        // The hand closed on the cylinder and opened again on the release.
        let h = r.hand.unwrap();
        assert!(h.contacts.iter().filter(|c| **c).count() >= 2, "{h:?}");
        let last = &r.ticks.last().unwrap().robot;
        assert!(last.hand.joints.iter().all(|q| q.abs() < 0.05));
        assert_eq!(last.phase, Some(Phase::Idle));
    }

    #[test]
    fn the_true_code_selects_the_right_grasp_on_seeds_1_to_3_of_every_scenario() {
        for scenario in Scenario::ALL {
            for seed in 1..=3 {
                let r = run(config(scenario, seed, MarkerSource::TrueCode));
                assert_nominal(&r);
                if scenario == Scenario::Power {
                    // Table 1's qualitative claim: thumb and index MCP flexion largest.
                    let h = r.hand.unwrap();
                    let m = h.fe_mcp_mnm;
                    assert!(m[0].min(m[1]) > m[2].max(m[3]).max(m[4]), "{h:?}");
                    assert!(h.contacts.iter().all(|c| *c));
                }
            }
        }
    }

    #[test]
    fn transitional_codes_of_a_closing_hand_never_switch_the_quadrant() {
        // Each finger late by its own onset: the closing hand passes through quadrant codes
        // (one finger) and smaller grasp codes, which the phase gating and the dwell refuse.
        for seed in 4..=6 {
            let r = run(config(Scenario::Power, seed, MarkerSource::TrueCode));
            let codes: Vec<String> = r
                .ticks
                .iter()
                .filter_map(|t| t.frame.as_ref())
                .filter(|f| f.command.phase == Phase::Reach)
                .filter_map(|f| f.camera.flex.map(|b| b.code()))
                .collect();
            assert!(
                codes.iter().any(|c| c != "00000" && c != "11111"),
                "no transitional code on seed {seed}"
            );
            assert_nominal(&r);
        }
    }

    #[test]
    fn the_hand_leaving_the_view_holds_the_robot_then_it_is_reacquired() {
        // Out of view for 2 s in the middle of the reach (frames 330-390, the wrist moving).
        let mut c = config(Scenario::Power, 1, MarkerSource::TrueCode);
        c.faults.out_of_view = Some((330, 390));
        let r = run(c);
        let frames: Vec<&FrameOut> = r.ticks.iter().filter_map(|t| t.frame.as_ref()).collect();
        assert!(frames[320].command.phase == Phase::Reach);
        // The command logic drops to IDLE after 0.5 s without a hand (spec: phase -> IDLE).
        assert_eq!(frames[389].command.phase, Phase::Idle);
        assert_eq!(frames[389].command.wrist_m, None);
        // The robot holds: no new target comes; from 0.3 s into the outage to its end the arm
        // has settled on the last one (within 0.1 mrad).
        let held: Vec<&[f64; 7]> = r
            .ticks
            .iter()
            .filter(|t| (11.3..13.0).contains(&t.robot.t_s))
            .map(|t| &t.robot.joints)
            .collect();
        for q in &held {
            for (a, b) in q.iter().zip(held[0]) {
                assert!(
                    (a - b).abs() < 1e-4,
                    "the arm moved while the hand was away"
                );
            }
        }
        // Re-acquired: the markers and the code come back, and the command carries the wrist.
        assert!(frames[391].camera.flex.is_some() && frames[391].command.wrist_m.is_some());
        assert_eq!(r.command.hands_lost, 1);
        // No grasp without a new quadrant: the operator's script does not show one again.
        assert!(r.selection.grasps.is_empty(), "{:?}", r.selection);
    }

    #[test]
    fn the_camera_side_drops_and_relabels_a_hand_that_left_the_view() {
        // The image path: 40 frames of an empty view during the open-hand wait.
        let mut c = config(Scenario::Power, 2, MarkerSource::Camera);
        c.frames = Some(110);
        c.faults.out_of_view = Some((40, 80));
        let r = run(c);
        let frames: Vec<&FrameOut> = r.ticks.iter().filter_map(|t| t.frame.as_ref()).collect();
        assert_eq!(frames[30].camera.status, CameraStatus::Calibrated);
        assert!(frames[60..80].iter().all(|f| f.command.wrist_m.is_none()));
        assert!(r.hand_lost_frames > 0);
        assert!(
            frames[85..].iter().any(|f| f.camera.status == CameraStatus::Calibrated
                && f.command.wrist_m.is_some()),
            "not re-acquired"
        );
        assert_eq!(r.robot.refused, 0);
    }

    #[test]
    fn bad_calibration_frames_are_refused_then_the_next_good_one_taken() {
        let mut c = config(Scenario::Pinch, 1, MarkerSource::Truth);
        c.faults.bad_calibration_frames = 12;
        c.frames = Some(60);
        let r = run(c);
        assert_eq!(r.refused_calibrations, 12);
        assert_eq!(r.calibrated_at, Some(12));
        let frames: Vec<&FrameOut> = r.ticks.iter().filter_map(|t| t.frame.as_ref()).collect();
        assert!(frames[..12].iter().all(|f| f.command.phase == Phase::Calib));
        assert_eq!(frames[13].command.phase, Phase::Idle);
        // The camera source cannot take this fault (it is made in the markers).
        let mut c = config(Scenario::Pinch, 1, MarkerSource::Camera);
        c.faults.bad_calibration_frames = 1;
        assert!(matches!(
            Pipeline::new(c),
            Err(PipelineError::Setting {
                field: "faults.bad_calibration_frames",
                ..
            })
        ));
    }

    #[test]
    fn unreachable_targets_are_projected_and_the_limits_kept() {
        // A scale of 4: the 0.3 m reach asks for 1.2 m, beyond the arm's 0.79 m shell.
        let mut c = config(Scenario::Tripod, 1, MarkerSource::TrueCode);
        c.robot.mapping.scale = 4.0;
        let r = run(c);
        assert!(r.robot.saturated > 0, "{:?}", r.robot);
        assert!(r.grasp_right());
        let soft = JointLimits::lwr_soft();
        assert!(r.ticks.iter().all(|t| soft.contains(&t.robot.joints)));
        assert_eq!(r.fri.velocity_faults, 0);
    }

    #[test]
    fn a_lossy_reordering_delaying_camera_link_keeps_the_grasp_and_the_tracking() {
        let mut c = config(Scenario::Power, 2, MarkerSource::TrueCode);
        c.faults.t2 = FaultSpec {
            seed: 5,
            loss: 0.1,
            duplicate: 0.1,
            reorder: 0.1,
            reorder_hold_max_us: 50_000,
            delay: 0.1,
            delay_max_us: 30_000,
            corrupt: 0.0,
        };
        let r = run(c);
        assert!(r.t2.duplicate > 0 && r.t2.stale > 0, "{:?}", r.t2);
        assert!(r.t2.accepted < 900);
        assert_nominal(&r);
    }

    #[test]
    fn missed_fri_cycles_drop_to_monitor_and_the_robot_pc_rearms() {
        let mut c = config(Scenario::Pinch, 3, MarkerSource::TrueCode);
        c.robot.fri_faults = FaultSpec {
            seed: 11,
            loss: 0.01,
            ..FaultSpec::default()
        };
        let r = run(c);
        assert!(r.fri.misses > 20, "{:?}", r.fri);
        // Two misses within 100 ms drop the robot to MONITOR; the robot PC re-arms each time.
        assert!(r.fri.quality_drops > 0, "{:?}", r.fri);
        assert!(
            r.robot.rearms >= r.fri.quality_drops,
            "{:?} {:?}",
            r.robot,
            r.fri
        );
        assert!(r.cycles_not_commanding > 0);
        assert!(r.grasp_right());
        let t = r.tracking.unwrap();
        assert!(t.rms_m <= 0.005, "{t:?}");
    }
}
