//! The host-built firmware end to end: boot sequence, pulses to PCA9685 ticks, clamping and
//! direction, SET_ANGLES, READ_ANGLE, PING, STATUS counters, receive overflow, the 2 s
//! watchdog and TWI NACKs (docs/teleop/uhand.md, sections 2-4).

mod common;

use common::{boot, channel_writes, idle, replies, send, status};
use inhand_teleop_uhand::firmware::{
    Bus, ChannelLimits, FirmwareSettings, TwiFailure, TwiFault, TwiResult, WatchdogAction,
};
use inhand_teleop_uhand::pca9685::{
    ChannelOutput, MODE1, PRE_SCALE, Pca9685Config, Pca9685Input, Pca9685Sim, tick_us,
};
use inhand_teleop_uhand::protocol::{Command, Reply, Version, WatchdogState, encode_frame};

const FULL_RANGE: FirmwareSettings = FirmwareSettings {
    limits: [ChannelLimits {
        min_deg: 0,
        max_deg: 180,
    }; 6],
    inverted: [false; 6],
    watchdog_ms: 2000,
    watchdog: WatchdogAction::Hold,
    osc_hz: 25_000_000,
    pwm_hz: 50,
    pca_addr: 0x40,
};

#[test]
fn boot_runs_the_init_sequence_with_prescale_121() {
    let mut fw = boot(FirmwareSettings::default(), &Bus::default());
    let out = idle(&mut fw, 5_000);
    let regs: Vec<Vec<u8>> = out.twi.iter().map(|w| w.bytes.clone()).collect();
    assert_eq!(
        regs,
        vec![
            vec![MODE1, 0x10],
            vec![PRE_SCALE, 121],
            vec![MODE1, 0x00],
            vec![MODE1, 0xA0]
        ]
    );
    assert!(
        out.twi
            .iter()
            .all(|w| w.addr == 0x40 && w.result == TwiResult::Ack)
    );
    // 500 us between waking and RESTART; a 2-byte write takes 29 bits at 100 kHz
    assert!(out.twi[3].start_us >= out.twi[2].end_us + 500);
    assert_eq!(out.twi[0].end_us - out.twi[0].start_us, 290);
    let mut pca = Pca9685Sim::new(Pca9685Config::new(0x40, 25.0e6).unwrap());
    let o = pca.tick(Pca9685Input {
        writes: &out.twi,
        now_us: out.now_us,
    });
    assert_eq!(pca.register(PRE_SCALE), 121);
    assert_eq!(
        pca.register(MODE1),
        0x20,
        "awake, auto-increment, restart done"
    );
    assert!((pca.frequency_hz() - 50.03).abs() < 0.01);
    assert!(o.timing.is_some());
    // every output still full-off: no pulses before the first command
    assert!(o.channels.iter().all(|c| *c == ChannelOutput::Off));
}

#[test]
fn pulses_become_the_datasheet_ticks() {
    let mut fw = boot(FULL_RANGE, &Bus::default());
    let boot_twi = idle(&mut fw, 5_000).twi;
    let mut pca = Pca9685Sim::new(Pca9685Config::new(0x40, 25.0e6).unwrap());
    pca.tick(Pca9685Input {
        writes: &boot_twi,
        now_us: 5_000,
    });
    let out = send(
        &mut fw,
        &Command::SetPulses([1500, 500, 2500, 1500, 1500, 1500]).encode(),
    );
    assert_eq!(
        channel_writes(&out.twi),
        vec![(0, 307), (1, 102), (2, 512), (3, 307), (4, 307), (5, 307)]
    );
    let o = pca.tick(Pca9685Input {
        writes: &out.twi,
        now_us: out.now_us,
    });
    let tick = tick_us(25.0e6, 121);
    assert_eq!(
        o.channels[1],
        ChannelOutput::Pulse {
            width_us: 102.0 * tick
        }
    );
    assert_eq!(
        o.channels[2],
        ChannelOutput::Pulse {
            width_us: 512.0 * tick
        }
    );
    // unchanged channels are not written again
    let again = send(
        &mut fw,
        &Command::SetPulses([1500, 500, 2500, 1500, 1500, 1504]).encode(),
    );
    assert_eq!(channel_writes(&again.twi), vec![(5, 308)]);
    // SET_ANGLES is accepted: 90 degrees = 1500 us
    let angles = send(
        &mut fw,
        &Command::SetAngles([90, 0, 180, 90, 90, 90]).encode(),
    );
    assert_eq!(channel_writes(&angles.twi), vec![(5, 307)]);
}

#[test]
fn limits_and_direction_clamp_every_channel() {
    let mut settings = FirmwareSettings::default();
    settings.inverted[2] = true;
    let mut fw = boot(settings, &Bus::default());
    idle(&mut fw, 5_000);
    // thumb 180 -> its 82 degree limit (1411 us), ring 0 -> 25 degrees (778 us), middle
    // inverted: 30 degrees logical is 150 on the servo (2167 us); 3000 us is out of range
    let out = send(
        &mut fw,
        &Command::SetPulses([2500, 1500, 833, 500, 3000, 1500]).encode(),
    );
    let expect = |us: u16| ((u32::from(us) * 250_000 + 610_000) / 1_220_000) as u16;
    assert_eq!(
        channel_writes(&out.twi),
        vec![
            (0, expect(1411)),
            (1, 307),
            (2, expect(2167)),
            (3, expect(778)),
            (4, 512),
            (5, 307)
        ]
    );
    let read = send(&mut fw, &Command::ReadAngle.encode());
    // logical angles after the limits: the middle channel reads back what was asked
    assert_eq!(
        replies(&read.tx),
        vec![Reply::Angles([82, 90, 30, 25, 180, 90])]
    );
    assert_eq!(status(&mut fw).clamped, 3);
}

#[test]
fn ping_answers_with_the_version() {
    let mut fw = boot(FirmwareSettings::default(), &Bus::default());
    let out = send(&mut fw, &Command::Ping.encode());
    assert_eq!(
        replies(&out.tx),
        vec![Reply::Pong(Version {
            major: 1,
            minor: 0,
            patch: 0
        })]
    );
}

#[test]
fn status_counts_every_kind_of_bad_input() {
    let mut fw = boot(FirmwareSettings::default(), &Bus::default());
    let mut stream = vec![0x00, 0x13, 0x77]; // 3 noise bytes
    let mut bad_chk = Command::SetPulses([1500; 6]).encode();
    bad_chk[16] ^= 0x01;
    stream.extend(&bad_chk); // 1 bad checksum, then its 16 other bytes are scanned again
    stream.extend([0xAA, 0x77, 0x02, 0x05]); // SET_PULSES with length 5: bad length
    stream.extend(encode_frame(0x42, &[1, 2, 3]).unwrap()); // unknown function
    stream.extend(b"$P,1500,1500*00\r\n"); // bad ASCII line
    stream.extend(Command::SetAngles([90; 6]).encode()); // 1 good frame
    let mut reference =
        inhand_teleop_uhand::protocol::Decoder::new(inhand_teleop_uhand::protocol::Side::Firmware);
    reference.push_all(&stream);
    send(&mut fw, &stream);
    let s = status(&mut fw);
    let mut expect = reference.counters();
    assert_eq!(expect.bad_checksum, 1);
    assert_eq!(expect.bad_length, 1);
    assert_eq!(expect.unknown_func, 1);
    assert_eq!(expect.ascii_errors, 1);
    assert_eq!(expect.frames, 1);
    expect.frames += 1; // the STATUS request itself
    assert_eq!(s.rx, expect);
    assert_eq!(s.overflows, 0);
    assert_eq!(s.watchdog, WatchdogState::Active);
    assert!(s.pca_ready);
}

#[test]
fn back_to_back_frames_overflow_the_receive_ring_and_50_hz_does_not() {
    // Every frame moves all six channels: 6 writes of 0.56 ms against 1.48 ms of wire time.
    let frames: Vec<u8> = (0..60u16)
        .flat_map(|i| Command::SetPulses([1000 + 10 * i; 6]).encode())
        .collect();
    let mut fw = boot(FULL_RANGE, &Bus::default());
    send(&mut fw, &frames);
    let s = status(&mut fw);
    assert!(s.overflows > 0, "{s:?}");
    assert!(s.rx.frames < 60);

    let mut paced = boot(FULL_RANGE, &Bus::default());
    for i in 0..60u16 {
        paced.tick(inhand_teleop_uhand::firmware::FirmwareInput {
            rx: &Command::SetPulses([1000 + 10 * i; 6]).encode(),
            dt_us: 20_000,
        });
    }
    let s = status(&mut paced);
    assert_eq!((s.overflows, s.rx.frames, s.rx.bad_checksum), (0, 61, 0));
}

#[test]
fn watchdog_holds_after_two_seconds() {
    let mut fw = boot(FULL_RANGE, &Bus::default());
    idle(&mut fw, 5_000);
    let out = fw.tick(inhand_teleop_uhand::firmware::FirmwareInput {
        rx: &Command::SetPulses([1500; 6]).encode(),
        dt_us: 1_990_000,
    });
    assert_eq!(channel_writes(&out.twi).len(), 6);
    // still active 1.99 s after the frame
    let s = status(&mut fw);
    assert_eq!(
        (s.watchdog, s.watchdog_expiries),
        (WatchdogState::Active, 0)
    );
    let quiet = idle(&mut fw, 2_100_000);
    assert!(
        channel_writes(&quiet.twi).is_empty(),
        "hold: outputs untouched"
    );
    let s = status(&mut fw);
    assert_eq!((s.watchdog, s.watchdog_expiries), (WatchdogState::Hold, 1));
    // a motion command takes it back
    send(&mut fw, &Command::SetPulses([1600; 6]).encode());
    assert_eq!(status(&mut fw).watchdog, WatchdogState::Active);
}

#[test]
fn watchdog_detaches_at_two_seconds() {
    let settings = FirmwareSettings {
        watchdog: WatchdogAction::Detach,
        ..FULL_RANGE
    };
    let mut fw = boot(settings, &Bus::default());
    idle(&mut fw, 5_000);
    let cmd = Command::SetPulses([1500; 6]).encode();
    let out = fw.tick(inhand_teleop_uhand::firmware::FirmwareInput {
        rx: &cmd,
        dt_us: 10_000,
    });
    // the frame is complete when its last byte arrived
    let frame_done = 5_000 + inhand_teleop_uhand::protocol::wire_time_us(cmd.len()).ceil() as u64;
    assert_eq!(channel_writes(&out.twi).len(), 6);
    let quiet = idle(&mut fw, 2_500_000);
    let offs: Vec<_> = quiet
        .twi
        .iter()
        .filter(|w| w.bytes.get(4) == Some(&0x10))
        .collect();
    assert_eq!(offs.len(), 6, "full-off on every channel");
    let t = offs[0].start_us;
    assert!(
        (frame_done + 2_000_000..=frame_done + 2_000_000 + 200).contains(&t),
        "detached at {t}, frame done at {frame_done}"
    );
    let s = status(&mut fw);
    assert_eq!(
        (s.watchdog, s.detach_on_timeout),
        (WatchdogState::Detached, true)
    );
}

#[test]
fn nacks_are_retried_three_times_then_the_channel_is_faulted() {
    let mut fw = boot(FULL_RANGE, &Bus::default());
    idle(&mut fw, 5_000);
    // channel 2 (LED2_ON_L = 0x0E) fails twice, then works: retried, not faulted
    fw.inject(TwiFault {
        register: Some(0x0E),
        failure: TwiFailure::NackData { at: 0 },
        count: Some(2),
    })
    .unwrap();
    // channel 3 (0x12) always fails
    fw.inject(TwiFault {
        register: Some(0x12),
        failure: TwiFailure::NackData { at: 3 },
        count: None,
    })
    .unwrap();
    let out = send(&mut fw, &Command::SetPulses([1500; 6]).encode());
    let tries = |reg: u8| out.twi.iter().filter(|w| w.bytes[0] == reg).count();
    assert_eq!(
        [
            tries(0x06),
            tries(0x0A),
            tries(0x0E),
            tries(0x12),
            tries(0x16),
            tries(0x1A)
        ],
        [1, 1, 3, 4, 1, 1]
    );
    let failed: Vec<_> = out
        .twi
        .iter()
        .filter(|w| w.result != TwiResult::Ack)
        .collect();
    assert_eq!(failed.len(), 6);
    assert!(
        failed
            .iter()
            .filter(|w| w.bytes[0] == 0x12)
            .all(|w| w.acked == 3)
    );
    let s = status(&mut fw);
    assert_eq!((s.faulted, s.twi_nacks), (1 << 3, 6));
    // the other channels keep running
    let next = send(&mut fw, &Command::SetPulses([1600; 6]).encode());
    let written: Vec<u8> = channel_writes(&next.twi).iter().map(|w| w.0).collect();
    assert_eq!(written, vec![0, 1, 2, 3, 3, 3, 3, 4, 5]);
    assert_eq!(status(&mut fw).faulted, 1 << 3);
}

#[test]
fn a_missing_pca9685_is_reported_and_found_again() {
    let mut fw = boot(
        FULL_RANGE,
        &Bus {
            device: None,
            faults: vec![],
        },
    );
    let out = idle(&mut fw, 5_000);
    // MODE1 <- SLEEP tried four times, then the init gives up
    assert_eq!(out.twi.len(), 4);
    assert!(out.twi.iter().all(|w| w.result == TwiResult::NackAddress));
    let s = status(&mut fw);
    assert!(!s.pca_ready);
    assert_eq!(s.twi_nacks, 4);
}

#[test]
fn a_bus_error_counts_like_a_nack() {
    let mut fw = boot(
        FULL_RANGE,
        &Bus {
            device: Some(0x40),
            faults: vec![TwiFault {
                register: Some(PRE_SCALE),
                failure: TwiFailure::BusError,
                count: Some(1),
            }],
        },
    );
    let out = idle(&mut fw, 5_000);
    assert_eq!(out.twi[1].result, TwiResult::BusError);
    assert_eq!(out.twi[2].bytes, vec![PRE_SCALE, 121]);
    assert!(status(&mut fw).pca_ready);
}

#[test]
fn a_silence_ends_a_truncated_frame() {
    let mut fw = boot(FULL_RANGE, &Bus::default());
    idle(&mut fw, 5_000);
    // the first 9 bytes of a SET_PULSES frame, then a PING right behind them: the PING waits
    // inside the unfinished candidate until the line has been silent for 5 ms
    let mut bytes = Command::SetPulses([1500; 6]).encode()[..9].to_vec();
    bytes.extend(Command::Ping.encode());
    let first = fw.tick(inhand_teleop_uhand::firmware::FirmwareInput {
        rx: &bytes,
        dt_us: 4_000,
    });
    assert!(first.tx.is_empty());
    let later = idle(&mut fw, 3_000);
    assert_eq!(
        replies(&later.tx),
        vec![Reply::Pong(Version {
            major: 1,
            minor: 0,
            patch: 0
        })]
    );
    let s = status(&mut fw);
    assert_eq!((s.rx.truncated, s.rx.frames), (1, 2));
}
