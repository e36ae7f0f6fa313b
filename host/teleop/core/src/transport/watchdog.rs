//! A watchdog on a message stream: when no fresh message has arrived for a while the stream
//! is first in *hold* (the pipeline keeps its last command) and later *timed out* (the
//! pipeline goes to its safe state and re-initialises its filters on return). This is the
//! host side of the hold-then-neutral behaviour for a lost hand or link that
//! `docs/teleop/core.md`, section 5.3 describes; the MediaPipe-to-uHand paper (Sec. 3.2) streams
//! at about 24 frames per second, so a gap of a few frame periods already means a fault.

use std::time::Duration;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::clock::Time;

#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum WatchdogError {
    #[error("watchdog hold_after must be over zero")]
    ZeroHold,
    #[error("watchdog timeout_after ({timeout:?}) must be longer than hold_after ({hold:?})")]
    TimeoutNotAfterHold { hold: Duration, timeout: Duration },
}

/// Validated watchdog times: `0 < hold_after < timeout_after`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WatchdogConfig {
    hold_after: Duration,
    timeout_after: Duration,
}

impl WatchdogConfig {
    pub fn new(hold_after: Duration, timeout_after: Duration) -> Result<Self, WatchdogError> {
        if hold_after.is_zero() {
            return Err(WatchdogError::ZeroHold);
        }
        if timeout_after <= hold_after {
            return Err(WatchdogError::TimeoutNotAfterHold {
                hold: hold_after,
                timeout: timeout_after,
            });
        }
        Ok(WatchdogConfig {
            hold_after,
            timeout_after,
        })
    }

    pub fn hold_after(&self) -> Duration {
        self.hold_after
    }

    pub fn timeout_after(&self) -> Duration {
        self.timeout_after
    }
}

/// The health of a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Health {
    /// No message yet.
    Waiting,
    /// The last message is younger than `hold_after`.
    Fresh,
    /// The last message is at least `hold_after` old and younger than `timeout_after`.
    Hold,
    /// The last message is at least `timeout_after` old (or none came within
    /// `timeout_after` of the start).
    TimedOut,
}

/// Transition counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WatchdogStats {
    /// Fresh -> Hold transitions.
    pub holds: u64,
    /// Transitions into TimedOut.
    pub timeouts: u64,
    /// Returns to Fresh from Hold or TimedOut.
    pub recoveries: u64,
}

#[derive(Debug, Clone)]
pub struct Watchdog {
    config: WatchdogConfig,
    start: Time,
    last: Option<Time>,
    health: Health,
    stats: WatchdogStats,
}

impl Watchdog {
    /// A watchdog started at `now`.
    pub fn new(config: WatchdogConfig, now: Time) -> Self {
        Watchdog {
            config,
            start: now,
            last: None,
            health: Health::Waiting,
            stats: WatchdogStats::default(),
        }
    }

    /// A fresh message arrived at `now`.
    pub fn feed(&mut self, now: Time) {
        if matches!(self.health, Health::Hold | Health::TimedOut) {
            self.stats.recoveries += 1;
        }
        self.last = Some(now);
        self.health = Health::Fresh;
    }

    /// The health at `now` (which must not be earlier than the last feed; an earlier `now`
    /// counts as age zero).
    pub fn poll(&mut self, now: Time) -> Health {
        let next = match self.last {
            None if now.saturating_since(self.start) >= self.config.timeout_after => {
                Health::TimedOut
            }
            None => Health::Waiting,
            Some(last) => {
                let age = now.saturating_since(last);
                if age >= self.config.timeout_after {
                    Health::TimedOut
                } else if age >= self.config.hold_after {
                    Health::Hold
                } else {
                    Health::Fresh
                }
            }
        };
        if next != self.health {
            match next {
                Health::Hold => self.stats.holds += 1,
                Health::TimedOut => self.stats.timeouts += 1,
                Health::Waiting | Health::Fresh => {}
            }
            self.health = next;
        }
        next
    }

    /// Age of the last message at `now`.
    pub fn age(&self, now: Time) -> Option<Duration> {
        self.last.map(|t| now.saturating_since(t))
    }

    pub fn health(&self) -> Health {
        self.health
    }

    pub fn stats(&self) -> WatchdogStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{Clock, SimClock};

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn config_is_validated() {
        assert_eq!(
            WatchdogConfig::new(Duration::ZERO, ms(5)),
            Err(WatchdogError::ZeroHold)
        );
        assert_eq!(
            WatchdogConfig::new(ms(5), ms(5)),
            Err(WatchdogError::TimeoutNotAfterHold {
                hold: ms(5),
                timeout: ms(5)
            })
        );
        assert!(WatchdogConfig::new(ms(100), ms(500)).is_ok());
    }

    #[test]
    fn hold_then_timeout_at_the_exact_times_on_simulated_time() {
        let clock = SimClock::new(Time::ZERO);
        let mut w = Watchdog::new(WatchdogConfig::new(ms(100), ms(500)).unwrap(), clock.now());
        assert_eq!(w.poll(clock.now()), Health::Waiting);
        clock.advance(ms(10));
        w.feed(clock.now());
        clock.advance(ms(99));
        assert_eq!(w.poll(clock.now()), Health::Fresh);
        clock.advance(Duration::from_nanos(999_999));
        assert_eq!(w.poll(clock.now()), Health::Fresh);
        clock.advance(Duration::from_nanos(1));
        assert_eq!(w.poll(clock.now()), Health::Hold);
        clock.advance(ms(399));
        assert_eq!(w.poll(clock.now()), Health::Hold);
        clock.advance(ms(1));
        assert_eq!(w.poll(clock.now()), Health::TimedOut);
        assert_eq!(w.age(clock.now()), Some(ms(500)));
        w.feed(clock.now());
        assert_eq!(w.poll(clock.now()), Health::Fresh);
        assert_eq!(
            w.stats(),
            WatchdogStats {
                holds: 1,
                timeouts: 1,
                recoveries: 1
            }
        );
    }

    #[test]
    fn silence_from_the_start_times_out() {
        let clock = SimClock::new(Time::from_millis(1000));
        let mut w = Watchdog::new(WatchdogConfig::new(ms(100), ms(500)).unwrap(), clock.now());
        clock.advance(ms(499));
        assert_eq!(w.poll(clock.now()), Health::Waiting);
        clock.advance(ms(1));
        assert_eq!(w.poll(clock.now()), Health::TimedOut);
        assert_eq!(w.stats().timeouts, 1);
    }
}
