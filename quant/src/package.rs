//! The package: one file that carries a quantized network to the microcontroller (design.md
//! section 4).
//!
//! It is a safetensors container with
//! - a tensor `stream`, U8, shape `[43, 112]`: the exact bytes the MCU sends, record by record
//!   in schedule order;
//! - a metadata key `inhand.manifest` holding JSON ([`Manifest`]): format version, object
//!   name, per-layer fractional lengths and shifts, mask threshold, the SHA-256 of the float
//!   weights it was made from ([`FloatWeights::fingerprint`](crate::FloatWeights::fingerprint))
//!   and the calibration report.
//!
//! Reading a package verifies all of it: the tensor's name, type and shape, the manifest's
//! layers against the network, every record's shifts against the manifest's formats, zero
//! weights beyond each layer's Cin, and the accumulator bound.

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};
use serde::{Deserialize, Serialize};

use crate::error::{DETAIL_ECHO, QuantError, Result, clip, clip_name};
use crate::fixed::{ConvFormat, Formats, QuantizedNetwork};
use crate::io::{limits, read_limited, write_atomic};
use crate::network::{Network, RECORD_BYTES};
use crate::quantize::CalibrationReport;
use crate::record::RecordStream;

/// Version of the manifest layout this code reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Metadata key of the manifest.
pub const MANIFEST_KEY: &str = "inhand.manifest";
/// Name of the record tensor.
pub const STREAM_TENSOR: &str = "stream";
/// Identifies the layer program the records are for.
pub const NETWORK_ID: &str = "inhand-seed004-encdec-v1";

/// Formats and shifts of one convolution as stored in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "LayerFields")]
pub struct LayerManifest {
    pub name: String,
    #[serde(flatten)]
    pub format: ConvFormat,
    pub bias_shift: i32,
    pub out_shift: i32,
}

/// A manifest layer as read: every field named, and no other (serde cannot refuse unknown
/// fields of a struct with a flattened member, so reading goes through this one).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerFields {
    name: String,
    f_in: i32,
    f_w: i32,
    f_b: i32,
    f_out: i32,
    bias_shift: i32,
    out_shift: i32,
}

impl From<LayerFields> for LayerManifest {
    fn from(l: LayerFields) -> Self {
        Self {
            name: l.name,
            format: ConvFormat {
                f_in: l.f_in,
                f_w: l.f_w,
                f_b: l.f_b,
                f_out: l.f_out,
            },
            bias_shift: l.bias_shift,
            out_shift: l.out_shift,
        }
    }
}

/// The JSON manifest of a package. Unknown fields are refused here and in every part of the
/// calibration report: a manifest this build does not fully understand is not read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format_version: u32,
    pub network: String,
    pub object: String,
    pub mask_threshold: i8,
    pub float_weights_sha256: String,
    pub layers: Vec<LayerManifest>,
    pub calibration: CalibrationReport,
}

/// A quantized network with its manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Package {
    pub manifest: Manifest,
    pub network: QuantizedNetwork,
}

impl Package {
    /// Assemble a package from a quantization result.
    pub fn new(
        object: &str,
        network: QuantizedNetwork,
        float_weights_sha256: String,
        calibration: CalibrationReport,
    ) -> Self {
        let layers = Network::inhand()
            .convs()
            .iter()
            .zip(network.formats.all())
            .map(|(spec, format)| LayerManifest {
                name: spec.name.into(),
                format,
                bias_shift: format.bias_shift(),
                out_shift: format.out_shift(),
            })
            .collect();
        let manifest = Manifest {
            format_version: FORMAT_VERSION,
            network: NETWORK_ID.into(),
            object: object.into(),
            mask_threshold: network.threshold,
            float_weights_sha256,
            layers,
            calibration,
        };
        Self { manifest, network }
    }

    /// The stream of one inference.
    pub fn stream(&self) -> &RecordStream {
        &self.network.stream
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let stream = self.network.stream.to_bytes();
        let n = stream.len() / RECORD_BYTES;
        let view = safetensors::tensor::TensorView::new(Dtype::U8, vec![n, RECORD_BYTES], &stream)
            .expect("stream length is a whole number of records");
        let manifest = serde_json::to_string(&self.manifest).expect("manifest serializes");
        let metadata = HashMap::from([(MANIFEST_KEY.to_string(), manifest)]);
        safetensors::serialize([(STREAM_TENSOR, view)], Some(metadata))
            .expect("serializing in memory")
    }

    /// Write the package atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = self.to_bytes();
        write_atomic(path, |w| w.write_all(&bytes))
    }

    /// Read and verify a package file.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = read_limited(path, limits::PACKAGE, "inhand packages")?;
        Self::from_bytes(path, &bytes)
    }

    /// Parse and verify package bytes read from `path`.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self> {
        Self::parse(path, bytes).map_err(QuantError::bounded)
    }

    fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let bad = |detail: String| QuantError::Package {
            path: path.into(),
            detail,
        };
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| QuantError::Corrupt {
            path: path.into(),
            format: "inhand package (safetensors)",
            detail: e.to_string(),
        })?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| QuantError::Corrupt {
            path: path.into(),
            format: "inhand package (safetensors)",
            detail: e.to_string(),
        })?;
        let manifest_json = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(MANIFEST_KEY))
            .ok_or_else(|| {
                bad(format!(
                    "no `{MANIFEST_KEY}` metadata: not an inhand package"
                ))
            })?;
        let manifest: Manifest =
            serde_json::from_str(manifest_json).map_err(|e| bad(format!("manifest JSON: {e}")))?;
        if manifest.format_version != FORMAT_VERSION {
            return Err(bad(format!(
                "format_version {} (this build reads version {FORMAT_VERSION})",
                manifest.format_version
            )));
        }
        if manifest.network != NETWORK_ID {
            return Err(bad(format!(
                "made for network `{}`, expected `{NETWORK_ID}`",
                clip_name(&manifest.network)
            )));
        }
        let names: Vec<String> = st.names().into_iter().map(String::from).collect();
        if names != [STREAM_TENSOR] {
            return Err(bad(format!(
                "tensors {}, expected exactly [\"{STREAM_TENSOR}\"]",
                clip(&format!("{names:?}"), DETAIL_ECHO)
            )));
        }
        let view = st.tensor(STREAM_TENSOR).map_err(|e| bad(e.to_string()))?;
        let net = Network::inhand();
        let expected = [net.record_count(), RECORD_BYTES];
        if view.dtype() != Dtype::U8 || view.shape() != expected {
            return Err(bad(format!(
                "tensor `{STREAM_TENSOR}` is {:?} {:?}, expected U8 {expected:?}",
                view.dtype(),
                view.shape()
            )));
        }
        let stream = RecordStream::from_bytes(view.data())
            .map_err(|e| bad(format!("record stream: {e}")))?;
        let convs = net.convs();
        if manifest.layers.len() != convs.len() {
            return Err(bad(format!(
                "manifest lists {} layers, expected {}",
                manifest.layers.len(),
                convs.len()
            )));
        }
        for (spec, l) in convs.iter().zip(&manifest.layers) {
            if l.name != spec.name {
                return Err(bad(format!(
                    "manifest layer `{}` where `{}` was expected",
                    clip_name(&l.name),
                    spec.name
                )));
            }
            if l.bias_shift != l.format.bias_shift() || l.out_shift != l.format.out_shift() {
                return Err(bad(format!(
                    "{}: shifts {}/{} do not follow from its formats ({}/{})",
                    spec.name,
                    l.bias_shift,
                    l.out_shift,
                    l.format.bias_shift(),
                    l.format.out_shift()
                )));
            }
        }
        let formats =
            Formats::from_convs(&manifest.layers.iter().map(|l| l.format).collect::<Vec<_>>())
                .map_err(|e| bad(format!("manifest formats: {e}")))?;
        for (i, spec) in convs.iter().enumerate() {
            let f = formats.conv(i);
            for (k, r) in stream.conv(i).iter().enumerate() {
                if r.bias_shift as i32 != f.bias_shift() || r.out_shift as i32 != f.out_shift() {
                    return Err(bad(format!(
                        "record {} ({} feature {k}) has bias_shift {} / out_shift {}, the manifest says {} / {}",
                        spec.first_record + k,
                        spec.name,
                        r.bias_shift,
                        r.out_shift,
                        f.bias_shift(),
                        f.out_shift()
                    )));
                }
            }
        }
        check_report(&manifest).map_err(bad)?;
        let network = QuantizedNetwork {
            formats,
            stream,
            threshold: manifest.mask_threshold,
        };
        Ok(Self { manifest, network })
    }
}

/// Check the calibration report against the manifest's layers: one entry per convolution in
/// program order, with the layer's name, formats and shifts; refinement steps name a layer and
/// one of its three formats; every accuracy is a fraction in 0..=1.
fn check_report(m: &Manifest) -> std::result::Result<(), String> {
    let r = &m.calibration;
    if r.layers.len() != m.layers.len() {
        return Err(format!(
            "calibration report lists {} layers, the manifest {}",
            r.layers.len(),
            m.layers.len()
        ));
    }
    for (k, (rl, ml)) in r.layers.iter().zip(&m.layers).enumerate() {
        if rl.name != ml.name {
            return Err(format!(
                "calibration report layer {k} is `{}`, the manifest's is `{}`",
                clip_name(&rl.name),
                ml.name
            ));
        }
        if rl.format != ml.format || rl.bias_shift != ml.bias_shift || rl.out_shift != ml.out_shift
        {
            return Err(format!(
                "calibration report gives {} formats f_in/f_w/f_b/f_out {}/{}/{}/{} and shifts \
                 {}/{}, the manifest {}/{}/{}/{} and {}/{}",
                ml.name,
                rl.format.f_in,
                rl.format.f_w,
                rl.format.f_b,
                rl.format.f_out,
                rl.bias_shift,
                rl.out_shift,
                ml.format.f_in,
                ml.format.f_w,
                ml.format.f_b,
                ml.format.f_out,
                ml.bias_shift,
                ml.out_shift
            ));
        }
    }
    for (k, step) in r.refinement.iter().enumerate() {
        if !m.layers.iter().any(|l| l.name == step.layer)
            || !["f_w", "f_b", "f_out"].contains(&step.tensor.as_str())
        {
            return Err(format!(
                "calibration report refinement step {k} changes `{}` of `{}`; expected f_w, \
                 f_b or f_out of a layer",
                clip_name(&step.tensor),
                clip_name(&step.layer)
            ));
        }
    }
    let metrics = [
        ("fixed", Some(r.fixed)),
        ("fixed_vs_float", Some(r.fixed_vs_float)),
        ("float", r.float),
    ];
    for (name, m) in metrics {
        let Some(m) = m else { continue };
        for (field, v) in [
            ("pixel_accuracy", m.pixel_accuracy),
            ("iou", m.iou),
            ("dice", m.dice),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!(
                    "calibration report {name}.{field} is {v}, expected a fraction in 0..=1"
                ));
            }
        }
    }
    Ok(())
}

/// Whether `path` holds a package rather than float weights: `.inhand` files always; other
/// safetensors files when they carry the manifest key.
pub fn is_package(path: &Path) -> Result<bool> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("inhand") => Ok(true),
        Some("safetensors") => {
            let bytes = read_limited(path, limits::WEIGHTS, "safetensors files")?;
            Ok(SafeTensors::read_metadata(&bytes)
                .ok()
                .and_then(|(_, m)| m.metadata().as_ref().map(|m| m.contains_key(MANIFEST_KEY)))
                .unwrap_or(false))
        }
        _ => Ok(false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A package whose only tensor has a 1,000-byte name: the name was echoed whole
    /// (`fuzz/regressions/package/long-tensor-name`).
    #[test]
    fn long_names_in_errors_are_cut() {
        let name = "n".repeat(1000);
        let view = safetensors::tensor::TensorView::new(Dtype::U8, vec![1], &[0]).unwrap();
        let bytes = safetensors::serialize(
            [(name.as_str(), view)],
            Some(HashMap::from([(
                MANIFEST_KEY.to_string(),
                "{".repeat(1000),
            )])),
        )
        .unwrap();
        let err = Package::from_bytes(Path::new("p.inhand"), &bytes).unwrap_err();
        let text = err.to_string();
        assert!(
            text.starts_with("p.inhand: package is inconsistent: manifest JSON"),
            "{text}"
        );
        assert!(text.len() <= 250, "{text}");
    }
}
