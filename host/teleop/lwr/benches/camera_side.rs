//! The camera side's per-frame cost (`docs/teleop/lwr.md` section 8): detection + tracking of
//! one 640x480 frame with 5 clutter blobs (the 30 fps target is p99 < 10 ms with 100 particles on
//! one core), the tracker alone against its particle count, the whole camera side (with the
//! 3-D lifting and the features), and the scene's rendering.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_teleop::operator::Profile;
use inhand_teleop_lwr::camera::{CameraConfig, CameraSide, Frame};
use inhand_teleop_lwr::detect::{ColourModel, Detector, DetectorConfig};
use inhand_teleop_lwr::scene::{Scenario, Scene, SceneConfig};
use inhand_teleop_lwr::track::{Assoc, Tracker, TrackerConfig};

fn scene() -> Scene {
    Scene::new(SceneConfig {
        scenario: Scenario::Power,
        clutter: 5,
        seed: 1,
        profile: Profile::builtin("adult_m").unwrap(),
    })
    .unwrap()
}

fn frames(s: &Scene) -> Vec<Frame> {
    (300..330).map(|k| s.frame(k).0).collect()
}

/// A camera side that has labelled and calibrated on the scene's first frames.
fn warm(s: &Scene, cfg: CameraConfig) -> CameraSide {
    let mut c = CameraSide::new(cfg, *s.intrinsics()).unwrap();
    for k in 0..5 {
        c.process(&s.frame(k).0).unwrap();
    }
    c
}

fn bench(c: &mut Criterion) {
    let s = scene();
    let fs = frames(&s);
    let det = Detector::new(DetectorConfig::default(), ColourModel::prior()).unwrap();
    let start = s.frame(300).0;
    let blobs0 = det.detect(&start).unwrap();
    let mut side = warm(&s, CameraConfig::default());
    side.process(&start).unwrap();
    let pixels = {
        let out = side.process(&start).unwrap();
        out.markers.map(|m| m.pixel)
    };
    assert!(blobs0.len() >= 11);
    let mut i = 0;
    c.bench_function("detect_and_track_100_particles", |b| {
        let mut t = Tracker::new(TrackerConfig::default().validate().unwrap());
        t.initialise(pixels);
        b.iter(|| {
            i = (i + 1) % fs.len();
            let blobs = det.detect(&fs[i]).unwrap();
            t.step(&blobs)
        })
    });
    let all_blobs: Vec<_> = fs.iter().map(|f| det.detect(f).unwrap()).collect();
    for assoc in [Assoc::Map, Assoc::Sample] {
        for n in [10usize, 100, 300, 1000] {
            let name = format!(
                "track_{}_{n}_particles",
                if assoc == Assoc::Map { "map" } else { "sample" }
            );
            c.bench_function(&name, |b| {
                let cfg = TrackerConfig {
                    particles: n,
                    assoc,
                    ..TrackerConfig::default()
                };
                let mut t = Tracker::new(cfg.validate().unwrap());
                t.initialise(pixels);
                let mut k = 0;
                b.iter(|| {
                    k = (k + 1) % all_blobs.len();
                    t.step(&all_blobs[k])
                })
            });
        }
    }
    c.bench_function("detect_only", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % fs.len();
            det.detect(&fs[k]).unwrap()
        })
    });
    c.bench_function("camera_side_process", |b| {
        let mut side = warm(&s, CameraConfig::default());
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % fs.len();
            side.process(&fs[k]).unwrap()
        })
    });
    // Detection + tracking + lifting + features per frame against the particle count: a
    // camera side warmed up to frame 299 runs the next 30 frames in order (time per sequence;
    // divide by 30 for a frame). The p99 per frame is printed by the `camera_runs` example.
    let seq: Vec<Frame> = (300..330).map(|k| s.frame(k).0).collect();
    let counts = [25usize, 50, 100, 200];
    let mut sides: Vec<CameraSide> = counts
        .iter()
        .map(|&n| {
            let mut cfg = CameraConfig::default();
            cfg.tracker.particles = n;
            warm(&s, cfg)
        })
        .collect();
    for k in 5..300 {
        let f = s.frame(k).0;
        for side in &mut sides {
            side.process(&f).unwrap();
        }
    }
    for (n, warm_side) in counts.iter().zip(&sides) {
        c.bench_function(&format!("camera_side_30_frames_{n}_particles"), |b| {
            b.iter_batched_ref(
                || warm_side.clone(),
                |side| {
                    for f in &seq {
                        side.process(f).unwrap();
                    }
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    c.bench_function("render_frame", |b| {
        let mut k = 300;
        b.iter(|| {
            k = 300 + (k + 1) % 30;
            s.frame(k)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
