//! `inhand quantize`: float weights + calibration images -> an 8-bit package.

use std::path::PathBuf;

use anyhow::{Context, Result};
use quant::package::Package;
use quant::quantize::{CalibrationReport, MaskReference, QuantizeOptions};

use super::{ResizeArg, print_json};
use crate::progress::Bar;

#[derive(clap::Args)]
pub struct Args {
    /// Trained float weights: .safetensors, .npz or .onnx (PyTorch names conv1.weight ... conv5.bias).
    #[arg(long)]
    weights: PathBuf,
    /// Folder of 88x72 calibration PNGs; NAME_mask.png beside NAME.png is its ground truth.
    #[arg(long)]
    calib: PathBuf,
    /// Package to write (conventionally NAME.inhand).
    #[arg(long)]
    out: PathBuf,
    /// Object class name stored in the package (default: the weights file's stem).
    #[arg(long)]
    object: Option<String>,
    /// Mask threshold on the i8 logit (mask = logit > threshold).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    threshold: i8,
    /// Keep the range-derived formats; skip the accuracy-driven refinement.
    #[arg(long)]
    no_refine: bool,
    /// Scale calibration images that are not 88x72 instead of refusing them.
    #[arg(long, value_enum, default_value_t)]
    resize: ResizeArg,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<()> {
    let weights = quant::import::load(&a.weights).context("reading float weights")?;
    let samples = quant::image::load_folder(&a.calib, a.resize.into())
        .context("reading calibration images")?;
    let object = match a.object {
        Some(o) => o,
        None => a
            .weights
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let bar = Bar::new(a.json);
    let options = QuantizeOptions {
        threshold: a.threshold,
        refine: !a.no_refine,
    };
    let (network, report) = quant::quantize::quantize(&weights, &samples, options, &bar)?;
    bar.finish();
    let package = Package::new(&object, network, weights.fingerprint(), report);
    package
        .save(&a.out)
        .with_context(|| format!("writing package {}", a.out.display()))?;
    if a.json {
        print_json(&package.manifest)
    } else {
        outln!("{}", format_report(&package.manifest.calibration));
        outln!("wrote {} (object `{object}`)", a.out.display());
        Ok(())
    }
}

fn pct(v: f64) -> String {
    format!("{:.2} %", v * 100.0)
}

/// The per-layer table and the accuracy lines.
pub fn format_report(r: &CalibrationReport) -> String {
    let mut s = String::new();
    s += &format!(
        "{:<6} {:>4} {:>4} {:>4} {:>5} {:>6} {:>6} {:>19} {:>19} {:>9} {:>14}\n",
        "layer",
        "f_in",
        "f_w",
        "f_b",
        "f_out",
        "b_shft",
        "o_shft",
        "weights [min,max]",
        "bias [min,max]",
        "act max",
        "sat w/b/out"
    );
    for l in &r.layers {
        let f = l.format;
        s += &format!(
            "{:<6} {:>4} {:>4} {:>4} {:>5} {:>6} {:>6} {:>19} {:>19} {:>9.4} {:>14}\n",
            l.name,
            f.f_in,
            f.f_w,
            f.f_b,
            f.f_out,
            l.bias_shift,
            l.out_shift,
            format!("[{:.4}, {:.4}]", l.weight_range[0], l.weight_range[1]),
            format!("[{:.4}, {:.4}]", l.bias_range[0], l.bias_range[1]),
            l.activation_range[1].max(-l.activation_range[0]),
            format!(
                "{}/{}/{}",
                l.weights_saturated, l.biases_saturated, l.outputs_saturated
            ),
        );
    }
    s += &format!("calibration images: {}\n", r.images);
    match (r.reference, r.float) {
        (MaskReference::GroundTruth, Some(fl)) => {
            s += &format!(
                "float32 vs ground truth: accuracy {}, IoU {:.4}\n",
                pct(fl.pixel_accuracy),
                fl.iou
            );
            s += &format!(
                "int8    vs ground truth: accuracy {}, IoU {:.4}  (change {:+.2} points)\n",
                pct(r.fixed.pixel_accuracy),
                r.fixed.iou,
                (r.fixed.pixel_accuracy - fl.pixel_accuracy) * 100.0
            );
        }
        _ => s += "no ground-truth masks: the float model's masks are the reference\n",
    }
    s += &format!(
        "int8    vs float32 masks: agreement {}, IoU {:.4}\n",
        pct(r.fixed_vs_float.pixel_accuracy),
        r.fixed_vs_float.iou
    );
    s += &format!(
        "refinement: {} change(s); accuracy {} -> {}",
        r.refinement.len(),
        pct(r.initial_pixel_accuracy),
        pct(r.fixed.pixel_accuracy)
    );
    for step in &r.refinement {
        s += &format!(
            "\n  {} {}: {} -> {} ({})",
            step.layer,
            step.tensor,
            step.from,
            step.to,
            pct(step.pixel_accuracy)
        );
    }
    s
}
