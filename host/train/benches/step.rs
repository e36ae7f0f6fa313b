//! One optimisation step of the trainer (batch 8, 88x72): the figure behind the "under 20
//! minutes per object" budget (30 epochs x 113 steps). Run with
//! `cargo bench -p inhand-train --bench step`.

use criterion::{Criterion, criterion_group, criterion_main};
use inhand_train::data::PIXELS;
use inhand_train::{Batch, Trainer, initial_weights};

/// A deterministic batch: smooth colour ramps with a diagonal band as the object.
fn batch(len: usize) -> Batch {
    let (w, h) = (88, 72);
    let mut images = Vec::with_capacity(len * 3 * PIXELS);
    let mut masks = Vec::with_capacity(len * PIXELS);
    for n in 0..len {
        for c in 0..3 {
            for y in 0..h {
                for x in 0..w {
                    images.push(((x * (c + 1) + y * 3 + n * 17) % 256) as f32 / 256.0);
                }
            }
        }
        for y in 0..h {
            for x in 0..w {
                masks.push(if (x + y + n * 5) % 40 < 8 { 1.0 } else { 0.0 });
            }
        }
    }
    Batch { len, images, masks }
}

fn step(c: &mut Criterion) {
    let b = batch(8);
    let mut trainer = Trainer::new(&initial_weights(1), 1);
    c.bench_function("train step, batch 8", |bench| {
        bench.iter(|| trainer.step(&b, 1e-3))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = step
}
criterion_main!(benches);
