//! Float32 training of the in-hand segmentation network on the CPU (Fast Reactive Grasping section III-B):
//! Dice loss (the object covers a small part of each image, so a pixel-wise loss would learn
//! "background"), horizontal and vertical flips as the only augmentation, the 9/10 split that
//! `inhand dataset --split 0.9` writes, and Adam. Built on burn 0.22.1 with its pure-Rust `flex`
//! backend (`autodiff`, `rayon`, `simd`).
//!
//! The result is `quant`'s [`FloatWeights`] (PyTorch names `conv1.weight` ...), so the file
//! [`save`] writes is what `inhand quantize` reads. Test-split quality is measured with `quant`'s
//! float32 reference, i.e. the inference the shipped weights really get.

pub mod data;
pub mod error;
pub mod metrics;
pub mod model;

use std::path::Path;
use std::time::Instant;

use burn::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use rand_core::{Rng as _, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use quant::FloatWeights;
use quant::float::ConvParams;
use quant::image::Sample;
use quant::io::write_atomic;
use quant::network::{IMAGE_HEIGHT, IMAGE_WIDTH, Network};

pub use data::{Batch, Dataset, Example, Flip};
pub use error::{Result, TrainError};
pub use metrics::{Quality, evaluate};
pub use model::InhandNet;

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub epochs: usize,
    pub batch_size: usize,
    /// Adam's peak learning rate (after a short warm-up; it decays along a cosine to
    /// `final_lr_fraction` of itself). Gradients are clipped to norm 1 per parameter tensor.
    pub learning_rate: f64,
    pub final_lr_fraction: f64,
    /// Seeds the initial weights, the shuffling and the flips.
    pub seed: u64,
    /// Stop after this many optimisation steps in all (smoke tests); `None` runs every epoch.
    pub max_steps: Option<usize>,
    /// Start conv5's bias at the logit of the training set's object fraction instead of 0, so
    /// the first predictions are "mostly background" as the data is. For thin objects (pencils,
    /// about 7 % of the pixels) a start at p = 0.5 everywhere lets Dice fall into the
    /// "everything is object" basin (Dice 2f/(1+f)) and stay there.
    pub output_bias_prior: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 30,
            batch_size: 8,
            learning_rate: 2e-3,
            final_lr_fraction: 0.05,
            seed: 2026,
            max_steps: None,
            output_bias_prior: false,
        }
    }
}

impl TrainConfig {
    fn check(&self) -> Result<()> {
        let bad = |field, value: String, reason| {
            Err(TrainError::Setting {
                field,
                value,
                reason,
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "0".into(), "train for at least one epoch");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "0".into(), "a batch holds at least one image");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "must be a positive number",
            );
        }
        if !(0.0..=1.0).contains(&self.final_lr_fraction) {
            return bad(
                "final_lr_fraction",
                self.final_lr_fraction.to_string(),
                "must lie in [0, 1]",
            );
        }
        if self.max_steps == Some(0) {
            return bad("max_steps", "0".into(), "run at least one step");
        }
        Ok(())
    }

    /// Steps of linear warm-up: 1/20 of the run, at most 200.
    pub fn warmup_steps(total: usize) -> usize {
        (total / 20).min(200)
    }

    /// Learning rate at `step` of `total`: linear warm-up from a tenth of the peak, then a
    /// cosine decay to `final_lr_fraction` of it.
    pub fn learning_rate_at(&self, step: usize, total: usize) -> f64 {
        let warmup = Self::warmup_steps(total);
        if step < warmup {
            return self.learning_rate * (0.1 + 0.9 * step as f64 / warmup as f64);
        }
        let t = (step - warmup) as f64 / (total - warmup).max(1) as f64;
        let floor = self.learning_rate * self.final_lr_fraction;
        floor + (self.learning_rate - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }
}

/// What one epoch achieved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochSummary {
    pub epoch: usize,
    pub steps: usize,
    pub mean_loss: f64,
    pub test: Quality,
    pub seconds: f64,
}

/// Receives the trainer's progress (the CLI draws a bar with it).
pub trait Progress {
    fn start(&mut self, total_steps: usize);
    fn step(&mut self, epoch: usize, loss: f32);
    fn epoch(&mut self, summary: &EpochSummary);
}

/// A progress sink that ignores everything.
pub struct Silent;

impl Progress for Silent {
    fn start(&mut self, _: usize) {}
    fn step(&mut self, _: usize, _: f32) {}
    fn epoch(&mut self, _: &EpochSummary) {}
}

/// The metrics file written beside the weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub format: String,
    pub data: String,
    pub config: TrainConfig,
    pub train_images: usize,
    pub test_images: usize,
    pub epochs_run: usize,
    pub steps: usize,
    pub wall_seconds: f64,
    pub threads: usize,
    pub backend: String,
    /// Mean Dice loss of each epoch's steps.
    pub loss_per_epoch: Vec<f64>,
    /// Float32 quality on the test split after training (the headline figures).
    pub test: Quality,
    /// Float32 quality on the training split after training.
    pub train: Quality,
    /// `FloatWeights::fingerprint` of the weights written.
    pub weights_sha256: String,
}

/// Trained weights with their metrics.
#[derive(Clone, Debug)]
pub struct Trained {
    pub weights: FloatWeights,
    pub metrics: Metrics,
}

/// He-uniform initial weights (bound `sqrt(6 / fan_in)`), zero biases, from `seed`.
pub fn initial_weights(seed: u64) -> FloatWeights {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let convs = Network::inhand()
        .convs()
        .iter()
        .map(|s| {
            let bound = (6.0 / (s.cin * 9) as f64).sqrt() as f32;
            ConvParams {
                weight: (0..s.cout * s.cin * 9)
                    .map(|_| {
                        let u = (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
                        (2.0 * u - 1.0) * bound
                    })
                    .collect(),
                bias: vec![0.0; s.cout],
            }
        })
        .collect();
    FloatWeights::new(convs).expect("finite initial weights of the network's shapes")
}

/// Fraction of object pixels over all masks of `examples`.
pub fn object_fraction(examples: &[Example]) -> f64 {
    let (on, all) = examples.iter().fold((0.0f64, 0usize), |(on, all), e| {
        (
            on + e.mask.iter().map(|&m| m as f64).sum::<f64>(),
            all + e.mask.len(),
        )
    });
    on / all.max(1) as f64
}

/// `weights` with conv5's bias set to `ln(f / (1 - f))` (f clamped to [0.001, 0.999]).
pub fn with_output_prior(weights: FloatWeights, fraction: f64) -> FloatWeights {
    let f = fraction.clamp(0.001, 0.999);
    let mut convs = weights.convs().to_vec();
    let last = convs.last_mut().expect("five convolutions");
    last.bias
        .iter_mut()
        .for_each(|b| *b = (f / (1.0 - f)).ln() as f32);
    FloatWeights::new(convs).expect("finite weights")
}

/// Soft Dice loss over a whole batch: `1 - (2 sum(p t) + 1) / (sum(p) + sum(t) + 1)`, with
/// `p = sigmoid(logit)` (Fast Reactive Grasping section III-B).
pub fn dice_loss(logits: Tensor<4>, masks: Tensor<4>) -> Tensor<1> {
    let p = sigmoid(logits);
    let inter = (p.clone() * masks.clone()).sum();
    let denom = p.sum() + masks.sum();
    (inter.mul_scalar(2.0).add_scalar(1.0) / denom.add_scalar(1.0))
        .neg()
        .add_scalar(1.0)
}

fn tensors(batch: &Batch, device: &Device) -> (Tensor<4>, Tensor<4>) {
    let (h, w) = (IMAGE_HEIGHT, IMAGE_WIDTH);
    let x = Tensor::<4>::from_data(
        TensorData::new(batch.images.clone(), [batch.len, 3, h, w]),
        device,
    );
    let y = Tensor::<4>::from_data(
        TensorData::new(batch.masks.clone(), [batch.len, 1, h, w]),
        device,
    );
    (x, y)
}

fn samples(examples: &[Example]) -> Vec<&Sample> {
    examples.iter().map(|e| &e.sample).collect()
}

/// The training state: the network on burn's autodiff CPU device and Adam's moments.
pub struct Trainer {
    device: Device,
    model: InhandNet,
    optimizer: ModuleOptimizer,
}

impl Trainer {
    /// Start from `weights`; `seed` seeds the device's random generator.
    pub fn new(weights: &FloatWeights, seed: u64) -> Self {
        let device = Device::flex().autodiff();
        device.seed(seed);
        Self {
            model: InhandNet::from_weights(weights, &device),
            optimizer: AdamConfig::new()
                .with_grad_clipping(Some(GradientClippingConfig::Norm(1.0)))
                .init(),
            device,
        }
    }

    /// One optimisation step on `batch`; returns its Dice loss. A non-finite loss is returned
    /// without touching the weights.
    pub fn step(&mut self, batch: &Batch, learning_rate: f64) -> f32 {
        let (x, y) = tensors(batch, &self.device);
        let loss = dice_loss(self.model.forward(x), y);
        let value = loss.clone().into_scalar::<f32>();
        if value.is_finite() {
            let grads = GradientsParams::from_grads(loss.backward(), &self.model);
            self.model = self
                .optimizer
                .step(learning_rate, self.model.clone(), grads);
        }
        value
    }

    /// The current weights (refused when a parameter is not finite).
    pub fn weights(&self) -> quant::Result<FloatWeights> {
        self.model.to_weights()
    }
}

/// Train from [`initial_weights`] of `config.seed` on `data`.
pub fn train(data: &Dataset, config: &TrainConfig, progress: &mut dyn Progress) -> Result<Trained> {
    config.check()?;
    let started = Instant::now();
    let mut start = initial_weights(config.seed);
    if config.output_bias_prior {
        start = with_output_prior(start, object_fraction(&data.train));
    }
    let mut trainer = Trainer::new(&start, config.seed);
    let mut rng = Pcg64Mcg::seed_from_u64(config.seed ^ 0x5348_5546_464C_4531);

    let n = data.train.len();
    let per_epoch = n.div_ceil(config.batch_size);
    let total = config
        .max_steps
        .unwrap_or(usize::MAX)
        .min(per_epoch * config.epochs);
    progress.start(total);

    let mut step = 0;
    let mut loss_per_epoch = Vec::new();
    let mut order: Vec<usize> = (0..n).collect();
    'epochs: for epoch in 1..=config.epochs {
        let epoch_started = Instant::now();
        for i in (1..n).rev() {
            let j = (((rng.next_u64() >> 32) * (i as u64 + 1)) >> 32) as usize;
            order.swap(i, j);
        }
        let mut sum = 0.0f64;
        let mut steps = 0;
        for chunk in order.chunks(config.batch_size) {
            if step == total {
                break;
            }
            let picks: Vec<(usize, Flip)> = chunk
                .iter()
                .map(|&i| {
                    let bits = rng.next_u64();
                    let flip = Flip {
                        horizontal: bits & 1 == 1,
                        vertical: bits & 2 == 2,
                    };
                    (i, flip)
                })
                .collect();
            let batch = data::batch(&data.train, &picks);
            let value = trainer.step(&batch, config.learning_rate_at(step, total));
            if !value.is_finite() {
                return Err(TrainError::Diverged {
                    epoch,
                    step: step + 1,
                    loss: value,
                });
            }
            step += 1;
            steps += 1;
            sum += value as f64;
            progress.step(epoch, value);
        }
        let mean_loss = sum / steps.max(1) as f64;
        loss_per_epoch.push(mean_loss);
        let weights = trainer.weights()?;
        let summary = EpochSummary {
            epoch,
            steps,
            mean_loss,
            test: evaluate(&weights, &samples(&data.test))?,
            seconds: epoch_started.elapsed().as_secs_f64(),
        };
        progress.epoch(&summary);
        if step == total {
            break 'epochs;
        }
    }

    let weights = trainer.weights()?;
    let metrics = Metrics {
        format: "inhand-train-metrics/1".into(),
        data: data.dir.display().to_string(),
        config: config.clone(),
        train_images: data.train.len(),
        test_images: data.test.len(),
        epochs_run: loss_per_epoch.len(),
        steps: step,
        wall_seconds: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        backend: "burn 0.22.1 flex (autodiff, rayon, simd), float32".into(),
        loss_per_epoch,
        test: evaluate(&weights, &samples(&data.test))?,
        train: evaluate(&weights, &samples(&data.train))?,
        weights_sha256: weights.fingerprint(),
    };
    Ok(Trained { weights, metrics })
}

/// Write the weights (safetensors) and, beside them, `<stem>.metrics.json`; each file appears
/// whole or not at all, the weights last so that a weights file always has its metrics.
pub fn save(trained: &Trained, weights_path: &Path) -> Result<std::path::PathBuf> {
    let metrics_path = metrics_path(weights_path);
    let json = serde_json::to_vec_pretty(&trained.metrics).expect("metrics serialize");
    write_atomic(&metrics_path, |w| {
        w.write_all(&json)?;
        w.write_all(b"\n")
    })?;
    quant::import::safetensors::save(weights_path, &trained.weights)?;
    Ok(metrics_path)
}

/// `DIR/NAME.safetensors` -> `DIR/NAME.metrics.json`.
pub fn metrics_path(weights_path: &Path) -> std::path::PathBuf {
    let stem = weights_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "weights".into());
    weights_path.with_file_name(format!("{stem}.metrics.json"))
}
