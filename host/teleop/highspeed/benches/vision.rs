//! Speed of the camera renderer and of the per-frame tracking (`docs/teleop/highspeed.md`
//! section 7): rendering must never limit a 1 kHz run (under 1 ms a frame), ROI tracking plus
//! fusion of the six points aims at under 50 us a frame, and so does the whole per-frame
//! compute of the end-to-end loop (section 9); the CNN's forward pass is reported beside the
//! paper's 7.03 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop_highspeed::camera::{CameraConfig, Frame, HighSpeedCamera};
use inhand_teleop_highspeed::cnn::{Cnn, Head, Scratch};
use inhand_teleop_highspeed::debounce::DebounceConfig;
use inhand_teleop_highspeed::oracle::{CnnOracle, OracleConfig};
use inhand_teleop_highspeed::pipeline::ImagePc;
use inhand_teleop_highspeed::sequence::Sequence;
use inhand_teleop_highspeed::track::Mode;
use inhand_teleop_highspeed::track::{CnnResult, CrefAt, TrackConfig, Tracker};
use inhand_teleop_highspeed::tree::Cart;
use std::hint::black_box;

fn render(c: &mut Criterion) {
    let mut cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::OpenClose, 1).unwrap();
    let mut frame = Frame::black(0, 0);
    let mut i = 0u64;
    c.bench_function("camera_render_400x300_5_subexposures", |b| {
        b.iter(|| {
            i = (i + 1) % 1000;
            black_box(cam.render_into(i, &mut frame));
        })
    });
    let mut group = c.benchmark_group("camera_reference");
    group.sample_size(20);
    group.bench_function("camera_render_reference_400x300_5_subexposures", |b| {
        b.iter(|| {
            i = (i + 1) % 1000;
            black_box(cam.render_reference_into(i, &mut frame));
        })
    });
    group.finish();
}

fn track(c: &mut Criterion) {
    let mut cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::OpenClose, 1).unwrap();
    let oracle = CnnOracle::new(OracleConfig::default(), 1);
    let frames: Vec<_> = (200..240).map(|i| cam.render(i)).collect();
    for cref in [CrefAt::Receive, CrefAt::CnnInput] {
        let cfg = TrackConfig {
            cref,
            ..TrackConfig::default()
        };
        let mut tracker = Tracker::new(cfg.validate().unwrap());
        tracker.push_cnn(CnnResult {
            frame_index: 200,
            points: oracle.infer(&frames[0].truth),
        });
        tracker.push_frame(&frames[0].frame);
        let mut k = 1;
        c.bench_function(&format!("track_fuse_six_rois_{}", cref.name()), |b| {
            b.iter(|| {
                k = 1 + k % 39;
                black_box(tracker.push_frame(&frames[k].frame));
            })
        });
    }
}

/// The per-frame compute of the end-to-end loop, from the end of a frame to its encoded
/// datagram: ROI tracking and fusion, polar features, the tree, the debounce and the 80-byte
/// encoding (target p99 < 1 ms, aim < 50 us), with a CNN result taken every 7th frame.
fn frame_to_datagram(c: &mut Criterion) {
    let mut cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::Power, 1).unwrap();
    let oracle = CnnOracle::new(OracleConfig::default(), 1);
    let rendered: Vec<_> = (0..120).map(|i| cam.render(i)).collect();
    let tree = Cart::from_json(include_str!("../../../../weights/highspeed_tree.json")).unwrap();
    for mode in [Mode::LowLatency, Mode::high_accuracy()] {
        let cfg = TrackConfig {
            mode,
            ..TrackConfig::default()
        };
        let mut pc = ImagePc::new(
            cfg.validate().unwrap(),
            tree.clone(),
            DebounceConfig::default(),
        );
        pc.push_cnn(CnnResult {
            frame_index: 0,
            points: oracle.infer(&rendered[0].truth),
        });
        pc.process(&rendered[0].frame, 0);
        // The frames go round by value, renumbered in turn (no copy per iteration).
        let mut ring: std::collections::VecDeque<_> = rendered
            .iter()
            .map(|r| (r.frame.clone(), r.truth.clone()))
            .collect();
        let mut index = 0u64;
        c.bench_function(&format!("frame_to_datagram_{}", mode.name()), |b| {
            b.iter(|| {
                index += 1;
                let (frame, truth) = ring.pop_front().expect("120 frames");
                if index.is_multiple_of(7) {
                    pc.push_cnn(CnnResult {
                        frame_index: index,
                        points: oracle.infer(&truth),
                    });
                }
                let frame = frame.renumbered(index, index * 1_000_000);
                black_box(pc.process(&frame, index * 1_000_000));
                ring.push_back((frame, truth));
            })
        });
    }
}

fn cnn(c: &mut Criterion) {
    let mut cam = HighSpeedCamera::new(CameraConfig::default(), Sequence::OpenClose, 1).unwrap();
    let frame = cam.render(100).frame;
    let net = Cnn::he_uniform(Head::Paper, 1);
    let mut scratch = Scratch::default();
    let mut group = c.benchmark_group("cnn");
    group.sample_size(20);
    group.bench_function("cnn_forward_letterbox_128x128", |b| {
        b.iter(|| black_box(net.infer(&frame, &mut scratch)))
    });
    group.finish();
}

criterion_group!(benches, render, track, frame_to_datagram, cnn);
criterion_main!(benches);
