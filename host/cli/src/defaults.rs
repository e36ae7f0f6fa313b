//! The shipped packages and sample image, built into the binary so that `inhand simulate`,
//! `inhand estimate`, `inhand flash infer` and `inhand scenario` run with no files from the
//! user and from any folder (an installed `inhand` needs no source tree).
//!
//! The packages are the trained ruler's, drill's and pencil's, `weights/OBJECT/OBJECT.inhand`
//! (made by `inhand weights build`; a test checks each was quantized from the
//! `float.safetensors` beside it); the ruler's is the default of `simulate` and `estimate`.
//! The image is the first of the ruler's held-out test images, `weights/ruler/sample.png`.

use std::path::Path;

use anyhow::{Context, Result};
use quant::Tensor3;
use quant::package::Package;

/// The shipped packages: (name shown, bytes), in the flash order of `inhand scenario`.
const PACKAGES: [(&str, &[u8]); 3] = [
    (
        "weights/ruler/ruler.inhand (built in)",
        include_bytes!("../../../weights/ruler/ruler.inhand"),
    ),
    (
        "weights/drill/drill.inhand (built in)",
        include_bytes!("../../../weights/drill/drill.inhand"),
    ),
    (
        "weights/pencil/pencil.inhand (built in)",
        include_bytes!("../../../weights/pencil/pencil.inhand"),
    ),
];
const IMAGE: &[u8] = include_bytes!("../../../weights/ruler/sample.png");

/// Name shown for the built-in default package.
pub const PACKAGE_NAME: &str = PACKAGES[0].0;
/// Name shown for the built-in image.
pub const IMAGE_NAME: &str = "weights/ruler/sample.png (built in)";

/// A built-in package; its errors name it.
fn load((name, bytes): (&str, &[u8])) -> Result<Package> {
    Ok(Package::from_bytes(Path::new(name), bytes)?)
}

/// The default package (the ruler's).
pub fn package() -> Result<Package> {
    load(PACKAGES[0])
}

/// Every shipped package with the name shown for it.
pub fn packages() -> Result<Vec<(&'static str, Package)>> {
    PACKAGES.iter().map(|&p| Ok((p.0, load(p)?))).collect()
}

/// The default sample image as a `[3, 72, 88]` map.
pub fn image() -> Result<Tensor3<u8>> {
    let img = image::load_from_memory_with_format(IMAGE, image::ImageFormat::Png)
        .context("the built-in sample image")?;
    Ok(quant::image::rgb_to_planes(&img.to_rgb8()))
}
