//! Errors of the trainer: every variant names the folder, file or value at fault.

use std::path::PathBuf;

/// Errors from loading a training set, training and writing the results.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{}: no such dataset folder (expected `train/` and `test/` inside it, as `inhand dataset --split` writes)", dir.display())]
    MissingSplit { dir: PathBuf },
    #[error("{}: image has no mask `{}` (training needs a ground-truth mask for every image)", image.display(), mask.display())]
    MissingMask { image: PathBuf, mask: PathBuf },
    #[error("{}: the split has {count} image(s); training needs at least {needed}", dir.display())]
    TooFewImages {
        dir: PathBuf,
        count: usize,
        needed: usize,
    },
    #[error("invalid training setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("training diverged at epoch {epoch}, step {step}: loss is {loss}")]
    Diverged {
        epoch: usize,
        step: usize,
        loss: f32,
    },
    #[error(transparent)]
    Quant(#[from] quant::QuantError),
}

pub type Result<T> = std::result::Result<T, TrainError>;
