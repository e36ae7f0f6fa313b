//! `quant`: the in-hand segmentation network of Fast Reactive Grasping (section III-B) in float and in 8-bit
//! dynamic fixed point, the quantizer that maps one to the other, and the weight formats that
//! carry the result to the microcontroller (design.md sections 2-4).
//!
//! - [`network`]: the fixed layer program and its workload.
//! - [`float`]: trained float weights and the float32 reference inference.
//! - [`golden`]: the bit-exact integer model every other implementation must equal.
//! - [`fixed`]: fractional-length formats, the quantized network and the f64 exact check.
//! - [`quantize`]: range calibration and layer-wise refinement of the formats.
//! - [`record`], [`package`]: the 112-byte record, the 43-record stream and the package file.
//! - [`import`]: safetensors, NumPy `.npz` (feature `npz`) and ONNX (feature `onnx`; its
//!   exporter for tests: feature `export`) readers for PyTorch weights.
//! - [`image`], [`io`]: PNG images and masks, size-limited reads and atomic writes.

pub mod error;
pub mod fixed;
pub mod float;
pub mod golden;
pub mod image;
pub mod import;
pub mod io;
pub mod network;
pub mod package;
pub mod quantize;
pub mod record;
pub mod tensor;

pub use error::{QuantError, Result};
pub use fixed::{ConvFormat, Formats, QuantizedNetwork};
pub use float::FloatWeights;
pub use network::{Layer, LayerKind, Network, Shape};
pub use record::{RecordStream, WeightRecord};
pub use tensor::Tensor3;
