//! The two ways of stepping through an inference ([`sim::Stepping`]) give the same cycles,
//! activity, events and outputs on random configurations, record streams, images, camera
//! banks and link feeds that retransmit or abort records; per-cycle stepping is the reference.

mod common;

use proptest::prelude::*;
use quant::network::RECORD_BYTES;
use sim::link::{LinkFeed, Verdict};
use sim::observe::EventLog;
use sim::{Accelerator, HwConfig, Kernel, Stepping};

fn config() -> impl Strategy<Value = HwConfig> {
    (
        (2usize..=6, 2usize..=6),
        prop::sample::select(vec![25.0, 50.0, 100.0, 200.0]),
        12usize..=16,
        5.0f64..1000.0,
        0u32..=3,
        1usize..=5,
        prop::array::uniform8(1u32..=4),
    )
        .prop_map(|((h4, w4), clock, lanes, period, header, cams, st)| {
            let mut c = HwConfig::default();
            c.image.height = 4 * h4;
            c.image.width = 4 * w4;
            c.clock_mhz = clock;
            c.lanes = lanes;
            c.link.byte_period_ns = period;
            c.link.header_bytes = header;
            c.bram.camera_banks = cams;
            let p = &mut c.pipeline;
            [p.multiply, p.tap_tree, p.lane_tree, p.bias] = [st[0], st[1], st[2], st[3]];
            [p.round, p.shift, p.saturate, p.write] = [st[4], st[5], st[6], st[7]];
            c
        })
}

/// The stream's bytes; the first transfer of record `bad` arrives with a flipped bit and is
/// sent again, and record `abort` (if any) is refused for good.
#[derive(Clone)]
struct Faulty {
    stream: Vec<u8>,
    bad: u16,
    abort: Option<u16>,
    tries: u32,
}

impl LinkFeed for Faulty {
    fn byte(&mut self, record: u16, index: u8) -> u8 {
        let b = self.stream[record as usize * RECORD_BYTES + index as usize];
        if record == self.bad && index == 7 && self.tries == 0 {
            b ^ 1
        } else {
            b
        }
    }

    fn check(&mut self, record: u16, received: &[u8; RECORD_BYTES]) -> Verdict {
        if Some(record) == self.abort {
            return Verdict::Abort;
        }
        let start = record as usize * RECORD_BYTES;
        if received[..] == self.stream[start..start + RECORD_BYTES] {
            Verdict::Accept
        } else {
            self.tries += 1;
            Verdict::Retransmit
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn spans_equal_per_cycle_stepping(
        cfg in config(),
        seed in 0u64..1000,
        camera in 0usize..5,
        bad in 0u16..43,
        abort in prop::option::weighted(0.25, 0u16..43),
    ) {
        let hw = cfg.validate().unwrap();
        let camera = camera % cfg.bram.camera_banks;
        let stream = common::stream(seed);
        let image = common::image(seed, cfg.image.height, cfg.image.width);
        let feed = Faulty { stream: stream.to_bytes(), bad, abort, tries: 0 };
        for kernel in Kernel::ALL.into_iter().filter(|k| k.available()) {
            let run = |stepping: Stepping| {
                let mut acc = Accelerator::with_kernel(hw.clone(), kernel)
                    .unwrap()
                    .with_stepping(stepping);
                prop_assert_eq!(acc.stepping(), stepping);
                let mut log = EventLog::default();
                let mut f = feed.clone();
                let sim = acc.run_fed(&mut f, &image, camera, &mut log);
                // An accelerator runs again from reset: a second inference is the same.
                let again = acc.run_observed(&stream, &image, camera, &mut ()).unwrap();
                Ok((sim.map(|s| (s.stats, s.outputs)).map_err(|e| e.to_string()), log.events, f.tries, again.stats, again.outputs))
            };
            let want = run(Stepping::PerCycle)?;
            let got = run(Stepping::Spans)?;
            prop_assert_eq!(&got.0, &want.0, "{} stats and outputs", kernel.name());
            prop_assert_eq!(&got.1, &want.1, "{} events", kernel.name());
            prop_assert_eq!(got.2, want.2);
            prop_assert_eq!(&got.3, &want.3);
            prop_assert_eq!(&got.4, &want.4);
        }
    }
}

/// The default is the span form, and the shipped-size inference is the same in both.
#[test]
fn default_stepping_is_spans_and_full_size_runs_agree() {
    let cfg = HwConfig::default();
    let (stream, image) = (common::stream(5), common::image(5, 72, 88));
    let mut acc = Accelerator::new(&cfg).unwrap();
    assert_eq!(acc.stepping(), Stepping::Spans);
    let fast = acc.run(&stream, &image).unwrap();
    let mut reference = Accelerator::new(&cfg)
        .unwrap()
        .with_stepping(Stepping::PerCycle);
    let slow = reference.run(&stream, &image).unwrap();
    assert_eq!(fast.stats, slow.stats);
    assert_eq!(fast.outputs, slow.outputs);
    assert_eq!(fast.outputs, common::golden_any(&stream, &image));
}
