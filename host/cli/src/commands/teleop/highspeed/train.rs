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
    /// Training images per batch.
    #[arg(long, default_value_t = 32)]
    pub batch: usize,
    /// Learning rate of the first epoch (RMSprop; Keras's default 1e-3).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Learning rate of the last epoch, reached by a cosine (default: --lr, constant).
    #[arg(long)]
    pub lr_final: Option<f64>,
    /// Validation images per split evaluated after every epoch.
    #[arg(long, default_value_t = 300)]
    pub val_images: usize,
    /// Where to write the weights (a JSON report and the training curve as SVG go beside
    /// them).
    #[arg(long, default_value = "weights/highspeed_cnn.safetensors")]
    pub out: PathBuf,
    /// Seed of the training (initial weights, the split, the draws) and of a generated
    /// dataset.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Seconds of CPU the process has used (all threads), from `/proc/self/stat` (Linux, in
/// clock ticks of `USER_HZ` = 100); `None` elsewhere.
#[cfg(feature = "train")]
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which may hold spaces) are space separated; utime
    // and stime are fields 14 and 15 of the whole line, 12 and 13 after the name.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

/// The training curve: the training loss and both validation MAEs over the epochs.
#[cfg(feature = "train")]
fn plot_curve(
    epochs: &[inhand_teleop_highspeed_train::Epoch],
    path: &std::path::Path,
) -> Result<()> {
    use inhand_plot::series::{Panel, Series, TimeSeries};
    let line = |name: &str, f: &dyn Fn(&inhand_teleop_highspeed_train::Epoch) -> f64| Series {
        name: name.to_string(),
        points: epochs.iter().map(|e| (e.epoch as f64, f(e))).collect(),
    };
    let panels = vec![
        Panel {
            title: "validation MAE, 400x300 px".into(),
            y_desc: "px".into(),
            series: vec![
                line("paper split (after augmentation)", &|e| e.val_mae_paper_px),
                line("split by source image", &|e| e.val_mae_source_px),
            ],
        },
        Panel {
            title: "training loss (MSE, canvas units)".into(),
            y_desc: "MSE".into(),
            series: vec![line("train loss", &|e| e.train_loss)],
        },
    ];
    let fig = TimeSeries::new("High-speed fingertip CNN: training curve", "epoch", panels)?;
    inhand_plot::save(&fig, path)?;
    Ok(())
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
    use inhand_teleop_highspeed_train::{Report, TrainConfig, train};

    /// The JSON report: the trainer's report and how the run was made.
    #[derive(serde::Serialize)]
    struct Shipped<'a> {
        /// The command line of the run.
        command: String,
        /// The dataset file, or `generated` (then seeded by `config.seed`).
        dataset: String,
        /// CPU seconds of the whole process (all threads), loading the data included.
        cpu_seconds: Option<f64>,
        #[serde(flatten)]
        report: &'a Report,
    }

    let command = std::env::args().collect::<Vec<_>>().join(" ");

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
        batch: a.batch,
        learning_rate: a.lr,
        final_learning_rate: a.lr_final.unwrap_or(a.lr),
        val_images: a.val_images,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let mut progress = |e: &inhand_teleop_highspeed_train::Epoch| {
        eprintln!(
            "epoch {:3}/{}: lr {:.2e}, train loss {:.5}, val MAE {:.2} px (paper split) {:.2} px (by source) ({:.0} s)",
            e.epoch,
            a.epochs,
            e.learning_rate,
            e.train_loss,
            e.val_mae_paper_px,
            e.val_mae_source_px,
            e.seconds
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
    let curve = a.out.with_extension("svg");
    plot_curve(&trained.report.epochs, &curve)
        .with_context(|| format!("drawing {}", curve.display()))?;
    let shipped = Shipped {
        command,
        dataset: a
            .data
            .as_ref()
            .map_or("generated".to_string(), |p| p.display().to_string()),
        cpu_seconds: cpu_seconds(),
        report: &trained.report,
    };
    let report = a.out.with_extension("json");
    let mut text = serde_json::to_string_pretty(&shipped)?;
    text.push('\n');
    std::fs::write(&report, text).with_context(|| format!("writing {}", report.display()))?;
    outln!(
        "{} epochs in {:.0} s ({} CPU s): val MAE {:.2} px (paper split), {:.2} px (by source); weights {}, report {}, curve {}",
        trained.report.epochs.len(),
        trained.report.seconds,
        shipped
            .cpu_seconds
            .map_or("unknown".to_string(), |c| format!("{c:.0}")),
        trained.report.final_mae_paper_px,
        trained.report.final_mae_source_px,
        a.out.display(),
        report.display(),
        curve.display()
    );
    Ok(())
}
