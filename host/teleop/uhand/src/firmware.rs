//! The uHand firmware's own C code (`firmware/`), compiled for the host and driven from Rust:
//! the UART receive ring and frame parser, clamping and direction per channel, the serial
//! watchdog, STATUS/PING replies and the PCA9685 driver, all running on the host shims
//! (`*_host.c`): a simulated clock, a UART wire at 115200 baud and a TWI bus that records every
//! write and answers with injected faults.
//!
//! The MediaPipe-to-uHand paper (MDPI *Technologies* 2025, Sec. 3) runs an Arduino Uno between
//! the PC and a PCA9685; what the firmware does is described in `docs/teleop/uhand.md`,
//! section 3 ("Firmware").

use thiserror::Error;

use crate::CHANNELS;
use crate::ffi;
use crate::protocol::{Frame, RxCounters};

/// Servo-side limits of one channel, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelLimits {
    pub min_deg: u8,
    pub max_deg: u8,
}

/// What the watchdog does when no valid frame arrived for its timeout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchdogAction {
    /// Keep the last pulses.
    Hold,
    /// Switch the outputs off (LEDn full-off): the servos go limp.
    Detach,
}

/// The firmware's settings as written; [`FirmwareConfig::new`] checks them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirmwareSettings {
    /// Thumb, index, middle, ring, little, wrist.
    pub limits: [ChannelLimits; CHANNELS],
    /// Channels mounted mirrored (angle -> 180 - angle before the limits).
    pub inverted: [bool; CHANNELS],
    pub watchdog_ms: u16,
    pub watchdog: WatchdogAction,
    /// The PCA9685 oscillator calibration.
    pub osc_hz: u32,
    pub pwm_hz: u16,
    pub pca_addr: u8,
}

/// The stock uHand limits, degrees (thumb, index, middle, ring, little, wrist).
pub const STOCK_LIMITS: [(u8, u8); CHANNELS] =
    [(0, 82), (0, 180), (0, 180), (25, 180), (0, 180), (0, 180)];

impl Default for FirmwareSettings {
    /// The AVR build's defaults (`firmware/config.h`).
    fn default() -> Self {
        FirmwareSettings {
            limits: STOCK_LIMITS.map(|(min_deg, max_deg)| ChannelLimits { min_deg, max_deg }),
            inverted: [false; CHANNELS],
            watchdog_ms: 2000,
            watchdog: WatchdogAction::Hold,
            osc_hz: 25_000_000,
            pwm_hz: 50,
            pca_addr: 0x40,
        }
    }
}

/// Errors of the firmware layer.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum FirmwareError {
    #[error(
        "channel {channel}: limits min_deg {min} .. max_deg {max} must satisfy min <= max <= 180"
    )]
    Limits { channel: usize, min: u8, max: u8 },
    #[error("osc_hz {osc_hz} is outside the firmware's 20000000..=30000000")]
    Oscillator { osc_hz: u32 },
    #[error("pwm_hz {pwm_hz} is outside the PCA9685's 24..=1526")]
    PwmFrequency { pwm_hz: u16 },
    #[error("watchdog_ms {watchdog_ms} is outside 1..=60000")]
    Watchdog { watchdog_ms: u16 },
    #[error("I2C address 0x{addr:02X} is not a 7-bit device address (0x08..=0x77)")]
    Address { addr: u8 },
    #[error("the firmware instance could not be allocated")]
    Alloc,
    #[error("the TWI fault table is full (8 rules)")]
    FaultTableFull,
}

/// Checked firmware settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirmwareConfig(FirmwareSettings);

impl FirmwareConfig {
    pub fn new(s: FirmwareSettings) -> Result<Self, FirmwareError> {
        for (channel, l) in s.limits.iter().enumerate() {
            if l.min_deg > l.max_deg || l.max_deg > 180 {
                return Err(FirmwareError::Limits {
                    channel,
                    min: l.min_deg,
                    max: l.max_deg,
                });
            }
        }
        if !(20_000_000..=30_000_000).contains(&s.osc_hz) {
            return Err(FirmwareError::Oscillator { osc_hz: s.osc_hz });
        }
        if !(24..=1526).contains(&s.pwm_hz) {
            return Err(FirmwareError::PwmFrequency { pwm_hz: s.pwm_hz });
        }
        if !(1..=60_000).contains(&s.watchdog_ms) {
            return Err(FirmwareError::Watchdog {
                watchdog_ms: s.watchdog_ms,
            });
        }
        check_address(s.pca_addr)?;
        Ok(FirmwareConfig(s))
    }

    pub fn settings(&self) -> &FirmwareSettings {
        &self.0
    }

    /// The PCA9685 prescale the firmware programs (its own C arithmetic).
    pub fn prescale(&self) -> u8 {
        ffi::pca_prescale(self.0.osc_hz, self.0.pwm_hz)
    }

    /// The LEDn_OFF tick count the firmware writes for `pulse_us` (its own C arithmetic).
    pub fn ticks(&self, pulse_us: u16) -> u16 {
        ffi::pca_ticks(self.0.osc_hz, self.prescale(), pulse_us)
    }
}

fn check_address(addr: u8) -> Result<(), FirmwareError> {
    if (0x08..=0x77).contains(&addr) {
        Ok(())
    } else {
        Err(FirmwareError::Address { addr })
    }
}

/// How an injected TWI fault fails a transaction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwiFailure {
    /// The address is not acknowledged.
    NackAddress,
    /// Data byte `at` (0 = the register byte) is not acknowledged; earlier bytes are.
    NackData { at: u8 },
    /// Arbitration lost or a stuck bus.
    BusError,
}

/// An injected fault: the next `count` transactions (every one when `None`) whose register
/// byte is `register` (any when `None`) fail with `failure`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TwiFault {
    pub register: Option<u8>,
    pub failure: TwiFailure,
    pub count: Option<u32>,
}

/// The simulated I2C bus the firmware writes to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Bus {
    /// The address that acknowledges (the PCA9685's), or `None` for an empty bus.
    pub device: Option<u8>,
    pub faults: Vec<TwiFault>,
}

impl Default for Bus {
    fn default() -> Self {
        Bus {
            device: Some(0x40),
            faults: Vec::new(),
        }
    }
}

/// Outcome of a TWI transaction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TwiResult {
    Ack,
    NackAddress,
    NackData,
    BusError,
}

/// One TWI master write the firmware made.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TwiWrite {
    /// START, microseconds of the firmware's clock.
    pub start_us: u64,
    /// STOP: the device applies what it acknowledged.
    pub end_us: u64,
    pub addr: u8,
    /// Register byte first, then data.
    pub bytes: Vec<u8>,
    /// Leading bytes the device acknowledged.
    pub acked: usize,
    pub result: TwiResult,
}

/// Input of one firmware step.
#[derive(Clone, Copy, Debug)]
pub struct FirmwareInput<'a> {
    /// Bytes the PC sends now; they arrive at 115200 baud, after the ones still on the wire.
    pub rx: &'a [u8],
    /// Time to run, microseconds.
    pub dt_us: u64,
}

/// Output of one firmware step.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FirmwareOutput {
    /// Bytes the firmware transmitted.
    pub tx: Vec<u8>,
    /// TWI writes, in order (the boot sequence comes with the first step).
    pub twi: Vec<TwiWrite>,
    /// The firmware's clock after the step (may run ahead of the target while a TWI write or
    /// a reply is in progress).
    pub now_us: u64,
}

/// The firmware on the host: bytes in, time forward, replies and TWI writes out.
pub struct Firmware {
    host: ffi::Host,
    t_us: u64,
}

impl Firmware {
    /// Boots the firmware (its PCA9685 init runs at time 0) on `bus`.
    pub fn new(config: &FirmwareConfig, bus: &Bus) -> Result<Self, FirmwareError> {
        if let Some(addr) = bus.device {
            check_address(addr)?;
        }
        let mut fw = Firmware {
            host: ffi::Host::new(bus.device).ok_or(FirmwareError::Alloc)?,
            t_us: 0,
        };
        for fault in &bus.faults {
            fw.inject(*fault)?;
        }
        let s = config.settings();
        fw.host.boot(&ffi::BootArgs {
            min_deg: s.limits.map(|l| l.min_deg),
            max_deg: s.limits.map(|l| l.max_deg),
            invert_mask: s
                .inverted
                .iter()
                .enumerate()
                .fold(0u8, |m, (i, &inv)| m | (u8::from(inv) << i)),
            watchdog_detach: s.watchdog == WatchdogAction::Detach,
            watchdog_ms: s.watchdog_ms,
            osc_hz: s.osc_hz,
            pwm_hz: s.pwm_hz,
            pca_addr: s.pca_addr,
        });
        Ok(fw)
    }

    /// Adds a TWI fault from now on.
    pub fn inject(&mut self, fault: TwiFault) -> Result<(), FirmwareError> {
        let (kind, at) = match fault.failure {
            TwiFailure::NackAddress => (1, 0),
            TwiFailure::NackData { at } => (2, at),
            TwiFailure::BusError => (3, 0),
        };
        let reg = fault.register.map_or(0xFFFF, u16::from);
        let count = fault.count.map_or(u32::MAX, |c| c.min(u32::MAX - 1));
        if self.host.inject(reg, kind, at, count) {
            Ok(())
        } else {
            Err(FirmwareError::FaultTableFull)
        }
    }

    /// The caller's clock: the sum of the steps' `dt_us`.
    pub fn time_us(&self) -> u64 {
        self.t_us
    }

    pub fn tick(&mut self, input: FirmwareInput<'_>) -> FirmwareOutput {
        if !input.rx.is_empty() {
            self.host.send(input.rx);
        }
        self.t_us = self.t_us.saturating_add(input.dt_us);
        self.host.run_until(self.t_us);
        FirmwareOutput {
            tx: self.host.take_tx(),
            twi: self
                .host
                .take_twi()
                .iter()
                .map(|r| TwiWrite {
                    start_us: r.t_us,
                    end_us: r.t_end_us,
                    addr: r.addr,
                    bytes: r.data[..usize::from(r.len).min(ffi::TWI_DATA_MAX)].to_vec(),
                    acked: usize::from(r.acked),
                    result: match r.result {
                        0 => TwiResult::Ack,
                        1 => TwiResult::NackAddress,
                        2 => TwiResult::NackData,
                        _ => TwiResult::BusError,
                    },
                })
                .collect(),
            now_us: self.host.now(),
        }
    }
}

/// The firmware's frame parser alone, for checking the Rust [`crate::protocol::Decoder`]
/// against it.
pub struct FirmwareParser(ffi::Parser);

impl FirmwareParser {
    pub fn new() -> Result<Self, FirmwareError> {
        ffi::Parser::new()
            .map(FirmwareParser)
            .ok_or(FirmwareError::Alloc)
    }

    /// Feeds one byte; returns the frames it completed.
    pub fn push(&mut self, byte: u8) -> Vec<Frame> {
        split_frames(&self.0.push(byte))
    }

    /// What the firmware does after a silence on the line: gives up partial frames and lines.
    pub fn flush(&mut self) -> Vec<Frame> {
        split_frames(&self.0.flush())
    }

    pub fn counters(&self) -> RxCounters {
        let c = self.0.counters();
        RxCounters {
            frames: c[0],
            bad_checksum: c[1],
            bad_length: c[2],
            unknown_func: c[3],
            noise: c[4],
            ascii_errors: c[5],
            truncated: c[6],
        }
    }
}

/// `func, len, data...` records to frames.
fn split_frames(raw: &[u8]) -> Vec<Frame> {
    let mut frames = Vec::new();
    let mut rest = raw;
    while let [func, len, tail @ ..] = rest {
        let n = usize::from(*len).min(tail.len());
        frames.push(Frame {
            func: *func,
            data: tail[..n].to_vec(),
        });
        rest = &tail[n..];
    }
    frames
}
