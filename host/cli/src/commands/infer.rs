//! `inhand infer`: one image through the float reference or the golden fixed-point model.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use quant::golden::Fmap;
use quant::io::write_npy;
use quant::network::{IMAGE_HEIGHT, IMAGE_WIDTH, Network};
use serde::Serialize;

use super::{Model, ResizeArg, ensure_dir, print_json};

#[derive(clap::Args)]
pub struct Args {
    /// Float weights (.safetensors/.npz/.onnx: float reference) or a package (golden model).
    #[arg(long)]
    model: PathBuf,
    /// An 88x72 RGB(A) PNG.
    #[arg(long)]
    image: PathBuf,
    /// Write the binary mask as a PNG (255 = object).
    #[arg(long)]
    mask_out: Option<PathBuf>,
    /// Write the final logits as .npy ([1, 72, 88]; i8 for a package, f32 for float weights).
    #[arg(long)]
    logits_out: Option<PathBuf>,
    /// Write every layer's output as NN_<layer>.npy ([C, H, W]; u8 activations and i8 logits
    /// for a package, f32 for float weights).
    #[arg(long)]
    dump_dir: Option<PathBuf>,
    /// Scale an image that is not 88x72 instead of refusing it.
    #[arg(long, value_enum, default_value_t)]
    resize: ResizeArg,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Summary {
    model: String,
    kind: &'static str,
    object: Option<String>,
    image: String,
    positive_pixels: usize,
    pixels: usize,
    logit_min: f64,
    logit_max: f64,
}

/// File name of layer `i`'s dump.
pub fn dump_name(i: usize, layer: &str) -> String {
    format!("{:02}_{layer}.npy", i + 1)
}

/// Write a golden model's layers as `NN_<layer>.npy`.
pub fn dump_fmaps(dir: &Path, layers: &[Fmap]) -> Result<()> {
    ensure_dir(dir)?;
    for (i, (layer, map)) in Network::inhand().layers().iter().zip(layers).enumerate() {
        let path = dir.join(dump_name(i, layer.name));
        match map {
            Fmap::U8(t) => write_npy(&path, t)?,
            Fmap::I8(t) => write_npy(&path, t)?,
        }
    }
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let model =
        Model::load(&a.model).with_context(|| format!("reading model {}", a.model.display()))?;
    let image = quant::image::load_image(&a.image, a.resize.into())?;
    let (mask, kind, object, lo, hi) = match &model {
        Model::Float(w) => {
            let out = quant::float::infer(w, &image)?;
            if let Some(dir) = &a.dump_dir {
                ensure_dir(dir)?;
                for (i, (layer, t)) in Network::inhand()
                    .layers()
                    .iter()
                    .zip(&out.layers)
                    .enumerate()
                {
                    write_npy(&dir.join(dump_name(i, layer.name)), t)?;
                }
            }
            if let Some(p) = &a.logits_out {
                write_npy(p, out.logits())?;
            }
            let l = out.logits().data();
            let lo = l.iter().fold(f32::INFINITY, |m, &v| m.min(v)) as f64;
            let hi = l.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v)) as f64;
            (out.mask(), "float32 reference", None, lo, hi)
        }
        Model::Package(p) => {
            let out = quant::golden::infer(p.stream(), &image)?;
            if let Some(dir) = &a.dump_dir {
                dump_fmaps(dir, &out.layers)?;
            }
            if let Some(path) = &a.logits_out {
                write_npy(path, out.logits())?;
            }
            let l = out.logits().data();
            let scale = 2f64.powi(-p.network.formats.f_out[4]);
            let lo = *l.iter().min().expect("non-empty") as f64 * scale;
            let hi = *l.iter().max().expect("non-empty") as f64 * scale;
            (
                out.mask(p.network.threshold),
                "golden int8 model",
                Some(p.manifest.object.clone()),
                lo,
                hi,
            )
        }
    };
    if let Some(p) = &a.mask_out {
        quant::image::save_mask(p, &mask, IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32)?;
    }
    let summary = Summary {
        model: a.model.display().to_string(),
        kind,
        object,
        image: a.image.display().to_string(),
        positive_pixels: mask.iter().filter(|&&m| m).count(),
        pixels: mask.len(),
        logit_min: lo,
        logit_max: hi,
    };
    if a.json {
        return print_json(&summary);
    }
    outln!(
        "{} ({}{})",
        summary.model,
        kind,
        summary
            .object
            .as_deref()
            .map(|o| format!(", object `{o}`"))
            .unwrap_or_default()
    );
    outln!(
        "{}: {} of {} pixels positive ({:.2} %), logits in [{:.4}, {:.4}]",
        summary.image,
        summary.positive_pixels,
        summary.pixels,
        100.0 * summary.positive_pixels as f64 / summary.pixels as f64,
        lo,
        hi
    );
    Ok(())
}
