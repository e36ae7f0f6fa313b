//! Times a quantization the way `inhand quantize` runs it (the same loading, options, object
//! name and package) and prints where the time goes, stage by stage: the float32 reference on
//! every calibration image, the first fixed-point evaluation, the refinement, and the report
//! (the saturation counts of the chosen formats). Run from the workspace root:
//!
//! ```text
//! cargo run --release -p quant --example calibrate -- WEIGHTS CALIB_DIR OBJECT OUT.inhand [SAME.inhand]
//! ```
//!
//! With `SAME.inhand` (e.g. the shipped `weights/OBJECT/OBJECT.inhand`) it also compares the
//! written package with that one byte for byte and fails when they differ.
//!
//! The shipped packages are reproduced by it from `weights/OBJECT/float.safetensors` and the
//! 900 training images `inhand weights build` renders (`inhand dataset --object OBJECT
//! --count 1000 --seed SEED --split 0.9`, with the `dataset_seed` of `weights/OBJECT/report.json`).

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use quant::image::{Resize, load_folder};
use quant::package::Package;
use quant::quantize::{Progress, QuantizeOptions, quantize};

/// Records when each stage starts.
struct Stages(Mutex<Vec<(String, Instant)>>);

impl Progress for Stages {
    fn stage(&self, name: &str, _: u64) {
        self.0
            .lock()
            .expect("no panics while held")
            .push((name.into(), Instant::now()));
    }

    fn step(&self) {}
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (weights, calib, object, out, same) = match &args[..] {
        [w, c, o, out] => (w, c, o, out, None),
        [w, c, o, out, same] => (w, c, o, out, Some(same)),
        _ => return Err("usage: calibrate WEIGHTS CALIB_DIR OBJECT OUT [SAME.inhand]".into()),
    };
    let weights = quant::import::load(&PathBuf::from(weights))?;
    let samples = load_folder(&PathBuf::from(calib), Resize::Refuse)?;
    let stages = Stages(Mutex::new(Vec::new()));
    let started = Instant::now();
    let (network, report) = quantize(&weights, &samples, QuantizeOptions::default(), &stages)?;
    let done = Instant::now();
    let marks = stages.0.into_inner().expect("no panics while held");
    println!(
        "{} images, {} threads: {:.2} s",
        samples.len(),
        rayon::current_num_threads(),
        (done - started).as_secs_f64()
    );
    for (k, (name, at)) in marks.iter().enumerate() {
        let end = marks.get(k + 1).map_or(done, |m| m.1);
        println!("  {name:<24} {:6.2} s", (end - *at).as_secs_f64());
    }
    let package = Package::new(object, network, weights.fingerprint(), report);
    package.save(&PathBuf::from(out))?;
    println!("wrote {out}");
    if let Some(same) = same {
        if std::fs::read(out)? != std::fs::read(same)? {
            return Err(format!("{out} differs from {same}").into());
        }
        println!("{out} is {same} byte for byte");
    }
    Ok(())
}
