//! The `quant` integration tests' random weights and images, from the shared test support.

#![allow(unused_imports)] // each test binary uses its own part of this module

pub use inhand_tests::{he_weights, random_image, random_weights, uniform_weights};
