//! Training of the high-speed hand paper's fingertip CNN ("Teleoperation of High-Speed Robot
//! Hand with High-Speed Finger Position Recognition and High-Accuracy Grasp Type Estimation",
//! Sec. 3.1.1 and 4.1.2; `docs/teleop/highspeed.md` section 3.2) with burn 0.22.1 on the CPU:
//! the network of `inhand_teleop_highspeed::cnn` (six same-padded 3x3 convolutions of 32
//! filters, each followed by ReLU and 2x2 max pooling, dropout 0.1, dense 12), RMSprop with
//! Keras's defaults (lr 1e-3, rho 0.9, eps 1e-7, no momentum), MSE, batch 32.
//!
//! The paper's budget (9000 images x 200 epochs) does not fit 2 shared cores, so every epoch
//! draws `per_epoch` training images. Training uses the images of 70 % of the source images;
//! two validation MAEs in 400x300 pixels are reported: on the other 30 % of the sources (the
//! split by source image, no leak) and on fresh augmentations of the training sources (what
//! the paper's split after augmentation measures: near-duplicates of training images).

use std::collections::BTreeMap;
use std::time::Instant;

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::loss::{MseLoss, Reduction};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::optim::{GradientsParams, RmsPropConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use inhand_rng::{Rng, mix};
use inhand_teleop_highspeed::cnn::{
    self as hs, CANVAS, Cnn, FILTERS, Head, INPUT, OUTPUTS, STAGES,
};
use inhand_teleop_highspeed::cnn_dataset::{Dataset, IMAGE, augment};
use serde::{Deserialize, Serialize};

/// Errors of training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("train config: {field} = {value}: {reason}")]
    Config {
        field: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("the loss diverged at epoch {epoch}: {loss}")]
    Diverged { epoch: usize, loss: f32 },
    #[error(transparent)]
    Cnn(#[from] hs::CnnError),
}

/// The network as a burn module (the paper's head).
#[derive(Module, Debug)]
pub struct CnnModel {
    pub convs: Vec<Conv2d>,
    pub pool: MaxPool2d,
    pub dropout: Dropout,
    pub out: Linear,
}

/// The paper's dropout rate.
pub const DROPOUT: f64 = 0.1;

fn tensor<const D: usize>(t: &hs::Tensor, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::<D>::from_data(TensorData::new(t.data.clone(), shape), device)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("float32 tensor")
}

impl CnnModel {
    /// The burn module holding `net`'s weights (PyTorch's `[out, in]` dense weight becomes
    /// burn's `[in, out]`). Only the paper's head.
    pub fn from_cnn(net: &Cnn, device: &Device) -> CnnModel {
        let t = net.tensors();
        let convs = (0..STAGES)
            .map(|s| {
                let cin = if s == 0 { 1 } else { FILTERS };
                let mut c = Conv2dConfig::new([cin, FILTERS], [3, 3])
                    .with_padding(PaddingConfig2d::Same)
                    .init(device);
                let w = &t[&format!("conv{}.weight", s + 1)];
                c.weight = Param::from_tensor(tensor(w, [FILTERS, cin, 3, 3], device));
                let b = &t[&format!("conv{}.bias", s + 1)];
                c.bias = Some(Param::from_tensor(tensor(b, [FILTERS], device)));
                c
            })
            .collect();
        let mut out = LinearConfig::new(hs::FLAT, OUTPUTS).init(device);
        out.weight =
            Param::from_tensor(tensor(&t["out.weight"], [OUTPUTS, hs::FLAT], device).transpose());
        out.bias = Some(Param::from_tensor(tensor(
            &t["out.bias"],
            [OUTPUTS],
            device,
        )));
        CnnModel {
            convs,
            pool: MaxPool2dConfig::new([2, 2]).init(),
            dropout: DropoutConfig::new(DROPOUT).init(),
            out,
        }
    }

    /// `[B, 1, 128, 128]` to `[B, 12]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let mut x = x;
        for c in &self.convs {
            x = self.pool.forward(relu(c.forward(x)));
        }
        let [b, ch, h, w] = x.dims();
        let flat = x.reshape([b, ch * h * w]);
        self.out.forward(self.dropout.forward(flat))
    }

    /// The weights as the plain-Rust network.
    pub fn to_cnn(&self) -> Result<Cnn, TrainError> {
        let mut m = BTreeMap::new();
        let mut put = |name: String, shape: Vec<usize>, data: Vec<f32>| {
            m.insert(name, hs::Tensor { shape, data });
        };
        for (s, c) in self.convs.iter().enumerate() {
            let cin = if s == 0 { 1 } else { FILTERS };
            put(
                format!("conv{}.weight", s + 1),
                vec![FILTERS, cin, 3, 3],
                values(c.weight.val()),
            );
            let b = c.bias.as_ref().expect("convolutions have biases").val();
            put(format!("conv{}.bias", s + 1), vec![FILTERS], values(b));
        }
        put(
            "out.weight".into(),
            vec![OUTPUTS, hs::FLAT],
            values(self.out.weight.val().transpose()),
        );
        let b = self
            .out
            .bias
            .as_ref()
            .expect("the dense layer has a bias")
            .val();
        put("out.bias".into(), vec![OUTPUTS], values(b));
        Ok(Cnn::from_tensors(
            Head::Paper,
            m,
            std::path::Path::new("<trained>"),
        )?)
    }
}

/// Training settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub epochs: usize,
    /// Training images drawn per epoch.
    pub per_epoch: usize,
    pub batch: usize,
    pub learning_rate: f64,
    /// The learning rate of the last epoch: a cosine from `learning_rate` down to this over
    /// the epochs (equal to `learning_rate`: constant, Keras's default).
    pub final_learning_rate: f64,
    /// Fraction of the source images trained on.
    pub train_fraction: f64,
    /// Validation images per split evaluated after each epoch.
    pub val_images: usize,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 30,
            per_epoch: 1024,
            batch: 32,
            learning_rate: 1e-3,
            final_learning_rate: 1e-3,
            train_fraction: 0.7,
            val_images: 300,
            seed: 1,
        }
    }
}

impl TrainConfig {
    fn check(&self, data: &Dataset) -> Result<(), TrainError> {
        let bad = |field, value: String, reason| {
            Err(TrainError::Config {
                field,
                value,
                reason,
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "0".into(), "train for at least one epoch");
        }
        if self.batch == 0 || self.per_epoch < self.batch {
            return bad(
                "per_epoch",
                self.per_epoch.to_string(),
                "must be at least one batch",
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "must be finite and > 0",
            );
        }
        if !(self.final_learning_rate.is_finite()
            && self.final_learning_rate > 0.0
            && self.final_learning_rate <= self.learning_rate)
        {
            return bad(
                "final_learning_rate",
                self.final_learning_rate.to_string(),
                "must be finite, > 0 and at most learning_rate",
            );
        }
        if !(0.05..=0.95).contains(&self.train_fraction) {
            return bad(
                "train_fraction",
                self.train_fraction.to_string(),
                "must be in 0.05..=0.95",
            );
        }
        if data.len() < 4 {
            return bad("dataset", data.len().to_string(), "needs at least 4 images");
        }
        Ok(())
    }

    /// The learning rate of `epoch` (1-based): cosine from `learning_rate` at the first epoch
    /// to `final_learning_rate` at the last.
    pub fn learning_rate_at(&self, epoch: usize) -> f64 {
        let span = self.epochs.saturating_sub(1).max(1) as f64;
        let done = (epoch.saturating_sub(1) as f64 / span).min(1.0);
        let cos = 0.5 * (1.0 + (std::f64::consts::PI * done).cos());
        self.final_learning_rate + (self.learning_rate - self.final_learning_rate) * cos
    }
}

/// One epoch's log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Epoch {
    pub epoch: usize,
    pub learning_rate: f64,
    /// Mean MSE of the epoch's batches (canvas-normalised targets).
    pub train_loss: f64,
    /// Validation MAE in 400x300 pixels: fresh augmentations of training sources (the paper's
    /// split after augmentation) and held-out sources.
    pub val_mae_paper_px: f64,
    pub val_mae_source_px: f64,
    pub seconds: f64,
}

/// What a training run reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub config: TrainConfig,
    pub backend: String,
    pub parameters: usize,
    pub dataset_images: usize,
    pub train_images: usize,
    pub epochs: Vec<Epoch>,
    pub seconds: f64,
    /// Measured with the plain-Rust inference on the exported weights.
    pub final_mae_paper_px: f64,
    pub final_mae_source_px: f64,
}

impl Report {
    /// The safetensors header of the exported weights.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        [
            ("epochs".to_string(), self.epochs.len().to_string()),
            (
                "val_mae_paper_px".to_string(),
                format!("{:.3}", self.final_mae_paper_px),
            ),
            (
                "val_mae_source_px".to_string(),
                format!("{:.3}", self.final_mae_source_px),
            ),
            ("seconds".to_string(), format!("{:.0}", self.seconds)),
        ]
        .into()
    }
}

/// The trained network and its report.
pub struct Trained {
    pub net: Cnn,
    pub report: Report,
}

/// A validation set: inputs and labels.
struct ValSet {
    inputs: Vec<f32>,
    labels: Vec<f32>,
}

impl ValSet {
    fn len(&self) -> usize {
        self.labels.len() / OUTPUTS
    }
}

fn batch(data: &Dataset, idx: &[usize], device: &Device) -> (Tensor<4>, Tensor<2>) {
    let mut x = Vec::with_capacity(idx.len() * IMAGE);
    let mut y = Vec::with_capacity(idx.len() * OUTPUTS);
    for &i in idx {
        x.extend(data.input(i));
        y.extend(data.label(i));
    }
    (
        Tensor::<4>::from_data(TensorData::new(x, [idx.len(), 1, INPUT, INPUT]), device),
        Tensor::<2>::from_data(TensorData::new(y, [idx.len(), OUTPUTS]), device),
    )
}

/// Mean absolute error of `net` on `val`, 400x300 pixels (canvas units times 400).
fn mae_plain(net: &Cnn, val: &ValSet) -> f64 {
    let mut scratch = hs::Scratch::default();
    let mut sum = 0.0f64;
    for i in 0..val.len() {
        let out = net
            .forward(&val.inputs[i * IMAGE..(i + 1) * IMAGE], &mut scratch)
            .expect("128x128 inputs");
        for k in 0..OUTPUTS {
            sum += f64::from((out[k] - val.labels[i * OUTPUTS + k]).abs() * CANVAS);
        }
    }
    sum / (val.len() * OUTPUTS).max(1) as f64
}

fn mae_burn(model: &CnnModel, val: &ValSet, device: &Device) -> f64 {
    let inner = device.clone().inner();
    let valid = model.valid();
    let mut sum = 0.0f64;
    let n = val.len();
    for start in (0..n).step_by(64) {
        let end = (start + 64).min(n);
        let x = Tensor::<4>::from_data(
            TensorData::new(
                val.inputs[start * IMAGE..end * IMAGE].to_vec(),
                [end - start, 1, INPUT, INPUT],
            ),
            &inner,
        );
        let out = values(valid.forward(x));
        for (o, l) in out.iter().zip(&val.labels[start * OUTPUTS..end * OUTPUTS]) {
            sum += f64::from((o - l).abs() * CANVAS);
        }
    }
    sum / (n * OUTPUTS).max(1) as f64
}

/// Train on `data`; `progress` sees every epoch.
pub fn train(
    data: &Dataset,
    config: &TrainConfig,
    progress: &mut dyn FnMut(&Epoch),
) -> Result<Trained, TrainError> {
    config.check(data)?;
    let started = Instant::now();
    let device = Device::flex().autodiff();
    device.seed(config.seed);
    let (train_idx, val_idx) = data.split_by_source(config.train_fraction, config.seed);
    // The paper's validation: fresh augmentations of the training sources' originals.
    let mut rng = Rng::new(mix(config.seed, 0xa06));
    let originals: Vec<usize> = train_idx
        .iter()
        .copied()
        .filter(|&i| i == 0 || data.source[i - 1] != data.source[i])
        .collect();
    let mut paper = ValSet {
        inputs: vec![],
        labels: vec![],
    };
    for _ in 0..config.val_images.min(originals.len().max(1) * 8) {
        let i = originals[rng.below(originals.len())];
        let (img, l) = augment(
            &data.input(i),
            &data.label(i),
            rng.range(0.7, 1.0),
            rng.range(-60.0, 60.0).to_radians(),
        );
        paper.inputs.extend(img);
        paper.labels.extend(l);
    }
    let mut source = ValSet {
        inputs: vec![],
        labels: vec![],
    };
    for &i in val_idx.iter().take(config.val_images) {
        source.inputs.extend(data.input(i));
        source.labels.extend(data.label(i));
    }
    let mut model = CnnModel::from_cnn(&Cnn::he_uniform(Head::Paper, config.seed), &device);
    let mut optimizer = RmsPropConfig::new()
        .with_alpha(0.9)
        .with_momentum(0.0)
        .with_epsilon(1e-7)
        .init();
    let loss_fn = MseLoss::new();
    let mut epochs = Vec::new();
    for epoch in 1..=config.epochs {
        let t0 = Instant::now();
        let lr = config.learning_rate_at(epoch);
        let draw: Vec<usize> = (0..config.per_epoch)
            .map(|_| train_idx[rng.below(train_idx.len())])
            .collect();
        let (mut sum, mut steps) = (0.0f64, 0usize);
        for chunk in draw.chunks(config.batch) {
            let (x, y) = batch(data, chunk, &device);
            let loss = loss_fn.forward(model.forward(x), y, Reduction::Mean);
            let value = loss.clone().into_scalar::<f32>();
            if !value.is_finite() {
                return Err(TrainError::Diverged { epoch, loss: value });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optimizer.step(lr, model, grads);
            sum += f64::from(value);
            steps += 1;
        }
        let e = Epoch {
            epoch,
            learning_rate: lr,
            train_loss: sum / steps.max(1) as f64,
            val_mae_paper_px: mae_burn(&model, &paper, &device),
            val_mae_source_px: mae_burn(&model, &source, &device),
            seconds: t0.elapsed().as_secs_f64(),
        };
        progress(&e);
        epochs.push(e);
    }
    let net = model.to_cnn()?;
    let report = Report {
        config: config.clone(),
        backend: "burn 0.22.1 flex (autodiff, rayon, simd), float32".into(),
        parameters: net.parameters(),
        dataset_images: data.len(),
        train_images: train_idx.len(),
        final_mae_paper_px: mae_plain(&net, &paper),
        final_mae_source_px: mae_plain(&net, &source),
        epochs,
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok(Trained { net, report })
}

#[cfg(test)]
mod tests {
    use super::*;
    use inhand_teleop_highspeed::cnn_dataset::DatasetConfig;

    #[test]
    fn burn_forward_equals_the_plain_rust_forward_on_the_same_weights() {
        let net = Cnn::he_uniform(Head::Paper, 3);
        let device = Device::flex();
        let model = CnnModel::from_cnn(&net, &device);
        let mut rng = Rng::new(9);
        let inputs: Vec<f32> = (0..2 * IMAGE).map(|_| rng.f32()).collect();
        let x = Tensor::<4>::from_data(
            TensorData::new(inputs.clone(), [2, 1, INPUT, INPUT]),
            &device,
        );
        let out = values(model.valid().forward(x));
        let mut scratch = hs::Scratch::default();
        for b in 0..2 {
            let plain = net
                .forward(&inputs[b * IMAGE..(b + 1) * IMAGE], &mut scratch)
                .unwrap();
            for k in 0..OUTPUTS {
                let (a, e) = (out[b * OUTPUTS + k], plain[k]);
                assert!(
                    (a - e).abs() <= 1e-4 * (1.0 + e.abs()),
                    "{b} {k}: {a} vs {e}"
                );
            }
        }
        // The export is the same network.
        assert_eq!(model.to_cnn().unwrap(), net);
    }

    #[test]
    fn a_smoke_training_lowers_the_loss() {
        let data = Dataset::generate(&DatasetConfig {
            sources: 24,
            copies: 3,
            ..DatasetConfig::default()
        })
        .unwrap();
        let cfg = TrainConfig {
            epochs: 4,
            per_epoch: 64,
            batch: 16,
            val_images: 16,
            ..TrainConfig::default()
        };
        let mut seen = 0;
        let t = train(&data, &cfg, &mut |_| seen += 1).unwrap();
        assert_eq!(seen, 4);
        let first = t.report.epochs[0].train_loss;
        let last = t.report.epochs[3].train_loss;
        assert!(last < first, "{first} -> {last}");
        assert_eq!(t.report.parameters, 48_108);
        assert!(t.report.final_mae_source_px.is_finite());
        let bad = TrainConfig {
            epochs: 0,
            ..cfg.clone()
        };
        assert!(train(&data, &bad, &mut |_| ()).is_err());
        let rising = TrainConfig {
            final_learning_rate: 2e-3,
            ..cfg
        };
        assert!(train(&data, &rising, &mut |_| ()).is_err());
    }

    #[test]
    fn the_cosine_schedule_runs_from_the_first_rate_to_the_last() {
        let cfg = TrainConfig {
            epochs: 5,
            learning_rate: 1e-3,
            final_learning_rate: 1e-4,
            ..TrainConfig::default()
        };
        assert!((cfg.learning_rate_at(1) - 1e-3).abs() < 1e-12);
        assert!((cfg.learning_rate_at(3) - 5.5e-4).abs() < 1e-12);
        assert!((cfg.learning_rate_at(5) - 1e-4).abs() < 1e-12);
        let rates: Vec<f64> = (1..=5).map(|e| cfg.learning_rate_at(e)).collect();
        assert!(rates.windows(2).all(|w| w[1] < w[0]), "{rates:?}");
        let constant = TrainConfig::default();
        assert!((1..=30).all(|e| constant.learning_rate_at(e) == 1e-3));
    }
}
