//! An FRI-like UDP loop between the robot PC and a simulated KUKA LWR 4+ (arm-and-hand paper,
//! Sec. III: the LWR "communicates with a remote PC through the Fast Research Interface (FRI)
//! Library ... via UDP"; `docs/teleop/lwr.md` section 7.4). KUKA's byte layout is
//! proprietary, so this is a layout of our own with FRI's semantics: the robot sends a
//! measurement every cycle, the remote must answer each with a command reflecting its number,
//! the robot grades the link (PERFECT, GOOD, UNACCEPTABLE, BAD) from the answers it missed,
//! follows commands only in COMMAND mode, which needs GOOD or better, and falls back to
//! MONITOR (holding its position) when the link degrades or a command asks for a joint step
//! faster than its limits. The remote must then re-arm explicitly.
//!
//! Measurement, robot to remote, 144 bytes little-endian: magic `b"FM"`, version 1, state (0
//! MONITOR, 1 COMMAND), sequence u32, reflected command sequence u32, time u64 ns, quality
//! (0 BAD .. 3 PERFECT), flags (bit 0: the last drop to MONITOR was a velocity fault), 2
//! reserved bytes, cycle time u32 us, measured joints 7 f64 (rad), commanded joints 7 f64,
//! CRC-32 of the rest.
//!
//! Command, remote to robot, 72 bytes: magic `b"FC"`, version 1, flags (bit 0: asks for
//! COMMAND mode), sequence u32, reflected measurement sequence u32, joints 7 f64, CRC-32.
//!
//! [`LwrPlant`] is the simulated arm: kinematic, each joint following its setpoint through a
//! first-order servo lag under its velocity limit.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::time::Duration;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::udp::{Datagram, DatagramLimit, UdpError, UdpReceiver, UdpSender};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::t2cmd::DatagramOut;

pub const MSR_LEN: usize = 144;
pub const CMD_LEN: usize = 72;
/// KUKA's default FRI port on the remote PC, kept as ours.
pub const DEFAULT_PORT: u16 = 49938;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum FriError {
    #[error("{what} of {len} bytes is not {expected} bytes long")]
    Length {
        what: &'static str,
        len: usize,
        expected: usize,
    },
    #[error("{what} magic {found:02x?} is wrong")]
    Magic { what: &'static str, found: [u8; 2] },
    #[error("{what} version {found} is not 1")]
    Version { what: &'static str, found: u8 },
    #[error("{what} CRC-32 {found:#010x} does not match the computed {computed:#010x}")]
    Crc {
        what: &'static str,
        found: u32,
        computed: u32,
    },
    #[error("{what} field {field} = {value} has no meaning")]
    BadValue {
        what: &'static str,
        field: &'static str,
        value: u8,
    },
    #[error("{what} joint {joint} = {value} is not finite")]
    NonFinite {
        what: &'static str,
        joint: usize,
        value: f64,
    },
    #[error("FRI setting {field} = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("FRI link: {0}")]
    Udp(String),
}

impl From<UdpError> for FriError {
    fn from(e: UdpError) -> Self {
        FriError::Udp(e.to_string())
    }
}

/// The robot's interface state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FriState {
    /// The robot sends measurements and holds its position.
    Monitor,
    /// The robot follows the commanded joints.
    Command,
}

/// The link quality the robot grades.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    Bad,
    Unacceptable,
    Good,
    Perfect,
}

impl Quality {
    fn byte(self) -> u8 {
        self as u8
    }

    fn from_byte(b: u8) -> Option<Self> {
        [
            Quality::Bad,
            Quality::Unacceptable,
            Quality::Good,
            Quality::Perfect,
        ]
        .get(usize::from(b))
        .copied()
    }
}

/// A measurement packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub seq: u32,
    /// The sequence of the last command the robot took.
    pub reflected: u32,
    pub t_ns: u64,
    pub state: FriState,
    pub quality: Quality,
    /// The last drop to MONITOR was a velocity fault.
    pub velocity_fault: bool,
    pub cycle_us: u32,
    pub measured: [f64; 7],
    pub commanded: [f64; 7],
}

/// A command packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FriCommand {
    pub seq: u32,
    /// The measurement this answers.
    pub reflected: u32,
    /// Asks the robot to enter (or stay in) COMMAND mode.
    pub arm: bool,
    pub joints: [f64; 7],
}

fn put_joints(b: &mut [u8], at: usize, q: &[f64; 7]) {
    for (i, v) in q.iter().enumerate() {
        b[at + 8 * i..at + 8 * i + 8].copy_from_slice(&v.to_le_bytes());
    }
}

fn get_joints(what: &'static str, b: &[u8], at: usize) -> Result<[f64; 7], FriError> {
    let mut q = [0.0; 7];
    for (joint, v) in q.iter_mut().enumerate() {
        let mut raw = [0u8; 8];
        raw.copy_from_slice(&b[at + 8 * joint..at + 8 * joint + 8]);
        *v = f64::from_le_bytes(raw);
        if !v.is_finite() {
            return Err(FriError::NonFinite {
                what,
                joint,
                value: *v,
            });
        }
    }
    Ok(q)
}

fn check_joints(what: &'static str, q: &[f64; 7]) -> Result<(), FriError> {
    match q.iter().position(|v| !v.is_finite()) {
        Some(joint) => Err(FriError::NonFinite {
            what,
            joint,
            value: q[joint],
        }),
        None => Ok(()),
    }
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn frame<'a, const N: usize>(
    what: &'static str,
    magic: &[u8; 2],
    bytes: &'a [u8],
) -> Result<&'a [u8; N], FriError> {
    let b: &[u8; N] = bytes.try_into().map_err(|_| FriError::Length {
        what,
        len: bytes.len(),
        expected: N,
    })?;
    if &b[0..2] != magic {
        return Err(FriError::Magic {
            what,
            found: [b[0], b[1]],
        });
    }
    let found = u32_at(b, N - 4);
    let computed = crc32fast::hash(&b[..N - 4]);
    if found != computed {
        return Err(FriError::Crc {
            what,
            found,
            computed,
        });
    }
    if b[2] != 1 {
        return Err(FriError::Version { what, found: b[2] });
    }
    Ok(b)
}

impl Measurement {
    pub fn encode(&self) -> Result<[u8; MSR_LEN], FriError> {
        check_joints("measurement", &self.measured)?;
        check_joints("measurement", &self.commanded)?;
        let mut b = [0u8; MSR_LEN];
        b[0..2].copy_from_slice(b"FM");
        b[2] = 1;
        b[3] = match self.state {
            FriState::Monitor => 0,
            FriState::Command => 1,
        };
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..12].copy_from_slice(&self.reflected.to_le_bytes());
        b[12..20].copy_from_slice(&self.t_ns.to_le_bytes());
        b[20] = self.quality.byte();
        b[21] = u8::from(self.velocity_fault);
        b[24..28].copy_from_slice(&self.cycle_us.to_le_bytes());
        put_joints(&mut b, 28, &self.measured);
        put_joints(&mut b, 84, &self.commanded);
        let crc = crc32fast::hash(&b[..MSR_LEN - 4]);
        b[MSR_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
        Ok(b)
    }

    pub fn decode(bytes: &[u8]) -> Result<Self, FriError> {
        const W: &str = "measurement";
        let b = frame::<MSR_LEN>(W, b"FM", bytes)?;
        let state = match b[3] {
            0 => FriState::Monitor,
            1 => FriState::Command,
            value => {
                return Err(FriError::BadValue {
                    what: W,
                    field: "state",
                    value,
                });
            }
        };
        let quality = Quality::from_byte(b[20]).ok_or(FriError::BadValue {
            what: W,
            field: "quality",
            value: b[20],
        })?;
        for (field, at, max) in [("flags", 21, 1), ("reserved", 22, 0), ("reserved", 23, 0)] {
            if b[at] > max {
                return Err(FriError::BadValue {
                    what: W,
                    field,
                    value: b[at],
                });
            }
        }
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[12..20]);
        Ok(Measurement {
            seq: u32_at(b, 4),
            reflected: u32_at(b, 8),
            t_ns: u64::from_le_bytes(t),
            state,
            quality,
            velocity_fault: b[21] == 1,
            cycle_us: u32_at(b, 24),
            measured: get_joints(W, b, 28)?,
            commanded: get_joints(W, b, 84)?,
        })
    }
}

impl FriCommand {
    pub fn encode(&self) -> Result<[u8; CMD_LEN], FriError> {
        check_joints("command", &self.joints)?;
        let mut b = [0u8; CMD_LEN];
        b[0..2].copy_from_slice(b"FC");
        b[2] = 1;
        b[3] = u8::from(self.arm);
        b[4..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..12].copy_from_slice(&self.reflected.to_le_bytes());
        put_joints(&mut b, 12, &self.joints);
        let crc = crc32fast::hash(&b[..CMD_LEN - 4]);
        b[CMD_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
        Ok(b)
    }

    pub fn decode(bytes: &[u8]) -> Result<Self, FriError> {
        const W: &str = "command";
        let b = frame::<CMD_LEN>(W, b"FC", bytes)?;
        if b[3] > 1 {
            return Err(FriError::BadValue {
                what: W,
                field: "flags",
                value: b[3],
            });
        }
        Ok(FriCommand {
            seq: u32_at(b, 4),
            reflected: u32_at(b, 8),
            arm: b[3] == 1,
            joints: get_joints(W, b, 12)?,
        })
    }
}

/// The simulated arm's and interface's settings, as written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FriConfig {
    pub cycle_ms: f64,
    /// The servo's time constant (s).
    pub servo_tau_s: f64,
    /// Per joint, rad/s.
    pub velocity_limits: [f64; 7],
    /// Cycles over which the quality is graded.
    pub window: u32,
    /// Missed answers in the window for GOOD (at most), UNACCEPTABLE (at most); more is BAD.
    /// None missed is PERFECT.
    pub good_misses: u32,
    pub unacceptable_misses: u32,
    /// How near the measured joints a command must be to enter COMMAND mode (rad).
    pub arm_tolerance_rad: f64,
}

impl Default for FriConfig {
    /// 5 ms cycles; tau 20 ms; the LWR's joint speeds; over 20 cycles (100 ms) one miss is
    /// GOOD, two or three UNACCEPTABLE, more BAD; arming within 1 mrad.
    fn default() -> Self {
        FriConfig {
            cycle_ms: 5.0,
            servo_tau_s: 0.02,
            velocity_limits: [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0].map(f64::to_radians),
            window: 20,
            good_misses: 1,
            unacceptable_misses: 3,
            arm_tolerance_rad: 1e-3,
        }
    }
}

/// A checked [`FriConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FriSettings {
    cycle: Duration,
    config: FriConfig,
}

impl FriConfig {
    pub fn validate(self) -> Result<FriSettings, FriError> {
        let bad = |field, value, reason| FriError::Setting {
            field,
            value,
            reason,
        };
        if !(self.cycle_ms.is_finite() && (1.0..=100.0).contains(&self.cycle_ms)) {
            return Err(bad("cycle_ms", self.cycle_ms, "must be in [1, 100] ms"));
        }
        if !(self.servo_tau_s.is_finite() && self.servo_tau_s > 0.0 && self.servo_tau_s < 1.0) {
            return Err(bad("servo_tau_s", self.servo_tau_s, "must be in (0, 1) s"));
        }
        if let Some(v) = self
            .velocity_limits
            .iter()
            .find(|v| !(v.is_finite() && **v > 0.0))
        {
            return Err(bad("velocity_limits", *v, "must be positive"));
        }
        if self.window == 0 || self.window > 10_000 {
            return Err(bad(
                "window",
                f64::from(self.window),
                "must be in 1..=10000",
            ));
        }
        if self.good_misses > self.unacceptable_misses || self.unacceptable_misses >= self.window {
            return Err(bad(
                "unacceptable_misses",
                f64::from(self.unacceptable_misses),
                "needs good_misses <= unacceptable_misses < window",
            ));
        }
        if !(self.arm_tolerance_rad.is_finite() && self.arm_tolerance_rad > 0.0) {
            return Err(bad(
                "arm_tolerance_rad",
                self.arm_tolerance_rad,
                "must be positive",
            ));
        }
        Ok(FriSettings {
            cycle: Duration::from_secs_f64(self.cycle_ms / 1e3),
            config: self,
        })
    }
}

impl FriSettings {
    pub fn cycle(&self) -> Duration {
        self.cycle
    }

    pub fn config(&self) -> &FriConfig {
        &self.config
    }
}

/// The simulated arm: per joint `dq/dt = clamp((q_set - q) / tau, +-v_max)`, integrated in
/// sub-steps of at most 1 ms.
#[derive(Debug, Clone, PartialEq)]
pub struct LwrPlant {
    tau: f64,
    vmax: [f64; 7],
    q: [f64; 7],
}

impl LwrPlant {
    pub fn new(settings: &FriSettings, q: [f64; 7]) -> Self {
        LwrPlant {
            tau: settings.config.servo_tau_s,
            vmax: settings.config.velocity_limits,
            q,
        }
    }

    /// Follows `setpoint` for `dt` seconds.
    pub fn step(&mut self, setpoint: &[f64; 7], dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let n = (dt / 1e-3).ceil().max(1.0);
        let h = dt / n;
        for _ in 0..n as u64 {
            for ((q, set), vmax) in self.q.iter_mut().zip(setpoint).zip(&self.vmax) {
                let v = ((set - *q) / self.tau).clamp(-vmax, *vmax);
                *q += v * h;
            }
        }
    }

    pub fn joints(&self) -> &[f64; 7] {
        &self.q
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FriRobotStats {
    pub cycles: u64,
    /// Cycles whose measurement got no answer in time.
    pub misses: u64,
    pub commands: u64,
    pub bad_packets: u64,
    /// Answers to an older measurement, or repeated ones.
    pub late_or_repeated: u64,
    pub arms: u64,
    /// Drops to MONITOR because the quality fell below GOOD.
    pub quality_drops: u64,
    pub velocity_faults: u64,
}

/// The robot side of the interface, no I/O: [`FriRobot::receive`] each datagram,
/// [`FriRobot::cycle`] once per cycle time.
#[derive(Debug, Clone)]
pub struct FriRobot {
    settings: FriSettings,
    plant: LwrPlant,
    state: FriState,
    quality: Quality,
    setpoint: [f64; 7],
    seq: u32,
    /// The answer to the measurement `seq - 1` (the last one sent), if it came.
    answer: Option<FriCommand>,
    reflected: u32,
    sent_any: bool,
    window: VecDeque<bool>,
    velocity_fault: bool,
    last_cycle: Option<Time>,
    stats: FriRobotStats,
}

impl FriRobot {
    /// At rest at `q`, in MONITOR.
    pub fn new(settings: FriSettings, q: [f64; 7]) -> Self {
        FriRobot {
            plant: LwrPlant::new(&settings, q),
            settings,
            state: FriState::Monitor,
            quality: Quality::Perfect,
            setpoint: q,
            seq: 0,
            answer: None,
            reflected: 0,
            sent_any: false,
            window: VecDeque::new(),
            velocity_fault: false,
            last_cycle: None,
            stats: FriRobotStats::default(),
        }
    }

    /// One datagram from the remote. Only an answer to the last measurement counts; the
    /// first answer wins.
    pub fn receive(&mut self, bytes: &[u8]) {
        let Ok(cmd) = FriCommand::decode(bytes) else {
            self.stats.bad_packets += 1;
            return;
        };
        let expected = self.seq.wrapping_sub(1);
        if !self.sent_any || cmd.reflected != expected || self.answer.is_some() {
            self.stats.late_or_repeated += 1;
            return;
        }
        self.answer = Some(cmd);
    }

    fn misses(&self) -> u32 {
        self.window.iter().filter(|answered| !**answered).count() as u32
    }

    fn grade(&self) -> Quality {
        let c = &self.settings.config;
        match self.misses() {
            0 => Quality::Perfect,
            m if m <= c.good_misses => Quality::Good,
            m if m <= c.unacceptable_misses => Quality::Unacceptable,
            _ => Quality::Bad,
        }
    }

    fn enter_monitor(&mut self) {
        self.state = FriState::Monitor;
        self.setpoint = *self.plant.joints();
    }

    /// Ends the cycle of the last measurement (its answer, the quality, the mode), runs the
    /// plant to `now` and returns the next measurement.
    pub fn cycle(&mut self, now: Time) -> Measurement {
        let c = self.settings.config;
        if self.sent_any {
            let answer = self.answer.take();
            self.window.push_back(answer.is_some());
            while self.window.len() > c.window as usize {
                self.window.pop_front();
            }
            match answer {
                None => self.stats.misses += 1,
                Some(cmd) => {
                    self.stats.commands += 1;
                    self.reflected = cmd.seq;
                    let dt = self.settings.cycle.as_secs_f64();
                    match self.state {
                        FriState::Command => {
                            let too_fast = (0..7).any(|j| {
                                (cmd.joints[j] - self.setpoint[j]).abs()
                                    > c.velocity_limits[j] * dt * (1.0 + 1e-6) + 1e-12
                            });
                            if too_fast {
                                self.stats.velocity_faults += 1;
                                self.velocity_fault = true;
                                self.enter_monitor();
                            } else if cmd.arm {
                                self.setpoint = cmd.joints;
                            } else {
                                self.enter_monitor();
                            }
                        }
                        FriState::Monitor => {
                            let near = (0..7).all(|j| {
                                (cmd.joints[j] - self.plant.joints()[j]).abs()
                                    <= c.arm_tolerance_rad
                            });
                            if cmd.arm && near && self.grade() >= Quality::Good {
                                self.stats.arms += 1;
                                self.velocity_fault = false;
                                self.state = FriState::Command;
                                self.setpoint = cmd.joints;
                            }
                        }
                    }
                }
            }
        }
        self.quality = self.grade();
        if self.state == FriState::Command && self.quality < Quality::Good {
            self.stats.quality_drops += 1;
            self.enter_monitor();
        }
        let dt = self
            .last_cycle
            .map_or(0.0, |t| now.saturating_since(t).as_secs_f64());
        self.last_cycle = Some(now);
        self.plant.step(&self.setpoint, dt);
        self.stats.cycles += 1;
        let m = Measurement {
            seq: self.seq,
            reflected: self.reflected,
            t_ns: now.as_nanos(),
            state: self.state,
            quality: self.quality,
            velocity_fault: self.velocity_fault,
            cycle_us: u32::try_from(self.settings.cycle.as_micros()).unwrap_or(u32::MAX),
            measured: *self.plant.joints(),
            commanded: self.setpoint,
        };
        self.seq = self.seq.wrapping_add(1);
        self.sent_any = true;
        m
    }

    pub fn state(&self) -> FriState {
        self.state
    }

    pub fn quality(&self) -> Quality {
        self.quality
    }

    pub fn joints(&self) -> &[f64; 7] {
        self.plant.joints()
    }

    pub fn stats(&self) -> FriRobotStats {
        self.stats
    }

    pub fn settings(&self) -> &FriSettings {
        &self.settings
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FriRemoteStats {
    pub measurements: u64,
    pub bad_packets: u64,
    pub answers: u64,
    /// COMMAND -> MONITOR changes seen.
    pub drops_seen: u64,
    pub rearms: u64,
}

/// What the remote's logic decided for one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteAnswer {
    pub command: FriCommand,
    /// The robot is in COMMAND mode and takes setpoints.
    pub streaming: bool,
}

/// The remote side of the interface, no I/O: one answer per measurement. In COMMAND mode it
/// streams the caller's setpoint; after a drop to MONITOR it answers with the measured joints
/// and no arm request (keeping the link graded) until [`FriRemote::rearm`] is called, then
/// asks for COMMAND mode at the measured joints, so the switch does not jump.
#[derive(Debug, Clone, Default)]
pub struct FriRemote {
    seq: u32,
    armed: bool,
    last_state: Option<FriState>,
    stats: FriRemoteStats,
}

impl FriRemote {
    /// A remote that asks for COMMAND mode from the first measurement.
    pub fn new() -> Self {
        FriRemote {
            armed: true,
            ..FriRemote::default()
        }
    }

    /// Ask for COMMAND mode again after a drop.
    pub fn rearm(&mut self) {
        if !self.armed {
            self.stats.rearms += 1;
        }
        self.armed = true;
    }

    /// Whether the remote waits for [`FriRemote::rearm`].
    pub fn needs_rearm(&self) -> bool {
        !self.armed
    }

    /// The answer to `m`; `setpoint` is used only while the robot is in COMMAND mode.
    pub fn answer(&mut self, m: &Measurement, setpoint: &[f64; 7]) -> RemoteAnswer {
        self.stats.measurements += 1;
        if self.last_state == Some(FriState::Command) && m.state == FriState::Monitor {
            self.stats.drops_seen += 1;
            self.armed = false;
        }
        self.last_state = Some(m.state);
        let streaming = m.state == FriState::Command && self.armed;
        let joints = if streaming { *setpoint } else { m.measured };
        let command = FriCommand {
            seq: self.seq,
            reflected: m.seq,
            arm: self.armed,
            joints,
        };
        self.seq = self.seq.wrapping_add(1);
        self.stats.answers += 1;
        RemoteAnswer { command, streaming }
    }

    pub fn stats(&self) -> FriRemoteStats {
        self.stats
    }

    pub fn count_bad_packet(&mut self) {
        self.stats.bad_packets += 1;
    }
}

/// Takes datagrams from `rx` into `on` until `expect` came or `wall` passed (loopback delivery
/// is quick but not instant); returns how many came.
pub fn receive_expected(
    rx: &mut UdpReceiver,
    buf: &mut Vec<u8>,
    expect: usize,
    wall: Duration,
    mut on: impl FnMut(Datagram<'_>),
) -> Result<usize, UdpError> {
    let deadline = std::time::Instant::now() + wall;
    let mut got = 0;
    loop {
        while let Some(from) = rx.try_recv_from(buf)? {
            got += 1;
            on(Datagram {
                from,
                to: rx.local_addr(),
                bytes: buf,
            });
        }
        if got >= expect || std::time::Instant::now() >= deadline {
            return Ok(got);
        }
        std::thread::sleep(Duration::from_micros(50));
    }
}

/// The simulated LWR behind a loopback UDP port: sends each measurement to the remote's port
/// and takes its commands.
#[derive(Debug)]
pub struct FriSim<O> {
    robot: FriRobot,
    rx: UdpReceiver,
    out: O,
    buf: Vec<u8>,
    next_cycle: Option<Time>,
}

impl<O: DatagramOut> FriSim<O> {
    /// The robot on `rx` (see [`bind`]), measurements to `out`.
    pub fn new(rx: UdpReceiver, robot: FriRobot, out: O) -> Result<Self, FriError> {
        Ok(FriSim {
            robot,
            rx,
            out,
            buf: Vec::new(),
            next_cycle: None,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.rx.local_addr()
    }

    /// Takes the commands that came (waiting up to `wall` for `expect` of them), and when a
    /// cycle is due, ends it and sends the next measurement; returns it.
    pub fn tick(
        &mut self,
        now: Time,
        expect: usize,
        wall: Duration,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<Option<Measurement>, FriError> {
        let robot = &mut self.robot;
        receive_expected(&mut self.rx, &mut self.buf, expect, wall, |d| {
            tap(now, d);
            robot.receive(d.bytes)
        })?;
        if self.next_cycle.is_some_and(|t| now < t) {
            return Ok(None);
        }
        let cycle = self.robot.settings.cycle;
        self.next_cycle = Some(self.next_cycle.unwrap_or(now).saturating_add(cycle));
        let m = self.robot.cycle(now);
        self.out.send_at(now, &m.encode()?)?;
        Ok(Some(m))
    }

    pub fn robot(&self) -> &FriRobot {
        &self.robot
    }

    pub fn out_mut(&mut self) -> &mut O {
        &mut self.out
    }
}

/// The remote on a loopback UDP port, answering the robot through `out` (the core's sender,
/// or its fault injector in front of one).
#[derive(Debug)]
pub struct FriLink<O> {
    remote: FriRemote,
    rx: UdpReceiver,
    out: O,
    buf: Vec<u8>,
    last: Option<Measurement>,
}

impl<O: DatagramOut> FriLink<O> {
    /// The remote on `rx` (see [`bind`]), commands to `out`.
    pub fn new(rx: UdpReceiver, out: O) -> Result<Self, FriError> {
        Ok(FriLink {
            remote: FriRemote::new(),
            rx,
            out,
            buf: Vec::new(),
            last: None,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.rx.local_addr()
    }

    /// Takes the measurements that came (waiting up to `wall` for `expect`), keeps the newest
    /// and answers it with `setpoint`; returns the answer, or `None` when no measurement came.
    pub fn tick(
        &mut self,
        now: Time,
        setpoint: &[f64; 7],
        expect: usize,
        wall: Duration,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<Option<(Measurement, RemoteAnswer)>, FriError> {
        let mut newest: Option<Measurement> = None;
        let mut bad = 0;
        receive_expected(&mut self.rx, &mut self.buf, expect, wall, |d| {
            tap(now, d);
            match Measurement::decode(d.bytes) {
                Ok(m) if newest.is_none_or(|n| m.seq > n.seq) => newest = Some(m),
                Ok(_) => {}
                Err(_) => bad += 1,
            }
        })?;
        for _ in 0..bad {
            self.remote.count_bad_packet();
        }
        let Some(m) = newest else {
            return Ok(None);
        };
        self.last = Some(m);
        let a = self.remote.answer(&m, setpoint);
        self.out.send_at(now, &a.command.encode()?)?;
        Ok(Some((m, a)))
    }

    pub fn remote(&self) -> &FriRemote {
        &self.remote
    }

    pub fn remote_mut(&mut self) -> &mut FriRemote {
        &mut self.remote
    }

    pub fn last(&self) -> Option<&Measurement> {
        self.last.as_ref()
    }

    pub fn out_mut(&mut self) -> &mut O {
        &mut self.out
    }
}

/// A receiver for either side on a loopback address (port 0 picks one); datagrams up to four
/// measurements long reach the decoders, which refuse what is not theirs.
pub fn bind(addr: SocketAddr) -> Result<UdpReceiver, FriError> {
    Ok(UdpReceiver::bind(addr, DatagramLimit::new(MSR_LEN * 4)?)?)
}

/// The core's sender to `peer` (loopback).
pub fn sender(peer: SocketAddr) -> Result<UdpSender, FriError> {
    Ok(UdpSender::new(peer, DatagramLimit::new(MSR_LEN)?)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_teleop::clock::{Clock, SimClock};
    use inhand_teleop::transport::fault::{FaultConfig, FaultSpec, FaultyLink};
    use proptest::prelude::*;

    fn settings() -> FriSettings {
        FriConfig::default().validate().unwrap()
    }

    #[test]
    fn packets_round_trip_and_refuse_bad_bytes() {
        let m = Measurement {
            seq: 9,
            reflected: 4,
            t_ns: 123,
            state: FriState::Command,
            quality: Quality::Good,
            velocity_fault: false,
            cycle_us: 5000,
            measured: [0.1, 0.2, 0.0, -0.4, 0.5, 0.6, 0.7],
            commanded: [0.0; 7],
        };
        let b = m.encode().unwrap();
        assert_eq!(&b[0..3], b"FM\x01");
        assert_eq!(Measurement::decode(&b).unwrap(), m);
        let c = FriCommand {
            seq: 3,
            reflected: 9,
            arm: true,
            joints: [0.3; 7],
        };
        let cb = c.encode().unwrap();
        assert_eq!(FriCommand::decode(&cb).unwrap(), c);
        assert!(matches!(
            FriCommand::decode(&b),
            Err(FriError::Length { .. })
        ));
        let mut x = cb;
        x[20] ^= 4;
        assert!(matches!(FriCommand::decode(&x), Err(FriError::Crc { .. })));
        let mut bad = c;
        bad.joints[2] = f64::NAN;
        assert!(matches!(
            bad.encode(),
            Err(FriError::NonFinite { joint: 2, .. })
        ));
    }

    proptest! {
        #[test]
        fn decoders_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = Measurement::decode(&bytes);
            let _ = FriCommand::decode(&bytes);
        }
    }

    #[test]
    fn the_plant_lags_and_keeps_its_velocity_limits() {
        let s = settings();
        let mut p = LwrPlant::new(&s, [0.0; 7]);
        p.step(&[1.0; 7], 0.005);
        for (j, q) in p.joints().iter().enumerate() {
            assert!(*q <= s.config().velocity_limits[j] * 0.005 + 1e-12);
        }
        let mut p = LwrPlant::new(&s, [0.0; 7]);
        p.step(&[0.001; 7], 0.02);
        // One time constant: 1 - 1/e of a small step (no velocity limit binds).
        assert!((p.joints()[0] / 0.001 - (1.0 - (-1f64).exp())).abs() < 0.01);
    }

    /// A robot and remote in memory, `n` cycles; `answer(k)` says whether cycle k's answer is
    /// delivered.
    fn run(
        robot: &mut FriRobot,
        remote: &mut FriRemote,
        n: u64,
        start: u64,
        setpoint: impl Fn(u64) -> [f64; 7],
        answer: impl Fn(u64) -> bool,
    ) -> Vec<Measurement> {
        let mut out = Vec::new();
        for k in start..start + n {
            let m = robot.cycle(Time::from_micros(5000 * k));
            let a = remote.answer(&m, &setpoint(k));
            if answer(k) {
                robot.receive(&a.command.encode().unwrap());
            }
            out.push(m);
        }
        out
    }

    #[test]
    fn arms_follows_a_setpoint_and_survives_one_missed_cycle() {
        let mut robot = FriRobot::new(settings(), [0.0; 7]);
        let mut remote = FriRemote::new();
        let ramp = |k: u64| [0.002 * (k - 10) as f64; 7];
        let ms = run(&mut robot, &mut remote, 10, 0, |_| [0.0; 7], |_| true);
        assert_eq!(ms.last().unwrap().state, FriState::Command);
        // One injected miss: GOOD, still COMMAND, the setpoint held for that cycle.
        let ms = run(&mut robot, &mut remote, 30, 10, ramp, |k| k != 20);
        assert!(ms.iter().all(|m| m.state == FriState::Command));
        assert!(ms.iter().any(|m| m.quality == Quality::Good));
        assert_eq!(robot.stats().misses, 1);
        let held = ms.iter().find(|m| m.seq == 21).unwrap();
        let before = ms.iter().find(|m| m.seq == 20).unwrap();
        assert_eq!(held.commanded, before.commanded);
        assert_eq!(robot.stats().quality_drops, 0);
    }

    #[test]
    fn two_misses_drop_to_monitor_and_the_remote_must_rearm() {
        let mut robot = FriRobot::new(settings(), [0.0; 7]);
        let mut remote = FriRemote::new();
        run(&mut robot, &mut remote, 10, 0, |_| [0.0; 7], |_| true);
        let ms = run(
            &mut robot,
            &mut remote,
            10,
            10,
            |_| [0.0; 7],
            |k| k != 12 && k != 14,
        );
        assert!(ms.iter().any(|m| m.state == FriState::Monitor));
        assert_eq!(robot.stats().quality_drops, 1);
        assert!(remote.needs_rearm());
        // The link is perfect again, but without a re-arm the robot stays in MONITOR.
        let ms = run(&mut robot, &mut remote, 40, 20, |_| [0.5; 7], |_| true);
        assert!(ms.iter().all(|m| m.state == FriState::Monitor));
        assert_eq!(robot.joints(), &[0.0; 7]);
        remote.rearm();
        let ms = run(&mut robot, &mut remote, 3, 60, |_| [0.0; 7], |_| true);
        assert_eq!(ms.last().unwrap().state, FriState::Command);
        assert_eq!(robot.stats().arms, 2);
    }

    #[test]
    fn a_step_faster_than_the_limits_is_a_velocity_fault() {
        let mut robot = FriRobot::new(settings(), [0.0; 7]);
        let mut remote = FriRemote::new();
        run(&mut robot, &mut remote, 5, 0, |_| [0.0; 7], |_| true);
        // 0.1 rad in 5 ms is 20 rad/s.
        let ms = run(&mut robot, &mut remote, 3, 5, |_| [0.1; 7], |_| true);
        let m = ms.last().unwrap();
        assert_eq!(m.state, FriState::Monitor);
        assert!(m.velocity_fault);
        assert_eq!(robot.stats().velocity_faults, 1);
        assert!(robot.joints().iter().all(|q| q.abs() < 1e-12));
    }

    #[test]
    fn over_loopback_udp_with_a_dropped_answer() {
        let clock = SimClock::new(Time::ZERO);
        let wall = Duration::from_millis(200);
        // The remote binds first, the robot sends to it; the remote answers through a link
        // that loses 3 % of the commands.
        let remote_rx = bind(([127, 0, 0, 1], 0).into()).unwrap();
        let robot_rx = bind(([127, 0, 0, 1], 0).into()).unwrap();
        let (remote_addr, robot_addr) = (remote_rx.local_addr(), robot_rx.local_addr());
        let robot = FriRobot::new(settings(), [0.0; 7]);
        let mut sim = FriSim::new(robot_rx, robot, sender(remote_addr).unwrap()).unwrap();
        let lossy = FaultyLink::new(
            FaultConfig::new(FaultSpec {
                seed: 2,
                loss: 0.03,
                ..FaultSpec::default()
            })
            .unwrap(),
            sender(robot_addr).unwrap(),
        );
        let mut link = FriLink::new(remote_rx, lossy).unwrap();
        let mut sent_before = 0;
        let target = [0.3, -0.2, 0.0, 0.5, 0.1, -0.3, 0.2];
        let mut interp = crate::mapping::JointInterpolator::new(
            crate::mapping::InterpolatorConfig::default()
                .validate()
                .unwrap(),
            [0.0; 7],
        );
        interp.set_target(target);
        for _ in 0..400 {
            let now = clock.now();
            let delivered = link.out_mut().sink().stats().sent - sent_before;
            sent_before = link.out_mut().sink().stats().sent;
            sim.tick(now, delivered as usize, wall, &mut |_, _| ())
                .unwrap();
            let m_state = link.last().map(|m| m.state);
            let setpoint = if m_state == Some(FriState::Command) {
                interp.tick()
            } else {
                *interp.setpoint()
            };
            link.tick(now, &setpoint, 1, wall, &mut |_, _| ()).unwrap();
            if link.remote().needs_rearm() {
                interp.reset(link.last().unwrap().measured);
                interp.set_target(target);
                link.remote_mut().rearm();
            }
            clock.advance(Duration::from_millis(5));
        }
        let s = sim.robot().stats();
        assert!(s.misses > 0, "{s:?}");
        assert_eq!(s.bad_packets, 0);
        for (q, t) in sim.robot().joints().iter().zip(target) {
            assert!((q - t).abs() < 1e-3, "{:?}", sim.robot().joints());
        }
    }
}
