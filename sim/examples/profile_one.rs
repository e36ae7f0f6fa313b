//! Profiling harness: runs whole inferences of a fixed deterministic stream and image on one
//! core and prints the simulated cycles per wall-clock second and the wall time of each run,
//! for the default configuration or a hardware TOML (the image then has the configured size),
//! and the wall time of the event-level estimate of the same configuration.
//!
//! ```text
//! cargo build --release -p sim --example profile_one
//! target/release/examples/profile_one 20                    # timing, 20 runs
//! target/release/examples/profile_one 1 slowest.toml        # one run of a configuration
//! valgrind --tool=callgrind target/release/examples/profile_one 1
//! perf record -g target/release/examples/profile_one 50
//! ```

use std::time::Instant;

use quant::tensor::Tensor3;
use sim::{Accelerator, HwConfig};

#[path = "../benches/common/mod.rs"]
mod common;

use common::inputs;

fn main() {
    let mut args = std::env::args().skip(1);
    let runs: usize = args
        .next()
        .map_or(10, |a| a.parse().expect("runs: a number"));
    let config = match args.next() {
        None => HwConfig::default(),
        Some(path) => {
            let text = std::fs::read_to_string(&path).expect("read the hardware TOML");
            HwConfig::from_toml(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
        }
    };
    let (stream, image) = inputs();
    let mut acc = Accelerator::new(&config).unwrap_or_else(|e| panic!("{e}"));
    let shape = acc.image_shape();
    // The fixed image, repeated over the configured size.
    let image = if shape == image.shape() {
        image
    } else {
        let data = image
            .data()
            .iter()
            .copied()
            .cycle()
            .take(shape.len())
            .collect();
        Tensor3::from_vec(shape, data).expect("the data has the shape's length")
    };
    let mut rates = Vec::with_capacity(runs);
    let mut slowest = 0f64;
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let cycles = acc.run(&stream, &image).expect("runs").stats.cycles;
        let s = t.elapsed().as_secs_f64();
        slowest = slowest.max(s);
        rates.push(cycles as f64 / s / 1e6);
    }
    rates.sort_by(f64::total_cmp);
    let n = rates.len();
    println!(
        "{n} runs of {shape}: median {:.1} M cycles/s (min {:.1}, max {:.1}), slowest run {:.3} s",
        rates[n / 2],
        rates[0],
        rates[n - 1],
        slowest
    );
    let t = Instant::now();
    let cycles = sim::estimate_stats(acc.hw()).cycles;
    println!(
        "estimate: {cycles} cycles in {:.1} us",
        t.elapsed().as_secs_f64() * 1e6
    );
}
