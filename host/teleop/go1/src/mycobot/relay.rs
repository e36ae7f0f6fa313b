//! The relay on the Raspberry Pi in front of the arm: the quadruped-with-arm paper's PC sends
//! the arm's commands over UDP to the Pi (Sec. 4.3: "two UDP services"), which writes them to
//! the myCobot's serial port. Here the datagram is the core's envelope (sequence number,
//! timestamp, CRC-32) around a 27-byte arm command ([`ArmCommand`]); the relay drops stale,
//! duplicate and corrupt envelopes, keeps the newest joint command and the newest gripper
//! command, and writes them through the core's serial link, whose handshake is a GET_ANGLES
//! answered by the arm. Layout in `docs/teleop/go1.md`, section 7.2.

use std::net::SocketAddr;

use inhand_teleop::clock::{Clock, Time};
use inhand_teleop::transport::envelope::{self, EnvelopeReceiver, ReceiveStats};
use inhand_teleop::transport::serial::{
    Handshake, LinkState, Opener, Port, SerialConfig, SerialLink, SerialStats,
};
use inhand_teleop::transport::udp::{
    DatagramLimit, DatagramSink, UdpError, UdpReceiver, UdpSender,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{
    Command, FrameParser, GripperState, JointAngles, MyCobotError, NoReading, ParserStats, Reply,
    Speed, code,
};

/// The arm command's payload length: kind u8, six f32 joint angles (rad), gripper u8, speed u8.
pub const ARM_PAYLOAD_LEN: usize = 27;

/// What the PC asks of the arm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ArmCommand {
    Joints { angles: JointAngles, speed: Speed },
    Gripper { state: GripperState, speed: Speed },
}

impl ArmCommand {
    /// The 27 payload bytes (little-endian): kind (0 joints, 1 gripper), six f32 angles in
    /// radians (zero for a gripper command), gripper (0 open, 1 close), speed 1-100.
    pub fn encode(&self) -> [u8; ARM_PAYLOAD_LEN] {
        let mut b = [0u8; ARM_PAYLOAD_LEN];
        match *self {
            ArmCommand::Joints { angles, speed } => {
                for (j, d) in angles.degrees().iter().enumerate() {
                    b[1 + 4 * j..5 + 4 * j].copy_from_slice(&(d.to_radians() as f32).to_le_bytes());
                }
                b[26] = speed.get();
            }
            ArmCommand::Gripper { state, speed } => {
                b[0] = 1;
                b[25] = state as u8;
                b[26] = speed.get();
            }
        }
        b
    }

    pub fn decode(b: &[u8]) -> Result<Self, MyCobotError> {
        if b.len() != ARM_PAYLOAD_LEN {
            return Err(MyCobotError::Payload("length is not 27 bytes"));
        }
        let speed = Speed::new(b[26])?;
        match b[0] {
            0 => {
                let mut rad = [0.0; 6];
                for (j, r) in rad.iter_mut().enumerate() {
                    let v = f32::from_le_bytes([
                        b[1 + 4 * j],
                        b[2 + 4 * j],
                        b[3 + 4 * j],
                        b[4 + 4 * j],
                    ]);
                    *r = f64::from(v);
                }
                Ok(ArmCommand::Joints {
                    angles: JointAngles::from_radians(rad)?,
                    speed,
                })
            }
            1 => Ok(ArmCommand::Gripper {
                state: match b[25] {
                    0 => GripperState::Open,
                    1 => GripperState::Close,
                    v => return Err(MyCobotError::GripperState(v)),
                },
                speed,
            }),
            _ => Err(MyCobotError::Payload(
                "kind is neither 0 (joints) nor 1 (gripper)",
            )),
        }
    }

    fn to_serial(self) -> Command {
        match self {
            ArmCommand::Joints { angles, speed } => Command::SendAngles { angles, speed },
            ArmCommand::Gripper { state, speed } => Command::SetGripperState { state, speed },
        }
    }
}

/// Errors of the relay's network side.
#[derive(Debug, Error)]
pub enum RelayError {
    #[error(transparent)]
    Udp(#[from] UdpError),
    #[error(transparent)]
    Envelope(#[from] envelope::EnvelopeError),
}

/// The PC's end: numbers and stamps each command into an envelope.
pub struct RelayClient {
    tx: UdpSender,
    seq: u64,
}

impl RelayClient {
    pub fn new(relay: SocketAddr) -> Result<Self, RelayError> {
        Ok(RelayClient {
            tx: UdpSender::new(relay, DatagramLimit::new(256)?)?,
            seq: 0,
        })
    }

    /// The next envelope's bytes (the caller may send them through a fault injector).
    pub fn envelope(&mut self, now: Time, cmd: &ArmCommand) -> Result<Vec<u8>, RelayError> {
        self.seq += 1;
        Ok(envelope::encode(
            self.seq,
            now,
            &cmd.encode(),
            ARM_PAYLOAD_LEN,
        )?)
    }

    /// Sends the next envelope to the relay; returns the datagram sent.
    pub fn send(&mut self, now: Time, cmd: &ArmCommand) -> Result<Vec<u8>, RelayError> {
        let b = self.envelope(now, cmd)?;
        self.tx.send_datagram(&b)?;
        Ok(b)
    }

    /// The client's own address (the datagrams' source).
    pub fn local_addr(&self) -> SocketAddr {
        self.tx.local_addr()
    }
}

/// The serial link's handshake with the arm: GET_ANGLES, answered by any GET_ANGLES frame.
#[derive(Debug, Default)]
pub struct AnglesHandshake {
    ping: Vec<u8>,
    parser: FrameParser,
}

impl AnglesHandshake {
    pub fn new() -> Self {
        AnglesHandshake {
            ping: Command::GetAngles.encode(),
            parser: FrameParser::new(),
        }
    }
}

impl Handshake for AnglesHandshake {
    fn ping(&self) -> &[u8] {
        &self.ping
    }
    fn reset(&mut self) {
        self.parser = FrameParser::new();
    }
    fn feed(&mut self, bytes: &[u8]) -> bool {
        self.parser.push(bytes);
        std::iter::from_fn(|| self.parser.next_frame()).any(|f| f.cmd == code::GET_ANGLES)
    }
}

/// An opener that hands out one port it was given, then reports "no device".
pub struct PortOnce<P>(Option<P>, String);

impl<P> PortOnce<P> {
    pub fn new(port: P, name: impl Into<String>) -> Self {
        PortOnce(Some(port), name.into())
    }
}

impl<P: Port> Opener for PortOnce<P> {
    type Port = P;
    fn name(&self) -> String {
        self.1.clone()
    }
    fn open(&mut self) -> Result<P, serialport::Error> {
        self.0
            .take()
            .ok_or_else(|| serialport::Error::new(serialport::ErrorKind::NoDevice, "already open"))
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RelayStats {
    pub bad_payload: u64,
    pub forwarded: u64,
    pub replaced: u64,
}

/// The relay: UDP in on loopback, serial out.
pub struct MyCobotRelay<O: Opener> {
    rx: UdpReceiver,
    envelopes: EnvelopeReceiver,
    link: SerialLink<O, AnglesHandshake>,
    joints: Option<Command>,
    gripper: Option<Command>,
    want_angles: bool,
    replies: FrameParser,
    last_reading: Option<Result<[f64; 6], NoReading>>,
    buf: Vec<u8>,
    stats: RelayStats,
}

impl<O: Opener> MyCobotRelay<O> {
    pub fn new(
        bind: SocketAddr,
        serial: SerialConfig,
        opener: O,
        now: Time,
    ) -> Result<Self, RelayError> {
        Ok(MyCobotRelay {
            rx: UdpReceiver::bind(bind, DatagramLimit::new(256)?)?,
            envelopes: EnvelopeReceiver::new(ARM_PAYLOAD_LEN),
            link: SerialLink::new(serial, opener, AnglesHandshake::new(), now),
            joints: None,
            gripper: None,
            want_angles: false,
            replies: FrameParser::new(),
            last_reading: None,
            buf: Vec::new(),
            stats: RelayStats::default(),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.rx.local_addr()
    }

    /// Takes the waiting datagrams, keeps the newest command of each kind, ticks the link and
    /// hands it the next frame (gripper first: a grasp must not be lost behind joint updates;
    /// then a requested GET_ANGLES; then the joints).
    pub fn tick(&mut self, clock: &dyn Clock) -> Result<LinkState, RelayError> {
        while self.rx.try_recv(&mut self.buf)? {
            let Some(f) = self.envelopes.receive(&self.buf) else {
                continue;
            };
            match ArmCommand::decode(f.payload) {
                Ok(c) => {
                    let slot = match c {
                        ArmCommand::Joints { .. } => &mut self.joints,
                        ArmCommand::Gripper { .. } => &mut self.gripper,
                    };
                    if slot.replace(c.to_serial()).is_some() {
                        self.stats.replaced += 1;
                    }
                }
                Err(_) => self.stats.bad_payload += 1,
            }
        }
        let state = self.link.tick(clock);
        if state == LinkState::Ready {
            let bytes = self.link.take_received();
            self.replies.push(&bytes);
            while let Some(f) = self.replies.next_frame() {
                if let Some(Reply::Angles(r)) = Reply::parse(&f) {
                    self.last_reading = Some(r);
                }
            }
            if !self.link.has_pending()
                && let Some(c) = self
                    .gripper
                    .take()
                    .or_else(|| std::mem::take(&mut self.want_angles).then_some(Command::GetAngles))
                    .or_else(|| self.joints.take())
            {
                self.link.submit(c.encode());
                self.stats.forwarded += 1;
                self.link.tick(clock);
            }
        }
        Ok(state)
    }

    /// Asks the arm for its angles at the next free slot, after a waiting gripper command and
    /// before a waiting joint command (the answer shows up in [`MyCobotRelay::last_reading`]).
    pub fn request_angles(&mut self) {
        self.want_angles = true;
    }

    pub fn last_reading(&self) -> Option<Result<[f64; 6], NoReading>> {
        self.last_reading
    }

    pub fn envelope_stats(&self) -> ReceiveStats {
        self.envelopes.stats()
    }

    pub fn link_stats(&self) -> SerialStats {
        self.link.stats()
    }

    /// Where the serial link to the arm is (`Ready` once the arm answered `GET_ANGLES`).
    pub fn link_state(&self) -> LinkState {
        self.link.state()
    }

    pub fn reply_stats(&self) -> ParserStats {
        self.replies.stats()
    }

    pub fn stats(&self) -> RelayStats {
        self.stats
    }
}
