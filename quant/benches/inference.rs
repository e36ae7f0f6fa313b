//! One-core throughput of the golden int8 model and the float32 reference on one 88x72 image
//! (design.md sections 2-3). Criterion reports images/s (`Throughput::Elements(1)`).
//!
//! ```text
//! cargo bench -p quant --bench inference -- --warm-up-time 1 --measurement-time 5
//! ```
//!
//! The weights, records and image are deterministic pseudo-random data (the shared test
//! support's SplitMix64). Record weights are dense (almost all non-zero), so the golden model
//! does its full 15.2 M multiplications.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use inhand_tests::SplitMix;
use quant::float::{self, ConvParams, FloatWeights};
use quant::golden;
use quant::network::{LANES, Network, TAPS};
use quant::{RecordStream, Tensor3, WeightRecord};

/// A camera-like image: smooth gradients plus noise in every plane.
fn image(rng: &mut SplitMix) -> Tensor3<u8> {
    let shape = Network::inhand().input();
    let mut t = Tensor3::zeros(shape);
    for c in 0..shape.c {
        for y in 0..shape.h {
            for x in 0..shape.w {
                let v = (x * 2 + y * (c + 1)) as i64 + rng.range(-20, 20);
                t.set(c, y, x, v.clamp(0, 255) as u8);
            }
        }
    }
    t
}

/// Dense random records whose shifts keep the activations in range, like a quantizer's.
fn records(rng: &mut SplitMix) -> RecordStream {
    let mut out = Vec::new();
    for spec in Network::inhand().convs() {
        for _ in 0..spec.cout {
            let mut r = WeightRecord {
                bias: rng.range(-2000, 2000) as i16,
                bias_shift: rng.range(0, 4) as u8,
                out_shift: rng.range(8, 11) as u8,
                ..WeightRecord::default()
            };
            for w in &mut r.weights[..spec.cin * TAPS] {
                *w = rng.range(-128, 127) as i8;
            }
            debug_assert!(spec.cin <= LANES);
            out.push(r);
        }
    }
    RecordStream::new(out).expect("benchmark records are valid")
}

/// Random float weights in He-like ranges.
fn float_weights(rng: &mut SplitMix) -> FloatWeights {
    let convs = Network::inhand()
        .convs()
        .iter()
        .map(|s| {
            let scale = (2.0 / (s.cin * TAPS) as f32).sqrt();
            ConvParams {
                weight: (0..s.cout * s.cin * TAPS)
                    .map(|_| rng.unit() * scale)
                    .collect(),
                bias: (0..s.cout).map(|_| rng.unit() * 0.1).collect(),
            }
        })
        .collect();
    FloatWeights::new(convs).expect("benchmark weights are valid")
}

fn inference(c: &mut Criterion) {
    let mut rng = SplitMix(0x1a2b_3c4d_5e6f_7788);
    let img = image(&mut rng);
    let stream = records(&mut rng);
    let weights = float_weights(&mut rng);

    let mut g = c.benchmark_group("inference_88x72");
    g.throughput(Throughput::Elements(1));
    g.bench_function("golden_int8", |b| {
        b.iter(|| golden::infer(black_box(&stream), black_box(&img)).unwrap())
    });
    g.bench_function("float32", |b| {
        b.iter(|| float::infer(black_box(&weights), black_box(&img)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, inference);
criterion_main!(benches);
