//! The `inference` bench's golden int8 and float32 runs timed in the thread's CPU time
//! (`/proc/thread-self/schedstat`, Linux), so a busy machine, whose other processes stretch
//! criterion's wall-clock medians, does not count. Prints the median of 15 rounds of 40
//! inferences, in microseconds per image, for the allocating calls and for the runners that
//! keep their maps and scratch (`golden::Golden`, `float::Float`):
//! `cargo run --release -p quant --example cpu_time`.

use std::hint::black_box;

use quant::{float, golden};

#[path = "../benches/common/mod.rs"]
mod common;

/// Nanoseconds this thread has run on a CPU.
fn cpu_ns() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").expect("Linux schedstat");
    s.split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .expect("run time in ns")
}

fn median_us(mut f: impl FnMut()) -> f64 {
    for _ in 0..20 {
        f();
    }
    let mut rounds: Vec<f64> = (0..15)
        .map(|_| {
            let t0 = cpu_ns();
            for _ in 0..40 {
                f();
            }
            (cpu_ns() - t0) as f64 / 40.0 / 1e3
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    rounds[rounds.len() / 2]
}

fn main() {
    let mut rng = common::rng();
    let image = common::image(&mut rng);
    let stream = common::records(&mut rng);
    let weights = common::float_weights(&mut rng);
    let g = median_us(|| {
        black_box(golden::infer(black_box(&stream), black_box(&image)).unwrap());
    });
    let f = median_us(|| {
        black_box(float::infer(black_box(&weights), black_box(&image)).unwrap());
    });
    let mut gold = golden::Golden::new();
    let mut gout = golden::infer(&stream, &image).unwrap();
    let gr = median_us(|| {
        gold.infer_into(black_box(&stream), black_box(&image), &mut gout)
            .unwrap();
    });
    let mut flt = float::Float::new();
    let mut fout = float::infer(&weights, &image).unwrap();
    let fr = median_us(|| {
        flt.infer_into(black_box(&weights), black_box(&image), &mut fout)
            .unwrap();
    });
    println!("golden_int8 {g:.1} us/image, float32 {f:.1} us/image (thread CPU time, medians)");
    println!(
        "golden_int8_reuse {gr:.1} us/image, float32_reuse {fr:.1} us/image (maps and scratch \
         kept between inferences)"
    );
}
