//! Float weights in a safetensors file (`safetensors.torch.save_file(model.state_dict())`).

use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::error::{QuantError, Result, clip_name};
use crate::float::{FloatWeights, NamedTensor};
use crate::io::write_atomic;

/// Parse safetensors bytes read from `path`. F32 and F64 tensors are accepted.
pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    parse(path, bytes).map_err(QuantError::bounded)
}

fn parse(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| QuantError::Corrupt {
        path: path.into(),
        format: "safetensors",
        detail: e.to_string(),
    })?;
    let mut tensors = Vec::new();
    for (name, view) in st.tensors() {
        let data: Vec<f32> = match view.dtype() {
            Dtype::F32 => view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect(),
            Dtype::F64 => view
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")) as f32)
                .collect(),
            other => {
                return Err(QuantError::TensorDtype {
                    path: path.into(),
                    name: clip_name(&name).into_owned(),
                    found: format!("{other:?}"),
                });
            }
        };
        tensors.push(NamedTensor {
            name,
            shape: view.shape().to_vec(),
            data,
        });
    }
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    FloatWeights::from_named(path, tensors)
}

/// Serialize weights as an F32 safetensors file (the layout `inhand train` writes).
pub fn to_bytes(weights: &FloatWeights) -> Vec<u8> {
    let tensors = weights.named_tensors();
    let buffers: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|t| {
            (
                t.name,
                t.shape,
                t.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            )
        })
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = buffers
        .iter()
        .map(|(n, s, d)| {
            let view = safetensors::tensor::TensorView::new(Dtype::F32, s.clone(), d)
                .expect("shape and byte count agree by construction");
            (n.clone(), view)
        })
        .collect();
    safetensors::serialize(views, None).expect("serializing in-memory tensors")
}

/// Write weights as safetensors, atomically.
pub fn save(path: &Path, weights: &FloatWeights) -> Result<()> {
    let bytes = to_bytes(weights);
    write_atomic(path, |w| w.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header with an unknown dtype: serde's message lists every known dtype and echoes the
    /// unknown one, which made errors of unbounded length
    /// (`fuzz/regressions/safetensors_weights/unknown-dtype-long-message`).
    #[test]
    fn unknown_dtype_error_is_bounded() {
        let header = format!(
            r#"{{"w":{{"dtype":"{}","shape":[1],"data_offsets":[0,4]}}}}"#,
            "X".repeat(1000)
        );
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&[0; 4]);
        let err = from_bytes(Path::new("w.safetensors"), &bytes).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, QuantError::Corrupt { .. }), "{text}");
        assert!(text.starts_with("w.safetensors: not a valid safetensors file: invalid JSON"));
        assert!(text.len() <= 250 && text.ends_with("..."), "{text}");
    }
}
