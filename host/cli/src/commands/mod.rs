//! One module per subcommand.

pub mod dataset;
pub mod demo;
pub mod estimate;
pub mod evaluate;
pub mod explore;
pub mod flash;
pub mod infer;
pub mod package;
pub mod quantize;
pub mod record;
pub mod robot;
pub mod scenario;
pub mod simulate;
pub mod teleop;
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

/// `--object`: the renderer's objects as command-line values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ObjectArg {
    /// A long, thin ruler (wood, steel, aluminium or plastic) with a mm scale.
    Ruler,
    /// The YCB 035 power drill: body, chuck, handle and battery.
    Drill,
    /// Pencils, often several standing in a cup.
    Pencil,
    /// No object: backgrounds, fingers, hands and empty cups only.
    None,
}

impl From<ObjectArg> for inhand_render::ObjectKind {
    fn from(o: ObjectArg) -> Self {
        match o {
            ObjectArg::Ruler => Self::Ruler,
            ObjectArg::Drill => Self::Drill,
            ObjectArg::Pencil => Self::Pencil,
            ObjectArg::None => Self::None,
        }
    }
}

/// Print a value as pretty JSON on stdout.
pub fn print_json(value: &impl serde::Serialize) -> Result<()> {
    outln!(
        "{}",
        serde_json::to_string_pretty(value).context("serializing JSON output")?
    );
    Ok(())
}

/// Create an output folder (and parents) if missing.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating folder {}", dir.display()))
}

/// Read a package file (size-limited to [`quant::io::limits::PACKAGE`]).
pub fn read_package(path: &Path) -> Result<quant::package::Package> {
    let bytes = quant::io::read_limited(path, quant::io::limits::PACKAGE, "inhand package")?;
    Ok(quant::package::Package::from_bytes(path, &bytes)?)
}

/// A model given on the command line: float weights or a package, told apart by content.
pub enum Model {
    Float(quant::FloatWeights),
    Package(Box<quant::package::Package>),
}

impl Model {
    pub fn load(path: &Path) -> Result<Self> {
        if quant::package::is_package(path)? {
            Ok(Model::Package(Box::new(read_package(path)?)))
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
