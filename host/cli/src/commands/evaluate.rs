//! `inhand evaluate`: segmentation quality of float weights or a package on a labelled folder
//! (pixel accuracy, IoU and Dice over all pixels, the figures of Fast Reactive Grasping section III-B), with
//! an optional contact sheet of images, true masks and predictions.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use quant::image::{Resize, Sample};
use quant::quantize::{MaskCounts, MaskMetrics};
use rayon::prelude::*;
use serde::Serialize;

use super::{Model, print_json};
use inhand_render::sheet::contact_sheet;

#[derive(clap::Args)]
pub struct Args {
    /// Float weights (.safetensors, .npz, .onnx) or a package (.inhand).
    #[arg(long)]
    model: PathBuf,
    /// Folder of 88x72 PNGs, each with its NAME_mask.png (e.g. a dataset's test/ folder).
    #[arg(long)]
    data: PathBuf,
    /// Write a contact sheet PNG (image | truth | prediction | overlay) of the first images.
    #[arg(long)]
    sheet: Option<PathBuf>,
    /// Images on the contact sheet.
    #[arg(long, default_value_t = 12)]
    sheet_count: usize,
    #[arg(long)]
    json: bool,
}

/// The figures of one model on one folder.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    pub model: String,
    pub kind: &'static str,
    pub data: String,
    pub images: usize,
    /// Percent of pixels classified correctly.
    pub pixel_accuracy: f64,
    pub iou: f64,
    pub dice: f64,
}

/// Images of `dir` that all carry a mask (an unlabelled image is an error).
pub fn labelled(dir: &Path) -> Result<Vec<Sample>> {
    let samples = quant::image::load_folder(dir, Resize::Refuse)
        .with_context(|| format!("reading labelled images in {}", dir.display()))?;
    if let Some(s) = samples.iter().find(|s| s.mask.is_none()) {
        bail!(
            "{}: no mask {} (evaluation needs a ground-truth mask for every image)",
            s.path.display(),
            quant::image::mask_path(&s.path).display()
        );
    }
    Ok(samples)
}

/// Predicted masks of every sample and the metrics over all of them.
pub fn score(model: &Model, samples: &[Sample]) -> Result<(Vec<Vec<bool>>, MaskMetrics)> {
    let masks: Vec<Vec<bool>> = samples
        .par_iter()
        .map(|s| model.mask(&s.image))
        .collect::<quant::Result<_>>()?;
    let counts = masks
        .iter()
        .zip(samples)
        .map(|(m, s)| MaskCounts::of(m, s.mask.as_deref().expect("labelled samples")))
        .fold(MaskCounts::default(), |a, b| a + b);
    Ok((masks, counts.metrics()))
}

/// Contact sheet rows: each sample's image with its true mask and every predicted mask.
pub fn write_sheet(path: &Path, samples: &[Sample], predictions: &[&[Vec<bool>]]) -> Result<()> {
    let images: Vec<image::RgbImage> = samples
        .iter()
        .map(|s| quant::image::planes_to_rgb(&s.image))
        .collect();
    let masks: Vec<Vec<&[bool]>> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| {
            std::iter::once(s.mask.as_deref().expect("labelled samples"))
                .chain(predictions.iter().map(|p| p[i].as_slice()))
                .collect()
        })
        .collect();
    let cells: Vec<(&image::RgbImage, &[&[bool]])> = images
        .iter()
        .zip(&masks)
        .map(|(i, m)| (i, m.as_slice()))
        .collect();
    let sheet = contact_sheet(&cells, 3);
    quant::image::save_png(path, &image::DynamicImage::ImageRgb8(sheet))
        .with_context(|| format!("writing contact sheet {}", path.display()))
}

pub fn run(a: Args) -> Result<()> {
    let model =
        Model::load(&a.model).with_context(|| format!("reading model {}", a.model.display()))?;
    let samples = labelled(&a.data)?;
    let (masks, m) = score(&model, &samples)?;
    let e = Evaluation {
        model: a.model.display().to_string(),
        kind: model.kind(),
        data: a.data.display().to_string(),
        images: samples.len(),
        pixel_accuracy: 100.0 * m.pixel_accuracy,
        iou: m.iou,
        dice: m.dice,
    };
    if let Some(path) = &a.sheet {
        let n = a.sheet_count.min(samples.len());
        write_sheet(path, &samples[..n], &[&masks[..n]])?;
    }
    if a.json {
        return print_json(&e);
    }
    outln!(
        "{} ({}) on {} images of {}: pixel accuracy {:.2} %, IoU {:.4}, Dice {:.4}",
        e.model,
        e.kind,
        e.images,
        e.data,
        e.pixel_accuracy,
        e.iou,
        e.dice
    );
    if let Some(path) = &a.sheet {
        outln!("contact sheet: {}", path.display());
    }
    Ok(())
}
