//! `inhand train`: float32 training of the network on a dataset folder (see `inhand-train`).
//!
//! The trainer (burn) is a heavy dependency, so it is behind the `train` feature of this crate:
//! `cargo run --release --features train -- train --data DIR --out FILE.safetensors`. Without
//! the feature the subcommand explains how to get it. The weights and `<stem>.metrics.json`
//! are written only when training has finished, each atomically: an interrupted run leaves no
//! half-written file, and an existing file is kept unless `--force` is given.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder with train/ and test/ (as `inhand dataset --split` writes it).
    #[arg(long)]
    data: PathBuf,
    /// Output float weights (safetensors); `<stem>.metrics.json` is written beside it.
    #[arg(long)]
    out: PathBuf,
    /// Passes over the training split.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..))]
    epochs: u32,
    /// Seed of the initial weights, the shuffling and the flips.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Images per optimisation step.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..))]
    batch_size: u32,
    /// Adam's peak learning rate (warm-up, then cosine decay to 5 % of it).
    #[arg(long, default_value_t = 2e-3)]
    learning_rate: f64,
    /// Stop after this many steps in all (quick checks).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    max_steps: Option<u32>,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
    /// Print the metrics as JSON.
    #[arg(long)]
    json: bool,
}

#[cfg(not(feature = "train"))]
pub fn run(_: Args) -> Result<()> {
    anyhow::bail!(
        "this `inhand` was built without the trainer; rebuild with the `train` feature: \
         cargo run --release --features train -- train --data DIR --out FILE.safetensors"
    )
}

#[cfg(feature = "train")]
pub fn run(a: Args) -> Result<()> {
    use anyhow::{Context, bail};
    use inhand_train::{Dataset, TrainConfig};

    let metrics_path = inhand_train::metrics_path(&a.out);
    for p in [&a.out, &metrics_path] {
        if p.exists() && !a.force {
            bail!("{} exists; pass --force to replace it", p.display());
        }
    }
    if a.out.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        bail!(
            "{}: the output must be a .safetensors file",
            a.out.display()
        );
    }
    let data =
        Dataset::load(&a.data).with_context(|| format!("loading dataset {}", a.data.display()))?;
    let config = TrainConfig {
        epochs: a.epochs as usize,
        batch_size: a.batch_size as usize,
        learning_rate: a.learning_rate,
        seed: a.seed,
        max_steps: a.max_steps.map(|s| s as usize),
        ..TrainConfig::default()
    };
    let mut progress = crate::progress::TrainBar::new(a.json);
    let trained = inhand_train::train(&data, &config, &mut progress)
        .with_context(|| format!("training on {}", a.data.display()))?;
    progress.finish();
    inhand_train::save(&trained, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let m = &trained.metrics;
    if a.json {
        return super::print_json(m);
    }
    outln!(
        "trained {} epoch(s), {} steps on {} images in {:.1} s ({} threads, {})",
        m.epochs_run,
        m.steps,
        m.train_images,
        m.wall_seconds,
        m.threads,
        m.backend
    );
    for (name, q) in [("train", &m.train), ("test", &m.test)] {
        outln!(
            "{name:5} ({:4} images): pixel accuracy {:.2} %, IoU {:.4}, Dice {:.4}",
            q.images,
            q.pixel_accuracy,
            q.iou,
            q.dice
        );
    }
    outln!("weights: {} (sha256 {})", a.out.display(), m.weights_sha256);
    outln!("metrics: {}", metrics_path.display());
    Ok(())
}
