//! The trainer against `quant`'s float reference, its data handling and its bad-input errors.
//! The smoke test trains a few steps on a tiny set; the full training is never run here.

use std::path::Path;

use burn::prelude::*;
use inhand_train::data::{Flip, PIXELS, batch, flip_plane};
use inhand_train::{Dataset, EpochSummary, InhandNet, Progress, TrainConfig, TrainError};
use proptest::prelude::*;
use quant::network::{IMAGE_HEIGHT as H, IMAGE_WIDTH as W};

/// A bright bar on a darker, textured background; the mask is the bar (`seed` moves it).
fn write_pair(dir: &Path, name: &str, seed: u32) {
    let x0 = 10 + (seed * 13) % 60;
    let inside = |x: u32, y: u32| x >= x0 && x < x0 + 12 && y >= 5 && y < 65;
    let img = image::RgbImage::from_fn(W as u32, H as u32, |x, y| {
        if inside(x, y) {
            image::Rgb([230, 200, 60])
        } else {
            let t = ((x * 7 + y * 3 + seed) % 40) as u8;
            image::Rgb([60 + t, 70 + t, 90 + t])
        }
    });
    let mask = image::GrayImage::from_fn(W as u32, H as u32, |x, y| {
        image::Luma([if inside(x, y) { 255 } else { 0 }])
    });
    img.save(dir.join(format!("{name}.png"))).unwrap();
    mask.save(dir.join(format!("{name}_mask.png"))).unwrap();
}

fn tiny_dataset(train: u32, test: u32) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (split, n) in [("train", train), ("test", test)] {
        let d = dir.path().join(split);
        std::fs::create_dir(&d).unwrap();
        for i in 0..n {
            write_pair(
                &d,
                &format!("{i:03}"),
                i + if split == "test" { 100 } else { 0 },
            );
        }
    }
    dir
}

#[derive(Default)]
struct Record {
    total: usize,
    losses: Vec<f32>,
    epochs: Vec<EpochSummary>,
}

impl Progress for Record {
    fn start(&mut self, total_steps: usize) {
        self.total = total_steps;
    }
    fn step(&mut self, _: usize, loss: f32) {
        self.losses.push(loss);
    }
    fn epoch(&mut self, s: &EpochSummary) {
        self.epochs.push(s.clone());
    }
}

#[test]
fn a_few_steps_lower_the_loss() {
    let dir = tiny_dataset(16, 4);
    let data = Dataset::load(dir.path()).unwrap();
    let config = TrainConfig {
        epochs: 6,
        batch_size: 4,
        learning_rate: 5e-3,
        seed: 7,
        ..TrainConfig::default()
    };
    let mut rec = Record::default();
    let trained = inhand_train::train(&data, &config, &mut rec).unwrap();
    assert_eq!(rec.total, 24, "16 images / batch 4 x 6 epochs");
    assert_eq!(rec.losses.len(), 24);
    assert_eq!(rec.epochs.len(), 6);
    let first: f32 = rec.losses[..4].iter().sum::<f32>() / 4.0;
    let last: f32 = rec.losses[20..].iter().sum::<f32>() / 4.0;
    assert!(
        last < first - 0.05,
        "loss must fall: first steps {first:.4}, last steps {last:.4} ({:?})",
        rec.losses
    );
    let m = &trained.metrics;
    assert_eq!(
        (m.train_images, m.test_images, m.steps, m.epochs_run),
        (16, 4, 24, 6)
    );
    assert_eq!(m.weights_sha256, trained.weights.fingerprint());
    assert_eq!(m.test.images, 4);
    // The metrics are what quant's float reference measures on the written weights.
    let test: Vec<_> = data.test.iter().map(|e| &e.sample).collect();
    assert_eq!(
        m.test,
        inhand_train::evaluate(&trained.weights, &test).unwrap()
    );
}

#[test]
fn max_steps_stops_early_and_save_writes_both_files() {
    let dir = tiny_dataset(8, 2);
    let data = Dataset::load(dir.path()).unwrap();
    let config = TrainConfig {
        epochs: 10,
        batch_size: 4,
        max_steps: Some(3),
        ..TrainConfig::default()
    };
    let mut rec = Record::default();
    let trained = inhand_train::train(&data, &config, &mut rec).unwrap();
    assert_eq!((rec.total, rec.losses.len(), rec.epochs.len()), (3, 3, 2));
    let out = dir.path().join("net.safetensors");
    let metrics = inhand_train::save(&trained, &out).unwrap();
    assert_eq!(metrics, dir.path().join("net.metrics.json"));
    let back = quant::import::load(&out).unwrap();
    assert_eq!(back, trained.weights);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&metrics).unwrap()).unwrap();
    assert_eq!(json["weights_sha256"], back.fingerprint());
    assert_eq!(json["steps"], 3);
}

/// burn's forward pass of the training network equals quant's float32 reference.
#[test]
fn burn_forward_matches_the_float_reference() {
    let dir = tiny_dataset(2, 1);
    let data = Dataset::load(dir.path()).unwrap();
    let weights = inhand_train::initial_weights(11);
    let device = Device::flex();
    let net = InhandNet::from_weights(&weights, &device);
    assert_eq!(
        net.to_weights().unwrap(),
        weights,
        "round trip through burn"
    );
    for e in &data.train {
        let x = Tensor::<4>::from_data(TensorData::new(e.image.clone(), [1, 3, H, W]), &device);
        let got = net.forward(x).into_data().try_to_vec::<f32>().unwrap();
        let want = quant::float::infer(&weights, &e.sample.image).unwrap();
        let want = want.logits().data();
        let worst = got
            .iter()
            .zip(want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-4,
            "{}: max |burn - reference| = {worst}",
            e.path.display()
        );
    }
}

#[test]
fn initial_weights_depend_only_on_the_seed() {
    assert_eq!(
        inhand_train::initial_weights(3),
        inhand_train::initial_weights(3)
    );
    assert_ne!(
        inhand_train::initial_weights(3),
        inhand_train::initial_weights(4)
    );
}

proptest! {
    #[test]
    fn flips_are_involutions_and_move_pixels(h in any::<bool>(), v in any::<bool>(), y in 0..H, x in 0..W) {
        let plane: Vec<f32> = (0..PIXELS).map(|i| i as f32).collect();
        let flip = Flip { horizontal: h, vertical: v };
        let mut once = Vec::new();
        flip_plane(&plane, flip, &mut once);
        let mut twice = Vec::new();
        flip_plane(&once, flip, &mut twice);
        prop_assert_eq!(&twice, &plane);
        let (sy, sx) = (if v { H - 1 - y } else { y }, if h { W - 1 - x } else { x });
        prop_assert_eq!(once[y * W + x], plane[sy * W + sx]);
    }
}

#[test]
fn a_batch_flips_image_and_mask_together() {
    let dir = tiny_dataset(2, 1);
    let data = Dataset::load(dir.path()).unwrap();
    let flip = Flip {
        horizontal: true,
        vertical: true,
    };
    let b = batch(&data.train, &[(1, flip), (0, Flip::default())]);
    assert_eq!(b.len, 2);
    assert_eq!(b.images.len(), 2 * 3 * PIXELS);
    // Where the flipped mask is set, the flipped image shows the bar's colour.
    for i in 0..PIXELS {
        if b.masks[i] == 1.0 {
            assert_eq!(b.images[i], 230.0 / 256.0);
        }
    }
    assert_eq!(&b.masks[PIXELS..], &data.train[0].mask[..]);
}

#[test]
fn bad_datasets_are_refused_with_the_file_named() {
    let missing = tempfile::tempdir().unwrap();
    match Dataset::load(missing.path()) {
        Err(TrainError::MissingSplit { dir }) => assert!(dir.ends_with("train")),
        other => panic!("expected MissingSplit, got {other:?}"),
    }

    let empty = tiny_dataset(0, 1);
    let err = Dataset::load(empty.path()).unwrap_err().to_string();
    assert!(err.contains("train"), "{err}");

    let no_mask = tiny_dataset(2, 1);
    std::fs::remove_file(no_mask.path().join("train/001_mask.png")).unwrap();
    match Dataset::load(no_mask.path()) {
        Err(TrainError::MissingMask { image, .. }) => assert!(image.ends_with("001.png")),
        other => panic!("expected MissingMask, got {other:?}"),
    }

    let grey = tiny_dataset(2, 1);
    image::GrayImage::from_pixel(W as u32, H as u32, image::Luma([128]))
        .save(grey.path().join("test/000_mask.png"))
        .unwrap();
    let err = Dataset::load(grey.path()).unwrap_err().to_string();
    assert!(
        err.contains("test/000_mask.png") && err.contains("128"),
        "{err}"
    );

    let small = tiny_dataset(2, 1);
    image::GrayImage::new(44, 36)
        .save(small.path().join("train/000_mask.png"))
        .unwrap();
    let err = Dataset::load(small.path()).unwrap_err().to_string();
    assert!(err.contains("000_mask.png") && err.contains("44"), "{err}");
}

#[test]
fn bad_settings_are_refused_before_training() {
    let dir = tiny_dataset(2, 1);
    let data = Dataset::load(dir.path()).unwrap();
    for (config, field) in [
        (
            TrainConfig {
                epochs: 0,
                ..TrainConfig::default()
            },
            "epochs",
        ),
        (
            TrainConfig {
                batch_size: 0,
                ..TrainConfig::default()
            },
            "batch_size",
        ),
        (
            TrainConfig {
                learning_rate: f64::NAN,
                ..TrainConfig::default()
            },
            "learning_rate",
        ),
        (
            TrainConfig {
                max_steps: Some(0),
                ..TrainConfig::default()
            },
            "max_steps",
        ),
    ] {
        match inhand_train::train(&data, &config, &mut inhand_train::Silent) {
            Err(TrainError::Setting { field: f, .. }) => assert_eq!(f, field),
            other => panic!(
                "expected a Setting error for {field}, got {:?}",
                other.err()
            ),
        }
    }
}

#[test]
fn a_diverging_run_is_an_error_not_a_file() {
    let dir = tiny_dataset(4, 1);
    let data = Dataset::load(dir.path()).unwrap();
    let config = TrainConfig {
        epochs: 3,
        batch_size: 2,
        learning_rate: 1e30,
        ..TrainConfig::default()
    };
    match inhand_train::train(&data, &config, &mut inhand_train::Silent) {
        Err(TrainError::Diverged { .. }) | Err(TrainError::Quant(_)) => {}
        other => panic!(
            "a learning rate of 1e30 must diverge, got {:?}",
            other.map(|t| t.metrics)
        ),
    }
}
