//! The Rust encoder against the firmware's own C parser, and the Rust decoder (the parser's
//! plain reference) against it on arbitrary byte streams (docs/teleop/uhand.md, section 2).

use inhand_teleop_uhand::firmware::FirmwareParser;
use inhand_teleop_uhand::protocol::{
    Command, Decoder, Frame, HEADER, RxCounters, Side, encode_ascii, encode_frame, func,
};
use proptest::prelude::*;

fn parse_c(bytes: &[u8]) -> (Vec<Frame>, RxCounters) {
    let mut p = FirmwareParser::new().unwrap();
    let frames = bytes.iter().flat_map(|&b| p.push(b)).collect();
    (frames, p.counters())
}

fn parse_rust(bytes: &[u8]) -> (Vec<Frame>, RxCounters) {
    let mut d = Decoder::new(Side::Firmware);
    let frames = d.push_all(bytes);
    (frames, d.counters())
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        any::<[u16; 6]>().prop_map(Command::SetPulses),
        any::<[u8; 6]>().prop_map(Command::SetAngles),
        Just(Command::ReadAngle),
        Just(Command::Ping),
        Just(Command::Status),
    ]
}

/// Byte streams rich in header bytes, frames, fragments and ASCII lines.
fn stream() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop_oneof![
        3 => any::<u8>().prop_map(|b| vec![b]),
        2 => Just(vec![0xAA]),
        1 => Just(HEADER.to_vec()),
        1 => Just(vec![b'$']),
        1 => Just(vec![b'\n']),
        3 => command().prop_map(|c| c.encode()),
        2 => (command(), 0usize..17).prop_map(|(c, k)| { let f = c.encode(); f[..k.min(f.len())].to_vec() }),
        1 => (any::<u8>(), proptest::collection::vec(any::<u8>(), 0..20))
            .prop_map(|(f, d)| encode_frame(f, &d).unwrap()),
        1 => any::<[u16; 6]>().prop_map(|p| encode_ascii(&p).into_bytes()),
        1 => (any::<[u16; 6]>(), 0usize..40).prop_map(|(p, k)| { let l = encode_ascii(&p).into_bytes(); l[..k.min(l.len())].to_vec() }),
    ];
    proptest::collection::vec(piece, 0..24).prop_map(|v| v.concat())
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn every_command_parses_back_in_the_firmware(c in command()) {
        let bytes = c.encode();
        let (frames, counters) = parse_c(&bytes);
        prop_assert_eq!(frames, vec![Frame { func: c.func(), data: c.data() }]);
        prop_assert_eq!(counters, RxCounters { frames: 1, ..RxCounters::default() });
    }

    #[test]
    fn ascii_lines_parse_as_set_pulses(p in any::<[u16; 6]>()) {
        let (frames, counters) = parse_c(encode_ascii(&p).as_bytes());
        prop_assert_eq!(frames, vec![Frame { func: func::SET_PULSES, data: Command::SetPulses(p).data() }]);
        prop_assert_eq!(counters.frames, 1);
    }

    #[test]
    fn the_rust_decoder_is_the_c_parser(bytes in stream()) {
        prop_assert_eq!(parse_rust(&bytes), parse_c(&bytes));
    }

    #[test]
    fn garbage_before_a_frame_is_skipped_and_counted(
        garbage in proptest::collection::vec(any::<u8>().prop_filter("no header or '$'", |b| *b != 0xAA && *b != b'$'), 0..64),
        c in command(),
    ) {
        let mut bytes = garbage.clone();
        bytes.extend(c.encode());
        let (frames, counters) = parse_c(&bytes);
        prop_assert_eq!(frames, vec![Frame { func: c.func(), data: c.data() }]);
        prop_assert_eq!(counters, RxCounters { frames: 1, noise: garbage.len() as u16, ..RxCounters::default() });
    }

    #[test]
    fn the_rust_decoder_flushes_like_the_c_parser(bytes in stream()) {
        let mut p = FirmwareParser::new().unwrap();
        let mut d = Decoder::new(Side::Firmware);
        let mut c_frames: Vec<Frame> = bytes.iter().flat_map(|&b| p.push(b)).collect();
        let mut r_frames = d.push_all(&bytes);
        c_frames.extend(p.flush());
        r_frames.extend(d.flush());
        prop_assert_eq!((c_frames, p.counters()), (r_frames, d.counters()));
    }

    #[test]
    fn a_truncated_frame_before_a_frame_costs_at_most_a_checksum_collision(
        cut in command(), k in 1usize..17, c in command(),
    ) {
        // the truncated frame is followed by a whole one and then by a silence on the line
        let head = cut.encode();
        let k = k.min(head.len() - 1);
        let mut bytes = head[..k].to_vec();
        bytes.extend(c.encode());
        let mut p = FirmwareParser::new().unwrap();
        let mut frames: Vec<Frame> = bytes.iter().flat_map(|&b| p.push(b)).collect();
        frames.extend(p.flush());
        let counters = p.counters();
        let mut d = Decoder::new(Side::Firmware);
        let mut reference = d.push_all(&bytes);
        reference.extend(d.flush());
        prop_assert_eq!((&frames, counters), (&reference, d.counters()));
        let wanted = Frame { func: c.func(), data: c.data() };
        if frames.last() != Some(&wanted) {
            // only a false frame with a matching checksum, starting in the truncated part, can
            // have swallowed the real one
            prop_assert_eq!(frames.len(), 1);
            prop_assert_ne!(&frames[0], &wanted);
        } else {
            prop_assert!(counters.bad_checksum + counters.bad_length + counters.truncated <= k as u16);
        }
    }
}

#[test]
fn a_frame_inside_a_corrupted_one_is_recovered() {
    // A SET_PULSES header whose 12 data bytes hold a whole PING frame: the checksum fails and
    // the re-scan finds the PING.
    let mut bytes = vec![0xAA, 0x77, func::SET_PULSES, 12];
    bytes.extend(Command::Ping.encode());
    bytes.extend([0x01; 8]);
    let (frames, counters) = parse_c(&bytes);
    assert_eq!(
        frames,
        vec![Frame {
            func: func::PING,
            data: vec![]
        }]
    );
    assert_eq!(counters.bad_checksum, 1);
    assert_eq!(counters.noise, 3 + 8);
    assert_eq!(parse_rust(&bytes), (frames, counters));
}

#[test]
fn lengths_that_do_not_fit_are_rejected_at_once() {
    for bytes in [
        vec![0xAA, 0x77, func::SET_ANGLES, 7],
        vec![0xAA, 0x77, func::PING, 1],
        vec![0xAA, 0x77, 0x55, 17],
    ] {
        let (frames, counters) = parse_c(&bytes);
        assert!(frames.is_empty());
        assert_eq!((counters.bad_length, counters.noise), (1, 3));
    }
}
