//! One-core throughput of the golden int8 model and the float32 reference on one 88x72 image
//! (design.md sections 2-3), beside an independent engine: tract (`tract_float32`) running the
//! ONNX graph `quant::import::onnx::export` writes for the same float weights, on the same image
//! (input = pixel / 256). Criterion reports images/s (`Throughput::Elements(1)`).
//!
//! ```text
//! cargo bench -p quant --bench inference -- --warm-up-time 1 --measurement-time 5
//! ```
//!
//! `golden_int8_reuse` and `float32_reuse` run the same inferences through `golden::Golden`
//! and `float::Float`, which write into the previous inference's maps and keep their scratch:
//! `golden_int8` and `float32` allocate every map afresh, and the allocator hands freed memory
//! back to the system between inferences, so they also pay the page faults of fresh pages.
//!
//! The weights, records and image are deterministic pseudo-random data (`common`). Record
//! weights are dense (almost all non-zero), so the golden model does its full 15.2 M
//! multiplications. `cargo run --release -p quant --example bench_onnx -- DIR` writes the same
//! float network as ONNX and the same image, for `tools/ort_bench.py`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use quant::float;
use quant::golden;
use quant::import::onnx::{ExportOptions, export};
use tract_onnx::prelude::*;

mod common;

use common::{float_weights, image, records, rng};

fn inference(c: &mut Criterion) {
    let mut rng = rng();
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
    // The same inferences into the maps of the previous one, with the scratch kept: what a
    // loop over images pays once the allocator is out of the way.
    let mut gold = golden::Golden::new();
    let mut gout = golden::infer(&stream, &img).unwrap();
    g.bench_function("golden_int8_reuse", |b| {
        b.iter(|| {
            gold.infer_into(black_box(&stream), black_box(&img), &mut gout)
                .unwrap()
        })
    });
    let mut flt = float::Float::new();
    let mut fout = float::infer(&weights, &img).unwrap();
    g.bench_function("float32_reuse", |b| {
        b.iter(|| {
            flt.infer_into(black_box(&weights), black_box(&img), &mut fout)
                .unwrap()
        })
    });
    let model = tract_onnx::onnx()
        .model_for_read(&mut &export(&weights, &ExportOptions::default())[..])
        .expect("tract reads the exported graph")
        .into_optimized()
        .expect("tract optimizes it")
        .into_runnable()
        .expect("tract plans it");
    let s = img.shape();
    let pixels: Vec<f32> = img.data().iter().map(|&p| p as f32 / 256.0).collect();
    let input: TValue = Tensor::from_shape(&[1, s.c, s.h, s.w], &pixels)
        .expect("input tensor")
        .into();
    g.bench_function("tract_float32", |b| {
        b.iter(|| model.run(tvec!(black_box(&input).clone())).unwrap())
    });
    g.finish();
}

criterion_group!(benches, inference);
criterion_main!(benches);
