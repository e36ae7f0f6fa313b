//! Shared helpers of the tests and benches of every crate: proptest strategies for weight
//! records, record streams, camera images, small feature maps, float weights and fixed-point
//! formats; seeded random streams and images; the small deterministic generators
//! ([`SplitMix`], [`XorShift64`], [`XorShift64Star`]) for data that need not shrink; and
//! [`apt`], which installs the Debian packages of the tests' external tools, and [`pip`], the
//! Python environment of the tests that read our files with Python's packages.
//!
//! The generators keep the exact algorithms the tests, benches and the example-weights
//! generator were written with, so that every golden value and shipped file made from a seed
//! stays what it was. Of the workspace's crates this one depends on `quant` only: `quant`'s own integration tests,
//! benches and examples use it through a dev-dependency (its unit tests may use the
//! generators, which hold no `quant` types).
//!
//! The strategies deliberately over-weight the corner values of design.md section 3: weights at
//! -128 / 127, biases at the i16 extremes, shifts at 0 and at their maxima, images that are all
//! 0 or all 255. Every record they produce satisfies [`RecordStream::new`]: zero weights beyond
//! the layer's Cin and an accumulator bound below 2^31 (a generated bias that breaks the bound
//! is halved until it holds).

pub mod apt;
pub mod pip;
mod process;
pub mod tshark;

use proptest::collection::vec;
use proptest::prelude::*;
use quant::fixed::F_INPUT;
use quant::float::{ConvParams, FloatWeights};
use quant::network::{ConvSpec, LANES, Network, Shape, TAPS};
use quant::record::{MAX_BIAS_SHIFT, MAX_OUT_SHIFT};
use quant::{Formats, RecordStream, Tensor3, WeightRecord};

/// Exclusive limit of the accumulator bound (design.md section 3: |acc| < 2^31).
pub const ACC_LIMIT: u64 = 1 << 31;

/// Uniform in `[-1, 1)` from the top 24 bits of `v`.
fn signed_unit(v: u64) -> f32 {
    (v >> 40) as f32 / (1u64 << 23) as f32 - 1.0
}

/// `lo + v mod (hi - lo + 1)`: uniform enough in `lo..=hi` for test data.
fn in_range(v: u64, lo: i64, hi: i64) -> i64 {
    lo + (v % (hi - lo + 1) as u64) as i64
}

/// SplitMix64: a tiny deterministic generator for bulk data (image noise) that is derived from
/// one shrinkable seed; also the generator of the golden model's kernel tests and the
/// inference benchmark.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        in_range(self.next_u64(), lo, hi)
    }

    /// Uniform in `[-1, 1)`.
    pub fn unit(&mut self) -> f32 {
        signed_unit(self.next_u64())
    }
}

/// xorshift64 (shifts 13, 7, 17): the generator of `quant`'s random float weights and images.
#[derive(Clone, Debug)]
pub struct XorShift64(pub u64);

impl XorShift64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in `[-1, 1)`.
    pub fn unit(&mut self) -> f32 {
        signed_unit(self.next_u64())
    }
}

/// xorshift64* (shifts 12, 25, 27, multiplier 0x2545F4914F6CDD1D): the generator of the seeded
/// record streams and images below and of `weights/example` (its seed is recorded there).
#[derive(Clone, Debug)]
pub struct XorShift64Star(pub u64);

impl XorShift64Star {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        in_range(self.next_u64(), lo, hi)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `[lo, hi)`.
    pub fn range_f32(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// A random valid stream from `seed`: weights, biases and shifts that keep activations in
/// range often enough that both saturation and interior values occur (every bias bound holds:
/// out_shift >= 9 and bias_shift <= 6 keep |acc| far below 2^31).
pub fn seeded_stream(seed: u64) -> RecordStream {
    let mut rng = XorShift64Star(seed | 1);
    let mut records = Vec::new();
    for conv in Network::inhand().convs() {
        for _ in 0..conv.cout {
            let mut r = WeightRecord::default();
            for c in 0..conv.cin {
                for t in 0..TAPS {
                    r.weights[c * TAPS + t] = rng.range(-128, 127) as i8;
                }
            }
            r.bias = rng.range(-32768, 32767) as i16;
            r.bias_shift = rng.range(0, 6) as u8;
            r.out_shift = rng.range(9, 15) as u8;
            records.push(r);
        }
    }
    RecordStream::new(records).expect("random records are valid")
}

/// A random RGB image of `h x w` from `seed`.
pub fn seeded_image(seed: u64, h: usize, w: usize) -> Tensor3<u8> {
    let mut rng = XorShift64Star(seed.wrapping_mul(31) | 1);
    let shape = Shape::new(quant::network::IMAGE_CHANNELS, h, w);
    Tensor3::from_vec(
        shape,
        (0..shape.len()).map(|_| rng.next_u64() as u8).collect(),
    )
    .expect("length of the shape")
}

/// The first value of [`stream`] under proptest's deterministic runner: a fixed stream with
/// the strategy's corner values.
pub fn sample_stream() -> RecordStream {
    use proptest::strategy::ValueTree;
    stream()
        .new_tree(&mut proptest::test_runner::TestRunner::deterministic())
        .expect("the stream strategy always produces a value")
        .current()
}

/// An i8 weight, with the extremes -128 and 127 and zero well represented.
pub fn weight() -> impl Strategy<Value = i8> {
    prop_oneof![
        2 => Just(i8::MIN),
        2 => Just(i8::MAX),
        1 => Just(0i8),
        2 => -4i8..=4,
        10 => any::<i8>(),
    ]
}

/// An i16 bias, with both extremes and zero well represented.
pub fn bias() -> impl Strategy<Value = i16> {
    prop_oneof![
        1 => Just(i16::MIN),
        1 => Just(i16::MAX),
        1 => Just(0i16),
        3 => -2000i16..=2000,
        3 => any::<i16>(),
    ]
}

/// A bias shift in 0..=15, with both ends well represented.
pub fn bias_shift() -> impl Strategy<Value = u8> {
    prop_oneof![
        1 => Just(0u8),
        1 => Just(MAX_BIAS_SHIFT),
        2 => 0u8..=MAX_BIAS_SHIFT,
        2 => 0u8..=4,
    ]
}

/// An output shift in 0..=31: mostly the 7..=12 a quantizer picks for dense random weights
/// (outputs spread over the u8 range, some saturating), plus 0, 31 and anything between.
pub fn out_shift() -> impl Strategy<Value = u8> {
    prop_oneof![
        1 => Just(0u8),
        1 => Just(MAX_OUT_SHIFT),
        2 => 0u8..=MAX_OUT_SHIFT,
        8 => 7u8..=12,
    ]
}

/// Halve the bias until the record's accumulator bound is below 2^31. With at most
/// 108 * 128 * 255 < 2^22 from the taps and at most 2^30 from the rounding constant, a bias
/// term below 2^30 - 2^22 always fits, so this ends.
pub fn make_valid(mut r: WeightRecord) -> WeightRecord {
    while r.accumulator_bound() >= ACC_LIMIT {
        r.bias /= 2;
    }
    r
}

/// A valid record for a convolution with `cin` inputs: weights of channels >= `cin` are 0.
pub fn record(cin: usize) -> impl Strategy<Value = WeightRecord> {
    assert!((1..=LANES).contains(&cin));
    (vec(weight(), cin * TAPS), bias(), bias_shift(), out_shift()).prop_map(
        move |(w, bias, bias_shift, out_shift)| {
            let mut r = WeightRecord {
                bias,
                bias_shift,
                out_shift,
                ..WeightRecord::default()
            };
            r.weights[..w.len()].copy_from_slice(&w);
            make_valid(r)
        },
    )
}

/// `n` valid records of one convolution with `cin` inputs.
pub fn records(cin: usize, n: usize) -> impl Strategy<Value = Vec<WeightRecord>> {
    vec(record(cin), n)
}

/// The 43 records of one inference, each valid for its convolution.
pub fn stream() -> impl Strategy<Value = RecordStream> {
    let per_conv: Vec<_> = Network::inhand()
        .convs()
        .iter()
        .map(|s: &ConvSpec| records(s.cin, s.cout))
        .collect();
    per_conv.prop_map(|convs| {
        RecordStream::new(convs.concat()).expect("generated records satisfy the design constraints")
    })
}

/// Float weights uniform in `±weight_scale(conv)`, biases uniform in `±bias`, from
/// [`XorShift64`] (`quant`'s import, package and quantizer tests).
pub fn random_weights(
    seed: u64,
    weight_scale: impl Fn(&ConvSpec) -> f32,
    bias: f32,
) -> FloatWeights {
    let mut rng = XorShift64(seed);
    let convs = Network::inhand()
        .convs()
        .iter()
        .map(|s| {
            let k = weight_scale(s);
            ConvParams {
                weight: (0..s.cout * s.cin * TAPS).map(|_| rng.unit() * k).collect(),
                bias: (0..s.cout).map(|_| rng.unit() * bias).collect(),
            }
        })
        .collect();
    FloatWeights::new(convs).expect("finite weights of the right shapes")
}

/// Weights uniform in ±0.4, biases in ±0.1.
pub fn uniform_weights(seed: u64) -> FloatWeights {
    random_weights(seed, |_| 0.4, 0.1)
}

/// He-uniform weights (activations stay of order one through the network), biases in ±0.2.
pub fn he_weights(seed: u64) -> FloatWeights {
    random_weights(seed, |s| (6.0 / (s.cin * TAPS) as f32).sqrt(), 0.2)
}

/// A `[3, 72, 88]` image of random pixels from [`XorShift64`].
pub fn random_image(seed: u64) -> Tensor3<u8> {
    let mut rng = XorShift64(seed);
    let shape = Network::inhand().input();
    Tensor3::from_vec(
        shape,
        (0..shape.len()).map(|_| rng.next_u64() as u8).collect(),
    )
    .expect("length of the shape")
}

/// A map of `shape` filled with `v`.
pub fn constant_map(shape: Shape, v: u8) -> Tensor3<u8> {
    Tensor3::from_vec(shape, vec![v; shape.len()]).expect("length of the shape")
}

/// Uniform noise from `seed`.
pub fn noise_map(shape: Shape, seed: u64) -> Tensor3<u8> {
    let mut rng = SplitMix(seed);
    Tensor3::from_vec(
        shape,
        (0..shape.len()).map(|_| rng.next_u64() as u8).collect(),
    )
    .expect("length of the shape")
}

/// Only 0 and 255, from `seed` (every tap at an extreme).
pub fn binary_map(shape: Shape, seed: u64) -> Tensor3<u8> {
    let mut rng = SplitMix(seed);
    Tensor3::from_vec(
        shape,
        (0..shape.len())
            .map(|_| if rng.next_u64() & 1 == 1 { 255 } else { 0 })
            .collect(),
    )
    .expect("length of the shape")
}

/// A camera-like map: a gradient per plane plus noise, clipped at both ends.
pub fn gradient_map(shape: Shape, seed: u64) -> Tensor3<u8> {
    let mut rng = SplitMix(seed);
    let (gx, gy) = (rng.range(-6, 6), rng.range(-6, 6));
    let base = rng.range(-100, 300);
    let mut t = Tensor3::zeros(shape);
    for c in 0..shape.c {
        for y in 0..shape.h {
            for x in 0..shape.w {
                let v = base + gx * x as i64 + gy * y as i64 + 17 * c as i64 + rng.range(-24, 24);
                t.set(c, y, x, v.clamp(0, 255) as u8);
            }
        }
    }
    t
}

/// A u8 map of `shape`: all 0, all 255, uniform noise, 0/255 noise or a clipped gradient.
pub fn map(shape: Shape) -> impl Strategy<Value = Tensor3<u8>> {
    prop_oneof![
        1 => Just(constant_map(shape, 0)),
        1 => Just(constant_map(shape, 255)),
        4 => any::<u64>().prop_map(move |s| noise_map(shape, s)),
        2 => any::<u64>().prop_map(move |s| binary_map(shape, s)),
        4 => any::<u64>().prop_map(move |s| gradient_map(shape, s)),
    ]
}

/// A `[3, 72, 88]` camera image.
pub fn image() -> impl Strategy<Value = Tensor3<u8>> {
    map(Network::inhand().input())
}

/// A small map whose every value shrinks on its own (1-12 planes of 1-9 x 1-11 pixels),
/// values biased to 0 and 255.
pub fn small_map() -> impl Strategy<Value = Tensor3<u8>> {
    (1usize..=LANES, 1usize..=9, 1usize..=11).prop_flat_map(|(c, h, w)| {
        let shape = Shape::new(c, h, w);
        vec(
            prop_oneof![1 => Just(0u8), 1 => Just(255u8), 4 => any::<u8>()],
            shape.len(),
        )
        .prop_map(move |v| Tensor3::from_vec(shape, v).expect("length of the shape"))
    })
}

/// Fixed-point formats whose shifts are in range: per convolution `f_w` in -3..=12 and the two
/// shifts drawn like [`bias_shift`] / [`out_shift`], so `f_b = f_in + f_w - bias_shift` and
/// `f_out = f_in + f_w - out_shift` follow the chain from `F_INPUT`; activation formats stay
/// in -16..=40.
pub fn formats() -> impl Strategy<Value = Formats> {
    vec((-3i32..=12, bias_shift(), out_shift()), 5).prop_map(|convs| {
        let mut f = Formats {
            f_w: [0; 5],
            f_b: [0; 5],
            f_out: [0; 5],
        };
        let mut f_in = F_INPUT;
        for (i, &(f_w, bs, os)) in convs.iter().enumerate() {
            // Keep every fractional length in -16..=40 so that the float parameters drawn for
            // the formats stay finite f32 values: raise f_w if the sum would go below -16,
            // and bend out_shift if the output would leave the range.
            let f_w = f_w.max(-16 - f_in);
            let sum = f_in + f_w;
            let os = (os as i32).clamp((sum - 40).max(0), (sum + 16).min(MAX_OUT_SHIFT as i32));
            f.f_w[i] = f_w;
            f.f_b[i] = sum - bs as i32;
            f.f_out[i] = sum - os;
            f_in = f.f_out[i];
        }
        f
    })
}

/// A real value that quantizes (at fractional length `f`) to around `q`-sized integers:
/// mostly inside `-limit..limit`, some exactly on a half step, some beyond the i8 / i16 range so
/// that the quantizer saturates.
fn scaled(limit: f64, f: i32) -> impl Strategy<Value = f32> {
    let scale = 2f64.powi(-f);
    prop_oneof![
        6 => -limit..limit,
        1 => (-(limit as i64)..(limit as i64)).prop_map(|n| n as f64 + 0.5),
        1 => prop_oneof![(-3.0 * limit..-limit), (limit..3.0 * limit)],
        1 => Just(0.0),
    ]
    .prop_map(move |q| (q * scale) as f32)
}

/// Float weights for `formats`: weights of about +-160 and biases of about +-40000 steps of
/// their formats (so some of both saturate).
pub fn float_weights(formats: Formats) -> impl Strategy<Value = FloatWeights> {
    let convs: Vec<_> = Network::inhand()
        .convs()
        .iter()
        .enumerate()
        .map(|(i, s)| {
            (
                vec(scaled(160.0, formats.f_w[i]), s.cout * s.cin * TAPS),
                vec(scaled(40000.0, formats.f_b[i]), s.cout),
            )
                .prop_map(|(weight, bias)| ConvParams { weight, bias })
        })
        .collect();
    convs.prop_map(|c| FloatWeights::new(c).expect("generated weights are finite and shaped"))
}

/// Formats together with float weights drawn for them.
pub fn float_network() -> impl Strategy<Value = (Formats, FloatWeights)> {
    formats().prop_flat_map(|f| (Just(f), float_weights(f)))
}
