//! `inhand validate`: the exact checks of design.md section 3 on every image of a folder.
//!
//! For each image the golden integer model must equal the float64 evaluation of the same
//! quantized network, and the cycle-accurate simulator must equal the golden model, on every
//! layer and every value. The first mismatch stops the run with a
//! non-zero exit, naming the image, layer, feature and pixel.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use quant::fixed::first_mismatch;
use quant::network::Network;
use serde::Serialize;

use super::{ResizeArg, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// The package to check.
    #[arg(long)]
    package: PathBuf,
    /// Folder of 88x72 PNG images.
    #[arg(long)]
    images: PathBuf,
    /// Hardware configuration for the simulator check (TOML; default: the paper's design).
    #[arg(long)]
    hw: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t)]
    resize: ResizeArg,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Outcome {
    package: String,
    images: usize,
    layers: usize,
    values_compared: u64,
    checks: Vec<&'static str>,
    passed: bool,
}

pub fn run(a: Args) -> Result<()> {
    let package = super::read_package(&a.package)?;
    let samples = quant::image::load_folder(&a.images, a.resize.into())?;
    let net = Network::inhand();
    let cfg = super::simulate::hw_config(a.hw.as_deref())?;
    let mut accelerator = sim::Accelerator::new(&cfg).context("hardware configuration")?;
    let mut compared = 0u64;
    for s in &samples {
        let golden: Vec<Vec<i32>> = quant::golden::infer(package.stream(), &s.image)?
            .layers
            .iter()
            .map(|l| l.to_i32())
            .collect();
        let exact = quant::fixed::evaluate_f64(&package.network, &s.image);
        if let Some(m) = first_mismatch(&golden, &exact) {
            bail!(
                "{}: {m} (golden model != float64 evaluation)",
                s.path.display()
            );
        }
        let run = accelerator.run(package.stream(), &s.image)?;
        let simulated: Vec<Vec<i32>> = run.outputs.iter().map(|l| l.to_i32()).collect();
        if let Some(m) = first_mismatch(&golden, &simulated) {
            bail!(
                "{}: {m} (golden model != cycle-accurate simulator)",
                s.path.display()
            );
        }
        compared += golden.iter().map(|l| l.len() as u64).sum::<u64>();
    }
    let outcome = Outcome {
        package: a.package.display().to_string(),
        images: samples.len(),
        layers: net.layers().len(),
        values_compared: compared,
        checks: vec![
            "golden int8 == float64 evaluation of the quantized network",
            "cycle-accurate simulator == golden int8",
        ],
        passed: true,
    };
    if a.json {
        return print_json(&outcome);
    }
    outln!(
        "{}: {} images x {} layers, {} values: golden int8 == float64 evaluation == cycle-accurate simulator, bit-exact",
        outcome.package,
        outcome.images,
        outcome.layers,
        outcome.values_compared
    );
    Ok(())
}
