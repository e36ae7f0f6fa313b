//! A simulated NXP PCA9685 16-channel 12-bit PWM controller at register level, fed by the TWI
//! writes the firmware makes: MODE1 (RESTART, AI, SLEEP), MODE2 (INVRT), LEDn_ON/OFF with the
//! full-on/full-off bits, ALL_LED, PRE_SCALE (writable only while SLEEP), auto-increment, the
//! 500 us oscillator start-up, and the oscillator's error: every board runs at its own
//! frequency, so the real pulse widths differ from the ones the firmware computed unless its
//! `osc_hz` calibration matches the board.
//!
//! The MediaPipe-to-uHand paper (MDPI *Technologies* 2025, Sec. 3) drives its servos from a
//! PCA9685 but gives no register settings; they are in `docs/teleop/uhand.md`, section 4
//! ("PCA9685").

use thiserror::Error;

use crate::firmware::{TwiResult, TwiWrite};

pub const MODE1: u8 = 0x00;
pub const MODE2: u8 = 0x01;
pub const LED0_ON_L: u8 = 0x06;
/// LED15_OFF_H: the last channel register; auto-increment wraps from here to MODE1.
pub const LED15_OFF_H: u8 = 0x45;
pub const ALL_LED_ON_L: u8 = 0xFA;
pub const PRE_SCALE: u8 = 0xFE;

pub const MODE1_RESTART: u8 = 0x80;
pub const MODE1_AI: u8 = 0x20;
pub const MODE1_SLEEP: u8 = 0x10;
pub const MODE2_INVRT: u8 = 0x10;
/// Bit 4 of LEDn_ON_H (full on) and LEDn_OFF_H (full off).
pub const FULL_BIT: u8 = 0x10;

/// Oscillator start-up after SLEEP is cleared, microseconds.
pub const WAKE_US: u64 = 500;
/// Nominal internal oscillator, Hz.
pub const NOMINAL_OSC_HZ: f64 = 25.0e6;
/// Range the per-board oscillator is drawn from, Hz.
pub const BOARD_OSC_RANGE_HZ: (u32, u32) = (24_000_000, 26_500_000);

/// Errors of the PCA9685 model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Pca9685Error {
    #[error("oscillator {osc_hz} Hz is not in 1 MHz..=50 MHz")]
    Oscillator { osc_hz: f64 },
    #[error("I2C address 0x{addr:02X} is not a 7-bit device address (0x08..=0x77)")]
    Address { addr: u8 },
}

/// A board: its I2C address and its true oscillator frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pca9685Config {
    addr: u8,
    osc_hz: f64,
}

impl Pca9685Config {
    pub fn new(addr: u8, osc_hz: f64) -> Result<Self, Pca9685Error> {
        if !(0x08..=0x77).contains(&addr) {
            return Err(Pca9685Error::Address { addr });
        }
        if !(1.0e6..=50.0e6).contains(&osc_hz) {
            return Err(Pca9685Error::Oscillator { osc_hz });
        }
        Ok(Pca9685Config { addr, osc_hz })
    }

    /// A board at `addr` whose oscillator is drawn from U[24, 26.5] MHz by `seed`.
    pub fn board(addr: u8, seed: u64) -> Result<Self, Pca9685Error> {
        let mut rng = inhand_rng::Rng::new(seed);
        let span = (BOARD_OSC_RANGE_HZ.1 - BOARD_OSC_RANGE_HZ.0) as usize + 1;
        let osc = BOARD_OSC_RANGE_HZ.0 + rng.below(span) as u32;
        Pca9685Config::new(addr, f64::from(osc))
    }

    pub fn addr(&self) -> u8 {
        self.addr
    }

    pub fn osc_hz(&self) -> f64 {
        self.osc_hz
    }
}

/// Datasheet prescale: `round(osc / (4096 f)) - 1`, limited to 3..=255.
pub fn prescale_for(osc_hz: f64, pwm_hz: f64) -> u8 {
    ((osc_hz / (4096.0 * pwm_hz)).round() - 1.0).clamp(3.0, 255.0) as u8
}

/// One counter tick, microseconds, at `prescale` on an oscillator of `osc_hz`.
pub fn tick_us(osc_hz: f64, prescale: u8) -> f64 {
    1.0e6 * (f64::from(prescale) + 1.0) / osc_hz
}

/// `round(pulse / tick)`, limited to 4095: the ticks a driver assuming `osc_hz` programs.
pub fn ticks_for(pulse_us: f64, osc_hz: f64, prescale: u8) -> u16 {
    (pulse_us / tick_us(osc_hz, prescale))
        .round()
        .clamp(0.0, 4095.0) as u16
}

/// The PWM counter's timing while the outputs run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PwmTiming {
    pub period_us: f64,
    /// A period start (the counter passes 0 at origin + k * period).
    pub origin_us: f64,
}

/// What one output drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ChannelOutput {
    /// Constantly low: no pulses.
    Off,
    /// Constantly high: no pulses either.
    On,
    /// A pulse of `width_us` every period.
    Pulse { width_us: f64 },
}

/// The outputs at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pca9685Output {
    /// `None` while the outputs do not run (asleep, oscillator starting, restart pending).
    pub timing: Option<PwmTiming>,
    pub channels: [ChannelOutput; 16],
}

/// Counters of the model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Pca9685Stats {
    /// Transactions addressed to this device that it acknowledged (at least the register byte).
    pub writes: u64,
    /// PRE_SCALE writes ignored because SLEEP was clear.
    pub ignored_prescale: u64,
    /// Transactions whose address this device acknowledged but whose data failed (data NACK or
    /// bus error: the acknowledged bytes are latched).
    pub failed: u64,
}

/// Input of one step: the TWI writes since the last step, in order.
#[derive(Clone, Copy, Debug)]
pub struct Pca9685Input<'a> {
    pub writes: &'a [TwiWrite],
    /// The time the outputs are reported for.
    pub now_us: u64,
}

/// The simulated controller.
#[derive(Clone, Debug)]
pub struct Pca9685Sim {
    config: Pca9685Config,
    regs: [u8; 256],
    /// Oscillator running since this time (SLEEP clear).
    awake_since: Option<u64>,
    /// SLEEP was set while the outputs ran: they stay off until RESTART is written with 1.
    restart_pending: bool,
    stats: Pca9685Stats,
}

impl Pca9685Sim {
    /// The power-on state: MODE1 = SLEEP | ALLCALL, MODE2 = OUTDRV, every LEDn full off,
    /// PRE_SCALE = 30 (200 Hz).
    pub fn new(config: Pca9685Config) -> Self {
        let mut regs = [0u8; 256];
        regs[usize::from(MODE1)] = 0x11;
        regs[usize::from(MODE2)] = 0x04;
        for ch in 0..16 {
            regs[usize::from(LED0_ON_L) + 4 * ch + 3] = FULL_BIT;
        }
        regs[usize::from(PRE_SCALE)] = 30;
        Pca9685Sim {
            config,
            regs,
            awake_since: None,
            restart_pending: false,
            stats: Pca9685Stats::default(),
        }
    }

    pub fn config(&self) -> &Pca9685Config {
        &self.config
    }

    pub fn stats(&self) -> Pca9685Stats {
        self.stats
    }

    /// A register as a read would return it (MODE1 bit 7 reads the pending restart; ALL_LED
    /// registers read 0).
    pub fn register(&self, reg: u8) -> u8 {
        match reg {
            MODE1 => {
                (self.regs[0] & !MODE1_RESTART)
                    | if self.restart_pending {
                        MODE1_RESTART
                    } else {
                        0
                    }
            }
            0xFA..=0xFD => 0,
            _ => self.regs[usize::from(reg)],
        }
    }

    /// The true PWM frequency for the programmed prescale, Hz.
    pub fn frequency_hz(&self) -> f64 {
        1.0e6 / (4096.0 * tick_us(self.config.osc_hz, self.regs[usize::from(PRE_SCALE)]))
    }

    fn sleeping(&self) -> bool {
        self.regs[usize::from(MODE1)] & MODE1_SLEEP != 0
    }

    fn running(&self, now_us: u64) -> bool {
        !self.restart_pending && self.awake_since.is_some_and(|t| now_us >= t + WAKE_US)
    }

    /// Applies one TWI write at its STOP time (`end_us`): the bytes the device acknowledged.
    pub fn apply(&mut self, w: &TwiWrite) {
        if w.addr != self.config.addr || w.result == TwiResult::NackAddress {
            return;
        }
        let acked = w.acked.min(w.bytes.len());
        if w.result != TwiResult::Ack {
            self.stats.failed += 1;
        }
        let Some((&reg, data)) = w.bytes[..acked].split_first() else {
            return;
        };
        if w.result == TwiResult::Ack {
            self.stats.writes += 1;
        }
        let mut ptr = reg;
        for &b in data {
            self.write_register(ptr, b, w.end_us);
            if self.regs[usize::from(MODE1)] & MODE1_AI != 0 {
                ptr = match ptr {
                    LED15_OFF_H | 0xFF => MODE1,
                    p => p + 1,
                };
            }
        }
    }

    fn write_register(&mut self, reg: u8, value: u8, t_us: u64) {
        match reg {
            MODE1 => {
                let was_running = self.running(t_us);
                if value & MODE1_RESTART != 0 {
                    self.restart_pending = false;
                }
                let sleep = value & MODE1_SLEEP != 0;
                if sleep && !self.sleeping() {
                    self.awake_since = None;
                    self.restart_pending = was_running;
                } else if !sleep && self.sleeping() {
                    self.awake_since = Some(t_us);
                }
                self.regs[0] = value & !MODE1_RESTART;
            }
            PRE_SCALE => {
                if self.sleeping() {
                    self.regs[usize::from(PRE_SCALE)] = value.max(3);
                } else {
                    self.stats.ignored_prescale += 1;
                }
            }
            0xFA..=0xFD => {
                let k = usize::from(reg - ALL_LED_ON_L);
                for ch in 0..16 {
                    self.regs[usize::from(LED0_ON_L) + 4 * ch + k] = value;
                }
            }
            0x01..=LED15_OFF_H => self.regs[usize::from(reg)] = value,
            // reserved registers and the test-mode register 0xFF: ignored
            _ => {}
        }
    }

    /// The outputs at `now_us`.
    pub fn output(&self, now_us: u64) -> Pca9685Output {
        let mut channels = [ChannelOutput::Off; 16];
        if !self.running(now_us) {
            return Pca9685Output {
                timing: None,
                channels,
            };
        }
        let tick = tick_us(self.config.osc_hz, self.regs[usize::from(PRE_SCALE)]);
        let period_us = 4096.0 * tick;
        let invert = self.regs[usize::from(MODE2)] & MODE2_INVRT != 0;
        for (ch, out) in channels.iter_mut().enumerate() {
            let r = &self.regs[usize::from(LED0_ON_L) + 4 * ch..][..4];
            let on = u16::from(r[1] & 0x0F) << 8 | u16::from(r[0]);
            let off = u16::from(r[3] & 0x0F) << 8 | u16::from(r[2]);
            let level = if r[3] & FULL_BIT != 0 {
                ChannelOutput::Off
            } else if r[1] & FULL_BIT != 0 {
                ChannelOutput::On
            } else {
                match off.wrapping_sub(on) & 0x0FFF {
                    0 => ChannelOutput::Off,
                    t => ChannelOutput::Pulse {
                        width_us: f64::from(t) * tick,
                    },
                }
            };
            *out = match (invert, level) {
                (false, l) => l,
                (true, ChannelOutput::Off) => ChannelOutput::On,
                (true, ChannelOutput::On) => ChannelOutput::Off,
                (true, ChannelOutput::Pulse { width_us }) => ChannelOutput::Pulse {
                    width_us: period_us - width_us,
                },
            };
        }
        Pca9685Output {
            timing: self.awake_since.map(|t| PwmTiming {
                period_us,
                origin_us: (t + WAKE_US) as f64,
            }),
            channels,
        }
    }

    /// Applies the step's writes, then reports the outputs at `now_us`.
    pub fn tick(&mut self, input: Pca9685Input<'_>) -> Pca9685Output {
        for w in input.writes {
            self.apply(w);
        }
        self.output(input.now_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(bytes: &[u8], t: u64) -> TwiWrite {
        TwiWrite {
            start_us: t,
            end_us: t,
            addr: 0x40,
            bytes: bytes.to_vec(),
            acked: bytes.len(),
            result: TwiResult::Ack,
        }
    }

    fn sim() -> Pca9685Sim {
        Pca9685Sim::new(Pca9685Config::new(0x40, NOMINAL_OSC_HZ).unwrap())
    }

    #[test]
    fn datasheet_numbers_at_50_hz() {
        assert_eq!(prescale_for(25.0e6, 50.0), 121);
        assert_eq!(ticks_for(1500.0, 25.0e6, 121), 307);
        assert_eq!(ticks_for(500.0, 25.0e6, 121), 102);
        assert_eq!(ticks_for(2500.0, 25.0e6, 121), 512);
    }

    #[test]
    fn prescale_is_writable_only_while_asleep() {
        let mut s = sim();
        s.apply(&write(&[PRE_SCALE, 121], 0));
        assert_eq!(s.register(PRE_SCALE), 121);
        s.apply(&write(&[MODE1, 0x00], 10));
        s.apply(&write(&[PRE_SCALE, 50], 20));
        assert_eq!(s.register(PRE_SCALE), 121);
        assert_eq!(s.stats().ignored_prescale, 1);
    }

    #[test]
    fn outputs_start_500_us_after_wake_and_sleep_needs_restart() {
        let mut s = sim();
        s.apply(&write(&[MODE1, MODE1_AI], 1000));
        s.apply(&write(&[LED0_ON_L, 0, 0, 0x33, 0x01], 1000));
        assert_eq!(s.output(1499).timing, None);
        let out = s.output(1500);
        let t = out.timing.unwrap();
        assert_eq!(t.origin_us, 1500.0);
        let tick = tick_us(25.0e6, 30);
        assert_eq!(
            out.channels[0],
            ChannelOutput::Pulse {
                width_us: 307.0 * tick
            }
        );
        assert_eq!(out.channels[1], ChannelOutput::Off);
        s.apply(&write(&[MODE1, MODE1_AI | MODE1_SLEEP], 2000));
        assert_eq!(s.register(MODE1) & MODE1_RESTART, MODE1_RESTART);
        s.apply(&write(&[MODE1, MODE1_AI], 3000));
        assert_eq!(s.output(4000).timing, None, "restart pending");
        s.apply(&write(&[MODE1, MODE1_AI | MODE1_RESTART], 4000));
        assert!(s.output(4000).timing.is_some());
    }

    #[test]
    fn auto_increment_wraps_and_all_led_writes_every_channel() {
        let mut s = sim();
        s.apply(&write(&[MODE1, MODE1_AI], 0));
        s.apply(&write(&[LED15_OFF_H, 0x10, 0x11, 0x04], 0));
        assert_eq!(s.register(LED15_OFF_H), 0x10);
        assert_eq!(s.register(MODE1) & MODE1_AI, 0, "wrapped to MODE1");
        assert_eq!(s.register(MODE2), 0x04);
        s.apply(&write(&[ALL_LED_ON_L + 2, 0x55], 0));
        for ch in 0..16u8 {
            assert_eq!(s.register(LED0_ON_L + 4 * ch + 2), 0x55);
        }
        // without AI every byte lands in the same register
        s.apply(&write(&[LED0_ON_L, 1, 2, 3], 0));
        assert_eq!(s.register(LED0_ON_L), 3);
        assert_eq!(s.register(LED0_ON_L + 1), 0);
    }

    #[test]
    fn partial_writes_latch_only_acknowledged_bytes() {
        let mut s = sim();
        s.apply(&write(&[MODE1, MODE1_AI], 0));
        let mut w = write(&[LED0_ON_L, 0, 0, 0x33, 0x01], 0);
        w.result = TwiResult::NackData;
        w.acked = 4;
        s.apply(&w);
        assert_eq!(s.register(LED0_ON_L + 2), 0x33);
        assert_eq!(s.register(LED0_ON_L + 3), FULL_BIT, "OFF_H not latched");
        assert_eq!(s.stats().failed, 1);
        let mut other = write(&[LED0_ON_L + 2, 0x44], 0);
        other.addr = 0x41;
        s.apply(&other);
        assert_eq!(s.register(LED0_ON_L + 2), 0x33);
    }

    #[test]
    fn board_oscillators_come_from_the_range() {
        let mut seen = Vec::new();
        for seed in 0..64 {
            let osc = Pca9685Config::board(0x40, seed).unwrap().osc_hz();
            assert!((24.0e6..=26.5e6).contains(&osc));
            seen.push(osc);
        }
        assert_eq!(Pca9685Config::board(0x40, 7), Pca9685Config::board(0x40, 7));
        let spread = seen.iter().cloned().fold(f64::MIN, f64::max)
            - seen.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread > 1.5e6, "spread {spread}");
    }
}
