//! The training set: the image/mask pairs of `DIR/train` and `DIR/test` as `inhand dataset
//! --split` writes them (88x72 RGB PNG + binary `_mask.png`), turned into batches with the only
//! augmentation of Fast Reactive Grasping section III-B: random horizontal and vertical flips.

use std::path::{Path, PathBuf};

use quant::image::{Resize, Sample, load_folder, mask_path};
use quant::network::{IMAGE_HEIGHT, IMAGE_WIDTH};

use crate::error::{Result, TrainError};

/// Pixels of one image plane.
pub const PIXELS: usize = IMAGE_WIDTH * IMAGE_HEIGHT;

/// One labelled image: RGB planes as the network sees them (`pixel / 256`) and the mask as 0/1.
#[derive(Clone, Debug)]
pub struct Example {
    pub path: PathBuf,
    /// `[3, 72, 88]`, row-major.
    pub image: Vec<f32>,
    /// `[72, 88]`, 1.0 = object.
    pub mask: Vec<f32>,
    /// The original sample (u8 planes and boolean mask), for evaluation with `quant`.
    pub sample: Sample,
}

/// The two halves of a dataset folder.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub dir: PathBuf,
    pub train: Vec<Example>,
    pub test: Vec<Example>,
}

impl Dataset {
    /// Load `dir/train` and `dir/test`. Every image needs its mask; sizes and binary masks are
    /// checked by `quant::image` (its errors name the file and the offending pixel).
    pub fn load(dir: &Path) -> Result<Self> {
        let train = load_split(&dir.join("train"), 1)?;
        let test = load_split(&dir.join("test"), 1)?;
        Ok(Self {
            dir: dir.into(),
            train,
            test,
        })
    }
}

fn load_split(dir: &Path, needed: usize) -> Result<Vec<Example>> {
    if !dir.is_dir() {
        return Err(TrainError::MissingSplit { dir: dir.into() });
    }
    let samples = load_folder(dir, Resize::Refuse)?;
    if samples.len() < needed {
        return Err(TrainError::TooFewImages {
            dir: dir.into(),
            count: samples.len(),
            needed,
        });
    }
    samples.into_iter().map(Example::from_sample).collect()
}

impl Example {
    pub fn from_sample(sample: Sample) -> Result<Self> {
        let Some(mask) = &sample.mask else {
            return Err(TrainError::MissingMask {
                mask: mask_path(&sample.path),
                image: sample.path,
            });
        };
        Ok(Self {
            path: sample.path.clone(),
            image: sample
                .image
                .data()
                .iter()
                .map(|&p| p as f32 / 256.0)
                .collect(),
            mask: mask.iter().map(|&m| if m { 1.0 } else { 0.0 }).collect(),
            sample,
        })
    }
}

/// Which flips to apply to one example of a batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Flip {
    pub horizontal: bool,
    pub vertical: bool,
}

/// Copy one `[72, 88]` plane into `out`, flipped as asked.
pub fn flip_plane(plane: &[f32], flip: Flip, out: &mut Vec<f32>) {
    for y in 0..IMAGE_HEIGHT {
        let sy = if flip.vertical {
            IMAGE_HEIGHT - 1 - y
        } else {
            y
        };
        let row = &plane[sy * IMAGE_WIDTH..(sy + 1) * IMAGE_WIDTH];
        if flip.horizontal {
            out.extend(row.iter().rev());
        } else {
            out.extend_from_slice(row);
        }
    }
}

/// A batch as flat NCHW buffers: images `[n, 3, 72, 88]`, masks `[n, 1, 72, 88]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    pub len: usize,
    pub images: Vec<f32>,
    pub masks: Vec<f32>,
}

/// Assemble a batch from `examples[i]` for each index, each with its flip.
pub fn batch(examples: &[Example], picks: &[(usize, Flip)]) -> Batch {
    let mut images = Vec::with_capacity(picks.len() * 3 * PIXELS);
    let mut masks = Vec::with_capacity(picks.len() * PIXELS);
    for &(i, flip) in picks {
        let e = &examples[i];
        for c in 0..3 {
            flip_plane(&e.image[c * PIXELS..(c + 1) * PIXELS], flip, &mut images);
        }
        flip_plane(&e.mask, flip, &mut masks);
    }
    Batch {
        len: picks.len(),
        images,
        masks,
    }
}
