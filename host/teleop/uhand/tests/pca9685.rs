//! The firmware's PCA9685 arithmetic (its C code) against the closed forms, and the
//! oscillator calibration: real pulse widths on boards whose oscillator is off, with and
//! without `osc_hz` (docs/teleop/uhand.md, section 4).

mod common;

use common::{boot, idle, send};
use inhand_teleop_uhand::firmware::{Bus, ChannelLimits, FirmwareConfig, FirmwareSettings};
use inhand_teleop_uhand::pca9685::{
    ChannelOutput, Pca9685Config, Pca9685Input, Pca9685Sim, prescale_for, tick_us, ticks_for,
};
use inhand_teleop_uhand::protocol::Command;
use proptest::prelude::*;

fn settings(osc_hz: u32, pwm_hz: u16) -> FirmwareSettings {
    FirmwareSettings {
        limits: [ChannelLimits {
            min_deg: 0,
            max_deg: 180,
        }; 6],
        osc_hz,
        pwm_hz,
        ..FirmwareSettings::default()
    }
}

proptest! {
    #[test]
    fn firmware_prescale_is_the_datasheet_rounding(osc in 20_000_000u32..=30_000_000, f in 24u16..=1526) {
        let c = FirmwareConfig::new(settings(osc, f)).unwrap();
        prop_assert_eq!(c.prescale(), prescale_for(f64::from(osc), f64::from(f)));
    }

    #[test]
    fn firmware_ticks_are_the_rounded_quotient(osc in 20_000_000u32..=30_000_000, f in 24u16..=400, pulse in 0u16..=4000) {
        let c = FirmwareConfig::new(settings(osc, f)).unwrap();
        let ps = c.prescale();
        let t = c.ticks(pulse);
        // exact integer form of the C code: the oscillator in 100 Hz units
        let osc_100 = u64::from((osc + 50) / 100);
        let div = 10_000 * (u64::from(ps) + 1);
        let exact = ((u64::from(pulse) * osc_100 + div / 2) / div).min(4095);
        prop_assert_eq!(u64::from(t), exact);
        // and within one tick of the real-valued closed form
        let closed = ticks_for(f64::from(pulse), f64::from(osc), ps);
        prop_assert!((i32::from(t) - i32::from(closed)).abs() <= 1);
    }
}

/// The real pulse width on channel 1 for 1500 us commanded, on a board with `board_osc`, by a
/// firmware that assumes `fw_osc`.
fn real_pulse(board_osc: f64, fw_osc: u32) -> f64 {
    let mut fw = boot(settings(fw_osc, 50), &Bus::default());
    let mut pca = Pca9685Sim::new(Pca9685Config::new(0x40, board_osc).unwrap());
    let boot_twi = idle(&mut fw, 5_000);
    pca.tick(Pca9685Input {
        writes: &boot_twi.twi,
        now_us: boot_twi.now_us,
    });
    let out = send(&mut fw, &Command::SetPulses([1500; 6]).encode());
    match pca
        .tick(Pca9685Input {
            writes: &out.twi,
            now_us: out.now_us,
        })
        .channels[1]
    {
        ChannelOutput::Pulse { width_us } => width_us,
        other => panic!("no pulse: {other:?}"),
    }
}

#[test]
fn oscillator_calibration_removes_the_pulse_error() {
    let mut worst_uncal: f64 = 0.0;
    for seed in 0..16 {
        let board = Pca9685Config::board(0x40, seed).unwrap().osc_hz();
        let uncal = real_pulse(board, 25_000_000) - 1500.0;
        let cal = real_pulse(board, board.round() as u32) - 1500.0;
        // without calibration the error is the oscillator's relative error
        let predicted = 1500.0 * (25.0e6 / board - 1.0);
        let half_tick = tick_us(board, prescale_for(board, 50.0)) / 2.0;
        assert!(
            (uncal - predicted).abs() <= 2.0 * half_tick + 1.0,
            "seed {seed}: {uncal} vs {predicted}"
        );
        assert!(
            cal.abs() <= half_tick + 0.01,
            "seed {seed}: calibrated error {cal} us"
        );
        worst_uncal = worst_uncal.max(uncal.abs());
    }
    // a board 1 MHz off is 4 % off: about 60 us at 1500 us
    let off = real_pulse(26.0e6, 25_000_000) - 1500.0;
    assert!((off + 59.5).abs() < 1.0, "{off}");
    assert!((real_pulse(26.0e6, 26_000_000) - 1500.0).abs() < 2.5);
    assert!(
        worst_uncal > 30.0,
        "the boards drawn should include a bad one: {worst_uncal}"
    );
}
