//! Named float32 tensors and their safetensors bytes: the weight files of the pipelines'
//! networks (the quadruped-with-arm paper's GRU, the high-speed hand paper's fingertip CNN),
//! named as PyTorch names them so that either side can load the other's files
//! (`docs/teleop/core.md` section 6). Only the byte format lives here; which tensors a network
//! needs, and their shapes, are the network's business.

use std::collections::BTreeMap;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

/// One tensor: its shape and its values in row-major order.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// Why safetensors bytes could not be read as float32 tensors.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TensorsError {
    /// The bytes are not a safetensors file (header, offsets, lengths).
    #[error("not a safetensors file: {0}")]
    Format(String),
    /// A tensor of another element type.
    #[error("tensor {tensor:?} is {dtype} {shape:?}, expected F32")]
    NotF32 {
        tensor: String,
        shape: Vec<usize>,
        dtype: String,
    },
}

/// The safetensors bytes of `tensors`, with `metadata` in the header.
pub fn encode(tensors: BTreeMap<String, Tensor>, metadata: BTreeMap<String, String>) -> Vec<u8> {
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(name, t)| {
            let b = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
            (name, t.shape, b)
        })
        .collect();
    let views: Vec<(String, TensorView)> = bytes
        .iter()
        .map(|(name, shape, b)| {
            let view = TensorView::new(Dtype::F32, shape.clone(), b)
                .expect("a tensor's data has 4 bytes per element of its shape");
            (name.clone(), view)
        })
        .collect();
    safetensors::serialize(views, Some(metadata.into_iter().collect()))
        .expect("float32 tensors with consistent shapes serialize")
}

/// Every tensor of safetensors `bytes`, by name; each must be F32.
pub fn decode(bytes: &[u8]) -> Result<BTreeMap<String, Tensor>, TensorsError> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| TensorsError::Format(e.to_string()))?;
    let mut tensors = BTreeMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != Dtype::F32 {
            return Err(TensorsError::NotF32 {
                tensor: name,
                shape: view.shape().to_vec(),
                dtype: format!("{:?}", view.dtype()),
            });
        }
        let data = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        tensors.insert(
            name,
            Tensor {
                shape: view.shape().to_vec(),
                data,
            },
        );
    }
    Ok(tensors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tensors_round_trip_with_their_metadata_and_other_types_are_refused() {
        let mut tensors = BTreeMap::new();
        tensors.insert(
            "fc1.weight".to_string(),
            Tensor {
                shape: vec![2, 3],
                data: vec![1.0, -2.5, 0.0, f32::MIN_POSITIVE, 3.25, -0.0],
            },
        );
        tensors.insert(
            "fc1.bias".to_string(),
            Tensor {
                shape: vec![2],
                data: vec![0.5, 7.0],
            },
        );
        let meta = BTreeMap::from([("head".to_string(), "paper".to_string())]);
        let bytes = encode(tensors.clone(), meta);
        assert_eq!(decode(&bytes).unwrap(), tensors);
        let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
        assert_eq!(
            header.metadata().as_ref().and_then(|m| m.get("head")),
            Some(&"paper".to_string())
        );

        let ints = [1u8, 2, 3, 4];
        let view = TensorView::new(Dtype::U8, vec![4], &ints).unwrap();
        let other = safetensors::serialize(vec![("ids", view)], None).unwrap();
        assert_eq!(
            decode(&other),
            Err(TensorsError::NotF32 {
                tensor: "ids".into(),
                shape: vec![4],
                dtype: "U8".into(),
            })
        );
        assert!(matches!(
            decode(b"not a file"),
            Err(TensorsError::Format(_))
        ));
    }
}
