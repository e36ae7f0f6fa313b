//! The robot PC as one unit (arm-and-hand paper, Sec. III and Fig. 1: the remote PC between
//! the camera PC and the KUKA controller; `docs/teleop/lwr.md` section 7.6): each FRI cycle
//! [`RobotPc::tick`] takes the `T2CMD` datagrams that came over loopback UDP, maps the wrist
//! into the quadrant ([`crate::mapping`]), solves the geometric IK ([`crate::ik`]) inside the
//! soft limits, interpolates to the cycle under the velocity limits, exchanges one
//! measurement and one command with the simulated LWR over the FRI-like loop ([`crate::fri`])
//! and runs the DLR/HIT Hand II ([`crate::hand`]) towards the grasp of the phase.
//!
//! [`ScriptedOperator`] stands in for the camera PC on the robot side's own tests and
//! figures: a planar wrist reach along the camera's x axis with the flexion codes of the
//! paper's experiment (index for quadrant 1, reach, all five for the power grasp, release),
//! through the real command logic. [`tracking_error`] is the Fig. 5/6 metric: the end
//! effector against the mapped wrist after removing the constant lag that fits best.

use std::net::SocketAddr;
use std::time::Duration;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::fault::{FaultConfig, FaultConfigError, FaultSpec, FaultyLink};
use inhand_teleop::transport::udp::{Datagram, DatagramLimit, UdpReceiver, UdpSender};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::code::{CameraCommand, FlexBits, GraspType, Phase, Quadrant};
use crate::command::{CommandConfig, CommandError, CommandLogic};
use crate::fri::{self, FriConfig, FriError, FriLink, FriRobot, FriSim, FriState};
use crate::hand::{GraspDb, HAND_JOINTS, Hand, HandError, HandState};
use crate::ik::{IkError, JointLimits, LwrIk, Redundancy};
use crate::mapping::{
    InterpolatorConfig, JointInterpolator, Mapping, MappingConfig, MappingError, reach_orientation,
};
use crate::t2cmd::{DatagramOut, LinkCommand, T2CMD_LEN, T2Error, T2LinkConfig, T2Receiver};

#[derive(Debug, Clone, PartialEq, Error)]
pub enum RobotPcError {
    #[error(transparent)]
    Ik(#[from] IkError),
    #[error(transparent)]
    Mapping(#[from] MappingError),
    #[error(transparent)]
    Fri(#[from] FriError),
    #[error(transparent)]
    T2(#[from] T2Error),
    #[error(transparent)]
    Hand(#[from] HandError),
    #[error(transparent)]
    Command(#[from] CommandError),
    #[error("robot PC setting fri_faults: {0}")]
    FriFaults(#[from] FaultConfigError),
    #[error("the home configuration {joints:?} is outside the soft limits")]
    Home { joints: [f64; 7] },
    #[error("robot PC setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl From<inhand_teleop::transport::udp::UdpError> for RobotPcError {
    fn from(e: inhand_teleop::transport::udp::UdpError) -> Self {
        RobotPcError::T2(T2Error::from(e))
    }
}

/// The robot PC's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotPcConfig {
    pub mapping: MappingConfig,
    pub interpolator: InterpolatorConfig,
    pub fri: FriConfig,
    pub link: T2LinkConfig,
    /// Faults injected into the remote's FRI answers (the core's injector; none by default):
    /// a lost answer is a missed FRI cycle.
    pub fri_faults: FaultSpec,
    /// Where the arm starts (rad).
    pub home: [f64; 7],
    /// How far the end effector backs off along its approach axis on release (m).
    pub retreat_m: f64,
    /// How the IK resolves the arm's redundancy: q3 = 0 (default) or an arm angle.
    pub redundancy: Redundancy,
    /// Wall time a loopback datagram is waited for.
    pub wall_wait: Duration,
}

impl Default for RobotPcConfig {
    /// The modules' defaults; home at quadrant 1's start point with the flange pointing down
    /// (the IK's answer there, rounded); 10 cm retreat.
    fn default() -> Self {
        RobotPcConfig {
            mapping: MappingConfig::default(),
            interpolator: InterpolatorConfig::default(),
            fri: FriConfig::default(),
            link: T2LinkConfig::default(),
            fri_faults: FaultSpec::default(),
            home: [-2.356, 0.574, 0.0, -1.756, 0.0, 0.812, 0.0],
            retreat_m: 0.1,
            redundancy: Redundancy::Q3Zero,
            wall_wait: Duration::from_millis(200),
        }
    }
}

/// The robot PC and its simulated robots now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobotPcOutput {
    pub t_s: f64,
    pub phase: Option<Phase>,
    pub fri_state: Option<FriState>,
    /// The mapped end-effector target (m, base frame), when there is one.
    pub target_m: Option<[f64; 3]>,
    /// The flange as measured (m, base frame).
    pub flange_m: [f64; 3],
    pub joints: [f64; 7],
    pub hand: HandState,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RobotPcStats {
    pub cycles: u64,
    pub targets: u64,
    /// Targets out of reach, moved onto the reachable shell.
    pub saturated: u64,
    /// Targets no branch reached inside the soft limits (the last target held).
    pub refused: u64,
    pub singular: u64,
    pub stops: u64,
    pub rearms: u64,
}

/// The robot PC with the simulated LWR and hand.
pub struct RobotPc {
    mapping: Mapping,
    ik: LwrIk,
    interp: JointInterpolator,
    link: FriLink<FaultyLink<UdpSender>>,
    sim: FriSim<UdpSender>,
    hand: Hand,
    db: GraspDb,
    t2_rx: UdpReceiver,
    t2: T2Receiver,
    buf: Vec<u8>,
    last_seq: Option<u32>,
    reach: Option<(Quadrant, Vector3<f64>)>,
    target: Option<Vector3<f64>>,
    hand_target: [f64; HAND_JOINTS],
    object: bool,
    /// A command sent last cycle and on its way to the robot.
    in_flight: usize,
    retreat_m: f64,
    redundancy: Redundancy,
    wall: Duration,
    phase: Option<Phase>,
    /// A grasp closed from outside the camera PC's commands ([`RobotPc::close_hand`]).
    closed_by: Option<GraspType>,
    stats: RobotPcStats,
}

impl RobotPc {
    /// Binds the T2CMD port and both FRI ports on loopback (free ports), the robot at home.
    pub fn new(config: RobotPcConfig, now: Time) -> Result<Self, RobotPcError> {
        let any: SocketAddr = ([127, 0, 0, 1], 0).into();
        let mapping = config.mapping.validate()?;
        let robot =
            inhand_teleop::kin::Robot::by_name("kuka-lwr4").map_err(|e| IkError::NotAnLwr {
                robot: "kuka-lwr4".into(),
                reason: e.to_string(),
            })?;
        let ik = LwrIk::for_robot(&robot)?.with_limits(JointLimits::lwr_soft());
        if !ik.limits().contains(&config.home) {
            return Err(RobotPcError::Home {
                joints: config.home,
            });
        }
        if !(config.retreat_m.is_finite() && (0.0..=0.3).contains(&config.retreat_m)) {
            return Err(RobotPcError::Setting {
                field: "retreat_m",
                value: config.retreat_m,
                reason: "must be in [0, 0.3] m",
            });
        }
        let redundancy = config.redundancy.validate()?;
        let ip = config.interpolator.validate()?;
        let fri_settings = config.fri.validate()?;
        let remote_rx = fri::bind(any)?;
        let robot_rx = fri::bind(any)?;
        let sim = FriSim::new(
            robot_rx,
            FriRobot::new(fri_settings, config.home),
            fri::sender(remote_rx.local_addr())?,
        )?;
        let link = FriLink::new(
            remote_rx,
            FaultyLink::new(
                FaultConfig::new(config.fri_faults)?,
                fri::sender(sim.local_addr())?,
            ),
        )?;
        let hand = Hand::standard()?;
        let db = GraspDb::standard();
        db.check(hand.kinematics(), hand.settings())?;
        Ok(RobotPc {
            mapping,
            ik,
            interp: JointInterpolator::new(ip, config.home),
            link,
            sim,
            hand,
            db,
            t2_rx: UdpReceiver::bind(any, DatagramLimit::new(T2CMD_LEN * 2)?)?,
            t2: T2Receiver::new(config.link, now)?,
            buf: Vec::new(),
            last_seq: None,
            reach: None,
            target: None,
            hand_target: [0.0; HAND_JOINTS],
            object: false,
            in_flight: 0,
            retreat_m: config.retreat_m,
            redundancy,
            wall: config.wall_wait,
            phase: None,
            closed_by: None,
            stats: RobotPcStats::default(),
        })
    }

    /// Where the camera PC sends its T2CMD datagrams.
    pub fn t2_addr(&self) -> SocketAddr {
        self.t2_rx.local_addr()
    }

    pub fn stats(&self) -> RobotPcStats {
        self.stats
    }

    pub fn t2_stats(&self) -> crate::t2cmd::T2Stats {
        self.t2.stats()
    }

    pub fn fri_stats(&self) -> fri::FriRobotStats {
        self.sim.robot().stats()
    }

    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Close the hand on `grasp` now, outside the camera PC's commands (the in-hand grasp
    /// trigger, through its arbiter: `docs/teleop/trigger.md` section 5). The hand keeps the
    /// grasp through the REACH commands that follow, until the camera PC's own grasp replaces
    /// it or a RELEASE, IDLE or CALIB command opens the hand. False when the database has no
    /// such grasp.
    pub fn close_hand(&mut self, grasp: GraspType) -> bool {
        let Some(e) = self.db.entry(grasp) else {
            return false;
        };
        self.hand_target = e.target;
        self.object = true;
        self.closed_by = Some(grasp);
        true
    }

    /// Turns one fresh camera command into arm and hand targets.
    fn take(&mut self, c: &CameraCommand) {
        self.phase = Some(c.phase);
        match c.phase {
            Phase::Calib | Phase::Idle => {
                self.reach = None;
                self.object = false;
                self.closed_by = None;
                self.hand_target = [0.0; HAND_JOINTS];
                return;
            }
            Phase::Reach if self.closed_by.is_some() => {}
            Phase::Reach => {
                self.object = false;
                self.hand_target = [0.0; HAND_JOINTS];
            }
            Phase::Grasp | Phase::Hold => {
                if let Some(e) = c.grasp.and_then(|g| self.db.entry(g)) {
                    self.hand_target = e.target;
                    self.object = true;
                    self.closed_by = None;
                }
            }
            Phase::Release => {
                self.hand_target = [0.0; HAND_JOINTS];
                self.object = false;
                self.closed_by = None;
            }
        }
        let (Some(q), Some(w)) = (c.quadrant, c.wrist_m) else {
            return;
        };
        let w = Vector3::new(f64::from(w[0]), f64::from(w[1]), f64::from(w[2]));
        let reference = match self.reach {
            Some((rq, r)) if rq == q => r,
            _ => {
                self.reach = Some((q, w));
                w
            }
        };
        let local = c
            .grasp
            .and_then(|g| self.db.entry(g))
            .map_or_else(reach_orientation, |e| e.orientation());
        let rotation: Matrix3<f64> = self.mapping.orientation(q, &local);
        let mut p = self.mapping.position(q, &w, &reference);
        if c.phase == Phase::Release {
            p -= rotation.column(2) * self.retreat_m;
        }
        self.target = Some(p);
        self.stats.targets += 1;
        match self
            .ik
            .solve_projected_with(&p, &rotation, self.redundancy, self.interp.target())
        {
            Ok(s) => {
                self.stats.saturated += u64::from(s.saturated);
                self.stats.singular += u64::from(s.singular.any());
                self.interp.set_target(s.joints);
            }
            Err(_) => self.stats.refused += 1,
        }
    }

    /// One FRI cycle at `now`; `t2_expected` datagrams are waited for (those the caller sent
    /// since the last tick and knows to be on their way).
    pub fn tick(&mut self, now: Time, t2_expected: usize) -> Result<RobotPcOutput, RobotPcError> {
        self.tick_with(now, t2_expected, &mut |_, _| ())
    }

    /// [`RobotPc::tick`], handing every datagram received this cycle (T2CMD, the FRI
    /// measurements and commands) to `tap` with `now` (for a packet capture).
    pub fn tick_with(
        &mut self,
        now: Time,
        t2_expected: usize,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<RobotPcOutput, RobotPcError> {
        self.stats.cycles += 1;
        let t2 = &mut self.t2;
        fri::receive_expected(
            &mut self.t2_rx,
            &mut self.buf,
            t2_expected,
            self.wall,
            |d| {
                tap(now, d);
                t2.receive(now, d.bytes);
            },
        )?;
        match self.t2.poll(now) {
            LinkCommand::Fresh(c) | LinkCommand::Held(c) => {
                let seq = self.t2.newest().map(|n| n.seq);
                if seq != self.last_seq {
                    self.last_seq = seq;
                    self.take(&c);
                }
            }
            LinkCommand::Stopped => {
                if self.last_seq.is_some() {
                    self.stats.stops += 1;
                    self.last_seq = None;
                }
                self.interp.hold();
            }
            LinkCommand::Waiting => {}
        }
        // The FRI exchange: the commands in flight reach the robot, it ends its cycle and
        // measures, the remote answers.
        self.sim.tick(now, self.in_flight, self.wall, tap)?;
        let streaming = self.link.last().map(|m| m.state) == Some(FriState::Command);
        let setpoint = if streaming {
            self.interp.tick()
        } else {
            *self.interp.setpoint()
        };
        // The answers that left the injector this cycle (a lost one is a missed cycle).
        let before = self.link.out_mut().sink().stats().sent;
        self.link.tick(now, &setpoint, 1, self.wall, tap)?;
        self.link.out_mut().pump(now)?;
        self.in_flight = (self.link.out_mut().sink().stats().sent - before) as usize;
        if self.link.remote().needs_rearm() {
            // Re-armed explicitly, at the measured joints, once the camera link is fresh.
            if let (Some(m), LinkCommand::Fresh(_)) = (self.link.last().copied(), self.t2.poll(now))
            {
                self.interp.reset(m.measured);
                self.link.remote_mut().rearm();
                self.stats.rearms += 1;
            }
        }
        let object = if self.object {
            self.last_grasp().map(|e| e.object)
        } else {
            None
        };
        let dt = self.sim.robot().settings().cycle().as_secs_f64();
        let hand = self.hand.tick(&self.hand_target, object.as_ref(), dt);
        let joints = *self.sim.robot().joints();
        let (flange, _) = self.ik.fk(&joints);
        Ok(RobotPcOutput {
            t_s: now.as_nanos() as f64 * 1e-9,
            phase: self.phase,
            fri_state: self.link.last().map(|m| m.state),
            target_m: self.target.map(|p| [p.x, p.y, p.z]),
            flange_m: [flange.x, flange.y, flange.z],
            joints,
            hand,
        })
    }

    fn last_grasp(&self) -> Option<&crate::hand::GraspEntry> {
        self.closed_by
            .or_else(|| self.t2.newest().and_then(|n| n.command.grasp))
            .and_then(|g| self.db.entry(g))
    }

    /// The FRI remote's side, for tests that inject faults.
    pub fn fri_link_mut(&mut self) -> &mut FriLink<FaultyLink<UdpSender>> {
        &mut self.link
    }
}

/// The Fig. 5/6 metric.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingError {
    /// The constant lag removed (s).
    pub lag_s: f64,
    pub rms_m: f64,
    pub max_m: f64,
    pub samples: usize,
}

/// `actual` against `reference` (both sampled every `period_s`), shifted by the lag in
/// `[0, max_lag_s]` that minimises the RMS distance (searched sample by sample).
pub fn tracking_error(
    reference: &[[f64; 3]],
    actual: &[[f64; 3]],
    period_s: f64,
    max_lag_s: f64,
) -> Option<TrackingError> {
    let n = reference.len().min(actual.len());
    let max_shift = (max_lag_s / period_s).floor() as usize;
    if n <= max_shift + 1 {
        return None;
    }
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    (0..=max_shift)
        .map(|s| {
            let pairs = (0..n - max_shift).map(|t| dist(&reference[t], &actual[t + s]));
            let (sum2, max) = pairs.fold((0.0, 0.0f64), |(s2, m), d| (s2 + d * d, m.max(d)));
            TrackingError {
                lag_s: s as f64 * period_s,
                rms_m: (sum2 / (n - max_shift) as f64).sqrt(),
                max_m: max,
                samples: n - max_shift,
            }
        })
        .min_by(|a, b| a.rms_m.total_cmp(&b.rms_m))
}

/// A scripted camera PC: the paper's experiment as flexion codes and a wrist path, through
/// the real command logic, at 30 Hz.
#[derive(Debug, Clone)]
pub struct ScriptedOperator {
    logic: CommandLogic,
    grasp: GraspType,
    frame: u64,
    /// Wrist start (camera frame, m) and the reach along the camera's x (m).
    start: [f32; 3],
    reach_m: f64,
}

/// Frame numbers of the script's steps at 30 Hz.
pub mod script {
    /// Open hand (calibration, idle) until here.
    pub const QUADRANT_FROM: u64 = 30;
    /// The index flexed (quadrant 1) until here, then the open hand: the reach starts.
    pub const REACH_FROM: u64 = 55;
    /// The wrist moves (minimum jerk) from here...
    pub const MOVE_FROM: u64 = 130;
    /// ...to here.
    pub const MOVE_TO: u64 = 220;
    /// The fingers close one by one from here.
    pub const FLEX_FROM: u64 = 240;
    /// The hand opens (release) from here.
    pub const OPEN_FROM: u64 = 360;
    /// The script's length.
    pub const END: u64 = 480;
    /// The tracking is measured from here (the arm has swung from home into the quadrant).
    pub const TRACK_FROM: u64 = 115;
}

impl ScriptedOperator {
    /// A reach of `reach_m` along the camera's x, then `grasp`.
    pub fn new(grasp: GraspType, reach_m: f64) -> Result<Self, RobotPcError> {
        if !(reach_m.is_finite() && reach_m.abs() <= 0.4) {
            return Err(RobotPcError::Setting {
                field: "reach_m",
                value: reach_m,
                reason: "must be within +-0.4 m",
            });
        }
        Ok(ScriptedOperator {
            logic: CommandLogic::new(CommandConfig::default().validate()?),
            grasp,
            frame: 0,
            start: [-0.1, 0.05, 0.9],
            reach_m,
        })
    }

    /// The wrist at frame `k` (camera frame, m).
    pub fn wrist(&self, k: u64) -> [f32; 3] {
        let s = ((k.saturating_sub(script::MOVE_FROM)) as f64
            / (script::MOVE_TO - script::MOVE_FROM) as f64)
            .clamp(0.0, 1.0);
        let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        [
            self.start[0] + (self.reach_m * mj) as f32,
            self.start[1],
            self.start[2],
        ]
    }

    fn code(&self, k: u64) -> FlexBits {
        use script::*;
        let fingers: &[usize] = match self.grasp {
            GraspType::Power => &[1, 2, 3, 4, 0],
            GraspType::Pinch => &[1, 0],
            GraspType::Tripod => &[1, 2, 0],
        };
        let mut f = [false; 5];
        if (QUADRANT_FROM..REACH_FROM).contains(&k) {
            f[1] = true;
        } else if (FLEX_FROM..OPEN_FROM).contains(&k) {
            // One more finger every 4 frames, the index first (the quadrant-1 code).
            let n = ((k - FLEX_FROM) / 4 + 1) as usize;
            for &i in fingers.iter().take(n) {
                f[i] = true;
            }
        }
        FlexBits::from_flags(f)
    }

    /// The next frame's command, or `None` at the end.
    pub fn next_command(&mut self) -> Option<CameraCommand> {
        if self.frame >= script::END {
            return None;
        }
        let k = self.frame;
        self.frame += 1;
        Some(self.logic.tick(Some(self.code(k)), Some(self.wrist(k))))
    }

    pub fn logic(&self) -> &CommandLogic {
        &self.logic
    }
}

/// What [`run_scripted`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScriptedRun {
    pub grasp: Option<GraspType>,
    /// Over the reach (from the first target to the grasp).
    pub tracking: Option<TrackingError>,
    pub outputs: Vec<RobotPcOutput>,
    pub stats: RobotPcStats,
    pub fri: fri::FriRobotStats,
    pub t2: crate::t2cmd::T2Stats,
}

/// The scripted operator into the robot PC over loopback UDP, on simulated time: one T2CMD
/// per 1/30 s (through `camera_out`, made from the robot PC's T2 address), one FRI cycle per
/// 5 ms.
pub fn run_scripted<O: DatagramOut>(
    grasp: GraspType,
    config: RobotPcConfig,
    camera_out: impl FnOnce(SocketAddr) -> Result<O, RobotPcError>,
    sent: impl Fn(&O) -> u64,
) -> Result<ScriptedRun, RobotPcError> {
    let mut pc = RobotPc::new(config, Time::ZERO)?;
    let mut op = ScriptedOperator::new(grasp, 0.2)?;
    let mut sender = crate::t2cmd::T2Sender::new(camera_out(pc.t2_addr())?);
    let cycle_ns = (config.fri.cycle_ms * 1e6).round() as u64;
    let frame_ns = 1e9 / 30.0;
    let mut outputs = Vec::new();
    let mut next_frame = 0u64;
    let mut t = 0u64;
    let mut last_grasp = None;
    let mut delivered_before = 0;
    let mut done = false;
    while !done {
        let now = Time::from_nanos(t);
        if t as f64 >= next_frame as f64 * frame_ns {
            match op.next_command() {
                Some(c) => {
                    last_grasp = c.grasp.or(last_grasp);
                    sender.send(now, c)?;
                }
                None => done = true,
            }
            next_frame += 1;
        }
        let delivered = sent(sender.out());
        let expect = (delivered - delivered_before) as usize;
        delivered_before = delivered;
        outputs.push(pc.tick(now, expect)?);
        t += cycle_ns;
    }
    // The reach, once the arm is in the quadrant, until the grasp.
    let from_s = script::TRACK_FROM as f64 / 30.0;
    let reach: Vec<&RobotPcOutput> = outputs
        .iter()
        .filter(|o| o.t_s >= from_s && o.phase == Some(Phase::Reach) && o.target_m.is_some())
        .collect();
    let reference: Vec<[f64; 3]> = reach.iter().filter_map(|o| o.target_m).collect();
    let actual: Vec<[f64; 3]> = reach.iter().map(|o| o.flange_m).collect();
    let tracking = tracking_error(&reference, &actual, config.fri.cycle_ms / 1e3, 0.1);
    Ok(ScriptedRun {
        grasp: last_grasp,
        tracking,
        stats: pc.stats(),
        fri: pc.fri_stats(),
        t2: pc.t2_stats(),
        outputs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_teleop::transport::fault::{FaultConfig, FaultSpec, FaultyLink};

    fn plain(addr: SocketAddr) -> Result<UdpSender, RobotPcError> {
        Ok(UdpSender::new(addr, DatagramLimit::new(T2CMD_LEN)?)?)
    }

    #[test]
    fn tracking_error_finds_a_known_lag() {
        let r: Vec<[f64; 3]> = (0..200)
            .map(|k| [(k as f64 * 0.05).sin(), 0.0, 0.0])
            .collect();
        let a: Vec<[f64; 3]> = (0..200)
            .map(|k| [((k as f64 - 7.0) * 0.05).sin(), 0.0, 0.0])
            .collect();
        let e = tracking_error(&r, &a, 0.005, 0.1).unwrap();
        assert!((e.lag_s - 0.035).abs() < 1e-12);
        assert!(e.rms_m < 1e-12);
        assert!(tracking_error(&r[..10], &a[..10], 0.005, 0.1).is_none());
    }

    #[test]
    fn the_scripted_power_reach_tracks_within_5_mm_and_closes_the_grasp() {
        let run = run_scripted(GraspType::Power, RobotPcConfig::default(), plain, |s| {
            s.stats().sent
        })
        .unwrap();
        assert_eq!(run.grasp, Some(GraspType::Power));
        let t = run.tracking.unwrap();
        assert!(t.rms_m <= 0.005, "{t:?}");
        assert!(t.lag_s <= 0.1, "{t:?}");
        assert_eq!(run.stats.refused, 0, "{:?}", run.stats);
        assert_eq!(run.fri.velocity_faults, 0);
        // The hand closed on the cylinder during the hold and opened on the release.
        let held = run
            .outputs
            .iter()
            .rfind(|o| o.phase == Some(Phase::Hold))
            .unwrap();
        assert!(held.hand.contacts.iter().filter(|c| **c).count() >= 4);
        let last = run.outputs.last().unwrap();
        assert!(last.hand.joints.iter().all(|q| q.abs() < 0.05));
        // The soft limits are never left.
        let soft = JointLimits::lwr_soft();
        assert!(run.outputs.iter().all(|o| soft.contains(&o.joints)));
    }

    #[test]
    fn a_lossy_camera_link_still_tracks_and_never_stops_the_arm_for_long() {
        let spec = FaultSpec {
            seed: 9,
            loss: 0.1,
            duplicate: 0.1,
            reorder: 0.1,
            reorder_hold_max_us: 50_000,
            delay: 0.1,
            delay_max_us: 30_000,
            corrupt: 0.0,
        };
        let run = run_scripted(
            GraspType::Power,
            RobotPcConfig::default(),
            |addr| {
                Ok(FaultyLink::new(
                    FaultConfig::new(spec).unwrap(),
                    plain(addr)?,
                ))
            },
            |l| l.sink().stats().sent,
        )
        .unwrap();
        assert_eq!(run.grasp, Some(GraspType::Power));
        assert!(run.t2.duplicate > 0 && run.t2.stale > 0, "{:?}", run.t2);
        let t = run.tracking.unwrap();
        assert!(t.rms_m <= 0.01, "{t:?}");
    }

    #[test]
    fn a_silent_camera_link_stops_the_arm_mid_reach_and_a_fresh_datagram_resumes() {
        let mut pc = RobotPc::new(RobotPcConfig::default(), Time::ZERO).unwrap();
        let mut sender = crate::t2cmd::T2Sender::new(plain(pc.t2_addr()).unwrap());
        let mut op = ScriptedOperator::new(GraspType::Power, 0.2).unwrap();
        let frame_ns = 1e9 / 30.0;
        let (mut t, mut frame) = (0u64, 0u64);
        // Silent from the middle of the wrist move for 1 s, then the script goes on.
        let silent = (script::MOVE_FROM + 40)..(script::MOVE_FROM + 70);
        let mut joints_at = Vec::new();
        while frame < script::MOVE_TO + 20 {
            let now = Time::from_nanos(t);
            let mut expect = 0;
            if t as f64 >= frame as f64 * frame_ns {
                let c = op.next_command().unwrap();
                if !silent.contains(&frame) {
                    sender.send(now, c).unwrap();
                    expect = 1;
                }
                frame += 1;
            }
            let o = pc.tick(now, expect).unwrap();
            joints_at.push((t, o.joints));
            t += 5_000_000;
        }
        assert_eq!(pc.stats().stops, 1, "{:?}", pc.stats());
        assert_eq!(pc.t2_stats().stops, 1);
        // From 0.3 s into the silence to its end the arm stands still.
        let from = (silent.start as f64 * frame_ns) as u64 + 300_000_000;
        let to = (silent.end as f64 * frame_ns) as u64;
        let still: Vec<&[f64; 7]> = joints_at
            .iter()
            .filter(|(t, _)| (from..to).contains(t))
            .map(|(_, q)| q)
            .collect();
        for q in &still {
            for (a, b) in q.iter().zip(still[0]) {
                assert!((a - b).abs() < 1e-6, "moved during the stop");
            }
        }
        // After the silence the arm moves again.
        let last = joints_at.last().unwrap().1;
        assert!(last.iter().zip(still[0]).any(|(a, b)| (a - b).abs() > 1e-3));
    }

    /// The arm angle instead of q3 = 0: the same scripted reach holds its targets within 5 mm
    /// after the lag, the grasp closes, the elbow sits at the asked angle (q3 away from zero)
    /// and the soft limits are never left; a bad angle is refused by name.
    #[test]
    fn the_arm_angle_redundancy_holds_the_targets_with_the_elbow_turned() {
        let ik =
            LwrIk::for_robot(&inhand_teleop::kin::Robot::by_name("kuka-lwr4").unwrap()).unwrap();
        // The home configuration (q3 = 0, the shoulder turned back) has its elbow at an arm
        // angle of pi; the elbow is turned 0.4 rad from there, the way that keeps q1 inside
        // its soft limit (the other way, -pi + 0.4, turns q1 past -160 deg near home).
        let home = ik.arm_angle(&RobotPcConfig::default().home).unwrap();
        assert!(home.abs() > 3.1, "home arm angle {home}");
        let psi = std::f64::consts::PI - 0.4;
        let config = RobotPcConfig {
            redundancy: Redundancy::ArmAngle(psi),
            ..RobotPcConfig::default()
        };
        let run = run_scripted(GraspType::Power, config, plain, |s| s.stats().sent).unwrap();
        assert_eq!(run.grasp, Some(GraspType::Power));
        let t = run.tracking.unwrap();
        assert!(t.rms_m <= 0.005 && t.lag_s <= 0.1, "{t:?}");
        assert_eq!(run.stats.refused, 0, "{:?}", run.stats);
        assert_eq!(run.fri.velocity_faults, 0);
        let soft = JointLimits::lwr_soft();
        assert!(run.outputs.iter().all(|o| soft.contains(&o.joints)));
        // Once settled in the reach, the measured configuration has the asked arm angle.
        let settled = run
            .outputs
            .iter()
            .rfind(|o| o.phase == Some(Phase::Reach))
            .unwrap();
        assert!(settled.joints[2].abs() > 0.1, "{:?}", settled.joints);
        let a = ik.arm_angle(&settled.joints).unwrap();
        assert!((a - psi).abs() < 0.02, "arm angle {a} for {psi}");
        for bad in [f64::NAN, 4.0] {
            let config = RobotPcConfig {
                redundancy: Redundancy::ArmAngle(bad),
                ..RobotPcConfig::default()
            };
            assert!(matches!(
                RobotPc::new(config, Time::ZERO),
                Err(RobotPcError::Ik(IkError::BadSetting {
                    field: "arm_angle",
                    ..
                }))
            ));
        }
    }
}
