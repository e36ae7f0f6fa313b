//! `inhand weights`: the shipped trained weights, made and reported by one command.
//!
//! `inhand weights build --out weights` (needs the `train` feature) does, for each object of
//! Fast Reactive Grasping section III-B (ruler, power drill, pencil): render a dataset with the generator
//! (`inhand dataset`, 9/10 split), train the float network (`inhand train`), quantize it with
//! the training split as calibration (`inhand quantize`), measure float32 and int8 on the
//! held-out split (`inhand evaluate`), draw a contact sheet, keep the first test image as
//! `OBJECT/sample.png` (with its mask), and write `OBJECT/report.json`.
//! `weights/REPORT.md` is then rewritten from every `*/report.json` present (`inhand weights
//! report` does only that step).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use inhand_render::ObjectKind;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Render, train, quantize and evaluate the objects' weights into OUT/OBJECT/ (needs the
    /// `train` feature); then rewrite OUT/REPORT.md.
    Build(BuildArgs),
    /// Rewrite OUT/REPORT.md from the OUT/*/report.json files.
    Report {
        #[arg(long, default_value = "weights")]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
pub struct BuildArgs {
    /// Objects to build (default: ruler, drill, pencil).
    #[arg(long, value_enum)]
    object: Vec<super::ObjectArg>,
    /// Output folder (one sub-folder per object).
    #[arg(long, default_value = "weights")]
    out: PathBuf,
    /// Images rendered per object (9/10 train, 1/10 test).
    #[arg(long, default_value_t = 1000)]
    count: u32,
    /// Dataset seed (the object's seed is derived from it and the object name).
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Training epochs.
    #[arg(long, default_value_t = 30)]
    epochs: u32,
    /// Adam's peak learning rate for every object (default: the object's, see
    /// [`ObjectKind`] settings in `object_settings`).
    #[arg(long)]
    learning_rate: Option<f64>,
    /// Keep the rendered datasets in this folder (default: a temporary folder, deleted).
    #[arg(long)]
    keep_data: Option<PathBuf>,
}

/// The paper's figures for an object (Fast Reactive Grasping section III-B): float accuracy and the change
/// from quantization, in percent points.
pub fn paper_figures(object: ObjectKind) -> Option<(f64, f64)> {
    match object {
        ObjectKind::Ruler => Some((83.7, 1.1)),
        ObjectKind::Drill => Some((94.3, -0.8)),
        ObjectKind::Pencil => Some((96.0, -0.2)),
        ObjectKind::None => None,
    }
}

/// Training settings that differ between objects: peak learning rate and whether conv5's bias
/// starts at the object-fraction prior. The pencil covers ~7 % of the pixels; trained like the
/// others (2e-3, bias 0) its Dice loss fell into "everything is pencil" in the second epoch
/// (test accuracy 7.40 %, measured with this command), so it starts from the prior at 1e-3.
#[cfg(feature = "train")]
pub fn object_settings(object: ObjectKind) -> (f64, bool) {
    match object {
        ObjectKind::Pencil => (1e-3, true),
        _ => (2e-3, false),
    }
}

/// Quality of one model on the held-out split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quality {
    pub pixel_accuracy: f64,
    pub iou: f64,
    pub dice: f64,
}

/// Everything measured while building one object's weights (`OBJECT/report.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectReport {
    pub object: ObjectKind,
    /// The command that made this report.
    pub command: String,
    pub dataset_seed: u64,
    pub images: u32,
    pub train_images: usize,
    pub test_images: usize,
    pub epochs: u32,
    pub learning_rate: f64,
    pub output_bias_prior: bool,
    pub training_seconds: f64,
    pub training_threads: usize,
    pub quantize_seconds: f64,
    pub float_weights_sha256: String,
    pub test_float: Quality,
    pub test_int8: Quality,
    /// int8 minus float32 pixel accuracy on the test split, percent points.
    pub quantization_change: f64,
    /// Pixel accuracy of int8 against float32 masks on the test split, percent.
    pub int8_float_agreement: f64,
}

/// `OUT/OBJECT/report.json` files found, in object order.
pub fn read_reports(out: &Path) -> Result<Vec<ObjectReport>> {
    let mut reports = Vec::new();
    for object in [ObjectKind::Ruler, ObjectKind::Drill, ObjectKind::Pencil] {
        let path = out.join(object.name()).join("report.json");
        if path.exists() {
            let bytes = quant::io::read_limited(&path, quant::io::limits::CONFIG, "report")?;
            reports.push(
                serde_json::from_slice(&bytes)
                    .with_context(|| format!("parsing {}", path.display()))?,
            );
        }
    }
    Ok(reports)
}

/// The Markdown report of all objects.
pub fn report_markdown(reports: &[ObjectReport]) -> String {
    let mut s = String::from(
        "# Shipped weights: measured quality\n\n\
         Written by `inhand weights build` (regenerate everything with the command in each\n\
         object's row below; `inhand weights report` rewrites this file from the\n\
         `*/report.json` files). Accuracy is pixel accuracy on the held-out tenth of the\n\
         object's generated dataset; float32 is the reference inference of `float.safetensors`,\n\
         int8 the golden fixed-point model of the package (bit-exact with the accelerator).\n\
         The paper's figures (Fast Reactive Grasping section III-B) are on its own hand-labelled lab images,\n\
         so they are a yardstick, not the same test.\n\n\
         | object | test images | float32 acc. | int8 acc. | change | float32 IoU | int8 IoU | int8 Dice | paper float | paper change |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let (pf, pc) = paper_figures(r.object).unwrap_or((f64::NAN, f64::NAN));
        s += &format!(
            "| {} | {} | {:.2} % | {:.2} % | {:+.2} | {:.4} | {:.4} | {:.4} | {:.1} % | {:+.1} |\n",
            r.object.name(),
            r.test_images,
            r.test_float.pixel_accuracy,
            r.test_int8.pixel_accuracy,
            r.quantization_change,
            r.test_float.iou,
            r.test_int8.iou,
            r.test_int8.dice,
            pf,
            pc
        );
    }
    s += "\n## Per object\n";
    for r in reports {
        let n = r.object.name();
        s += &format!(
            "\n### {n}\n\n\
             - data: {} generated images (seed {}), {} train / {} test\n\
             - training: {} epochs, peak learning rate {}{}, {:.1} s on {} threads\n\
             - quantization (training split as calibration): {:.1} s; int8 vs float32 masks agree on {:.2} % of test pixels\n\
             - float weights sha256 `{}`\n\
             - made by: `{}`\n\n\
             ![{n}: image | truth | float32 | int8 | int8 overlay]({n}/sheet.png)\n",
            r.images,
            r.dataset_seed,
            r.train_images,
            r.test_images,
            r.epochs,
            r.learning_rate,
            if r.output_bias_prior {
                ", conv5 bias started at the object-fraction prior"
            } else {
                ""
            },
            r.training_seconds,
            r.training_threads,
            r.quantize_seconds,
            r.int8_float_agreement,
            r.float_weights_sha256,
            r.command
        );
    }
    s
}

fn write_report(out: &Path) -> Result<PathBuf> {
    let reports = read_reports(out)?;
    let path = out.join("REPORT.md");
    let md = report_markdown(&reports);
    quant::io::write_atomic(&path, |w| w.write_all(md.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Report { out } => {
            let path = write_report(&out)?;
            outln!("wrote {}", path.display());
            Ok(())
        }
        Command::Build(a) => build(a),
    }
}

#[cfg(not(feature = "train"))]
fn build(_: BuildArgs) -> Result<()> {
    anyhow::bail!(
        "this `inhand` was built without the trainer; rebuild with the `train` feature: \
         cargo run --release --features train -- weights build --out weights"
    )
}

#[cfg(feature = "train")]
fn build(a: BuildArgs) -> Result<()> {
    use quant::image::Sample;
    use quant::package::Package;
    use quant::quantize::{MaskCounts, QuantizeOptions};
    use std::time::Instant;

    use super::Model;
    use super::evaluate::{score, write_sheet};
    use inhand_render::Options;

    let objects = if a.object.is_empty() {
        vec![ObjectKind::Ruler, ObjectKind::Drill, ObjectKind::Pencil]
    } else {
        a.object.iter().map(|&o| ObjectKind::from(o)).collect()
    };
    let tmp = tempfile::tempdir().context("creating a temporary data folder")?;
    let data_root = a.keep_data.clone().unwrap_or_else(|| tmp.path().into());
    for object in objects {
        let name = object.name();
        let dir = a.out.join(name);
        super::ensure_dir(&dir)?;
        let seed = inhand_rng::mix(a.seed, name.bytes().fold(0u64, |h, b| h * 131 + b as u64));
        let data_dir = data_root.join(name);
        eprintln!("{name}: rendering {} images (seed {seed})", a.count);
        let opts = Options {
            object,
            count: a.count,
            seed,
            split: 0.9,
            force: true,
            keep: 0,
        };
        inhand_render::generate(&opts, &data_dir, &|_| {})?;

        eprintln!("{name}: training {} epochs", a.epochs);
        let data = inhand_train::Dataset::load(&data_dir)?;
        let (default_lr, output_bias_prior) = object_settings(object);
        let learning_rate = a.learning_rate.unwrap_or(default_lr);
        let config = inhand_train::TrainConfig {
            epochs: a.epochs as usize,
            learning_rate,
            seed,
            output_bias_prior,
            ..inhand_train::TrainConfig::default()
        };
        let mut progress = crate::progress::TrainBar::new(false);
        let trained = inhand_train::train(&data, &config, &mut progress)?;
        progress.finish();
        let float_path = dir.join("float.safetensors");
        inhand_train::save(&trained, &float_path)?;

        eprintln!("{name}: quantizing on the training split");
        let started = Instant::now();
        let calib: Vec<Sample> = data.train.iter().map(|e| e.sample.clone()).collect();
        let bar = crate::progress::Bar::new(false);
        let (network, qreport) =
            quant::quantize::quantize(&trained.weights, &calib, QuantizeOptions::default(), &bar)?;
        bar.finish();
        let quantize_seconds = started.elapsed().as_secs_f64();
        let package = Package::new(name, network, trained.weights.fingerprint(), qreport);
        let package_path = dir.join(format!("{name}.inhand"));
        package.save(&package_path)?;

        let test: Vec<Sample> = data.test.iter().map(|e| e.sample.clone()).collect();
        let float = Model::Float(trained.weights.clone());
        let fixed = Model::Package(Box::new(package));
        let (float_masks, fm) = score(&float, &test)?;
        let (int8_masks, im) = score(&fixed, &test)?;
        let agreement = int8_masks
            .iter()
            .zip(&float_masks)
            .map(|(a, b)| MaskCounts::of(a, b))
            .fold(MaskCounts::default(), |x, y| x + y)
            .metrics();
        // The first test image and its mask: the object's sample for `inhand simulate`.
        for (from, to) in [
            (test[0].path.clone(), "sample.png"),
            (quant::image::mask_path(&test[0].path), "sample_mask.png"),
        ] {
            let bytes = quant::io::read_limited(&from, quant::io::limits::IMAGE, "PNG image")?;
            quant::io::write_atomic(&dir.join(to), |w| w.write_all(&bytes))?;
        }
        let n = 9.min(test.len());
        write_sheet(
            &dir.join("sheet.png"),
            &test[..n],
            &[&float_masks[..n], &int8_masks[..n]],
        )?;
        let q = |m: quant::quantize::MaskMetrics| Quality {
            pixel_accuracy: 100.0 * m.pixel_accuracy,
            iou: m.iou,
            dice: m.dice,
        };
        let report = ObjectReport {
            object,
            command: format!(
                "cargo run --release --features train -- weights build --object {name} --out {} --count {} --seed {} --epochs {}{}",
                a.out.display(),
                a.count,
                a.seed,
                a.epochs,
                a.learning_rate
                    .map(|lr| format!(" --learning-rate {lr}"))
                    .unwrap_or_default()
            ),
            dataset_seed: seed,
            images: a.count,
            train_images: data.train.len(),
            test_images: data.test.len(),
            epochs: a.epochs,
            learning_rate,
            output_bias_prior,
            training_seconds: trained.metrics.wall_seconds,
            training_threads: trained.metrics.threads,
            quantize_seconds,
            float_weights_sha256: trained.weights.fingerprint(),
            test_float: q(fm),
            test_int8: q(im),
            quantization_change: 100.0 * (im.pixel_accuracy - fm.pixel_accuracy),
            int8_float_agreement: 100.0 * agreement.pixel_accuracy,
        };
        let json = serde_json::to_vec_pretty(&report)?;
        let path = dir.join("report.json");
        quant::io::write_atomic(&path, |w| {
            w.write_all(&json)?;
            w.write_all(b"\n")
        })?;
        outln!(
            "{name}: float32 {:.2} %, int8 {:.2} % ({:+.2}), IoU {:.4} / {:.4}, trained in {:.0} s",
            report.test_float.pixel_accuracy,
            report.test_int8.pixel_accuracy,
            report.quantization_change,
            report.test_float.iou,
            report.test_int8.iou,
            report.training_seconds
        );
    }
    let path = write_report(&a.out)?;
    outln!("wrote {}", path.display());
    Ok(())
}
