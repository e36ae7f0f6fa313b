//! One module per subcommand.

pub mod dataset;
pub mod estimate;
pub mod evaluate;
pub mod flash;
pub mod infer;
pub mod package;
pub mod quantize;
pub mod scenario;
pub mod simulate;
pub mod train;
pub mod validate;
pub mod weights;

use std::path::Path;

use anyhow::{Context, Result};
use clap::ValueEnum;
use quant::image::Resize;

/// `--resize`: what to do with images that are not 88x72.
#[derive(Clone, Copy, Debug, Default, ValueEnum)]
pub enum ResizeArg {
    /// Refuse them (default: never resize silently).
    #[default]
    None,
    Nearest,
    Bilinear,
}

impl From<ResizeArg> for Resize {
    fn from(r: ResizeArg) -> Self {
        match r {
            ResizeArg::None => Resize::Refuse,
            ResizeArg::Nearest => Resize::Nearest,
            ResizeArg::Bilinear => Resize::Bilinear,
        }
    }
}

/// Print a value as pretty JSON on stdout.
pub fn print_json(value: &impl serde::Serialize) -> Result<()> {
    println!(
        "{}",
        serde_json::to_string_pretty(value).context("serializing JSON output")?
    );
    Ok(())
}

/// Create an output folder (and parents) if missing.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating folder {}", dir.display()))
}

/// A model given on the command line: float weights or a package, told apart by content.
pub enum Model {
    Float(quant::FloatWeights),
    Package(Box<quant::package::Package>),
}

impl Model {
    pub fn load(path: &Path) -> Result<Self> {
        if quant::package::is_package(path)? {
            Ok(Model::Package(Box::new(quant::package::Package::load(
                path,
            )?)))
        } else {
            Ok(Model::Float(quant::import::load(path)?))
        }
    }

    /// `float32` or `int8`.
    pub fn kind(&self) -> &'static str {
        match self {
            Model::Float(_) => "float32",
            Model::Package(_) => "int8",
        }
    }

    /// The segmentation mask of one image: float32 reference (sigmoid > 0.5) or golden int8
    /// model (logit > the package's threshold).
    pub fn mask(&self, image: &quant::Tensor3<u8>) -> quant::Result<Vec<bool>> {
        Ok(match self {
            Model::Float(w) => quant::float::infer(w, image)?.mask(),
            Model::Package(p) => quant::golden::infer(p.stream(), image)?.mask(p.network.threshold),
        })
    }
}
