//! The link driven by an external feed (the host's microcontroller firmware model): a record
//! that fails its check is sent again and costs its link time again; an abort stops the
//! inference; the outputs never come from a corrupted record.

mod common;

use quant::network::RECORD_BYTES;
use sim::link::{LinkFeed, Verdict};
use sim::{Accelerator, HwConfig, SimError};

/// Sends `stream`, flipping bit 3 of byte 50 of record `bad` on its first `corrupt` transfers;
/// checks each record against the stream and retransmits up to `retries` times.
struct Wire {
    stream: Vec<u8>,
    bad: u16,
    corrupt: u32,
    retries: u32,
    sent: u32,
    attempts: u32,
}

impl LinkFeed for Wire {
    fn byte(&mut self, record: u16, index: u8) -> u8 {
        let b = self.stream[record as usize * RECORD_BYTES + index as usize];
        if record == self.bad && index == 50 && self.sent < self.corrupt {
            b ^ 0x08
        } else {
            b
        }
    }

    fn check(&mut self, record: u16, received: &[u8; RECORD_BYTES]) -> Verdict {
        let start = record as usize * RECORD_BYTES;
        if record == self.bad {
            self.sent += 1;
        }
        if received[..] == self.stream[start..start + RECORD_BYTES] {
            self.attempts = 0;
            Verdict::Accept
        } else if self.attempts < self.retries {
            self.attempts += 1;
            Verdict::Retransmit
        } else {
            Verdict::Abort
        }
    }
}

#[test]
fn a_retransmitted_conv3_record_costs_exactly_one_record_time() {
    let stream = common::stream(3);
    let image = common::image(3, 72, 88);
    let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
    let plain = acc.run(&stream, &image).unwrap();
    // Record 30 is conv3 f6: conv3's passes are link-bound, so a second transfer is not hidden.
    let mut wire = Wire {
        stream: stream.to_bytes(),
        bad: 30,
        corrupt: 1,
        retries: 2,
        sent: 0,
        attempts: 0,
    };
    let fed = acc.run_fed(&mut wire, &image, 0, &mut ()).unwrap();
    assert_eq!(wire.sent, 2);
    assert_eq!(fed.stats.cycles, plain.stats.cycles + 4_181);
    assert_eq!(fed.stats.records, 43);
    assert_eq!(fed.outputs, plain.outputs);
}

#[test]
fn a_record_corrupt_beyond_the_retries_aborts_the_inference() {
    let stream = common::stream(4);
    let image = common::image(4, 72, 88);
    let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
    let mut wire = Wire {
        stream: stream.to_bytes(),
        bad: 5,
        corrupt: 3,
        retries: 2,
        sent: 0,
        attempts: 0,
    };
    match acc.run_fed(&mut wire, &image, 0, &mut ()) {
        Err(SimError::LinkAborted { record: 5, cycle }) => {
            // Record 0 plus records 1-4 behind conv1's passes, then three transfers of record 5.
            assert!(cycle > 6 * 4_181, "aborted at cycle {cycle}");
        }
        other => panic!("expected an abort on record 5, got {other:?}"),
    }
    assert_eq!(wire.sent, 3);
    // The accelerator is usable again after an abort.
    let again = acc.run(&stream, &image).unwrap();
    assert_eq!(again.stats.cycles, 273_188);
}

#[test]
fn a_stream_slice_without_all_records_aborts_at_the_first_missing_one() {
    let stream = common::stream(5);
    let image = common::image(5, 72, 88);
    let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
    // 10 whole records and half of the 11th.
    let mut bytes = stream.to_bytes()[..10 * RECORD_BYTES + RECORD_BYTES / 2].to_vec();
    match acc.run_fed(&mut bytes[..], &image, 0, &mut ()) {
        Err(e @ SimError::LinkAborted { record: 10, .. }) => {
            assert!(e.to_string().contains("not in the stream"), "{e}");
        }
        other => panic!("expected an abort on record 10, got {other:?}"),
    }
    let mut empty: [u8; 0] = [];
    assert!(matches!(
        acc.run_fed(&mut empty[..], &image, 0, &mut ()),
        Err(SimError::LinkAborted { record: 0, .. })
    ));
    // The whole stream as a slice is the plain run.
    let mut all = stream.to_bytes();
    let fed = acc.run_fed(&mut all[..], &image, 0, &mut ()).unwrap();
    assert_eq!(fed.stats, acc.run(&stream, &image).unwrap().stats);
}
