//! Segmentation quality of float weights on a labelled split, measured with `quant`'s float32
//! reference (the exact inference the shipped weights get): pixel accuracy, IoU and Dice of the
//! object class over all pixels of the split (Fast Reactive Grasping section III-B reports pixel accuracy).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use quant::FloatWeights;
use quant::image::Sample;
use quant::quantize::{MaskCounts, MaskMetrics};

/// Quality figures of one split.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    pub images: usize,
    /// Fraction of pixels classified correctly, in percent.
    pub pixel_accuracy: f64,
    /// Object-class intersection over union (1.0 when neither mask has an object pixel).
    pub iou: f64,
    /// Object-class Dice coefficient (1.0 when neither mask has an object pixel).
    pub dice: f64,
}

impl Quality {
    pub fn new(images: usize, m: MaskMetrics) -> Self {
        Self {
            images,
            pixel_accuracy: 100.0 * m.pixel_accuracy,
            iou: m.iou,
            dice: m.dice,
        }
    }
}

/// Float32 quality of `weights` on labelled samples (samples without a mask are ignored);
/// weights whose activations overflow f32 are an error naming the layer.
pub fn evaluate(weights: &FloatWeights, samples: &[&Sample]) -> quant::Result<Quality> {
    let labelled: Vec<(&Sample, &[bool])> = samples
        .iter()
        .filter_map(|s| s.mask.as_deref().map(|m| (*s, m)))
        .collect();
    let counts = labelled
        .par_iter()
        .map(|(s, truth)| {
            quant::float::infer(weights, &s.image).map(|o| MaskCounts::of(&o.mask(), truth))
        })
        .try_reduce(MaskCounts::default, |a, b| Ok(a + b))?;
    Ok(Quality::new(labelled.len(), counts.metrics()))
}
