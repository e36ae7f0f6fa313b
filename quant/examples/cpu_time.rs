//! The `inference` bench's golden int8 and float32 runs timed in the thread's CPU time
//! (`/proc/thread-self/schedstat`, Linux), so a busy machine, whose other processes stretch
//! criterion's wall-clock medians, does not count. Prints the median of 15 rounds of 40
//! inferences, in microseconds per image, for the allocating calls and for the runners that
//! keep their maps and scratch (`golden::Golden`, `float::Float`), each with the minor page
//! faults per image the thread took (`/proc/thread-self/stat`: the pages the operating system
//! had to map in, zeroed, because the allocator handed freed memory back):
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

/// Minor page faults this thread has taken (field 10 of its `stat`, counted after the
/// command name, which may hold spaces).
fn minor_faults() -> u64 {
    let s = std::fs::read_to_string("/proc/thread-self/stat").expect("Linux stat");
    let after = &s[s.rfind(')').expect("stat holds the command in parentheses") + 2..];
    after
        .split_whitespace()
        .nth(7)
        .and_then(|v| v.parse().ok())
        .expect("minor faults")
}

/// Median microseconds of thread CPU time per call, and minor faults per call over all rounds.
fn median_us(mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..20 {
        f();
    }
    let faults = minor_faults();
    let mut rounds: Vec<f64> = (0..15)
        .map(|_| {
            let t0 = cpu_ns();
            for _ in 0..40 {
                f();
            }
            (cpu_ns() - t0) as f64 / 40.0 / 1e3
        })
        .collect();
    let faults = (minor_faults() - faults) as f64 / (15.0 * 40.0);
    rounds.sort_by(f64::total_cmp);
    (rounds[rounds.len() / 2], faults)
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
    println!("thread CPU time per image (median of 15 rounds), minor page faults per image:");
    for (name, (us, faults)) in [
        ("golden_int8", g),
        ("float32", f),
        ("golden_int8_reuse", gr),
        ("float32_reuse", fr),
    ] {
        println!("  {name:<18} {us:7.1} us {faults:7.1} faults");
    }
}
