//! The arm and the wheeled base of the run (docs/teleop/go1.md section 1): the myCobot 280
//! behind the Raspberry Pi's UDP relay (the quadruped-with-arm paper's "two UDP services",
//! Sec. 4.3) and the AgileX LIMO in Mecanum mode (Sec. 4.1), each on a serial port that is a
//! simulated robot on a pseudo-terminal or a real device by path.
//!
//! [`ArmLink`]: each frame of an arm state, the IK's joints go out as an [`ArmCommand`] in the
//! core's envelope over UDP (127.0.0.1) to the [`MyCobotRelay`], which writes `SEND_ANGLES` on
//! the serial port; a pinch or release goes out as a gripper command. Every half second the
//! relay asks the arm for its angles (`GET_ANGLES`), so the run reports what the arm says it
//! did. [`LimoLink`]: the base velocity the Go1 gets is streamed to the LIMO as its Mecanum
//! motion frames by the host driver. Neither blocks: both are ticked with the Go1's 2 ms link.

use std::net::SocketAddr;
use std::time::Duration;

use inhand_teleop::clock::{Clock, Time};
use inhand_teleop::transport::envelope::ReceiveStats;
use inhand_teleop::transport::serial::{
    LinkState, Opener, PortPath, SerialConfig, SerialConfigError, SerialSpec, SerialStats,
};
use inhand_teleop::transport::udp::Datagram;
use serde::Serialize;
use serialport::{SerialPort, TTYPort};

use crate::limo::driver::{LimoDriver, LimoFeedback};
use crate::limo::sim::{LimoBase, LimoConfig, LimoParams, LimoPose, LimoSim, LimoStats};
use crate::limo::{LimoError, LimoParserStats, MotionCommand};
use crate::mycobot::relay::{ArmCommand, MyCobotRelay, PortOnce, RelayClient, RelayStats};
use crate::mycobot::sim::{Arm, ArmConfig, ArmFaults, ArmParams, ArmStats, MyCobotSim};
use crate::mycobot::{GripperState, JointAngles, MyCobotError, NoReading, ParserStats, Speed};

/// The myCobot 280 Pi's serial rate (pymycobot's `PI_BAUD`).
pub const MYCOBOT_BAUD: u32 = 1_000_000;
/// The LIMO's serial rate (`limo_driver`'s `/dev/ttyTHS1`).
pub const LIMO_BAUD: u32 = 460_800;
/// The arm's motion speed in `SEND_ANGLES` (percent of its top speed).
pub const ARM_SPEED: u8 = 50;
/// The period of the relay's `GET_ANGLES` requests.
pub const ANGLES_PERIOD: Duration = Duration::from_millis(500);
/// The period of the LIMO's motion frames (`limo_driver` streams at 50 Hz).
pub const LIMO_PERIOD: Duration = Duration::from_millis(20);

/// Where a serial robot is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SerialTarget {
    /// A simulated robot on a pseudo-terminal, started by the run.
    Simulated,
    /// A real port by path at a baud rate.
    Port { path: String, baud: u32 },
}

impl SerialTarget {
    fn describe(&self) -> String {
        match self {
            SerialTarget::Simulated => "simulated on a pseudo-terminal".into(),
            SerialTarget::Port { path, baud } => format!("{path} at {baud} baud"),
        }
    }
}

/// What can go wrong with the arm's or the base's link.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("serial settings: {0}")]
    Serial(#[from] SerialConfigError),
    #[error("pseudo-terminal: {0}")]
    Pty(#[from] serialport::Error),
    #[error("myCobot relay: {0}")]
    Relay(#[from] crate::mycobot::relay::RelayError),
    #[error("myCobot: {0}")]
    MyCobot(#[from] MyCobotError),
    #[error("LIMO: {0}")]
    Limo(#[from] LimoError),
    #[error("the simulated {robot}'s terminal: {source}")]
    Io {
        robot: &'static str,
        source: std::io::Error,
    },
}

/// The opener of either kind of port: a pseudo-terminal's host end once, or a path.
pub enum RobotPort {
    Pty(PortOnce<Box<dyn SerialPort>>),
    Path(PortPath),
}

impl Opener for RobotPort {
    type Port = Box<dyn SerialPort>;

    fn name(&self) -> String {
        match self {
            RobotPort::Pty(p) => p.name(),
            RobotPort::Path(p) => p.name(),
        }
    }

    fn open(&mut self) -> Result<Box<dyn SerialPort>, serialport::Error> {
        match self {
            RobotPort::Pty(p) => p.open(),
            RobotPort::Path(p) => p.open(),
        }
    }
}

/// The serial timing of both robots: neither resets when its port opens (no boot wait).
fn serial_config() -> Result<SerialConfig, SerialConfigError> {
    SerialConfig::new(SerialSpec {
        boot_wait: Duration::ZERO,
        ..SerialSpec::arduino_uno()
    })
}

/// The opener for `target`, and the robot's end of a pseudo-terminal when simulated.
fn open(target: &SerialTarget) -> Result<(RobotPort, Option<TTYPort>), RobotError> {
    Ok(match target {
        SerialTarget::Simulated => {
            let (host, robot) = TTYPort::pair()?;
            let host: Box<dyn SerialPort> = Box::new(host);
            (RobotPort::Pty(PortOnce::new(host, "pty")), Some(robot))
        }
        SerialTarget::Port { path, baud } => {
            (RobotPort::Path(PortPath::new(path.clone(), *baud)?), None)
        }
    })
}

/// What the simulated arm received and where it ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SimArmReport {
    pub stats: ArmStats,
    /// What its frame parser met: frames, garbage, bad lengths and footers.
    pub parser: ParserStats,
    pub angles_deg: [f64; 6],
    /// Gripper opening, 0 (closed) to 100 (open).
    pub gripper: f64,
}

/// The arm's side of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ArmReport {
    pub port: String,
    pub relay: SocketAddr,
    pub joint_commands_sent: u64,
    pub gripper_commands_sent: u64,
    /// The relay's envelope filter (stale, duplicate, corrupt datagrams).
    pub envelopes: ReceiveStats,
    pub relay_stats: RelayStats,
    pub serial: SerialStats,
    pub link: LinkState,
    /// The newest `GET_ANGLES` answer the relay read (degrees), or why it had none.
    pub last_reading: Option<Result<[f64; 6], NoReading>>,
    /// The simulated arm's own account (none for a real port).
    pub simulated: Option<SimArmReport>,
}

/// The PC's UDP client, the relay and the arm behind it.
pub struct ArmLink {
    target: SerialTarget,
    client: RelayClient,
    relay: MyCobotRelay<RobotPort>,
    sim: Option<MyCobotSim>,
    speed: Speed,
    joints_sent: u64,
    gripper_sent: u64,
    next_request: Time,
}

impl ArmLink {
    /// Binds the relay on 127.0.0.1 and opens (or simulates) the arm's port.
    pub fn new(target: SerialTarget, now: Time) -> Result<ArmLink, RobotError> {
        let (opener, robot) = open(&target)?;
        let relay = MyCobotRelay::new(
            SocketAddr::from(([127, 0, 0, 1], 0)),
            serial_config()?,
            opener,
            now,
        )?;
        let client = RelayClient::new(relay.local_addr())?;
        let sim = match robot {
            Some(port) => Some(MyCobotSim::new(
                Arm::new(ArmConfig::new(ArmParams::default())?, ArmFaults::default()),
                port,
            )),
            None => None,
        };
        Ok(ArmLink {
            target,
            client,
            relay,
            sim,
            speed: Speed::new(ARM_SPEED)?,
            joints_sent: 0,
            gripper_sent: 0,
            next_request: now,
        })
    }

    /// Sends the joint command (radians, from the IK: finite and inside the limits); the
    /// datagram to the relay goes to `tap` too.
    pub fn send_joints(
        &mut self,
        now: Time,
        rad: [f64; 6],
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<(), RobotError> {
        let cmd = ArmCommand::Joints {
            angles: JointAngles::from_radians(rad)?,
            speed: self.speed,
        };
        let sent = self.client.send(now, &cmd)?;
        self.tapped(now, &sent, tap);
        self.joints_sent += 1;
        Ok(())
    }

    fn tapped(&self, now: Time, bytes: &[u8], tap: &mut dyn FnMut(Time, Datagram<'_>)) {
        tap(
            now,
            Datagram {
                from: self.client.local_addr(),
                to: self.relay.local_addr(),
                bytes,
            },
        );
    }

    /// Sends a gripper command: closed (pinch) or open (the datagram to `tap` too).
    pub fn send_gripper(
        &mut self,
        now: Time,
        closed: bool,
        tap: &mut dyn FnMut(Time, Datagram<'_>),
    ) -> Result<(), RobotError> {
        let state = if closed {
            GripperState::Close
        } else {
            GripperState::Open
        };
        let sent = self.client.send(
            now,
            &ArmCommand::Gripper {
                state,
                speed: self.speed,
            },
        )?;
        self.tapped(now, &sent, tap);
        self.gripper_sent += 1;
        Ok(())
    }

    /// The relay (UDP in, serial out) and the simulated arm, to the clock's time.
    pub fn tick(&mut self, clock: &dyn Clock) -> Result<(), RobotError> {
        let now = clock.now();
        if now >= self.next_request {
            self.relay.request_angles();
            self.next_request = now.saturating_add(ANGLES_PERIOD);
        }
        self.relay.tick(clock)?;
        if let Some(sim) = self.sim.as_mut() {
            sim.tick(now).map_err(|source| RobotError::Io {
                robot: "myCobot",
                source,
            })?;
        }
        Ok(())
    }

    /// The simulated arm, to set its fault modes or inject line noise (none for a real port).
    pub fn sim_mut(&mut self) -> Option<&mut MyCobotSim> {
        self.sim.as_mut()
    }

    pub fn report(&self) -> ArmReport {
        ArmReport {
            port: self.target.describe(),
            relay: self.relay.local_addr(),
            joint_commands_sent: self.joints_sent,
            gripper_commands_sent: self.gripper_sent,
            envelopes: self.relay.envelope_stats(),
            relay_stats: self.relay.stats(),
            serial: self.relay.link_stats(),
            link: self.relay.link_state(),
            last_reading: self.relay.last_reading(),
            simulated: self.sim.as_ref().map(|s| SimArmReport {
                stats: s.arm().stats(),
                parser: s.parser_stats(),
                angles_deg: s.arm().angles(),
                gripper: s.arm().gripper(),
            }),
        }
    }
}

/// What the simulated LIMO received and where it ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SimLimoReport {
    pub stats: LimoStats,
    /// What its frame parser met: frames, bad checksums, garbage.
    pub parser: LimoParserStats,
    pub pose: LimoPose,
}

/// The LIMO's side of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimoReport {
    pub port: String,
    pub serial: SerialStats,
    pub link: LinkState,
    /// What the host driver's parser met in the base's feedback.
    pub feedback_parser: LimoParserStats,
    /// The newest feedback frames the driver read.
    pub feedback: LimoFeedback,
    pub simulated: Option<SimLimoReport>,
}

/// The host driver and the base behind it.
pub struct LimoLink {
    target: SerialTarget,
    driver: LimoDriver<RobotPort>,
    sim: Option<LimoSim>,
}

impl LimoLink {
    pub fn new(target: SerialTarget, now: Time) -> Result<LimoLink, RobotError> {
        let (opener, robot) = open(&target)?;
        let driver = LimoDriver::new(serial_config()?, opener, LIMO_PERIOD, now)?;
        let sim = match robot {
            Some(port) => Some(LimoSim::new(
                LimoBase::new(LimoConfig::new(LimoParams::default())?),
                port,
            )),
            None => None,
        };
        Ok(LimoLink {
            target,
            driver,
            sim,
        })
    }

    /// The base velocity: forward, left (m/s), yaw (rad/s, counter-clockwise), as the Go1's.
    pub fn set(&mut self, v: [f64; 3]) -> Result<(), RobotError> {
        self.driver.set(MotionCommand::mecanum(v[0], v[1], v[2])?);
        Ok(())
    }

    pub fn tick(&mut self, clock: &dyn Clock) -> Result<(), RobotError> {
        self.driver.tick(clock);
        if let Some(sim) = self.sim.as_mut() {
            sim.tick(clock.now()).map_err(|source| RobotError::Io {
                robot: "LIMO",
                source,
            })?;
        }
        Ok(())
    }

    pub fn report(&self) -> LimoReport {
        LimoReport {
            port: self.target.describe(),
            serial: self.driver.link_stats(),
            link: self.driver.link_state(),
            feedback_parser: self.driver.parser_stats(),
            feedback: self.driver.feedback(),
            simulated: self.sim.as_ref().map(|s| SimLimoReport {
                stats: s.base().stats(),
                parser: s.parser_stats(),
                pose: s.base().pose(),
            }),
        }
    }
}
