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
use crate::tensor::{Tensor3, max_pool_into, upsample_into};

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

/// Output positions of one strip of the fast float convolution.
const STRIP: usize = 16;

/// Output features the fast float convolution computes together over one strip.
const BLOCK: usize = 6;

/// The float32 3x3 convolution of the reference, fast: the same products and sums in the same
/// order for every output value (the bias, then `acc + w * x` for input feature after input
/// feature, tap after tap, each product rounded before its sum, never fused), so it equals
/// [`conv3x3`] bit for bit. Each input plane is zero-padded once and flattened with rows of
/// `pw = w + 2`, so output position `i = y * pw + x` reads tap `(ky, kx)` at `i + ky * pw + kx`;
/// a strip of 16 positions keeps the sums of up to six output features while every (feature,
/// tap) window is loaded once. On x86-64 with AVX2 the strips run eight lanes wide.
#[cfg(test)]
pub(crate) fn conv3x3_f32(input: &Tensor3<f32>, p: &ConvParams, cout: usize) -> Tensor3<f32> {
    let s = input.shape();
    let mut out = Tensor3::zeros(Shape::new(cout, s.h, s.w));
    conv3x3_f32_into(input, p, &mut Scratch::default(), &mut out);
    out
}

/// The buffers of the fast float convolution, kept across layers and inferences.
#[derive(Default)]
struct Scratch {
    padded: Vec<f32>,
    weights: Vec<f32>,
    flat: Vec<f32>,
}

/// [`conv3x3_f32`] into `out`, whose planes (one per output feature) have the input's size.
fn conv3x3_f32_into(
    input: &Tensor3<f32>,
    p: &ConvParams,
    scratch: &mut Scratch,
    out: &mut Tensor3<f32>,
) {
    let s = input.shape();
    let cout = out.shape().c;
    assert_eq!(
        (out.shape().h, out.shape().w),
        (s.h, s.w),
        "the output planes"
    );
    if cout == 0 || s.h == 0 || s.w == 0 {
        return;
    }
    let pw = s.w + 2;
    let n = (s.h * pw).div_ceil(STRIP) * STRIP;
    let plane = n + 2 * pw + 2;
    let padded = &mut scratch.padded;
    padded.clear();
    padded.resize(s.c * plane, 0.0);
    for c in 0..s.c {
        for y in 0..s.h {
            let dst = c * plane + (y + 1) * pw + 1;
            padded[dst..dst + s.w].copy_from_slice(&input.plane(c)[y * s.w..(y + 1) * s.w]);
        }
    }
    // Weight of (input feature, tap, output feature) at `(c * 9 + t) * cout + o`.
    let weights = &mut scratch.weights;
    weights.clear();
    weights.resize(s.c * TAPS * cout, 0.0);
    for o in 0..cout {
        for c in 0..s.c {
            for t in 0..TAPS {
                weights[(c * TAPS + t) * cout + o] = p.weight[(o * s.c + c) * TAPS + t];
            }
        }
    }
    let x = FlatF32 {
        data: padded,
        weights,
        bias: &p.bias,
        c: s.c,
        cout,
        pw,
        plane,
        n,
    };
    let flat = &mut scratch.flat;
    flat.clear();
    flat.resize(cout * n, 0.0);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        unsafe { blocks_avx2(&x, flat) };
    } else {
        blocks(&x, flat);
    }
    #[cfg(not(target_arch = "x86_64"))]
    blocks(&x, flat);
    for o in 0..cout {
        let src = &flat[o * n..(o + 1) * n];
        for (row, r) in out.plane_mut(o).chunks_exact_mut(s.w).zip(src.chunks(pw)) {
            row.copy_from_slice(&r[..s.w]);
        }
    }
}

/// The padded, flattened input and the reordered weights of one fast float convolution.
struct FlatF32<'a> {
    data: &'a [f32],
    weights: &'a [f32],
    bias: &'a [f32],
    c: usize,
    cout: usize,
    pw: usize,
    /// Values of one padded plane.
    plane: usize,
    /// Output positions: `h * pw` rounded up to whole strips.
    n: usize,
}

/// [`blocks`] with AVX2: the same multiplications and additions, eight lanes wide.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn blocks_avx2(x: &FlatF32, out: &mut [f32]) {
    let mut o0 = 0;
    while o0 < x.cout {
        let o = BLOCK.min(x.cout - o0);
        match o {
            1 => x86::block::<1>(x, o0, out),
            2 => x86::block::<2>(x, o0, out),
            3 => x86::block::<3>(x, o0, out),
            4 => x86::block::<4>(x, o0, out),
            5 => x86::block::<5>(x, o0, out),
            _ => x86::block::<BLOCK>(x, o0, out),
        }
        o0 += o;
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{FlatF32, STRIP, TAPS};

    /// Output features `o0..o0 + O` over every strip: `2 * O` accumulators of eight lanes,
    /// `acc = acc + w * x` with the product rounded first (mul, then add; never fused).
    #[target_feature(enable = "avx2")]
    pub(super) fn block<const O: usize>(x: &FlatF32, o0: usize, out: &mut [f32]) {
        let taps: [usize; TAPS] = std::array::from_fn(|t| (t / 3) * x.pw + t % 3);
        // What the raw loads and stores rely on: the farthest window is inside `data`, the
        // weights hold every (feature, tap) of the block, `out` holds the block's planes.
        assert!(x.n.is_multiple_of(STRIP) && out.len() >= (o0 + O) * x.n);
        if x.c > 0 {
            assert!((x.c - 1) * x.plane + x.n - STRIP + taps[TAPS - 1] + STRIP <= x.data.len());
            assert!(x.weights.len() >= (x.c * TAPS - 1) * x.cout + o0 + O);
        }
        let bias: [__m256; O] = std::array::from_fn(|o| _mm256_set1_ps(x.bias[o0 + o]));
        let data = x.data.as_ptr();
        let weights = x.weights.as_ptr();
        for i0 in (0..x.n).step_by(STRIP) {
            let mut a0 = bias;
            let mut a1 = bias;
            for c in 0..x.c {
                for (t, &off) in taps.iter().enumerate() {
                    // SAFETY: inside `data` and `weights` (checked above).
                    let (v0, v1, k) = unsafe {
                        let at = data.add(c * x.plane + i0 + off);
                        (
                            _mm256_loadu_ps(at),
                            _mm256_loadu_ps(at.add(8)),
                            weights.add((c * TAPS + t) * x.cout + o0),
                        )
                    };
                    for o in 0..O {
                        // SAFETY: entry `o` of the block (checked above).
                        let k = _mm256_set1_ps(unsafe { *k.add(o) });
                        a0[o] = _mm256_add_ps(a0[o], _mm256_mul_ps(k, v0));
                        a1[o] = _mm256_add_ps(a1[o], _mm256_mul_ps(k, v1));
                    }
                }
            }
            for o in 0..O {
                // SAFETY: positions `i0..i0 + STRIP` of plane `o0 + o` are inside `out`.
                unsafe {
                    let dst = out.as_mut_ptr().add((o0 + o) * x.n + i0);
                    _mm256_storeu_ps(dst, a0[o]);
                    _mm256_storeu_ps(dst.add(8), a1[o]);
                }
            }
        }
    }
}

fn blocks(x: &FlatF32, out: &mut [f32]) {
    let mut o0 = 0;
    while o0 < x.cout {
        let o = BLOCK.min(x.cout - o0);
        match o {
            1 => block::<1>(x, o0, out),
            2 => block::<2>(x, o0, out),
            3 => block::<3>(x, o0, out),
            4 => block::<4>(x, o0, out),
            5 => block::<5>(x, o0, out),
            _ => block::<BLOCK>(x, o0, out),
        }
        o0 += o;
    }
}

/// Output features `o0..o0 + O` over every strip.
fn block<const O: usize>(x: &FlatF32, o0: usize, out: &mut [f32]) {
    let taps: [usize; TAPS] = std::array::from_fn(|t| (t / 3) * x.pw + t % 3);
    for i0 in (0..x.n).step_by(STRIP) {
        let mut acc: [[f32; STRIP]; O] = std::array::from_fn(|o| [x.bias[o0 + o]; STRIP]);
        for c in 0..x.c {
            for (t, &off) in taps.iter().enumerate() {
                let src: &[f32; STRIP] = x.data[c * x.plane + i0 + off..][..STRIP]
                    .try_into()
                    .expect("planes hold the farthest tap of the last strip");
                let k: &[f32; O] = x.weights[(c * TAPS + t) * x.cout + o0..][..O]
                    .try_into()
                    .expect("weights of every (feature, tap, output)");
                for (acc, &k) in acc.iter_mut().zip(k) {
                    for (a, &v) in acc.iter_mut().zip(src) {
                        *a += k * v;
                    }
                }
            }
        }
        for (o, acc) in acc.iter().enumerate() {
            out[(o0 + o) * x.n + i0..][..STRIP].copy_from_slice(acc);
        }
    }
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
    let mut out = FloatOutputs { layers: Vec::new() };
    Float::new().infer_into(weights, image, &mut out)?;
    Ok(out)
}

/// The float32 reference with the buffers it keeps between inferences: [`Float::infer_into`]
/// writes into the maps of the previous inference and reuses its scratch, so a loop over
/// images asks the allocator (and the operating system, for fresh zeroed pages) for nothing.
/// The results are those of [`infer`].
#[derive(Default)]
pub struct Float {
    scratch: Scratch,
    image: Vec<f32>,
}

impl Float {
    pub fn new() -> Self {
        Self::default()
    }

    /// [`infer`] into `out`: every layer's map is written into the one `out` holds at that
    /// place when its shape matches (and made afresh otherwise). On an error `out` holds
    /// the layers before the failing one and maps of unspecified values after it.
    pub fn infer_into(
        &mut self,
        weights: &FloatWeights,
        image: &Tensor3<u8>,
        out: &mut FloatOutputs,
    ) -> Result<()> {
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
        self.image.clear();
        self.image
            .extend(image.data().iter().map(|&p| p as f32 / 256.0));
        let image = Tensor3::from_vec(image.shape(), std::mem::take(&mut self.image))
            .expect("one value per pixel");
        let layers = &mut out.layers;
        layers.truncate(net.layers().len());
        let mut result = Ok(());
        for (i, layer) in net.layers().iter().enumerate() {
            if layers.len() == i || layers[i].shape() != layer.output {
                let fresh = Tensor3::zeros(layer.output);
                if layers.len() == i {
                    layers.push(fresh);
                } else {
                    layers[i] = fresh;
                }
            }
            let (done, rest) = layers.split_at_mut(i);
            let x = done.last().unwrap_or(&image);
            let y = &mut rest[0];
            match layer.kind {
                LayerKind::Conv { index, relu } => {
                    conv3x3_f32_into(x, &weights.convs[index], &mut self.scratch, y);
                    // Checked before the ReLU, whose `max(0.0)` would turn a NaN (inf - inf)
                    // into 0; pooling and upsampling only copy values, so they add none.
                    if let Some(i) = y.data().iter().position(|v| !v.is_finite()) {
                        let s = y.shape();
                        result = Err(QuantError::ActivationOverflow {
                            layer: layer.name,
                            value: y.data()[i],
                            c: i / s.plane(),
                            y: (i % s.plane()) / s.w,
                            x: i % s.w,
                        });
                        break;
                    }
                    if relu {
                        y.data_mut().iter_mut().for_each(|v| *v = v.max(0.0));
                    }
                }
                LayerKind::MaxPool => max_pool_into(x, y),
                LayerKind::Upsample => upsample_into(x, y),
            }
        }
        self.image = image.into_vec();
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use inhand_tests::SplitMix as Rng;
    use proptest::prelude::*;

    /// A value of the kinds float maps and weights hold: ordinary, zero of both signs, tiny,
    /// and large.
    fn value(rng: &mut Rng) -> f32 {
        match rng.next_u64() % 8 {
            0 => 0.0,
            1 => -0.0,
            2 => rng.unit() * 1e-30,
            3 => rng.unit() * 1e6,
            _ => rng.unit(),
        }
    }

    /// Inferences into the maps of earlier ones (other images, other weights, a map of
    /// another shape) give exactly the bits fresh inferences give.
    #[test]
    fn inference_into_reused_maps_equals_a_fresh_one() {
        let net = Network::inhand();
        let mut float = Float::new();
        let mut out = FloatOutputs {
            layers: vec![Tensor3::zeros(Shape::new(1, 2, 3))],
        };
        let bits = |o: &FloatOutputs| -> Vec<Vec<u32>> {
            o.layers
                .iter()
                .map(|t| t.data().iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        for seed in 0..3u64 {
            let mut rng = Rng(seed);
            let convs = net
                .convs()
                .iter()
                .map(|s| ConvParams {
                    weight: (0..s.cout * s.cin * TAPS)
                        .map(|_| rng.unit() * 0.3)
                        .collect(),
                    bias: (0..s.cout).map(|_| rng.unit() * 0.1).collect(),
                })
                .collect();
            let weights = FloatWeights::new(convs).unwrap();
            let image = Tensor3::from_vec(
                net.input(),
                (0..net.input().len())
                    .map(|_| rng.next_u64() as u8)
                    .collect(),
            )
            .unwrap();
            float.infer_into(&weights, &image, &mut out).unwrap();
            assert_eq!(
                bits(&out),
                bits(&infer(&weights, &image).unwrap()),
                "seed {seed}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 200,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0xf1a7),
            ..ProptestConfig::default()
        })]

        /// The fast float convolution equals the plain one bit for bit (compared as bits, so
        /// the sign of zero counts too) on random shapes, weights, biases and inputs.
        #[test]
        fn fast_conv_equals_the_plain_one(
            seed in any::<u64>(),
            c in 0usize..=12,
            h in 1usize..12,
            w in 1usize..40,
            cout in 0usize..14,
        ) {
            let mut rng = Rng(seed);
            let shape = Shape::new(c, h, w);
            let input =
                Tensor3::from_vec(shape, (0..shape.len()).map(|_| value(&mut rng)).collect())
                    .unwrap();
            let p = ConvParams {
                weight: (0..cout * c * TAPS).map(|_| value(&mut rng)).collect(),
                bias: (0..cout).map(|_| value(&mut rng)).collect(),
            };
            let plain = conv3x3(
                &input,
                cout,
                |o, ch, t| p.weight[(o * c + ch) * TAPS + t],
                |o| p.bias[o],
            );
            let fast = conv3x3_f32(&input, &p, cout);
            prop_assert_eq!(fast.shape(), plain.shape());
            let bits = |t: &Tensor3<f32>| t.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&fast), bits(&plain));
        }
    }
}
