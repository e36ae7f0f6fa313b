//! The shipped default package and sample image, built into the binary so that
//! `inhand simulate` and `inhand estimate` run with no files from the user.
//!
//! The package is the trained ruler's, `weights/ruler/ruler.inhand` (made by `inhand weights
//! build`; a test checks it was quantized from `weights/ruler/float.safetensors`), and the image
//! is the first of its held-out test images, `weights/ruler/sample.png`.

use std::path::Path;

use anyhow::{Context, Result};
use quant::Tensor3;
use quant::package::Package;

const PACKAGE: &[u8] = include_bytes!("../../weights/ruler/ruler.inhand");
const IMAGE: &[u8] = include_bytes!("../../weights/ruler/sample.png");

/// Name shown for the built-in package.
pub const PACKAGE_NAME: &str = "weights/ruler/ruler.inhand (built in)";
/// Name shown for the built-in image.
pub const IMAGE_NAME: &str = "weights/ruler/sample.png (built in)";

/// The default package.
pub fn package() -> Result<Package> {
    Package::from_bytes(Path::new(PACKAGE_NAME), PACKAGE).context("the built-in package")
}

/// The default sample image as a `[3, 72, 88]` map.
pub fn image() -> Result<Tensor3<u8>> {
    let img = image::load_from_memory_with_format(IMAGE, image::ImageFormat::Png)
        .context("the built-in sample image")?;
    Ok(quant::image::rgb_to_planes(&img.to_rgb8()))
}
