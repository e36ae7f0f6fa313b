//! Simulated cycles per wall-clock second for one whole inference on one core (target 50 M
//! cycles/s, i.e. real time at 50 MHz). Criterion reports the throughput in elements per
//! second, one element per simulated cycle. `estimate_cycles` times the closed-form
//! estimator on the same configuration, with the same throughput unit, so the two medians
//! compare directly. `batch_8_images` runs [`sim::simulate_batch`] on eight images over all
//! cores and reports images per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use quant::tensor::Tensor3;
use sim::{Accelerator, HwConfig};

mod common;

use common::inputs;

fn inference(c: &mut Criterion) {
    let (stream, image) = inputs();
    let mut acc = Accelerator::new(&HwConfig::default()).expect("default fits");
    let cycles = acc.run(&stream, &image).expect("runs").stats.cycles;
    let mut g = c.benchmark_group("simulate");
    g.throughput(Throughput::Elements(cycles));
    g.sample_size(20);
    g.bench_function("inference_cycles", |b| {
        b.iter(|| acc.run(&stream, &image).expect("runs").stats.cycles)
    });
    let hw = acc.hw().clone();
    g.bench_function("estimate_cycles", |b| {
        b.iter(|| sim::estimate_stats(std::hint::black_box(&hw)).cycles)
    });
    g.finish();
}

fn batch(c: &mut Criterion) {
    let (stream, image) = inputs();
    let images: Vec<Tensor3<u8>> = (0..8u8)
        .map(|i| {
            let data = image.data().iter().map(|&b| b.wrapping_add(i)).collect();
            Tensor3::from_vec(image.shape(), data).unwrap()
        })
        .collect();
    let cfg = HwConfig::default();
    let mut g = c.benchmark_group("simulate");
    g.throughput(Throughput::Elements(images.len() as u64));
    g.sample_size(10);
    g.bench_function("batch_8_images", |b| {
        b.iter(|| {
            sim::simulate_batch(&cfg, &stream, &images)
                .expect("runs")
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, inference, batch);
criterion_main!(benches);
