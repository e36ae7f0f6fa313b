//! A serial round trip over a pseudo-terminal pair: the Rust encoder writes frames to one
//! end, the host-built firmware reads the other end and answers PING and STATUS through it
//! (docs/teleop/uhand.md, section 2).

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use inhand_teleop_uhand::firmware::{
    Bus, Firmware, FirmwareConfig, FirmwareInput, FirmwareSettings,
};
use inhand_teleop_uhand::protocol::{
    Command, Decoder, Reply, Side, Version, WatchdogState, wire_time_us,
};
use serialport::{SerialPort, TTYPort};

#[test]
fn ping_and_status_over_a_pseudo_terminal() {
    let (mut pc, mut device) = TTYPort::pair().expect("pseudo-terminal pair");
    pc.set_timeout(Duration::from_millis(20)).unwrap();
    device.set_timeout(Duration::from_millis(5)).unwrap();
    let stop = AtomicBool::new(false);
    let replies = std::thread::scope(|s| {
        s.spawn(|| {
            let config = FirmwareConfig::new(FirmwareSettings::default()).unwrap();
            let mut fw = Firmware::new(&config, &Bus::default()).unwrap();
            let mut buf = [0u8; 256];
            while !stop.load(Ordering::Relaxed) {
                let n = match device.read(&mut buf) {
                    Ok(n) => n,
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => 0,
                    Err(e) => panic!("device read: {e}"),
                };
                let dt = wire_time_us(n).ceil() as u64 + 1_000;
                let out = fw.tick(FirmwareInput {
                    rx: &buf[..n],
                    dt_us: dt,
                });
                if !out.tx.is_empty() {
                    device.write_all(&out.tx).unwrap();
                    device.flush().unwrap();
                }
            }
        });
        let mut frames = Command::SetPulses([1500, 1400, 1300, 1200, 1100, 1000]).encode();
        frames.extend(Command::Ping.encode());
        frames.extend(Command::Status.encode());
        pc.write_all(&frames).unwrap();
        pc.flush().unwrap();
        let mut decoder = Decoder::new(Side::Host);
        let mut replies = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut buf = [0u8; 256];
        while replies.len() < 2 && Instant::now() < deadline {
            match pc.read(&mut buf) {
                Ok(n) => replies.extend(decoder.push_all(&buf[..n])),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("pc read: {e}"),
            }
        }
        stop.store(true, Ordering::Relaxed);
        replies
    });
    let replies: Vec<Reply> = replies
        .iter()
        .map(|f| Reply::from_frame(f).unwrap())
        .collect();
    assert_eq!(replies.len(), 2, "{replies:?}");
    assert_eq!(
        replies[0],
        Reply::Pong(Version {
            major: 1,
            minor: 0,
            patch: 0
        })
    );
    let Reply::Status(s) = replies[1] else {
        panic!("{:?}", replies[1])
    };
    assert_eq!(s.rx.frames, 3);
    assert_eq!(s.rx.bad_checksum + s.rx.bad_length + s.rx.noise, 0);
    assert_eq!(s.watchdog, WatchdogState::Active);
    assert!(s.pca_ready);
}
