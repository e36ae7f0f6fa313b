//! design.md section 5: the default configuration reproduces the per-layer cycle table.

mod common;

use sim::{Accelerator, HwConfig, estimate_stats};

const SPEC: [(&str, u64, u64); 9] = [
    ("conv1", 84_185, 4_181),
    ("conv2", 80_004, 0),
    ("pool1", 6_336, 0),
    ("pool2", 1_584, 0),
    ("conv3", 46_490, 40_502),
    ("up1", 1_584, 0),
    ("up2", 6_336, 0),
    ("conv4", 40_002, 0),
    ("conv5", 6_667, 0),
];

#[test]
fn default_config_reproduces_table_i() {
    let stream = common::stream(1);
    let image = common::image(1, 72, 88);
    let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
    let sim = acc.run(&stream, &image).unwrap();
    for (l, (name, cycles, stall)) in sim.stats.layers.iter().zip(SPEC) {
        assert_eq!((l.name, l.cycles, l.stall_cycles), (name, cycles, stall));
    }
    assert_eq!(sim.stats.cycles, 273_188);
    assert_eq!(sim.stats.records, 43);
    assert_eq!(sim.stats, estimate_stats(acc.hw()));
}
