//! The command stage: from the filtered servo targets of each frame (or their absence) to the
//! six servo angles sent, with the behaviour of a hand that leaves the camera and of jumps
//! (`docs/teleop/uhand.md` section 6.6). The paper gives none of this (*assumption*):
//!
//! - A target is followed at no more than `max_rate` degrees per second (720 by default), so an
//!   outlier that gets through the filter moves a servo by at most one frame's worth of travel.
//! - With no hand, the last command is held for `hold_us` (0.5 s); then every channel ramps to
//!   its neutral angle (fingers open, wrist 90 degrees) at no more than `neutral_rate` (90
//!   degrees per second).
//! - When a hand comes back after the hold, the stage says so, and the pipeline re-initialises
//!   its filters at the new measurement rather than predicting across the gap.

use thiserror::Error;

use crate::CHANNELS;
use crate::mapping::{Channels, ServoAngle};

/// A command-stage setting out of range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CommandError {
    #[error("command setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

/// The command stage's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandConfig {
    /// Fastest change of a command towards a target, degrees per second.
    pub max_rate: f64,
    /// How long the last command is held when the hand is lost, microseconds.
    pub hold_us: u64,
    /// Fastest change towards neutral after the hold, degrees per second.
    pub neutral_rate: f64,
    /// The neutral angles, degrees (clamped into each channel's range).
    pub neutral: [f64; CHANNELS],
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            max_rate: 720.0,
            hold_us: 500_000,
            neutral_rate: 90.0,
            neutral: [180.0, 180.0, 180.0, 180.0, 180.0, 90.0],
        }
    }
}

/// What the stage did this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandState {
    /// Following the hand.
    Tracking,
    /// The hand came back after a loss longer than the hold: filters start again here.
    Reacquired,
    /// No hand, holding the last command.
    Holding,
    /// No hand for longer than the hold: ramping to neutral (or there).
    Neutral,
}

/// The output of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    pub angles: [ServoAngle; CHANNELS],
    pub state: CommandState,
}

/// The command stage: private state, one `process` per frame.
#[derive(Clone, Debug)]
pub struct Commander {
    config: CommandConfig,
    channels: Channels,
    neutral: [ServoAngle; CHANNELS],
    current: [ServoAngle; CHANNELS],
    last_us: Option<u64>,
    lost_since_us: Option<u64>,
}

impl Commander {
    /// A commander starting at neutral.
    pub fn new(config: CommandConfig, channels: Channels) -> Result<Self, CommandError> {
        let positive = |field, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(CommandError::Setting {
                    field,
                    value,
                    reason: "must be finite and positive",
                })
            }
        };
        positive("max_rate", config.max_rate)?;
        positive("neutral_rate", config.neutral_rate)?;
        for (k, &n) in config.neutral.iter().enumerate() {
            if !n.is_finite() {
                return Err(CommandError::Setting {
                    field: crate::CHANNEL_NAMES[k],
                    value: n,
                    reason: "neutral angle must be finite",
                });
            }
        }
        let neutral = std::array::from_fn(|k| channels.clamp(k, config.neutral[k]));
        Ok(Self {
            config,
            channels,
            neutral,
            current: neutral,
            last_us: None,
            lost_since_us: None,
        })
    }

    /// Move every channel from the current command towards `goal` by at most `rate` degrees per
    /// second over `dt_s`.
    fn step(&mut self, goal: &[ServoAngle; CHANNELS], rate: f64, dt_s: f64) {
        let max_step = rate * dt_s;
        for (k, g) in goal.iter().enumerate() {
            let cur = self.current[k].deg();
            let delta = (g.deg() - cur).clamp(-max_step, max_step);
            self.current[k] = self.channels.clamp(k, cur + delta);
        }
    }

    /// Whether a hand seen at `t_us` would be [`CommandState::Reacquired`] (lost for longer than
    /// the hold), so that a pipeline can restart its filters before filtering that frame.
    pub fn reacquiring(&self, t_us: u64) -> bool {
        self.lost_since_us
            .is_some_and(|since| t_us.saturating_sub(since) > self.config.hold_us)
    }

    /// One frame at time `t_us`: the targets of a seen hand, or `None`.
    pub fn process(&mut self, t_us: u64, target: Option<&[ServoAngle; CHANNELS]>) -> Command {
        let first = self.last_us.is_none();
        let dt_s = match self.last_us {
            Some(last) => t_us.saturating_sub(last) as f64 * 1e-6,
            None => 0.0,
        };
        self.last_us = Some(t_us);
        let state = match target {
            Some(goal) => {
                let state = match self.lost_since_us.take() {
                    Some(since) if t_us.saturating_sub(since) > self.config.hold_us => {
                        CommandState::Reacquired
                    }
                    _ => CommandState::Tracking,
                };
                if first {
                    // The very first frame: start where the hand is.
                    self.current = *goal;
                } else {
                    self.step(goal, self.config.max_rate, dt_s);
                }
                state
            }
            None => {
                let since = *self.lost_since_us.get_or_insert(t_us);
                if t_us.saturating_sub(since) <= self.config.hold_us {
                    CommandState::Holding
                } else {
                    let neutral = self.neutral;
                    // Only the time after the hold counts towards the ramp.
                    let ramp_s = (t_us - since - self.config.hold_us) as f64 * 1e-6;
                    self.step(&neutral, self.config.neutral_rate, dt_s.min(ramp_s));
                    CommandState::Neutral
                }
            }
        };
        Command {
            angles: self.current,
            state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn commander() -> Commander {
        Commander::new(CommandConfig::default(), Channels::paper()).unwrap()
    }

    fn angles(a: f64) -> [ServoAngle; CHANNELS] {
        let ch = Channels::paper();
        std::array::from_fn(|k| ch.clamp(k, a))
    }

    const FRAME_US: u64 = 41_667;

    #[test]
    fn first_frame_starts_at_the_hand_then_follows_at_the_rate_limit() {
        let mut c = commander();
        let out = c.process(0, Some(&angles(20.0)));
        assert_eq!(out.angles[1].deg(), 20.0);
        assert_eq!(out.state, CommandState::Tracking);
        let out = c.process(FRAME_US, Some(&angles(170.0)));
        let step = 720.0 * FRAME_US as f64 * 1e-6;
        assert!((out.angles[1].deg() - (20.0 + step)).abs() < 1e-9);
    }

    #[test]
    fn lost_hand_holds_then_ramps_to_neutral_then_reacquires() {
        let mut c = commander();
        let mut t = 0;
        c.process(t, Some(&angles(0.0)));
        // Lost: hold for 0.5 s.
        let mut last = None;
        while t < 500_000 {
            t += FRAME_US;
            last = Some(c.process(t, None));
            if t <= 500_000 {
                assert_eq!(last.unwrap().state, CommandState::Holding, "t = {t}");
                assert_eq!(last.unwrap().angles[1].deg(), 0.0);
            }
        }
        // Then ramp at 90 degrees per second: after 1 s past the hold, 90 degrees.
        while t < 1_500_000 + FRAME_US {
            t += FRAME_US;
            last = Some(c.process(t, None));
        }
        let out = last.unwrap();
        assert_eq!(out.state, CommandState::Neutral);
        // The loss began at the first frame without a hand; the ramp at the end of its hold.
        let ramp_s = (t - FRAME_US - 500_000) as f64 * 1e-6;
        assert!(
            (out.angles[1].deg() - 90.0 * ramp_s).abs() < 1e-9,
            "{}",
            out.angles[1].deg()
        );
        // The wrist's neutral, 90 degrees, is reached and not passed.
        assert_eq!(out.angles[5].deg(), 90.0);
        assert!(c.reacquiring(t + FRAME_US));
        let back = c.process(t + FRAME_US, Some(&angles(60.0)));
        assert!(!c.reacquiring(t + 2 * FRAME_US));
        assert_eq!(back.state, CommandState::Reacquired);
    }

    #[test]
    fn short_loss_is_tracking_again_and_bad_settings_are_refused() {
        let mut c = commander();
        c.process(0, Some(&angles(90.0)));
        c.process(FRAME_US, None);
        let out = c.process(2 * FRAME_US, Some(&angles(90.0)));
        assert_eq!(out.state, CommandState::Tracking);
        let bad = CommandConfig {
            max_rate: f64::NAN,
            ..CommandConfig::default()
        };
        let err = Commander::new(bad, Channels::paper())
            .unwrap_err()
            .to_string();
        assert!(err.contains("max_rate"), "{err}");
    }
}
