//! The sender that streams the current `HighCmd` to the Go1 at a fixed rate, as the SDK's
//! examples do with their `udp_send` loop (`dt = 0.002` s, 500 Hz): the robot acts on the newest
//! packet it has, so the pipeline sets the command when it changes (once per camera frame in
//! the quadruped-with-arm paper, Sec. 4.3) and the sender keeps repeating it. A late tick sends one
//! packet and re-phases, it never bursts to catch up. Rates in `docs/teleop/go1.md`, section 7.1.

use std::time::Duration;

use inhand_teleop::clock::Time;
use serde::{Deserialize, Serialize};

use super::highcmd::HighCmd;
use super::{DatagramOut, Go1Error, SDK_PERIOD_US};

/// The sender's period, validated: 1 ms to 100 ms (the SDK example allows 0.001-0.01 s; 100 ms
/// still beats the 200 ms watchdog of section 7.1 twice).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SendPeriod(Duration);

impl SendPeriod {
    pub fn new(period: Duration) -> Result<Self, Go1Error> {
        if (Duration::from_millis(1)..=Duration::from_millis(100)).contains(&period) {
            Ok(SendPeriod(period))
        } else {
            Err(Go1Error::Setting {
                field: "send_period",
                value: period.as_secs_f64(),
                reason: "must be 1 ms to 100 ms",
            })
        }
    }

    /// The SDK examples' 2 ms.
    pub fn sdk() -> Self {
        SendPeriod(Duration::from_micros(SDK_PERIOD_US))
    }

    pub fn get(self) -> Duration {
        self.0
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SenderStats {
    pub sent: u64,
    pub errors: u64,
    pub commands_set: u64,
    /// Ticks that came more than one period late (the stream re-phased).
    pub late: u64,
}

/// Resends the current command every period.
#[derive(Debug)]
pub struct HighCmdSender<O> {
    out: O,
    period: Duration,
    current: HighCmd,
    bytes: [u8; super::highcmd::HIGH_CMD_LEN],
    next_at: Option<Time>,
    stats: SenderStats,
}

impl<O: DatagramOut> HighCmdSender<O> {
    /// Starts with [`HighCmd::idle`] (mode 0, zero velocity).
    pub fn new(out: O, period: SendPeriod) -> Self {
        let current = HighCmd::idle();
        HighCmdSender {
            out,
            period: period.get(),
            bytes: current.encode(),
            current,
            next_at: None,
            stats: SenderStats::default(),
        }
    }

    /// Replaces the command the stream repeats; the next tick sends it.
    pub fn set(&mut self, cmd: HighCmd) {
        self.current = cmd;
        self.bytes = cmd.encode();
        self.stats.commands_set += 1;
    }

    /// Sets the command and sends it at once (a stop goes out without waiting for the period).
    pub fn set_now(&mut self, now: Time, cmd: HighCmd) -> Result<(), Go1Error> {
        self.set(cmd);
        self.send(now)
    }

    pub fn current(&self) -> &HighCmd {
        &self.current
    }

    fn send(&mut self, now: Time) -> Result<(), Go1Error> {
        self.next_at = Some(now.saturating_add(self.period));
        match self.out.send_at(now, &self.bytes) {
            Ok(()) => {
                self.stats.sent += 1;
                Ok(())
            }
            Err(e) => {
                self.stats.errors += 1;
                Err(e)
            }
        }
    }

    /// Sends when a period has passed since the last packet; returns whether it sent.
    pub fn tick(&mut self, now: Time) -> Result<bool, Go1Error> {
        match self.next_at {
            Some(at) if now < at => Ok(false),
            Some(at) => {
                if now.saturating_since(at) >= self.period {
                    self.stats.late += 1;
                    self.send(now)?;
                } else {
                    self.send(now)?;
                    // Keep the phase when on time: the next packet is due one period after the
                    // previous due time.
                    self.next_at = Some(at.saturating_add(self.period));
                }
                Ok(true)
            }
            None => {
                self.send(now)?;
                Ok(true)
            }
        }
    }

    /// When the next packet is due (`None` before the first).
    pub fn next_at(&self) -> Option<Time> {
        self.next_at
    }

    pub fn stats(&self) -> SenderStats {
        self.stats
    }

    /// The packet the stream repeats: the bytes of the last send.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    pub fn out(&self) -> &O {
        &self.out
    }

    pub fn out_mut(&mut self) -> &mut O {
        &mut self.out
    }
}
