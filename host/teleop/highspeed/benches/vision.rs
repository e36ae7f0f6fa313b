//! Speed of the camera renderer and of the per-frame tracking (`docs/teleop/highspeed.md`
//! section 7): rendering must never limit a 1 kHz run (under 1 ms a frame), ROI tracking plus
//! fusion of the six points aims at under 50 us a frame; the CNN's forward pass is reported
//! beside the paper's 7.03 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop_highspeed::camera::{CameraConfig, Frame, HighSpeedCamera};
use inhand_teleop_highspeed::cnn::{Cnn, Head, Scratch};
use inhand_teleop_highspeed::oracle::{CnnOracle, OracleConfig};
use inhand_teleop_highspeed::sequence::Sequence;
use inhand_teleop_highspeed::track::{CnnResult, CrefAt, TrackConfig, Tracker};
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

criterion_group!(benches, render, track, cnn);
criterion_main!(benches);
