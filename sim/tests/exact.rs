//! design.md section 3: every layer of the cycle-by-cycle simulation equals the golden model, bit
//! for bit, on random record streams and images.

mod common;

use quant::golden::{Fmap, infer};
use sim::{Accelerator, HwConfig};

fn assert_layers_equal(name: &str, got: &[Fmap], want: &[Fmap]) {
    assert_eq!(got.len(), want.len());
    let layers = quant::Network::inhand().layers();
    for ((g, w), l) in got.iter().zip(want).zip(layers) {
        if let Some(d) = g.first_difference(w).expect("layers of one program") {
            panic!(
                "{name}: {} differs at (c, y, x, sim, golden) = {d:?}",
                l.name
            );
        }
    }
}

#[test]
fn full_size_inferences_match_golden() {
    let mut acc = Accelerator::new(&HwConfig::default()).unwrap();
    for seed in [3, 17] {
        let stream = common::stream(seed);
        let image = common::image(seed, 72, 88);
        let sim = acc.run(&stream, &image).unwrap();
        let golden = infer(&stream, &image).unwrap();
        assert_layers_equal(&format!("seed {seed}"), &sim.outputs, &golden.layers);
        // The random records exercise saturation and interior values.
        let conv2 = golden.layers[1].to_i32();
        assert!(conv2.iter().any(|&v| v > 0 && v < 255), "seed {seed}");
        assert!(conv2.iter().any(|&v| v == 0 || v == 255), "seed {seed}");
    }
}

#[test]
fn small_images_match_golden() {
    for (seed, (h, w)) in [(5, (8, 8)), (6, (12, 20)), (7, (16, 8)), (8, (24, 36))] {
        let mut cfg = HwConfig::default();
        cfg.image.height = h;
        cfg.image.width = w;
        let mut acc = Accelerator::new(&cfg).unwrap();
        let stream = common::stream(seed);
        let image = common::image(seed, h, w);
        let sim = acc.run(&stream, &image).unwrap();
        assert_layers_equal(
            &format!("{h}x{w}"),
            &sim.outputs,
            &common::golden_any(&stream, &image),
        );
    }
}

#[test]
fn batch_matches_single_runs() {
    let mut cfg = HwConfig::default();
    cfg.image.height = 16;
    cfg.image.width = 24;
    let stream = common::stream(11);
    let images: Vec<_> = (0..4).map(|s| common::image(s, 16, 24)).collect();
    let batch = sim::simulate_batch(&cfg, &stream, &images).unwrap();
    for (b, image) in batch.iter().zip(&images) {
        assert_layers_equal("batch", &b.outputs, &common::golden_any(&stream, image));
        assert_eq!(b.stats, sim::estimate_stats(&cfg.validate().unwrap()));
    }
}
