//! Helpers of the uHand integration tests: boot the host-built firmware, run it, ask it.
//! Each test binary uses a subset of them.
#![allow(dead_code)]

use inhand_teleop_uhand::firmware::{
    Bus, Firmware, FirmwareConfig, FirmwareInput, FirmwareOutput, FirmwareSettings, TwiWrite,
};
use inhand_teleop_uhand::protocol::{Command, Decoder, Reply, Side, Status, wire_time_us};

pub fn boot(settings: FirmwareSettings, bus: &Bus) -> Firmware {
    Firmware::new(&FirmwareConfig::new(settings).unwrap(), bus).unwrap()
}

/// Sends `bytes` and runs long enough for them to arrive and be handled (wire time + 10 ms).
pub fn send(fw: &mut Firmware, bytes: &[u8]) -> FirmwareOutput {
    let dt = wire_time_us(bytes.len()).ceil() as u64 + 10_000;
    fw.tick(FirmwareInput {
        rx: bytes,
        dt_us: dt,
    })
}

/// Runs `dt_us` with nothing received.
pub fn idle(fw: &mut Firmware, dt_us: u64) -> FirmwareOutput {
    fw.tick(FirmwareInput { rx: &[], dt_us })
}

/// The replies in `tx`.
pub fn replies(tx: &[u8]) -> Vec<Reply> {
    Decoder::new(Side::Host)
        .push_all(tx)
        .iter()
        .map(|f| Reply::from_frame(f).unwrap())
        .collect()
}

pub fn status(fw: &mut Firmware) -> Status {
    let out = send(fw, &Command::Status.encode());
    match replies(&out.tx).as_slice() {
        [Reply::Status(s)] => *s,
        other => panic!("expected one STATUS reply, got {other:?}"),
    }
}

/// The channel writes (register LEDn_ON_L) in `twi`: (channel, OFF tick word with the full-off bit).
pub fn channel_writes(twi: &[TwiWrite]) -> Vec<(u8, u16)> {
    twi.iter()
        .filter(|w| w.bytes.len() == 5 && (0x06..0x46).contains(&w.bytes[0]))
        .map(|w| {
            (
                (w.bytes[0] - 0x06) / 4,
                u16::from_le_bytes([w.bytes[3], w.bytes[4]]),
            )
        })
        .collect()
}
