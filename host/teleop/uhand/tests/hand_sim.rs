//! The whole robot side: serial frames -> host-built firmware -> TWI -> simulated PCA9685 ->
//! servos (docs/teleop/uhand.md, sections 3-5).

use inhand_teleop_uhand::firmware::{Bus, ChannelLimits, FirmwareConfig, FirmwareSettings};
use inhand_teleop_uhand::hand_sim::{HandInput, HandSim, HandSimConfig, HandSimError};
use inhand_teleop_uhand::pca9685::Pca9685Config;
use inhand_teleop_uhand::protocol::Command;
use inhand_teleop_uhand::servo::{ServoConfig, ServoLoad, ServoSettings};

fn config(board_osc: f64, fw_osc: u32) -> HandSimConfig {
    HandSimConfig {
        firmware: FirmwareConfig::new(FirmwareSettings {
            limits: [ChannelLimits {
                min_deg: 0,
                max_deg: 180,
            }; 6],
            osc_hz: fw_osc,
            ..FirmwareSettings::default()
        })
        .unwrap(),
        bus: Bus::default(),
        pca: Pca9685Config::new(0x40, board_osc).unwrap(),
        servo: ServoConfig::new(ServoSettings::default()).unwrap(),
        initial_deg: [90.0; 6],
    }
}

/// Sends `cmd` once, then runs `ms` milliseconds in 1 ms steps; the angles every step.
fn run(hand: &mut HandSim, cmd: Command, ms: usize) -> Vec<[f64; 6]> {
    let frame = cmd.encode();
    (0..ms)
        .map(|i| {
            let rx: &[u8] = if i == 0 { &frame } else { &[] };
            hand.tick(HandInput {
                rx,
                dt_us: 1000,
                load: [ServoLoad::Free; 6],
            })
            .angles_deg
        })
        .collect()
}

#[test]
fn a_command_moves_the_servos_within_the_latency_budget() {
    let mut hand = HandSim::new(&config(25.0e6, 25_000_000)).unwrap();
    run(&mut hand, Command::SetPulses([1500; 6]), 100);
    // 90 -> 150 degrees on the index: serial 1.5 ms, I2C, PWM period alignment (<= 20 ms),
    // then 60 degrees of travel (slew 500 deg/s, tau 30 ms)
    let trace = run(
        &mut hand,
        Command::SetAngles([90, 150, 90, 90, 90, 90]),
        400,
    );
    let t_onset = trace.iter().position(|a| a[1] > 90.01).unwrap();
    let t_half = trace.iter().position(|a| a[1] >= 120.0).unwrap();
    assert!((2..=24).contains(&t_onset), "onset after {t_onset} ms");
    assert!(
        (t_half - t_onset) as f64 >= 59.0 && (t_half - t_onset) as f64 <= 62.0,
        "{t_onset} .. {t_half}"
    );
    let last = trace.last().unwrap();
    // 2166 us programmed as 444 ticks of 4.88 us = 2167.2 us -> 150.05 degrees
    assert!((last[1] - 150.0).abs() < 0.5, "{last:?}");
    assert!(
        last.iter()
            .enumerate()
            .all(|(i, a)| i == 1 || (a - 90.0).abs() < 0.5)
    );
}

#[test]
fn an_uncalibrated_oscillator_shows_in_the_angle() {
    let mut fast = HandSim::new(&config(26.0e6, 25_000_000)).unwrap();
    let mut calibrated = HandSim::new(&config(26.0e6, 26_000_000)).unwrap();
    let a = *run(&mut fast, Command::SetPulses([1500; 6]), 300)
        .last()
        .unwrap();
    let b = *run(&mut calibrated, Command::SetPulses([1500; 6]), 300)
        .last()
        .unwrap();
    // 1440.5 us instead of 1500: 5.4 degrees short
    assert!((a[0] - 84.6).abs() < 0.3, "{a:?}");
    assert!((b[0] - 90.0).abs() < 0.3, "{b:?}");
}

#[test]
fn the_bus_and_the_board_must_agree_on_the_address() {
    let mut c = config(25.0e6, 25_000_000);
    c.bus.device = Some(0x41);
    assert!(matches!(
        HandSim::new(&c),
        Err(HandSimError::Address { .. })
    ));
}
