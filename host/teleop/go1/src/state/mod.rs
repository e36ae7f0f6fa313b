//! The control state machine of the quadruped-with-arm paper ("Human-Robot Interaction Using
//! Dynamic Hand Gesture for Teleoperation of Quadruped Robots with a Robotic Arm", Sec. 4.3:
//! "the initial state was set to control the movement of the Go1"), docs/teleop/go1.md
//! section 6.
//!
//! Four states: `DogStop` (initial), `DogMove` (the palm joystick streams a velocity),
//! `ArmHold` (the arm holds its pose) and `ArmTrack` (the end effector follows the palm centre).
//! Fired gestures of the online recogniser drive it: palm = move or track, fist = stop or hold,
//! switch = change the target (a zero velocity goes out in the same output, before the arm is
//! touched), pinch = toggle the gripper while the arm is the target. A missing hand keeps the
//! last velocity for at most `coast_s` and then stops the dog; in the arm states it holds the
//! end effector. A toggling gesture (switch, pinch) that repeats inside `refractory_s` of the
//! previous one of the same kind is ignored, so a flickering recogniser never toggles twice.

#[cfg(test)]
mod tests;

use serde::Serialize;

use crate::gesture::Gesture;

/// The four states.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Mode {
    DogStop,
    DogMove,
    ArmHold,
    ArmTrack,
}

impl Mode {
    pub const ALL: [Mode; 4] = [Mode::DogStop, Mode::DogMove, Mode::ArmHold, Mode::ArmTrack];

    /// The paper's name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::DogStop => "DOG_STOP",
            Mode::DogMove => "DOG_MOVE",
            Mode::ArmHold => "ARM_HOLD",
            Mode::ArmTrack => "ARM_TRACK",
        }
    }

    /// Index for plots (0..4).
    pub fn index(self) -> usize {
        match self {
            Mode::DogStop => 0,
            Mode::DogMove => 1,
            Mode::ArmHold => 2,
            Mode::ArmTrack => 3,
        }
    }

    /// True in the two dog states.
    pub fn is_dog(self) -> bool {
        matches!(self, Mode::DogStop | Mode::DogMove)
    }
}

/// What the dog's sender gets this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DogOut {
    /// The palm joystick's velocity.
    Stream,
    /// The last streamed velocity (hand lost, inside the coast time).
    KeepLast,
    /// Zero velocity.
    Zero,
}

/// What the arm gets this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmOut {
    /// The end effector follows the palm centre.
    Track,
    /// Hold the last pose.
    Hold,
}

/// The state machine's settings.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, Serialize)]
pub struct StateConfig {
    /// Seconds after a switch (or a pinch) in which another of the same kind is ignored.
    pub refractory_s: f64,
    /// Seconds a lost hand keeps the last velocity before the dog stops.
    pub coast_s: f64,
}

impl Default for StateConfig {
    /// 1.0 s refractory (the recogniser's), 0.1 s coast (spec B1.8).
    fn default() -> Self {
        StateConfig {
            refractory_s: 1.0,
            coast_s: 0.1,
        }
    }
}

/// A bad [`StateConfig`] field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("state config: {field} = {value} must be finite and in [0, 60] s")]
    Config { field: &'static str, value: f64 },
}

/// A checked [`StateConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateRules {
    config: StateConfig,
}

impl StateConfig {
    pub fn validate(self) -> Result<StateRules, StateError> {
        for (field, value) in [
            ("refractory_s", self.refractory_s),
            ("coast_s", self.coast_s),
        ] {
            if !(value.is_finite() && (0.0..=60.0).contains(&value)) {
                return Err(StateError::Config { field, value });
            }
        }
        Ok(StateRules { config: self })
    }
}

/// One frame's input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateInput {
    /// The gesture the recogniser fired this frame, if any.
    pub event: Option<Gesture>,
    /// Whether a hand was seen this frame.
    pub hand: bool,
}

/// One frame's output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StateOutput {
    /// The state after this frame.
    pub mode: Mode,
    pub dog: DogOut,
    pub arm: ArmOut,
    /// Gripper closed after this frame.
    pub gripper_closed: bool,
    /// The gripper changed this frame (send a gripper command).
    pub gripper_changed: bool,
    /// The state before, when it changed this frame.
    pub from: Option<Mode>,
}

/// The state machine.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMachine {
    rules: StateRules,
    mode: Mode,
    gripper_closed: bool,
    last_switch: Option<f64>,
    last_pinch: Option<f64>,
    lost_since: Option<f64>,
    /// A grasp trigger closed the gripper; the operator's first pinch until then is theirs.
    absorb_until: Option<f64>,
}

impl StateMachine {
    /// Starts in `DogStop` with the gripper open.
    pub fn new(rules: StateRules) -> StateMachine {
        StateMachine {
            rules,
            mode: Mode::DogStop,
            gripper_closed: false,
            last_switch: None,
            last_pinch: None,
            lost_since: None,
            absorb_until: None,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The arming rule of a grasp trigger on this pipeline: `ARM_TRACK` (the end effector
    /// follows the palm).
    pub fn armed(&self) -> bool {
        self.mode == Mode::ArmTrack
    }

    pub fn gripper_closed(&self) -> bool {
        self.gripper_closed
    }

    /// A grasp trigger from outside the gesture pipeline closes the gripper at `now` (the
    /// caller sends `SET_GRIPPER_STATE` close). Refused (`false`) unless armed with the gripper
    /// open. The operator's own pinch until `now + absorb_s` agrees with it (the operator saw
    /// the same object and closed too): it is taken as theirs and leaves the gripper closed;
    /// any pinch after that toggles as always, so the operator's release still wins.
    pub fn close_from_trigger(&mut self, now: f64, absorb_s: f64) -> bool {
        if !self.armed() || self.gripper_closed || !(absorb_s.is_finite() && absorb_s >= 0.0) {
            return false;
        }
        self.gripper_closed = true;
        self.absorb_until = Some(now + absorb_s);
        true
    }

    fn outside_refractory(&self, last: Option<f64>, now: f64) -> bool {
        last.is_none_or(|t| now - t >= self.rules.config.refractory_s)
    }

    /// One frame at time `now` (seconds, non-decreasing).
    pub fn process(&mut self, input: StateInput, now: f64) -> StateOutput {
        let before = self.mode;
        let mut gripper_changed = false;
        let mut forced_zero = false;
        match input.event {
            Some(Gesture::Palm) => {
                self.mode = match self.mode {
                    Mode::DogStop | Mode::DogMove => Mode::DogMove,
                    Mode::ArmHold | Mode::ArmTrack => Mode::ArmTrack,
                }
            }
            Some(Gesture::Fist) => {
                self.mode = match self.mode {
                    Mode::DogStop | Mode::DogMove => Mode::DogStop,
                    Mode::ArmHold | Mode::ArmTrack => Mode::ArmHold,
                }
            }
            Some(Gesture::Switch) if self.outside_refractory(self.last_switch, now) => {
                self.last_switch = Some(now);
                self.mode = if self.mode.is_dog() {
                    forced_zero = true;
                    Mode::ArmHold
                } else {
                    Mode::DogStop
                };
            }
            Some(Gesture::Pinch)
                if !self.mode.is_dog() && self.outside_refractory(self.last_pinch, now) =>
            {
                self.last_pinch = Some(now);
                match self.absorb_until.take() {
                    Some(until) if self.gripper_closed && now <= until => {}
                    _ => {
                        self.gripper_closed = !self.gripper_closed;
                        gripper_changed = true;
                    }
                }
            }
            Some(Gesture::Switch | Gesture::Pinch | Gesture::Empty) | None => {}
        }
        if input.hand {
            self.lost_since = None;
        } else if self.lost_since.is_none() {
            self.lost_since = Some(now);
        }
        let lost_for = self.lost_since.map(|t| now - t);
        let dog = match self.mode {
            Mode::DogMove => match lost_for {
                None => DogOut::Stream,
                Some(d) if d <= self.rules.config.coast_s => DogOut::KeepLast,
                Some(_) => {
                    self.mode = Mode::DogStop;
                    DogOut::Zero
                }
            },
            _ => DogOut::Zero,
        };
        let dog = if forced_zero { DogOut::Zero } else { dog };
        let arm = if self.mode == Mode::ArmTrack && input.hand {
            ArmOut::Track
        } else {
            ArmOut::Hold
        };
        StateOutput {
            mode: self.mode,
            dog,
            arm,
            gripper_closed: self.gripper_closed,
            gripper_changed,
            from: (self.mode != before).then_some(before),
        }
    }
}
