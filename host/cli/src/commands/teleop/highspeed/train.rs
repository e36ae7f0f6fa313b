//! `inhand teleop highspeed train`: the fingertip CNN trained with burn on the rendered
//! dataset (`inhand-teleop-highspeed-train`, behind the CLI's `train` feature like `inhand
//! train`; `docs/teleop/highspeed.md` section 3.2).

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// The dataset written by `synth --dataset` (default: generate it in memory).
    #[arg(long, value_name = "FILE.safetensors")]
    pub data: Option<PathBuf>,
    /// Source images when generating the dataset.
    #[arg(long, default_value_t = 1000)]
    pub sources: usize,
    /// Epochs.
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Training images drawn per epoch (the epoch is subsampled to fit 2 cores).
    #[arg(long, default_value_t = 1024)]
    pub per_epoch: usize,
    /// Where to write the weights (a JSON report goes beside them).
    #[arg(long, default_value = "weights/highspeed_cnn.safetensors")]
    pub out: PathBuf,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[cfg(not(feature = "train"))]
pub fn run(_: Args) -> Result<()> {
    anyhow::bail!(
        "this inhand was built without the `train` feature (burn); rebuild with `cargo build --release -p inhand --features train`"
    )
}

#[cfg(feature = "train")]
pub fn run(a: Args) -> Result<()> {
    use anyhow::Context;
    use inhand_teleop_highspeed::cnn_dataset::{Dataset, DatasetConfig};
    use inhand_teleop_highspeed_train::{TrainConfig, train};

    let data = match &a.data {
        Some(p) => Dataset::load(p)?,
        None => Dataset::generate(&DatasetConfig {
            sources: a.sources,
            seed: a.seed,
            ..DatasetConfig::default()
        })?,
    };
    let cfg = TrainConfig {
        epochs: a.epochs,
        per_epoch: a.per_epoch,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let mut progress = |e: &inhand_teleop_highspeed_train::Epoch| {
        eprintln!(
            "epoch {:3}: train loss {:.5}, val MAE {:.2} px (paper split) {:.2} px (by source) ({:.0} s)",
            e.epoch, e.train_loss, e.val_mae_paper_px, e.val_mae_source_px, e.seconds
        );
    };
    let trained = train(&data, &cfg, &mut progress)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(
        &a.out,
        trained.net.to_safetensors(trained.report.metadata()),
    )
    .with_context(|| format!("writing {}", a.out.display()))?;
    let report = a.out.with_extension("json");
    std::fs::write(&report, serde_json::to_vec_pretty(&trained.report)?)
        .with_context(|| format!("writing {}", report.display()))?;
    outln!(
        "{} epochs in {:.0} s: val MAE {:.2} px (paper split), {:.2} px (by source); weights {}, report {}",
        trained.report.epochs.len(),
        trained.report.seconds,
        trained.report.final_mae_paper_px,
        trained.report.final_mae_source_px,
        a.out.display(),
        report.display()
    );
    Ok(())
}
