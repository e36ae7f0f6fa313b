//! Segmentation quality of float weights on a labelled split, measured with `quant`'s float32
//! reference (the exact inference the shipped weights get): pixel accuracy, IoU and Dice of the
//! object class over all pixels of the split (seed 004 section III-B reports pixel accuracy).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use quant::FloatWeights;
use quant::image::Sample;

/// Pixel counts of predicted vs true masks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    pub true_positive: u64,
    pub false_positive: u64,
    pub false_negative: u64,
    pub true_negative: u64,
}

impl Confusion {
    /// Count one predicted mask against its ground truth.
    pub fn add(&mut self, predicted: &[bool], truth: &[bool]) {
        for (&p, &t) in predicted.iter().zip(truth) {
            match (p, t) {
                (true, true) => self.true_positive += 1,
                (true, false) => self.false_positive += 1,
                (false, true) => self.false_negative += 1,
                (false, false) => self.true_negative += 1,
            }
        }
    }

    fn merge(mut self, o: Self) -> Self {
        self.true_positive += o.true_positive;
        self.false_positive += o.false_positive;
        self.false_negative += o.false_negative;
        self.true_negative += o.true_negative;
        self
    }

    pub fn pixels(&self) -> u64 {
        self.true_positive + self.false_positive + self.false_negative + self.true_negative
    }
}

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
    pub confusion: Confusion,
}

impl Quality {
    pub fn from_confusion(images: usize, c: Confusion) -> Self {
        let tp = c.true_positive as f64;
        let union = (c.true_positive + c.false_positive + c.false_negative) as f64;
        let pixels = c.pixels().max(1) as f64;
        Self {
            images,
            pixel_accuracy: 100.0 * (c.true_positive + c.true_negative) as f64 / pixels,
            iou: if union == 0.0 { 1.0 } else { tp / union },
            dice: if union == 0.0 {
                1.0
            } else {
                2.0 * tp / (union + tp)
            },
            confusion: c,
        }
    }
}

/// Float32 quality of `weights` on labelled samples (samples without a mask are ignored).
pub fn evaluate(weights: &FloatWeights, samples: &[&Sample]) -> Quality {
    let labelled: Vec<&Sample> = samples.iter().copied().filter(|s| s.mask.is_some()).collect();
    let confusion = labelled
        .par_iter()
        .map(|s| {
            let mut c = Confusion::default();
            let mask = quant::float::infer(weights, &s.image).mask();
            c.add(&mask, s.mask.as_deref().expect("filtered to labelled samples"));
            c
        })
        .reduce(Confusion::default, Confusion::merge);
    Quality::from_confusion(labelled.len(), confusion)
}
