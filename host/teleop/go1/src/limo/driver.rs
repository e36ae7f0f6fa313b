//! The host's side of the LIMO link, what `limo_driver.cpp` does on the robot's computer: put
//! the base in commanded Mecanum mode, stream the newest motion command at a fixed rate, and
//! read the feedback frames. It runs over the core's serial link, whose handshake sends the
//! control-mode frame 0x421 and waits for any valid feedback frame (the base streams them on its
//! own). The quadruped-with-arm paper drives the LIMO this way (Sec. 4.1); the rate is in
//! `docs/teleop/go1.md`, section 7.3.

use std::time::Duration;

use inhand_teleop::clock::{Clock, Time};
use inhand_teleop::transport::serial::{
    Handshake, LinkState, Opener, SerialConfig, SerialLink, SerialStats,
};
use serde::{Deserialize, Serialize};

use super::{
    Feedback, LimoError, LimoParser, LimoParserStats, MotionCommand, MotionState, Odometry,
    SystemState, ctrl_mode_frame,
};

/// The link's handshake: the control-mode frame, answered by any valid frame from the base.
#[derive(Debug)]
pub struct ModeHandshake {
    ping: Vec<u8>,
    parser: LimoParser,
}

impl ModeHandshake {
    /// `mecanum`: also enable Mecanum mode (`enableMcMode`), else only commanded mode.
    pub fn new(mecanum: bool) -> Self {
        ModeHandshake {
            ping: ctrl_mode_frame(mecanum).encode().to_vec(),
            parser: LimoParser::new(),
        }
    }
}

impl Handshake for ModeHandshake {
    fn ping(&self) -> &[u8] {
        &self.ping
    }
    fn reset(&mut self) {
        self.parser = LimoParser::new();
    }
    fn feed(&mut self, bytes: &[u8]) -> bool {
        self.parser.push(bytes);
        std::iter::from_fn(|| self.parser.next_frame()).any(|f| Feedback::parse(&f).is_some())
    }
}

/// The newest feedback of each kind, with its arrival time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LimoFeedback {
    pub motion: Option<(Time, MotionState)>,
    pub system: Option<(Time, SystemState)>,
    pub odometry: Option<(Time, Odometry)>,
}

/// Streams motion commands to the base and collects its feedback.
pub struct LimoDriver<O: Opener> {
    link: SerialLink<O, ModeHandshake>,
    period: Duration,
    command: MotionCommand,
    next_at: Option<Time>,
    parser: LimoParser,
    feedback: LimoFeedback,
}

impl<O: Opener> LimoDriver<O> {
    /// `period`: one motion frame per period, 1 ms to 100 ms.
    pub fn new(
        serial: SerialConfig,
        opener: O,
        period: Duration,
        now: Time,
    ) -> Result<Self, LimoError> {
        if !(Duration::from_millis(1)..=Duration::from_millis(100)).contains(&period) {
            return Err(LimoError::Setting {
                field: "period",
                value: period.as_secs_f64(),
                reason: "must be 1 ms to 100 ms",
            });
        }
        Ok(LimoDriver {
            link: SerialLink::new(serial, opener, ModeHandshake::new(true), now),
            period,
            command: MotionCommand::stop(),
            next_at: None,
            parser: LimoParser::new(),
            feedback: LimoFeedback::default(),
        })
    }

    /// Replaces the command the stream repeats.
    pub fn set(&mut self, command: MotionCommand) {
        self.command = command;
    }

    pub fn command(&self) -> &MotionCommand {
        &self.command
    }

    /// Ticks the link, reads the feedback, and writes the command when a period has passed.
    pub fn tick(&mut self, clock: &dyn Clock) -> LinkState {
        let state = self.link.tick(clock);
        if state != LinkState::Ready {
            return state;
        }
        let now = clock.now();
        let bytes = self.link.take_received();
        self.parser.push(&bytes);
        while let Some(f) = self.parser.next_frame() {
            match Feedback::parse(&f) {
                Some(Feedback::Motion(m)) => self.feedback.motion = Some((now, m)),
                Some(Feedback::System(s)) => self.feedback.system = Some((now, s)),
                Some(Feedback::Odometry(o)) => self.feedback.odometry = Some((now, o)),
                None => {}
            }
        }
        if self.next_at.is_none_or(|t| now >= t) {
            self.next_at = Some(now.saturating_add(self.period));
            self.link.submit(self.command.frame().encode().to_vec());
            return self.link.tick(clock);
        }
        state
    }

    pub fn feedback(&self) -> LimoFeedback {
        self.feedback
    }

    pub fn parser_stats(&self) -> LimoParserStats {
        self.parser.stats()
    }

    pub fn link_stats(&self) -> SerialStats {
        self.link.stats()
    }

    /// Where the serial link to the base is (`Ready` once it answered the mode frame).
    pub fn link_state(&self) -> LinkState {
        self.link.state()
    }
}
