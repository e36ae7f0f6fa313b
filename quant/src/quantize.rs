//! The quantizer: dynamic fixed point after Fast Reactive Grasping section III-B and its reference [32]
//! (Ristretto): "we iteratively identify a proper fixed-point format for weights, activations
//! and biases in each layer based on the respective minimum and maximum values and induced
//! accuracy drop on the training dataset".
//!
//! 1. **Ranges.** The float model runs on the calibration set; per layer we record the range of
//!    weights, biases and output activations.
//! 2. **Initial formats.** Integer length `il = ceil(log2(max|x|))`, plus one sign bit for signed
//!    tensors (weights, biases, the logit); fractional length `f = bits - il` (8 bits for
//!    weights and activations, 16 for biases). The shifts of design.md section 3 are then forced into
//!    range: `f_b` into `f_in + f_w - 15 ..= f_in + f_w`, `f_out` into
//!    `f_in + f_w - 31 ..= f_in + f_w`.
//! 3. **Refinement.** Layer by layer, in program order, for the weights, the bias and the output
//!    of each convolution we try the neighbouring fractional lengths (`f - 1`, `f + 1`) and keep
//!    the one with the best mask pixel accuracy on the calibration set (against its ground-truth
//!    masks when every image has one, otherwise against the float model's masks). Ties keep the
//!    candidate whose logits are closest to the float logits (mean squared error), then the
//!    current format. Only the layers a change affects are re-run.
//!
//! Formats that cannot meet design.md section 3 (shift ranges, |acc| < 2^31 proven from the
//! quantized weights for any u8 input) are never chosen; when no format of a layer meets them,
//! quantization is refused with an error that names the layer.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{QuantError, Result};
use crate::fixed::{ConvFormat, F_INPUT, Formats, ParamSaturation, QuantizedNetwork};
use crate::float::{Float, FloatOutputs, FloatWeights};
use crate::golden::{Fmap, Golden};
use crate::image::Sample;
use crate::network::{Network, Shape};
use crate::record::{MAX_BIAS_SHIFT, MAX_OUT_SHIFT};
use crate::tensor::Tensor3;

/// Choices of a quantization run.
#[derive(Clone, Copy, Debug)]
pub struct QuantizeOptions {
    /// Mask = logit > threshold.
    pub threshold: i8,
    /// Run the accuracy-driven refinement (step 3); off keeps the range-derived formats.
    pub refine: bool,
}

impl Default for QuantizeOptions {
    fn default() -> Self {
        Self {
            threshold: 0,
            refine: true,
        }
    }
}

/// What the masks are compared against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskReference {
    /// Every calibration image has a `NAME_mask.png`.
    GroundTruth,
    /// No (or not every) image has a mask: the float model's masks are the reference.
    Float,
}

/// Pixel accuracy, intersection over union and Dice of predicted masks against reference
/// masks, counted over all pixels of a set.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskMetrics {
    pub pixel_accuracy: f64,
    pub iou: f64,
    pub dice: f64,
}

/// Pixel counts of a mask comparison.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MaskCounts {
    pub agree: u64,
    pub total: u64,
    pub intersection: u64,
    pub union: u64,
}

impl MaskCounts {
    pub fn of(predicted: &[bool], reference: &[bool]) -> Self {
        let mut c = Self {
            total: predicted.len() as u64,
            ..Self::default()
        };
        for (&p, &r) in predicted.iter().zip(reference) {
            c.agree += (p == r) as u64;
            c.intersection += (p && r) as u64;
            c.union += (p || r) as u64;
        }
        c
    }

    /// Accuracy, IoU and Dice (an empty union, both masks empty everywhere, counts as IoU and
    /// Dice 1).
    pub fn metrics(&self) -> MaskMetrics {
        MaskMetrics {
            pixel_accuracy: if self.total == 0 {
                0.0
            } else {
                self.agree as f64 / self.total as f64
            },
            iou: if self.union == 0 {
                1.0
            } else {
                self.intersection as f64 / self.union as f64
            },
            dice: if self.union == 0 {
                1.0
            } else {
                2.0 * self.intersection as f64 / (self.union + self.intersection) as f64
            },
        }
    }
}

impl std::ops::Add for MaskCounts {
    type Output = Self;

    fn add(self, o: Self) -> Self {
        Self {
            agree: self.agree + o.agree,
            total: self.total + o.total,
            intersection: self.intersection + o.intersection,
            union: self.union + o.union,
        }
    }
}

/// One accepted change of the refinement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineStep {
    pub layer: String,
    /// `f_w`, `f_b` or `f_out`.
    pub tensor: String,
    pub from: i32,
    pub to: i32,
    /// Calibration accuracy after the change.
    pub pixel_accuracy: f64,
}

/// Per-layer findings of a quantization run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerReport {
    pub name: String,
    pub format: ConvFormat,
    pub bias_shift: i32,
    pub out_shift: i32,
    /// Float weight range `[min, max]`.
    pub weight_range: [f32; 2],
    pub bias_range: [f32; 2],
    /// Float output range over the calibration set (after ReLU where the layer has one).
    pub activation_range: [f32; 2],
    /// Parameters clipped when rounding to i8 / i16.
    pub weights_saturated: usize,
    pub biases_saturated: usize,
    /// Outputs clipped at the top (255, or 127/-128 for the logit) on the calibration set.
    pub outputs_saturated: u64,
    pub outputs: u64,
    /// Largest |acc| any input can produce, over the layer's records (< 2^31).
    pub accumulator_bound: u64,
}

/// The accuracy report stored in a package's manifest and printed by `inhand quantize`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationReport {
    pub images: usize,
    pub reference: MaskReference,
    /// Float model against the ground truth (absent when the reference is the float model).
    pub float: Option<MaskMetrics>,
    /// Fixed-point model against the reference.
    pub fixed: MaskMetrics,
    /// Fixed-point masks against the float masks.
    pub fixed_vs_float: MaskMetrics,
    /// Fixed-point accuracy with the range-derived formats, before refinement.
    pub initial_pixel_accuracy: f64,
    pub refinement: Vec<RefineStep>,
    pub layers: Vec<LayerReport>,
}

/// Progress of a long quantization, for a progress bar.
pub trait Progress: Sync {
    /// A new stage with `total` steps.
    fn stage(&self, name: &str, total: u64);
    /// One step of the current stage done.
    fn step(&self);
}

/// No progress output.
impl Progress for () {
    fn stage(&self, _: &str, _: u64) {}
    fn step(&self) {}
}

fn ceil_log2(v: f64) -> i32 {
    v.log2().ceil() as i32
}

/// Fractional length for `bits`-bit values up to `max_abs` (`signed` adds a sign bit). An
/// all-zero tensor gets the largest length `cap`.
fn fractional_length(max_abs: f64, bits: i32, signed: bool, cap: i32) -> i32 {
    if max_abs <= 0.0 || !max_abs.is_finite() {
        return cap;
    }
    (bits - ceil_log2(max_abs) - signed as i32).min(cap)
}

/// `[min, max]` of `values` folded in order with `f32::min` / `f32::max` (`[inf, -inf]` for
/// none): the reference [`range_fast`] is tested against.
fn range(values: &[f32]) -> [f32; 2] {
    values
        .iter()
        .fold([f32::INFINITY, f32::NEG_INFINITY], |[lo, hi], &v| {
            [lo.min(v), hi.max(v)]
        })
}

/// Lanes of [`range_fast`].
const RANGE_LANES: usize = 16;

/// [`range`] in [`RANGE_LANES`] independent lanes (which vectorise), then across them. The
/// minimum and maximum of finite values and infinities do not depend on the order of the
/// comparisons except for the sign of a zero: so the lanes also note whether `0.0` and `-0.0`
/// occur, a zero bound takes the sign of the zeros when they all have one, and when both occur
/// the in-order fold decides. NaNs are skipped, as `f32::min` and `f32::max` skip them.
fn range_fast(values: &[f32]) -> [f32; 2] {
    let mut lo = [f32::INFINITY; RANGE_LANES];
    let mut hi = [f32::NEG_INFINITY; RANGE_LANES];
    let mut pos_zero = [false; RANGE_LANES];
    let mut neg_zero = [false; RANGE_LANES];
    let mut lane = |l: usize, v: f32| {
        lo[l] = if v < lo[l] { v } else { lo[l] };
        hi[l] = if v > hi[l] { v } else { hi[l] };
        pos_zero[l] |= v.to_bits() == 0;
        neg_zero[l] |= v.to_bits() == (-0.0f32).to_bits();
    };
    let mut chunks = values.chunks_exact(RANGE_LANES);
    for c in &mut chunks {
        for (l, &v) in c.iter().enumerate() {
            lane(l, v);
        }
    }
    for (l, &v) in chunks.remainder().iter().enumerate() {
        lane(l, v);
    }
    let lo = lo
        .into_iter()
        .fold(f32::INFINITY, |a, v| if v < a { v } else { a });
    let hi = hi
        .into_iter()
        .fold(f32::NEG_INFINITY, |a, v| if v > a { v } else { a });
    let (pos, neg) = (pos_zero.contains(&true), neg_zero.contains(&true));
    let signed = |bound: f32| match (bound == 0.0, pos, neg) {
        (false, _, _) => Some(bound),
        (true, true, false) => Some(0.0),
        (true, false, true) => Some(-0.0),
        _ => None,
    };
    match (signed(lo), signed(hi)) {
        (Some(lo), Some(hi)) => [lo, hi],
        _ => range(values),
    }
}

/// One worker's float reference and the maps it writes into, reused image after image.
struct FloatWorker {
    float: Float,
    out: FloatOutputs,
}

impl Default for FloatWorker {
    fn default() -> Self {
        Self {
            float: Float::new(),
            out: FloatOutputs { layers: Vec::new() },
        }
    }
}

/// What calibration keeps of one image's float32 inference.
struct FloatSummary {
    /// Output range of each convolution (after its ReLU).
    ranges: [[f32; 2]; 5],
    mask: Vec<bool>,
    logits: Tensor3<f32>,
}

/// What one evaluation of candidate formats yields on the calibration set.
struct Evaluation {
    network: QuantizedNetwork,
    saturation: [ParamSaturation; 5],
    counts: MaskCounts,
    /// Mean squared difference of the dequantized logits from the float logits.
    logit_mse: f64,
}

impl Evaluation {
    fn better_than(&self, o: &Evaluation) -> bool {
        (self.counts.agree, -self.logit_mse) > (o.counts.agree, -o.logit_mse)
    }
}

/// One worker's golden model and the maps it writes into, reused image after image.
#[derive(Default)]
struct Worker {
    golden: Golden,
    maps: Vec<Fmap>,
    /// Each convolution's pre-activations.
    pre: Vec<Tensor3<i32>>,
}

/// The logit map, the last of `maps`.
fn logits_of(maps: &[Fmap]) -> &Tensor3<i8> {
    match maps.last() {
        Some(Fmap::I8(t)) => t,
        _ => unreachable!("the last layer is the logit"),
    }
}

struct Calibration<'a> {
    weights: &'a FloatWeights,
    samples: &'a [Sample],
    threshold: i8,
    reference_masks: Vec<Vec<bool>>,
    float_logits: Vec<Tensor3<f32>>,
}

impl Calibration<'_> {
    /// Quantize with `formats` and run the golden model from layer `first` on `starts` (per
    /// image, the output of layer `first - 1` under the formats before; the images when
    /// `first` is 0). `None` when the formats break design.md section 3. Each worker thread
    /// keeps one golden model and its maps; only the mask counts and the squared logit error
    /// of each image are kept, and folded in image order.
    fn evaluate(
        &self,
        formats: Formats,
        first: usize,
        starts: &[Tensor3<u8>],
    ) -> Option<Evaluation> {
        let (network, saturation) =
            QuantizedNetwork::from_float(self.weights, formats, self.threshold).ok()?;
        let f_o = formats.f_out[4];
        let end = Network::inhand().layers().len();
        let results: Vec<(MaskCounts, f64)> = self
            .samples
            .par_iter()
            .enumerate()
            .map_init(Worker::default, |w, (i, s)| {
                let input = if first == 0 { &s.image } else { &starts[i] };
                w.golden
                    .infer_layers_into(&network.stream, first..end, input, &mut w.maps)
                    .expect("layer outputs of the same program");
                let logits = logits_of(&w.maps);
                let mask: Vec<bool> = logits.data().iter().map(|&v| v > self.threshold).collect();
                let counts = MaskCounts::of(&mask, &self.reference_masks[i]);
                let scale = 2f64.powi(-f_o);
                let se: f64 = logits
                    .data()
                    .iter()
                    .zip(self.float_logits[i].data())
                    .map(|(&q, &f)| (q as f64 * scale - f as f64).powi(2))
                    .sum();
                (counts, se)
            })
            .collect();
        let mut counts = MaskCounts::default();
        let mut se = 0.0;
        for (c, e) in results {
            counts = counts + c;
            se += e;
        }
        let logit_mse = se / counts.total.max(1) as f64;
        Some(Evaluation {
            network,
            saturation,
            counts,
            logit_mse,
        })
    }

    /// Per image, the output of layer `to - 1` under `network`, run from layer `from` on
    /// `starts` (as [`Calibration::evaluate`] takes them), written over `starts`.
    fn advance(
        &self,
        network: &QuantizedNetwork,
        from: usize,
        to: usize,
        starts: &mut Vec<Tensor3<u8>>,
    ) {
        if from == 0 {
            *starts = self.samples.iter().map(|s| s.image.clone()).collect();
        }
        starts
            .par_iter_mut()
            .for_each_init(Worker::default, |w, start| {
                w.golden
                    .infer_layers_into(&network.stream, from..to, start, &mut w.maps)
                    .expect("layer outputs of the same program");
                *start = match w.maps.pop() {
                    Some(Fmap::U8(t)) => t,
                    _ => unreachable!("the input of every convolution is a u8 map"),
                };
            });
    }
}

/// What the report counts on one image under the chosen formats.
#[derive(Default)]
struct ImageTally {
    saturated: [u64; 5],
    outputs: [u64; 5],
    agreement: MaskCounts,
    float: MaskCounts,
}

/// Range-derived initial formats (step 2).
fn initial_formats(weights: &FloatWeights, act_max: &[f64; 5]) -> Formats {
    let convs = Network::inhand().convs();
    let mut f = Formats {
        f_w: [0; 5],
        f_b: [0; 5],
        f_out: [0; 5],
    };
    let mut f_in = F_INPUT;
    for (i, spec) in convs.iter().enumerate() {
        let p = weights.conv(i);
        let wmax = p.weight.iter().fold(0f64, |m, &v| m.max(v.abs() as f64));
        let bmax = p.bias.iter().fold(0f64, |m, &v| m.max(v.abs() as f64));
        // Weights beyond 2^24 of precision are meaningless for 8-bit values; the cap keeps an
        // all-zero layer's shifts in range.
        f.f_w[i] = fractional_length(wmax, 8, true, 24 - f_in.max(0));
        let grid = f_in + f.f_w[i];
        f.f_b[i] =
            fractional_length(bmax, 16, true, grid).clamp(grid - MAX_BIAS_SHIFT as i32, grid);
        f.f_out[i] = fractional_length(act_max[i], 8, !spec.relu, grid)
            .clamp(grid - MAX_OUT_SHIFT as i32, grid);
        f_in = f.f_out[i];
    }
    f
}

/// Quantize `weights` on the calibration `samples`.
pub fn quantize(
    weights: &FloatWeights,
    samples: &[Sample],
    options: QuantizeOptions,
    progress: &dyn Progress,
) -> Result<(QuantizedNetwork, CalibrationReport)> {
    if samples.is_empty() {
        return Err(QuantError::EmptyImageFolder {
            dir: "<calibration set>".into(),
        });
    }
    let convs = Network::inhand().convs();
    progress.stage("float reference", samples.len() as u64);
    // The float reference refuses images of the wrong shape and activations that overflow f32,
    // naming the image and the layer.
    // Each image keeps only what calibration reads: every convolution's output range, the
    // mask and the logits.
    let float_outputs: Vec<FloatSummary> = samples
        .par_iter()
        .map_init(FloatWorker::default, |w, s| {
            let o = w
                .float
                .infer_into(weights, &s.image, &mut w.out)
                .map_err(|e| match e {
                    QuantError::Shape { what, detail } => QuantError::Image {
                        path: s.path.clone(),
                        detail: format!("{what}: {detail}"),
                    },
                    e @ QuantError::ActivationOverflow { .. } => QuantError::Calibration {
                        path: s.path.clone(),
                        error: Box::new(e),
                    },
                    e => e,
                });
            progress.step();
            o.map(|()| FloatSummary {
                ranges: convs.map(|spec| range_fast(w.out.layers[spec.layer].data())),
                mask: w.out.mask(),
                logits: w.out.logits().clone(),
            })
        })
        .collect::<Result<_>>()?;
    // Step 1: ranges, folded in image order.
    let mut act = [[f32::INFINITY, f32::NEG_INFINITY]; 5];
    for out in &float_outputs {
        for (a, r) in act.iter_mut().zip(out.ranges) {
            *a = [a[0].min(r[0]), a[1].max(r[1])];
        }
    }
    let act_max = act.map(|[lo, hi]| (lo.abs().max(hi.abs())) as f64);
    let ground_truth = samples.iter().all(|s| s.mask.is_some());
    let float_masks: Vec<Vec<bool>> = float_outputs.iter().map(|o| o.mask.clone()).collect();
    let reference_masks: Vec<Vec<bool>> = if ground_truth {
        samples
            .iter()
            .map(|s| s.mask.clone().expect("checked"))
            .collect()
    } else {
        float_masks.clone()
    };
    let cal = Calibration {
        weights,
        samples,
        threshold: options.threshold,
        reference_masks,
        float_logits: float_outputs.into_iter().map(|o| o.logits).collect(),
    };

    // Step 2: initial formats; refuse when they break the contract.
    let initial = initial_formats(weights, &act_max);
    for (i, spec) in convs.iter().enumerate() {
        initial.conv(i).check(spec.name)?;
    }
    QuantizedNetwork::from_float(weights, initial, options.threshold)?;
    progress.stage("fixed-point evaluation", 1);
    let mut best = cal
        .evaluate(initial, 0, &[])
        .expect("initial formats were checked");
    progress.step();
    let initial_pixel_accuracy = best.counts.metrics().pixel_accuracy;

    // Step 3: refinement, layer by layer. A change of convolution `i`'s formats changes no
    // layer before it, so every candidate re-runs the program from its input, which is kept
    // per image (under the best formats so far) and moved on to the next convolution's input
    // once the three tensors of `i` are chosen.
    let mut refinement = Vec::new();
    if options.refine {
        progress.stage("refining formats", 5 * 3 * 2);
        let mut starts: Vec<Tensor3<u8>> = Vec::new();
        for (i, spec) in convs.iter().enumerate() {
            if i > 0 {
                cal.advance(&best.network, convs[i - 1].layer, spec.layer, &mut starts);
            }
            for tensor in ["f_w", "f_b", "f_out"] {
                let current = best.network.formats;
                let mut chosen: Option<(i32, Evaluation)> = None;
                for delta in [-1, 1] {
                    let mut cand = current;
                    let slot = match tensor {
                        "f_w" => &mut cand.f_w[i],
                        "f_b" => &mut cand.f_b[i],
                        _ => &mut cand.f_out[i],
                    };
                    *slot += delta;
                    let value = *slot;
                    let valid = (0..5).all(|k| cand.conv(k).check(convs[k].name).is_ok());
                    let eval = if valid {
                        cal.evaluate(cand, spec.layer, &starts)
                    } else {
                        None
                    };
                    progress.step();
                    if let Some(e) = eval {
                        let beats = match &chosen {
                            Some((_, c)) => e.better_than(c),
                            None => e.better_than(&best),
                        };
                        if beats {
                            chosen = Some((value, e));
                        }
                    }
                }
                if let Some((to, e)) = chosen {
                    let from = match tensor {
                        "f_w" => current.f_w[i],
                        "f_b" => current.f_b[i],
                        _ => current.f_out[i],
                    };
                    refinement.push(RefineStep {
                        layer: spec.name.into(),
                        tensor: tensor.into(),
                        from,
                        to,
                        pixel_accuracy: e.counts.metrics().pixel_accuracy,
                    });
                    best = e;
                }
            }
        }
    }

    // The report: one more run of the chosen network per image, counting each convolution's
    // saturation on its pre-activations and the mask agreements (integers: any order gives
    // the same sums).
    progress.stage("saturation counts", samples.len() as u64);
    let net = &best.network;
    let end = Network::inhand().layers().len();
    let per_image: Vec<ImageTally> = samples
        .par_iter()
        .enumerate()
        .map_init(Worker::default, |w, (i, s)| {
            w.golden
                .infer_layers_into(&net.stream, 0..end, &s.image, &mut w.maps)
                .expect("the float reference checked every image's shape");
            let mut t = ImageTally::default();
            for (k, spec) in convs.iter().enumerate() {
                let input = if spec.layer == 0 {
                    &s.image
                } else {
                    match &w.maps[spec.layer - 1] {
                        Fmap::U8(t) => t,
                        Fmap::I8(_) => unreachable!("the input of every convolution is u8"),
                    }
                };
                if w.pre.len() <= k {
                    w.pre.push(Tensor3::zeros(Shape::new(0, 0, 0)));
                }
                let pre = &mut w.pre[k];
                w.golden
                    .conv_pre_activation_into(input, net.stream.conv(k), pre)
                    .expect("the program's maps have at most LANES features");
                let (lo, hi) = if spec.relu {
                    (i32::MIN, 255)
                } else {
                    (-128, 127)
                };
                t.saturated[k] = pre.data().iter().filter(|&&v| v < lo || v > hi).count() as u64;
                t.outputs[k] = pre.data().len() as u64;
            }
            let fixed_mask: Vec<bool> = logits_of(&w.maps)
                .data()
                .iter()
                .map(|&v| v > options.threshold)
                .collect();
            t.agreement = MaskCounts::of(&fixed_mask, &float_masks[i]);
            if ground_truth {
                t.float = MaskCounts::of(&float_masks[i], &cal.reference_masks[i]);
            }
            progress.step();
            t
        })
        .collect();
    let mut float_counts = MaskCounts::default();
    let mut agreement = MaskCounts::default();
    let (mut saturated, mut outputs) = ([0u64; 5], [0u64; 5]);
    for t in &per_image {
        agreement = agreement + t.agreement;
        float_counts = float_counts + t.float;
        for k in 0..5 {
            saturated[k] += t.saturated[k];
            outputs[k] += t.outputs[k];
        }
    }
    let mut layers = Vec::with_capacity(5);
    for (i, spec) in convs.iter().enumerate() {
        let fmt = best.network.formats.conv(i);
        let records = best.network.stream.conv(i);
        let p = weights.conv(i);
        layers.push(LayerReport {
            name: spec.name.into(),
            format: fmt,
            bias_shift: fmt.bias_shift(),
            out_shift: fmt.out_shift(),
            weight_range: range(&p.weight),
            bias_range: range(&p.bias),
            activation_range: act[i],
            weights_saturated: best.saturation[i].weights,
            biases_saturated: best.saturation[i].biases,
            outputs_saturated: saturated[i],
            outputs: outputs[i],
            accumulator_bound: records
                .iter()
                .map(|r| r.accumulator_bound())
                .max()
                .unwrap_or(0),
        });
    }
    let report = CalibrationReport {
        images: samples.len(),
        reference: if ground_truth {
            MaskReference::GroundTruth
        } else {
            MaskReference::Float
        },
        float: ground_truth.then(|| float_counts.metrics()),
        fixed: best.counts.metrics(),
        fixed_vs_float: agreement.metrics(),
        initial_pixel_accuracy,
        refinement,
        layers,
    };
    Ok((best.network, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;

    /// Values with many zeros of both signs, infinities and NaNs among ordinary ones.
    fn value() -> impl Strategy<Value = f32> {
        prop_oneof![
            Just(0.0f32),
            Just(-0.0f32),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
            Just(f32::NAN),
            -4.0f32..4.0,
            (0u32..4).prop_map(|v| v as f32),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 2000,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x4a4e),
            ..ProptestConfig::default()
        })]

        /// The lane-wise range equals the in-order fold bit for bit (the sign of zero bounds
        /// included) on any length, lane remainders and empty slices among them.
        #[test]
        fn fast_range_equals_the_fold(
            values in proptest::collection::vec(value(), 0..80),
            non_negative in any::<bool>(),
        ) {
            // Half the cases are ReLU outputs: no negative values, so the lower bound is zero.
            let values: Vec<f32> = if non_negative {
                values.into_iter().filter(|v| v.is_nan() || *v >= 0.0).collect()
            } else {
                values
            };
            let bits = |r: [f32; 2]| r.map(f32::to_bits);
            prop_assert_eq!(bits(range_fast(&values)), bits(range(&values)), "{:?}", values);
        }
    }
}
