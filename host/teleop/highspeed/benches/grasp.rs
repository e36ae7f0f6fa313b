//! The grasp stage per frame: the shipped tree's inference on the paper-sized feature set
//! (the paper: 0.07 ms +- 0.02 ms in Python), the polar features of one frame, and the
//! datagram's encode and decode (`docs/teleop/highspeed.md` section 7).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop_highspeed::features::Calibration;
use inhand_teleop_highspeed::link::{Flags, Outgoing, Sender, decode};
use inhand_teleop_highspeed::points::{HandPoints, Px};
use inhand_teleop_highspeed::tree::{Cart, dataset};

fn grasp(c: &mut Criterion) {
    let tree = Cart::from_json(include_str!("../../../../weights/highspeed_tree.json"))
        .expect("the shipped tree");
    let data = dataset::paper_set().expect("the training set");
    let xs = data.features();
    let mut g = c.benchmark_group("grasp");
    let mut i = 0usize;
    g.bench_function("tree_predict", |b| {
        b.iter(|| {
            i = (i + 1) % xs.len();
            tree.predict(black_box(&xs[i]))
        })
    });
    let open = HandPoints([
        Px::new(290.0, 150.0),
        Px::new(240.0, 70.0),
        Px::new(205.0, 60.0),
        Px::new(170.0, 70.0),
        Px::new(140.0, 95.0),
        Px::new(200.0, 200.0),
    ]);
    let cal = Calibration::from_open_hand(&open).expect("calibrates");
    g.bench_function("features", |b| {
        b.iter(|| cal.features(black_box(&open)).expect("finite"))
    });
    g.bench_function("features_and_tree", |b| {
        b.iter(|| tree.predict(&cal.features(black_box(&open)).expect("finite")))
    });
    let mut sender = Sender::new();
    let out = Outgoing {
        t_exposure_end_ns: 1,
        label: None,
        flags: Flags::CALIBRATED,
        cnn_age_frames: 0,
        points: open,
    };
    g.bench_function("datagram_encode", |b| {
        b.iter(|| sender.process(black_box(&out), 2))
    });
    let bytes = sender.process(&out, 2);
    g.bench_function("datagram_decode", |b| {
        b.iter(|| decode(black_box(&bytes)).expect("valid").seq)
    });
    g.finish();
}

criterion_group!(benches, grasp);
criterion_main!(benches);
