//! Trained float weights and the float32 reference inference (design.md section 2).
//!
//! The reference follows the network of Fast Reactive Grasping section III-B literally: input = pixel / 256
//! (the same scaling the fixed-point input uses, `f_in = 8`), 3x3 convolutions with zero padding
//! 1 and bias, ReLU after conv1-conv4, 2x2/2 max pooling, nearest x2 upsampling and a logit from
//! conv5 whose sigmoid is thresholded at 0.5 (i.e. logit > 0).

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::error::{QuantError, Result, clip_name};
use crate::network::{ConvSpec, LayerKind, Network, Shape, TAPS};
use crate::tensor::{Tensor3, max_pool, upsample};

/// Weights and bias of one convolution in PyTorch layout.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvParams {
    /// `[Cout, Cin, 3, 3]`, row-major.
    pub weight: Vec<f32>,
    /// `[Cout]`.
    pub bias: Vec<f32>,
}

impl ConvParams {
    /// Weight of output feature `o`, input feature `c`, tap `(ky, kx)`.
    #[inline]
    pub fn w(&self, cin: usize, o: usize, c: usize, ky: usize, kx: usize) -> f32 {
        self.weight[((o * cin + c) * 3 + ky) * 3 + kx]
    }
}

/// One tensor as an importer found it, before validation.
#[derive(Clone, Debug)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// The float parameters of the five convolutions, validated against the network.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatWeights {
    convs: Vec<ConvParams>,
}

/// PyTorch `state_dict` name of a convolution's weight tensor.
pub fn weight_name(conv: &ConvSpec) -> String {
    format!("{}.weight", conv.name)
}

/// PyTorch `state_dict` name of a convolution's bias tensor.
pub fn bias_name(conv: &ConvSpec) -> String {
    format!("{}.bias", conv.name)
}

impl FloatWeights {
    /// Build from per-convolution parameters; checks lengths and finiteness.
    pub fn new(convs: Vec<ConvParams>) -> Result<Self> {
        let specs = Network::inhand().convs();
        if convs.len() != specs.len() {
            return Err(QuantError::MissingTensor {
                path: "<memory>".into(),
                name: weight_name(&specs[convs.len().min(specs.len() - 1)]),
                expected: format!("{} convolutions, got {}", specs.len(), convs.len()),
            });
        }
        let tensors = specs
            .iter()
            .zip(convs)
            .flat_map(|(spec, p)| {
                [
                    NamedTensor {
                        name: weight_name(spec),
                        shape: vec![spec.cout, spec.cin, 3, 3],
                        data: p.weight,
                    },
                    NamedTensor {
                        name: bias_name(spec),
                        shape: vec![spec.cout],
                        data: p.bias,
                    },
                ]
            })
            .collect();
        Self::from_named(Path::new("<memory>"), tensors)
    }

    /// Validate the tensors an importer read from `path`: exactly `conv1.weight` ...
    /// `conv5.bias`, with the network's shapes and only finite values.
    pub fn from_named(path: &Path, tensors: Vec<NamedTensor>) -> Result<Self> {
        let specs = Network::inhand().convs();
        let expected: Vec<String> = specs
            .iter()
            .flat_map(|s| [weight_name(s), bias_name(s)])
            .collect();
        if let Some(t) = tensors.iter().find(|t| !expected.contains(&t.name)) {
            return Err(QuantError::UnexpectedTensor {
                path: path.into(),
                name: clip_name(&t.name).into_owned(),
            });
        }
        let take = |name: &str, shape: Vec<usize>| -> Result<Vec<f32>> {
            let t = tensors.iter().find(|t| t.name == name).ok_or_else(|| {
                QuantError::MissingTensor {
                    path: path.into(),
                    name: name.into(),
                    expected: format!("shape {shape:?}"),
                }
            })?;
            // A value count that disagrees with the stated shape is reported as the shape the
            // data really has.
            let n: usize = shape.iter().product();
            if t.shape != shape || t.data.len() != n {
                let found = if t.data.len() == t.shape.iter().product::<usize>() {
                    t.shape.clone()
                } else {
                    vec![t.data.len()]
                };
                return Err(QuantError::TensorShape {
                    path: path.into(),
                    name: name.into(),
                    expected: shape,
                    found,
                });
            }
            if let Some((index, &v)) = t.data.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(QuantError::NonFinite {
                    path: path.into(),
                    name: name.into(),
                    index,
                    value: v as f64,
                });
            }
            Ok(t.data.clone())
        };
        let mut convs = Vec::with_capacity(5);
        for s in &specs {
            let weight = take(&weight_name(s), vec![s.cout, s.cin, 3, 3])?;
            let bias = take(&bias_name(s), vec![s.cout])?;
            convs.push(ConvParams { weight, bias });
        }
        Ok(Self { convs })
    }

    /// Parameters of convolution `index` (0 = conv1).
    pub fn conv(&self, index: usize) -> &ConvParams {
        &self.convs[index]
    }

    pub fn convs(&self) -> &[ConvParams] {
        &self.convs
    }

    /// The tensors in `state_dict` order, as an exporter writes them.
    pub fn named_tensors(&self) -> Vec<NamedTensor> {
        Network::inhand()
            .convs()
            .iter()
            .zip(&self.convs)
            .flat_map(|(s, p)| {
                [
                    NamedTensor {
                        name: weight_name(s),
                        shape: vec![s.cout, s.cin, 3, 3],
                        data: p.weight.clone(),
                    },
                    NamedTensor {
                        name: bias_name(s),
                        shape: vec![s.cout],
                        data: p.bias.clone(),
                    },
                ]
            })
            .collect()
    }

    /// SHA-256 over the canonical content (each tensor's name, shape and little-endian f32 values
    /// in `state_dict` order), so the same weights give the same hash whatever file format they
    /// came in.
    pub fn fingerprint(&self) -> String {
        let mut h = Sha256::new();
        for t in self.named_tensors() {
            h.update(t.name.as_bytes());
            h.update([0]);
            for d in &t.shape {
                h.update((*d as u64).to_le_bytes());
            }
            for v in &t.data {
                h.update(v.to_le_bytes());
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Scalar arithmetic the plain float evaluations are written over (f32 for the reference, f64
/// for the exact check of the quantized network).
pub(crate) trait Real:
    Copy + Default + PartialOrd + std::ops::Add<Output = Self> + std::ops::Mul<Output = Self>
{
}

impl Real for f32 {}
impl Real for f64 {}

/// 3x3 convolution with zero padding 1; `weight(o, c, tap)` and `bias(o)` give the parameters.
pub(crate) fn conv3x3<T: Real>(
    input: &Tensor3<T>,
    cout: usize,
    weight: impl Fn(usize, usize, usize) -> T,
    bias: impl Fn(usize) -> T,
) -> Tensor3<T> {
    let s = input.shape();
    let (h, w) = (s.h, s.w);
    let pw = w + 2;
    // Zero-padded copy of every plane so the tap loops need no bounds tests.
    let mut padded = vec![T::default(); s.c * (h + 2) * pw];
    for c in 0..s.c {
        for y in 0..h {
            let dst = (c * (h + 2) + y + 1) * pw + 1;
            padded[dst..dst + w].copy_from_slice(&input.plane(c)[y * w..(y + 1) * w]);
        }
    }
    let mut out = Tensor3::zeros(Shape::new(cout, h, w));
    for o in 0..cout {
        let plane = out.plane_mut(o);
        plane.fill(bias(o));
        for c in 0..s.c {
            for tap in 0..TAPS {
                let (ky, kx) = (tap / 3, tap % 3);
                let k = weight(o, c, tap);
                for y in 0..h {
                    let src = (c * (h + 2) + y + ky) * pw + kx;
                    let row = &padded[src..src + w];
                    for (acc, &v) in plane[y * w..(y + 1) * w].iter_mut().zip(row) {
                        *acc = *acc + k * v;
                    }
                }
            }
        }
    }
    out
}

/// Every layer's output of the float32 reference, in program order (nine maps; the last is
/// the logit).
#[derive(Clone, Debug)]
pub struct FloatOutputs {
    pub layers: Vec<Tensor3<f32>>,
}

impl FloatOutputs {
    /// The final logit map (1 x 72 x 88).
    pub fn logits(&self) -> &Tensor3<f32> {
        self.layers.last().expect("nine layers")
    }

    /// The binary mask: sigmoid(logit) > 0.5, i.e. logit > 0.
    pub fn mask(&self) -> Vec<bool> {
        self.logits().data().iter().map(|&v| v > 0.0).collect()
    }
}

/// Run the float32 reference on an RGB image (`[3, 72, 88]`, u8 pixels). An image of another
/// shape, and activations that overflow f32 (finite weights large enough to make a layer's
/// output infinite or NaN), are errors; the latter names the first such layer.
pub fn infer(weights: &FloatWeights, image: &Tensor3<u8>) -> Result<FloatOutputs> {
    let net = Network::inhand();
    if image.shape() != net.input() {
        return Err(QuantError::Shape {
            what: "float reference input",
            detail: format!(
                "image is {}, the network takes {}",
                image.shape(),
                net.input()
            ),
        });
    }
    let mut x: Tensor3<f32> = image.map(|p| p as f32 / 256.0);
    let mut layers = Vec::with_capacity(9);
    for layer in net.layers() {
        x = match layer.kind {
            LayerKind::Conv { index, relu } => {
                let p = &weights.convs[index];
                let cin = layer.input.c;
                let mut y = conv3x3(
                    &x,
                    layer.output.c,
                    |o, c, tap| p.weight[(o * cin + c) * TAPS + tap],
                    |o| p.bias[o],
                );
                // Checked before the ReLU, whose `max(0.0)` would turn a NaN (inf - inf) into
                // 0; pooling and upsampling only copy values, so they add none.
                if let Some(i) = y.data().iter().position(|v| !v.is_finite()) {
                    let s = y.shape();
                    return Err(QuantError::ActivationOverflow {
                        layer: layer.name,
                        value: y.data()[i],
                        c: i / s.plane(),
                        y: (i % s.plane()) / s.w,
                        x: i % s.w,
                    });
                }
                if relu {
                    y.data_mut().iter_mut().for_each(|v| *v = v.max(0.0));
                }
                y
            }
            LayerKind::MaxPool => max_pool(&x),
            LayerKind::Upsample => upsample(&x),
        };
        layers.push(x.clone());
    }
    Ok(FloatOutputs { layers })
}
