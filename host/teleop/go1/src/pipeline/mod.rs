//! The whole PC side of the quadruped-with-arm paper ("Human-Robot Interaction Using Dynamic
//! Hand Gesture for Teleoperation of Quadruped Robots with a Robotic Arm", Sec. 3, Fig. 2) on
//! one simulated clock, docs/teleop/go1.md section 1.
//!
//! Each frame runs its units in this order: a landmark frame (the synthetic operator's, a
//! recording's or a live UDP stream's, [`Input`]) ->
//! the depth camera renders windows at the keypoints (or the frame's own `depth_m`) ->
//! [`Lifter`] -> gesture features ->
//! the online GRU [`Recognizer`] -> [`StateMachine`] -> [`Joystick`] (dog states) or [`Arm`]
//! (arm states) -> the `HighCmd` set on the [`HighCmdSender`], the same velocity set on the
//! LIMO's driver, and in the arm states the joints (and a pinch's gripper command) sent to the
//! myCobot's relay ([`robots`]). Then, in 2 ms sub-ticks until the next frame: the sender
//! (re)sends the latest `HighCmd` over UDP, the Go1 (simulated on 127.0.0.1, or a real
//! address) answers with `HighState`, and the [`ResponseDetector`] judges it; the relay and the
//! LIMO's driver write their serial frames; a Go1 that ignores commands gets a zero velocity and the state machine is sent
//! to `DOG_STOP`'s output (no velocity) until the operator's next palm. The wall-clock time of
//! the per-frame stages (keypoints in, command bytes out) is measured for the latency report.
//! With a real robot or a live input the simulated clock is held to the wall clock.

pub mod input;
pub mod robots;
#[cfg(test)]
mod tests;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use inhand_rng::Rng;
use inhand_teleop::clock::{Clock, SimClock, Time};
use inhand_teleop::kin::Robot;
use inhand_teleop::landmarks::synthetic::NoiseConfig;
use inhand_teleop::landmarks::{Frame, Handedness, SourceStats, SyntheticSource};
use inhand_teleop::operator::{HandTruth, Operator, Profile, Script};
use inhand_teleop::transport::udp::{Datagram, DatagramLimit, UdpReceiver, UdpSender};
use serde::Serialize;

use crate::arm::{Arm, ArmConfig};
use crate::depth::{DepthCamera, LiftConfig, Lifter};
use crate::gesture::dataset::{PlanStep, Shape, script_toml, with_wrist};
use crate::gesture::{FEATURES, Gesture, GruNet, Recognizer, RecognizerConfig, hand_features};
use crate::go1::detect::{DetectorConfig, DetectorParams, Go1Health, ResponseDetector};
use crate::go1::highcmd::{HighCmd, HighCmdSpec};
use crate::go1::listener::HighStateListener;
use crate::go1::sender::{HighCmdSender, SendPeriod};
use crate::go1::sim::{Go1Faults, Go1Params, Go1Sim, Go1SimConfig};
use crate::joystick::{Joystick, JoystickConfig};
use crate::state::{ArmOut, DogOut, Mode, StateConfig, StateInput, StateMachine};

pub use input::{Input, InputConfig};
pub use robots::{ArmLink, ArmReport, LimoLink, LimoReport, RobotError, SerialTarget};

/// Frame period of the perception loop (30 fps).
pub const FRAME_S: f64 = 1.0 / 30.0;
/// Sub-tick of the Go1 link (the SDK's 500 Hz).
pub const LINK_TICK: Duration = Duration::from_millis(2);

/// What can go wrong while building or running the pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("operator: {0}")]
    Operator(String),
    #[error("gesture weights: {0}")]
    Gesture(#[from] crate::gesture::GestureError),
    #[error("depth camera: {0}")]
    Depth(#[from] crate::depth::DepthError),
    #[error("joystick: {0}")]
    Joystick(#[from] crate::joystick::JoystickError),
    #[error("arm: {0}")]
    Arm(#[from] crate::arm::ArmError),
    #[error("go1 link: {0}")]
    Go1(#[from] crate::go1::Go1Error),
    #[error("udp: {0}")]
    Udp(String),
    #[error("state machine: {0}")]
    State(#[from] crate::state::StateError),
    #[error("seconds = {0} must be finite and in (0, 3600]")]
    Seconds(f64),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("landmark input: {0}")]
    Input(#[from] inhand_teleop::landmarks::LandmarkError),
}

/// Where the Go1's `HighCmd` goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Go1Target {
    /// A simulated Go1 started on 127.0.0.1.
    Simulated,
    /// A robot (or a separately started simulator) at this address; `HighState` is awaited on
    /// `state_port` of 0.0.0.0 (port 0: any; the real robot answers the SDK client's port).
    Address { robot: SocketAddr, state_port: u16 },
}

/// The pipeline's settings.
#[derive(Clone, Debug)]
pub struct PipelineConfig {
    pub input: InputConfig,
    pub seed: u64,
    /// Stop after this many seconds (default: the script's or the recording's end; 10 s for a
    /// live input).
    pub seconds: Option<f64>,
    pub go1: Go1Target,
    pub mycobot: SerialTarget,
    pub limo: SerialTarget,
}

impl PipelineConfig {
    /// The synthetic operator into the simulated robots.
    pub fn simulated(profile: Profile, script: Script, seed: u64) -> PipelineConfig {
        PipelineConfig {
            input: InputConfig::Operator { profile, script },
            seed,
            seconds: None,
            go1: Go1Target::Simulated,
            mycobot: SerialTarget::Simulated,
            limo: SerialTarget::Simulated,
        }
    }

    /// Whether a robot is real or the input live: the clock then follows the wall clock.
    pub fn paced(&self) -> bool {
        !matches!(self.go1, Go1Target::Simulated)
            || self.mycobot != SerialTarget::Simulated
            || self.limo != SerialTarget::Simulated
            || matches!(self.input, InputConfig::Udp { .. })
    }
}

/// One frame's record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrameRecord {
    pub t_s: f64,
    /// A landmark frame arrived for this step (a live input may have none).
    pub frame: bool,
    /// A right hand was in it.
    pub hand: bool,
    /// It was lifted to 3-D (depth at the palm).
    pub lifted: bool,
    pub event: Option<Gesture>,
    pub mode: Mode,
    /// The velocity set on the sender: forward, side (m/s), yaw (rad/s).
    pub cmd: [f64; 3],
    /// The arm's joint command (rad).
    pub joints: [f64; 6],
    pub gripper_closed: bool,
    pub go1_health: Go1Health,
    /// The dog is held at zero after the detector found the Go1 ignoring commands (until the
    /// next palm starts a walk).
    pub go1_stopped: bool,
    /// Wall clock of this frame's PC-side stages (keypoints in, HighCmd bytes out), seconds.
    pub compute_s: f64,
    /// Of it, the GRU's share (features, window, forward pass), seconds.
    pub gru_s: f64,
}

/// Counts over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PipelineStats {
    pub frames: u64,
    /// Steps in which a landmark frame arrived.
    pub input_frames: u64,
    pub hand_frames: u64,
    /// Frames whose hand was lifted to 3-D.
    pub lifted_frames: u64,
    pub events: u64,
    pub transitions: u64,
    pub highcmd_sent: u64,
    pub highstate_received: u64,
    pub unresponsive_stops: u64,
    pub no_state_warnings: u64,
    /// Zero-velocity commands sent by [`Pipeline::halt`].
    pub halts: u64,
}

/// The default gesture script of `run`: rest, walk with a tilted palm, fist, switch to the arm,
/// palm (track), pinch, switch back, walk, fist; poses of the gesture dataset's shapes.
pub fn default_script(seed: u64) -> Result<Script, PipelineError> {
    let mut r = Rng::new(seed);
    let plan = [
        (Shape::Rest, 0.0, 0.0, 1.0),
        (Shape::Palm, 0.0, 30.0, 3.0),
        (Shape::Fist, 0.0, 0.0, 1.5),
        (Shape::Switch, 0.0, 0.0, 1.5),
        (Shape::Palm, 0.0, 0.0, 3.0),
        (Shape::Pinch, 0.0, 0.0, 1.5),
        (Shape::Palm, 0.0, 0.0, 1.5),
        (Shape::Switch, 0.0, 0.0, 1.5),
        (Shape::Palm, 0.0, 30.0, 3.0),
        (Shape::Fist, 0.0, 0.0, 1.5),
    ];
    let steps: Vec<PlanStep> = plan
        .iter()
        .map(|&(s, rot, flex, hold)| PlanStep {
            pose: with_wrist(s.pose(&mut r), rot, flex),
            move_s: 0.4,
            hold_s: hold,
        })
        .collect();
    Script::from_toml(&script_toml("go1-default", &steps), "<go1-default>")
        .map_err(|e| PipelineError::Operator(e.to_string()))
}

/// The features as the mirrored webcam image the gesture network was trained on sees them
/// (docs/teleop/go1.md section 5.5): the depth camera's colour stream is not mirrored.
fn mirrored(mut f: [f32; FEATURES]) -> [f32; FEATURES] {
    for x in f.iter_mut().step_by(3) {
        *x = -*x;
    }
    f
}

fn udp<T>(r: Result<T, impl std::fmt::Display>) -> Result<T, PipelineError> {
    r.map_err(|e| PipelineError::Udp(e.to_string()))
}

/// The hand that drives the robots: of the hands labelled right, the one with the highest
/// score; a frame with only left hands drives nothing (docs/teleop/go1.md section 9).
pub fn driving_hand(frame: &Frame) -> Option<&inhand_teleop::landmarks::Hand> {
    frame
        .hands()
        .iter()
        .filter(|h| h.handedness() == Handedness::Right)
        .max_by(|a, b| a.score().total_cmp(&b.score()))
}

/// The depth scene of the synthetic operator: the camera and the hand's scale.
struct Scene {
    camera: DepthCamera,
    scale: f64,
}

/// The pipeline: every unit, the simulated clock and the robots' links.
pub struct Pipeline {
    clock: SimClock,
    input: Input,
    scene: Scene,
    end_s: Option<f64>,
    paced: Option<Instant>,
    lifter: Lifter,
    recognizer: Recognizer<GruNet>,
    machine: StateMachine,
    joystick: Joystick,
    arm: Arm,
    sender: HighCmdSender<UdpSender>,
    sim: Option<Go1Sim<UdpSender>>,
    states: HighStateListener<UdpReceiver>,
    detector: ResponseDetector,
    mycobot: ArmLink,
    limo: LimoLink,
    last_v: [f64; 3],
    stopped_by_detector: bool,
    frame: u64,
    seed: u64,
    stats: PipelineStats,
}

impl Pipeline {
    pub fn new(config: PipelineConfig) -> Result<Pipeline, PipelineError> {
        if let Some(s) = config.seconds
            && !(s.is_finite() && s > 0.0 && s <= 3600.0)
        {
            return Err(PipelineError::Seconds(s));
        }
        let paced = config.paced();
        let camera = DepthCamera::d435i();
        let intr = *camera.intrinsics();
        let (input, scale, end_s) = match config.input {
            InputConfig::Operator { profile, script } => {
                let op =
                    Operator::with_camera(profile, &script, config.seed, intr.operator_camera()?);
                let scale = op.profile().scale();
                let mut noise = NoiseConfig::standard();
                noise.fps = 30.0;
                noise.jitter_ms = Some(3.0);
                noise.latency_ms = None;
                let noise = noise
                    .validate()
                    .map_err(|e| PipelineError::Operator(e.to_string()))?;
                let source = SyntheticSource::new(op, noise, config.seed, config.seconds);
                (Input::Synthetic(Box::new(source)), scale, None)
            }
            InputConfig::Recorded { frames, .. } => (
                Input::Recorded {
                    frames,
                    cursor: 0,
                    stats: SourceStats::default(),
                },
                1.0,
                config.seconds,
            ),
            InputConfig::Udp { addr } => (
                Input::Live(Box::new(inhand_teleop::landmarks::UdpSource::bind(addr)?)),
                1.0,
                Some(config.seconds.unwrap_or(LIVE_DEFAULT_S)),
            ),
        };
        let limit = udp(DatagramLimit::new(2048))?;
        let loopback: SocketAddr = ([127, 0, 0, 1], 0).into();
        let (robot, state_bind, sim) = match config.go1 {
            Go1Target::Simulated => {
                let states = udp(UdpReceiver::bind(loopback, limit))?;
                let out = udp(UdpSender::new(states.local_addr(), limit))?;
                let sim = Go1Sim::bind(
                    loopback,
                    Go1SimConfig::new(Go1Params::default())?,
                    Go1Faults::default(),
                    out,
                )?;
                (sim.local_addr(), states, Some(sim))
            }
            Go1Target::Address { robot, state_port } => {
                let bind: SocketAddr = if robot.ip().is_loopback() {
                    ([127, 0, 0, 1], state_port).into()
                } else {
                    ([0, 0, 0, 0], state_port).into()
                };
                (robot, udp(UdpReceiver::bind(bind, limit))?, None)
            }
        };
        let sender = HighCmdSender::new(udp(UdpSender::new(robot, limit))?, SendPeriod::sdk());
        let clock = SimClock::new(Time::ZERO);
        let detector =
            ResponseDetector::new(DetectorConfig::new(DetectorParams::default())?, clock.now());
        let robot_model =
            Robot::by_name("mycobot280").map_err(|e| PipelineError::Operator(e.to_string()))?;
        let mycobot = ArmLink::new(config.mycobot, clock.now())?;
        let limo = LimoLink::new(config.limo, clock.now())?;
        Ok(Pipeline {
            clock,
            input,
            scene: Scene { camera, scale },
            end_s,
            paced: paced.then(Instant::now),
            lifter: Lifter::new(LiftConfig::default(), intr)?,
            recognizer: Recognizer::new(
                GruNet::shipped()?,
                RecognizerConfig::default().validate()?,
            ),
            machine: StateMachine::new(StateConfig::default().validate()?),
            joystick: Joystick::new(JoystickConfig::default())?,
            arm: Arm::new(ArmConfig::default().validate(robot_model)?),
            sender,
            sim,
            states: HighStateListener::new(state_bind),
            detector,
            mycobot,
            limo,
            last_v: [0.0; 3],
            stopped_by_detector: false,
            frame: 0,
            seed: config.seed,
            stats: PipelineStats::default(),
        })
    }

    pub fn stats(&self) -> PipelineStats {
        self.stats
    }

    /// What the landmark input delivered and dropped.
    pub fn input_stats(&self) -> SourceStats {
        self.input.stats()
    }

    /// The Go1 address the commands go to.
    pub fn go1_addr(&self) -> Option<SocketAddr> {
        self.sim.as_ref().map(|s| s.local_addr())
    }

    /// What the simulated Go1 received and where it walked (none for an addressed robot).
    pub fn go1_report(&self) -> Option<(crate::go1::sim::Go1SimStats, crate::go1::sim::Go1Pose)> {
        self.sim
            .as_ref()
            .map(|s| (s.robot().stats(), s.robot().pose()))
    }

    /// The arm's link and what it received.
    pub fn mycobot_report(&self) -> ArmReport {
        self.mycobot.report()
    }

    /// The LIMO's link and what it received.
    pub fn limo_report(&self) -> LimoReport {
        self.limo.report()
    }

    /// The arm's link, to reach the simulated arm (faults, line noise).
    pub fn mycobot_mut(&mut self) -> &mut ArmLink {
        &mut self.mycobot
    }

    /// Sets the simulated Go1's fault modes; false (and nothing set) with an addressed robot.
    pub fn set_go1_faults(&mut self, faults: Go1Faults) -> bool {
        match self.sim.as_mut() {
            Some(sim) => {
                sim.robot_mut().set_faults(faults);
                true
            }
            None => false,
        }
    }

    /// The detector's verdict on the Go1 so far.
    pub fn go1_health(&self) -> Go1Health {
        self.detector.health()
    }

    /// One frame and the link until the next; `None` at the end of the input.
    pub fn step(&mut self) -> Result<Option<FrameRecord>, PipelineError> {
        self.step_with(&mut |_, _| {})
    }

    /// [`Pipeline::step`], handing every UDP datagram the run sends (`HighCmd` to the Go1,
    /// its `HighState` back, the envelopes to the myCobot's relay) to `tap` with its time on
    /// the run's clock (`docs/teleop/core.md` section 6.6).
    pub fn step_with(
        &mut self,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<Option<FrameRecord>, PipelineError> {
        let frame_start = self.clock.now();
        let now_s = frame_start.saturating_since(Time::ZERO).as_secs_f64();
        if self.end_s.is_some_and(|e| now_s >= e) {
            return Ok(None);
        }
        let Some((arrival, dt_s)) = self.input.next(FRAME_S) else {
            return Ok(None);
        };
        let t0 = Instant::now();
        let hand = arrival
            .as_ref()
            .and_then(|a| driving_hand(&a.frame))
            .cloned();
        let truth = arrival.as_ref().and_then(|a| a.truth.as_ref());
        let (lifted, render) = match &hand {
            Some(h) => self.lift(h, truth, t0),
            None => (None, Duration::ZERO),
        };
        let g0 = Instant::now();
        // A live step without a frame leaves the recogniser's window as it is.
        let rec = arrival.as_ref().map(|_| {
            let feats = hand
                .as_ref()
                .and_then(|h| hand_features(h, 640.0, 480.0))
                .map(mirrored);
            self.recognizer.process(feats.as_ref())
        });
        let gru = g0.elapsed();
        let event = rec.and_then(|r| r.event);
        let out = self.machine.process(
            StateInput {
                event,
                hand: lifted.is_some(),
            },
            now_s,
        );
        if event.is_some_and(|g| g != Gesture::Empty) {
            self.stats.events += 1;
        }
        if out.from.is_some() {
            self.stats.transitions += 1;
        }
        if out.mode == Mode::DogMove && out.from.is_some() {
            self.stopped_by_detector = false;
        }
        let joy = self.joystick.process(lifted.as_ref(), FRAME_S);
        let v = match out.dog {
            DogOut::Stream => [joy.vx_mps, joy.vy_mps, joy.yaw_rad_s],
            DogOut::KeepLast => self.last_v,
            DogOut::Zero => [0.0; 3],
        };
        let v = if self.stopped_by_detector || v.iter().any(|x| !x.is_finite()) {
            [0.0; 3]
        } else {
            v
        };
        self.last_v = v;
        let palm = match out.arm {
            ArmOut::Track => lifted.as_ref().and_then(|l| l.palm_centre()),
            ArmOut::Hold => None,
        };
        let arm = self.arm.process(palm);
        let cmd = if v == [0.0; 3] {
            HighCmd::idle()
        } else {
            HighCmd::new(HighCmdSpec::walk(v[0] as f32, v[1] as f32, v[2] as f32))?
        };
        self.sender.set(cmd);
        let bytes = cmd.encode();
        std::hint::black_box(&bytes);
        let compute = t0.elapsed().saturating_sub(render);
        self.limo.set(v)?;
        if !out.mode.is_dog() {
            self.mycobot.send_joints(frame_start, arm.joints, tap)?;
        }
        if out.gripper_changed {
            self.mycobot
                .send_gripper(frame_start, out.gripper_closed, tap)?;
        }
        self.stats.frames += 1;
        if arrival.is_some() {
            self.stats.input_frames += 1;
        }
        if hand.is_some() {
            self.stats.hand_frames += 1;
        }
        if lifted.is_some() {
            self.stats.lifted_frames += 1;
        }
        self.run_links(
            frame_start.saturating_add(Duration::from_secs_f64(dt_s)),
            tap,
        )?;
        self.frame += 1;
        Ok(Some(FrameRecord {
            t_s: now_s,
            frame: arrival.is_some(),
            hand: hand.is_some(),
            lifted: lifted.is_some(),
            event,
            mode: out.mode,
            cmd: v,
            joints: arm.joints,
            gripper_closed: out.gripper_closed,
            go1_health: self.detector.health(),
            go1_stopped: self.stopped_by_detector,
            compute_s: compute.as_secs_f64(),
            gru_s: gru.as_secs_f64(),
        }))
    }

    /// The hand lifted with the synthetic operator's rendered depth, or the frame's own
    /// `depth_m`; the rendering's wall time (the camera's work, not the PC's) beside it.
    fn lift(
        &mut self,
        h: &inhand_teleop::landmarks::Hand,
        truth: Option<&HandTruth>,
        t0: Instant,
    ) -> (Option<crate::depth::LiftedHand>, Duration) {
        match truth {
            Some(truth) => {
                let c = self.scene.camera.intrinsics();
                let (w, hgt) = (f64::from(c.width()), f64::from(c.height()));
                let centres: [[f64; 2]; 21] =
                    std::array::from_fn(|k| [h.landmarks()[k][0] * w, h.landmarks()[k][1] * hgt]);
                let seed = self.seed.wrapping_add(self.frame);
                let img = self.scene.camera.render_windows(
                    &self.scene.camera.scene(truth, self.scene.scale, seed),
                    &centres,
                    2,
                );
                let render = t0.elapsed();
                (self.lifter.lift_hand(h, Some(&img)), render)
            }
            None => (self.lifter.lift_hand(h, None), Duration::ZERO),
        }
    }

    /// The links, in 2 ms ticks until `until`: the Go1's sender, its simulator and its
    /// `HighState`, the detector, the arm's relay and the LIMO's driver.
    fn run_links(
        &mut self,
        until: Time,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<(), PipelineError> {
        while self.clock.now() < until {
            let now = self.clock.now();
            if let Some(wall) = self.paced {
                let ahead = now
                    .saturating_since(Time::ZERO)
                    .saturating_sub(wall.elapsed());
                std::thread::sleep(ahead);
            }
            if self.sender.tick(now)? {
                self.stats.highcmd_sent += 1;
                self.tap_highcmd(now, tap);
            }
            if let Some(sim) = self.sim.as_mut()
                && sim.tick(now)?
            {
                let out = sim.state_out();
                tap(
                    now,
                    Datagram {
                        from: out.local_addr(),
                        to: out.peer(),
                        bytes: sim.state_bytes(),
                    },
                );
            }
            let newest = self.states.poll()?;
            if newest.is_some() {
                self.stats.highstate_received += 1;
            }
            let (f, s, w) = self.sender.current().body_velocity();
            let verdict = self.detector.process(
                now,
                (f64::from(f), f64::from(s), f64::from(w)),
                newest.as_ref(),
            );
            match verdict.event {
                Some(crate::go1::detect::Go1Event::Unresponsive { .. }) => {
                    self.stats.unresponsive_stops += 1;
                    self.stopped_by_detector = true;
                    self.sender.set(HighCmd::idle());
                    self.limo.set([0.0; 3])?;
                }
                Some(crate::go1::detect::Go1Event::StateLost) => {
                    self.stats.no_state_warnings += 1;
                }
                _ => {}
            }
            self.mycobot.tick(&self.clock)?;
            self.limo.tick(&self.clock)?;
            self.clock.advance(LINK_TICK);
        }
        Ok(())
    }

    /// Stops the robots (Ctrl-C, or the end of a run on real robots): the idle `HighCmd` at
    /// once and streamed, the LIMO's zero motion frame, the arm left where it is; then
    /// `HALT_S` of the links so the zero commands reach the robots.
    pub fn halt(&mut self) -> Result<(), PipelineError> {
        self.halt_with(&mut |_, _| {})
    }

    /// [`Pipeline::halt`], handing its datagrams to `tap` (see [`Pipeline::step_with`]).
    pub fn halt_with(
        &mut self,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<(), PipelineError> {
        self.last_v = [0.0; 3];
        let now = self.clock.now();
        self.sender.set_now(now, HighCmd::idle())?;
        self.tap_highcmd(now, tap);
        self.limo.set([0.0; 3])?;
        self.stats.halts += 1;
        let until = now.saturating_add(Duration::from_secs_f64(HALT_S));
        self.run_links(until, tap)
    }

    /// The `HighCmd` just sent, to `tap`.
    fn tap_highcmd(&self, now: Time, tap: &mut dyn FnMut(Time, Datagram<'_>)) {
        let out = self.sender.out();
        tap(
            now,
            Datagram {
                from: out.local_addr(),
                to: out.peer(),
                bytes: self.sender.bytes(),
            },
        );
    }

    /// Runs to the end of the input.
    pub fn run(&mut self) -> Result<Vec<FrameRecord>, PipelineError> {
        let mut out = Vec::new();
        while let Some(r) = self.step()? {
            out.push(r);
        }
        Ok(out)
    }
}

/// How long a live input runs without `seconds`.
pub const LIVE_DEFAULT_S: f64 = 10.0;
/// How long [`Pipeline::halt`] streams the zero commands, seconds.
pub const HALT_S: f64 = 0.2;
