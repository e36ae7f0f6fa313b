//! Writes the float network and the image of the `inference` bench for engines outside Rust:
//! `DIR/bench.onnx` (the graph `quant::import::onnx::export` writes for the bench's float
//! weights; input `[1, 3, 72, 88]` f32 = pixel / 256, output the logit map) and
//! `DIR/bench_image.npy` (the bench's `[3, 72, 88]` u8 image). `tools/ort_bench.py` times ONNX
//! Runtime on them. Run from the workspace root:
//! `cargo run --release -p quant --example bench_onnx -- /tmp/bench`.

use std::path::PathBuf;

use quant::import::onnx::{ExportOptions, export};

#[path = "../benches/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir: PathBuf = std::env::args_os()
        .nth(1)
        .ok_or("usage: bench_onnx DIR")?
        .into();
    std::fs::create_dir_all(&dir)?;
    let mut rng = common::rng();
    let image = common::image(&mut rng);
    // The bench draws its records between the image and the float weights.
    common::records(&mut rng);
    let weights = common::float_weights(&mut rng);
    let onnx = dir.join("bench.onnx");
    quant::io::write_atomic(&onnx, |w| {
        w.write_all(&export(&weights, &ExportOptions::default()))
    })?;
    let npy = dir.join("bench_image.npy");
    quant::io::write_npy(&npy, &image)?;
    println!("wrote {} and {}", onnx.display(), npy.display());
    Ok(())
}
