//! Seeded random record streams and images for the integration tests (from the shared test
//! support), and the golden model at the image sizes the tests configure.
#![allow(dead_code)]

use quant::golden::Fmap;
use quant::record::RecordStream;
use quant::tensor::Tensor3;

pub use inhand_tests::{seeded_image as image, seeded_stream as stream};

/// Every layer's output of the golden model at the image's size.
pub fn golden_any(stream: &RecordStream, image: &Tensor3<u8>) -> Vec<Fmap> {
    quant::golden::infer_any(stream, image)
        .expect("the tests use image sizes the layers take")
        .layers
}
