//! The 112-byte weight record and the 4,816-byte stream of design.md section 4: byte layout, round
//! trips, and every refusal of `RecordStream::from_bytes` naming the record index, layer and
//! feature.

use inhand_tests::{ACC_LIMIT, SplitMix, sample_stream, stream};
use proptest::prelude::*;
use proptest::test_runner::Config;
use quant::network::{LANES, Network, RECORD_BYTES, TAPS};
use quant::{QuantError, RecordStream, WeightRecord};

/// Stream bytes of one inference.
const STREAM_BYTES: usize = 4_816;

/// `(layer name, Cin, feature)` of every record index, written out from design.md section 4.
fn owner(index: usize) -> (&'static str, usize, usize) {
    match index {
        0..=11 => ("conv1", 3, index),
        12..=23 => ("conv2", 12, index - 12),
        24..=35 => ("conv3", 12, index - 24),
        36..=41 => ("conv4", 12, index - 36),
        42 => ("conv5", 6, 0),
        _ => panic!("record {index} is beyond the stream"),
    }
}

/// Decode `bytes`, expecting a `Record` error; returns `(index, layer, feature, message)`.
fn refusal(bytes: &[u8]) -> (usize, &'static str, usize, String) {
    match RecordStream::from_bytes(bytes) {
        Err(e @ QuantError::Record { .. }) => {
            let msg = e.to_string();
            let QuantError::Record {
                index,
                layer,
                feature,
                ..
            } = e
            else {
                unreachable!()
            };
            (index, layer, feature, msg)
        }
        Err(e) => panic!("wrong error kind: {e}"),
        Ok(_) => panic!("invalid stream accepted"),
    }
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

#[test]
fn stream_is_4816_bytes() {
    assert_eq!(
        Network::inhand().record_count() * RECORD_BYTES,
        STREAM_BYTES
    );
    assert_eq!(sample_stream().to_bytes().len(), STREAM_BYTES);
}

/// Field positions of design.md section 4, byte by byte.
#[test]
fn record_layout() {
    let mut r = WeightRecord {
        bias: -2,
        bias_shift: 9,
        out_shift: 31,
        ..WeightRecord::default()
    };
    for c in 0..LANES {
        for ky in 0..3 {
            for kx in 0..3 {
                r.weights[c * 9 + ky * 3 + kx] = (c * 10 + ky * 3 + kx) as i8 - 60;
            }
        }
    }
    let b = r.to_bytes();
    assert_eq!(b.len(), 112);
    assert_eq!(b[0] as i8, -60); // c 0, ky 0, kx 0
    assert_eq!(b[5] as i8, 5 - 60); // c 0, ky 1, kx 2
    assert_eq!(b[9 * 7 + 3 * 2 + 1] as i8, 70 + 7 - 60); // c 7, ky 2, kx 1
    assert_eq!(b[107] as i8, 110 + 8 - 60); // c 11, ky 2, kx 2
    assert_eq!(&b[108..110], &[0xFE, 0xFF]); // -2 little-endian
    assert_eq!(b[110], 9);
    assert_eq!(b[111], 31);
    assert_eq!(r.weight(7, 7), (70 + 7 - 60) as i8);
    assert_eq!(WeightRecord::from_bytes(&b), r);
    let mut neg = WeightRecord {
        bias: 0x1234,
        ..WeightRecord::default()
    };
    neg.weights[0] = -128;
    let nb = neg.to_bytes();
    assert_eq!((nb[0], nb[108], nb[109]), (0x80, 0x34, 0x12));
}

proptest! {
    #![proptest_config(config(256))]

    /// Any 112 bytes decode and encode back to themselves, and any record round-trips.
    #[test]
    fn record_round_trip(bytes in proptest::collection::vec(any::<u8>(), RECORD_BYTES)) {
        let b: [u8; RECORD_BYTES] = bytes.try_into().unwrap();
        let r = WeightRecord::from_bytes(&b);
        prop_assert_eq!(r.to_bytes(), b);
        prop_assert_eq!(WeightRecord::from_bytes(&r.to_bytes()), r);
        prop_assert_eq!(r.bias, i16::from_le_bytes([b[108], b[109]]));
        prop_assert_eq!((r.bias_shift, r.out_shift), (b[110], b[111]));
    }

    /// The accumulator bound is sum |w| * 255 + |bias| << bias_shift + rounding constant.
    #[test]
    fn accumulator_bound_formula(bytes in proptest::collection::vec(any::<u8>(), RECORD_BYTES)) {
        let mut b: [u8; RECORD_BYTES] = bytes.try_into().unwrap();
        b[110] %= 16;
        b[111] %= 32;
        let r = WeightRecord::from_bytes(&b);
        let taps: u64 = b[..108].iter().map(|&w| (w as i8).unsigned_abs() as u64 * 255).sum();
        let bias = (r.bias as i32).unsigned_abs() as u64 * (1 << r.bias_shift);
        let round = if r.out_shift == 0 { 0 } else { 1u64 << (r.out_shift - 1) };
        prop_assert_eq!(r.accumulator_bound(), taps + bias + round);
    }
}

proptest! {
    #![proptest_config(config(48))]

    /// Valid streams survive `to_bytes` / `from_bytes` unchanged.
    #[test]
    fn stream_round_trip(s in stream()) {
        let bytes = s.to_bytes();
        prop_assert_eq!(bytes.len(), STREAM_BYTES);
        for (i, r) in s.records().iter().enumerate() {
            prop_assert_eq!(&bytes[i * RECORD_BYTES..(i + 1) * RECORD_BYTES], &r.to_bytes()[..]);
        }
        let back = RecordStream::from_bytes(&bytes).unwrap();
        prop_assert_eq!(&back, &s);
        prop_assert_eq!(back.to_bytes(), bytes);
        for (i, spec) in Network::inhand().convs().iter().enumerate() {
            prop_assert_eq!(s.conv(i), &s.records()[spec.first_record..spec.first_record + spec.cout]);
        }
    }

    /// A shift out of range in any one record is refused naming that record.
    #[test]
    fn shift_out_of_range(index in 0usize..43, bias_side in any::<bool>(), over in 0u8..=3) {
        let mut bytes = sample_stream().to_bytes();
        let (layer, _, feature) = owner(index);
        let at = index * RECORD_BYTES + if bias_side { 110 } else { 111 };
        let bad = if bias_side { 16 + over } else { 32 + over };
        bytes[at] = bad;
        let (i, l, f, msg) = refusal(&bytes);
        prop_assert_eq!((i, l, f), (index, layer, feature));
        let field = if bias_side { "bias_shift" } else { "out_shift" };
        let max = if bias_side { 15 } else { 31 };
        prop_assert_eq!(
            msg,
            format!("record {index} ({layer} feature {feature}): {field} {bad} is above {max}")
        );
    }

    /// A non-zero weight on an input feature the layer does not have is refused.
    #[test]
    fn weight_beyond_cin(index in 0usize..43, pick in any::<u64>(), value in any::<i8>()) {
        prop_assume!(value != 0);
        let (layer, cin, feature) = owner(index);
        prop_assume!(cin < LANES);
        let byte = cin * TAPS + (pick as usize) % ((LANES - cin) * TAPS);
        let mut bytes = sample_stream().to_bytes();
        bytes[index * RECORD_BYTES + byte] = value as u8;
        let (i, l, f, msg) = refusal(&bytes);
        prop_assert_eq!((i, l, f), (index, layer, feature));
        prop_assert_eq!(
            msg,
            format!(
                "record {index} ({layer} feature {feature}): weight byte {byte} (input feature {}) \
                 is {value} but the layer has only {cin} inputs",
                byte / TAPS
            )
        );
    }

    /// A record whose accumulator can reach 2^31 is refused, with the bound in the message.
    #[test]
    fn accumulator_bound_refused(index in 0usize..43, negative in any::<bool>(), extra in 0u8..=127) {
        let (layer, cin, feature) = owner(index);
        let mut r = WeightRecord {
            bias: if negative { i16::MIN } else { i16::MAX },
            bias_shift: 15,
            out_shift: 31,
            ..WeightRecord::default()
        };
        // 2^30 from the rounding constant, 2^30 (or 2^30 - 2^15) from the bias; the taps push
        // the positive case over: 129 * 255 > 2^15.
        let taps = 129 + extra as usize;
        for (k, w) in r.weights[..cin * TAPS].iter_mut().enumerate() {
            *w = (taps / (cin * TAPS) + usize::from(k < taps % (cin * TAPS))) as i8;
        }
        let bound = r.accumulator_bound();
        prop_assert!(bound >= ACC_LIMIT);
        let mut bytes = sample_stream().to_bytes();
        bytes[index * RECORD_BYTES..(index + 1) * RECORD_BYTES].copy_from_slice(&r.to_bytes());
        let (i, l, f, msg) = refusal(&bytes);
        prop_assert_eq!((i, l, f), (index, layer, feature));
        prop_assert_eq!(
            msg,
            format!("record {index} ({layer} feature {feature}): accumulator can reach {bound}, not below 2^31")
        );
    }

    /// Any length but 4,816 is refused, naming the stream and both sizes.
    #[test]
    fn wrong_length(len in 0usize..10_000) {
        prop_assume!(len != STREAM_BYTES);
        let mut rng = SplitMix(len as u64);
        let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        let (i, l, f, msg) = refusal(&bytes);
        prop_assert_eq!((i, l, f), (len / RECORD_BYTES, "stream", 0));
        prop_assert_eq!(
            msg,
            format!(
                "record {} (stream feature 0): stream is {len} bytes, expected 4816 (43 records of 112)",
                len / RECORD_BYTES
            )
        );
    }
}

/// The exact edge of the bound: 2^31 - 128 is accepted, 2^31 and 2^31 + 127 are refused.
#[test]
fn accumulator_bound_edge() {
    let base = sample_stream();
    let with = |r: WeightRecord| {
        let mut all = base.records().to_vec();
        all[20] = r;
        RecordStream::new(all)
    };
    // 2^30 (rounding) + (2^15 - 1) << 15 + 128 * 255 = 2^31 - 2^15 + 32640 = 2^31 - 128.
    let mut r = WeightRecord {
        bias: i16::MAX,
        bias_shift: 15,
        out_shift: 31,
        ..WeightRecord::default()
    };
    r.weights[..64].fill(2);
    assert_eq!(r.accumulator_bound(), ACC_LIMIT - 128);
    with(r).expect("2^31 - 128 fits");
    r.weights[64] = -1;
    assert_eq!(r.accumulator_bound(), ACC_LIMIT + 127);
    assert!(with(r).is_err());
    // Exactly 2^31: i16::MIN << 15 and the rounding constant, no taps.
    let r = WeightRecord {
        bias: i16::MIN,
        bias_shift: 15,
        out_shift: 31,
        ..WeightRecord::default()
    };
    assert_eq!(r.accumulator_bound(), ACC_LIMIT);
    let err = with(r).unwrap_err().to_string();
    assert_eq!(
        err,
        "record 20 (conv2 feature 8): accumulator can reach 2147483648, not below 2^31"
    );
}

/// The first bad record is the one reported, and the maximum shifts themselves are accepted.
#[test]
fn first_bad_record_is_named_and_maxima_accepted() {
    let mut bytes = sample_stream().to_bytes();
    for i in 0..43 {
        bytes[i * RECORD_BYTES + 110] = 0;
        bytes[i * RECORD_BYTES + 111] = 0;
    }
    bytes[7 * RECORD_BYTES + 110] = 15;
    bytes[9 * RECORD_BYTES + 111] = 31;
    RecordStream::from_bytes(&bytes).expect("shift maxima are valid");
    bytes[40 * RECORD_BYTES + 111] = 40;
    bytes[37 * RECORD_BYTES + 110] = 200;
    let (i, l, f, _) = refusal(&bytes);
    assert_eq!((i, l, f), (37, "conv4", 1));
}

/// `RecordStream::new` refuses a wrong record count.
#[test]
fn wrong_record_count() {
    let mut all = sample_stream().records().to_vec();
    all.pop();
    let err = RecordStream::new(all).unwrap_err().to_string();
    assert_eq!(err, "record 42 (stream feature 0): 42 records, expected 43");
}

/// The owner table agrees with the network's schedule.
#[test]
fn owner_table_matches_network() {
    for spec in Network::inhand().convs() {
        for f in 0..spec.cout {
            assert_eq!(owner(spec.first_record + f), (spec.name, spec.cin, f));
        }
    }
}
