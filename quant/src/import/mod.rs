//! Import of trained float weights, as users bring them from PyTorch.
//!
//! Three formats carry the same ten tensors, named as in a PyTorch `state_dict` of the network:
//! `conv1.weight` ... `conv5.weight` shaped `[Cout, Cin, 3, 3]` and `conv1.bias` ...
//! `conv5.bias` shaped `[Cout]`:
//! - safetensors (`safetensors.torch.save_file(model.state_dict(), ...)`),
//! - NumPy `.npz` (`numpy.savez(path, **{k: v.numpy() for k, v in sd.items()})`),
//! - ONNX as written by `torch.onnx.export` (opset 11-18), read from the graph's structure.
//!
//! The same weights through any of them give the same [`FloatWeights`] and therefore identical
//! packages.
//!
//! safetensors is always read; the `.npz` and ONNX readers sit behind the crate features `npz`
//! and `onnx`, so that crates which only run the network (the simulator, the co-simulation)
//! do not build a zip reader or protobuf. A build without a format's feature refuses such a
//! file with [`QuantError::FormatDisabled`], naming the file and the feature.

#[cfg(feature = "npz")]
pub mod npz;
#[cfg(feature = "onnx")]
pub mod onnx;
pub mod safetensors;

use std::path::Path;

use crate::error::{QuantError, Result};
use crate::float::FloatWeights;
use crate::io::{limits, read_limited};

/// The weight file formats [`load`] understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightFormat {
    Safetensors,
    Npz,
    Onnx,
}

impl WeightFormat {
    /// Pick the format from the file's extension.
    pub fn from_path(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("safetensors") => Ok(Self::Safetensors),
            Some("npz") => Ok(Self::Npz),
            Some("onnx") => Ok(Self::Onnx),
            _ => Err(QuantError::UnknownWeightFormat { path: path.into() }),
        }
    }

    /// Name of the format in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Safetensors => "safetensors",
            Self::Npz => "NumPy .npz",
            Self::Onnx => "ONNX",
        }
    }

    /// The crate feature that builds this format's reader (`None`: always built).
    pub fn feature(self) -> Option<&'static str> {
        match self {
            Self::Safetensors => None,
            Self::Npz => Some("npz"),
            Self::Onnx => Some("onnx"),
        }
    }

    /// Whether this build reads the format.
    pub fn is_enabled(self) -> bool {
        match self {
            Self::Safetensors => true,
            Self::Npz => cfg!(feature = "npz"),
            Self::Onnx => cfg!(feature = "onnx"),
        }
    }
}

/// Load float weights from a `.safetensors`, `.npz` or `.onnx` file (at most
/// [`limits::WEIGHTS`] bytes). The format's feature is checked before the file is read.
pub fn load(path: &Path) -> Result<FloatWeights> {
    let format = WeightFormat::from_path(path)?;
    if let (false, Some(feature)) = (format.is_enabled(), format.feature()) {
        return Err(QuantError::FormatDisabled {
            path: path.into(),
            format: format.name(),
            feature,
        });
    }
    let bytes = read_limited(path, limits::WEIGHTS, "float weights")?;
    match format {
        WeightFormat::Safetensors => safetensors::from_bytes(path, &bytes),
        #[cfg(feature = "npz")]
        WeightFormat::Npz => npz::from_bytes(path, &bytes),
        #[cfg(feature = "onnx")]
        WeightFormat::Onnx => onnx::from_bytes(path, &bytes),
        #[cfg(not(all(feature = "npz", feature = "onnx")))]
        _ => unreachable!("disabled formats are refused above"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A format whose reader is not built is refused naming the file and the feature; the
    /// file is not even opened (it does not exist here).
    #[test]
    fn disabled_formats_name_the_feature() {
        for (name, format) in [("w.npz", WeightFormat::Npz), ("w.onnx", WeightFormat::Onnx)] {
            let err = load(Path::new(name)).unwrap_err();
            if format.is_enabled() {
                assert!(matches!(err, QuantError::Io { .. }), "{err}");
            } else {
                let feature = format.feature().unwrap();
                assert_eq!(
                    err.to_string(),
                    format!(
                        "{name}: reading {} weights needs quant's `{feature}` feature, which \
                         this build leaves out (rebuild with `--features quant/{feature}`)",
                        format.name()
                    )
                );
            }
        }
    }
}
