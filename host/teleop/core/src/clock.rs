//! Time for the teleoperation pipelines: one [`Clock`] trait with a simulated clock that only
//! moves when told to ([`SimClock`]) and the host's monotonic clock ([`MonotonicClock`]).
//!
//! Everything in the core that waits, times out or stamps a message takes a `&dyn Clock`, so a
//! test runs the same code on simulated time: the Arduino Uno's 2 s reset wait after opening
//! the port (MediaPipe-to-uHand paper, Sec. 3.1 and 3.2: an Arduino Uno behind a 115200-baud
//! serial link), watchdog timeouts, reconnect backoff and the fault injector's delays take no
//! wall time there. Time is an integer count of nanoseconds since the clock's start
//! ([`Time`]), so a recorded run replays bit for bit. See `docs/teleop/core.md`, section 5.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A point in time: nanoseconds since the clock's start.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct Time(u64);

impl Time {
    /// The clock's start.
    pub const ZERO: Time = Time(0);

    pub const fn from_nanos(nanos: u64) -> Self {
        Time(nanos)
    }

    /// `micros` microseconds after the start, saturating at the end of the range.
    pub const fn from_micros(micros: u64) -> Self {
        Time(micros.saturating_mul(1_000))
    }

    /// `millis` milliseconds after the start, saturating at the end of the range.
    pub const fn from_millis(millis: u64) -> Self {
        Time(millis.saturating_mul(1_000_000))
    }

    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// This time plus `d`, saturating at the end of the range (584 years).
    pub fn saturating_add(self, d: Duration) -> Time {
        Time(self.0.saturating_add(nanos_of(d)))
    }

    /// How long after `earlier` this time is; zero when `earlier` is later.
    pub fn saturating_since(self, earlier: Time) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0))
    }
}

/// A duration as integer nanoseconds, saturating at `u64::MAX`.
pub fn nanos_of(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum ClockError {
    #[error("simulated time cannot move back from {now:?} to {to:?}")]
    Backwards { now: Time, to: Time },
}

/// A source of time that can also wait.
pub trait Clock {
    /// The current time.
    fn now(&self) -> Time;
    /// Waits `d`: the real clock sleeps, the simulated one moves forward by `d`.
    fn sleep(&self, d: Duration);
}

/// Simulated time: starts at a given time and moves only through [`SimClock::advance`],
/// [`SimClock::set`] or [`Clock::sleep`]. Shareable between threads (an atomic counter).
#[derive(Debug, Default)]
pub struct SimClock {
    nanos: AtomicU64,
}

impl SimClock {
    pub fn new(start: Time) -> Self {
        SimClock {
            nanos: AtomicU64::new(start.0),
        }
    }

    /// Moves time forward by `d` (saturating).
    pub fn advance(&self, d: Duration) {
        let step = nanos_of(d);
        // A single writer is the normal case; fetch_update keeps concurrent advances exact.
        let _ = self
            .nanos
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                Some(n.saturating_add(step))
            });
    }

    /// Moves time to `t`; a `t` earlier than now is refused (time never runs backwards).
    pub fn set(&self, t: Time) -> Result<(), ClockError> {
        self.nanos
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (t.0 >= n).then_some(t.0)
            })
            .map(|_| ())
            .map_err(|now| ClockError::Backwards {
                now: Time(now),
                to: t,
            })
    }
}

impl Clock for SimClock {
    fn now(&self) -> Time {
        Time(self.nanos.load(Ordering::Acquire))
    }

    fn sleep(&self, d: Duration) {
        self.advance(d);
    }
}

/// The host's monotonic clock (`std::time::Instant`), zero at construction.
#[derive(Debug)]
pub struct MonotonicClock {
    start: std::time::Instant,
}

impl MonotonicClock {
    pub fn new() -> Self {
        MonotonicClock {
            start: std::time::Instant::now(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Time {
        Time(nanos_of(self.start.elapsed()))
    }

    fn sleep(&self, d: Duration) {
        std::thread::sleep(d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_moves_only_when_told() {
        let c = SimClock::new(Time::from_millis(5));
        assert_eq!(c.now(), Time::from_millis(5));
        assert_eq!(c.now(), Time::from_millis(5));
        c.sleep(Duration::from_secs(2));
        assert_eq!(c.now().as_nanos(), 2_005_000_000);
        c.advance(Duration::from_nanos(1));
        assert_eq!(c.now().as_nanos(), 2_005_000_001);
        assert_eq!(
            c.set(Time::from_millis(1)),
            Err(ClockError::Backwards {
                now: Time::from_nanos(2_005_000_001),
                to: Time::from_millis(1)
            })
        );
        assert_eq!(c.set(Time::from_millis(3_000)), Ok(()));
        assert_eq!(c.now(), Time::from_millis(3_000));
        c.advance(Duration::MAX);
        assert_eq!(c.now().as_nanos(), u64::MAX);
    }

    #[test]
    fn time_arithmetic_saturates() {
        let t = Time::from_micros(10);
        assert_eq!(
            t.saturating_add(Duration::from_micros(5)),
            Time::from_micros(15)
        );
        assert_eq!(
            t.saturating_since(Time::from_micros(4)),
            Duration::from_micros(6)
        );
        assert_eq!(t.saturating_since(Time::from_micros(40)), Duration::ZERO);
        assert_eq!(Time::from_millis(u64::MAX).as_nanos(), u64::MAX);
    }

    #[test]
    fn monotonic_clock_does_not_run_backwards() {
        let c = MonotonicClock::new();
        let a = c.now();
        c.sleep(Duration::from_millis(2));
        let b = c.now();
        assert!(b.saturating_since(a) >= Duration::from_millis(2));
    }
}
